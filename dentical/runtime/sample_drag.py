"""The bundled drag log, ``data/sample_drag/``: a seeded simulated drag, written as a rig recording.

:func:`sample_drag_log` runs ``dentical run --sim --mode drag`` with the sample profile
(:data:`SAMPLE_PROFILE`), keeps every second tick of its log (1 kHz → 500 Hz, a recorder
slower than the loop) and writes what a recorder on the rig would have: the time, the joints
the arm reported and the raw sensor wrench (payload weight, drifting bias and noise included),
in the plain recorded form ``t, j1..j6`` (s, deg), ``fx, fy, fz`` (N) and ``tx_Nmm..tz_Nmm``
(N·mm, to exercise the reader's unit suffixes). Printing to 1 mN and 0.01 N·mm quantises the
wrench below the sensor's noise (2 mN, 0.07 N·mm).

``python scripts/sample_drag.py`` rewrites the directory; the same code gives the same bytes
(tests/runtime/test_replay_admittance.py), as long as the simulator does not change.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from dentical.io.atomic import write_text_atomic
from dentical.io.csvio import format_csv, read_table
from dentical.io.profile import parse_profile
from dentical.runtime.config import run_config
from dentical.runtime.session import simulate

__all__ = ["SAMPLE_PROFILE", "SAMPLE_SEED", "sample_drag_log", "write_sample_drag"]

#: the profile the sample was "recorded" with: the tool frame and payload the sample
#: calibration data give (data/sample_poses, data/sample_gravity)
SAMPLE_PROFILE = """\
# The calibration profile of the sample drag log (data/sample_drag/README.md): the tool frame
# and the payload the bundled calibration samples give (data/sample_poses, data/sample_gravity).
[axis]
settrf = [79.9, 0.1, 77.9, 3.0, -4.0, 0.0]

[gravity]
mass_kg = 0.1716
com_mm = [2.006, -2.398, 45.673]
force_bias_N = [0.0463, -0.0259, 0.0592]
torque_bias_Nm = [0.00192, -0.00126, 0.00028]
sensor_mount = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
"""
#: the simulation's seed
SAMPLE_SEED = 7
#: the simulated run (s) and its rate; the recorder keeps one tick in DECIMATE
DURATION = 6.0
RATE = 1000.0
DECIMATE = 2

_DEG = 180.0 / np.pi


def sample_drag_log(seed: int = SAMPLE_SEED, duration: float = DURATION,
                    decimate: int = DECIMATE) -> str:
    """The sample drag log's CSV text (module docstring).

    Parameters
    ----------
    seed : int
        Seed of the simulated run.
    duration : float
        Its length (s).
    decimate : int
        Keep one tick in this many (the recording's rate is 1000/decimate Hz).

    Returns
    -------
    str
        The CSV: a comment line, ``t,j1..j6,fx,fy,fz,tx_Nmm,ty_Nmm,tz_Nmm`` and one row per
        recorded sample.
    """
    profile = parse_profile(SAMPLE_PROFILE, "sample profile")
    cfg = run_config(mode="drag", duration=duration, rate=RATE, seed=seed, profile=profile)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "run.csv"
        simulate(cfg, log_path=str(path))
        log = read_table(path, require=("joints", "wrench"))
    keep = slice(0, None, decimate)
    w = log.wrenches()[keep]
    rows = np.column_stack([log.columns["t"][keep], log.joints()[keep] * _DEG, w[:, :3],
                            w[:, 3:] * 1e3])
    header = ["t", *(f"j{i}" for i in range(1, 7)), "fx", "fy", "fz", "tx_Nmm", "ty_Nmm", "tz_Nmm"]
    fmts = ["%.3f"] + ["%.4f"] * 6 + ["%.3f"] * 3 + ["%.2f"] * 3
    note = (f"# dentical sample drag log: simulated drag, seed {seed}, {RATE / decimate:g} Hz "
            "(data/sample_drag/README.md)\n")
    return note + format_csv(header, rows, fmts, negative_zeros=False)


def write_sample_drag(directory: str | Path) -> list[Path]:
    """Write ``drag_log.csv`` and ``dentibot.toml`` (the sample profile) into ``directory``.

    Returns
    -------
    list of Path
        The files written (atomically).
    """
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    out = [d / "drag_log.csv", d / "dentibot.toml"]
    write_text_atomic(out[0], sample_drag_log())
    write_text_atomic(out[1], SAMPLE_PROFILE)
    return out
