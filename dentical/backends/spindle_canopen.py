"""The spindle drive over CANopen: CiA 402 profile velocity through python-canopen (docs/devices.md).

:class:`CanopenSpindle` implements :class:`~dentical.backends.base.SpindleBackend` for a CiA 402
drive (maxon EPOS4 and the like) on any python-can interface (``socketcan:can0``,
``pcan:PCAN_USBBUS1``, ``virtual:NAME`` for tests). It needs the optional extra ``devices``
(``pip install "dentical[devices]"``); this module imports ``canopen`` and ``can`` at its top, so
import it only where a drive is wanted (docs/hardware-spindle.md).

How a 500 Hz loop uses it
-------------------------
* :meth:`CanopenSpindle.connect` (blocking, ≈ 0.1 s on a quiet bus; at most about 5 s on a dead
  one) opens the bus, checks that the node is a CiA 402 drive, reads the rated current (0x6075),
  maps the process data to PDOs, starts the node, selects the mode and, with ``enable=True``,
  runs the state machine to *operation enabled*.
* :meth:`read` does not wait for the bus: the drive sends statusword, velocity and current in TPDO1
  every ``period`` (2 ms by default); python-canopen's receive thread decodes each one into a
  ready :class:`~dentical.backends.base.SpindleState`, and ``read`` returns the latest (median
  0.2 µs in a tight loop, 2 µs at a 500 Hz pace, p99 7 µs). If no TPDO1 came for
  ``stale_after`` seconds, ``read().fault`` names the lost link. It sends one frame only to
  repeat a stop the statusword has not confirmed after 20 ms.
* The drive watches dentical: a heartbeat thread sends COB-ID 0x700 + 127 every 25 ms, and
  the drive, configured at connection (0x1016 consumer heartbeat, 0x6007 = 1), faults and
  stops the motor 100 ms after it stops. It stops when the process dies, and also when, with
  the motor allowed to turn (from :meth:`command_rpm` to :meth:`stop`), neither ``read`` nor
  ``command_rpm`` was called for ``hang_after`` (0.25 s): a hung loop.
* :meth:`command_rpm` sends one RPDO (controlword and target velocity in one frame) and does not
  wait for an answer: one CAN frame per call (median ≈ 55 µs, p99 ≈ 0.15 ms at 500 Hz against
  the fake on the virtual bus of a 2-core machine; the receive threads share the interpreter).
* :meth:`stop` is non-blocking too: one RPDO with target 0 and *disable operation* (0x07).
* :meth:`enable`, :meth:`fault_reset`, :meth:`close` block on the state machine (up to ≈ 1 s)
  and belong before or after the loop, not in it.

All calls are meant to come from one thread (the loop's); the receive thread only writes the
cached reading, which is replaced whole (one attribute assignment), never mutated.

Where python-canopen's CiA 402 support is used, and where it falls short
------------------------------------------------------------------------
Used as is: :class:`canopen.profiles.p402.BaseNode402` for the state machine out of a fault
(``node.state = "SWITCH ON DISABLED"`` walks there from any state and checks the statusword
after each step), the operation mode (``node.op_mode``), the PDO bookkeeping
(``setup_402_state_machine``: controlword and mode go out in RPDOs, statusword and mode display
come back in TPDOs), and its state and controlword tables (``State402``). Where it falls short:

1. ``op_mode = ...`` swallows its own failures (a timeout or a refused SDO is only logged), so
   :meth:`set_mode` reads the mode display (0x6061) back and raises if it does not match.
2. A stuck transition raises a bare ``RuntimeError("Timeout when trying to change state")``;
   :meth:`enable` turns it into a :class:`~dentical.errors.DeviceError` naming the node, the
   state it got stuck in and its statusword (a drive whose power stage is off stays in
   *switch on disabled* silently, docs/devices.md#enable-sequence).
3. ``reset_from_fault()`` always waits its full 0.4 s timeout (its own FIXME: the rising edge of
   bit 7 only comes with the next transition) and then re-enables the drive, i.e. the motor may
   turn without anyone asking. :meth:`fault_reset` instead writes target 0, controlword 0x00,
   then asks BaseNode402 for *switch on disabled* (transition 15, controlword 0x80), and leaves
   enabling to an explicit :meth:`enable`.
4. :meth:`stop` must not block a control loop nor depend on an answer from a drive that may be
   gone, so it writes the RPDO itself (target 0 with ``State402.CW_SWITCH_ON``, i.e. *disable
   operation*) instead of ``node.state = "SWITCHED ON"``, which waits for the statusword.
5. BaseNode402 has no notion of current, velocity units, the drive's fault code or a lost
   link: the unit conversion, the EMCY listener and the staleness check are here.
6. ``node.state = "OPERATION ENABLED"`` walks through FAULT too: a fault that appears while
   the drive is being enabled is reset (0x80) on the way and the motor enabled after it, its
   cause unseen. :meth:`enable` therefore sends 0x06, 0x07, 0x0F itself, each once the
   statusword shows the state before, and raises on a fault. BaseNode402's walk remains for
   :meth:`fault_reset`, whose purpose is the reset.

Units (SI and rpm at the interface, the drive's units only inside this module)
------------------------------------------------------------------------------
* Speed: 0x60FF and 0x606C count ``counts_per_rpm`` per motor rpm (1 on a maxon drive in its
  default velocity unit, rpm; 1000 if 0x60A9 selects 0.001 rpm). The file turns ``gear_ratio``
  times slower than the motor: ``counts = rpm_file · gear_ratio · counts_per_rpm``.
* Current: 0x6078 is in ‰ of the rated current 0x6075 (mA), read once at connection:
  ``i [A] = |0x6078| · 0x6075 / 10⁶``. The magnitude is reported, as by the simulated spindle:
  the rotation guard compares it with a threshold whatever the direction
  (docs/devices.md#current-as-a-torque-proxy).
"""

