"""The Meca500 backend through the real mecademicpy client, against the fake robot on loopback."""

from __future__ import annotations

import _thread
import sys
import threading
import time

import numpy as np
import pytest

from dentical.backends.base import ArmBackend
from dentical.backends.fakes.meca500 import FakeMeca500
from dentical.backends.meca500 import RT_JOINT_VEL, Meca500Arm, parse_address
from dentical.errors import DenticalError, DeviceError, InputError
from dentical.sim.arm import ArmParams, SimArm

pytest.importorskip("mecademicpy")

TRF = (79.9, 0.1, 77.9, 2.8, -4.2, 0.0)
DT = 0.002  # the 500 Hz loop


@pytest.fixture
def fake():
    with FakeMeca500(q0_deg=(0, 10, 20, 0, 30, 0)) as f:
        yield f


@pytest.fixture
def arm(fake):
    with Meca500Arm.connect(fake.address, trf_mm_deg=TRF) as a:
        yield a


def _ticks(n: int, each=None):
    """n ticks of DT on the wall clock, calling ``each(i)`` at every one."""
    t = time.perf_counter()
    for i in range(n):
        if each is not None:
            each(i)
        t += DT
        while (rem := t - time.perf_counter()) > 0:
            time.sleep(rem)


def _interrupt_after(seconds):
    """A Ctrl-C in the main thread ``seconds`` from now (the timer, to cancel)."""
    timer = threading.Timer(seconds, _thread.interrupt_main)
    timer.start()
    return timer


def _until(cond, timeout=1.0):
    """Poll ``cond`` every tick until it holds; the number of ticks it took."""
    for i in range(int(timeout / DT)):
        if cond():
            return i
        time.sleep(DT)
    pytest.fail(f"condition not reached within {timeout} s")


def test_connect_activates_homes_and_configures(fake, arm):
    assert isinstance(arm, ArmBackend)
    assert fake.activated and fake.homed and not fake.paused
    assert fake.trf == list(TRF)
    assert fake.interval == pytest.approx(0.001)
    assert {2210, 2212} <= fake.enabled_rt
    assert any(c.startswith("SetVelTimeout(0.05)") for c in fake.commands)
    s = arm.read()
    assert s.error is None
    np.testing.assert_allclose(s.q, np.radians([0, 10, 20, 0, 30, 0]), atol=1e-8)
    t0 = s.t
    _until(lambda: arm.read().t > t0)  # the real-time data keeps coming


def test_velocity_commands_move_the_joints_as_integrated(fake, arm):
    qdot = np.array([0.3, -0.2, 0.1, 0.0, 0.5, -1.0])  # rad/s
    _ticks(100, lambda i: arm.command_velocity(qdot))
    _until(lambda: not np.any(fake.joint_speeds_deg))  # the velocity timeout stopped it
    # replay the commands at the times the fake received them through the same plant
    sim = SimArm(arm.robot, ArmParams(), q0=np.radians([0, 10, 20, 0, 30, 0]))
    times = fake.move_times
    t0 = times[0]
    for a, b in zip(times, times[1:] + [times[-1] + 0.5]):
        sim.command(qdot, a - t0)
        # in steps of at most 1 ms, as the fake integrates between its monitoring cycles
        k = max(1, int(np.ceil((b - a) / 1e-3)))
        for j in range(k):
            sim.step((b - a) / k, a - t0 + j * (b - a) / k)
    # the watchdog acts at a step boundary: ≤ 1 ms at ≤ 1 rad/s apart
    np.testing.assert_allclose(np.radians(fake.joints_deg), sim.q, atol=1.5e-3)
    moved = sim.q - np.radians([0, 10, 20, 0, 30, 0])
    assert np.all(np.sign(moved[qdot != 0]) == np.sign(qdot[qdot != 0]))
    # and the backend reads what the robot reports
    _until(lambda: np.allclose(arm.read().q, np.radians(fake.joints_deg), atol=1e-7))


