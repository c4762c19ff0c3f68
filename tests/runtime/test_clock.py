"""The wall clock: ticks on time, a late target returns at once, lateness recorded."""

from __future__ import annotations

import statistics
import time

from dentical.runtime.clock import WallClock


def test_ticks_at_500_hz_return_on_time():
    clock = WallClock()
    t = clock.now()
    for _ in range(100):
        t += 0.002
        clock.sleep_until(t)
        assert clock.now() >= t  # never early
    late = clock.lateness
    assert len(late) == 100 and min(late) >= 0.0
    # loose bounds: this runs beside other tests on two cores
    assert statistics.median(late) < 5e-4
    assert max(late) < 0.02


def test_a_past_target_returns_at_once():
    clock = WallClock()
    w0 = time.perf_counter()
    clock.sleep_until(-1.0)
    assert time.perf_counter() - w0 < 1e-3
    assert clock.lateness[0] > 0.9