from __future__ import annotations

import contextlib
import logging
import math
import struct
import threading
import time
from dataclasses import dataclass

import can
import canopen
from canopen.objectdictionary import (
    INTEGER8,
    INTEGER16,
    INTEGER32,
    UNSIGNED8,
    UNSIGNED16,
    UNSIGNED32,
    VISIBLE_STRING,
    ObjectDictionary,
    ODArray,
    ODRecord,
    ODVariable,
)
from canopen.profiles.p402 import BaseNode402, OperationMode, State402
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from dentical.backends.base import SpindleState
from dentical.errors import DeviceError, InputError

__all__ = [
    "CIA402_DEVICE_PROFILE",
    "DEFAULT_MAX_RPM",
    "MODES",
    "CanopenSpindle",
    "CanAddress",
    "cia402_object_dictionary",
    "parse_can",
    "parse_spindle_spec",
    "state_name",
]

# python-canopen logs its warnings (an aborted SDO, "statusword not in a PDO") with no handler
# set, so Python's last-resort handler would print them under a command's one-line message;
# every such event reaches the caller here as a DeviceError or a reading instead
for _name in ("canopen", "can"):
    logging.getLogger(_name).addHandler(logging.NullHandler())

#: the low 16 bits of 0x1000 (device type) of a CiA 402 drive
CIA402_DEVICE_PROFILE = 402
#: commands beyond this (rpm at the file) are clamped: endodontic files turn at 150-1000 rpm
DEFAULT_MAX_RPM = 1000.0
#: our names of the velocity modes → python-canopen's names (0x6060 codes 3 and 9)
MODES = {"pv": "PROFILED VELOCITY", "csv": "CYCLIC SYNCHRONOUS VELOCITY"}
#: the master's node ID in its heartbeat (COB-ID 0x700 + ID) that the drive watches
MASTER_ID = 127
#: 0x6007 on a lost heartbeat: 1 = fault (the drive's fault reaction stops the motor, and the
#: fault stays until someone resets it; 2 disable voltage, 3 quick stop, 0 nothing)
ABORT_CONNECTION_FAULT = 1
#: a drive's EMCY / 0x603F code for a missed heartbeat (CiA 301: life guard or heartbeat error)
HEARTBEAT_ERROR = 0x8130
#: TPDO1: statusword (U16), velocity actual (I32), current actual (I16, ‰): one 8-byte frame
TPDO1 = struct.Struct("<Hih")
#: the state machine's own time-outs are 0.4 s per step, 0.8 s in all; a reset needs one more
STATE_TIMEOUT = 1.5


# --- addresses -------------------------------------------------------------------------------


@dataclass(frozen=True)
class CanAddress:
    """Where a drive is: the python-can interface and channel, and the CANopen node ID."""

    interface: str
    channel: str
    node: int

    def __str__(self) -> str:
        return f"CAN {self.interface}:{self.channel} node {self.node}"


def parse_can(text: str, node: int | None, name: str = "--can") -> CanAddress:
    """``INTERFACE:CHANNEL`` (``socketcan:can0``, ``virtual:test``) and a node ID 1–127.

    A bare ``CHANNEL`` means socketcan. The channel may itself contain ``:``.

    Raises
    ------
    InputError
        A malformed address or a node ID out of range.
    """
    t = (text or "").strip()
    iface, sep, chan = t.partition(":")
    if not sep:
        iface, chan = "socketcan", iface
    if not iface or not chan:
        raise InputError(f"{name} {text!r}: expected INTERFACE:CHANNEL, e.g. socketcan:can0")
    if node is None or not 1 <= int(node) <= 127:
        raise InputError(f"--node {node}: a CANopen node ID is 1 to 127")
    return CanAddress(iface, chan, int(node))


def parse_spindle_spec(text: str, name: str = "--spindle") -> CanAddress:
    """``can:INTERFACE:CHANNEL:NODE`` or ``can:CHANNEL:NODE`` (socketcan), as ``run --spindle`` takes.

    Raises
    ------
    InputError
        Naming the option and what is expected.
    """
    parts = (text or "").strip().split(":")
    if len(parts) < 3 or parts[0] != "can":
        raise InputError(f"{name} {text!r}: expected can:INTERFACE:CHANNEL:NODE "
                         "(e.g. can:socketcan:can0:1) or can:CHANNEL:NODE")
    try:
        node = int(parts[-1], 0)
    except ValueError:
        raise InputError(f"{name} {text!r}: the node ID {parts[-1]!r} is not a number") from None
    if len(parts) == 3:
        return parse_can(parts[1], node, name)
    return parse_can(parts[1] + ":" + ":".join(parts[2:-1]), node, name)


# --- the object dictionary -------------------------------------------------------------------


def _var(name: str, index: int, data_type: int, access: str = "rw", sub: int = 0,
         default=None, pdo: bool = False) -> ODVariable:
    v = ODVariable(name, index, sub)
    v.data_type, v.access_type, v.default, v.pdo_mappable = data_type, access, default, pdo
    return v


