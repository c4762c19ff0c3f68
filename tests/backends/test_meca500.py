"""The Meca500 backend through the real mecademicpy client, against the fake robot on loopback."""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest

from dentical.backends.base import ArmBackend
from dentical.backends.fakes.meca500 import FakeMeca500
from dentical.backends.meca500 import Meca500Arm, parse_address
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
    arrivals = np.array(fake.move_arrivals[-20:])
    assert np.all(np.isfinite(arrivals)) and np.all(np.diff(arrivals) > 0)
    assert np.median(np.diff(arrivals)) == pytest.approx(DT, abs=5e-4)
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
