"""A fake CiA 402 spindle drive: a CANopen slave on python-can, with a motor behind it.

:class:`FakeCia402Drive` is what the spindle tests and a rehearsal talk to instead of the rig's
drive. It speaks the real protocols with python-canopen's :class:`canopen.LocalNode`: SDO server,
NMT slave with heartbeat, EMCY producer, PDOs mapped by the master through the standard
0x1400–0x1BFF objects, and the CiA 402 state machine on 0x6040/0x6041
(docs/devices.md#enable-sequence). Its object dictionary is the backend's
(:func:`~dentical.backends.spindle_canopen.cia402_object_dictionary`) with values filled in.

The motor is :class:`~dentical.sim.spindle.SimSpindle` (speed following the target with a time
constant, current = idle + |load torque| / k_t, plus the rig's noise, inrush and spikes unless
the parameters turn them off), stepped every ``tick`` by a thread; one velocity count is one
motor rpm, as on a maxon drive in its default unit. Current goes out as ‰ of the rated current
0x6075, torque as ‰ of the rated torque 0x6076.

What it implements, and what not:

* states: switch on disabled, ready to switch on, switched on, operation enabled, quick stop
  active (then switch on disabled once stopped), fault; fault reset on the rising edge of bit 7;
* modes 3 (profile velocity) and 9 (cyclic synchronous velocity) in 0x6060/0x6061 (0x6502
  advertises both); the target applies at once in both (SYNC is not waited for);
* TPDOs of transmission type 254/255 only: sent every event timer and at once when the
  statusword changes; RPDOs apply on reception. Only in NMT operational, as on a drive;
* a heartbeat consumer (0x1016, one producer) with the abort connection option code 0x6007:
  once the producer's first heartbeat came, missing it for the time set makes the drive act
  as 0x6007 says (1 fault 0x8130, 2 disable voltage, 3 quick stop); ``watchdog=False`` builds
  a drive without either object;
* test hooks: :meth:`fault` (statusword fault bit, 0x603F, 0x1001 and an EMCY),
  :meth:`set_load` (a load torque on the motor), :meth:`silence` / :meth:`resume` (the node
  stops answering: no SDO, PDO nor heartbeat).

The virtual bus (``interface="virtual"``) reaches only the same process; to rehearse from
another process use a bus both can open (``socketcan`` on a ``vcan0``, see
docs/hardware-spindle.md#rehearsing-without-the-drive) and ``python -m
dentical.backends.fakes.cia402 --can socketcan:vcan0 --node 1``.
"""

from __future__ import annotations

import math
import struct
import threading
import time

import canopen

from dentical import __version__
from dentical.backends.spindle_canopen import cia402_object_dictionary, state_name
from dentical.sim.spindle import SimSpindle, SpindleParams

__all__ = ["FakeCia402Drive", "STATUSWORDS"]

#: the statusword the fake shows in each state (remote bit 9 and target reached added live)
STATUSWORDS = {
    "SWITCH ON DISABLED": 0x0040,
    "READY TO SWITCH ON": 0x0031,
    "SWITCHED ON": 0x0033,
    "OPERATION ENABLED": 0x0037,
    "QUICK STOP ACTIVE": 0x0017,
    "FAULT": 0x0018,
}
#: 0x6502: profile velocity (bit 2) and cyclic synchronous velocity (bit 8)
SUPPORTED_MODES = 0x0104
#: device type: CiA 402, servo drive
DEVICE_TYPE = 0x00020192
#: "target reached" within this many rpm of the target
TARGET_WINDOW = 5.0

_I16 = struct.Struct("<h")
_U16 = struct.Struct("<H")


def next_state(state: str, cw: int, prev_cw: int, fault_persists: bool = False) -> str:
    """The CiA 402 state after controlword ``cw`` (the previous one for the bit-7 edge).

    Parameters
    ----------
    state : str
        A key of :data:`STATUSWORDS`.
    cw, prev_cw : int
        The controlword written and the one before it.
    fault_persists : bool
        The cause of a fault is still there: a reset does not clear it.
    """
    if state == "FAULT":
        edge = cw & 0x80 and not prev_cw & 0x80
        return "SWITCH ON DISABLED" if edge and not fault_persists else "FAULT"
    if cw & 0x80:
        return state  # bit 7 outside a fault: no command
    powered = ("READY TO SWITCH ON", "SWITCHED ON", "OPERATION ENABLED", "QUICK STOP ACTIVE")
    if not cw & 0x02:  # disable voltage
        return "SWITCH ON DISABLED" if state in powered else state
    if not cw & 0x04:  # quick stop
        if state == "OPERATION ENABLED":
            return "QUICK STOP ACTIVE"
        return "SWITCH ON DISABLED" if state in powered else state
    if not cw & 0x01:  # shutdown
        ok = ("SWITCH ON DISABLED", "SWITCHED ON", "OPERATION ENABLED")
        return "READY TO SWITCH ON" if state in ok else state
    if not cw & 0x08:  # switch on / disable operation
        return "SWITCHED ON" if state in ("READY TO SWITCH ON", "OPERATION ENABLED") else state
    if state in ("SWITCHED ON", "QUICK STOP ACTIVE"):  # enable operation
        return "OPERATION ENABLED"
    return "SWITCHED ON" if state == "READY TO SWITCH ON" else state


