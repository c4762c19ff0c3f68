"""The ATI Net F/T box (Mini40 sensor) through ``pynetft``: RDT streaming over UDP, in SI.

:class:`NetFTSensor` implements :class:`~dentical.backends.base.ForceSensorBackend`. Protocol
facts: docs/devices.md#net-ft-rdt-over-udp; set-up and failures: docs/hardware-netft.md.

Why pynetft and not an RDT client of our own
--------------------------------------------
pynetft 2.x (read in its 2.1.3 sources, the native ``netft-cpp`` core) does everything this
backend needs, and does it outside the GIL:

* custom ports (``Config.rdt_port``, ``Config.http_port``), so the fake box runs on free ports;
* counts per unit read from ``http://HOST:HTTP_PORT/netftapi2.xml`` (``cfgcpf``, ``cfgcpt`` and
  the units ``scfgfu``, ``scfgtu``) at every (re)connection, refusing a page without them;
* the rdt_sequence tracked with 32-bit wrap-around: gaps counted (``Health.lost_count``),
  duplicates and reordered records dropped, exactly what docs/devices.md#records asks;
* a non-blocking ``latest_sample()`` with a receive timestamp (``steady_clock``, which is
  ``CLOCK_MONOTONIC``: Python's ``time.monotonic``);
* the receiving thread is C++: at 1 kHz it never competes with the 500 Hz loop for the GIL,
  which a Python receiving thread would (and its latency would then depend on the loop's work).

What pynetft does on its own and this backend relies on (docs/hardware-netft.md#failures): a
record with a serious status word ends the session and it reconnects after a back-off (0.25 s,
doubling), so with ``deliver_samples_with_error_status`` that record is the latest sample until
the box recovers; no record for ``receive_timeout`` (0.1 s) also reconnects. Neither clears the
latest sample: its time ``t`` stops advancing, which is how the supervisor sees a stall.

Units: pynetft converts counts into the box's configured units; this module converts those
into N and N·m (:data:`FORCE_UNITS`, :data:`TORQUE_UNITS`) and nowhere else.

Use in a 500 Hz loop
--------------------
``NetFTSensor.connect(host)`` (or ``with NetFTSensor(host) as ft:``) blocks until the first
record arrives (≤ ``timeout``) and raises :class:`~dentical.errors.DeviceError` naming the host
and port otherwise. Then, from the loop's thread:

* :meth:`NetFTSensor.read` never blocks (≈ 10 µs): the latest sample, ``t`` the time it was
  received on the caller's ``clock``, ``ok`` False on a non-zero status word, ``sequence`` the
  rdt_sequence. Call it every tick; the same sample comes back until a newer one arrives.
  A stalled box is not an exception: ``read()`` keeps returning the last sample, whose ``t``
  falls behind; the supervisor judges it stale by ``clock() - sample.t`` (control.md's 5 ms).
  :meth:`NetFTSensor.age` and :meth:`NetFTSensor.stalled` say the same for other callers.
* :attr:`NetFTSensor.lost` (records lost to sequence gaps since connection) costs a health
  snapshot (≈ 20 µs): read it every few ticks, and stop when it rises.
* One thread calls the methods (the loop's); pynetft's own thread only fills the latest sample.
  ``clock`` must run at real time (the rig's wall clock): ``t`` is ``clock()`` minus the
  record's age when it is first read.
* :meth:`NetFTSensor.bias` (a software offset, the mean of N records) and
  :meth:`NetFTSensor.collect` block for N records (N ms at 1 kHz): call them before the loop
  starts, with the arm still. :meth:`NetFTSensor.device_bias` sends the box's own 0x0042.
* :meth:`NetFTSensor.close` stops the stream (≤ 0.1 s).
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from dentical.backends import needs_extra
from dentical.backends.address import split_address
from dentical.backends.base import WrenchSample
from dentical.errors import DenticalError, DeviceError, InputError

__all__ = [
    "DEFAULT_HTTP_PORT",
    "DEFAULT_RDT_PORT",
    "FORCE_UNITS",
    "TORQUE_UNITS",
    "Calibration",
    "NetFTSensor",
    "Recording",
    "clock_shift",
    "parse_address",
]

DEFAULT_RDT_PORT = 49152
DEFAULT_HTTP_PORT = 80

# the RDT wire format (docs/devices.md#requests, #records): the fake box packs what we expect
RDT_HEADER = 0x1234
CMD_STOP, CMD_START, CMD_BIAS = 0x0000, 0x0002, 0x0042
REQUEST = struct.Struct("!HHI")
RECORD = struct.Struct("!III6i")

#: one force unit of the box in N, by the box's spelling (``scfgfu``)
FORCE_UNITS: dict[str, float] = {
    "N": 1.0, "kN": 1e3, "lbf": 4.4482216152605, "klbf": 4448.2216152605, "kgf": 9.80665,
}
#: one torque unit of the box in N·m, by the box's spelling (``scfgtu``; ``Nm`` = ``N-m``)
TORQUE_UNITS: dict[str, float] = {
    "N-m": 1.0, "Nm": 1.0, "N-mm": 1e-3, "Nmm": 1e-3, "kN-m": 1e3,
    "lbf-in": 0.1129848290276167, "lbf-ft": 1.3558179483314004, "kgf-cm": 0.0980665,
}

_EXTRA = needs_extra("the Net F/T backend", "pynetft")


def _pynetft():
    """The pynetft module, or a one-line error naming the extra (exit 2)."""
    try:
        import pynetft
    except ImportError:
        raise DenticalError(_EXTRA) from None
    return pynetft


def parse_address(text: str, default_port: int = DEFAULT_RDT_PORT, option: str = "--ft") -> tuple[str, int]:
    """Split ``HOST[:PORT]`` (``[v6]:PORT`` for IPv6) into host and port (the RDT port by default).

    Raises
    ------
    InputError
        An empty host or a port that is not 1..65535, naming ``option``.
    """
    return split_address(text, default_port, option)


@dataclass(frozen=True)
class Calibration:
    """What the box's ``netftapi2.xml`` says.

    Attributes
    ----------
    counts_per_force, counts_per_torque : float
        ``cfgcpf``, ``cfgcpt``: counts per force unit, per torque unit.
    force_unit, torque_unit : str
        ``scfgfu``, ``scfgtu`` as pynetft names them (``"N"``, ``"N-m"``...).
    product : str
        ``prodname``.
    """

    counts_per_force: float
    counts_per_torque: float
    force_unit: str
    torque_unit: str
    product: str


@dataclass(frozen=True)
class Recording:
    """Consecutive records as :meth:`NetFTSensor.collect` received them.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Receive times (s, the sensor's clock).
    wrench : ndarray, shape (N, 6)
        fx, fy, fz (N), tx, ty, tz (N·m), the software offset subtracted.
    sequence : ndarray, shape (N,)
        rdt_sequence of each record.
    ok : ndarray of bool, shape (N,)
        False where the status word was non-zero.
    lost : int
        Records lost to sequence gaps while collecting.
    """

    t: np.ndarray
    wrench: np.ndarray
    sequence: np.ndarray
    ok: np.ndarray
    lost: int

    @property
    def rate_hz(self) -> float:
        """Records received per second (Hz); NaN for fewer than two."""
        n = len(self.t)
        span = float(self.t[-1] - self.t[0]) if n > 1 else 0.0
        return (n - 1) / span if span > 0 else float("nan")


class NetFTSensor:
    """An ATI Net F/T box streaming RDT records; the latest one in SI (module docstring).

    Parameters
    ----------
    host : str
        The box's address.
    rdt_port : int, optional
        Its RDT UDP port (49152).
    http_port : int, optional
        Its web server's port, for ``netftapi2.xml`` (80).
    clock : callable, optional
        The caller's clock (s); ``t`` of every sample is on it. Default ``time.perf_counter``.
    timeout : float, optional
        How long :meth:`start` waits for the calibration page and the first record (s).
    stall_after : float, optional
        :meth:`stalled` is True when the latest record is older than this (s). Default 5 ms,
        the supervisor's staleness limit (docs/control.md#safety-layer).
    queue_size : int, optional
        Records buffered for :meth:`collect` (the oldest are dropped beyond it).
    """

    def __init__(self, host: str, rdt_port: int = DEFAULT_RDT_PORT, http_port: int = DEFAULT_HTTP_PORT,
                 *, clock: Callable[[], float] = time.perf_counter, timeout: float = 3.0,
                 stall_after: float = 0.005, queue_size: int = 8192):
        self.host, self.rdt_port, self.http_port = host, int(rdt_port), int(http_port)
        self.clock = clock
        self.timeout = float(timeout)
        self.stall_after = float(stall_after)
        self._queue_size = int(queue_size)
        self._client: Any = None
        self._offset = (0.0,) * 6
        self._scales: dict[tuple[str, str], tuple[float, float]] = {}
        self._last_key: tuple[int, int] | None = None  # (received_at_ns, rdt_sequence)
        self._last: WrenchSample | None = None
        self._shift = 0.0  # clock() − time.monotonic() (s), measured by start()

    # --- connection --------------------------------------------------------------------------

    @classmethod
    def connect(cls, host: str, rdt_port: int = DEFAULT_RDT_PORT, http_port: int = DEFAULT_HTTP_PORT,
                **kw) -> NetFTSensor:
        """A started sensor (the first record received); parameters as the class."""
        return cls(host, rdt_port, http_port, **kw).start()

    @property
    def where(self) -> str:
        """``Net F/T HOST:RDT_PORT``, for messages."""
        return f"Net F/T {self.host}:{self.rdt_port}"

    @property
    def xml_url(self) -> str:
        return f"http://{self.host}:{self.http_port}/netftapi2.xml"

    def start(self) -> NetFTSensor:
        """Read the calibration page, start streaming and wait for the first record.

        Raises
        ------
        DeviceError
            The page cannot be read or lacks its fields, or no record came within ``timeout``.
        DenticalError
            pynetft is not installed (the ``devices`` extra).
        """
        if self._client is not None:
            return self
        self._shift = clock_shift(self.clock)
        pn = _pynetft()
        cfg = pn.Config(sensor_host=self.host, rdt_port=self.rdt_port, http_port=self.http_port,
                        receive_timeout=0.1, configuration_connect_timeout=min(1.0, self.timeout),
                        configuration_timeout=min(2.0, self.timeout),
                        deliver_samples_with_error_status=True,
                        recovery_policy=pn.RecoveryPolicy.RECONNECT)
        try:
            client = pn.Client(cfg, queue_size=self._queue_size)
            client.start()
        except (pn.NetFTError, OSError, ValueError) as exc:
            raise DeviceError(f"{self.where}: {exc}") from None
        self._client = client
        try:
            self._wait_first()
        except BaseException:
            self.close()
            raise
        return self

    def _wait_first(self) -> None:
        """Wait for the first record, failing at once when the calibration page is refused."""
        deadline = time.monotonic() + self.timeout
        while True:
            if self._client.wait_for_first_sample(0.05):
                break
            h = self._client.health()
            if h.sensor_configuration is None and h.last_error:
                # pynetft would retry; a page that failed once will fail again: say so now
                raise DeviceError(f"{self.where}: cannot read the calibration page {self.xml_url}: "
                                  f"{h.last_error}")
            if time.monotonic() >= deadline:
                raise DeviceError(f"{self.where}: no RDT record within {self.timeout:g} s (calibration "
                                  f"page read; is the RDT port right, the box streaming to another "
                                  f"client, or a firewall dropping UDP?)")
        cal = self.calibration
        for unit, table in ((cal.force_unit, FORCE_UNITS), (cal.torque_unit, TORQUE_UNITS)):
            if unit not in table:
                raise DeviceError(f"{self.where}: unsupported unit {unit!r} in {self.xml_url}")

    def close(self) -> None:
        """Stop streaming and release the socket (idempotent)."""
        client, self._client = self._client, None
        if client is not None:
            client.stop()

    def __enter__(self) -> NetFTSensor:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def _require(self):
        if self._client is None:
            raise DeviceError(f"{self.where}: not connected (call start() first)")
        return self._client

    # --- readings ----------------------------------------------------------------------------

    @property
    def calibration(self) -> Calibration:
        """The counts per unit and units the box published (its ``netftapi2.xml``)."""
        conf = self._require().health().sensor_configuration
        if conf is None:
            raise DeviceError(f"{self.where}: calibration page {self.xml_url} not read yet")
        c = conf.calibration
        return Calibration(c.counts_per_force_unit, c.counts_per_torque_unit, c.force_unit.value,
                           c.torque_unit.value, conf.product_name)

    def _convert(self, s) -> WrenchSample:
        """A pynetft sample as a WrenchSample: SI, the offset subtracted, t on our clock."""
        key = (s.force_unit.value, s.torque_unit.value)
        scales = self._scales.get(key)
        if scales is None:
            scales = self._scales[key] = (FORCE_UNITS[key[0]], TORQUE_UNITS[key[1]])
        kf, kt = scales
        o = self._offset
        f, tq = s.force, s.torque
        # received_at is CLOCK_MONOTONIC (ns); shift it onto the caller's clock
        t = s.received_at_ns * 1e-9 + self._shift
        return WrenchSample(t, (f[0] * kf - o[0], f[1] * kf - o[1], f[2] * kf - o[2],
                                tq[0] * kt - o[3], tq[1] * kt - o[4], tq[2] * kt - o[5]),
                            s.status == 0, s.rdt_sequence)

    def read(self) -> WrenchSample | None:
        """The latest sample (never blocks), or None before the first record.

        Returns
        -------
        WrenchSample or None
            ``t`` when it was received (s, ``clock``), ``wrench`` fx..tz (N, N·m) minus the
            software offset, ``ok`` False on a non-zero status word, ``sequence`` the
            rdt_sequence. The same sample until a newer record arrives (a stall: its ``t``
            ages).
        """
        s = self._require().latest_sample()
        if s is None:
            return None
        key = (s.received_at_ns, s.rdt_sequence)
        if key != self._last_key:
            self._last_key, self._last = key, self._convert(s)
        return self._last

    def age(self) -> float | None:
        """Seconds since the latest record was received (``clock``), None before the first."""
        s = self.read()
        return None if s is None else self.clock() - s.t

    def stalled(self) -> bool:
        """True when no record came for longer than ``stall_after`` (or none yet)."""
        a = self.age()
        return a is None or a > self.stall_after

    @property
    def lost(self) -> int:
        """Records lost to rdt_sequence gaps since :meth:`start` (duplicates are not losses)."""
        return int(self._require().health().lost_count)

    def collect(self, n: int, timeout: float | None = None) -> Recording:
        """Every record from now on, until ``n`` have arrived (blocks for about n / rate).

        Parameters
        ----------
        n : int
            Records to collect.
        timeout : float, optional
            Longest wait for any one record (s); default ``timeout`` of the sensor.

        Raises
        ------
        DeviceError
            No record for ``timeout`` s: the box stalled.
        """
        client = self._require()
        if n < 1:
            raise InputError(f"collect: n must be at least 1, got {n}")
        wait = self.timeout if timeout is None else float(timeout)
        lost0 = self.lost
        since = time.monotonic_ns()  # queued records from before this call are skipped
        t = np.empty(n)
        w = np.empty((n, 6))
        seq = np.empty(n, dtype=np.int64)
        ok = np.empty(n, dtype=bool)
        i = 0
        it = client.samples(timeout=wait)
        try:
            while i < n:
                s = next(it)
                if s.received_at_ns < since:
                    continue
                ws = self._convert(s)
                t[i], w[i], seq[i], ok[i] = ws.t, ws.wrench, ws.sequence, ws.ok
                i += 1
        except TimeoutError:
            raise DeviceError(f"{self.where}: stalled: no record for {wait:g} s "
                              f"after {i} of {n}") from None
        except StopIteration:
            raise DeviceError(f"{self.where}: the stream ended after {i} of {n} records "
                              f"({client.health().last_error or 'stopped'})") from None
        return Recording(t, w, seq, ok, self.lost - lost0)

    # --- bias --------------------------------------------------------------------------------

    @property
    def offset(self) -> tuple[float, ...]:
        """The software offset subtracted from every reading: fx..tz (N, N·m)."""
        return self._offset

    def bias(self, n: int = 200, timeout: float | None = None) -> np.ndarray:
        """Software bias: the mean of the next ``n`` records becomes the offset (box untouched).

        Call it with the arm still. It replaces any previous offset, and it removes the
        payload's weight at this pose as well as the sensor's own offset
        (docs/gravity.md#extensions).

        Returns
        -------
        ndarray, shape (6,)
            The offset: fx, fy, fz (N), tx, ty, tz (N·m).
        """
        old = np.array(self._offset)
        # collected with the old offset, which is added back: a bias that fails (a stall, a
        # status error) leaves the old offset in place
        rec = self.collect(n, timeout)
        good = rec.wrench[rec.ok]
        if not len(good):
            raise DeviceError(f"{self.where}: cannot bias: every record had a non-zero status")
        mean = good.mean(axis=0) + old
        self._offset = tuple(float(v) for v in mean)
        self._last_key = None  # the cached latest sample predates the offset
        return mean

    def clear_bias(self) -> None:
        """Forget the software offset."""
        self._offset = (0.0,) * 6
        self._last_key = None

    def device_bias(self, timeout: float | None = None) -> None:
        """The box's own bias (RDT 0x0042): it subtracts its current reading from later ones.

        It stays on the box until the next bias or power cycle, so a gravity fit made before
        it no longer matches (docs/devices.md#bias). Clears the software offset and returns
        once a record taken after the command has arrived.
        """
        client = self._require()
        pn = _pynetft()
        sent = time.monotonic_ns()
        try:
            client.bias()
        except pn.NetFTError as exc:
            raise DeviceError(f"{self.where}: bias refused: {exc}") from None
        self.clear_bias()
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        # one RDT period for the box to act on it, then a record received after that
        while True:
            s = client.latest_sample()
            if s is not None and s.received_at_ns > sent + 2_000_000:
                return
            if time.monotonic() > deadline:
                raise DeviceError(f"{self.where}: no record after the bias command")
            time.sleep(0.0005)


def clock_shift(clock: Callable[[], float], tries: int = 7) -> float:
    """``clock() − time.monotonic()`` (s), for a clock that runs at real time.

    Measured once, as the tightest of ``tries`` bracketed readings: measured at every sample,
    a thread switch between the two readings (up to milliseconds on a busy machine) would make
    that sample look that much older, and a fresh sample stale.
    """
    best_width, shift = math.inf, 0.0
    for _ in range(tries):
        a = time.monotonic()
        c = clock()
        b = time.monotonic()
        if b - a < best_width:
            best_width, shift = b - a, c - 0.5 * (a + b)
    return shift
