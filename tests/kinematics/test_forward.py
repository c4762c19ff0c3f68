"""Numpy FK: docs/kinematics.md#test-vectors, an independent textbook DH product, vectorisation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dentical.kinematics.forward import T_base_flange, T_base_tool, joint_frames
from dentical.kinematics.robot import MECA500_DH_MM_DEG, SerialRobot, meca500_r3
from dentical.kinematics.rotations import euler_xyz_from_matrix, transform_from_pose

ROBOT = meca500_r3()
lo, hi = ROBOT.lower, ROBOT.upper
joints = st.tuples(*[st.floats(float(lo[i]), float(hi[i])) for i in range(6)]).map(np.array)


def craig_link(alpha, a, d, theta):
    """Craig's modified-DH link transform, written out as in the textbook (eq 3.6)."""
    ca, sa, ct, st_ = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array(
        [
            [ct, -st_, 0, a],
            [st_ * ca, ct * ca, -sa, -sa * d],
            [st_ * sa, ct * sa, ca, ca * d],
            [0, 0, 0, 1],
        ]
    )


def reference_fk(q):
    T = np.eye(4)
    for (al, a, d, off), qi in zip(MECA500_DH_MM_DEG, q):
        T = T @ craig_link(np.radians(al), a * 1e-3, d * 1e-3, qi + np.radians(off))
    return T


def test_zero_pose_test_vector():
    T = T_base_flange(ROBOT, np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [0.190, 0.0, 0.308], atol=1e-15)
    np.testing.assert_allclose(np.degrees(euler_xyz_from_matrix(T[:3, :3])), [0, 90, 0], atol=1e-12)


def test_q5_90_points_flange_z_down():
    T = T_base_flange(ROBOT, np.radians([0, 0, 0, 0, 90, 0]))
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-15)
    # the wrist centre stays at (120, 0, 308) mm; the flange is 70 mm below it
    np.testing.assert_allclose(T[:3, 3], [0.120, 0, 0.308 - 0.070], atol=1e-15)


def _rx(t):
    return Rotation.from_euler("x", t).as_matrix()  # scipy: independent of dentical's rotations


def _ry(t):
    return Rotation.from_euler("y", t).as_matrix()


def _rz(t):
    return Rotation.from_euler("z", t).as_matrix()


def meca500_geometric_fk(q):
    """The Meca500 from its drawing, without any DH table (mm, rad).

    At q = 0 the arm stands up: shoulder (J2) 135 mm above the base, upper arm 135 mm up,
    forearm 38 mm up and 120 mm forward to the wrist centre, flange 70 mm further along +x.
    J1 turns about base z, J2 and J3 about y, J4 and J6 about the forearm (x at q = 0), J5
    about y. So R = Rz(q1)·Ry(q2 + q3)·Rx(q4)·Ry(q5)·Rx(q6)·R0 with R0 = Ry(90°)
    (docs/kinematics.md#test-vectors: (α, β, γ) = (0, 90, 0)° at q = 0), and the flange is
    70 mm along its own z from the wrist centre.
    """
    q1, q2, q3, q4, q5, q6 = q
    elbow = np.array([0, 0, 135.0]) + _ry(q2) @ [0, 0, 135.0]
    wc = elbow + _ry(q2 + q3) @ [120.0, 0, 38.0]
    R = _rz(q1) @ _ry(q2 + q3) @ _rx(q4) @ _ry(q5) @ _rx(q6) @ _ry(np.pi / 2)
    p = _rz(q1) @ wc + 70.0 * R[:, 2]
    return R, p


@given(joints)
def test_matches_geometric_closed_form(q):
    """FK against the drawing: generalises docs/kinematics.md#test-vectors to every q."""
    R, p_mm = meca500_geometric_fk(q)
    T = T_base_flange(ROBOT, q)
    np.testing.assert_allclose(T[:3, 3], p_mm * 1e-3, atol=1e-15)
    np.testing.assert_allclose(T[:3, :3], R, atol=1e-15)


def test_geometric_closed_form_reproduces_test_vectors():
    R, p = meca500_geometric_fk(np.zeros(6))
    np.testing.assert_allclose(p, [190, 0, 308], atol=1e-12)
    np.testing.assert_allclose(np.degrees(euler_xyz_from_matrix(R)), [0, 90, 0], atol=1e-12)
    R, _ = meca500_geometric_fk(np.radians([0, 0, 0, 0, 90, 0]))
    np.testing.assert_allclose(R[:, 2], [0, 0, -1], atol=1e-15)


@given(joints)
def test_matches_textbook_dh_product(q):
    np.testing.assert_allclose(T_base_flange(ROBOT, q), reference_fk(q), atol=1e-15)


def test_vectorised_equals_loop(rng):
    q = ROBOT.random_configurations(50, rng).reshape(5, 10, 6)
    T = T_base_flange(ROBOT, q)
    assert T.shape == (5, 10, 4, 4)
    for idx in np.ndindex(5, 10):
        np.testing.assert_allclose(T[idx], reference_fk(q[idx]), atol=1e-15)


@given(joints, st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3),
       st.lists(st.floats(-3, 3), min_size=3, max_size=3))
def test_tool_frame_is_flange_times_trf(q, p, e):
    T_flange_tool = transform_from_pose(np.r_[p, e])
    np.testing.assert_allclose(T_base_tool(ROBOT, q, T_flange_tool), reference_fk(q) @ T_flange_tool,
                               atol=1e-14)


def test_joint_frames_axes_are_unit_and_last_is_flange(rng):
    q = ROBOT.random_configurations(20, rng)
    R, p = joint_frames(ROBOT, q)
    np.testing.assert_allclose(np.linalg.norm(R[..., 2], axis=-1), 1.0, atol=1e-14)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-14)
    T = T_base_flange(ROBOT, q)
    np.testing.assert_allclose(R[:, -1], T[:, :3, :3], atol=1e-15)


def test_wrong_joint_count_is_rejected():
    with pytest.raises(ValueError, match="expected 6 joint values"):
        T_base_flange(ROBOT, np.zeros(5))


def test_planar_2r_closed_form(rng):
    l1, l2 = 0.3, 0.2
    robot = SerialRobot.from_dh("2R", [[0, 0, 0, 0], [0, l1, 0, 0]])
    robot = SerialRobot(
        name="2R", fixed=robot.fixed, offsets=robot.offsets, lower=robot.lower,
        upper=robot.upper, vmax=robot.vmax, T_last_flange=transform_from_pose([l2, 0, 0, 0, 0, 0]),
    )
    q = rng.uniform(-np.pi, np.pi, (100, 2))
    T = T_base_flange(robot, q)
    x = l1 * np.cos(q[:, 0]) + l2 * np.cos(q.sum(1))
    y = l1 * np.sin(q[:, 0]) + l2 * np.sin(q.sum(1))
    np.testing.assert_allclose(T[:, 0, 3], x, atol=1e-15)
    np.testing.assert_allclose(T[:, 1, 3], y, atol=1e-15)


def test_limits(meca500):
    assert meca500.limit_violations(np.radians([176, 0, 0, 0, 0, 0]))[0][0] == 1
    assert meca500.limit_violations(np.zeros(6)) == []
    assert np.all(meca500.within_limits(meca500.random_configurations(100, np.random.default_rng(0))))
    np.testing.assert_allclose(np.degrees(meca500.vmax), [150, 150, 180, 300, 300, 500])
