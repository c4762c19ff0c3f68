"""Fixtures for the gravity-fit tests: the true payload, a planned pose set, synthetic wrenches."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dentical.calibration.synth_gravity import TRUE_PARAMS
from dentical.kinematics.payload import GravityParams, gravity_wrench


@pytest.fixture(scope="session")
def true_params() -> GravityParams:
    """The handpiece on its adapter: 170 g, centre of mass 46 mm out; the synthetic data's truth."""
    return TRUE_PARAMS


@pytest.fixture(scope="session")
def plan16():
    """The 16-pose plan the sample data uses (seed 0)."""
    from dentical.calibration.gravity_plan import plan_gravity_poses

    return plan_gravity_poses(16, seed=0)


@pytest.fixture(scope="session")
def R_with_gravity():
    """``R_with_gravity(d, spin=0.0)``: a sensor orientation R_BS whose gravity in S is along ``d``."""

    def make(d: np.ndarray, spin: float = 0.0) -> np.ndarray:
        d = np.asarray(d, float) / np.linalg.norm(d)
        r, _ = Rotation.align_vectors([[0.0, 0.0, -1.0]], [d])
        return (Rotation.from_euler("z", spin) * r).as_matrix()

    return make


@pytest.fixture(scope="session")
def noisy_wrench(true_params):
    """``noisy_wrench(R, rng, params=true_params, sf=0.002, st=7e-5)``: model wrench + white noise."""

    def make(R, rng, params=true_params, sf=0.002, st=7e-5):
        w = gravity_wrench(R, params)
        w[:, :3] += rng.normal(0, sf, (len(R), 3))
        w[:, 3:] += rng.normal(0, st, (len(R), 3))
        return w

    return make


@pytest.fixture
def random_R():
    """16 random sensor orientations (seeded)."""
    return Rotation.random(16, random_state=7).as_matrix()
