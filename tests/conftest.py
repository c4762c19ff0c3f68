"""Fixtures and hypothesis settings shared by every test directory."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "dentical", deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("dentical")


@pytest.fixture(scope="session")
def meca500():
    """The built-in Meca500 R3 model."""
    from dentical.kinematics.robot import meca500_r3

    return meca500_r3()


@pytest.fixture
def rng():
    """A seeded generator: tests are reproducible."""
    return np.random.default_rng(20261213)


PROFILE = """\
[axis]
settrf = [79.9, 0.1, 77.9, 3.0, -4.0, 0.0]

[gravity]
mass_kg = 0.1716
com_mm = [2.006, -2.398, 45.673]
force_bias_N = [0.0463, -0.0259, 0.0592]
torque_bias_Nm = [0.00192, -0.00126, 0.00028]
sensor_mount = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
"""


@pytest.fixture
def profile_path(tmp_path):
    """A profile as `tcp` → `axis` → `gravity-fit` leave it (the sample data's values)."""
    p = tmp_path / "dentibot.toml"
    p.write_text(PROFILE, encoding="utf-8")
    return p
