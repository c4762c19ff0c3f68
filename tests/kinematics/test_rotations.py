"""dentical.kinematics.rotations: Euler angles, URDF rpy, rotation vectors and angles against
independent formulas (scipy, Pinocchio, Rodrigues), and their round trips."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dentical.kinematics.rotations import (
    angle_between_rotations,
    angle_between_vectors,
    direction_from_euler_xy,
    euler_rate_matrix,
    euler_rate_matrix_inverse,
    euler_xy_from_direction,
    euler_xyz_from_matrix,
    invert_transform,
    matrix_from_euler_xyz,
    matrix_from_rotvec,
    matrix_from_urdf_rpy,
    matrix_from_z_axis,
    pose_from_transform,
    rotation_angle,
    rotvec_from_matrix,
    skew,
    transform_from,
    transform_from_pose,
    urdf_rpy_from_matrix,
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


# --- the helpers that used to be scattered over the package -----------------------------------

unit3 = vec3.filter(lambda v: np.linalg.norm(v) > 1e-3).map(lambda v: v / np.linalg.norm(v))


def _rx(t):
    return np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])


def _ry(t):
    return np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])


def _rz(t):
    return np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])


def _rodrigues(k, theta):
    """Independent formula: I + sin θ·[k]× + (1 − cos θ)·[k]×², for a unit axis k."""
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * (K @ K)


def test_all_lists_every_public_function():
    import inspect

    from dentical.kinematics import rotations

    public = {n for n, f in inspect.getmembers(rotations, inspect.isfunction)
              if not n.startswith("_") and f.__module__ == rotations.__name__}
    assert public | {"GIMBAL_EPS"} == set(rotations.__all__)


@given(unit3, st.floats(-np.pi, np.pi, allow_nan=False))
def test_matrix_from_rotvec_is_rodrigues(k, theta):
    np.testing.assert_allclose(matrix_from_rotvec(theta * k), _rodrigues(k, theta), atol=1e-15)


@given(unit3, st.floats(0, np.pi - 1e-6, allow_nan=False))
def test_rotvec_round_trip(k, theta):
    w = theta * k
    np.testing.assert_allclose(rotvec_from_matrix(_rodrigues(k, theta)), w, atol=2e-15)


@given(unit3, st.floats(1e-12, 1e-3))
def test_rotvec_of_small_rotations_keeps_its_digits(k, theta):
    """Finite differences take the log of rotations of ~1e-6 rad: relative accuracy counts."""
    w = rotvec_from_matrix(_rodrigues(k, theta))
    np.testing.assert_allclose(w, theta * k, rtol=1e-9, atol=1e-20)


@given(unit3, st.floats(0, 1e-6))
def test_rotvec_near_a_half_turn(k, eps):
    R = _rodrigues(k, np.pi - eps)
    w = rotvec_from_matrix(R)
    assert np.linalg.norm(w) == pytest.approx(np.pi - eps, abs=1e-9)
    np.testing.assert_allclose(matrix_from_rotvec(w), R, atol=1e-12)


def test_rotvec_batches_keep_their_shape():
    w = np.random.default_rng(2).normal(size=(4, 5, 3))
    R = matrix_from_rotvec(w)
    assert R.shape == (4, 5, 3, 3)
    assert rotvec_from_matrix(R).shape == (4, 5, 3)
    np.testing.assert_allclose(matrix_from_rotvec(rotvec_from_matrix(R)), R, atol=1e-14)


@given(angle, half, angle)
def test_urdf_rpy_is_fixed_axis_and_matches_pinocchio(r, p, y):
    import pinocchio as pin

    R = matrix_from_urdf_rpy([r, p, y])
    np.testing.assert_allclose(R, _rz(y) @ _ry(p) @ _rx(r), atol=1e-15)
    np.testing.assert_allclose(R, pin.rpy.rpyToMatrix(r, p, y), atol=1e-14)


@given(angle, st.floats(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3), angle)
def test_urdf_rpy_round_trip_regular(r, p, y):
    rpy = urdf_rpy_from_matrix(matrix_from_urdf_rpy([r, p, y]))
    # the same angles (up to the ±π boundary) away from gimbal lock
    d = np.remainder(rpy - [r, p, y] + np.pi, 2 * np.pi) - np.pi
    np.testing.assert_allclose(d, 0.0, atol=1e-9)
    assert -np.pi < rpy[0] <= np.pi and -np.pi < rpy[2] <= np.pi


@given(angle, st.sampled_from([-1.0, 1.0]), st.floats(0, 1e-3), angle)
def test_urdf_rpy_round_trip_near_gimbal_lock(r, sign, eps, y):
    """DH twists of 90° put URDF origins at pitch ±90°: the angles must still rebuild R."""
    R = matrix_from_urdf_rpy([r, sign * (np.pi / 2 - eps), y])
    rpy = urdf_rpy_from_matrix(R)
    np.testing.assert_allclose(matrix_from_urdf_rpy(rpy), R, atol=5e-14)
    assert abs(rpy[1]) <= np.pi / 2


def test_urdf_rpy_conventions():
    np.testing.assert_array_equal(urdf_rpy_from_matrix(np.eye(3)), [0.0, 0.0, 0.0])
    np.testing.assert_allclose(urdf_rpy_from_matrix(np.diag([-1.0, -1.0, 1.0])), [0, 0, np.pi])
    np.testing.assert_allclose(urdf_rpy_from_matrix(np.diag([1.0, -1.0, -1.0])), [np.pi, 0, 0])
    # at pitch = ±90° only roll ∓ yaw is defined: roll is 0
    rpy = urdf_rpy_from_matrix(matrix_from_urdf_rpy([0.3, np.pi / 2, 0.5]))
    np.testing.assert_allclose(rpy, [0.0, np.pi / 2, 0.2], atol=1e-12)
    e = np.random.default_rng(3).uniform(-1, 1, (2, 7, 3))
    assert urdf_rpy_from_matrix(matrix_from_urdf_rpy(e)).shape == (2, 7, 3)


@given(vec3.filter(lambda v: np.linalg.norm(v) > 1e-3))
@example(np.array([0.0, 1e-12, -0.5]))  # within 1e-12 of −z: broke a shortest-arc formula
@example(np.array([0.0, 0.0, 2.0]))
@example(np.array([-3.0, 0.0, 0.0]))
def test_matrix_from_z_axis(axis):
    R = matrix_from_z_axis(axis)
    np.testing.assert_allclose(R @ [0, 0, 1], axis / np.linalg.norm(axis), atol=1e-15)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-15)
    if axis[0] == axis[1] == 0 and axis[2] > 0:
        np.testing.assert_array_equal(R, np.eye(3))


@given(st.floats(0, np.pi, allow_nan=False), unit3, st.floats(1e-3, 1e3), st.floats(1e-3, 1e3))
def test_angle_between_vectors(theta, k, a, b):
    # u ⟂ k, and v = u turned by θ about k: the angle is θ whatever the lengths
    u = np.cross(k, [1.0, 0, 0] if abs(k[0]) < 0.9 else [0, 1.0, 0])
    v = _rodrigues(k, theta) @ u
    assert angle_between_vectors(a * u, b * v) == pytest.approx(theta, abs=1e-14)
    assert angle_between_vectors(b * v, a * u) == angle_between_vectors(a * u, b * v)


def test_angle_between_vectors_is_accurate_where_arccos_is_not():
    u, v = np.array([1.0, 0, 0]), np.array([1.0, 1e-9, 0])
    assert angle_between_vectors(u, v) == pytest.approx(1e-9, rel=1e-12)
    assert angle_between_vectors(u, -v) == pytest.approx(np.pi - 1e-9, rel=1e-15)
    uu = np.random.default_rng(4).normal(size=(5, 3))
    assert angle_between_vectors(uu, uu[0]).shape == (5,)


@given(angle, half, angle, unit3, st.floats(0, np.pi, allow_nan=False))
def test_angle_between_rotations(a, b, g, k, theta):
    R = matrix_from_euler_xyz([a, b, g])
    S = R @ _rodrigues(k, theta)
    assert angle_between_rotations(R, S) == pytest.approx(theta, abs=1e-7)
    assert angle_between_rotations(S, R) == pytest.approx(angle_between_rotations(R, S), abs=1e-12)
    assert angle_between_rotations(R, R) == pytest.approx(0.0, abs=1e-15)


def test_transform_from_broadcasts():
    R = matrix_from_euler_xyz(np.random.default_rng(5).uniform(-1, 1, (4, 3)))
    T = transform_from(R, [0.1, 0.2, 0.3])
    assert T.shape == (4, 4, 4)
    np.testing.assert_array_equal(T[:, 3], [[0, 0, 0, 1.0]] * 4)
    np.testing.assert_array_equal(T[:, :3, 3], [[0.1, 0.2, 0.3]] * 4)
    np.testing.assert_allclose(invert_transform(T) @ T, np.broadcast_to(np.eye(4), T.shape), atol=1e-15)


@given(angle, st.sampled_from([-1.0, 1.0]), st.floats(1e-9, 1e-7), angle)
def test_euler_rebuilds_where_scipy_sees_gimbal_lock(a, sign, eps, g):
    """The reason euler_xyz_from_matrix is not scipy's as_euler('XYZ') (see its docstring)."""
    R = matrix_from_euler_xyz([a, sign * (np.pi / 2 - eps), g])
    np.testing.assert_allclose(matrix_from_euler_xyz(euler_xyz_from_matrix(R)), R, atol=5e-15)


