"""The real rig behind the backend protocols, for ``dentical run --robot --ft --spindle``.

:func:`open_rig` connects the Meca500 (:mod:`dentical.backends.meca500`), the Net F/T box
(:mod:`dentical.backends.netft`) and the spindle drive (:mod:`dentical.backends.spindle_canopen`,
or a simulated motor with ``sim``), on one :class:`~dentical.runtime.clock.WallClock`, and
closes all of them on the way out, whatever happens (docs/hardware.md#the-first-supervised-run).
Two policies live here rather than in a backend, because they are the run's, not the device's:

* :class:`GuardedSensor` turns sequence gaps of the RDT stream into a sensor fault:
  ``max_gap`` records or more lost between two reads of the loss counter, 10 ms apart (5 at
  1 kHz: as long as the supervisor's 5 ms staleness limit), or more than ``max_lost`` records
  lost within a second. A stall needs no policy: the
  latest sample keeps its receive time, and the supervisor stops on its age.
* :class:`PacedArm` sends each tick's velocity command at the start of the next tick, on the
  clock's edge (:attr:`WallClock.on_tick`), instead of at the end of the tick's computation:
  the commands then leave as regularly as the clock wakes, not as irregularly as a tick's
  computation takes, sharing one interpreter with the device clients' threads. The cost is a
  fixed delay of one period (2 ms at 500 Hz) between a reading and the command made of it;
  a stop is never delayed (docs/hardware.md#timing).
* :class:`WallSimSpindle` is the simulated motor on the wall clock, for a real arm and sensor
  with ``--spindle sim`` (no file in a canal: its current is the idle current with noise).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from dataclasses import dataclass

from dentical.backends.base import SpindleState, WrenchSample
from dentical.kinematics.robot import SerialRobot
from dentical.runtime.clock import WallClock

__all__ = [
    "DeviceOptions",
    "GuardedSensor",
    "PacedArm",
    "Rig",
    "WallSimSpindle",
    "jitter_figures",
    "open_rig",
    "switch_interval",
]

#: a gap of this many RDT records (1 ms each) stops the run: the staleness limit's length
MAX_GAP = 5
#: more records than this lost within one second stop the run (a lossy link)
MAX_LOST_PER_S = 20
#: how often the loss counter is read (s): a gap shows within this, a stall at once by its age
CHECK_EVERY = 0.01


@dataclass(frozen=True)
class DeviceOptions:
    """Where the devices are, as ``dentical run`` gives them.

    Attributes
    ----------
    robot : str
        ``HOST[:PORT]`` of the Meca500.
    ft : str
        ``HOST[:RDT_PORT]`` of the Net F/T box.
    ft_http_port : int
        Its web server's port (``netftapi2.xml``).
    spindle : str
        ``can:INTERFACE:CHANNEL:NODE``, ``can:CHANNEL:NODE``, or ``sim``.
    spindle_watchdog : float
        The drive's watchdog on dentical's heartbeat (s; 0 = none), see
        :meth:`~dentical.backends.spindle_canopen.CanopenSpindle.connect`.
    """

    robot: str
    ft: str
    ft_http_port: int = 80
    spindle: str = "sim"
    spindle_watchdog: float = 0.1


class GuardedSensor:
    """A :class:`~dentical.backends.netft.NetFTSensor` whose sequence gaps become faults.

    Parameters
    ----------
    sensor : NetFTSensor
        Started; it has ``read()``, ``lost`` and ``where``.
    clock : callable
        The run's clock (s).
    max_gap, max_lost : int
        The policy of the module notes.
    """

    def __init__(self, sensor, clock, max_gap: int = MAX_GAP, max_lost: int = MAX_LOST_PER_S):
        self._s = sensor
        self._clock = clock
        self.max_gap, self.max_lost = int(max_gap), int(max_lost)
        self._lost0 = self._lost = int(sensor.lost)
        self._window: list[tuple[float, int]] = []
        self._checked = -math.inf
        self.fault: str | None = None

    @property
    def lost(self) -> int:
        """Records lost since the run started."""
        return self._lost - self._lost0

    def read(self) -> WrenchSample | None:
        """The latest sample; after a gap over the policy, the same sample marked faulty."""
        s = self._s.read()
        if s is None:
            return None
        now = self._clock()
        if self.fault is None and now - self._checked >= CHECK_EVERY:
            # the loss counter is a query of the client (≈ 20 µs): not every tick
            self._checked = now
            lost = int(self._s.lost)
            if lost != self._lost:
                gap, self._lost = lost - self._lost, lost
                self._window = [(t, n) for t, n in self._window if now - t < 1.0] + [(now, gap)]
                recent = sum(n for _, n in self._window)
                if gap >= self.max_gap:
                    self.fault = (f"{self._s.where}: sequence gap, {gap} records lost within "
                                  f"{CHECK_EVERY * 1e3:g} ms (≥ {self.max_gap}: the stream stalled)")
                elif recent > self.max_lost:
                    self.fault = (f"{self._s.where}: {recent} records lost within 1 s "
                                  f"(over {self.max_lost}: a lossy link)")
        if self.fault is not None:
            return s._replace(ok=False, fault=self.fault)
        if not s.ok and s.fault is None:
            return s._replace(fault=f"{self._s.where}: the box reports a status error")
        return s

    def close(self) -> None:
        self._s.close()


class PacedArm:
    """An arm whose velocity commands go out at the clock's tick edges (module notes).

    Parameters
    ----------
    arm : ArmBackend
        The arm itself; everything but ``command_velocity`` and ``stop`` passes straight to it.
    """

    def __init__(self, arm) -> None:
        self._arm = arm
        self.robot = arm.robot
        self._pending = None

    def read(self):
        return self._arm.read()

    def command_velocity(self, qdot) -> None:
        """Hold ``qdot`` (rad/s) for the next :meth:`release`; a newer command replaces it."""
        self._pending = qdot

    def release(self) -> None:
        """Send the held command, if any: the clock calls this as each tick begins."""
        qdot, self._pending = self._pending, None
        if qdot is not None:
            self._arm.command_velocity(qdot)

    def stop(self) -> None:
        """Stop now, dropping any held command."""
        self._pending = None
        self._arm.stop()

    def __getattr__(self, name: str):
        return getattr(self._arm, name)


class WallSimSpindle:
    """The simulated motor (:class:`dentical.sim.spindle.SimSpindle`) on the wall clock.

    It has no load: its current is the idle current, noise and spikes, so the rotation guard
    runs as it would with the file out of a canal.
    """

    def __init__(self, clock, seed: int = 0):
        import numpy as np

        from dentical.sim.spindle import SimSpindle

        self._m = SimSpindle(rng=np.random.default_rng(seed))
        self._clock = clock
        self._t = clock()
        self._current = self._m.step(1e-6, 0.0)

    def _advance(self) -> None:
        now = self._clock()
        if now > self._t:
            self._current = self._m.step(now - self._t, 0.0)
            self._t = now

    def command_rpm(self, rpm: float) -> None:
        self._advance()
        self._m.command(rpm)

    def read(self) -> SpindleState:
        self._advance()
        return SpindleState(self._m.rpm, self._current)

    def stop(self) -> None:
        self._advance()
        self._m.stop()

    def close(self) -> None:
        self.stop()


@dataclass
class Rig:
    """The connected devices of a run; ``sensor`` is guarded (:class:`GuardedSensor`)."""

    arm: object
    sensor: GuardedSensor
    spindle: object
    clock: WallClock
    describe: dict


#: how long a Python thread may hold the interpreter's lock while another waits (s)
SWITCH_INTERVAL = 2e-4


@contextlib.contextmanager
def switch_interval(seconds: float) -> Iterator[None]:
    """``sys.setswitchinterval`` for the duration of a block, then back."""
    import sys

    before = sys.getswitchinterval()
    sys.setswitchinterval(seconds)
    try:
        yield
    finally:
        sys.setswitchinterval(before)


@contextlib.contextmanager
def open_rig(options: DeviceOptions, robot: SerialRobot, trf_mm_deg, *, rate: float,
             seed: int = 0, connect_timeout: float = 3.0) -> Iterator[Rig]:
    """Connect every device, yield them, and stop and close every one on the way out.

    Parameters
    ----------
    options : DeviceOptions
    robot : SerialRobot
        dentical's model of the arm.
    trf_mm_deg : sequence of 6 float
        ``SetTrf`` for the robot (the profile's ``[axis]``, mm and deg).
    rate : float
        The loop rate (Hz): the robot's monitoring interval follows it.
    seed : int
        For a simulated spindle's noise.

    Raises
    ------
    DeviceError
        A device refuses or does not answer: one line naming it, after closing the others.
    """
    from dentical.backends.meca500 import Meca500Arm
    from dentical.backends.netft import NetFTSensor, parse_address

    clock = WallClock()
    ft_host, rdt_port = parse_address(options.ft)
    with contextlib.ExitStack() as stack:
        # the device clients' threads share the interpreter's lock with the loop: by default a
        # thread may hold it 5 ms before another is let in, as long as the staleness limit
        stack.enter_context(switch_interval(SWITCH_INTERVAL))
        interval = min(1.0, max(0.001, 1.0 / rate))
        arm = Meca500Arm.connect(options.robot, robot, trf_mm_deg=trf_mm_deg,
                                 monitoring_interval=interval)
        stack.callback(arm.close)
        raw = NetFTSensor.connect(ft_host, rdt_port, options.ft_http_port, clock=clock.now,
                                  timeout=connect_timeout)
        sensor = GuardedSensor(raw, clock.now)
        stack.callback(sensor.close)
        if options.spindle == "sim":
            spindle = WallSimSpindle(clock.now, seed)
            spindle_desc = "simulated (no load)"
        else:
            from dentical.backends.spindle_canopen import CanopenSpindle, parse_spindle_spec

            spindle = CanopenSpindle.connect(parse_spindle_spec(options.spindle), enable=True,
                                             watchdog=options.spindle_watchdog,
                                             period=min(0.01, 1.0 / rate))
            spindle_desc = str(options.spindle)
        stack.callback(spindle.close)
        describe = {"robot": arm.address, "ft": raw.where, "spindle": spindle_desc}
        paced = PacedArm(arm)
        clock.on_tick = paced.release
        try:
            yield Rig(paced, sensor, spindle, clock, describe)
        finally:
            # stop before closing: zero velocity and the motor off, whatever ended the run
            clock.on_tick = None
            for stop in (paced.stop, spindle.stop):
                with contextlib.suppress(Exception):
                    stop()


def jitter_figures(lateness: list[float]) -> dict:
    """Median, 99th percentile and largest lateness of the ticks (ms)."""
    if not lateness:
        return {"median_ms": math.nan, "p99_ms": math.nan, "max_ms": math.nan}
    v = sorted(lateness)
    pick = v[min(len(v) - 1, int(0.99 * len(v)))]
    return {"median_ms": v[len(v) // 2] * 1e3, "p99_ms": pick * 1e3, "max_ms": v[-1] * 1e3}
