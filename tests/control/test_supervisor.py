"""The safety supervisor: each trigger alone, latching, and the soft force limit."""

from __future__ import annotations

import math

import pytest

from dentical.control.supervisor import SafetyLimits, Supervisor
from dentical.errors import InputError

QUIET = (0.1, 0.0, -0.5, 0.0, 0.0, 0.0)


@pytest.fixture
def supervisor():
    box = ((0.0, -0.2, 0.0), (0.4, 0.2, 0.5))
    return Supervisor(SafetyLimits(workspace=box), q_lower=[-1.0] * 6, q_upper=[1.0] * 6)


def tick(sup, **kw):
    args = dict(wrench_tip=QUIET, sample_age=0.001, q=[0.0] * 6, tip=(0.2, 0.0, 0.2))
    args.update(kw)
    return sup.check(**args)


def test_a_quiet_tick_runs(supervisor):
    v = tick(supervisor)
    assert not v.stopped and not v.soft_force and v.reason == ""


@pytest.mark.parametrize("change, reason, words", [
    ({"wrench_tip": (0.0, 0.0, -5.2, 0, 0, 0)}, "force", "5.20 N over the 5 N"),
    ({"wrench_tip": (3.0, 4.0, 0.1, 0, 0, 0)}, "force", "5.00 N"),  # |f| = 5.001: the norm counts
    ({"wrench_tip": (0, 0, 0, 0.0, 0.6, 0.0)}, "torque", "0.600 N·m"),
    ({"wrench_tip": None}, "sensor", "no force/torque sample"),
    ({"wrench_tip": (math.nan, 0, 0, 0, 0, 0)}, "sensor", "not finite"),
    ({"sample_age": 0.006}, "sensor", "6.0 ms old"),
    ({"sensor_ok": False}, "sensor", "reports a fault"),
    ({"robot_error": "motion error 3005"}, "robot", "motion error 3005"),
    ({"q": [0.0, 1.2, 0, 0, 0, 0]}, "joint", "j2"),
    ({"tip": (0.2, 0.3, 0.2)}, "workspace", "tool tip y = 300.0 mm"),
    ({"rotation_alarm": True}, "rotation", "repeated file jams"),
])
def test_each_trigger_stops_with_its_reason(supervisor, change, reason, words):
    v = tick(supervisor, **change)
    assert v.stopped and v.reason == reason and words in v.detail, v


def test_force_just_under_the_hard_limit_is_soft(supervisor):
    v = tick(supervisor, wrench_tip=(0.0, 0.0, -4.9, 0, 0, 0))
    assert not v.stopped and v.soft_force
    assert not tick(supervisor, wrench_tip=(0.0, 0.0, -2.9, 0, 0, 0)).soft_force


def test_deadline_needs_consecutive_late_ticks(supervisor):
    for _ in range(2):
        assert not tick(supervisor, tick_seconds=0.003).stopped
    assert not tick(supervisor, tick_seconds=0.0005).stopped  # an on-time tick resets the count
    for _ in range(2):
        assert not tick(supervisor, tick_seconds=0.003).stopped
    v = tick(supervisor, tick_seconds=0.003)
    assert v.stopped and v.reason == "deadline" and "3 ticks in a row" in v.detail


def test_a_stop_is_latched_until_reset(supervisor):
    assert tick(supervisor, wrench_tip=None).reason == "sensor"
    assert tick(supervisor).stopped  # a good sample later does not restart motion
    supervisor.reset()
    assert not tick(supervisor).stopped


@pytest.mark.parametrize("kw, words", [
    ({"force_hard": 0.0}, "force_hard"),
    ({"force_soft": math.nan}, "force_soft"),
    ({"force_soft": 6.0}, "is above force_hard"),
    ({"max_late_ticks": 0}, "max_late_ticks"),
    ({"workspace": ((0, 0, 0), (1, -1, 1))}, "min < max"),
])
def test_bad_limits_are_refused(kw, words):
    with pytest.raises(InputError, match=words):
        SafetyLimits(**kw)
