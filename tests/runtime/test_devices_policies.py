"""The rig's policies without devices: the paced arm, the sensor guard, the loop's tick grid."""

from __future__ import annotations

import numpy as np
import pytest

from dentical.backends.base import ArmState, WrenchSample
from dentical.backends.sim import SimRig, SimScenario
from dentical.kinematics.robot import meca500_r3
from dentical.runtime.clock import WallClock
from dentical.runtime.devices import MAX_GAP, MAX_LOST_PER_S, GuardedSensor, PacedArm
from dentical.runtime.loop import run_loop


class _Arm:
    """Records what reaches the arm, in order."""

    def __init__(self):
        self.robot = meca500_r3()
        self.sent: list = []
        self.address = "arm:1"

    def read(self):
        return ArmState(0.0, np.zeros(6), np.zeros(6))

    def command_velocity(self, qdot):
        self.sent.append(("v", tuple(qdot)))

    def stop(self):
        self.sent.append(("stop",))


def test_a_paced_command_leaves_at_the_next_tick_edge():
    arm = _Arm()
    paced = PacedArm(arm)
    clock = WallClock()
    clock.on_tick = paced.release
    paced.command_velocity((1.0,) * 6)
    paced.command_velocity((2.0,) * 6)  # the newer command replaces the held one
    assert arm.sent == []
    clock.sleep_until(clock.now() + 0.002)
    assert arm.sent == [("v", (2.0,) * 6)]
    clock.sleep_until(clock.now() + 0.002)  # nothing held: nothing sent
    assert len(arm.sent) == 1
    assert paced.address == "arm:1" and paced.robot is arm.robot


def test_a_stop_is_never_delayed_and_drops_the_held_command():
    arm = _Arm()
    paced = PacedArm(arm)
    paced.command_velocity((1.0,) * 6)
    paced.stop()
    paced.release()
    assert arm.sent == [("stop",)]


def test_the_clock_measures_its_lateness_before_the_tick_edge_work():
    import time

    clock = WallClock()
    clock.on_tick = lambda: time.sleep(0.003)  # a slow hook must not count as a late wake
    t = clock.now()
    for k in range(1, 4):
        clock.sleep_until(t + 0.01 * k)
    assert max(clock.lateness) < 0.003


class _Stream:
    """A sensor whose loss counter the test sets."""

    where = "Net F/T test:1"

    def __init__(self):
        self.lost = 0

    def read(self):
        return WrenchSample(0.0, (0.0,) * 6, True, 1)

    def close(self):
        pass


@pytest.mark.parametrize(("gaps", "fault"), [
    ([MAX_GAP - 1], None),
    ([MAX_GAP], "sequence gap"),
    ([1] * MAX_LOST_PER_S, None),
    ([1] * (MAX_LOST_PER_S + 1), "lossy link"),
])
def test_the_sensor_guard_turns_gaps_into_a_fault(gaps, fault):
    s = _Stream()
    now = [0.0]
    guard = GuardedSensor(s, lambda: now[0])
    guard.read()
    for g in gaps:
        now[0] += 0.02  # past the 10 ms between two reads of the counter
        s.lost += g
        out = guard.read()
    assert guard.lost == sum(gaps)
    if fault is None:
        assert out.ok and out.fault is None
    else:
        assert not out.ok and fault in out.fault and "Net F/T test:1" in out.fault
        assert not guard.read().ok  # latched


def test_losses_spread_over_more_than_a_second_are_forgiven():
    s = _Stream()
    now = [0.0]
    guard = GuardedSensor(s, lambda: now[0])
    for _ in range(3 * MAX_LOST_PER_S):
        now[0] += 0.1
        s.lost += 1
        assert guard.read().ok


class _LateClock:
    """The simulated clock, waking ``late`` after every target, and once ``stall`` late."""

    def __init__(self, clock, late, stall_at, stall):
        self._c, self.late, self.stall_at, self.stall = clock, late, stall_at, stall
        self.targets: list[float] = []

    def now(self):
        return self._c.now()

    def sleep_until(self, t):
        self.targets.append(t)
        extra = self.stall if len(self.targets) == self.stall_at else self.late
        self._c.sleep_until(t + extra)


def test_the_loop_ticks_on_a_fixed_grid_and_starts_it_again_after_a_stall(config):
    cfg = config("drag", duration=0.2)
    rig = SimRig(meca500_r3(), SimScenario(mode="drag", seed=0, q0=cfg.q0, payload=cfg.gravity,
                                           T_flange_sensor=cfg.T_flange_sensor,
                                           T_flange_tool=cfg.T_flange_tool, duration=0.2))
    t0 = rig.clock.now()
    clock = _LateClock(rig.clock, late=3e-4, stall_at=50, stall=2.5e-3)
    run_loop(cfg, rig.arm, rig.sensor, rig.spindle, clock, judge_deadline=False)
    k = np.arange(1, 50)
    # late wakes do not push the grid: every target is a whole number of periods from the start
    np.testing.assert_allclose(clock.targets[:49], t0 + k * cfg.dt, rtol=0, atol=1e-12)
    # a wake over a period late restarts it a period after that wake, with no burst to catch up
    restart = clock.targets[49] + 2.5e-3 + cfg.dt
    assert clock.targets[50] == pytest.approx(restart, abs=1e-12)
    assert np.all(np.diff(clock.targets) > 0.99 * cfg.dt)
