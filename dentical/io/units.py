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
}

#: the unit assumed when a header has no suffix (Mecademic and ATI conventions)
DEFAULT_UNIT: dict[str, str] = {
    "length": "mm",
    "angle": "deg",
    "force": "n",
    "torque": "nm",
    "time": "s",
    "mass": "kg",
}


def factor_to_si(quantity: str, unit: str | None = None) -> float:
    """Factor that converts a value of ``quantity`` given in ``unit`` to SI.

    Parameters
    ----------
    quantity : str
        One of ``UNIT_FACTORS`` (``"length"``, ``"angle"``, ...).
    unit : str, optional
        Case-insensitive unit name (``"mm"``, ``"deg"``, ``"Nmm"``); default per quantity.
    """
    unit = (unit or DEFAULT_UNIT[quantity]).lower()
    try:
        return UNIT_FACTORS[quantity][unit]
    except KeyError:
        known = ", ".join(UNIT_FACTORS[quantity])
        raise KeyError(f"unknown {quantity} unit {unit!r} (known: {known})") from None


def pose_si_from_mecademic(pose):
    """``[x, y, z, α, β, γ]`` in mm and deg (Mecademic) → m and rad. Shape (..., 6)."""
    import numpy as np

    return np.asarray(pose, dtype=float) * np.array([MM, MM, MM, DEG, DEG, DEG])


def pose_mecademic_from_si(pose):
    """``[x, y, z, α, β, γ]`` in m and rad → mm and deg (Mecademic). Shape (..., 6)."""
    import numpy as np

    return np.asarray(pose, dtype=float) / np.array([MM, MM, MM, DEG, DEG, DEG])
