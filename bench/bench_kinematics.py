"""Kinematics speed: control-loop FK + Jacobian, batch FK + Jacobian, CLI start-up, the check."""

from __future__ import annotations

import math
import subprocess
import time

import numpy as np
from _util import median_command_seconds, median_seconds, row

N_BATCH = 100_000


def _command_row(figure: str, args: list[str], goal: float, repeat: int = 7) -> dict:
    try:
        s = median_command_seconds(args, repeat=repeat)
    except (subprocess.CalledProcessError, FileNotFoundError):
        s, figure = math.inf, figure + " (command failed)"
    return row(figure, s, goal, 1e3, "ms")


def run() -> list[dict]:
    from dentical.io.units import DEG, MM
    from dentical.kinematics.forward import T_flange_tool_from_trf
    from dentical.kinematics.jacobian import fk_and_jacobian
    from dentical.kinematics.pinocchio_model import PinocchioKinematics
    from dentical.kinematics.robot import meca500_r3
    from dentical.kinematics.symbolic import derive_symbolic, generated_module

    robot = meca500_r3()
    T_ft = T_flange_tool_from_trf(np.array([10, -5, 120, 20, -30, 45]) * ([MM] * 3 + [DEG] * 3))
    pk = PinocchioKinematics(robot, T_ft)
    q1 = np.radians([10.0, 20.0, -30.0, 40.0, 50.0, 60.0])
    q = robot.random_configurations(N_BATCH, np.random.default_rng(0))
    gen = generated_module(robot)

    rows = [
        row("one tool-frame FK + 6×6 Jacobian from Python (Pinocchio)",
            median_seconds(lambda: pk.fk_jacobian(q1, "tool"), repeat=9, number=5000),
            10e-6, 1e6, "µs"),
        row(f"batch FK + tool Jacobian, N = {N_BATCH:,} (numpy fk_and_jacobian), per config",
            median_seconds(lambda: fk_and_jacobian(robot, q, T_ft, "tool"), repeat=5) / N_BATCH,
            1.5e-6, 1e6, "µs"),
        row(f"batch FK + Jg0 + Jg6, N = {N_BATCH:,} (sympy-generated numpy), per config",
            median_seconds(lambda: gen.fk_jacobians(q), repeat=5) / N_BATCH, 1.5e-6, 1e6, "µs"),
        _command_row("dentical --help (wall)", ["dentical", "--help"], 0.150),
        _command_row("dentical fk --joints 0,0,0,0,0,0 (wall)",
                     ["dentical", "fk", "--joints", "0,0,0,0,0,0"], 0.400),
        _command_row("dentical kinematics check (n = 1000, wall)",
                     ["dentical", "kinematics", "check"], 20.0, repeat=3),
    ]
    t0 = time.perf_counter()
    derive_symbolic(robot)
    rows.append(row("sympy derivation of T06, Jg0, Jg6 (once, uncached)",
                    time.perf_counter() - t0, 15.0, 1.0, "s"))
    return rows
