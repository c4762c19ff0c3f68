"""Tool twist → joint velocities (control.velocity): DLS and each clamp on its own."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dentical.control.velocity import (
    LAMBDA_MAX,
    SIGMA_0,
    MapperParams,
    VelocityMapper,
    damping_for,
    dls_joint_velocities,
)
from dentical.errors import InputError
from dentical.io.units import DEG
from dentical.kinematics.jacobian import fk_and_jacobian, singular_values
from dentical.kinematics.robot import SerialRobot

Q0 = np.array([0.1, 0.2, -0.3, 0.4, 0.5, 0.2])  # a regular configuration (σ_min ≈ 0.13)
INF = math.inf


def free(**change) -> MapperParams:
    """A mapper with no clamp at all (so one clamp at a time can be switched on)."""
    p = MapperParams(qdot_max=(1e9,) * 6, qddot_max=(INF,) * 6, lower=(-INF,) * 6,
                     upper=(INF,) * 6, margin=0.0)
    return dataclasses.replace(p, **change)


def scaled_norm(twist):
    x = np.array(twist, dtype=float)
    x[:3] /= 0.1
    return float(np.linalg.norm(x))


@pytest.fixture(scope="module")
def regular(meca500, T_flange_tool):
    """Random configurations with σ_min ≥ σ₀: no damping. (T, J) batches."""
    q = meca500.random_configurations(400, np.random.default_rng(7), margin=10 * DEG)
    T, J = fk_and_jacobian(meca500, q, T_flange_tool, frame="tool")
    keep = singular_values(J)[:, -1] > 1.2 * SIGMA_0
    return q[keep], T[keep], J[keep]


# --- DLS ---------------------------------------------------------------------------------------


def test_damping_schedule():
    assert damping_for(SIGMA_0) == 0.0 and damping_for(1.0) == 0.0
    assert damping_for(0.0) == LAMBDA_MAX
    s = np.linspace(0, SIGMA_0, 101)
    lam = np.array([damping_for(x) for x in s])
    assert np.all(np.diff(lam) <= 0)  # rises as σ_min falls
    assert damping_for(SIGMA_0 * (1 - 1e-12)) ** 2 < 1e-11 * LAMBDA_MAX**2  # continuous at σ₀
    np.testing.assert_allclose(lam**2, LAMBDA_MAX**2 * (1 - (s / SIGMA_0) ** 2), atol=1e-16)


def test_dls_is_the_plain_inverse_away_from_singularities(regular, rng):
    q, T, J = regular
    assert len(q) > 100
    x = rng.normal(size=(len(q), 6)) * np.array([0.02] * 3 + [0.2] * 3)
    ref = np.linalg.solve(J, x[..., None])[..., 0]
    np.testing.assert_allclose(dls_joint_velocities(J, x, 0.0), ref, rtol=1e-9, atol=1e-12)
    mapper = VelocityMapper(free())
    for i in range(0, len(q), 7):
        mapper.reset()
        qd, flags = mapper.step(q[i], J[i], tuple(x[i]), 1e-3)
        np.testing.assert_allclose(qd, ref[i], rtol=1e-9, atol=1e-12)
        assert not any(flags[:7])
        assert flags.sigma_min == pytest.approx(singular_values(J[i])[-1], rel=1e-12)


def test_dls_formula_and_length_scaling(regular, rng):
    _, _, J = regular
    J = J[0]
    x = rng.normal(size=6)
    lam = 0.03
    textbook = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(6), x)
    np.testing.assert_allclose(dls_joint_velocities(J, x, lam, length=1.0), textbook, rtol=1e-12)
    S = np.diag([10.0] * 3 + [1.0] * 3)
    Js = S @ J
    scaled = Js.T @ np.linalg.solve(Js @ Js.T + lam**2 * np.eye(6), S @ x)
    np.testing.assert_allclose(dls_joint_velocities(J, x, lam), scaled, rtol=1e-12)
    # the SVD path of the mapper agrees with the solve path
    mapper = VelocityMapper(free(sigma_0=10.0, lam_max=lam))  # always damped
    qd, flags = mapper.step(np.zeros(6), J, tuple(x), 1e-3)
    assert flags.damped and 0 < flags.lam < lam
    np.testing.assert_allclose(qd, dls_joint_velocities(J, x, flags.lam), rtol=1e-10)


@pytest.mark.parametrize("q5_deg", [0.0, 1e-6, 0.01, 0.5, 2.0, 5.0, 9.9])
def test_bounded_at_the_wrist_singularity(meca500, T_flange_tool, q5_deg):
    q = Q0.copy()
    q[4] = q5_deg * DEG
    T, J = fk_and_jacobian(meca500, q, T_flange_tool, frame="tool")
    twist = (0.02, -0.01, 0.03, 0.1, -0.2, 0.05)
    qd, flags = VelocityMapper(free()).step(q, J, twist, 1e-3)
    assert flags.damped and np.all(np.isfinite(qd))
    # λ_max = σ₀ bounds every direction's gain by 1/σ₀
    assert np.linalg.norm(qd) <= scaled_norm(twist) / SIGMA_0 * (1 + 1e-9)
    if q5_deg == 0.0:
        assert flags.lam == pytest.approx(LAMBDA_MAX)
        assert np.linalg.norm(np.linalg.pinv(J, rcond=1e-20) @ twist) > 1e6  # what DLS avoids


@given(seed=st.integers(0, 2**31 - 1), near_wrist=st.booleans())
def test_gain_never_exceeds_one_over_sigma0(meca500, T_flange_tool, seed, near_wrist):
    rng = np.random.default_rng(seed)
    q = meca500.random_configurations(1, rng)[0]
    if near_wrist:
        q[4] = rng.uniform(-3, 3) * DEG
    _, J = fk_and_jacobian(meca500, q, T_flange_tool, frame="tool")
    twist = tuple(rng.normal(size=6) * np.array([0.05] * 3 + [0.5] * 3))
    qd, _ = VelocityMapper(free()).step(q, J, twist, 1e-3)
    assert np.linalg.norm(qd) <= scaled_norm(twist) / SIGMA_0 * (1 + 1e-9)


# --- each clamp alone --------------------------------------------------------------------------


def test_velocity_clamp_keeps_the_direction(meca500, T_flange_tool):
    T, J = fk_and_jacobian(meca500, Q0, T_flange_tool, frame="tool")
    qmax = tuple(0.5 * meca500.vmax)
    twist = (0.5, 0.2, -0.3, 1.0, 0.0, 2.0)  # far too fast
    qd, flags = VelocityMapper(free(qdot_max=qmax)).step(Q0, J, twist, 1e-3)
    ref = np.linalg.solve(J, twist)
    ratio = np.array(qd) / ref
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-12)
    assert 0 < ratio[0] < 1
    assert np.max(np.abs(qd) / qmax) == pytest.approx(1.0, rel=1e-12)
    assert flags.velocity and not (flags.accel or flags.joint_limit or flags.box)


def test_default_speed_clamp_is_half_of_movejointsvel(meca500):
    p = MapperParams.for_robot(meca500)
    np.testing.assert_allclose(np.degrees(p.qdot_max), [75, 75, 90, 150, 150, 250])
    np.testing.assert_allclose(p.qddot_max, np.array(p.qdot_max) / 0.1)
    assert p.margin == pytest.approx(5 * DEG) and p.box is None


def test_acceleration_limit_caps_the_change_per_tick(meca500, T_flange_tool):
    T, J = fk_and_jacobian(meca500, Q0, T_flange_tool, frame="tool")
    amax = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    dt = 1e-3
    mapper = VelocityMapper(free(qddot_max=amax))
    twist = (0.05, 0.0, 0.02, 0.0, 0.3, 0.0)
    target = np.linalg.solve(J, twist)
    prev = np.zeros(6)
    accelerating = 0
    for _ in range(2000):
        qd, flags = mapper.step(Q0, J, twist, dt)
        d = np.array(qd) - prev
        assert np.all(np.abs(d) <= np.array(amax) * dt * (1 + 1e-12))
        if flags.accel:
            accelerating += 1
            # the change is a fraction of the way to the target: its direction is kept
            s = d[0] / (target - prev)[0]
            np.testing.assert_allclose(d, s * (target - prev), rtol=1e-9, atol=1e-15)
            assert 0 < s < 1
            assert np.max(np.abs(d) / (np.array(amax) * dt)) == pytest.approx(1.0)
        prev = np.array(qd)
    assert accelerating > 10
    np.testing.assert_allclose(qd, target, rtol=1e-12)
    assert not flags.accel


def _q_near(meca500, joint, where):
    q = Q0.copy()
    q[joint] = where(meca500)
    return q


@pytest.mark.parametrize("offset_deg, factor", [(-10.0, 1.0), (-5.01, 1.0), (-2.5, 0.5), (-1.0, 0.2),
                                                (0.0, 0.0), (1.0, 0.0)])
def test_soft_limit_slows_toward_the_limit_only(meca500, T_flange_tool, offset_deg, factor):
    """Joint 1 near its upper limit (175°), margin 5°: speed toward it scaled by distance/margin."""
    p = free(lower=tuple(meca500.lower), upper=tuple(meca500.upper), margin=5 * DEG)
    q = Q0.copy()
    q[0] = meca500.upper[0] + offset_deg * DEG
    T, J = fk_and_jacobian(meca500, q, T_flange_tool, frame="tool")
    want = np.array([0.1, 0.05, -0.02, 0.0, 0.03, 0.0])
    toward = tuple(J @ want)
    qd, flags = VelocityMapper(p).step(q, J, toward, 1e-3)
    np.testing.assert_allclose(qd[0], 0.1 * factor, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(qd[1:], want[1:], rtol=1e-9, atol=1e-12)
    assert flags.joint_limit == (factor < 1.0)
    away = tuple(J @ -want)
    qd, flags = VelocityMapper(p).step(q, J, away, 1e-3)
    np.testing.assert_allclose(qd, -want, rtol=1e-9, atol=1e-12)
    assert not flags.joint_limit


def _box_case(meca500, T_flange_tool, room):
    q = Q0
    T, J = fk_and_jacobian(meca500, q, T_flange_tool, frame="tool")
    p = T[:3, 3]
    box = (tuple(p - 0.05), tuple(p + np.array([room, 0.05, 0.05])))
    return q, T, J, box


def test_box_face_removes_the_outward_component(meca500, T_flange_tool):
    dt = 1e-3
    q, T, J, box = _box_case(meca500, T_flange_tool, room=1e-5)  # 10 µm from the +x face
    R = T[:3, :3]
    v_base = np.array([0.05, 0.02, -0.01])
    twist = (*(R.T @ v_base), 0.0, 0.0, 0.0)
    qd, flags = VelocityMapper(free(box=box)).step(q, J, twist, dt, T)
    v_tip = R @ (J[:3] @ qd)
    # lands on the face (10 µm in 1 ms = 10 mm/s), the tangential motion is kept
    np.testing.assert_allclose(v_tip, [0.01, 0.02, -0.01], rtol=1e-9, atol=1e-12)
    assert flags.box
    # inward and tangential motion is free
    inward = (*(R.T @ np.array([-0.05, 0.02, 0.0])), 0.0, 0.0, 0.0)
    qd, flags = VelocityMapper(free(box=box)).step(q, J, inward, dt, T)
    np.testing.assert_allclose(qd, np.linalg.solve(J, inward), rtol=1e-9, atol=1e-12)
    assert not flags.box
    # on the face, the outward component is zero
    q, T, J, box = _box_case(meca500, T_flange_tool, room=0.0)
    qd, flags = VelocityMapper(free(box=box)).step(q, J, twist, dt, T)
    np.testing.assert_allclose(R @ (J[:3] @ qd), [0.0, 0.02, -0.01], atol=1e-12)


def test_box_guard_on_the_final_command(meca500, T_flange_tool):
    """The acceleration limit cannot stop the tool in one tick; the final guard scales q̇ instead."""
    dt = 1e-3
    q, T, J, box = _box_case(meca500, T_flange_tool, room=1e-5)
    R = T[:3, :3]
    twist = (*(R.T @ np.array([0.05, 0.0, 0.0])), 0.0, 0.0, 0.0)
    mapper = VelocityMapper(free(box=box, qddot_max=(20.0,) * 6))
    T_far = T.copy()
    T_far[0, 3] -= 0.03  # far from the face: accelerate to full speed
    for _ in range(500):
        mapper.step(q, J, twist, dt, T_far)
    assert not mapper.step(q, J, twist, dt, T_far)[1].box
    qd, flags = mapper.step(q, J, twist, dt, T)  # now 10 µm from the face at 50 mm/s
    v_tip = R @ (J[:3] @ qd)
    assert T[0, 3] + v_tip[0] * dt <= box[1][0] + 1e-12
    assert flags.box and flags.accel


def test_twist_clamp_scales_the_whole_twist(meca500, T_flange_tool):
    T, J = fk_and_jacobian(meca500, Q0, T_flange_tool, frame="tool")
    tmax = (0.01,) * 3 + (0.1,) * 3
    twist = (0.05, 0.02, 0.0, 0.0, 0.1, 0.0)
    qd, flags = VelocityMapper(free(twist_max=tmax)).step(Q0, J, twist, 1e-3)
    np.testing.assert_allclose(qd, np.linalg.solve(J, 0.2 * np.array(twist)), rtol=1e-9)
    assert flags.twist


def test_non_finite_input_stops(meca500, T_flange_tool):
    T, J = fk_and_jacobian(meca500, Q0, T_flange_tool, frame="tool")
    mapper = VelocityMapper(MapperParams.for_robot(meca500))
    qd, flags = mapper.step(Q0, J, (math.nan, 0, 0, 0, 0, 0), 1e-3)
    assert qd == (0.0,) * 6 and flags.invalid
    J_bad = J.copy()
    J_bad[2, 3] = math.nan
    qd, flags = mapper.step(Q0, J_bad, (0.01, 0, 0, 0, 0, 0), 1e-3)
    assert qd == (0.0,) * 6 and flags.invalid


# --- properties over the whole pipeline --------------------------------------------------------


@given(seed=st.integers(0, 2**31 - 1), with_box=st.booleans(), near_limit=st.booleans())
def test_clamped_speed_never_exceeds_the_limits(meca500, T_flange_tool, seed, with_box, near_limit):
    rng = np.random.default_rng(seed)
    q = meca500.random_configurations(1, rng)[0]
    if near_limit:  # some joints inside the soft-limit margin, or just past a limit
        pick = rng.random(6) < 0.5
        edge = np.where(rng.random(6) < 0.5, meca500.lower, meca500.upper)
        q = np.where(pick, edge - np.sign(edge) * rng.uniform(-1, 6, 6) * DEG, q)
    T, J = fk_and_jacobian(meca500, q, T_flange_tool, frame="tool")
    box = None
    if with_box:
        p = T[:3, 3]
        box = (tuple(p - rng.uniform(0, 0.01, 3)), tuple(p + rng.uniform(0, 0.01, 3)))
    params = MapperParams.for_robot(meca500, box=box, twist_max=None)
    mapper = VelocityMapper(params)
    qmax, amax = np.array(params.qdot_max), np.array(params.qddot_max)
    prev = np.zeros(6)
    for _ in range(6):
        twist = tuple(rng.normal(size=6) * rng.choice([0.01, 1.0, 100.0]))
        dt = float(rng.uniform(1e-4, 2e-2))
        qd, flags = mapper.step(q, J, twist, dt, T)
        qd = np.array(qd)
        assert np.all(np.isfinite(qd))
        assert np.all(np.abs(qd) <= qmax * (1 + 1e-12))
        if not (flags.joint_limit or flags.box):
            assert np.all(np.abs(qd - prev) <= amax * dt * (1 + 1e-9) + 1e-15)
        # toward a limit inside the margin: never faster than distance/margin of the clamp
        d_hi, d_lo = meca500.upper - q, q - meca500.lower
        assert np.all(qd <= np.maximum(qmax * np.minimum(d_hi / params.margin, 1.0), 0.0) + 1e-15)
        assert np.all(-qd <= np.maximum(qmax * np.minimum(d_lo / params.margin, 1.0), 0.0) + 1e-15)
        if box is not None:
            v_tip = T[:3, :3] @ (J[:3] @ qd)
            pred = T[:3, 3] + v_tip * dt
            lo, hi = np.array(box[0]), np.array(box[1])
            assert np.all((pred <= hi + 1e-12) | (v_tip <= 0))
            assert np.all((pred >= lo - 1e-12) | (v_tip >= 0))
        prev = qd


# --- refusals ----------------------------------------------------------------------------------


def test_invalid_params_are_refused(meca500):
    unbounded = SerialRobot.from_dh("x", meca500.dh)
    with pytest.raises(InputError, match="without a speed limit"):
        MapperParams.for_robot(unbounded)
    with pytest.raises(InputError, match="speed_factor"):
        MapperParams.for_robot(meca500, speed_factor=1.5)
    with pytest.raises(InputError, match="box y range"):
        MapperParams.for_robot(meca500, box=((0, 0.1, 0), (0.1, 0.1, 0.1)))
    with pytest.raises(InputError, match="qdot_max of joint 3"):
        free(qdot_max=(1.0, 1.0, 0.0, 1.0, 1.0, 1.0))
    with pytest.raises(InputError, match="margin"):
        MapperParams.for_robot(meca500, margin=math.radians(100))
    with pytest.raises(InputError, match="twist_max"):
        free(twist_max=(0.1,) * 5)


def test_box_needs_the_tool_pose(meca500, T_flange_tool):
    T, J = fk_and_jacobian(meca500, Q0, T_flange_tool, frame="tool")
    mapper = VelocityMapper(free(box=((-1, -1, -1), (1, 1, 1))))
    with pytest.raises(InputError, match="T_base_tool"):
        mapper.step(Q0, J, (0.0,) * 6, 1e-3)
    with pytest.raises(InputError, match="dt"):
        mapper.step(Q0, J, (0.0,) * 6, 0.0, T)
