"""Wrench conditioning (control.filters): exact low-pass, hysteresis deadband, their chain."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dentical.control.filters import (
    DEADBAND_OFF,
    DEADBAND_ON,
    Deadband,
    LowPass,
    WrenchFilter,
    deadband,
    low_pass,
    low_pass_alpha,
)
from dentical.errors import InputError

# --- low-pass ----------------------------------------------------------------------------------


@pytest.mark.parametrize("fc, dt", [(20.0, 1e-3), (20.0, 1e-2), (5.0, 1e-3), (100.0, 2e-3), (1.0, 0.5)])
def test_step_response_is_the_closed_form(fc, dt):
    """From rest, a unit step reads 1 − (1 − α)^k k samples later, α = 1 − exp(−2π·fc·dt)."""
    alpha = 1.0 - math.exp(-2.0 * math.pi * fc * dt)
    assert low_pass_alpha(fc, dt) == pytest.approx(alpha, rel=1e-14)
    lp = LowPass(fc, n=6)
    assert lp.step((0.0,) * 6, dt) == (0.0,) * 6
    for k in range(1, 200):
        y = lp.step((1.0, 2.0, -1.0, 0.1, 0.0, 5.0), dt)
        expected = 1.0 - (1.0 - alpha) ** k
        np.testing.assert_allclose(y, np.array([1.0, 2.0, -1.0, 0.1, 0.0, 5.0]) * expected,
                                   rtol=1e-12, atol=1e-15)


def test_state_starts_from_the_first_sample():
    lp = LowPass(20.0, n=3)
    assert lp.value is None
    assert lp.step((1.0, -2.0, 3.0), 1e-3) == (1.0, -2.0, 3.0)
    assert lp.step((1.0, -2.0, 3.0), 1e-3) == (1.0, -2.0, 3.0)  # no transient from zero
    lp.reset()
    assert lp.step((7.0, 7.0, 7.0), 1e-3) == (7.0, 7.0, 7.0)


def test_exact_for_any_dt_split():
    """Two half steps of a held input equal one full step: the cut-off does not depend on dt."""
    a, b = LowPass(20.0, 1), LowPass(20.0, 1)
    a.step((0.0,), 1e-3)
    b.step((0.0,), 1e-3)
    for _ in range(50):
        y_full = a.step((1.0,), 2e-3)[0]
        b.step((1.0,), 1e-3)
        y_half = b.step((1.0,), 1e-3)[0]
        assert y_full == pytest.approx(y_half, rel=1e-13)


def test_low_pass_batch_matches_per_tick(rng):
    x = rng.normal(size=(300, 6))
    dts = rng.uniform(5e-4, 2e-3, size=300)
    for dt in (1e-3, dts):
        lp = LowPass(20.0)
        per_tick = [lp.step(row, float(d)) for row, d in zip(x, np.broadcast_to(dt, 300))]
        np.testing.assert_allclose(low_pass(x, dt, 20.0), per_tick, rtol=0, atol=1e-14)


@pytest.mark.parametrize("fc", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_cutoff_is_refused(fc):
    with pytest.raises(InputError, match="fc"):
        LowPass(fc)


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan")])
def test_bad_dt_is_refused(dt):
    lp = LowPass()
    lp.step((0.0,) * 6, 1e-3)
    with pytest.raises(InputError, match="dt"):
        lp.step((1.0,) * 6, dt)


# --- deadband ----------------------------------------------------------------------------------


def test_defaults_are_one_percent_of_the_mini40_range():
    assert DEADBAND_ON == (0.4, 0.4, 0.4, 0.02, 0.02, 0.02)
    assert DEADBAND_OFF == pytest.approx((0.2, 0.2, 0.2, 0.01, 0.01, 0.01))


def _ramp(lo, hi, step):
    n = int(round(abs(hi - lo) / step))
    return [lo + (hi - lo) * k / n for k in range(n + 1)]


def test_hysteresis_on_a_ramp_up_and_down():
    """Up: nothing until 0.4, then continuous from 0. Down: passes (minus 0.2) until 0.2."""
    db = Deadband(on=(0.4,), off=(0.2,))
    up = _ramp(0.0, 1.0, 0.001)
    down = _ramp(1.0, 0.0, 0.001)
    y_up = [db.step((x,))[0] for x in up]
    flags_after_up = db.active
    y_down = [db.step((x,))[0] for x in down]
    x_up, x_down = np.array(up), np.array(down)
    assert len(up) == len(down) == 1001
    y_up, y_down = np.array(y_up), np.array(y_down)
    assert np.all(y_up[x_up <= 0.4] == 0.0)
    # the band relaxes from 0.4 to 0.2 as the input grows from 0.4 to 0.6, then stays there
    relax = (x_up > 0.4) & (x_up < 0.6)
    np.testing.assert_allclose(y_up[relax], 2 * x_up[relax] - 0.8, atol=1e-12)
    np.testing.assert_allclose(y_up[x_up >= 0.6], x_up[x_up >= 0.6] - 0.2, atol=1e-12)
    assert flags_after_up == (True,)
    # on the way down the axis stays active down to 0.2: the hysteresis
    np.testing.assert_allclose(y_down[x_down >= 0.2], x_down[x_down >= 0.2] - 0.2, atol=1e-12)
    assert np.all(y_down[x_down < 0.2] == 0.0)
    assert db.active == (False,)
    # the same input gives different outputs on the two branches inside the band
    i_up, i_down = int(np.argmin(abs(x_up - 0.3))), int(np.argmin(abs(x_down - 0.3)))
    assert y_up[i_up] == 0.0 and y_down[i_down] == pytest.approx(0.1)


def test_negative_side_is_symmetric():
    a, b = Deadband((0.4,), (0.2,)), Deadband((0.4,), (0.2,))
    for x in _ramp(0.0, 1.0, 0.01) + _ramp(1.0, -1.0, 0.01) + _ramp(-1.0, 0.0, 0.01):
        assert a.step((x,))[0] == -b.step((-x,))[0]


def test_continuity_at_the_band_edges():
    """Pick-up at `on` starts from 0, drop-out at `off` ends at 0: no step on either edge."""
    db = Deadband((0.4,), (0.2,))
    eps = 1e-9
    assert db.step((0.4,))[0] == 0.0  # at the edge: not yet
    y = db.step((0.4 + eps,))[0]
    assert db.active == (True,) and 0.0 <= y <= 2 * eps + 1e-15
    for x in _ramp(0.4, 0.8, 0.001):
        db.step((x,))
    assert db.step((0.2 + eps,))[0] == pytest.approx(eps, abs=1e-12)
    assert db.active == (True,)
    assert db.step((0.2 - eps,))[0] == 0.0
    assert db.active == (False,)


@given(path=st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=200))
def test_output_is_continuous_along_any_path(path):
    """|Δy| ≤ 2·|Δx| sample to sample (slope 2 while the band relaxes): no jumps anywhere."""
    db = Deadband((0.4,), (0.2,))
    ys = [db.step((x,))[0] for x in path]
    for k in range(1, len(path)):
        assert abs(ys[k] - ys[k - 1]) <= 2.0 * abs(path[k] - path[k - 1]) + 1e-12
        assert abs(ys[k]) <= max(abs(path[k]) - 0.2, 0.0) + 1e-12  # never more than |x| − off
        assert ys[k] == 0.0 or math.copysign(1.0, ys[k]) == math.copysign(1.0, path[k])


def test_residual_compensation_error_never_creeps(rng):
    """0.03 N RMS noise (the gravity fit's residual) and 2 mN·m on torques: the output is zero."""
    noise = np.concatenate([rng.normal(0, 0.03, (5000, 3)), rng.normal(0, 0.002, (5000, 3))], axis=1)
    db = Deadband()
    assert all(db.step(row) == (0.0,) * 6 for row in noise)


def test_plain_deadband_and_pass_through():
    plain = Deadband((0.4,), (0.4,))
    assert plain.step((0.5,))[0] == pytest.approx(0.1)
    assert plain.step((0.39,))[0] == 0.0
    through = Deadband((0.0,), (0.0,))
    assert through.step((0.123,))[0] == 0.123 and through.step((-0.5,))[0] == -0.5


def test_deadband_batch_matches_per_tick(rng):
    x = np.cumsum(rng.normal(0, 0.05, size=(2000, 6)), axis=0) * np.array([1, 1, 1, 0.05, 0.05, 0.05])
    db = Deadband()
    per_tick = np.array([db.step(row) for row in x])
    np.testing.assert_allclose(deadband(x), per_tick, rtol=0, atol=1e-15)
    assert np.count_nonzero(per_tick) > 1000  # the walk did leave the band


@pytest.mark.parametrize("on, off, match", [
    ((0.4, -0.1), None, r"on\[1\]"),
    ((0.4, 0.4), (0.2, 0.5), r"off\[1\] = 0.5 must lie in \[0, on\[1\]"),
    ((0.4, float("nan")), None, r"on\[1\]"),
    ((0.4, 0.4), (0.2,), "2 axes but 'off' has 1"),
])
def test_bad_bands_are_refused(on, off, match):
    with pytest.raises(InputError, match=match):
        Deadband(on, off)


# --- chain -------------------------------------------------------------------------------------


def test_wrench_filter_is_low_pass_then_deadband(rng):
    x = rng.normal(0, 1.0, size=(500, 6))
    wf, lp, db = WrenchFilter(), LowPass(), Deadband()
    for row in x:
        out = wf.step(row, 1e-3)
        smoothed = lp.step(row, 1e-3)
        assert out == db.step(smoothed)
        assert wf.smoothed == smoothed
    wf.reset()
    assert wf.smoothed is None and wf.deadband.active == (False,) * 6
