"""Calibration speed: TCP least squares on 100 000 poses, robust TCP on 10 000.

Floor: one ``numpy.linalg.lstsq`` of the same size, the stacked system ``[R_i, −I]·[t; c] = −p_i``
(3N × 6).
"""

from __future__ import annotations

import numpy as np
from _util import median_pair, row


def _touches(n: int, seed: int, bad_fraction: float = 0.0) -> np.ndarray:
    """(n, 4, 4) flange poses touching one point with 0.03 mm noise (random orientations)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    tip = np.array([79.9, 0.1, 77.9]) * 1e-3
    pivot = np.array([0.25, 0.0, 0.1])
    # tool tilted up to ~35° from a nominal orientation, spun ±45°
    down = Rotation.from_euler("X", 180, degrees=True)
    R = (Rotation.from_rotvec(rng.normal(0, 0.35, (n, 3))) * down).as_matrix()
    err = rng.normal(0, 0.03e-3, (n, 3))
    bad = rng.random(n) < bad_fraction
    err[bad] += rng.normal(0, 2e-3, (int(bad.sum()), 3))
    T = np.zeros((n, 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = pivot + err - R @ tip
    T[:, 3, 3] = 1
    return T


def lstsq_floor(T: np.ndarray):
    """One numpy least squares of the TCP system of these poses (3N × 6)."""
    n = len(T)
    A = np.zeros((n, 3, 6))
    A[:, :, :3] = T[:, :3, :3]
    A[:, :, 3:] = -np.eye(3)
    A = A.reshape(3 * n, 6)
    b = -T[:, :3, 3].reshape(3 * n)
    return lambda: np.linalg.lstsq(A, b, rcond=None)


def run() -> list[dict]:
    from dentical.calibration.tcp import solve_normal, solve_tcp

    T100k = _touches(100_000, 1)
    T10k = _touches(10_000, 2, bad_fraction=1 / 3)
    R, p = T100k[:, :3, :3], T100k[:, :3, 3]
    floor100k, floor10k = lstsq_floor(T100k), lstsq_floor(T10k)
    what = "numpy.linalg.lstsq, 3N × 6"
    return [
        row("tcp least squares, 100 000 poses (solve only)",
            *median_pair(lambda: solve_normal(R, p), floor100k, repeat=7), 5.0, 1e3, "ms", what),
        row("tcp 100 000 poses with all quality figures and outlier flags",
            *median_pair(lambda: solve_tcp(T100k), floor100k, repeat=5), 5.0, 1e3, "ms", what),
        row("tcp --robust, 10 000 poses (⅓ outliers)",
            *median_pair(lambda: solve_tcp(T10k, robust=True), floor10k, repeat=5), 50.0, 1e3,
            "ms", what),
    ]
