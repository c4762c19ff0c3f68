"""Kinematics speed: control-loop FK + Jacobian, batch FK + Jacobian, CLI start-up, the check.

Floors: Pinocchio's own FK + Jacobian on the same model, from Python
(``pinocchio.computeJointJacobians``, which runs the forward kinematics, then
``updateFramePlacement`` and ``getFrameJacobian`` of the tool frame), per configuration; a bare
``python -c 'import click'`` for ``dentical --help`` and bare starts importing what each other
command needs; the unsimplified product of the six DH link matrices in sympy for the derivation.
"""

from __future__ import annotations

import statistics
import subprocess
import time

import numpy as np
from _util import failed_row, median_command_pair, median_pair, median_seconds, python_floor, row

N_BATCH = 100_000


def _command_row(figure: str, args: list[str], floor_code: str, goal: float,
                 repeat: int = 7) -> dict:
    floor = f"bare python -c '{floor_code}'"
    try:
        return row(figure, *median_command_pair(args, python_floor(floor_code), repeat=repeat),
                   goal, 1e3, "ms", floor)
    except (subprocess.CalledProcessError, FileNotFoundError):
        return failed_row(figure, goal, "ms", floor)


def _pinocchio_floor(pk, q1: np.ndarray):
    """Pinocchio alone: FK + the tool Jacobian of one configuration, on the wrapper's model."""
    import pinocchio as pin

    model, data = pk.model, pk.data
    fid = model.getFrameId("tool")
    theta = pk.theta(q1)
    local = pin.ReferenceFrame.LOCAL

    def once():
        pin.computeJointJacobians(model, data, theta)
        pin.updateFramePlacement(model, data, fid)
        return pin.getFrameJacobian(model, data, fid, local)

    return once


def _sympy_floor(robot) -> float:
    """Seconds for plain sympy work of the same kind, its cache cleared first: the six DH link
    matrices multiplied out (expanded after each product) and one trigsimp, of the z entry."""
    import sympy as sp
    from sympy.core.cache import clear_cache

    from dentical.kinematics.symbolic import dh_table_mm_deg

    dh = dh_table_mm_deg(robot)
    clear_cache()
    t0 = time.perf_counter()
    q = sp.symbols(f"q1:{len(dh) + 1}", real=True)
    T = sp.eye(4)
    for i, (al, a, d, off) in enumerate(dh):
        alpha = sp.rad(sp.nsimplify(al))
        ca, sa = sp.cos(alpha), sp.sin(alpha)
        th = q[i] + sp.rad(sp.nsimplify(off))
        ct, st = sp.cos(th), sp.sin(th)
        a_, d_ = sp.nsimplify(a), sp.nsimplify(d)
        T = (T * sp.Matrix([[ct, -st, 0, a_],
                            [st * ca, ct * ca, -sa, -sa * d_],
                            [st * sa, ct * sa, ca, ca * d_],
                            [0, 0, 0, 1]])).applyfunc(sp.expand)
    sp.trigsimp(T[2, 3])
    return time.perf_counter() - t0


def run() -> list[dict]:
    from sympy.core.cache import clear_cache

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
    floor = _pinocchio_floor(pk, q1)
    t_pin = median_seconds(floor, repeat=9, number=5000)
    pin_is = "Pinocchio computeJointJacobians + getFrameJacobian, per configuration"

    rows = [
        row("one tool-frame FK + 6×6 Jacobian from Python (Pinocchio)",
            *median_pair(lambda: pk.fk_jacobian(q1, "tool"), floor, repeat=9, number=5000),
            5.0, 1e6, "µs", pin_is),
        row(f"batch FK + tool Jacobian, N = {N_BATCH:,} (numpy fk_and_jacobian), per config",
            median_seconds(lambda: fk_and_jacobian(robot, q, T_ft, "tool"), repeat=5) / N_BATCH,
            t_pin, 1.5, 1e6, "µs", pin_is),
        row(f"batch FK + Jg0 + Jg6, N = {N_BATCH:,} (sympy-generated numpy), per config",
            median_seconds(lambda: gen.fk_jacobians(q), repeat=5) / N_BATCH, t_pin, 1.5, 1e6,
            "µs", pin_is),
        _command_row("dentical --help (wall)", ["dentical", "--help"], "import click", 2.0),
        _command_row("dentical fk --joints 0,0,0,0,0,0 (wall)",
                     ["dentical", "fk", "--joints", "0,0,0,0,0,0"], "import numpy, click", 2.5),
        _command_row("dentical kinematics check (n = 1000, wall)",
                     ["dentical", "kinematics", "check"], "import numpy, click, pinocchio", 10.0,
                     repeat=3),
    ]
    t_floor = statistics.median(_sympy_floor(robot) for _ in range(3))
    clear_cache()
    t0 = time.perf_counter()
    derive_symbolic(robot)
    rows.append(row("sympy derivation of T06, Jg0, Jg6 (once, uncached)",
                    time.perf_counter() - t0, t_floor, 60.0, 1.0, "s",
                    "sympy: DH product expanded + one trigsimp, cache cleared"))
    return rows
