"""Gravity identification and the per-tick wrench compensation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from _util import median_command_seconds, median_seconds, row

SAMPLE = Path(__file__).resolve().parents[1] / "data" / "sample_gravity" / "static.csv"


def run() -> list[dict]:
    from scipy.spatial.transform import Rotation

    from dentical.calibration.gravity import fit_gravity
    from dentical.control.wrench import (
        GravityParams,
        WrenchCompensator,
        compensate_wrench,
        gravity_wrench,
        wrench_sensor_to_tool,
    )

    rng = np.random.default_rng(0)
    p = GravityParams(0.17, (0.0018, -0.0024, 0.046), (0.042, -0.027, 0.065),
                      (0.0019, -0.0012, 0.0006))
    N = 100_000
    R = Rotation.random(N, random_state=1).as_matrix()
    W = gravity_wrench(R, p) + rng.normal(0, 0.002, (N, 6)) * [1, 1, 1, 0.035, 0.035, 0.035]
    t_fit = median_seconds(lambda: fit_gravity(R, W), repeat=7)

    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("XYZ", [0, 30, 0], degrees=True).as_matrix()
    T[:3, 3] = [0.0, 0.01, 0.12]
    comp = WrenchCompensator(p, T)
    R1 = R[0]  # as the FK would hand it over: a (3, 3) ndarray
    w1 = tuple(W[0])
    n = 20_000
    t_tick = median_seconds(lambda: comp.tool_wrench(R1, w1), repeat=7, number=n)
    R1f = R1.ravel().tolist()
    t_tick_flat = median_seconds(lambda: comp.tool_wrench(R1f, w1), repeat=7, number=n)
    t_batch = median_seconds(
        lambda: wrench_sensor_to_tool(compensate_wrench(R, W, p), T), repeat=7
    ) / N
    t_cli = median_command_seconds(["dentical", "gravity-fit", str(SAMPLE), "--json"], repeat=5)
    return [
        row("fit_gravity, 100 000 rows (standard model)", t_fit, 0.100, 1e3, "ms"),
        row("compensate + move to tip, per tick (R as ndarray)", t_tick, 10e-6, 1e6, "µs"),
        row("compensate + move to tip, per tick (R as 9 floats)", t_tick_flat, 10e-6, 1e6, "µs"),
        row("compensate + move to tip, batch, per sample", t_batch, 10e-6, 1e6, "µs"),
        row("dentical gravity-fit on the 16-pose sample (whole command)", t_cli, 2.0, 1e3, "ms"),
    ]