def test_streamed_commands_skip_the_clients_sending_thread_until_a_clear_motion(fake, arm):
    queued = []
    q = arm._r._command_tx_queue
    put = q.put
    q.put = lambda item, *a, **k: (queued.append(item), put(item, *a, **k))
    _ticks(20, lambda i: arm.command_velocity(np.full(6, 0.01 * i)))
    _until(lambda: len(fake.move_times) >= 20)
    assert not any(str(c).startswith("MoveJointsVel") for c in queued)
    # in order, and the values as sent (deg/s, 4 decimals)
    sent = [c for c in fake.commands if c.startswith("MoveJointsVel")][-20:]
    assert sent[-1] == "MoveJointsVel(" + ",".join([repr(round(0.19 / np.pi * 180, 4))] * 6) + ")"
    # each arrival stamped by the kernel, in order, a tick apart
    # (two commands read in one batch share its stamp: non-decreasing, not increasing)
    arrivals = np.array(fake.move_arrivals[-20:])
    assert np.all(np.isfinite(arrivals)) and np.all(np.diff(arrivals) >= 0)
    assert arrivals[-1] - arrivals[0] == pytest.approx(19 * DT, abs=0.01)
    fake.inject_error()
    _until(lambda: arm.read().error is not None)
    arm.stop()
    _until(lambda: "ClearMotion" in fake.commands)
    assert "ClearMotion" in queued  # through mecademicpy: nothing may overtake it now
    assert arm._stream is None


def test_the_velocity_timeout_stops_the_arm(fake, arm):
    arm.command_velocity(np.array([0.5, 0, 0, 0, 0, 0]))
    _until(lambda: fake.joint_speeds_deg[0] > 1.0)
    ticks = _until(lambda: fake.joint_speeds_deg[0] == 0.0)
    assert ticks * DT < 0.05 + 0.5 / 20.0 + 0.05  # timeout + braking at 20 rad/s² + margin
    _until(lambda: arm.read().qdot[0] == 0.0)


def test_speeds_are_clamped_to_the_joint_limits(fake, arm):
    arm.command_velocity(np.array([100.0, -100.0, 0.0, 0.0, 0.0, np.nan]))
    _until(lambda: fake.commands[-1].startswith("MoveJointsVel"))
    assert fake.commands[-1] == "MoveJointsVel(150.0,-150.0,0.0,0.0,0.0,0.0)"


def test_a_robot_error_is_read_and_stop_clears_motion(fake, arm):
    arm.command_velocity(np.array([0.2, 0, 0, 0, 0, 0]))
    fake.inject_error()
    ticks = _until(lambda: arm.read().error is not None)
    assert ticks < 10
    err = arm.read().error
    assert "robot" in err and "127.0.0.1" in err and "3005" in err
    n_moves = len(fake.move_times)
    arm.command_velocity(np.array([0.2, 0, 0, 0, 0, 0]))  # refused by the backend
    arm.stop()
    arm.stop()
    _until(lambda: "ClearMotion" in fake.commands)
    assert fake.commands.count("ClearMotion") == 1
    assert len(fake.move_times) == n_moves


def test_a_dropped_connection_is_an_error_within_a_few_ticks(fake, arm):
    _ticks(5, lambda i: arm.command_velocity(np.zeros(6)))
    fake.drop()
    ticks = _until(lambda: arm.read().error is not None)
    assert ticks < 10
    assert "robot connection 127.0.0.1" in arm.read().error
    arm.command_velocity(np.zeros(6))  # never raises
    arm.stop()
    arm.close()