def _pdo_records(od: ObjectDictionary, com: int, mapping: int, cob_base: int, node_id: int,
                 label: str) -> None:
    for n in range(4):
        rec = ODRecord(f"{label} communication parameter {n + 1}", com + n)
        rec.add_member(_var("Highest sub-index supported", com + n, UNSIGNED8, "const", 0, 6))
        # PDOs 2-4 start disabled (bit 31, "not valid"), as on most drives out of the box
        cob = cob_base + 0x100 * n + node_id + (0 if n == 0 else 0x80000000)
        rec.add_member(_var("COB-ID", com + n, UNSIGNED32, "rw", 1, cob))
        rec.add_member(_var("Transmission type", com + n, UNSIGNED8, "rw", 2, 255))
        rec.add_member(_var("Inhibit time", com + n, UNSIGNED16, "rw", 3, 0))
        rec.add_member(_var("Event timer", com + n, UNSIGNED16, "rw", 5, 0))
        rec.add_member(_var("SYNC start value", com + n, UNSIGNED8, "rw", 6, 0))
        od.add_object(rec)
        rec = ODRecord(f"{label} mapping parameter {n + 1}", mapping + n)
        rec.add_member(_var("Number of mapped objects", mapping + n, UNSIGNED8, "rw", 0, 0))
        for s in range(1, 9):
            rec.add_member(_var(f"Mapped object {s}", mapping + n, UNSIGNED32, "rw", s, 0))
        od.add_object(rec)


def cia402_object_dictionary(node_id: int = 1) -> ObjectDictionary:
    """The CiA 301/402 objects dentical uses, with their standard types (an EDS in code).

    A vendor's EDS describes many more objects; these are the ones read or written here, so the
    same dictionary serves any CiA 402 drive (and the fake, :mod:`.fakes.cia402`, which adds its
    values). Only a drive's *access* to them is checked at run time (an SDO abort says which).

    Parameters
    ----------
    node_id : int
        For the default COB-IDs of the PDOs (0x180 + ID...).

    Returns
    -------
    canopen.ObjectDictionary
    """
    od = ObjectDictionary()
    od.node_id = node_id
    for args in (
        ("Device type", 0x1000, UNSIGNED32, "ro"),
        ("Error register", 0x1001, UNSIGNED8, "ro"),
        ("Manufacturer device name", 0x1008, VISIBLE_STRING, "const"),
        ("Manufacturer hardware version", 0x1009, VISIBLE_STRING, "const"),
        ("Manufacturer software version", 0x100A, VISIBLE_STRING, "const"),
        ("Producer heartbeat time", 0x1017, UNSIGNED16, "rw"),
        ("Abort connection option code", 0x6007, INTEGER16, "rw"),
        ("Error code", 0x603F, UNSIGNED16, "ro"),
        ("Controlword", 0x6040, UNSIGNED16, "rw"),
        ("Statusword", 0x6041, UNSIGNED16, "ro"),
        ("Modes of operation", 0x6060, INTEGER8, "rw"),
        ("Modes of operation display", 0x6061, INTEGER8, "ro"),
        ("Velocity actual value", 0x606C, INTEGER32, "ro"),
        ("Motor rated current", 0x6075, UNSIGNED32, "rw"),
        ("Motor rated torque", 0x6076, UNSIGNED32, "rw"),
        ("Torque actual value", 0x6077, INTEGER16, "ro"),
        ("Current actual value", 0x6078, INTEGER16, "ro"),
        ("Target velocity", 0x60FF, INTEGER32, "rw"),
        ("Supported drive modes", 0x6502, UNSIGNED32, "ro"),
    ):
        od.add_object(_var(*args, pdo=args[1] >= 0x6000))
    ident = ODRecord("Identity object", 0x1018)
    ident.add_member(_var("Number of entries", 0x1018, UNSIGNED8, "const", 0, 4))
    for s, n in enumerate(("Vendor-ID", "Product code", "Revision number", "Serial number"), 1):
        ident.add_member(_var(n, 0x1018, UNSIGNED32, "ro", s))
    od.add_object(ident)
    consumer = ODArray("Consumer heartbeat time", 0x1016)
    consumer.add_member(_var("Number of entries", 0x1016, UNSIGNED8, "const", 0, 1))
    consumer.add_member(_var("Consumer heartbeat time 1", 0x1016, UNSIGNED32, "rw", 1))
    od.add_object(consumer)
    _pdo_records(od, 0x1400, 0x1600, 0x200, node_id, "RPDO")
    _pdo_records(od, 0x1800, 0x1A00, 0x180, node_id, "TPDO")
    return od


def state_name(statusword: int) -> str:
    """The CiA 402 state of a statusword (``"OPERATION ENABLED"``...), by the standard masks."""
    for name, (mask, value) in State402.SW_MASK.items():
        if statusword & mask == value:
            return name
    return "UNKNOWN"


#: the standard's error-code classes (the high byte of an EMCY or 0x603F code)
_ERROR_CLASSES = {0x00: "no error", 0x10: "generic", 0x20: "current", 0x21: "current, input side",
                  0x22: "current inside the device", 0x23: "current, output side",
                  0x30: "voltage", 0x31: "mains voltage", 0x32: "voltage inside the device",
                  0x33: "output voltage", 0x40: "temperature", 0x41: "ambient temperature",
                  0x42: "device temperature", 0x50: "device hardware", 0x60: "device software",
                  0x70: "additional modules", 0x80: "monitoring", 0x81: "communication",
                  0x82: "protocol error", 0x84: "velocity or speed", 0x86: "position",
                  0x90: "external error", 0xF0: "additional functions", 0xFF: "device specific"}


def describe_error(code: int) -> str:
    """``"0x2310 (current, output side)"``: an EMCY / 0x603F code and its standard class."""
    cls = _ERROR_CLASSES.get(code >> 8) or _ERROR_CLASSES.get((code >> 8) & 0xF0, "unknown")
    return f"0x{code:04X} ({cls})"


# --- the backend -------------------------------------------------------------------------------


