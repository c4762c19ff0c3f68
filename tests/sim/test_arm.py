"""The simulated arm (dentical.sim.arm): MoveJointsVel-like tracking, watchdog, limits, errors.

docs/simulation.md#arm, docs/devices.md#velocity-commands-and-the-watchdog.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dentical.errors import InputError
from dentical.sim.arm import ArmParams, SimArm


def _run(arm: SimArm, qdot, t0: float, duration: float, dt: float = 1e-3, recommand: bool = True):
    """Step ``duration`` seconds, re-sending ``qdot`` every tick; returns times, q, qdot."""
    ts, qs, vs = [], [], []
    t = t0
    for _ in range(int(round(duration / dt))):
        if recommand:
            assert arm.command(qdot, t)
        arm.step(dt, t)
        t += dt
        ts.append(t)
        qs.append(arm.q)
        vs.append(arm.qdot)
    return np.array(ts), np.array(qs), np.array(vs)


def test_step_response_of_one_joint_is_the_first_order_closed_form(meca500):
    tau = 0.03
    arm = SimArm(meca500, ArmParams(tau=tau))
    vc = 0.2  # rad/s: the initial acceleration vc/τ ≈ 6.7 rad/s² is below the cap
    cmd = [0.0, 0.0, vc, 0.0, 0.0, 0.0]
    t, q, v = _run(arm, cmd, 0.0, 0.25)
    np.testing.assert_allclose(v[:, 2], vc * (1 - np.exp(-t / tau)), atol=1e-12)
    np.testing.assert_allclose(q[:, 2], vc * (t - tau * (1 - np.exp(-t / tau))), atol=1e-12)
    assert np.all(q[:, [0, 1, 3, 4, 5]] == 0.0) and np.all(v[:, [0, 1, 3, 4, 5]] == 0.0)


def test_the_closed_form_holds_with_jittered_steps(meca500, rng):
    """The lag is discretised exactly, so measured (jittered) steps do not change the response."""
    tau, vc = 0.03, -0.15
    arm = SimArm(meca500, ArmParams(tau=tau))
    t = 0.0
    for _ in range(300):
        dt = float(rng.uniform(0.0005, 0.003))
        arm.command([vc, 0, 0, 0, 0, 0], t)
        arm.step(dt, t)
        t += dt
        assert arm.qdot[0] == pytest.approx(vc * (1 - math.exp(-t / tau)), abs=1e-12)
    assert arm.q[0] == pytest.approx(vc * (t - tau * (1 - math.exp(-t / tau))), abs=1e-12)


def test_acceleration_is_capped(meca500):
    amax = 20.0
    arm = SimArm(meca500, ArmParams(accel_max=amax))
    cmd = [2.0, -1.5, 0.0, 0.0, 0.0, 0.0]
    dt = 1e-3
    t, q, v = _run(arm, cmd, 0.0, 0.3, dt)
    dv = np.diff(np.vstack([np.zeros(6), v]), axis=0)
    assert np.max(np.abs(dv)) <= amax * dt * (1 + 1e-12)
    # the start is acceleration-limited (a straight ramp), the end first-order toward the command
    np.testing.assert_allclose(v[:50, 0], amax * t[:50], rtol=1e-9)
    assert v[-1, 0] == pytest.approx(2.0, rel=1e-3) and v[-1, 1] == pytest.approx(-1.5, rel=1e-3)


def test_per_joint_acceleration_caps(meca500):
    caps = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0)
    arm = SimArm(meca500, ArmParams(accel_max=caps))
    arm.command([2.0] * 6, 0.0)
    arm.step(1e-3, 0.0)
    np.testing.assert_allclose(arm.qdot, np.array(caps) * 1e-3, rtol=1e-12)
    with pytest.raises(InputError, match="accel_max"):
        SimArm(meca500, ArmParams(accel_max=(1.0, 2.0)))


def test_commands_are_clamped_to_the_joint_speed_limits(meca500):
    arm = SimArm(meca500, ArmParams(tau=0.0, accel_max=1e4))
    arm.command([10.0, -10.0, 0, 0, 0, 0], 0.0)
    np.testing.assert_allclose(arm.commanded[:2], [meca500.vmax[0], -meca500.vmax[1]])
    arm.step(1e-3, 0.0)
    assert np.all(np.abs(arm.qdot) <= meca500.vmax + 1e-12)


def test_a_command_holds_until_the_timeout_then_the_arm_decelerates_to_rest(meca500):
    p = ArmParams(tau=0.02, stop_decel=10.0, vel_timeout=0.05)
    arm = SimArm(meca500, p)
    arm.command([0, 0, 0, 0.4, 0, 0], 0.0)  # once, never again
    dt = 1e-3
    t, q, v = _run(arm, None, 0.0, 0.3, dt, recommand=False)
    before = t <= 0.05 + 1e-9
    np.testing.assert_allclose(v[before, 3], 0.4 * (1 - np.exp(-t[before] / p.tau)), atol=1e-12)
    after = v[~before, 3]
    v_at_timeout = v[before, 3][-1]
    assert np.all(np.diff(after) <= 0.0)  # monotonic deceleration...
    assert np.all(after >= 0.0)  # ...without reversing
    # at the set deceleration, so at rest v/decel after the timeout, and it stays there
    t_rest = 0.05 + v_at_timeout / p.stop_decel
    assert np.all(v[t > t_rest + dt, 3] == 0.0)
    assert np.any(v[t < t_rest - dt, 3] > 0.0)
    assert np.ptp(q[t > t_rest + dt, 3]) == 0.0
    assert not arm.holding(0.3)


def test_set_vel_timeout(meca500):
    arm = SimArm(meca500)
    arm.set_vel_timeout(0.2)
    arm.command([0.1] * 6, 0.0)
    assert arm.holding(0.19) and not arm.holding(0.21)
    for bad in (0.0, 2.0):
        with pytest.raises(InputError, match="vel_timeout"):
            arm.set_vel_timeout(bad)


@pytest.mark.parametrize("joint, sign", [(4, +1), (4, -1), (0, +1), (2, -1)])
def test_the_arm_stops_at_a_joint_limit_and_never_passes_it(meca500, joint, sign):
    lo, hi = meca500.lower[joint], meca500.upper[joint]
    q0 = np.zeros(6)
    q0[joint] = (hi - 0.05) if sign > 0 else (lo + 0.05)
    arm = SimArm(meca500, q0=q0)
    cmd = np.zeros(6)
    cmd[joint] = sign * 10.0  # clamped to vmax: as fast as the joint goes
    t, q, v = _run(arm, cmd, 0.0, 1.0)
    assert np.all(q[:, joint] <= hi) and np.all(q[:, joint] >= lo)
    limit = hi if sign > 0 else lo
    assert q[-1, joint] == pytest.approx(limit, abs=1e-9)
    assert v[-1, joint] == 0.0
    # it brakes before the limit (within the acceleration cap) rather than hitting it at speed
    dv = np.diff(v[:, joint])
    assert np.max(np.abs(dv)) <= 20.0 * 1e-3 * 1.05
    # and can move away from the limit again
    arm.command(-cmd * 0.01, 1.0)
    arm.step(1e-3, 1.0)
    assert (arm.q[joint] - limit) * sign < 0


def test_random_commands_never_leave_the_limits(meca500, rng):
    margin = 0.02
    q0 = meca500.random_configurations(1, rng, margin=0.1)[0]
    arm = SimArm(meca500, ArmParams(limit_margin=margin), q0=q0)
    t = 0.0
    for k in range(3000):
        if k % 50 == 0:
            cmd = rng.uniform(-1, 1, 6) * meca500.vmax * 1.5
        arm.command(cmd, t)
        dt = float(rng.uniform(0.0005, 0.003))
        arm.step(dt, t)
        t += dt
        q = arm.q
        assert np.all(q <= meca500.upper - margin + 1e-12) and np.all(q >= meca500.lower + margin - 1e-12)


def test_an_error_halts_the_arm_and_refuses_commands_until_reset(meca500):
    arm = SimArm(meca500, ArmParams(stop_decel=10.0))
    cmd = [0.3, 0.0, 0.0, 0.0, 0.0, 0.0]
    _run(arm, cmd, 0.0, 0.2)
    assert arm.qdot[0] > 0.2
    arm.inject_error("1011: the robot is in error")
    assert arm.error == "1011: the robot is in error"
    assert arm.command(cmd, 0.2) is False
    t, q, v = _run(arm, None, 0.2, 0.2, recommand=False)
    assert v[-1, 0] == 0.0 and np.ptp(q[-50:, 0]) == 0.0
    assert np.all(np.diff(v[:, 0]) <= 0.0)
    q_stop = arm.q
    arm.reset_error()
    assert arm.error is None
    arm.step(1e-3, 0.4)  # the old command is gone: still at rest
    np.testing.assert_array_equal(arm.q, q_stop)
    assert arm.command(cmd, 0.401)
    arm.step(1e-3, 0.401)
    assert arm.qdot[0] > 0.0


def test_parameters_and_inputs_are_validated(meca500):
    for kw, name in [({"tau": -0.01}, "tau"), ({"accel_max": 0.0}, "accel_max"),
                     ({"stop_decel": -1.0}, "stop_decel"), ({"vel_timeout": 5.0}, "vel_timeout"),
                     ({"limit_margin": -0.1}, "limit_margin"), ({"tau": "fast"}, "tau")]:
        with pytest.raises(InputError, match=name):
            ArmParams(**kw)
    with pytest.raises(InputError, match="q0"):
        SimArm(meca500, q0=np.full(6, 3.0))
    with pytest.raises(InputError, match="q0"):
        SimArm(meca500, q0=np.zeros(5))
    arm = SimArm(meca500)
    with pytest.raises(InputError, match="qdot"):
        arm.command([0.0] * 5, 0.0)
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(InputError, match="joint 2"):
            arm.command([0.0, bad] + [0.0] * 4, 0.0)
    with pytest.raises(InputError, match="dt"):
        arm.step(0.0, 0.0)