@pytest.mark.parametrize("act, words", [
    (lambda fake, arm: fake.estop(), ["E-stop [3070]", "deactivated"]),
    (lambda fake, arm: fake.pstop2(), ["PStop2 [3032]"]),
    (lambda fake, arm: arm._r.DeactivateRobot(), ["deactivated"]),
    (lambda fake, arm: arm._r.PauseMotion(), ["motion paused"]),
], ids=["estop", "pstop2", "deactivated", "paused"])
def test_a_robot_that_stops_without_an_error_is_reported(fake, arm, act, words):
    qdot = np.array([0.2, 0, 0, 0, 0, 0])
    _ticks(20, lambda i: arm.command_velocity(qdot))
    assert arm.read().error is None
    act(fake, arm)
    ticks = _until(lambda: arm.read().error is not None)
    assert ticks < 25
    err = arm.read().error
    assert err.startswith(f"robot {fake.address} stopped: ") and "\n" not in err
    assert all(w in err for w in words), err
    assert "3005" not in err and not arm._r.GetStatusRobot().error_status  # no error flag
    n_moves = len(fake.move_times)
    arm.command_velocity(qdot)  # refused by the backend
    arm.stop()
    arm.stop()
    _until(lambda: "ClearMotion" in fake.commands)
    _ticks(10)
    assert arm.read().error is not None  # still stopped: our ClearMotion did not hide it
    assert fake.commands.count("ClearMotion") == 1 and len(fake.move_times) == n_moves
    arm.close()
    assert not fake.activated
    _until(lambda: not fake.joint_speeds_deg.any())  # braked by the robot itself


def test_the_pause_of_our_own_clear_motion_is_no_stop(fake, arm):
    fake.inject_error()
    _until(lambda: arm.read().error is not None)
    arm.stop()  # ClearMotion: the robot stays paused after it
    _until(lambda: "ClearMotion" in fake.commands and arm._r.GetStatusRobot().pause_motion_status)
    arm._r.ResetError()  # the error reset from elsewhere: the pause left is ours
    _until(lambda: not arm._r.GetStatusRobot().error_status)
    _ticks(10)
    assert arm._r.GetStatusRobot().pause_motion_status and arm.read().error is None


def test_a_silent_link_is_lost_after_100_ms(fake, arm):
    _ticks(20, lambda i: arm.command_velocity(np.zeros(6)))
    assert arm.read().error is None
    fake.stall_rt()  # the connection stays up, the real-time data stop
    t0 = time.perf_counter()
    _until(lambda: arm.read().error is not None)
    dt = time.perf_counter() - t0
    assert 0.09 < dt < 0.2, dt
    err = arm.read().error
    assert "no real-time data" in err and "link lost" in err and fake.address in err
    fake.resume_rt()
    _ticks(20)
    assert arm.read().error == err  # a lost link stays lost for the connection


def test_real_time_joints_no_longer_sent_count_as_stale(fake, arm):
    assert arm.read().error is None
    # the joint positions switched off: mecademicpy refuses GetRtJointPos, the link is up
    arm._r.SetRealTimeMonitoring(RT_JOINT_VEL)
    _until(lambda: fake.enabled_rt == {RT_JOINT_VEL})
    _until(lambda: arm.read().error is not None, timeout=0.5)
    assert "no real-time data" in arm.read().error


def test_a_move_that_times_out_is_stopped(fake, arm):
    with pytest.raises(DeviceError, match=r"did not end within 0.3 s \(stopped\)"):
        arm.move_joints([90, 10, 20, 0, 30, 0], timeout=0.3, joint_vel_percent=5)
    _until(lambda: "ClearMotion" in fake.commands)
    assert fake.activated
    _until(lambda: not fake.moving and not fake.joint_speeds_deg.any())
    j = fake.joints_deg
    time.sleep(0.2)
    np.testing.assert_allclose(fake.joints_deg, j)


def test_ctrl_c_during_a_move_stops_it(fake, arm):
    timer = _interrupt_after(0.3)
    try:
        with pytest.raises(KeyboardInterrupt):
            arm.move_joints([90, 10, 20, 0, 30, 0], timeout=10.0, joint_vel_percent=5)
    finally:
        timer.cancel()
    _until(lambda: "ClearMotion" in fake.commands)
    assert fake.activated
    _until(lambda: not fake.moving and not fake.joint_speeds_deg.any())


