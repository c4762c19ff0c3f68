"""Fixtures for the plant models of the simulated rig (dentical.sim, docs/simulation.md)."""

from __future__ import annotations

import pytest

from dentical.sim.canal import CanalParams


@pytest.fixture(scope="session")
def quiet_straight() -> CanalParams:
    """A canal without the parts a test may not want: straight, no taper locks, no torque noise."""
    return CanalParams(curve_angle=0.0, lock_rate=0.0, torque_noise=0.0)
