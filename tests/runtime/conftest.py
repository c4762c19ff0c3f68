"""Fixtures of the runtime tests: short simulated runs (the profile is in tests/conftest.py)."""

from __future__ import annotations

import pytest


@pytest.fixture
def config(profile_path):
    """``config(mode, duration, **options)`` → a validated RunConfig."""
    from dentical.io.profile import load_profile
    from dentical.runtime.config import run_config

    prof = load_profile(profile_path)

    def make(mode="drag", duration=1.0, seed=0, **kw):
        return run_config(mode=mode, duration=duration, rate=1000.0, seed=seed, profile=prof, **kw)

    return make