def test_close_clears_a_running_move_and_deactivates_at_rest(fake):
    arm = Meca500Arm.connect(fake.address)
    # a MoveJoints left running, as a record --plan interrupted during WaitIdle leaves it
    arm._r.SetJointVel(5.0)
    arm._r.MoveJoints(90, 10, 20, 0, 30, 0)
    _until(lambda: fake.joint_speeds_deg[0] > 1.0)
    n = len(fake.commands)
    arm.close()
    _until(lambda: not fake.activated)
    sent = [c for c in fake.commands[n:] if not c.startswith(("GetStatusRobot", "SyncCmdQueue"))]
    assert sent == ["ClearMotion", "DeactivateRobot"]
    assert fake.deactivation_speeds_deg[-1] < 0.01  # at rest before the motors went off
    j = fake.joints_deg
    time.sleep(0.2)
    np.testing.assert_allclose(fake.joints_deg, j)


def test_the_fake_holds_a_move_while_paused_and_drops_it_when_deactivated(fake, arm):
    r = arm._r
    r.SetJointVel(5.0)
    r.MoveJoints(20, 10, 20, 0, 30, 0)
    _until(lambda: fake.joint_speeds_deg[0] > 1.0)
    r.PauseMotion()
    _until(lambda: not fake.joint_speeds_deg.any())
    j = fake.joints_deg
    time.sleep(0.2)
    np.testing.assert_allclose(fake.joints_deg, j)
    assert fake.moving  # held, not dropped
    r.ResumeMotion()
    _until(lambda: fake.joint_speeds_deg[0] > 1.0)
    r.DeactivateRobot()
    _until(lambda: not fake.moving and not fake.joint_speeds_deg.any())
    j = fake.joints_deg
    time.sleep(0.2)
    np.testing.assert_allclose(fake.joints_deg, j)
    assert 0.0 < j[0] < 20.0


def test_a_second_client_is_refused(fake, arm):
    t = time.perf_counter()
    with pytest.raises(DeviceError, match="busy"):
        Meca500Arm.connect(fake.address)
    assert time.perf_counter() - t < 5.0
    assert arm.read().error is None  # the first one is unharmed


def test_close_and_ctrl_c_deactivate(fake):
    with pytest.raises(KeyboardInterrupt):
        with Meca500Arm.connect(fake.address):
            assert fake.activated
            raise KeyboardInterrupt
    assert not fake.activated and "DeactivateRobot" in fake.commands


def test_ctrl_c_during_homing_deactivates():
    with FakeMeca500(home_time=3.0) as fake:
        timer = _interrupt_after(0.5)
        t0 = time.perf_counter()
        try:
            with pytest.raises(KeyboardInterrupt):
                Meca500Arm.connect(fake.address)
        finally:
            timer.cancel()
        assert time.perf_counter() - t0 < 2.5
        assert "Home" in fake.commands and "DeactivateRobot" in fake.commands
        _until(lambda: not fake.activated)
        assert not fake.homed


def test_a_refused_robot_is_left_as_it_was():
    # another session left it activated, then it went into error
    with FakeMeca500(activated=True, homed=True) as fake:
        fake.inject_error()
        _until(lambda: fake.error is not None)
        with pytest.raises(DeviceError, match="in error"):
            Meca500Arm.connect(fake.address)
        time.sleep(0.1)
        assert not {"ClearMotion", "DeactivateRobot", "ActivateRobot"} & set(fake.commands)
        assert fake.activated


