"""Numpy Jacobians against finite differences of FK, and the relations between frames."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dentical.kinematics.forward import T_base_flange, T_base_tool
from dentical.kinematics.jacobian import (
    fk_and_jacobian,
    jacobian,
    singular_values,
    singularity_report,
)
from dentical.kinematics.robot import meca500_r3
from dentical.kinematics.rotations import euler_xyz_from_matrix, transform_from_pose

ROBOT = meca500_r3()
lo, hi = ROBOT.lower, ROBOT.upper
joints = st.tuples(*[st.floats(float(lo[i]), float(hi[i])) for i in range(6)]).map(np.array)
TOOL = transform_from_pose([0.0799, 0.0001, 0.0779, 0.05, -0.1, 0.3])
H = 1e-6


def fd_geometric(q, T_flange_tool=None):
    """Central differences: linear from positions, angular from vee(Ṙ·Rᵀ), both in base."""
    J = np.zeros((6, 6))
    R0 = T_base_tool(ROBOT, q, T_flange_tool)[:3, :3]
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = H
        Tp = T_base_tool(ROBOT, q + dq, T_flange_tool)
        Tm = T_base_tool(ROBOT, q - dq, T_flange_tool)
        J[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * H)
        W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * H) @ R0.T
        J[3:, i] = [W[2, 1], W[0, 2], W[1, 0]]
    return J


@given(joints)
def test_base_jacobian_matches_finite_differences(q):
    np.testing.assert_allclose(jacobian(ROBOT, q, "base"), fd_geometric(q), atol=1e-8)
    np.testing.assert_allclose(jacobian(ROBOT, q, "base", TOOL), fd_geometric(q, TOOL), atol=1e-8)


@given(joints)
def test_flange_and_tool_are_rotated_base(q):
    T = T_base_flange(ROBOT, q)
    R = T[:3, :3]
    Jb = jacobian(ROBOT, q, "base")
    Jf = jacobian(ROBOT, q, "flange")
    np.testing.assert_allclose(Jf[:3], R.T @ Jb[:3], atol=1e-14)
    np.testing.assert_allclose(Jf[3:], R.T @ Jb[3:], atol=1e-14)
    Tt = T @ TOOL
    Jt = jacobian(ROBOT, q, "tool", TOOL)
    Jbt = jacobian(ROBOT, q, "base", TOOL)
    np.testing.assert_allclose(Jt[:3], Tt[:3, :3].T @ Jbt[:3], atol=1e-14)
    # moving the reference point: v_tool = v_flange + ω × (p_tool − p_flange)
    r = Tt[:3, 3] - T[:3, 3]
    np.testing.assert_allclose(Jbt[:3], Jb[:3] + np.cross(Jb[3:].T, r).T, atol=1e-14)
    # angular rows of Jg0 are simply the joint z axes: the thesis's appendix got these wrong
    np.testing.assert_allclose(np.linalg.norm(Jb[3:], axis=0), 1.0, atol=1e-14)


@given(joints.filter(lambda q: abs(np.cos(euler_xyz_from_matrix(
    T_base_flange(ROBOT, q)[:3, :3])[1])) > 0.05))
def test_analytic_matches_euler_finite_differences(q):
    Ja = jacobian(ROBOT, q, "analytic")
    e0 = euler_xyz_from_matrix(T_base_flange(ROBOT, q)[:3, :3])
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = H
        ep = euler_xyz_from_matrix(T_base_flange(ROBOT, q + dq)[:3, :3])
        em = euler_xyz_from_matrix(T_base_flange(ROBOT, q - dq)[:3, :3])
        d = (ep - em + np.pi) % (2 * np.pi) - np.pi  # unwrap across ±180°
        np.testing.assert_allclose(Ja[3:, i], d / (2 * H), atol=1e-6 / abs(np.cos(e0[1])))


def test_vectorised_equals_single(rng):
    q = ROBOT.random_configurations(30, rng)
    T, J = fk_and_jacobian(ROBOT, q, TOOL, "tool")
    for k in range(30):
        Tk, Jk = fk_and_jacobian(ROBOT, q[k], TOOL, "tool")
        np.testing.assert_allclose(T[k], Tk, atol=1e-15)
        np.testing.assert_allclose(J[k], Jk, atol=1e-15)


def test_sigma_is_frame_invariant_and_unit_free(rng):
    q = ROBOT.random_configurations(10, rng)
    sb = singular_values(jacobian(ROBOT, q, "base"))
    sf = singular_values(jacobian(ROBOT, q, "flange"))
    np.testing.assert_allclose(sb, sf, rtol=1e-10)


@pytest.mark.parametrize(
    "q_deg, name",
    [
        ((10, 20, 30, 40, 0, 60), "wrist"),
        ((10, 20, -np.degrees(np.arctan(60 / 19)), 40, 50, 60), "elbow"),
    ],
)
def test_named_singularities(q_deg, name):
    rep = singularity_report(ROBOT, np.radians(q_deg))
    assert rep.near() == [name]
    assert rep.sigma_min < 1e-6


def test_shoulder_singularity():
    from scipy.optimize import brentq

    from dentical.kinematics.forward import joint_frames

    def wrist_centre_x(q3_deg):
        _, p = joint_frames(ROBOT, np.radians([0, 30, q3_deg, 0, 45, 0]))
        return p[3, 0]  # with q1 = 0 the arm lies in the x–z plane: x is the signed offset

    q3 = brentq(wrist_centre_x, -135, 70)
    rep = singularity_report(ROBOT, np.radians([0, 30, q3, 0, 45, 0]))
    assert rep.shoulder_mm < 1e-6
    assert rep.near() == ["shoulder"]
    assert rep.sigma_min < 1e-6


def test_regular_configuration_has_no_names():
    rep = singularity_report(ROBOT, np.radians([10, 20, 30, 40, 50, 60]))
    assert rep.near() == []
    assert rep.sigma_min > 0.1


def test_singularity_names_need_the_meca500_structure():
    """A 6R arm whose wrist axes do not meet gets no wrist/elbow/shoulder names, only σ."""
    from dentical.kinematics.jacobian import has_meca500_structure
    from dentical.kinematics.robot import MECA500_DH_MM_DEG, SerialRobot

    rows = np.array(MECA500_DH_MM_DEG, dtype=float)
    rows[4, 2] = 15.0  # d5 = 15 mm: axis 5 no longer passes through the wrist centre
    odd = SerialRobot.from_dh("offset wrist", rows * [np.pi / 180, 1e-3, 1e-3, np.pi / 180])
    assert has_meca500_structure(ROBOT) and not has_meca500_structure(odd)
    rows_elbow = np.array(MECA500_DH_MM_DEG, dtype=float)
    rows_elbow[2, 2] = 20.0  # d3 = 20 mm: the forearm is offset along the elbow axis
    shifted = SerialRobot.from_dh("offset elbow", rows_elbow * [np.pi / 180, 1e-3, 1e-3, np.pi / 180])
    assert not has_meca500_structure(shifted)
    rep = singularity_report(odd, np.radians([10, 20, 30, 40, 0, 60]))
    assert np.isnan(rep.wrist_deg) and rep.near() == []
    assert rep.sigma_min > 0
