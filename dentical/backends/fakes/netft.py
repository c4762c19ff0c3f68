"""A fake ATI Net F/T box: RDT over UDP and the ``netftapi2.xml`` calibration page over HTTP.

It speaks the real wire protocol (docs/devices.md#net-ft-rdt-over-udp), so the real client
(:class:`dentical.backends.netft.NetFTSensor`, through ``pynetft``) cannot tell it from a box:

* UDP requests ``!HHI`` = (0x1234, command, count): 0x0002 starts streaming ``count`` records
  (0 = until stopped) to the address the request came from, 0x0000 stops, 0x0042 biases (the
  current reading is subtracted from every later one, as the box does);
* records ``!III6i`` = rdt_sequence, ft_sequence, status, Fx..Tz in counts, at ``rate_hz``;
* ``GET /netftapi2.xml`` gives ``prodname``, ``cfgcpf``, ``cfgcpt`` (counts per force and per
  torque unit) and the units ``scfgfu``, ``scfgtu``.

The wrench is given in SI (N, N·m, a constant or a function of the time since start) and
converted into the configured units and counts, with seeded Gaussian noise. Test hooks:
:meth:`FakeNetFT.drop` (a sequence gap of exactly k), :meth:`FakeNetFT.stall` /
:meth:`FakeNetFT.resume` (nothing sent), :attr:`FakeNetFT.status` (the status word sent),
:attr:`FakeNetFT.http_status` (a broken calibration page). :meth:`FakeNetFT.send_times` gives
each record's send time (``time.perf_counter``) for latency measurements.

Everything runs in daemon threads; ``with FakeNetFT() as fake:`` binds free loopback ports
(``fake.rdt_port``, ``fake.http_port``). ``python -m dentical.backends.fakes.netft`` runs one for
rehearsal without hardware (``--help``).
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np

from dentical.backends.netft import (
    CMD_BIAS,
    CMD_START,
    CMD_STOP,
    FORCE_UNITS,
    RDT_HEADER,
    RECORD,
    REQUEST,
    TORQUE_UNITS,
)

__all__ = ["FakeNetFT", "main"]

Wrench = Sequence[float] | Callable[[float], Sequence[float]]

_INT32 = 2**31 - 1


class FakeNetFT:
    """A Net F/T box on loopback (or any local address), streaming in a background thread.

    Parameters
    ----------
    wrench : 6 floats or callable, optional
        ``fx, fy, fz`` (N), ``tx, ty, tz`` (N·m) in the sensor frame: a constant, or a function
        of the time since :meth:`start` (s) returning 6 values. Default zero.
    rate_hz : float, optional
        Records per second while streaming (Hz). Default 1000.
    noise : float or 6 floats, optional
        Standard deviation of the Gaussian noise added to each axis (N, N·m). Default 0.
    counts_per_force, counts_per_torque : float, optional
        ``cfgcpf``, ``cfgcpt``: counts per force unit and per torque unit. Default 1e6.
    force_unit, torque_unit : str, optional
        ``scfgfu``, ``scfgtu``, as the box spells them (``"N"``, ``"lbf"``; ``"N-m"``,
        ``"N-mm"``, ``"lbf-in"``...). Default N and N-m.
    seed : int, optional
        Seed of the noise.
    host : str, optional
        Address to bind both servers to. Default loopback.
    rdt_port, http_port : int, optional
        Ports to bind; 0 (default) picks free ones.
    ft_step : int, optional
        How much ``ft_sequence`` advances per record (the box samples internally faster than
        it sends). Default 1.
    """

    def __init__(self, wrench: Wrench = (0.0,) * 6, *, rate_hz: float = 1000.0,
                 noise: float | Sequence[float] = 0.0, counts_per_force: float = 1e6,
                 counts_per_torque: float = 1e6, force_unit: str = "N", torque_unit: str = "N-m",
                 seed: int = 0, host: str = "127.0.0.1", rdt_port: int = 0, http_port: int = 0,
                 ft_step: int = 1):
        if force_unit not in FORCE_UNITS or torque_unit not in TORQUE_UNITS:
            raise ValueError(f"unknown units {force_unit!r}, {torque_unit!r}")
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be positive, got {rate_hz!r}")
        self.wrench = wrench
        self.rate_hz = float(rate_hz)
        self.noise = np.broadcast_to(np.asarray(noise, dtype=float), (6,)).copy()
        self.counts_per_force = float(counts_per_force)
        self.counts_per_torque = float(counts_per_torque)
        self.force_unit = force_unit
        self.torque_unit = torque_unit
        self.product_name = "Net F/T (dentical fake)"
        self.ft_step = int(ft_step)
        #: status word sent with every record (0 healthy); set it to inject a device error
        self.status = 0
        #: HTTP status of the calibration page (200 serves it; anything else is an error page)
        self.http_status = 200
        #: every command received, in order (0x0002, 0x0000, 0x0042)
        self.commands: list[int] = []
        self._host, self._rdt_port_req, self._http_port_req = host, rdt_port, http_port
        self._rng = np.random.default_rng(seed)
        # counts per SI unit for each axis: SI value × this = counts
        self._scale = np.array([self.counts_per_force / FORCE_UNITS[force_unit]] * 3
                               + [self.counts_per_torque / TORQUE_UNITS[torque_unit]] * 3)
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._closed = threading.Event()
        self._client: tuple[str, int] | None = None
        self._remaining: int | None = None  # records left to send; None: until stopped
        self._streaming = False
        self._stalled = False
        self._drop = 0
        self._bias = np.zeros(6)
        self._rdt_seq = 0
        self._ft_seq = 0
        self._sent: deque[tuple[int, float]] = deque(maxlen=1_000_000)
        self._threads: list[threading.Thread] = []
        self._udp: socket.socket | None = None
        self._http: ThreadingHTTPServer | None = None
        self._t0 = 0.0

    # --- life cycle --------------------------------------------------------------------------

    def start(self) -> FakeNetFT:
        """Bind both ports and start serving (returns self)."""
        self._udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._udp.bind((self._host, self._rdt_port_req))
        self._udp.settimeout(0.05)  # the receiver checks for close() this often
        self._http = ThreadingHTTPServer((self._host, self._http_port_req), _handler(self))
        self._http.daemon_threads = True
        self._t0 = time.perf_counter()
        for target in (self._receive_loop, self._send_loop, self._serve_http):
            th = threading.Thread(target=target, name="fake-netft", daemon=True)
            th.start()
            self._threads.append(th)
        return self

    def close(self) -> None:
        """Stop serving, join the threads and release the ports."""
        if self._closed.is_set():
            return
        self._closed.set()
        self._wake.set()
        if self._http is not None:
            self._http.shutdown()
            self._http.server_close()
        for th in self._threads:
            th.join(timeout=2.0)
        if self._udp is not None:
            self._udp.close()

    def __enter__(self) -> FakeNetFT:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def host(self) -> str:
        return self._host

    @property
    def rdt_port(self) -> int:
        """The UDP port the RDT server listens on."""
        return self._udp.getsockname()[1]

    @property
    def http_port(self) -> int:
        """The TCP port of the calibration page."""
        return self._http.server_address[1]

    @property
    def address(self) -> str:
        """``HOST:RDT_PORT``, as ``dentical ft read --ft`` takes it."""
        return f"{self._host}:{self.rdt_port}"

    # --- test hooks --------------------------------------------------------------------------

    def drop(self, k: int) -> None:
        """Do not send the next ``k`` records (their sequence numbers are used: a gap of k)."""
        with self._lock:
            self._drop += int(k)

    def stall(self) -> None:
        """Stop sending (the stream is still on: as a box whose output froze)."""
        with self._lock:
            self._stalled = True

    def resume(self) -> None:
        """Send again after :meth:`stall`."""
        with self._lock:
            self._stalled = False
        self._wake.set()

    @property
    def streaming(self) -> bool:
        """Whether a client has asked for records and is getting them (not stalled)."""
        with self._lock:
            return self._streaming and not self._stalled

    @property
    def sent_count(self) -> int:
        """Records sent so far (dropped ones not counted)."""
        return len(self._sent)

    def send_times(self) -> dict[int, float]:
        """``rdt_sequence → time.perf_counter()`` just before each record was sent (s)."""
        return dict(self._sent)

    def xml(self) -> bytes:
        """The calibration page the box serves (the fields the Net F/T's ``netftapi2.xml`` has)."""
        return (
            '<?xml version="1.0" encoding="utf-8"?>\n<netft>\n'
            f"<prodname>{self.product_name}</prodname>\n"
            f"<cfgcpf>{self.counts_per_force:g}</cfgcpf>\n"
            f"<cfgcpt>{self.counts_per_torque:g}</cfgcpt>\n"
            f"<scfgfu>{self.force_unit}</scfgfu>\n"
            f"<scfgtu>{self.torque_unit}</scfgtu>\n"
            "</netft>\n"
        ).encode("ascii")

    # --- the box -----------------------------------------------------------------------------

    def _counts(self, t: float) -> np.ndarray:
        """The sensor's raw counts at time ``t`` (s since start), before the bias."""
        w = self.wrench(t) if callable(self.wrench) else self.wrench
        w = np.asarray(w, dtype=float)
        if self.noise.any():
            w = w + self._rng.normal(0.0, 1.0, 6) * self.noise
        return np.clip(np.rint(w * self._scale), -_INT32, _INT32)

    def _serve_http(self) -> None:
        # serve_forever polls for shutdown() every 0.5 s by default: close() would wait that long
        self._http.serve_forever(poll_interval=0.02)

    def _receive_loop(self) -> None:
        while not self._closed.is_set():
            try:
                data, addr = self._udp.recvfrom(64)
            except TimeoutError:
                continue
            except OSError:
                return
            if len(data) != REQUEST.size:
                continue  # the box ignores what it does not understand
            header, command, count = REQUEST.unpack(data)
            if header != RDT_HEADER:
                continue
            with self._lock:
                self.commands.append(command)
                if command == CMD_START:
                    self._client, self._streaming = addr, True
                    self._remaining = count or None
                elif command == CMD_STOP:
                    self._streaming = False
                elif command == CMD_BIAS:
                    self._bias = self._counts(time.perf_counter() - self._t0)
            self._wake.set()

    def _send_loop(self) -> None:
        from dentical.backends.fakes import hardware_priority

        hardware_priority()  # a box streams on time whatever the PC does
        period = 1.0 / self.rate_hz
        deadline = time.perf_counter()
        while not self._closed.is_set():
            with self._lock:
                active = self._streaming and not self._stalled and self._client is not None
            if not active:
                self._wake.wait(0.05)
                self._wake.clear()
                deadline = time.perf_counter()
                continue
            delay = deadline - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            deadline += period
            now = time.perf_counter()
            if now - deadline > 20 * period:
                deadline = now  # fell far behind (a loaded machine): no burst to catch up
            with self._lock:
                if not (self._streaming and not self._stalled):
                    continue
                self._rdt_seq = (self._rdt_seq + 1) & 0xFFFFFFFF
                self._ft_seq = (self._ft_seq + self.ft_step) & 0xFFFFFFFF
                seq, addr = self._rdt_seq, self._client
                counts = self._counts(now - self._t0) - self._bias
                if self._remaining is not None:
                    self._remaining -= 1
                    if self._remaining <= 0:
                        self._streaming = False
                if self._drop > 0:
                    self._drop -= 1
                    continue
            rec = RECORD.pack(seq, self._ft_seq, int(self.status) & 0xFFFFFFFF,
                              *(int(c) for c in np.clip(counts, -_INT32, _INT32)))
            self._sent.append((seq, time.perf_counter()))
            try:
                self._udp.sendto(rec, addr)
            except OSError:
                pass  # the client went away; a box keeps going until told to stop


def _handler(fake: FakeNetFT) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        def do_GET(self) -> None:  # noqa: N802 - http.server's name
            ok = self.path.split("?")[0] == "/netftapi2.xml" and fake.http_status == 200
            body = fake.xml() if ok else b"<html>error</html>"
            self.send_response(200 if ok else (fake.http_status if fake.http_status != 200 else 404))
            self.send_header("Content-Type", "text/xml" if ok else "text/html")
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Connection", "close")
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, format, *args) -> None:  # noqa: A002 - quiet, as a box is
            pass

    return Handler


