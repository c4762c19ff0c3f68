"""Fixtures of the calibration tests: fast synthetic touch sets with a known tip and pivot."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

_TIP = np.array([79.9, 0.1, 77.9]) * 1e-3
_PIVOT = np.array([0.25, 0.02, 0.09])


def _touches(rng, n, *, tip=_TIP, pivot=_PIVOT, sigma=0.0, tilt=0.45, bad=(), slip=(1e-3, 4e-3)):
    """(n, 4, 4) flange poses whose tip touches ``pivot`` (m) with isotropic noise ``sigma``.

    Orientations: a nominal tool-down orientation times random rotations of about ``tilt`` rad.
    Rows in ``bad`` slip by a random 1–4 mm.
    """
    R = (
        Rotation.from_rotvec(rng.normal(0.0, tilt, (n, 3)))
        * Rotation.from_euler("X", 180, degrees=True)
    ).as_matrix()
    e = rng.normal(0.0, sigma, (n, 3)) if sigma else np.zeros((n, 3))
    bad = np.asarray(bad, dtype=int)
    if len(bad):
        u = rng.normal(size=(len(bad), 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        e[bad] += u * rng.uniform(*slip, size=(len(bad), 1))
    T = np.zeros((n, 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = pivot + e - R @ tip
    T[:, 3, 3] = 1.0
    return T


@pytest.fixture(scope="session")
def touches():
    """``touches(rng, n, tip=, pivot=, sigma=, tilt=, bad=, slip=)``: (n, 4, 4) flange poses."""
    return _touches


@pytest.fixture(scope="session")
def TIP():
    """The true tip of :func:`touches` in the flange frame (m)."""
    return _TIP.copy()


@pytest.fixture(scope="session")
def PIVOT():
    """The true touched point of :func:`touches` in the base frame (m)."""
    return _PIVOT.copy()
