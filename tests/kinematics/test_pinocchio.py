"""Pinocchio model against the numpy kinematics and the facts of docs/kinematics.md#jacobians."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dentical.io.units import DEG, MM
from dentical.kinematics.forward import T_flange_tool_from_trf
from dentical.kinematics.jacobian import fk_and_jacobian
from dentical.kinematics.pinocchio_model import PinocchioKinematics, build_pinocchio_model
from dentical.kinematics.robot import meca500_r3
from dentical.kinematics.rotations import euler_xyz_from_matrix

ROBOT = meca500_r3()
unit = st.floats(0.0, 1.0, allow_nan=False)
configs = st.lists(unit, min_size=6, max_size=6).map(
    lambda u: ROBOT.lower + np.array(u) * (ROBOT.upper - ROBOT.lower)
)
trfs = st.tuples(
    st.lists(st.floats(-150, 150), min_size=3, max_size=3),
    st.lists(st.floats(-180, 180), min_size=3, max_size=3),
).map(lambda t: T_flange_tool_from_trf(np.concatenate([np.array(t[0]) * MM, np.array(t[1]) * DEG])))


@settings(max_examples=60, deadline=None)
@given(configs, trfs)
def test_pinocchio_matches_numpy(q, T_flange_tool):
    pk = PinocchioKinematics(ROBOT, T_flange_tool)
    for frame, ref, np_frame, tool in (
        ("tool", None, "tool", T_flange_tool),
        ("tool", "base", "base", T_flange_tool),
        ("flange", None, "flange", None),
        ("flange", "base", "base", None),
    ):
        T, J = pk.fk_jacobian(q, frame, ref)
        Tn, Jn = fk_and_jacobian(ROBOT, q, tool, np_frame)
        np.testing.assert_allclose(T, Tn, atol=1e-14, err_msg=f"{frame} {ref}")
        np.testing.assert_allclose(J, Jn, atol=1e-14, err_msg=f"{frame} {ref}")


@settings(max_examples=30, deadline=None)
@given(configs)
def test_world_jacobian_is_jg0_plus_p_cross_omega(q):
    """docs/kinematics.md#jacobians: Pinocchio WORLD linear part = Jg0's + p × ω (not a thesis Jacobian)."""
    pk = PinocchioKinematics(ROBOT)
    T, Jw = pk.fk_jacobian(q, "flange", "world")
    _, J0 = pk.fk_jacobian(q, "flange", "base")
    p = T[:3, 3]
    np.testing.assert_allclose(Jw[3:], J0[3:], atol=1e-15)
    np.testing.assert_allclose(Jw[:3], J0[:3] + np.cross(p, J0[3:].T).T, atol=1e-14)


def test_zero_pose_reference_vector():
    T, _ = PinocchioKinematics(ROBOT).fk_jacobian(np.zeros(6), "flange")
    np.testing.assert_allclose(T[:3, 3], [0.190, 0.0, 0.308], atol=1e-15)
    np.testing.assert_allclose(np.degrees(euler_xyz_from_matrix(T[:3, :3])), [0, 90, 0], atol=1e-9)
    T, _ = PinocchioKinematics(ROBOT).fk_jacobian(np.radians([0, 0, 0, 0, 90, 0]), "flange")
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-15)  # flange z straight down


def test_model_frames_and_limits():
    T_flange_tool = T_flange_tool_from_trf([0.0, 0.0, 0.1, 0.0, 0.0, 0.0])
    model, data = build_pinocchio_model(ROBOT, T_flange_tool)
    assert model.nq == 6 and model.existFrame("flange") and model.existFrame("tool")
    # Pinocchio's configuration is θ = q + offset (joint 2: −90°, joint 6: +180°)
    np.testing.assert_allclose(model.lowerPositionLimit, ROBOT.lower + ROBOT.offsets)
    np.testing.assert_allclose(model.upperPositionLimit[1], math.radians(0.0))
    np.testing.assert_allclose(model.velocityLimit, ROBOT.vmax)
    pin.framesForwardKinematics(model, data, ROBOT.offsets)  # q = 0
    tool = data.oMf[model.getFrameId("tool")].translation
    flange = data.oMf[model.getFrameId("flange")]
    # the flange z points along base +x at q = 0 ((α, β, γ) = (0, 90, 0)°): the tool is 100 mm out
    np.testing.assert_allclose(tool, flange.translation + [0.1, 0, 0], atol=1e-15)


def test_batch_equals_single():
    pk = PinocchioKinematics(ROBOT)
    q = ROBOT.random_configurations(20, np.random.default_rng(5))
    T, J = pk.batch(q, "flange", "base")
    for k in (0, 7, 19):
        Tk, Jk = pk.fk_jacobian(q[k], "flange", "base")
        np.testing.assert_array_equal(T[k], Tk)
        np.testing.assert_array_equal(J[k], Jk)


def test_fk_jacobian_returns_fresh_arrays():
    """The control loop may keep results: a later call must not overwrite them."""
    pk = PinocchioKinematics(ROBOT)
    T1, J1 = pk.fk_jacobian(np.zeros(6))
    T1c, J1c = T1.copy(), J1.copy()
    pk.fk_jacobian(np.full(6, 0.3))
    np.testing.assert_array_equal(T1, T1c)
    np.testing.assert_array_equal(J1, J1c)


def test_unknown_frame():
    with pytest.raises(KeyError):
        PinocchioKinematics(ROBOT).fk_jacobian(np.zeros(6), "elbow")


def test_one_joint_arm():
    """Pinocchio returns a (6,) Jacobian for one joint; ours stays (6, n)."""
    from dentical.kinematics.robot import SerialRobot

    robot = SerialRobot.from_dh("one", [[0.0, 0.0, 0.1, 0.0]])
    T_flange_tool = T_flange_tool_from_trf([0.05, 0.0, 0.02, 0.0, 0.3, 0.0])
    pk = PinocchioKinematics(robot, T_flange_tool)
    q = np.array([[0.7], [-1.2]])
    T, J = pk.batch(q, "tool", "base")
    assert J.shape == (2, 6, 1)
    Tn, Jn = fk_and_jacobian(robot, q, T_flange_tool, "base")
    np.testing.assert_allclose(T, Tn, atol=1e-15)
    np.testing.assert_allclose(J, Jn, atol=1e-15)
