"""Mobile-XYZ Euler angles against scipy's 'XYZ', and their round trips."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dentical.kinematics.rotations import (
    euler_rate_matrix,
    euler_rate_matrix_inverse,
    euler_xyz_from_matrix,
    invert_transform,
    matrix_from_euler_xyz,
    pose_from_transform,
    rotation_angle,
    skew,
    transform_from_pose,
)

angle = st.floats(-np.pi, np.pi, allow_nan=False)
half = st.floats(-np.pi / 2, np.pi / 2, allow_nan=False)
vec3 = st.lists(st.floats(-10, 10, allow_nan=False), min_size=3, max_size=3).map(np.array)


@given(angle, half, angle)
def test_matrix_matches_scipy_intrinsic_xyz(a, b, g):
    expected = Rotation.from_euler("XYZ", [a, b, g]).as_matrix()
    np.testing.assert_allclose(matrix_from_euler_xyz([a, b, g]), expected, atol=1e-14)


def test_matrix_is_rx_ry_rz_product():
    a, b, g = 0.3, -0.7, 1.9

    def rx(t):
        return np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])

    def ry(t):
        return np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])

    def rz(t):
        return np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])

    np.testing.assert_allclose(matrix_from_euler_xyz([a, b, g]), rx(a) @ ry(b) @ rz(g), atol=1e-15)
    # lower-case 'xyz' (extrinsic) is a different convention: make sure we are not it
    assert not np.allclose(Rotation.from_euler("xyz", [a, b, g]).as_matrix(), rx(a) @ ry(b) @ rz(g))


@given(angle, st.floats(-np.pi / 2 + 1e-6, np.pi / 2 - 1e-6), angle)
def test_round_trip_regular(a, b, g):
    R = matrix_from_euler_xyz([a, b, g])
    e = euler_xyz_from_matrix(R)
    np.testing.assert_allclose(matrix_from_euler_xyz(e), R, atol=1e-13)
    assert abs(e[1] - b) < 1e-9


@given(angle, st.sampled_from([-1.0, 1.0]), st.floats(0, 1e-3), angle)
def test_round_trip_near_gimbal_lock(a, sign, eps, g):
    b = sign * (np.pi / 2 - eps)
    R = matrix_from_euler_xyz([a, b, g])
    e = euler_xyz_from_matrix(R)
    # the angles may differ (only α ± γ is defined there) but the rotation must not
    np.testing.assert_allclose(matrix_from_euler_xyz(e), R, atol=1e-13)


def test_gimbal_lock_convention_alpha_zero():
    R = matrix_from_euler_xyz([0.4, np.pi / 2, 0.3])
    e = euler_xyz_from_matrix(R)
    np.testing.assert_allclose(e, [0.0, np.pi / 2, 0.7], atol=1e-12)
    R = matrix_from_euler_xyz([0.4, -np.pi / 2, 0.3])
    np.testing.assert_allclose(euler_xyz_from_matrix(R), [0.0, -np.pi / 2, -0.1], atol=1e-12)


def test_boundary_reported_as_plus_180():
    e = euler_xyz_from_matrix(np.diag([-1.0, 1.0, -1.0]))
    np.testing.assert_allclose(e, [np.pi, 0.0, np.pi])


def test_vectorised_shapes():
    e = np.random.default_rng(1).uniform(-1, 1, (4, 5, 3))
    R = matrix_from_euler_xyz(e)
    assert R.shape == (4, 5, 3, 3)
    np.testing.assert_allclose(euler_xyz_from_matrix(R), e, atol=1e-12)


@given(vec3, angle, half, angle)
def test_transform_round_trip_and_inverse(p, a, b, g):
    pose = np.r_[p, a, b, g]
    T = transform_from_pose(pose)
    np.testing.assert_allclose(transform_from_pose(pose_from_transform(T)), T, atol=1e-9)
    np.testing.assert_allclose(invert_transform(T) @ T, np.eye(4), atol=1e-12)


@given(vec3, vec3)
def test_skew_is_cross(u, v):
    np.testing.assert_allclose(skew(u) @ v, np.cross(u, v), atol=1e-12)


@given(st.floats(0, np.pi, allow_nan=False), vec3.filter(lambda v: np.linalg.norm(v) > 1e-3))
def test_rotation_angle(theta, axis):
    R = Rotation.from_rotvec(theta * axis / np.linalg.norm(axis)).as_matrix()
    assert rotation_angle(R) == pytest.approx(theta, abs=1e-7)


@given(angle, st.floats(-1.5, 1.5), angle)
def test_euler_rate_matrix_against_finite_differences(a, b, g):
    # ω from dR/dt for a unit rate of each angle: [ω]× = Ṙ·Rᵀ (ω in the base frame)
    e = np.array([a, b, g])
    E = euler_rate_matrix(e)
    h = 1e-6
    for k in range(3):
        de = np.zeros(3)
        de[k] = h
        Rdot = (matrix_from_euler_xyz(e + de) - matrix_from_euler_xyz(e - de)) / (2 * h)
        W = Rdot @ matrix_from_euler_xyz(e).T
        np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], E[:, k], atol=1e-8)
    np.testing.assert_allclose(euler_rate_matrix_inverse(e) @ E, np.eye(3), atol=1e-9)