#: how long close() waits for the drive to report itself disabled (s), twice at most
CLOSE_WAIT = 0.2
#: a stop the statusword does not confirm within this (s) is sent again by read()
STOP_CONFIRM = 0.02
#: an enable step whose state has not moved within this (s) is sent again
ENABLE_RESEND = 0.05
#: the enable walk: in this state, send this controlword (CiA 402's transitions 2, 3, 4; out of
#: quick stop active, 12 to switch on disabled first)
_ENABLE_STEPS = {"SWITCH ON DISABLED": 0x06, "READY TO SWITCH ON": 0x07, "SWITCHED ON": 0x0F,
                 "QUICK STOP ACTIVE": 0x00}


class _Heartbeat:
    """dentical's heartbeat to the drive, from a thread of its own.

    It beats every ``period`` (COB-ID ``cob_id``, one byte 0x05: operational) while the process
    lives, except once the caller, with ``armed`` set (the motor may turn), has not set
    ``kicked`` (``time.monotonic()``) for ``hang_after``: then it falls silent for good, and the
    drive, missing it, faults (docs/hardware-spindle.md#the-drives-watchdog). A failed send is
    counted in ``errors`` and the next beat tries again: one lost frame is not a silence.
    """

    def __init__(self, network, cob_id: int, period: float, hang_after: float):
        self.kicked = time.monotonic()
        self.armed = False
        self.silenced = False
        self.errors = 0
        self.hang_after = float(hang_after)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(network, cob_id, float(period)),
                                        name="dentical-heartbeat", daemon=True)
        self._thread.start()

    def _run(self, network, cob_id: int, period: float) -> None:
        while not self._stop.is_set():
            if self.armed and time.monotonic() - self.kicked > self.hang_after:
                self.silenced = True  # latched: a caller that wakes up again is not trusted
            if not self.silenced:
                try:
                    network.send_message(cob_id, b"\x05")
                except (can.CanError, OSError, RuntimeError):
                    self.errors += 1
            self._stop.wait(period)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(1.0)


