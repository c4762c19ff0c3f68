"""Drill mode (control.drilling): feed law, pecking saw-tooth, lateral compliance, pull-back."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dentical.control.admittance import DRILL, Admittance
from dentical.control.drilling import DrillController, DrillParams, feed_velocity
from dentical.errors import InputError

#: the law's tests run with round numbers of their own (1.5 mm pecks, 1 mm back, 0.5 mm/s), so
#: their expected saw-teeth stay readable whatever the shipped defaults are
P = DrillParams(peck=1.5e-3, retract=1.0e-3, feed_speed=0.5e-3)
ZERO = (0.0,) * 6


def run(ctrl: DrillController, dt: float, steps: int, force=lambda depth, k: ZERO, pull=None,
        depth: float = 0.0):
    """An ideal arm: the depth follows the commanded z velocity exactly. Returns arrays."""
    depths, vz, phases = [], [], []
    for k in range(steps):
        tw = ctrl.step(depth, force(depth, k), dt, pull_back=bool(pull and pull(k)))
        depths.append(depth)
        vz.append(tw[2])
        phases.append(ctrl.state)
        depth += tw[2] * dt
    return np.array(depths), np.array(vz), phases


def turning_points(depths):
    """Depths where the motion reverses (local maxima and minima), in order."""
    d = np.diff(depths)
    moving = np.nonzero(np.abs(d) > 0)[0]
    out = []
    for a, b in zip(moving[:-1], moving[1:]):
        if np.sign(d[a]) != np.sign(d[b]):
            out.append(depths[b])
    return out


def test_defaults():
    D = DrillParams()
    assert (D.target_depth, D.peck, D.retract) == (0.018, 2.0e-3, 0.5e-3)
    assert (D.feed_speed, D.retract_speed) == (1.0e-3, 2.0e-3)
    assert (D.force_setpoint, D.force_limit) == (1.0, 2.5)


def test_feed_law_is_continuous_and_monotone():
    F = np.linspace(-1.0, 8.0, 9001)
    v = np.array([feed_velocity(f, P) for f in F])
    assert np.all(v[F <= 1.0] == P.feed_speed)
    assert feed_velocity(1.75, P) == pytest.approx(P.feed_speed / 2)
    assert feed_velocity(2.5, P) == 0.0
    assert np.all(v[F > 2.5] < 0.0)
    assert feed_velocity(4.0, P) == -P.retract_speed and feed_velocity(7.0, P) == -P.retract_speed
    assert np.all(np.diff(v) <= 1e-18)  # never faster for a larger force
    assert np.max(np.abs(np.diff(v))) < 2e-6  # no jump anywhere (steps of 1 mN)


def test_reaches_the_working_length_with_zero_force():
    ctrl = DrillController(P)
    dt = 0.01
    depths, vz, phases = run(ctrl, dt, 20000)
    assert ctrl.done and phases[-1] == "done"
    assert depths[-1] == pytest.approx(P.target_depth, abs=1e-9)
    assert depths.max() <= P.target_depth + 1e-9
    # 34 advances: to 1.5 mm, then 0.5 mm deeper per stroke up to 18 mm
    assert ctrl.s.strokes == 34
    # never faster than the set speeds
    assert vz.max() <= P.feed_speed + 1e-15 and vz.min() >= -P.retract_speed - 1e-15
    assert vz[-1] == 0.0


def test_pecking_is_the_expected_saw_tooth():
    """Peaks at 1.5, 2.0, 2.5 ... mm; troughs 1 mm below each peak; feed and retract speeds."""
    ctrl = DrillController(P)
    depths, vz, phases = run(ctrl, 0.01, 20000)
    tp = np.array(turning_points(depths))
    peaks, troughs = tp[0::2], tp[1::2]
    np.testing.assert_allclose(peaks, 1.5e-3 + 0.5e-3 * np.arange(len(peaks)), atol=1e-9)
    np.testing.assert_allclose(troughs, peaks[: len(troughs)] - 1.0e-3, atol=1e-9)
    # 33 reversals at the top; the 34th advance ends at the working length (no retract after it)
    assert len(peaks) == 33 and len(troughs) == 33
    assert peaks[-1] + 0.5e-3 == pytest.approx(P.target_depth) and depths[-1] == pytest.approx(0.018)
    adv = np.array([p == "advance" for p in phases])
    ret = np.array([p == "retract" for p in phases])
    # inside a phase (not its last, capped tick) the speeds are the set ones
    assert np.median(vz[adv]) == pytest.approx(P.feed_speed)
    assert np.median(vz[ret]) == pytest.approx(-P.retract_speed)
    # time of one stroke: 1.5 mm at 0.5 mm/s plus 1 mm at 2 mm/s, about 3.5 s
    first_retract = phases.index("retract")
    assert first_retract * 0.01 == pytest.approx(3.0, abs=0.011)


def test_stops_advancing_above_the_force_limit():
    """The tooth's reaction reads as negative fz: −3 N is above the 2.5 N limit."""
    ctrl = DrillController(P)
    press = (0.0, 0.0, -3.0, 0.0, 0.0, 0.0)
    depths, vz, _ = run(ctrl, 1e-3, 2000, force=lambda d, k: press, depth=0.004)
    assert np.all(vz < 0.0)
    assert np.all(np.diff(depths) < 0.0)


