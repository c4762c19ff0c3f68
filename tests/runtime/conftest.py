"""Fixtures of the runtime tests: a calibration profile with an axis, short simulated runs."""

from __future__ import annotations

import pytest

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


@pytest.fixture
def config(profile_path):
    """``config(mode, duration, **options)`` → a validated RunConfig."""
    from dentical.io.profile import load_profile
    from dentical.runtime.config import run_config

    prof = load_profile(profile_path)

    def make(mode="drag", duration=1.0, seed=0, **kw):
        return run_config(mode=mode, duration=duration, rate=1000.0, seed=seed, profile=prof, **kw)

    return make