class CanopenSpindle:
    """A CiA 402 drive turning the handpiece, behind :class:`~dentical.backends.base.SpindleBackend`.

    Build it with :meth:`connect`; use it as a context manager or call :meth:`close`. See the
    module notes for what blocks (set-up, enable, reset, close) and what does not (read,
    command_rpm, stop).

    Parameters
    ----------
    network : canopen.Network
        Connected; closed with the spindle if ``own_network``.
    node : canopen.profiles.p402.BaseNode402
        The drive, added to ``network``.
    address : CanAddress
        For messages.
    rated_current : float
        0x6075 (A), > 0.
    gear_ratio : float
        Motor revolutions per file revolution.
    counts_per_rpm : float
        Drive velocity counts (0x60FF, 0x606C) per motor rpm.
    max_rpm : float
        Commands are clamped to ±max_rpm (rpm at the file).
    period : float
        TPDO1 period the drive was asked for (s).
    stale_after : float
        No TPDO1 for this long (s) is a lost link, reported in ``read().fault``.
    own_network : bool
        Disconnect ``network`` in :meth:`close`.
    """

    def __init__(self, network, node, address: CanAddress, rated_current: float, *,
                 gear_ratio: float = 1.0, counts_per_rpm: float = 1.0, max_rpm: float = DEFAULT_MAX_RPM,
                 period: float = 0.002, stale_after: float | None = None,
                 own_network: bool = True):
        self.network = network
        self.node = node
        self.address = address
        self.rated_current = float(rated_current)
        self.gear_ratio = float(gear_ratio)
        self.counts_per_rpm = float(counts_per_rpm)
        self.max_rpm = float(max_rpm)
        self.period = float(period)
        self.stale_after = float(stale_after) if stale_after else max(0.05, 25.0 * self.period)
        self._own = own_network
        self._scale = self.gear_ratio * self.counts_per_rpm  # counts per file rpm
        self._amp = self.rated_current / 1000.0  # A per ‰
        self._state = SpindleState(0.0, 0.0, None)
        self._statusword = 0
        self._last_rx = -math.inf  # time.monotonic() of the last TPDO1
        self._emcy: str | None = None
        self._expect_enabled = False
        self._closed = False
        #: longest wait for a state change (s), on top of BaseNode402's own 0.8 s per attempt
        self.state_timeout = STATE_TIMEOUT
        self._tx_error: str | None = None
        self._beat: _Heartbeat | None = None  # dentical's heartbeat, while the drive watches it
        self._watching = False
        self._stop_sent: float | None = None  # when an unconfirmed stop was last sent
        self._lock = threading.Lock()  # one writer of the RPDO at a time (loop vs close)
        self._rpdo1 = node.rpdo[1]
        self._cw = self._rpdo1[0x6040]
        self._target = self._rpdo1[0x60FF]
        node.tpdo[1].add_callback(self._on_tpdo1)
        node.emcy.add_callback(self._on_emcy)

    # --- construction --------------------------------------------------------------------------

    @classmethod
    def connect(cls, address: CanAddress, *, bitrate: int | None = None, mode: str = "pv",
                enable: bool = False, gear_ratio: float = 1.0, counts_per_rpm: float = 1.0,
                max_rpm: float = DEFAULT_MAX_RPM, period: float = 0.002,
                stale_after: float | None = None, heartbeat: float = 0.1,
                watchdog: float = 0.1, master_id: int = MASTER_ID,
                hang_after: float = 0.25) -> CanopenSpindle:
        """Open the bus, check and set up the drive; with ``enable``, run it to operation enabled.

        Parameters
        ----------
        address : CanAddress
            ``parse_can("socketcan:can0", 1)``.
        bitrate : int, optional
            For interfaces that set it themselves (pcan, kvaser...); socketcan takes it from
            ``ip link``.
        mode : {"pv", "csv"}
            Profile velocity (3; the drive ramps) or cyclic synchronous velocity (9; the
            master then also sends SYNC every ``period``).
        enable : bool
            Also :meth:`enable` (the motor holds 0 rpm until commanded).
        gear_ratio, counts_per_rpm, max_rpm, period, stale_after
            As the class parameters.
        heartbeat : float
            Producer heartbeat asked of the drive (s; 0 leaves 0x1017 alone).
        watchdog : float
            The drive's own watchdog on dentical (s, 0.003–60; 0 = none): dentical sends a
            heartbeat (COB-ID 0x700 + ``master_id``) every quarter of it, and the drive, told
            to expect one (0x1016) and to fault when it misses it (0x6007 = 1), stops the
            motor by itself if dentical dies or loses the bus, or, while the motor may turn
            (from :meth:`command_rpm` to :meth:`stop`), if the caller stops calling
            :meth:`read` or :meth:`command_rpm` for ``hang_after``
            (docs/hardware-spindle.md#the-drives-watchdog).
        hang_after : float
            See ``watchdog`` (s); default 0.25 s, over a hundred 2 ms ticks.
        master_id : int
            The node ID dentical's heartbeat carries (1–127, not the drive's).

        Raises
        ------
        DeviceError
            The bus cannot be opened, the node does not answer (within ≈ 0.6 s), is not a
            CiA 402 drive, refuses the set-up or the watchdog, or does not reach the
            requested state.
        InputError
            An unknown mode or a non-positive ratio.
        """
        if mode not in MODES:
            raise InputError(f"mode {mode!r}: expected one of {', '.join(MODES)}")
        for name, v in (("gear_ratio", gear_ratio), ("counts_per_rpm", counts_per_rpm),
                        ("max_rpm", max_rpm), ("period", period)):
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{name} {v!r}: must be a positive number")
        if not (watchdog == 0 or 0.003 <= watchdog <= 60.0):
            raise InputError(f"spindle watchdog {watchdog!r} s: 0 (none) or 0.003 to 60 s")
        if not 1 <= int(master_id) <= 127 or int(master_id) == address.node:
            raise InputError(f"master node ID {master_id!r}: 1 to 127, not the drive's "
                             f"({address.node})")
        network = canopen.Network()
        # the receive thread checks for shutdown this often (s): close() takes at most that long
        network.NOTIFIER_CYCLE = 0.1
        kw = {} if bitrate is None else {"bitrate": int(bitrate)}
        try:
            network.connect(interface=address.interface, channel=address.channel, **kw)
        except (can.CanError, OSError, ValueError, ImportError) as exc:
            raise DeviceError(f"CAN {address.interface}:{address.channel}: cannot open the "
                              f"bus: {exc}") from None
        self = None
        try:
            node = BaseNode402(address.node, cia402_object_dictionary(address.node))
            network.add_node(node)
            rated = _setup(node, address, period, heartbeat, mode)
            self = cls(network, node, address, rated, gear_ratio=gear_ratio,
                       counts_per_rpm=counts_per_rpm, max_rpm=max_rpm, period=period,
                       stale_after=stale_after)
            self._watch(watchdog, int(master_id), float(hang_after))
            self._start(mode)
            if enable:
                self.enable()
            return self
        except BaseException as exc:
            if self is not None:
                self.close()
            else:
                network.disconnect()
            if isinstance(exc, (can.CanError, RuntimeError)) and not isinstance(exc, DeviceError):
                raise DeviceError(f"{address}: the bus failed during the set-up: {exc}") from None
            raise

    def _watch(self, watchdog: float, master_id: int, hang_after: float) -> None:
        """Start dentical's heartbeat and make the drive fault when it stops (SDO)."""
        if watchdog <= 0:
            return
        ms = max(3, round(watchdog * 1000))
        self._beat = _Heartbeat(self.network, 0x700 + master_id, ms / 4000.0, hang_after)
        where = self.address
        for index, sub, value, what in (
                (0x6007, None, ABORT_CONNECTION_FAULT, "abort connection option code"),
                (0x1016, 1, (master_id << 16) | ms, "consumer heartbeat time")):
            try:
                obj = self.node.sdo[index] if sub is None else self.node.sdo[index][sub]
                obj.raw = value
            except SdoAbortedError as exc:
                raise DeviceError(
                    f"{where}: refuses its watchdog on dentical, 0x{index:04X} {what} ({exc}): "
                    "without it the motor would keep turning if dentical stopped; a drive "
                    "that has none needs --spindle-watchdog 0 (docs/hardware-spindle.md)") from None
            except SdoCommunicationError:
                raise DeviceError(f"{where}: stopped answering while setting its watchdog "
                                  f"(0x{index:04X})") from None
        self._watching = True

    def _unwatch(self, disabled: bool) -> None:
        """End the heartbeat; tell the drive to stop watching first only if it is ``disabled``.

        A drive that did not confirm it stopped keeps watching: the silence that follows makes
        it fault and stop by itself.
        """
        try:
            if self._watching and disabled:
                self._watching = False
                with contextlib.suppress(SdoAbortedError, SdoCommunicationError, can.CanError,
                                         OSError, RuntimeError):
                    self.node.sdo[0x1016][1].raw = 0
        finally:
            beat, self._beat = self._beat, None
            if beat is not None:
                beat.stop()

    def _start(self, mode: str) -> None:
        """NMT operational, wait for the first TPDO, select the mode."""
        node, where = self.node, self.address
        self._target.raw = 0
        self._cw.raw = 0
        node.nmt.state = "OPERATIONAL"
        # target 0 and disable voltage at once: a drive left enabled (by a crashed session or
        # another tool) would otherwise keep turning at its old target until commanded
        self._send()
        if node.tpdo[1].wait_for_reception(timeout=max(0.5, 20 * self.period)) is None:
            raise DeviceError(f"{where}: no PDO after NMT start (is the drive's PDO set-up "
                              "locked, or the bus overloaded?)")
        if mode == "csv":
            # cyclic synchronous velocity applies 0x60FF on each SYNC
            self.network.sync.start(self.period)
        self.set_mode(mode)

    def set_mode(self, mode: str) -> None:
        """Select ``"pv"`` (0x6060 = 3) or ``"csv"`` (9) and check the drive's display (0x6061).

        Raises
        ------
        DeviceError
            The drive does not support the mode or does not show it within 0.5 s.
        """
        name = MODES[mode]
        where = self.address
        try:
            if not self.node.is_op_mode_supported(name):
                raise DeviceError(f"{where}: the drive does not support {name.lower()} "
                                  f"(0x6502 = 0x{self.node._op_mode_support:08X})")
            self.node.op_mode = name  # BaseNode402 logs, but does not raise, on failure
        except (SdoCommunicationError, SdoAbortedError) as exc:
            raise DeviceError(f"{where}: selecting {name.lower()}: {exc}") from None
        shown = self.node.tpdo_values.get(0x6061)
        if shown != OperationMode.NAME2CODE[name]:
            raise DeviceError(f"{where}: asked for {name.lower()} (0x6060 = "
                              f"{OperationMode.NAME2CODE[name]}) but the drive shows mode {shown}")

    # --- the SpindleBackend protocol -----------------------------------------------------------

    def read(self) -> SpindleState:
        """The latest speed (rpm at the file), current (A) and fault; never blocks.

        ``fault`` is the drive's (statusword fault bit, with its EMCY code), a lost link (no
        TPDO1 for ``stale_after``), a drive that left *operation enabled* on its own, or a
        heartbeat fallen silent. Each call also tells the heartbeat the caller is alive, and
        sends again a :meth:`stop` the drive has not confirmed (one frame, non-blocking).
        """
        s = self._state
        now = time.monotonic()
        beat = self._beat
        if beat is not None:
            beat.kicked = now
            if beat.silenced:
                return SpindleState(s.rpm, s.current, (
                    f"{self.address}: dentical's heartbeat fell silent (no read() or "
                    f"command_rpm() for over {beat.hang_after:g} s while the motor could "
                    "turn): the drive's watchdog stops it"))
        if now - self._last_rx > self.stale_after:
            return SpindleState(s.rpm, s.current, self._stale_message())
        if self._stop_sent is not None and now - self._stop_sent > STOP_CONFIRM:
            self._confirm_stop(now)
        return s

    def _confirm_stop(self, now: float) -> None:
        """A stop not yet confirmed by the statusword: send it again, or call it done."""
        if self._statusword & 0x6F != 0x27:  # no longer operation enabled
            self._stop_sent = None
            return
        with self._lock:
            self._stop_sent = now
            self._send()

    def command_rpm(self, rpm: float) -> None:
        """Target speed (rpm at the file, negative reverses), clamped to ±max_rpm; one RPDO.

        The drive follows only in *operation enabled* (after :meth:`enable`); otherwise the
        target is stored and applied once enabled.

        Raises
        ------
        InputError
            ``rpm`` is not finite.
        """
        r = float(rpm)
        if not math.isfinite(r):
            raise InputError(f"rpm {rpm!r} is not finite")
        m = self.max_rpm
        r = m if r > m else -m if r < -m else r
        beat = self._beat
        if beat is not None:  # the motor may turn: the caller's silence now stops it
            beat.kicked = time.monotonic()
            beat.armed = True
        with self._lock:
            self._target.raw = round(r * self._scale)
            self._send()

    def stop(self) -> None:
        """Target 0 and *disable operation* (the drive stops turning and holds no torque).

        Non-blocking, one RPDO (tried three times if the bus refuses it); it does not wait for
        the drive. Until the statusword shows the drive out of *operation enabled*, each
        :meth:`read` after ``STOP_CONFIRM`` sends it again. :meth:`enable` turns it on again.
        """
        self._expect_enabled = False
        with self._lock:
            self._target.raw = 0
            if self._statusword & 0x4F != 0x08:  # a faulted drive stays faulted (no edge)
                self._cw.raw = State402.CW_SWITCH_ON
            for _ in range(3):
                if self._send():
                    break
        self._stop_sent = time.monotonic()
        if self._beat is not None:
            self._beat.armed = False  # nothing turns: a slow caller is no longer a hazard

    # --- state machine -------------------------------------------------------------------------

    def enable(self) -> None:
        """Walk the drive to *operation enabled* with target 0 (BaseNode402's state machine).

        Raises
        ------
        DeviceError
            The drive is in fault (reset it first, :meth:`fault_reset`), or a transition does
            not complete: names the state and statusword it stuck at.
        """
        where = self.address
        if self.node.is_faulted():
            raise DeviceError(f"{where}: the drive is in fault "
                              f"({self._fault_text(self._error_code())}); fix its cause, then "
                              "dentical spindle check --reset-fault")
        with self._lock:
            self._target.raw = 0
        self._stop_sent = None
        self._walk_to_enabled()
        self._expect_enabled = True

    def _walk_to_enabled(self) -> None:
        """0x06 → 0x07 → 0x0F, each once its state shows; a fault on the way is an error.

        BaseNode402's ``state = "OPERATION ENABLED"`` would pass through a fault that appears
        meanwhile by resetting it (0x80) and go on to enable the motor.
        """
        where = self.address
        t_end = time.monotonic() + self.state_timeout
        sent, sent_at = None, -math.inf
        while True:
            sw = self._statusword
            state = state_name(sw)
            if state == "OPERATION ENABLED":
                return
            if state in ("FAULT", "FAULT REACTION ACTIVE"):
                raise DeviceError(f"{where}: the drive faulted while being enabled "
                                  f"({self._fault_text(self._error_code())}); not resetting it: "
                                  "fix the cause, then spindle check --reset-fault")
            step = _ENABLE_STEPS.get(state)
            now = time.monotonic()
            # each step once its state shows, and again if the state has not moved in 50 ms
            # (a lost frame)
            if step is not None and (sent != state or now - sent_at > ENABLE_RESEND):
                sent, sent_at = state, now
                with self._lock:
                    self._cw.raw = step
                    self._send()
            if time.monotonic() > t_end:
                raise DeviceError(f"{where}: stuck in {state.lower()} (statusword 0x{sw:04X}) "
                                  "on the way to operation enabled (is the power stage supplied "
                                  "and the enable input set?)")
            time.sleep(0.002)

    def fault_reset(self) -> bool:
        """Clear a drive fault: target 0, controlword 0 then 0x80 (the rising edge).

        The drive ends in *switch on disabled*, not enabled: call :meth:`enable` to turn again.

        Returns
        -------
        bool
            True if there was a fault to clear.

        Raises
        ------
        DeviceError
            The fault persists (its cause is still there).
        """
        self._expect_enabled = False
        if not self.node.is_faulted() and state_name(self._statusword) != "FAULT REACTION ACTIVE":
            return False
        with self._lock:
            self._target.raw = 0
            self._cw.raw = State402.CW_DISABLE_VOLTAGE  # bit 7 low, so that 0x80 is an edge
            self._send()
        self._transition("SWITCH ON DISABLED")
        self._emcy = None
        return True

    def _transition(self, target: str) -> None:
        node, where = self.node, self.address
        t_end = time.monotonic() + self.state_timeout
        while True:
            try:
                node.state = target
                return
            except RuntimeError:
                if time.monotonic() > t_end:
                    sw = self._statusword
                    raise DeviceError(
                        f"{where}: stuck in {state_name(sw).lower()} (statusword 0x{sw:04X}) "
                        f"on the way to {target.lower()}"
                        + (f"; {self._fault_text(self._error_code())}" if node.is_faulted() else
                           " (is the power stage supplied and the enable input set?)")) from None
            except ValueError as exc:  # an illegal transition, e.g. out of a fault
                raise DeviceError(f"{where}: {exc}") from None
            except can.CanError as exc:
                raise DeviceError(f"{where}: the bus failed: {exc}") from None

    # --- readings for the check command (SDO: blocking, a few ms each) --------------------------

    def identity(self) -> dict:
        """Device type, 0x1018 identity, device name, hardware and software versions (SDO).

        A value the drive does not have is None.
        """
        sdo = self.node.sdo
        out = {"device_type": self._sdo(0x1000)}
        for key, sub in (("vendor_id", 1), ("product_code", 2), ("revision", 3), ("serial", 4)):
            out[key] = self._sdo(0x1018, sub)
        for key, index in (("device_name", 0x1008), ("hardware_version", 0x1009),
                           ("software_version", 0x100A)):
            try:
                out[key] = sdo[index].raw.strip("\x00 ")
            except (SdoAbortedError, SdoCommunicationError):
                out[key] = None
            except can.CanError as exc:
                raise DeviceError(f"{self.address}: the bus failed: {exc}") from None
        return out

    def status(self) -> dict:
        """A fresh reading by SDO: state, mode, speed, current, torque, error code, fault."""
        sw = self._sdo(0x6041)
        if sw is None:
            raise DeviceError(f"{self.address}: the statusword (0x6041) cannot be read")
        mode = self._sdo(0x6061)
        vel = self._sdo(0x606C)
        cur = self._sdo(0x6078)
        code = self._sdo(0x603F)
        return {
            "statusword": sw,
            "state": state_name(sw),
            "mode": OperationMode.CODE2NAME.get(mode, f"{mode}") if mode is not None else None,
            "mode_code": mode,
            "velocity_rpm": None if vel is None else vel / self._scale,
            "current_A": None if cur is None else abs(cur) * self._amp,
            "rated_current_A": self.rated_current,
            "torque_permille": self._sdo(0x6077),
            "error_code": code,
            "fault": self._fault_text(code) if sw & 0x4F in (0x08, 0x0F) else None,
        }

    def _error_code(self) -> int | None:
        """0x603F by SDO, or None if the drive does not say (for a message: never raises)."""
        try:
            return self._sdo(0x603F)
        except DeviceError:
            return None

    def _sdo(self, index: int, sub: int | None = None):
        try:
            v = self.node.sdo[index] if sub is None else self.node.sdo[index][sub]
            return v.raw
        except SdoAbortedError:
            return None
        except SdoCommunicationError:
            raise DeviceError(f"{self.address}: no answer reading 0x{index:04X} by SDO") from None
        except can.CanError as exc:
            raise DeviceError(f"{self.address}: the bus failed reading 0x{index:04X}: {exc}") from None

    # --- close -----------------------------------------------------------------------------------

    def close(self) -> None:
        """Target 0, disable the drive (switch on disabled), NMT pre-operational, close the bus.

        Safe to call twice and on a dead link (it then only closes the bus).
        """
        if self._closed:
            return
        self._closed = True
        if self._beat is not None:
            self._beat.armed = False  # close() is bounded, and ends the heartbeat itself
        try:
            if self.network.bus is not None:
                with self._lock:
                    self._target.raw = 0
                    if self._statusword & 0x4F != 0x08:
                        self._cw.raw = State402.CW_DISABLE_VOLTAGE
                    self._send()
                # wait (briefly) for the drive to confirm it is disabled before leaving
                # operational, so that a closed backend means a disabled motor
                disabled = False
                for _ in range(2):  # a lost frame is sent once more
                    deadline = time.monotonic() + CLOSE_WAIT
                    while not (disabled := self._disabled()) and time.monotonic() < deadline:
                        time.sleep(0.002)
                    if disabled:
                        break
                    with self._lock:
                        self._send()
                self.network.sync.stop()
                self._unwatch(disabled)
                self.node.nmt.state = "PRE-OPERATIONAL"
        except (can.CanError, OSError, RuntimeError):
            pass  # the bus is gone: nothing more to tell the drive
        finally:
            self._unwatch(False)  # if the above did not get there: the heartbeat ends here
            if self._own:
                self.network.disconnect()

    def _disabled(self) -> bool:
        return state_name(self._statusword) in ("SWITCH ON DISABLED", "FAULT",
                                                "NOT READY TO SWITCH ON")

    def __enter__(self) -> CanopenSpindle:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- receive thread --------------------------------------------------------------------------

    def _on_tpdo1(self, pdo) -> None:
        """Decode TPDO1 into a SpindleState (python-canopen's receive thread; must not raise)."""
        try:
            sw, vel, cur = TPDO1.unpack_from(pdo.data)
        except struct.error:
            return
        self._statusword = sw
        fault = None
        if sw & 0x4F in (0x08, 0x0F):
            fault = self._fault_text()
        elif self._expect_enabled and sw & 0x6F != 0x27:
            fault = (f"{self.address}: the drive left operation enabled ({state_name(sw).lower()}, "
                     f"statusword 0x{sw:04X})")
        self._state = SpindleState(vel / self._scale, abs(cur) * self._amp, fault)
        self._last_rx = time.monotonic()

    def _on_emcy(self, err) -> None:
        if err.code:
            self._emcy = describe_error(err.code)

    def _fault_text(self, code: int | None = None) -> str:
        what = describe_error(code) if code else self._emcy
        return f"{self.address}: drive fault" + (f" {what}" if what else "")

    def _stale_message(self) -> str:
        age = time.monotonic() - self._last_rx
        since = "never" if not math.isfinite(age) else f"for {age:.2f} s"
        why = f"; the last send failed: {self._tx_error}" if self._tx_error else ""
        return f"{self.address}: no data from the drive {since} (link lost?){why}"

    def _send(self) -> bool:
        try:
            self._rpdo1.transmit()
            return True
        except (can.CanError, OSError, RuntimeError) as exc:
            # a full transmit queue or a bus gone: the loop sees it as a stale link in read()
            self._tx_error = str(exc)
            return False