@given(st.floats(-np.pi, np.pi, allow_nan=False), half)
def test_direction_from_euler_xy_is_the_z_column(a, b):
    d = direction_from_euler_xy([a, b])
    np.testing.assert_allclose(d, (_rx(a) @ _ry(b))[:, 2], atol=1e-15)
    np.testing.assert_allclose(d, matrix_from_euler_xyz([a, b, 0.7])[:, 2], atol=1e-15)


@given(vec3.filter(lambda v: np.linalg.norm(v) > 1e-3))
@example(np.array([0.0, 0.0, -1.0]))  # α = +180°, not −180°
@example(np.array([0.0, -0.0, -2.0]))
@example(np.array([1.0, 0.0, 0.0]))  # β = 90°: α = 0 by convention
@example(np.array([-1.0, 1e-17, 0.0]))
def test_euler_xy_from_direction_round_trip(d):
    e = euler_xy_from_direction(d)
    np.testing.assert_allclose(direction_from_euler_xy(e), d / np.linalg.norm(d), atol=1e-15)
    assert -np.pi < e[0] <= np.pi and -np.pi / 2 <= e[1] <= np.pi / 2
    if d[1] == d[2] == 0:
        assert e[0] == 0.0
    assert euler_xy_from_direction(np.tile(d, (2, 3, 1))).shape == (2, 3, 2)
