"""Unit conversion at the edges. Inside dentical everything is SI (m, rad, N, N·m, s).

Mecademic's own convention is mm and degrees; CSV headers may carry a unit suffix
(``x_m``, ``alpha_rad``, ``fx_N``, ``tz_Nmm``) that overrides the default of the quantity.
"""

from __future__ import annotations

import math

MM = 1e-3  #: metres per millimetre
DEG = math.pi / 180.0  #: radians per degree

#: quantity -> {suffix (lower case): factor to SI}
UNIT_FACTORS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "mm": MM, "um": 1e-6, "cm": 1e-2},
    "angle": {"rad": 1.0, "deg": DEG},
    "force": {"n": 1.0, "mn": 1e-3},
    "torque": {"nm": 1.0, "nmm": 1e-3, "mnm": 1e-3, "ncm": 1e-2},
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6},
    "mass": {"kg": 1.0, "g": 1e-3},
    "current": {"a": 1.0, "ma": 1e-3},
}

#: how messages print a unit key of ``UNIT_FACTORS``
UNIT_SYMBOL: dict[str, str] = {
    "m": "m", "mm": "mm", "um": "µm", "cm": "cm",
    "rad": "rad", "deg": "deg",
    "n": "N", "mn": "mN",
    "nm": "N·m", "nmm": "N·mm", "mnm": "mN·m", "ncm": "N·cm",
    "s": "s", "ms": "ms", "us": "µs",
    "kg": "kg", "g": "g",
    "a": "A", "ma": "mA",
}

#: |angle| (deg) beyond which an input angle is refused as a mistake (usually a unit slip)
#: rather than computed: ≈ 280 turns, far above every Meca500 limit, leaving room for J6's
#: multi-turn range. The same bound as ``dentical.kinematics.api.MAX_ABS_JOINT_DEG``.
MAX_ABS_ANGLE_DEG = 1e5

#: quantity -> largest plausible |value| in SI; the CSV reader refuses a cell beyond it with
#: its line and column, so that ``fx = 1e308`` never reaches a solver. Each bound sits orders
#: of magnitude above what a Meca500 cell can hold (0.33 m reach, a ±240 N F/T sensor), so it
#: only catches mistakes: a unit slip, a garbled cell, a timestamp in ms labelled as seconds.
PLAUSIBLE_MAX_SI: dict[str, float] = {
    "length": 1e3,  # m
    "angle": MAX_ABS_ANGLE_DEG * DEG,  # rad
    "force": 1e5,  # N
    "torque": 1e4,  # N·m
    "time": 1e10,  # s, ≈ 317 years: a Unix time in s passes, one in ms does not
    "mass": 1e3,  # kg
    "current": 1e3,  # A: the spindle draws < 3 A, its artefacts reach 10 A
}

#: the unit assumed when a header has no suffix (Mecademic and ATI conventions)
DEFAULT_UNIT: dict[str, str] = {
    "length": "mm",
    "angle": "deg",
    "force": "n",
    "torque": "nm",
    "time": "s",
    "mass": "kg",
    "current": "ma",  # motor current is logged in mA (docs/control.md#current-on-the-real-rig)
}


def pose_si_from_mecademic(pose):
    """``[x, y, z, α, β, γ]`` in mm and deg (Mecademic) → m and rad. Shape (..., 6)."""
    import numpy as np

    return np.asarray(pose, dtype=float) * np.array([MM, MM, MM, DEG, DEG, DEG])


def pose_mecademic_from_si(pose):
    """``[x, y, z, α, β, γ]`` in m and rad → mm and deg (Mecademic). Shape (..., 6)."""
    import numpy as np

    return np.asarray(pose, dtype=float) / np.array([MM, MM, MM, DEG, DEG, DEG])
