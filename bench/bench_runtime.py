"""The runtime: one control step, and whole simulated runs against real time.

Floors: for a control step, one Pinocchio FK + tool Jacobian and one 6×6 ``numpy.linalg.solve``
(the kinematics and the inversion every step needs, with nothing of dentical around them);
for whole runs, the real-time budget itself: 20× real time means 0.5 s of wall time for 10 s
simulated, so the ratio is (wall time) / (simulated time / 20) and the goal is ≤ 1.
"""

from __future__ import annotations

import statistics
import subprocess

import numpy as np
from _util import command, command_env, failed_row, median_pair, row


def run() -> list[dict]:
    from dentical.kinematics.api import tool_transform_from_settrf
    from dentical.kinematics.pinocchio_model import PinocchioKinematics
    from dentical.kinematics.robot import meca500_r3
    from dentical.runtime.config import DEFAULT_TRF_MM_DEG, run_config
    from dentical.runtime.session import simulate

    robot = meca500_r3()
    kin = PinocchioKinematics(robot, tool_transform_from_settrf(DEFAULT_TRF_MM_DEG))
    q = np.radians([0.0, 10.0, 10.0, 0.0, 70.0, 0.0])
    b = np.ones(6)

    def floor():
        _, J = kin.fk_jacobian(q, "tool")
        np.linalg.solve(J, b)

    floor_s = median_pair(floor, floor, repeat=7, number=2000)[0]
    rows = []
    for mode in ("drag", "drill"):
        cfg = run_config(mode=mode, duration=5.0, rate=1000.0, seed=0, profile=None
                         ) if mode == "drag" else None
        if mode == "drill":
            from dentical.io.profile import AxisSection, Profile

            axis = AxisSection(settrf=np.array([0.0799, 0.0001, 0.0779, *np.radians([3, -4, 0])]))
            cfg = run_config(mode=mode, duration=5.0, rate=1000.0, seed=0,
                             profile=Profile(path="bench", axis=axis))
        ticks = simulate(cfg, measure_ticks=True).summary.tick_seconds
        med = statistics.median(ticks)
        p99 = float(np.percentile(ticks, 99))
        what = "Pinocchio FK + J and a 6×6 solve"
        rows.append(row(f"control step, {mode} (compensation … supervisor), median", med, floor_s,
                        25.0, 1e6, "µs", what))
        rows.append(row(f"control step, {mode}, 99th percentile", p99, floor_s, 100.0, 1e6, "µs",
                        what))
    for mode, extra in (("drag", []), ("drill", ["--profile", "__PROFILE__"])):
        figure = f"dentical run --sim --mode {mode}, 10 s at 1 kHz (whole command)"
        budget = "the 20× real-time budget (10 s / 20)"
        try:
            import tempfile
            import time
            from pathlib import Path

            with tempfile.TemporaryDirectory() as d:
                prof = Path(d) / "p.toml"
                prof.write_text("[axis]\nsettrf = [79.9, 0.1, 77.9, 3.0, -4.0, 0.0]\n")
                args = command(["dentical", "run", "--sim", "--mode", mode, "--duration", "10",
                                "--json", *[str(prof) if a == "__PROFILE__" else a
                                            for a in extra]])
                walls = []
                for _ in range(3):
                    t0 = time.perf_counter()
                    subprocess.run(args, capture_output=True, check=True, env=command_env())
                    walls.append(time.perf_counter() - t0)
            rows.append(row(figure, statistics.median(walls), 0.5, 1.0, 1.0, "s", budget))
        except (subprocess.CalledProcessError, FileNotFoundError):
            rows.append(failed_row(figure, 1.0, "s", budget))
    return rows
