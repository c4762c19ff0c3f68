"""Fixtures and hypothesis settings shared by every test directory."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from dentical.runtime.sample_drag import SAMPLE_PROFILE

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


#: the sample handpiece's profile: [axis] and [gravity] as the sample calibration data give them
PROFILE = SAMPLE_PROFILE


@pytest.fixture
def profile_path(tmp_path):
    """A profile as `tcp` → `axis` → `gravity-fit` leave it (the sample data's values)."""
    p = tmp_path / "dentibot.toml"
    p.write_text(PROFILE, encoding="utf-8")
    return p
