"""File-rotation state machine (control.rotation) on scripted current traces.

The traces use the real rig's figures (docs/control.md#current-on-the-real-rig): idle about
37 mA, jams of 20–40 ms peaking at 1.6–3.5 A, single-sample 10 A artefacts, a 1.8 A inrush for
10–20 ms at every start. A trace is a function of time sampled at the rate under test; sample k
is taken at (k + 1)/rate, the machine's own time after k + 1 steps.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dentical.control.rotation import (
    STATES,
    RotationParams,
    RotationStateMachine,
    median3,
    replay_trace,
    run_trace,
)
from dentical.errors import InputError


def trace(rate, duration, jams=(), spikes=(), inrush=((0.0, 0.015),)):
    """Current samples (A): idle ripple, jams (t0, length, peak), spikes at t, inrush windows."""
    n = int(round(duration * rate))
    t = np.arange(1, n + 1) / rate
    i = 0.037 + 0.030 * np.sin(2 * np.pi * 7.3 * t)
    for t0, length in inrush:
        i[(t > t0 - 1e-12) & (t < t0 + length - 1e-12)] = 1.8
    for t0, length, peak in jams:
        i[(t > t0 - 1e-12) & (t < t0 + length - 1e-12)] = peak
    for ts in spikes:
        i[int(round(ts * rate)) - 1] = 10.0
    return t, i


def transitions(t, commands):
    """[(time, state)] whenever the state changes (the first sample included)."""
    out, last = [], None
    for tk, c in zip(t, commands):
        if c.state != last:
            out.append((float(tk), c.state))
            last = c.state
    return out


RATES = (100, 1000)


@pytest.mark.parametrize("rate", RATES)
def test_a_clean_jam_reverses_exactly_once(rate):
    t, i = trace(rate, 3.0, jams=[(1.0, 0.030, 2.5)])
    cmds, sm = run_trace(i, 1.0 / rate)
    assert sm.reversals == 1 and sm.jams == 1
    states = [s for _, s in transitions(t, cmds)]
    assert states == ["START", "CUT", "REVERSE", "RESUME", "CUT"]
    rev = [c for c in cmds if c.state == "REVERSE"]
    assert len(rev) / rate == pytest.approx(0.050)  # 90° at 300 rpm
    assert all(c.rpm == -300.0 and not c.pull_back for c in rev)
    res = [c for c in cmds if c.state == "RESUME"]
    assert len(res) / rate == pytest.approx(0.25)
    assert all(c.rpm == 300.0 and c.pull_back for c in res)
    # detected within 20 ms of the excursion's start
    t_rev = next(tk for tk, s in transitions(t, cmds) if s == "REVERSE")
    assert 1.0 <= t_rev <= 1.02
    assert cmds[-1].state == "CUT" and cmds[-1].rpm == 300.0 and not cmds[-1].alarm


@pytest.mark.parametrize("rate", RATES)
def test_a_single_10A_spike_does_not_reverse(rate):
    t, i = trace(rate, 2.0, spikes=[0.7, 1.3])
    cmds, sm = run_trace(i, 1.0 / rate)
    assert sm.reversals == 0 and sm.jams == 0
    assert sm.spikes_ignored == 2
    assert all(c.state in ("START", "CUT") for c in cmds)


@pytest.mark.parametrize("rate", RATES)
def test_the_start_inrush_does_not_reverse(rate):
    t, i = trace(rate, 1.0, inrush=[(0.0, 0.020)])
    cmds, sm = run_trace(i, 1.0 / rate)
    assert sm.reversals == 0
    # without blanking the same inrush would be taken for a jam: the test can fail
    _, unblanked = run_trace(i, 1.0 / rate, RotationParams(blanking=0.0))
    assert unblanked.reversals == 1


@pytest.mark.parametrize("rate", RATES)
def test_the_inrush_of_reversal_and_resume_is_blanked(rate):
    t, i = trace(rate, 3.0, jams=[(1.0, 0.030, 2.5)])
    cmds, _ = run_trace(i, 1.0 / rate)
    starts = [(tk, 0.020) for tk, s in transitions(t, cmds) if s in ("REVERSE", "RESUME")]
    t, i = trace(rate, 3.0, jams=[(1.0, 0.030, 2.5)], inrush=[(0.0, 0.015), *starts])
    cmds2, sm = run_trace(i, 1.0 / rate)
    assert sm.reversals == 1
    assert [c.state for c in cmds2] == [c.state for c in cmds]


@pytest.mark.parametrize("rate", RATES)
def test_repeated_jams_in_the_window_retract_with_alarm(rate):
    t, i = trace(rate, 4.0, jams=[(1.0, 0.03, 2.0), (1.6, 0.04, 3.5), (2.2, 0.02, 1.6)])
    cmds, sm = run_trace(i, 1.0 / rate)
    assert sm.reversals == 3
    states = [s for _, s in transitions(t, cmds)]
    assert states == ["START", "CUT", "REVERSE", "RESUME", "CUT", "REVERSE", "RESUME", "CUT",
                      "REVERSE", "RETRACT"]
    last = cmds[-1]
    assert (last.rpm, last.pull_back, last.alarm, last.state) == (0.0, True, True, "RETRACT")
    # the third reversal still frees the file before the retract
    t_rev3 = [tk for tk, s in transitions(t, cmds) if s == "REVERSE"][-1]
    t_ret = [tk for tk, s in transitions(t, cmds) if s == "RETRACT"][0]
    assert t_ret - t_rev3 == pytest.approx(0.050)
    # latched: more current, stop() and start() leave it; reset() clears it
    for _ in range(10):
        assert sm.step(3.0, 1.0 / rate).state == "RETRACT"
    sm.stop()
    sm.start()
    assert sm.step(0.0, 1.0 / rate).alarm
    sm.reset()
    assert sm.state == "IDLE" and sm.reversals == 0 and not sm.command.alarm


@pytest.mark.parametrize("rate", RATES)
def test_jams_spread_beyond_the_window_do_not_retract(rate):
    t, i = trace(rate, 6.0, jams=[(1.0, 0.03, 2.0), (2.5, 0.03, 2.0), (4.0, 0.03, 2.0)])
    cmds, sm = run_trace(i, 1.0 / rate)
    assert sm.reversals == 3 and cmds[-1].state == "CUT" and not any(c.alarm for c in cmds)


def test_100Hz_and_1kHz_give_the_same_decisions():
    """One scenario of every kind; the state sequences agree and the times within 20 ms."""
    kw = dict(jams=[(0.8, 0.025, 1.6), (2.0, 0.04, 3.5), (5.0, 0.03, 2.2), (5.6, 0.03, 2.2),
                    (6.1, 0.02, 2.0)],
              spikes=[0.5, 1.5, 3.3, 4.4], inrush=[(0.0, 0.02)])
    results = {}
    for rate in RATES:
        t, i = trace(rate, 8.0, **kw)
        cmds, sm = run_trace(i, 1.0 / rate)
        results[rate] = (transitions(t, cmds), sm)
    (tr100, sm100), (tr1k, sm1k) = results[100], results[1000]
    assert [s for _, s in tr100] == [s for _, s in tr1k]
    assert "RETRACT" in [s for _, s in tr100]
    for (ta, _), (tb, _) in zip(tr100, tr1k):
        assert abs(ta - tb) <= 0.020
    assert sm100.reversals == sm1k.reversals == 5
    assert sm100.spikes_ignored == sm1k.spikes_ignored == 4


def test_excursion_length_and_debounce():
    # at 100 Hz a 20 ms excursion is two samples: the median passes it
    _, i = trace(100, 2.0, jams=[(1.0, 0.020, 1.6)])
    assert run_trace(i, 0.01)[1].reversals == 1
    # at 1 kHz a 3 ms burst passes the median but not the 5 ms debounce; 20 ms does
    _, i = trace(1000, 2.0, jams=[(1.0, 0.003, 3.0)])
    assert run_trace(i, 0.001)[1].reversals == 0
    _, i = trace(1000, 2.0, jams=[(1.0, 0.020, 1.6)])
    assert run_trace(i, 0.001)[1].reversals == 1


@pytest.mark.parametrize("rate", RATES)
def test_disabled_never_reverses(rate):
    t, i = trace(rate, 4.0, jams=[(1.0, 0.03, 2.0), (1.6, 0.04, 3.5), (2.2, 0.5, 3.0)])
    cmds, sm = run_trace(i, 1.0 / rate, RotationParams(enabled=False))
    assert sm.reversals == 0 and sm.jams == 3
    assert all(c.state in ("START", "CUT") and c.rpm == 300.0 for c in cmds)


def test_a_jam_during_resume_reverses_again():
    rate = 1000
    t, i = trace(rate, 2.0, jams=[(1.0, 0.03, 2.5), (1.2, 0.03, 2.5)])  # the second in RESUME
    cmds, sm = run_trace(i, 1.0 / rate)
    states = [s for _, s in transitions(t, cmds)]
    assert states == ["START", "CUT", "REVERSE", "RESUME", "REVERSE", "RESUME", "CUT"]
    assert sm.reversals == 2


def test_reverse_by_time_or_angle():
    assert RotationParams().reverse_duration == pytest.approx(0.05)
    assert RotationParams(reverse_angle=None, reverse_time=0.12).reverse_duration == 0.12
    assert RotationParams(reverse_angle=math.pi, reverse_time=0.04).reverse_duration == 0.04
    assert RotationParams(reverse_rpm=150.0).reverse_duration == pytest.approx(0.1)
    t, i = trace(1000, 2.0, jams=[(1.0, 0.03, 2.5)])
    cmds, _ = run_trace(i, 0.001, RotationParams(reverse_angle=None, reverse_time=0.12))
    assert sum(c.state == "REVERSE" for c in cmds) == 120


def test_idle_until_started_and_stop():
    sm = RotationStateMachine()
    assert sm.step(0.03, 0.001) == (0.0, False, False, "IDLE")
    sm.start()
    assert sm.step(1.8, 0.001).state == "START"
    sm.stop()
    assert sm.step(0.03, 0.001).rpm == 0.0


def test_non_finite_samples_hold_the_last_value():
    t, i = trace(1000, 1.0)
    i[500:510] = np.nan
    i[600] = np.inf
    cmds, sm = run_trace(i, 0.001)
    assert sm.invalid_samples == 11 and sm.reversals == 0


def test_variable_dt_and_reproducibility(rng):
    t, i = trace(1000, 3.0, jams=[(1.0, 0.03, 2.5)], spikes=[2.0])
    i = i + rng.normal(0, 0.01, len(i))
    dts = rng.uniform(0.0008, 0.0012, len(i))
    a, sm_a = run_trace(i, dts)
    b, sm_b = run_trace(list(i), list(dts))
    assert a == b and sm_a.s == sm_b.s
    assert sm_a.reversals == 1


@pytest.mark.parametrize("change, match", [
    ({"threshold": 0.0}, "threshold = 0.0 A must be a finite number > 0"),
    ({"threshold": float("nan")}, "threshold"),
    ({"debounce": -0.001}, "debounce = -0.001 s must be a finite number ≥ 0"),
    ({"blanking": float("inf")}, "blanking"),
    ({"cut_rpm": 0}, "cut_rpm"),
    ({"reverse_angle": None}, "give reverse_angle"),
    ({"reverse_time": -1.0}, "reverse_time"),
    ({"max_reversals": 0}, "max_reversals = 0 must be a whole number ≥ 1"),
    ({"max_reversals": 2.5}, "max_reversals"),
    ({"window": 0.0}, "window"),
    ({"threshold": "high"}, "threshold must be a number"),
])
def test_invalid_params_are_refused(change, match):
    with pytest.raises(InputError, match=match):
        dataclasses.replace(RotationParams(), **change)


@pytest.mark.parametrize("dt", [0.0, -0.01, float("nan")])
def test_bad_dt_is_refused(dt):
    with pytest.raises(InputError, match="dt"):
        RotationStateMachine().step(0.03, dt)


# --- replay_trace: the array replay and its fast path -----------------------------------------


def test_median3_is_the_median_of_each_window(rng):
    x = rng.normal(0.0, 1.0, 50)
    padded = np.concatenate(([x[0], x[0]], x))
    expected = np.median(np.stack([padded[:-2], padded[1:-1], padded[2:]]), axis=0)
    assert np.array_equal(median3(x), expected)
    assert median3(np.array([])).shape == (0,)


@pytest.mark.parametrize("rate", RATES)
def test_replay_trace_agrees_with_run_trace(rate):
    t, i = trace(rate, 8.0, jams=[(1.0, 0.03, 2.5), (3.0, 0.03, 2.5), (3.6, 0.04, 2.0),
                                  (4.2, 0.03, 3.0)], spikes=[0.5, 2.0, 2.5])
    cmds, sm = run_trace(i, 1.0 / rate)
    rep = replay_trace(i, 1.0 / rate)
    assert [STATES[k] for k in rep.states] == [c.state for c in cmds]
    assert rep.machine.s == sm.s
    # the events: where each jam was detected and which samples were the spikes
    assert np.array_equal(t[rep.jam], [tk for (tk, s) in transitions(t, cmds) if s == "REVERSE"])
    assert np.allclose(t[rep.spike], [0.5, 2.0, 2.5])
    assert rep.machine.spikes_ignored == 3 and rep.machine.s.state == "RETRACT"


def _segments():
    """One piece of a trace: (kind, length in samples, level in A)."""
    return st.tuples(st.sampled_from(["quiet", "quiet", "jam", "spike", "nan", "near"]),
                     st.integers(1, 120), st.floats(0.0, 4.0))


@given(pieces=st.lists(_segments(), min_size=1, max_size=25),
       variable_dt=st.booleans(),
       rate=st.sampled_from([100.0, 1000.0, 2500.0]),
       threshold=st.floats(0.2, 1.0), debounce=st.floats(0.0, 0.02),
       blanking=st.floats(0.0, 0.08), pull_back=st.floats(0.0, 0.3),
       max_reversals=st.integers(1, 4), window=st.floats(0.05, 3.0), enabled=st.booleans(),
       start=st.booleans(), seed=st.integers(0, 2**16))
def test_the_fast_path_is_exactly_stepping_every_sample(pieces, variable_dt, rate, threshold,
                                                        debounce, blanking, pull_back,
                                                        max_reversals, window, enabled, start,
                                                        seed):
    """Skipping quiet stretches changes nothing: states, events and the final state, bit for bit."""
    r = np.random.default_rng(seed)
    parts = []
    for kind, n, level in pieces:
        base = 0.04 + 0.02 * r.standard_normal(n)
        if kind == "jam":
            base = np.full(n, threshold + 0.1 + level)
        elif kind == "spike":
            base[r.integers(n)] = threshold + level + 0.01
        elif kind == "nan":
            base[r.integers(n)] = np.nan
        elif kind == "near":  # hovering about the threshold
            base = threshold + 0.02 * r.standard_normal(n)
        parts.append(base)
    x = np.concatenate(parts)
    dt = r.uniform(0.5, 1.5, len(x)) / rate if variable_dt else 1.0 / rate
    p = RotationParams(threshold=threshold, debounce=debounce, blanking=blanking,
                       pull_back_time=pull_back, max_reversals=max_reversals, window=window,
                       enabled=enabled)
    fast = replay_trace(x, dt, p, start=start)
    slow = replay_trace(x, dt, p, start=start, fast=False)
    assert np.array_equal(fast.states, slow.states)
    assert np.array_equal(fast.jam, slow.jam) and np.array_equal(fast.spike, slow.spike)
    assert fast.machine.s == slow.machine.s  # every accumulator, to the last bit
    # and stepping every sample is the live machine's own run_trace
    cmds, sm = run_trace(x, dt, p, start=start)
    assert [STATES[k] for k in slow.states] == [c.state for c in cmds]
    assert slow.machine.s == sm.s
    assert int(slow.jam.sum()) == sm.jams and int(slow.spike.sum()) == sm.spikes_ignored


def test_the_fast_path_is_taken_and_exact_on_a_long_trace(rng):
    """A 60 s trace at 1 kHz: the skipped stretches sum dt as 60 000 steps would."""
    t, i = trace(1000, 60.0, jams=[(k * 7.3 + 1.0, 0.03, 2.5) for k in range(8)],
                 spikes=[k * 3.1 + 0.5 for k in range(19)])
    i = i + rng.normal(0.0, 0.01, len(i))
    fast, slow = replay_trace(i, 0.001), replay_trace(i, 0.001, fast=False)
    assert fast.machine.s == slow.machine.s and np.array_equal(fast.states, slow.states)
    assert fast.machine.s.t == sum([0.001] * len(i))  # a plain left-to-right sum, bit for bit
    assert fast.machine.reversals == 8 and fast.machine.spikes_ignored == 19


@pytest.mark.parametrize("dt, match", [
    ([0.001, 0.0, 0.001], "dt = 0.0 s at sample 1"),
    ([0.001, 0.001, float("nan")], "at sample 2"),
    ([0.001, 0.001], "3 current samples but 2 dt values"),
])
def test_replay_trace_refuses_bad_dt(dt, match):
    with pytest.raises(InputError, match=match):
        replay_trace([0.04, 0.04, 0.04], dt)
