"""Fixtures for the gravity tests: a planned pose set and synthetic static data."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dentical.control.wrench import GravityParams, gravity_wrench

TRUE = GravityParams(
    mass=0.170,
    com=(0.0018, -0.0024, 0.0460),
    force_bias=(0.042, -0.027, 0.065),
    torque_bias=(0.0019, -0.0012, 0.0006),
)


@pytest.fixture(scope="session")
def plan16():
    """The 16-pose plan the sample data uses (seed 0)."""
    from dentical.calibration.gravity_plan import plan_gravity_poses

    return plan_gravity_poses(16, seed=0)


def R_with_gravity(d: np.ndarray, spin: float = 0.0) -> np.ndarray:
    """A sensor orientation R_BS whose gravity direction in S is the unit vector ``d``."""
    d = np.asarray(d, float) / np.linalg.norm(d)
    r, _ = Rotation.align_vectors([[0.0, 0.0, -1.0]], [d])
    return (Rotation.from_euler("z", spin) * r).as_matrix()


def noisy_wrench(R, rng, params=TRUE, sf=0.002, st=7e-5):
    """The model's wrench plus white noise (N, N·m)."""
    w = gravity_wrench(R, params)
    w[:, :3] += rng.normal(0, sf, (len(R), 3))
    w[:, 3:] += rng.normal(0, st, (len(R), 3))
    return w


@pytest.fixture
def random_R():
    return Rotation.random(16, random_state=7).as_matrix()