def test_info_reports_the_robot(fake):
    with Meca500Arm.connect(fake.address, activate=False) as a:
        info = a.info()
    assert (info.model, info.serial, info.firmware) == ("Meca500 R3", "M500-0042", "9.3.0.0")
    assert not info.activated and not info.homed and info.error is None
    np.testing.assert_allclose(info.joints_deg, [0, 10, 20, 0, 30, 0], atol=1e-6)
    assert not fake.activated  # check never activates


def test_a_closed_port_fails_fast_and_clearly():
    with FakeMeca500() as f:
        address = f.address
    t = time.perf_counter()
    with pytest.raises(DeviceError, match="refused the connection") as e:
        Meca500Arm.connect(address)
    assert time.perf_counter() - t < 5.0
    assert address in str(e.value) and "\n" not in str(e.value)


def test_a_silent_robot_fails_within_5_s():
    with FakeMeca500(greet=False) as f:
        t = time.perf_counter()
        with pytest.raises(DeviceError, match="did not answer"):
            Meca500Arm.connect(f.address, timeout=1.0)
        assert time.perf_counter() - t < 5.0


def test_a_robot_in_error_is_refused_unless_reset(fake):
    fake.inject_error()
    _until(lambda: fake.error is not None)
    with pytest.raises(DeviceError, match="in error"):
        Meca500Arm.connect(fake.address)
    with Meca500Arm.connect(fake.address, reset_error=True) as a:
        assert a.read().error is None and not fake.paused


def test_a_stalled_monitoring_link_is_refused(fake):
    with Meca500Arm.monitor(fake.address, port=fake.monitor_port, link_timeout=0.3) as mon:
        s0 = mon.snapshot()
        assert mon.read().error is None
        time.sleep(0.5)  # a long pause between looks, the data flowing: the next cycle is taken
        s1 = mon.snapshot()
        assert s1.t > s0.t
        fake.stall_rt()  # the link stays up, the cycles stop
        _until(lambda: mon.read().error is not None)
        err = mon.read().error
        assert "stalled" in err and str(fake.monitor_port) in err and "\n" not in err
        with pytest.raises(DeviceError, match="no new data for .* s \\(the link stalled\\)"):
            mon.snapshot()
        fake.resume_rt()
        assert mon.snapshot().t > s1.t and mon.read().error is None


def test_without_mecademicpy_the_extra_is_named(monkeypatch):
    monkeypatch.setitem(sys.modules, "mecademicpy", None)
    monkeypatch.setitem(sys.modules, "mecademicpy.robot", None)
    with pytest.raises(DenticalError, match=r"dentical\[devices\]") as e:
        Meca500Arm.connect("127.0.0.1:1")
    assert e.value.exit_code == 2


@pytest.mark.parametrize("text, expected", [
    ("127.0.0.1", ("127.0.0.1", 10000)), ("127.0.0.1:10001", ("127.0.0.1", 10001)),
    ("localhost:5", ("127.0.0.1", 5)),
])
def test_parse_address(text, expected):
    assert parse_address(text) == expected


@pytest.mark.parametrize("text", ["", ":10000", "127.0.0.1:x", "127.0.0.1:70000"])
def test_parse_address_refuses(text):
    with pytest.raises(InputError):
        parse_address(text)


def test_a_robot_that_stops_reading_its_commands_never_blocks_the_loop(fake, arm):
    import socket as _socket

    # a control link that stays up but is never read: the send buffer fills
    mine, theirs = _socket.socketpair()
    mine.setsockopt(_socket.SOL_SOCKET, _socket.SO_SNDBUF, 4096)
    arm._stream = mine
    try:
        t0 = time.perf_counter()
        for _ in range(10_000):
            arm.command_velocity(np.full(6, 0.1))
            if arm._fault is not None:
                break
        assert time.perf_counter() - t0 < 1.0  # each send returned at once
        err = arm.read().error
        assert "stopped reading its commands" in err and fake.address.split(":")[0] in err
        assert arm._stream is None
    finally:
        mine.close()
        theirs.close()