def test_slows_between_set_point_and_limit():
    ctrl = DrillController(P)
    tw = ctrl.step(0.0, (0.0, 0.0, -1.75, 0.0, 0.0, 0.0), 1e-3)
    assert tw[2] == pytest.approx(P.feed_speed / 2)
    # a pull deeper (positive fz) is no resistance: full feed
    assert ctrl.step(0.0, (0.0, 0.0, 5.0, 0.0, 0.0, 0.0), 1e-3)[2] == pytest.approx(P.feed_speed)


def test_force_limit_holds_the_file_at_the_contact():
    """A wall at 3 mm, 1 N per 10 µm past it: the file settles where −fz = the limit."""
    ctrl = DrillController(P)

    def wall(depth, k):
        return (0.0, 0.0, -max(0.0, depth - 0.003) * 1e5, 0.0, 0.0, 0.0)

    depths, vz, _ = run(ctrl, 1e-3, 20000, force=wall, depth=0.0025)
    assert depths.max() <= 0.003 + 2.5e-5 + 1e-9
    assert -wall(depths[-1], 0)[2] == pytest.approx(2.5, abs=0.01)
    assert not ctrl.done


def test_fz_axial_overrides_the_wrench():
    ctrl = DrillController(P)
    tw = ctrl.step(0.0, (0.0, 0.0, -0.6, 0.0, 0.0, 0.0), 1e-3, fz_axial=-3.0)
    assert tw[2] < 0.0


def test_lateral_axes_follow_the_admittance_and_theta_z_stays_zero(rng):
    ctrl, ref = DrillController(P), Admittance(DRILL)
    depth = 0.0
    for f in rng.normal(0, 0.5, size=(500, 6)) * np.array([1, 1, 1, 0.05, 0.05, 0.05]):
        f = tuple(f)
        tw = ctrl.step(depth, f, 1e-3)
        expected = ref.step(f, 1e-3)
        for i in (0, 1, 3, 4):
            assert tw[i] == expected[i]
        assert tw[5] == 0.0
        depth += tw[2] * 1e-3
    # a lateral push moves the tip along it
    ctrl.reset()
    for _ in range(2000):  # 40 τ
        tw = ctrl.step(0.0, (1.0, -1.0, 0.0, 0.0, 0.0, 0.05), 1e-3)
    assert tw[0] == pytest.approx(1.0 / DRILL.B[0], rel=1e-6) and tw[1] < 0 and tw[5] == 0.0


def test_a_compliant_z_in_the_preset_is_not_used():
    lat = dataclasses.replace(DRILL, compliant=(True,) * 6)
    ctrl = DrillController(DrillParams(lateral=lat))
    assert ctrl.lateral.params.compliant == (True, True, False, True, True, False)


def test_pull_back_retracts_a_set_distance_then_resumes():
    ctrl = DrillController(P)
    dt = 1e-3
    # advance 1 mm, then a 10 ms pull-back request from the rotation state machine
    depths, vz, phases = run(ctrl, dt, 4000, pull=lambda k: 2000 <= k < 2010)
    k0 = 2000
    assert phases[k0] == "pull_back" and vz[k0] == -P.retract_speed
    back = [k for k, p in enumerate(phases) if p == "pull_back"]
    assert depths[back[0]] - depths[back[-1] + 1] == pytest.approx(P.pull_back_distance, abs=1e-9)
    # 0.5 mm at 2 mm/s: 250 ms
    assert len(back) == pytest.approx(250, abs=1)
    assert phases[back[-1] + 1] == "advance" and vz[back[-1] + 1] > 0
    # the stroke's goal is unchanged by the interruption
    assert ctrl.s.goal == pytest.approx(P.peck)


def test_pull_back_request_held_longer_than_the_distance_holds_z():
    ctrl = DrillController(P)
    depths, vz, phases = run(ctrl, 1e-3, 3000, pull=lambda k: 1000 <= k < 2000)
    assert phases[1500] == "pull_back" and vz[1500] == 0.0
    assert phases[2000] == "advance"


def test_withdraw_returns_to_the_start():
    ctrl = DrillController(P)
    depths, _, _ = run(ctrl, 1e-3, 2000)
    ctrl.withdraw()
    depths2, vz2, phases2 = run(ctrl, 1e-3, 2000, depth=depths[-1] + 0.0)
    assert phases2[0] == "withdraw" and vz2[0] == -P.retract_speed
    assert phases2[-1] == "withdrawn" and depths2[-1] == pytest.approx(0.0, abs=1e-9)


def test_bit_for_bit_reproducible(rng):
    forces = [tuple(f) for f in rng.normal(0, 1, size=(3000, 6))]
    a = run(DrillController(P), 1e-3, 3000, force=lambda d, k: forces[k])
    b = run(DrillController(P), 1e-3, 3000, force=lambda d, k: forces[k])
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2]


@pytest.mark.parametrize("change, match", [
    ({"retract": 2.0e-3}, "retract = 0.002 m must be less than peck"),
    ({"force_setpoint": 3.0}, "force_setpoint = 3 N must be below force_limit = 2.5 N"),
    ({"feed_speed": 0.0}, "feed_speed = 0.0 m/s must be a finite number > 0"),
    ({"target_depth": float("nan")}, "target_depth"),
    ({"pull_back_distance": -1e-3}, "pull_back_distance"),
    ({"peck": "deep"}, "peck must be a number"),
])
def test_invalid_params_are_refused(change, match):
    with pytest.raises(InputError, match=match):
        DrillParams(**change)
