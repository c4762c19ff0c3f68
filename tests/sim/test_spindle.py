"""The simulated spindle (dentical.sim.spindle): speed lag, angle, current, inrush, spikes.

docs/simulation.md#motor-current, docs/control.md#current-on-the-real-rig.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dentical.errors import InputError
from dentical.sim.spindle import RPM, SimSpindle, SpindleParams

QUIET = SpindleParams(noise=0.0, spike_rate=0.0)


def _currents(sp: SimSpindle, n: int, torque: float = 0.0, dt: float = 1e-3) -> np.ndarray:
    return np.array([sp.step(dt, torque) for _ in range(n)])


def test_idle_current_statistics():
    sp = SimSpindle(SpindleParams(spike_rate=0.0), np.random.default_rng(1))
    sp.command(400)
    i = _currents(sp, 40000)[100:]  # after the start's inrush
    # the rig's idle: 37 ± 35 mA
    assert i.mean() == pytest.approx(0.037, abs=0.001)
    assert i.std() == pytest.approx(0.035, rel=0.03)
    assert abs(np.corrcoef(i[:-1], i[1:])[0, 1]) < 0.03


def test_current_follows_the_torque():
    sp = SimSpindle(QUIET)
    sp.command(400)
    _currents(sp, 100)
    p = sp.params
    for tau in (0.0, 0.008, 0.015, -0.022, 0.0145):
        assert sp.step(1e-3, tau) == pytest.approx(p.i0 + abs(tau) / p.k_t, abs=1e-15)
    # the operating torque 0.8–2.2 N·cm reads a few hundred mA above idle; the rig's 400 mA
    # threshold sits at about 1.45 N·cm
    assert 0.15 < 0.008 / p.k_t < 0.25 and 0.45 < 0.022 / p.k_t < 0.6
    assert (0.4 - p.i0) * p.k_t == pytest.approx(0.0145, abs=0.0003)


def test_speed_lag_and_angle_are_the_first_order_closed_form():
    tau = 0.01
    sp = SimSpindle(SpindleParams(tau=tau, noise=0.0, spike_rate=0.0))
    sp.command(600)
    w = 600 * RPM
    t = 0.0
    for _ in range(100):
        sp.step(1e-3)
        t += 1e-3
        assert sp.omega == pytest.approx(w * (1 - math.exp(-t / tau)), rel=1e-12)
    assert sp.rpm == pytest.approx(600 * (1 - math.exp(-t / tau)), rel=1e-12)
    assert sp.angle == pytest.approx(w * (t - tau * (1 - math.exp(-t / tau))), rel=1e-12)
    sp.command(5000)
    assert sp.commanded_rpm == sp.params.max_rpm


def _inrush_samples(i: np.ndarray, i0: float) -> int:
    return int(np.sum(i > i0 + 0.5))


def test_inrush_at_starts_only():
    sp = SimSpindle(QUIET, np.random.default_rng(3))
    i0 = sp.params.i0
    sp.command(400)  # start from rest
    i = _currents(sp, 200)
    n = _inrush_samples(i, i0)
    assert 10 <= n <= 20 and np.all(i[:n] > i0 + 1.6) and np.all(i[:n] < i0 + 2.0)
    assert np.all(i[n:] == pytest.approx(i0))
    sp.command(400)  # the same command again: not a start
    sp.command(450)
    assert _inrush_samples(_currents(sp, 100), i0) == 0
    sp.command(-400)  # a reversal is a start (docs/simulation.md#motor-current)
    assert 10 <= _inrush_samples(_currents(sp, 100), i0) <= 20
    sp.command(0)
    _currents(sp, 5)
    sp.command(-400)  # back on while still turning the same way: not from rest
    assert _inrush_samples(_currents(sp, 100), i0) == 0
    sp.stop()
    _currents(sp, 300)
    sp.command(300)  # from rest again
    assert 10 <= _inrush_samples(_currents(sp, 100), i0) <= 20
    assert sp.starts == 3
    no_rev = SimSpindle(SpindleParams(noise=0.0, spike_rate=0.0, inrush_on_reversal=False))
    no_rev.command(400)
    _currents(no_rev, 200)
    no_rev.command(-400)
    assert _inrush_samples(_currents(no_rev, 100), i0) == 0


def test_spike_rate_and_shape():
    rate, T, dt = 5.0, 200.0, 1e-3
    sp = SimSpindle(SpindleParams(noise=0.0, spike_rate=rate), np.random.default_rng(4))
    i = _currents(sp, int(T / dt))
    spikes = np.flatnonzero(i > 1.0)
    expected = rate * T
    assert abs(len(spikes) - expected) < 4 * math.sqrt(expected)
    assert np.all(i[spikes] >= 5.0) and np.all(i[spikes] <= 10.0)
    assert np.mean(np.diff(spikes) == 1) < 0.02  # single samples (two in a row only by chance)
    # the default: occasional, ~0.2 /s
    assert SpindleParams().spike_rate == pytest.approx(0.2)


def test_same_seed_same_currents():
    def run(seed):
        sp = SimSpindle(rng=np.random.default_rng(seed))
        out = []
        for k in range(20000):
            if k % 5000 == 0:
                sp.command(400 if (k // 5000) % 2 == 0 else -400)
            out.append(sp.step(1e-3, 0.01))
        return out, sp.angle

    assert run(11) == run(11)
    assert run(11)[0] != run(12)[0]


def test_parameters_are_validated():
    for kw, name in [({"tau": -1.0}, "tau"), ({"k_t": 0.0}, "k_t"), ({"noise": -0.1}, "noise"),
                     ({"inrush_duration": (0.02, 0.01)}, "inrush_duration"),
                     ({"spike_rate": -1.0}, "spike_rate"), ({"max_rpm": 0.0}, "max_rpm")]:
        with pytest.raises(InputError, match=name):
            SpindleParams(**kw)
    sp = SimSpindle()
    with pytest.raises(InputError, match="rpm"):
        sp.command(math.nan)
    with pytest.raises(InputError, match="dt"):
        sp.step(-1e-3)
