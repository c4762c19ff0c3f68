"""CSV speed: reading big recordings and run logs, writing, and batch FK as a whole command.

Floors: a bare ``numpy.loadtxt`` of the same file for reading (of its numeric columns, for a
``dentical run`` log with its three state columns), ``numpy.savetxt`` of the same array for
writing, and for ``dentical fk --joints-file`` a bare Python process that imports numpy,
``loadtxt``-s the same joints file and ``savetxt``-s an array of the output's shape.
"""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

import numpy as np
from _util import failed_row, median_command_pair, median_pair, python_floor, row

JOINTS = [f"j{i}" for i in range(1, 7)]
POSE = ["x", "y", "z", "alpha", "beta", "gamma"]
WRENCH = ["fx", "fy", "fz", "tx", "ty", "tz"]
#: a 1 kHz run log: time, joints, pose, wrench and 21 columns dentical does not know
LOG_HEADER = ["t", *JOINTS, *POSE, *WRENCH, *(f"aux{i}" for i in range(21))]
#: rows of the long run log: ten minutes at 1 kHz
RUN_LOG_ROWS = 600_000


def _loadtxt(path: Path):
    return lambda: np.loadtxt(path, delimiter=",", skiprows=1)


def _run_log(path: Path, rows: int) -> list[str]:
    """A ``dentical run --log`` of ``rows`` rows: a simulated 10 s drilling run at 1 kHz, its
    rows repeated with time going on. Returns the header."""
    from dentical.io.profile import AxisSection, Profile
    from dentical.runtime.config import run_config
    from dentical.runtime.session import simulate

    axis = AxisSection(settrf=np.array([0.0799, 0.0001, 0.0779, *np.radians([3, -4, 0])]))
    cfg = run_config(mode="drill", duration=10.0, rate=1000.0, seed=0,
                     profile=Profile(path="bench", axis=axis))
    short = path.with_suffix(".short.csv")
    simulate(cfg, log_path=str(short))
    header, *body = short.read_text().splitlines()
    short.unlink()
    t = [float(line.split(",", 1)[0]) for line in body]
    rest = [line.split(",", 1)[1] for line in body]
    period = 2 * t[-1] - t[-2]  # the next tick after the last
    with path.open("w") as fh:
        fh.write(header + "\n")
        for i in range(rows):
            k, j = divmod(i, len(body))
            fh.write(f"{t[j] + k * period:.4f},{rest[j]}\n")
    return header.split(",")


def run() -> list[dict]:
    from dentical.io.csvio import read_table, write_csv
    from dentical.kinematics.robot import meca500_r3

    rng = np.random.default_rng(0)
    robot = meca500_r3()
    rows = []
    with tempfile.TemporaryDirectory(prefix="dentical-bench-") as tmp:
        d = Path(tmp)
        big = d / "joints_1m.csv"
        write_csv(big, JOINTS, np.degrees(robot.random_configurations(1_000_000, rng)), "%.6f")
        loadtxt = "numpy.loadtxt of the same file"
        rows.append(row("csv read 1 000 000 × 6 (read_table)",
                        *median_pair(lambda: read_table(big), _loadtxt(big), repeat=5),
                        1.5, 1.0, "s", loadtxt))
        big.unlink()

        log = d / "log_40.csv"
        a = rng.normal(0, 30, (60_000, len(LOG_HEADER)))
        a[:, 0] = np.arange(60_000) * 1e-3
        write_csv(log, LOG_HEADER, a, "%.6f")
        rows.append(row("csv read run log 60 000 × 40 (21 unknown columns)",
                        *median_pair(lambda: read_table(log), _loadtxt(log), repeat=5),
                        1.5, 1e3, "ms", loadtxt))

        from dentical.plots.run_log import TIP_WRENCH

        run_log = d / "run_log_10min.csv"
        header = _run_log(run_log, RUN_LOG_ROWS)
        state = ("rotation", "phase", "safety")
        numeric = [i for i, h in enumerate(header) if h not in state]
        rows_text = f"{RUN_LOG_ROWS:_}".replace("_", " ")
        rows.append(row(f"csv read run log {rows_text} × {len(header)} (3 text, as dentical plot)",
                        *median_pair(lambda: read_table(run_log, numbers=(*TIP_WRENCH, "depth_mm"),
                                                        text=state),
                                     lambda: np.loadtxt(run_log, delimiter=",", skiprows=1,
                                                        usecols=numeric), repeat=5),
                        1.5, 1.0, "s", "numpy.loadtxt of the file's numeric columns"))
        run_log.unlink()

        q = np.degrees(robot.random_configurations(100_000, rng))
        out = d / "written.csv"
        rows.append(row("csv write 100 000 × 6 (write_csv, %.6f)",
                        *median_pair(lambda: write_csv(out, POSE, q, "%.6f"),
                                     lambda: np.savetxt(out, q, fmt="%.6f", delimiter=",",
                                                        header=",".join(POSE), comments=""),
                                     repeat=5),
                        1.0, 1e3, "ms", "numpy.savetxt of the same array"))

        joints = d / "joints_100k.csv"
        write_csv(joints, JOINTS, q, "%.6f")
        figure = "dentical fk --joints-file, 100 000 rows -o out.csv (whole command)"
        code = (f"import numpy; a = numpy.loadtxt({str(joints)!r}, delimiter=',', skiprows=1); "
                f"numpy.savetxt({str(d / 'bare.csv')!r}, a, fmt='%.6f', delimiter=',', "
                "header='x,y,z,alpha,beta,gamma', comments='')")
        floor = "bare python: import numpy, loadtxt + savetxt"
        try:
            rows.append(row(figure, *median_command_pair(
                ["dentical", "fk", "--joints-file", str(joints), "-o", str(d / "poses.csv")],
                python_floor(code), repeat=5), 1.5, 1e3, "ms", floor))
        except (subprocess.CalledProcessError, FileNotFoundError):
            rows.append(failed_row(figure, 1.5, "ms", floor))
    return rows