def _setup(node, where: CanAddress, period: float, heartbeat: float, mode: str) -> float:
    """Probe the node, read the rated current, map the PDOs (SDO, pre-operational).

    Returns
    -------
    float
        The rated current (A).
    """
    try:
        dtype = node.sdo[0x1000].raw
    except SdoCommunicationError:
        raise DeviceError(f"{where}: no answer (SDO timeout): is the drive powered, on this bus, "
                          "at this node ID and bitrate?") from None
    except SdoAbortedError as exc:
        raise DeviceError(f"{where}: refuses to read its device type: {exc}") from None
    if dtype & 0xFFFF != CIA402_DEVICE_PROFILE:
        raise DeviceError(f"{where}: device type 0x{dtype:08X} is not a CiA 402 drive")
    node.nmt.state = "PRE-OPERATIONAL"  # PDO mapping may only change there
    try:
        rated_mA = node.sdo[0x6075].raw
        if not rated_mA:
            raise DeviceError(f"{where}: the motor rated current (0x6075) is 0: set the motor "
                              "data in the drive first")
        if heartbeat > 0:
            node.sdo[0x1017].raw = max(1, round(heartbeat * 1000))
        ms = max(1, round(period * 1000))
        _map(node.tpdo[1], ms, 0x6041, 0x606C, 0x6078)  # the loop's reading, every period
        _map(node.tpdo[2], 10 * ms, 0x6061, 0x6077)  # mode display, torque: slower
        _map(node.rpdo[1], 0, 0x6040, 0x60FF)  # controlword and target in one frame
        _map(node.rpdo[2], 0, 0x6060)
        for pdo in (node.tpdo[3], node.tpdo[4], node.rpdo[3], node.rpdo[4]):
            _map(pdo, 0)  # whatever the drive had there, it should not send nor receive
        node.setup_402_state_machine(read_pdos=False)
    except SdoCommunicationError:
        raise DeviceError(f"{where}: stopped answering during the set-up (SDO timeout)") from None
    except SdoAbortedError as exc:
        raise DeviceError(f"{where}: refused the PDO set-up: {exc}") from None
    return rated_mA / 1000.0


def _map(pdo, event_ms: int, *indices: int) -> None:
    """Map ``indices`` into ``pdo`` (asynchronous, type 255), or disable it if there are none."""
    pdo.clear()
    pdo.cob_id = pdo.predefined_cob_id
    pdo.trans_type = 255
    if event_ms and pdo.cob_id & 0x780 in (0x180, 0x280, 0x380, 0x480):  # a TPDO
        # many drives also send a type-255 TPDO on every change of a mapped value, and the
        # velocity and current change all the time: at most one frame per event period
        # (inhibit time in 100 µs), so the RPDOs and SDOs keep their share of the bus
        pdo.inhibit_time = 10 * event_ms
    # an RPDO's sub-index 5 is a receive deadline on some drives: leave it alone (None)
    pdo.event_timer = event_ms or None
    for i in indices:
        pdo.add_variable(i)
    pdo.enabled = bool(indices)
    pdo.save()
