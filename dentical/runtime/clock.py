"""The wall clock of a run on real devices: ticks on time, lateness measured.

:class:`WallClock` implements :class:`dentical.backends.base.Clock` on ``time.perf_counter``.
``sleep_until`` sleeps most of the wait and spins the last ``spin`` seconds: a plain
``time.sleep`` wakes 50–100 µs late on Linux and far later under load, while spinning the whole
period would take a core from the device threads. It keeps each tick's lateness (how long
after its target time it returned), so a run can report its jitter (docs/hardware.md#timing).
``on_tick``, if set, is called the moment each wait ends, before anything else of the tick:
the rig sends the previous tick's velocity command there (:class:`dentical.runtime.devices.PacedArm`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["WallClock"]


class WallClock:
    """Seconds since construction on the monotonic high-resolution clock.

    Parameters
    ----------
    spin : float
        The last part of every wait spent polling the clock instead of sleeping (s); default
        0.3 ms.
    keep : int
        How many of the latest lateness figures to keep (s each).
    """

    def __init__(self, spin: float = 3e-4, keep: int = 1_000_000) -> None:
        self._t0 = time.perf_counter()
        self._spin = float(spin)
        self._keep = int(keep)
        #: how late each ``sleep_until`` returned after its target (s), oldest first
        self.lateness: list[float] = []
        #: called with no arguments as each wait ends (see the module notes), or None
        self.on_tick: Callable[[], None] | None = None

    def now(self) -> float:
        """Time since construction (s)."""
        return time.perf_counter() - self._t0

    def sleep_until(self, t: float) -> None:
        """Return at ``t`` (s on this clock) or as soon after as possible; a past ``t`` returns."""
        target = self._t0 + t
        pc, spin = time.perf_counter, self._spin
        while True:
            rem = target - pc()
            if rem <= 0.0:
                break
            if rem > spin:
                time.sleep(rem - spin)
        late = pc() - target
        if self.on_tick is not None:
            self.on_tick()
        if len(self.lateness) < self._keep:
            self.lateness.append(late)