class FakeCia402Drive:
    """A CiA 402 drive and its motor on a python-can bus, run by a thread; a context manager.

    Parameters
    ----------
    channel : str
        The bus channel (a name of your choosing on the virtual bus).
    node_id : int
        CANopen node ID, 1–127.
    interface : str
        python-can interface; ``"virtual"`` for tests.
    rated_current : float
        0x6075 (A).
    spindle : SpindleParams, optional
        The motor (speeds in motor rpm). Default: the rig-like :class:`SpindleParams` with
        ``max_rpm`` = 10 000.
    seed : int
        For the motor's noise, spikes and inrush.
    tick : float
        Motor step and PDO scheduling period (s).
    device_name : str
        0x1008.
    watchdog : bool
        Whether the drive has 0x1016 and 0x6007 (a heartbeat consumer).
    """

    def __init__(self, channel: str = "dentical-cia402", node_id: int = 1, *,
                 interface: str = "virtual", rated_current: float = 2.0,
                 spindle: SpindleParams | None = None, seed: int = 0, tick: float = 0.001,
                 device_name: str = "dentical fake CiA 402 drive", watchdog: bool = True):
        import numpy as np

        self.channel, self.interface, self.node_id = channel, interface, int(node_id)
        self.tick = float(tick)
        params = spindle if spindle is not None else SpindleParams(max_rpm=10000.0)
        self.motor = SimSpindle(params, np.random.default_rng(seed))
        self.rated_current = float(rated_current)
        # rated torque at the motor (N·m): the torque constant times the rated current
        self.rated_torque = params.k_t * self.rated_current
        self.state = "SWITCH ON DISABLED"
        self.mode = 0
        self.target = 0  # 0x60FF (rpm)
        self.load = 0.0  # N·m
        self.fault_code = 0
        self.fault_persists = False
        self.silent = False
        self.controlwords: list[int] = []  # every controlword written, for tests
        self._cw = 0
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._pdo_dirty = True
        self._due: dict[int, float] = {}
        self._sent_sw = -1
        self._hb_producer: int | None = None  # the node ID watched (0x1016), or None
        self._hb_time = 0.0  # s
        self._hb_seen: float | None = None  # perf_counter of its last heartbeat
        #: perf_counter time the watchdog fired, or None
        self.watchdog_fired_at: float | None = None
        od = cia402_object_dictionary(self.node_id)
        if not watchdog:
            del od[0x1016]
            del od[0x6007]
        for index, value in ((0x1000, DEVICE_TYPE), (0x1008, device_name),
                             (0x1009, "sim-1"), (0x100A, f"dentical {__version__}"),
                             (0x6502, SUPPORTED_MODES), (0x1017, 0)):
            od[index].default = value
        for sub, value in ((1, 0x00000DE7), (2, 0x0402), (3, 0x00010000), (4, 1)):
            od[0x1018][sub].default = value
        od[0x6075].default = round(self.rated_current * 1000)  # mA
        od[0x6076].default = round(self.rated_torque * 1000)  # mN·m
        self.network = canopen.Network()
        self.network.NOTIFIER_CYCLE = 0.05  # a prompt close (the default waits up to 1 s)
        self.node = canopen.LocalNode(self.node_id, od)
        self.node.add_write_callback(self._on_write)
        self._put(0x6041, STATUSWORDS[self.state])
        for index in (0x6061, 0x606C, 0x6077, 0x6078, 0x60FF, 0x6040, 0x603F, 0x1001, 0x6060):
            self._put(index, 0)
        if watchdog:
            self._put(0x6007, 1)
            self._put(0x1016, 1, 0)
            self._put(0x1016, 0, 1)

    # --- life cycle -----------------------------------------------------------------------------

    def start(self) -> FakeCia402Drive:
        """Connect to the bus, boot into NMT pre-operational, start the motor thread."""
        self.network.connect(interface=self.interface, channel=self.channel)
        self.network.add_node(self.node)
        for pdo in list(self.node.rpdo.map.values()):
            pdo.add_callback(self._on_rpdo)
        self.node.nmt.state = "PRE-OPERATIONAL"
        self._thread = threading.Thread(target=self._run, name=f"fake-cia402-{self.node_id}",
                                        daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread and leave the bus."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(1.0)
        self.node.nmt.stop_heartbeat()
        self.network.disconnect()

    def __enter__(self) -> FakeCia402Drive:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # --- test hooks -------------------------------------------------------------------------------

    def fault(self, code: int = 0x2310, persists: bool = False) -> None:
        """Go to FAULT now: statusword bit 3, 0x603F = ``code``, 0x1001, and an EMCY.

        ``persists``: the cause stays, a fault reset does not clear it (until :meth:`clear`).
        """
        with self._lock:
            self.state = "FAULT"
            self.fault_code = code
            self.fault_persists = persists
            register = 0x01 | (0x02 if code >> 12 == 2 else 0)  # generic, + current
            self._put(0x603F, code)
            self._put(0x1001, register)
        self.node.emcy.send(code, register)

    def clear(self) -> None:
        """The cause of a persistent fault is gone: the next fault reset clears it."""
        self.fault_persists = False

    def set_load(self, torque: float) -> None:
        """A load torque on the motor (N·m): the current rises by |torque| / k_t."""
        self.load = float(torque)

    def silence(self) -> None:
        """The node stops answering: no SDO replies, PDOs nor heartbeat (a cut cable)."""
        with self._lock:
            self.silent = True
            self.network.unsubscribe(self.node.sdo.rx_cobid, self.node.sdo.on_request)
            self.node.nmt.stop_heartbeat()

    def resume(self) -> None:
        """Answer again after :meth:`silence`."""
        with self._lock:
            self.silent = False
            self.network.subscribe(self.node.sdo.rx_cobid, self.node.sdo.on_request)
            ms = self._get(0x1017)
            if ms:
                self.node.nmt.start_heartbeat(ms)

    @property
    def statusword(self) -> int:
        """The statusword now (0x6041)."""
        return self._get(0x6041)

    # --- the object dictionary ---------------------------------------------------------------------

    def _put(self, index: int, value, sub: int = 0) -> None:
        """Store a value the drive itself updates (no write callbacks, no access check)."""
        obj = self.node.object_dictionary[index]
        if not isinstance(obj, canopen.objectdictionary.ODVariable):
            obj = obj[sub]
        self.node.data_store.setdefault(index, {})[sub] = obj.encode_raw(value)

    def _get(self, index: int, sub: int = 0):
        obj = self.node.object_dictionary[index]
        if not isinstance(obj, canopen.objectdictionary.ODVariable):
            obj = obj[sub]
        return obj.decode_raw(self.node.get_data(index, sub))

    def _on_write(self, index: int, subindex: int, od, data: bytes, **_) -> None:
        """An SDO download or an RPDO entry (python-canopen's thread): the state machine's inputs."""
        with self._lock:
            if index == 0x6040:
                cw = _U16.unpack(data)[0]
                self.controlwords.append(cw)
                new = next_state(self.state, cw, self._cw, self.fault_persists)
                if self.state == "FAULT" and new != "FAULT":
                    self.fault_code = 0
                    self._put(0x603F, 0)
                    self._put(0x1001, 0)
                    self.node.emcy.reset()
                self._cw = cw
                self.state = new
                self._refresh_statusword()
            elif index == 0x6060:
                mode = struct.unpack("<b", data)[0]
                if mode in (3, 9):
                    self.mode = mode
                    self._put(0x6061, mode)
            elif index == 0x60FF:
                self.target = struct.unpack("<l", data)[0]
            elif index == 0x1016 and subindex == 1:
                self._consume(struct.unpack("<I", data)[0])
            elif 0x1400 <= index <= 0x1BFF:
                self._pdo_dirty = True  # the master maps PDOs: read them again, once stored

    def _consume(self, value: int) -> None:
        """0x1016:1 written: watch node ``value >> 16`` for ``value & 0xFFFF`` ms (0: none)."""
        if self._hb_producer is not None:
            self.network.unsubscribe(0x700 + self._hb_producer, self._on_heartbeat)
        producer, ms = (value >> 16) & 0xFF, value & 0xFFFF
        self._hb_seen = None  # monitoring starts with the first heartbeat (CiA 301)
        if producer and ms:
            self._hb_producer, self._hb_time = producer, ms / 1000.0
            self.network.subscribe(0x700 + producer, self._on_heartbeat)
        else:
            self._hb_producer = None

    def _on_heartbeat(self, can_id: int, data, timestamp) -> None:
        self._hb_seen = time.perf_counter()

    def _heartbeat_missed(self, now: float) -> None:
        """The watched heartbeat is overdue: act as 0x6007 says (called with the lock held)."""
        self._hb_seen = None  # once per loss; a heartbeat again re-arms it
        self.watchdog_fired_at = now
        action = self._get(0x6007)
        if action == 1:
            self.fault(0x8130)
        elif action == 2:
            self.state = "SWITCH ON DISABLED"
        elif action == 3 and self.state == "OPERATION ENABLED":
            self.state = "QUICK STOP ACTIVE"

    def _on_rpdo(self, pdo) -> None:
        if self.silent or not pdo.enabled or self.node.nmt.state != "OPERATIONAL":
            return
        for var in pdo:
            self.node.set_data(var.index, var.subindex, var.get_data())

    # --- the motor and the PDOs ---------------------------------------------------------------------

    def _refresh_statusword(self) -> int:
        sw = STATUSWORDS[self.state] | 0x0200  # remote: the drive obeys the bus
        if self.state == "OPERATION ENABLED" and abs(self.motor.rpm - self.target) <= TARGET_WINDOW:
            sw |= 0x0400
        self._put(0x6041, sw)
        return sw

    def _run(self) -> None:
        last = time.perf_counter()
        while not self._stop.wait(self.tick):
            now = time.perf_counter()
            dt, last = now - last, now
            try:
                self._step(dt, now)
            except Exception:  # noqa: BLE001 - a dying fake must not take the test run down
                if self._stop.is_set():
                    return
                raise

    def _step(self, dt: float, now: float) -> None:
        with self._lock:
            if self._pdo_dirty:
                self._pdo_dirty = False
                self.node.tpdo.read(from_od=False)
                self.node.rpdo.read(from_od=False)
            seen = self._hb_seen
            if self._hb_producer is not None and seen is not None and now - seen > self._hb_time:
                self._heartbeat_missed(now)
            driving = self.state == "OPERATION ENABLED" and self.mode in (3, 9)
            self.motor.command(self.target if driving else 0.0)
            current = self.motor.step(max(dt, 1e-6), self.load)
            rpm = self.motor.rpm
            if self.state == "QUICK STOP ACTIVE" and abs(rpm) < 1.0:
                self.state = "SWITCH ON DISABLED"  # quick-stop option code 2
            self._put(0x606C, round(rpm))
            permille = round(current / self.rated_current * 1000.0)
            self._put(0x6078, max(-32768, min(32767, permille)))
            torque = round(self.load / self.rated_torque * 1000.0) if self.rated_torque else 0
            self._put(0x6077, max(-32768, min(32767, torque)))
            sw = self._refresh_statusword()
            if self.silent or self.node.nmt.state != "OPERATIONAL":
                return
            changed = sw != self._sent_sw
            self._sent_sw = sw
            for n, pdo in self.node.tpdo.map.items():
                if not pdo.enabled or not pdo.map or (pdo.trans_type or 0) < 254:
                    continue
                has_sw = any(v.index == 0x6041 for v in pdo)
                period = (pdo.event_timer or 0) / 1000.0
                due = self._due.get(n, 0.0)
                if not ((period and now >= due) or (changed and has_sw)):
                    continue
                self._due[n] = now + period if period else math.inf
                for var in pdo:
                    var.set_data(self.node.get_data(var.index, var.subindex))
                pdo.transmit()

    def __repr__(self) -> str:
        return (f"<FakeCia402Drive {self.interface}:{self.channel} node {self.node_id} "
                f"{state_name(self.statusword)}>")


def main(argv: list[str] | None = None) -> None:  # pragma: no cover - a person's rehearsal
    """Run a fake drive until Ctrl-C: ``python -m dentical.backends.fakes.cia402 --can IF:CH``."""
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--can", default="socketcan:vcan0", help="INTERFACE:CHANNEL")
    ap.add_argument("--node", type=int, default=1)
    ap.add_argument("--rated-current", type=float, default=2.0, help="A")
    a = ap.parse_args(argv)
    iface, _, chan = a.can.partition(":")
    d = FakeCia402Drive(chan, a.node, interface=iface, rated_current=a.rated_current)
    try:
        d.start()
    except Exception as exc:  # noqa: BLE001 - one line for a person at a terminal
        raise SystemExit(f"fake CiA 402 drive: cannot open {a.can}: {exc}") from None
    print(f"fake CiA 402 drive on {iface}:{chan} node {a.node}; Ctrl-C ends it", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        print(repr(d))
    finally:
        d.close()


if __name__ == "__main__":  # pragma: no cover
    main()
