"""Fixtures for the runtime-control tests."""

from __future__ import annotations

import pytest

from dentical.kinematics.payload import GravityParams


@pytest.fixture(scope="session")
def payload() -> GravityParams:
    """A handpiece-like payload: 170 g, centre of mass 46 mm out, biases of tens of mN."""
    return GravityParams(
        mass=0.170,
        com=(0.0018, -0.0024, 0.0460),
        force_bias=(0.042, -0.027, 0.065),
        torque_bias=(0.0019, -0.0012, 0.0006),
    )


@pytest.fixture(scope="session")
def T_flange_tool():
    """A handpiece-like tool: the file tip 120 mm out along the flange's z (4×4, m)."""
    import numpy as np

    T = np.eye(4)
    T[:3, 3] = (0.0, 0.0, 0.120)
    return T