def main(argv: Sequence[str] | None = None) -> None:
    """Run a fake box until Ctrl-C: ``python -m dentical.backends.fakes.netft --help``."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m dentical.backends.fakes.netft",
                                description="A fake ATI Net F/T box (RDT over UDP, netftapi2.xml).")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--rdt-port", type=int, default=49152)
    p.add_argument("--http-port", type=int, default=8080)
    p.add_argument("--rate", type=float, default=1000.0, help="records per second (Hz)")
    p.add_argument("--wrench", default="0,0,-1.7,0,0,0", help="fx,fy,fz (N), tx,ty,tz (N·m)")
    p.add_argument("--noise", type=float, default=0.002, help="noise σ per axis (N, N·m)")
    a = p.parse_args(argv)
    wrench = [float(v) for v in a.wrench.split(",")]
    with FakeNetFT(wrench, rate_hz=a.rate, noise=a.noise, host=a.host, rdt_port=a.rdt_port,
                   http_port=a.http_port) as fake:
        print(f"fake Net F/T: RDT udp://{fake.address}, calibration "
              f"http://{fake.host}:{fake.http_port}/netftapi2.xml (Ctrl-C stops)")
        print(f"try: dentical ft read --ft {fake.address} --ft-http-port {fake.http_port}")
        from dentical.backends.fakes import wait_for_ctrl_c

        wait_for_ctrl_c()


if __name__ == "__main__":  # pragma: no cover
    main()
