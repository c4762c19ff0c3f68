"""Gravity identification and the per-tick wrench compensation.

Floors: one ``numpy.linalg.lstsq`` of the fit's size (6N × 10) for the fit; one numpy
``R.T @ g`` (3 × 3 by 3) for a tick, the same on N samples for the batch; a bare Python start
importing numpy and click for the whole command.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from _util import failed_row, median_command_pair, median_pair, peak_rss, python_floor, row

SAMPLE = Path(__file__).resolve().parents[1] / "data" / "sample_gravity" / "static.csv"


def run() -> list[dict]:
    import subprocess

    from scipy.spatial.transform import Rotation

    from dentical.calibration.gravity import fit_gravity
    from dentical.control.wrench import WrenchCompensator, compensate_wrench, wrench_sensor_to_tool
    from dentical.kinematics.payload import GravityParams, gravity_wrench

    rng = np.random.default_rng(0)
    p = GravityParams(0.17, (0.0018, -0.0024, 0.046), (0.042, -0.027, 0.065),
                      (0.0019, -0.0012, 0.0006))
    N = 100_000
    R = Rotation.random(N, random_state=1).as_matrix()
    W = gravity_wrench(R, p) + rng.normal(0, 0.002, (N, 6)) * [1, 1, 1, 0.035, 0.035, 0.035]
    A, b = rng.normal(size=(6 * N, 10)), rng.normal(size=6 * N)
    lstsq = "numpy.linalg.lstsq, 6N × 10"
    rows = [row("fit_gravity, 100 000 rows (standard model)",
                *median_pair(lambda: fit_gravity(R, W), lambda: np.linalg.lstsq(A, b, rcond=None),
                             repeat=7), 1.0, 1e3, "ms", lstsq)]

    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("XYZ", [0, 30, 0], degrees=True).as_matrix()
    T[:3, 3] = [0.0, 0.01, 0.12]
    comp = WrenchCompensator(p, T)
    R1 = R[0]  # as the FK would hand it over: a (3, 3) ndarray
    w1 = tuple(W[0])
    g = np.array([0.0, 0.0, -9.81])
    n = 20_000
    tick_floor = lambda: R1.T @ g  # noqa: E731
    matmul = "numpy R.T @ g, 3 × 3 by 3"
    rows.append(row("compensate + move to tip, per tick (R as ndarray)",
                    *median_pair(lambda: comp.tool_wrench(R1, w1), tick_floor, repeat=7,
                                 number=n), 10.0, 1e6, "µs", matmul))
    R1f = R1.ravel().tolist()
    rows.append(row("compensate + move to tip, per tick (R as 9 floats)",
                    *median_pair(lambda: comp.tool_wrench(R1f, w1), tick_floor, repeat=7,
                                 number=n), 10.0, 1e6, "µs", matmul))
    RT = R.transpose(0, 2, 1)
    t_batch, t_floor = median_pair(
        lambda: wrench_sensor_to_tool(compensate_wrench(R, W, p), T), lambda: RT @ g, repeat=7)
    rows.append(row("compensate + move to tip, batch, per sample", t_batch / N, t_floor / N,
                    10.0, 1e6, "µs", "numpy R.T @ g on N samples"))
    figure = "dentical gravity-fit on the 16-pose sample (whole command)"
    start = "bare python -c 'import numpy, click'"
    try:
        rows.append(row(figure, *median_command_pair(
            ["dentical", "gravity-fit", str(SAMPLE), "--json"],
            python_floor("import numpy, click"), repeat=5), 5.0, 1e3, "ms", start))
    except (subprocess.CalledProcessError, FileNotFoundError):
        rows.append(failed_row(figure, 5.0, "ms", start))
    rows += _million_rows(rng)
    return rows


def _million_rows(rng) -> list[dict]:
    """gravity-fit on a 1 000 000-row recording: time and peak memory, as whole commands."""
    import subprocess
    import tempfile

    from dentical.io.csvio import read_table, write_csv

    t = read_table(SAMPLE)
    header = ["t", *(f"j{i}" for i in range(1, 7)), "fx", "fy", "fz", "tx", "ty", "tz"]
    base = np.column_stack([np.degrees(t.joints()), t.wrenches()])
    N = 1_000_000
    a = np.empty((N, len(header)))
    a[:, 0] = np.arange(N) * 1e-3
    a[:, 1:] = base[np.arange(N) % len(base)]
    a[:, 7:] += rng.normal(0, 1e-3, (N, 6))
    rows = []
    with tempfile.TemporaryDirectory(prefix="dentical-bench-") as tmp:
        big = Path(tmp) / "static_1m.csv"
        write_csv(big, header, a, "%.6f")
        code = f"import numpy; numpy.loadtxt({str(big)!r}, delimiter=',', skiprows=1)"
        floor = "bare python: import numpy, loadtxt of the same file"
        args = ["dentical", "gravity-fit", str(big), "--json"]
        figure = "dentical gravity-fit, 1 000 000 rows (whole command)"
        try:
            rows.append(row(figure, *median_command_pair(args, python_floor(code), repeat=3),
                            4.0, 1.0, "s", floor))
            rows.append(row("  its peak memory (resident)", peak_rss(args) * 1e-6,
                            peak_rss(python_floor(code)) * 1e-6, 4.0, 1.0, "MB",
                            "the same bare loadtxt process"))
        except (subprocess.CalledProcessError, FileNotFoundError):
            rows.append(failed_row(figure, 4.0, "s", floor))
    return rows
