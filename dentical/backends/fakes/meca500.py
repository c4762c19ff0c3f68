"""A fake Meca500 on loopback that the real ``mecademicpy`` client connects to (firmware 9).

It speaks the text protocol of docs/devices.md#meca500-text-protocol on one TCP port: the
``[3000]`` greeting, the connect-time queries mecademicpy makes on firmware 9 (serial, full
firmware version, real-time monitoring settings, monitoring interval, ``SetCtrlPortMonitoring``),
``SyncCmdQueue``/``[2097]``, ``[2007]`` status after every state change, activation, homing,
``SetTrf``/``SetWrf``, ``SetVelTimeout``, ``SetMonitoringInterval``, ``SetRealTimeMonitoring``,
``MoveJointsVel``, ``PauseMotion``/``ResumeMotion``/``ClearMotion``, ``ResetError``,
``DeactivateRobot`` and the ``GetRt*`` queries. Firmware 9 sends the real-time data on the
control port, so there is no monitoring port (10001) to fake: every monitoring interval the
fake sends 2200 and 2201 (target joints and pose, always), the optional codes enabled by
``SetRealTimeMonitoring`` (2210 joints, 2211 pose, 2212 joint velocities, 2202, 2228 WRF,
2229 TRF) and the 2230 cycle end, each with a µs timestamp first.

The arm is :class:`dentical.sim.arm.SimArm`: ``MoveJointsVel`` (deg/s) is integrated from the
moment it arrives, through the lag and acceleration cap, until the velocity timeout stops it;
the pose is dentical's FK of the joints under the TRF (and WRF) the fake holds. Only one control
client is accepted; a second gets ``[3001]`` and is closed.

Joint moves: ``MoveJoints`` (deg) is queued with ``SetCheckpoint`` (answered ``[3030][n]`` when
the queue reaches it, which is how mecademicpy's ``WaitIdle`` waits) and executed as a smooth
joint-space profile at ``SetJointVel`` percent of the joint speed limits, tracked through the
same simulated arm (so an injected error stops it mid-move); ``[2007]`` says end of block when
the queue is empty and the arm at rest. ``ClearMotion``, an error, a PStop2 and a deactivation
(``DeactivateRobot``, an E-stop) empty the queue; ``PauseMotion`` holds the move under way, and
``ResumeMotion`` continues it from where the arm stopped.

The monitoring port (``monitor_port``; 10001 on a robot): any number of clients, each greeted
with ``[3000]``, the status ``[2007]``, the WRF ``[2228]`` and TRF ``[2229]`` (event data: sent on
connection and when they change), then the same cyclic real-time data as the control port at
the monitoring interval. Commands sent there are ignored, as a robot's monitoring port does:
mecademicpy's ``Connect(..., monitor_mode=True)`` reads joints and poses this way while another
client (the MecaPortal) holds the control port.

Test hooks (safe from any thread): :meth:`FakeMeca500.inject_error` (a 3005 motion error),
:meth:`FakeMeca500.estop` and :meth:`FakeMeca500.pstop2` (the robot stopping itself without an
error: ``[3070][1]`` and deactivation, ``[3032][1]`` and a pause, as firmware 9 reports them),
:meth:`FakeMeca500.drop` (close the link without a word), :meth:`FakeMeca500.stall_rt` /
:meth:`FakeMeca500.resume_rt` (no real-time data on either port while the link stays up),
:attr:`FakeMeca500.move_times` (arrival time of every ``MoveJointsVel``, for the bench's cadence
figures), :attr:`FakeMeca500.deactivation_speeds_deg` (how fast the arm still moved when each
``DeactivateRobot`` arrived), :attr:`commands`.

Usage::

    with FakeMeca500() as fake:
        arm = Meca500Arm.connect(fake.address, robot)

or, to rehearse in another terminal, ``python -m dentical.backends.fakes.meca500 --port 10000``
and ``dentical robot check --robot 127.0.0.1``.
"""

from __future__ import annotations

import contextlib
import math
import selectors
import socket
import struct
import threading
import time
from collections.abc import Sequence

import numpy as np

from dentical.io.units import DEG, pose_mecademic_from_si
from dentical.kinematics.api import tool_transform_from_settrf
from dentical.kinematics.forward import T_base_tool
from dentical.kinematics.robot import SerialRobot, meca500_r3
from dentical.kinematics.rotations import pose_from_transform
from dentical.sim.arm import ArmParams, SimArm

__all__ = ["FakeMeca500"]

#: the monitoring interval a Meca500 starts with (s): 60 Hz
DEFAULT_INTERVAL = 1.0 / 60.0
#: Linux's socket option for receive stamps in ns (socket.SO_TIMESTAMPNS where Python has it)
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
#: real-time codes sent every cycle whatever SetRealTimeMonitoring says
ALWAYS = (2200, 2201)
#: optional real-time codes this fake can send
OPTIONAL = (2202, 2210, 2211, 2212, 2228, 2229)
#: codes the monitoring port forwards from the control port's replies: status, WRF, TRF
MONITOR_EVENTS = (2007, 2228, 2229)
#: a joint move ends when every joint is this close to its target (rad): 0.003°
MOVE_TOLERANCE = 5e-5
#: ... or this long (s) after its profile ended, wherever the arm is
MOVE_GRACE = 2.0


class FakeMeca500:
    """A Meca500 R3 on a loopback TCP port, run in a background thread.

    Parameters
    ----------
    robot : SerialRobot, optional
        Kinematics and limits of the simulated arm (default: the built-in Meca500 R3).
    host : str
        Address to listen on (default loopback).
    port : int
        0 picks a free port (see :attr:`port`).
    firmware : str
        ``major.minor.patch`` the greeting announces (9.x: real-time data on the control port).
    serial : str
        What ``GetRobotSerial`` answers.
    q0_deg : sequence of 6 float, optional
        Starting joints (deg); zeros if omitted.
    trf, wrf : sequence of 6 float
        Tool and world frames the robot holds at start (mm, deg, as ``SetTrf``/``SetWrf``).
    activated, homed : bool
        Start state (a robot another session left activated and homed).
    home_time : float
        How long ``Home`` takes (s) before ``[2002]`` and the homed status.
    arm : ArmParams, optional
        The simulated arm's lag, acceleration and velocity timeout.
    greet : bool
        False: accept connections but never answer (an unresponsive robot).
    monitor_port : int or None
        The monitoring port to listen on as well (0: a free one, see :attr:`monitor_port`);
        None: no monitoring port.
    """

    def __init__(self, robot: SerialRobot | None = None, *, host: str = "127.0.0.1", port: int = 0,
                 firmware: str = "9.3.0", serial: str = "M500-0042",
                 q0_deg: Sequence[float] | None = None,
                 trf: Sequence[float] = (0.0,) * 6, wrf: Sequence[float] = (0.0,) * 6,
                 activated: bool = False, homed: bool = False, home_time: float = 0.0,
                 arm: ArmParams | None = None, greet: bool = True,
                 monitor_port: int | None = 0) -> None:
        self.robot = robot if robot is not None else meca500_r3()
        self._host, self._port_req = host, port
        self.firmware = firmware
        self.serial = serial
        q0 = None if q0_deg is None else np.asarray(q0_deg, dtype=float) * DEG
        self._arm = SimArm(self.robot, arm or ArmParams(), q0=q0)
        self.trf = [float(v) for v in trf]
        self.wrf = [float(v) for v in wrf]
        self.activated, self.homed = bool(activated), bool(homed and activated)
        self.paused = False
        self._home_time = float(home_time)
        self._greet = greet
        self.interval = DEFAULT_INTERVAL
        self.enabled_rt: set[int] = set()
        #: perf_counter time of every MoveJointsVel received (s), oldest first
        self.move_times: list[float] = []
        #: when the kernel received each MoveJointsVel (s, CLOCK_REALTIME; NaN where the
        #: kernel gave no stamp), oldest first: the arrival a robot's network interface would
        #: see, free of this fake's own scheduling; commands read in one batch share the
        #: stamp of its last segment, which overstates their jitter, never understates it
        self.move_arrivals: list[float] = []
        self._arrival = math.nan  # the stamp of the batch being handled
        #: every command received, as ``name(args)`` without the silent prefix
        self.commands: list[str] = []
        #: the fastest joint's speed (deg/s) when each DeactivateRobot arrived: the motors
        #: go off then, so anything above zero is an arm stopped hard by its brakes
        self.deactivation_speeds_deg: list[float] = []
        self._lock = threading.Lock()  # guards the state the hooks touch
        self._pending_error: tuple[int, str] | None = None
        self._pending_stop: str | None = None  # "estop" or "pstop2", for the next cycle
        #: safety stops in force (E-stop 3070, PStop2 3032); nothing here releases them (on
        #: the rig, a person does)
        self.estopped = self.pstopped = False
        self._rt_stalled = False
        self._drop = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._listener: socket.socket | None = None
        self._client: socket.socket | None = None
        self._streaming = False
        self._homing_done_at: float | None = None
        self._t0 = time.perf_counter()
        self._t_arm = self._t0  # time up to which the arm is integrated
        self._pose_cache: tuple | None = None
        self._T_flange_tool = tool_transform_from_settrf(self.trf)
        self._T_wrf_base = np.linalg.inv(tool_transform_from_settrf(self.wrf))
        self._monitor_req = monitor_port
        self._mon_listener: socket.socket | None = None
        self._monitors: list[socket.socket] = []
        #: queued MoveJoints targets (rad) and checkpoints, in order: ("move", q) / ("checkpoint", n)
        self._queue: list[tuple[str, object]] = []
        self._move: _JointMove | None = None
        self.joint_vel_percent = 25.0  # SetJointVel: a Meca500's default

    # --- life cycle --------------------------------------------------------------------------

    def start(self) -> FakeMeca500:
        """Listen and serve in a daemon thread; returns self (already serving: nothing more)."""
        if self._thread is not None:
            return self
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((self._host, self._port_req))
        s.listen(4)
        s.setblocking(False)
        self._listener = s
        if self._monitor_req is not None:
            m = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            m.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            m.bind((self._host, self._monitor_req))
            m.listen(8)
            m.setblocking(False)
            self._mon_listener = m
        self._thread = threading.Thread(target=self._serve, name="fake-meca500", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop serving and close every socket."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def __enter__(self) -> FakeMeca500:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def port(self) -> int:
        """The TCP port it listens on."""
        return self._listener.getsockname()[1]

    @property
    def address(self) -> str:
        """``host:port``, as ``--robot`` takes it."""
        return f"{self._host}:{self.port}"

    @property
    def monitor_port(self) -> int | None:
        """The monitoring port it listens on (None without one)."""
        return None if self._mon_listener is None else self._mon_listener.getsockname()[1]

    @property
    def moving(self) -> bool:
        """True while a MoveJoints is under way or queued."""
        with self._lock:
            return self._move is not None or any(k == "move" for k, _ in self._queue)

    # --- test hooks --------------------------------------------------------------------------

    def inject_error(self, code: int = 3005, message: str = "Motion error.") -> None:
        """Put the robot in error at its next cycle, as a motion error (``[3005]``) does."""
        with self._lock:
            self._pending_error = (int(code), str(message))

    def estop(self) -> None:
        """Press the E-stop at the next cycle: ``[3070][1]``, then the robot deactivated.

        As on a firmware-9 Meca500 it is no error (``[2007]`` error flag 0): motor power is cut,
        the motion queue dropped, the arm braked; it stays deactivated and not homed, and
        ``ActivateRobot`` is answered ``[3070][1]`` again while the stop holds.
        """
        with self._lock:
            self._pending_stop = "estop"

    def pstop2(self) -> None:
        """Open the PStop2 input at the next cycle: ``[3032][1]``, then motion paused.

        No error either: the robot stays activated, brakes to a standstill, drops its motion
        queue and stays paused (``ResumeMotion`` does not resume it while the stop holds).
        """
        with self._lock:
            self._pending_stop = "pstop2"

    def drop(self) -> None:
        """Close the control connection abruptly at the next cycle (a pulled cable, a crash)."""
        with self._lock:
            self._drop = True

    def stall_rt(self) -> None:
        """Stop the real-time data on both ports; the connections stay up and answer commands."""
        with self._lock:
            self._rt_stalled = True

    def resume_rt(self) -> None:
        """Send real-time data again after :meth:`stall_rt`."""
        with self._lock:
            self._rt_stalled = False

    @property
    def joints_deg(self) -> np.ndarray:
        """The simulated joints now (deg), shape (6,)."""
        with self._lock:
            return self._arm.q / DEG

    @property
    def joint_speeds_deg(self) -> np.ndarray:
        """The simulated joint velocities now (deg/s), shape (6,)."""
        with self._lock:
            return self._arm.qdot / DEG

    @property
    def error(self) -> str | None:
        """The robot's error message, or None."""
        with self._lock:
            return self._arm.error

    # --- the server loop ---------------------------------------------------------------------

    def _serve(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._listener, selectors.EVENT_READ, "listen")
        if self._mon_listener is not None:
            sel.register(self._mon_listener, selectors.EVENT_READ, "monitor-listen")
        buf = b""
        next_tick = math.inf
        next_mon = math.inf
        try:
            while not self._stop.is_set():
                now = time.perf_counter()
                due = min(next_tick, next_mon)
                # a joint move is tracked every 2 ms, as MoveJointsVel streaming would be
                cap = 0.002 if self._move is not None or self._queue else 0.02
                timeout = cap if due == math.inf else max(0.0, min(cap, due - now))
                for key, _ in sel.select(timeout):
                    if key.data == "monitor-listen":
                        self._accept_monitor(sel)
                        if next_mon == math.inf:
                            next_mon = time.perf_counter() + self.interval
                        continue
                    if key.data == "monitor":
                        self._monitor_readable(sel, key.fileobj)
                        continue
                    if key.data == "listen":
                        try:
                            conn, _ = self._listener.accept()
                        except BlockingIOError:
                            continue  # the caller gave up (reset) before we accepted
                        if self._client is not None:
                            self._refuse(conn)
                            continue
                        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                        with contextlib.suppress(OSError):
                            conn.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
                        self._client, buf = conn, b""
                        sel.register(conn, selectors.EVENT_READ, "client")
                        self._streaming = False
                        if self._greet:
                            self._send((3000, f"Connected to Meca500 R3 v{self.firmware}"))
                        next_tick = math.inf
                    else:
                        try:
                            data, self._arrival = _recv_stamped(self._client)
                        except OSError:
                            data = b""
                        if not data:
                            self._hang_up(sel)
                            next_tick = math.inf
                            continue
                        buf += data
                        *cmds, buf = buf.split(b"\0")
                        for raw in cmds:
                            self._handle(raw.decode("ascii", "replace").strip())
                        if self._streaming and next_tick == math.inf:
                            next_tick = time.perf_counter() + self.interval
                now = time.perf_counter()
                with self._lock:
                    self._advance(now)
                    drop, self._drop = self._drop, False
                    err, self._pending_error = self._pending_error, None
                    safety, self._pending_stop = self._pending_stop, None
                    stalled = self._rt_stalled
                if err is not None:
                    self._error(*err)  # with or without a client: the robot is in error
                if safety is not None:
                    self._safety_stop(safety)
                self._motion(now)
                if self._monitors and now >= next_mon:
                    if not stalled:
                        self._broadcast(*self._cycle_messages(now))
                    next_mon = next_mon + self.interval if now - next_mon < self.interval \
                        else now + self.interval
                elif not self._monitors:
                    next_mon = math.inf
                if self._client is None:
                    continue
                if drop:
                    self._hang_up(sel, abrupt=True)
                    next_tick = math.inf
                    continue
                if self._homing_done_at is not None and now >= self._homing_done_at:
                    self._homing_done_at = None
                    self.homed = True
                    self._send((2002, "Homing done."), self._status())
                if self._streaming and now >= next_tick:
                    if not stalled:
                        self._cycle(now)
                    # keep the cadence; after a stall, start again from now
                    next_tick = next_tick + self.interval if now - next_tick < self.interval \
                        else now + self.interval
        finally:
            if self._client is not None:
                self._hang_up(sel)
            for m in list(self._monitors):
                self._drop_monitor(sel, m)
            if self._mon_listener is not None:
                self._mon_listener.close()
            sel.close()
            self._listener.close()

    # --- the monitoring port -----------------------------------------------------------------

    def _accept_monitor(self, sel) -> None:
        try:
            conn, _ = self._mon_listener.accept()
        except BlockingIOError:
            return
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sel.register(conn, selectors.EVENT_READ, "monitor")
        self._monitors.append(conn)
        ts = self._ts()
        with self._lock:
            msgs = [(3000, f"Connected to Meca500 R3 v{self.firmware}"), self._status(),
                    self._rt(2228, ts), self._rt(2229, ts)]
        self._send_to(conn, msgs)

    def _monitor_readable(self, sel, conn) -> None:
        try:
            data = conn.recv(65536)
        except OSError:
            data = b""
        if not data:
            self._drop_monitor(sel, conn)
        # anything a monitoring client sends is ignored, as the robot's monitoring port does

    def _drop_monitor(self, sel, conn) -> None:
        if conn in self._monitors:
            self._monitors.remove(conn)
        try:
            sel.unregister(conn)
        except (KeyError, ValueError):
            pass
        conn.close()

    def _send_to(self, conn, messages) -> bool:
        data = "".join(f"[{code}][{text}]\0" for code, text in messages).encode("ascii")
        try:
            conn.sendall(data)
            return True
        except OSError:
            return False

    def _broadcast(self, *messages: tuple[int, str]) -> None:
        """Send to every monitoring client (a dead one is dropped when it reads as closed)."""
        for m in list(self._monitors):
            self._send_to(m, messages)

    def _refuse(self, conn: socket.socket) -> None:
        """A second control client: [3001], then close (docs/devices.md#connection-and-framing)."""
        try:
            conn.sendall(b"[3001][Another user is already connected, closing connection.]\0")
        except OSError:
            pass
        conn.close()

    def _hang_up(self, sel, abrupt: bool = False) -> None:
        c, self._client = self._client, None
        self._streaming = False
        try:
            sel.unregister(c)
        except (KeyError, ValueError):
            pass
        if abrupt:
            # RST instead of FIN: the client sees the link die, as with a crashed controller
            c.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\1\0\0\0\0\0\0\0")
        c.close()

    def _send(self, *messages: tuple[int, str]) -> None:
        if self._monitors:
            # the monitoring port carries the robot's events too: status, errors, frames
            events = [m for m in messages if m[0] in MONITOR_EVENTS or 3000 < m[0] < 4000]
            if events:
                self._broadcast(*events)
        if self._client is None:
            return
        data = "".join(f"[{code}][{text}]\0" for code, text in messages).encode("ascii")
        try:
            self._client.sendall(data)
        except OSError:
            pass  # the reader sees the closed socket next

    # --- the simulated robot -----------------------------------------------------------------

    def _advance(self, now: float) -> None:
        """Integrate the arm up to ``now`` (s, perf_counter); called with the lock held."""
        dt = now - self._t_arm
        if dt > 0.0:
            self._arm.step(dt, self._t_arm - self._t0)
            self._t_arm = now

    def _ts(self, now: float | None = None) -> int:
        """The robot's timestamp (µs since it started)."""
        return int(((time.perf_counter() if now is None else now) - self._t0) * 1e6)

    def _status(self) -> tuple[int, str]:
        err = self._arm.error is not None
        # end of block: the motion queue is done; end of movement: and the arm at rest
        eob = self._move is None and not self._queue
        moving = any(abs(v) > 1e-9 for v in self._arm.qdot)
        flags = (self.activated, self.homed, 0, err, self.paused or err, eob, eob and not moving)
        return 2007, ",".join(str(int(f)) for f in flags)

    def _pose(self) -> list[float]:
        """Target pose of the TRF in the WRF (mm, deg), as GetPose reports it."""
        q = tuple(self._arm.q.tolist())
        key = (q, tuple(self.trf), tuple(self.wrf))
        if self._pose_cache is None or self._pose_cache[0] != key:
            T = self._T_wrf_base @ T_base_tool(self.robot, np.asarray(q), self._T_flange_tool)
            self._pose_cache = (key, pose_mecademic_from_si(pose_from_transform(T)).tolist())
        return self._pose_cache[1]

    def _rt(self, code: int, ts: int) -> tuple[int, str]:
        """One real-time message: the timestamp (µs), then the values."""
        if code in (2200, 2210):
            vals = (self._arm.q / DEG).tolist()
        elif code in (2201, 2211):
            vals = self._pose()
        elif code in (2202, 2212):
            vals = (self._arm.qdot / DEG).tolist()
        elif code == 2229:
            vals = self.trf
        elif code == 2228:
            vals = self.wrf
        else:  # pragma: no cover - only codes of ALWAYS and OPTIONAL come here
            raise ValueError(code)
        return code, ",".join([str(ts)] + [f"{v:.6f}" for v in vals])

    def _cycle_messages(self, now: float) -> list[tuple[int, str]]:
        """One monitoring cycle's messages: the real-time data, then the cycle end (2230)."""
        ts = self._ts(now)
        with self._lock:
            msgs = [self._rt(c, ts) for c in ALWAYS]
            msgs += [self._rt(c, ts) for c in OPTIONAL if c in self.enabled_rt]
        msgs.append((2230, str(ts)))
        return msgs

    def _cycle(self, now: float) -> None:
        """One monitoring cycle on the control port."""
        msgs = self._cycle_messages(now)
        if self._client is None:
            return
        data = "".join(f"[{code}][{text}]\0" for code, text in msgs).encode("ascii")
        try:
            self._client.sendall(data)
        except OSError:
            pass

    # --- joint moves -------------------------------------------------------------------------

    def _motion(self, now: float) -> None:
        """Run the motion queue: start the next move, track the current one, pass checkpoints."""
        reached: list[tuple[int, str]] = []
        finished = False
        with self._lock:
            if self._arm.error is not None or not self.activated:
                # an error or a deactivation aborts the motion; mecademicpy drops its
                # checkpoints on the status
                self._queue.clear()
                self._move = None
                return
            if self._move is not None and self.paused:
                # held: the arm was braked by the pause; on ResumeMotion the move starts again
                # from wherever the arm stopped, so it goes back to the head of the queue
                self._queue.insert(0, ("move", self._move.q1))
                self._move = None
            if self._move is not None:
                qdot, done = self._move.command(now, self._arm.q, self._arm.params.tau)
                if done:
                    self._move, finished = None, True
                    self._arm.command([0.0] * self.robot.n, now - self._t0)
                else:
                    self._arm.command(qdot, now - self._t0)
            while self._move is None and self._queue and not self.paused:
                kind, val = self._queue.pop(0)
                if kind == "checkpoint":
                    reached.append((3030, str(val)))
                else:
                    self._move = _JointMove(self._arm.q, np.asarray(val, dtype=float), now,
                                            self.robot, self.joint_vel_percent / 100.0,
                                            self._arm.params.accel_max)
                    reached.append(self._status())
            if (reached or finished) and self._move is None and not self._queue:
                reached.append(self._status())
        if reached:
            self._send(*reached)

    def _error(self, code: int, message: str) -> None:
        with self._lock:
            self._arm.inject_error(f"{message} [{code}]")
            self.paused = True
        self._send((code, message), self._status())

    def _safety_stop(self, which: str) -> None:
        """An E-stop or a PStop2: the stop's own message first, then the status it leaves."""
        with self._lock:
            if which == "estop":
                self.estopped = True
                self._deactivate()
                msg = (3070, "1")
            else:
                self.pstopped = self.paused = True
                self._queue.clear()
                self._move = None
                self._arm.command([0.0] * self.robot.n, self._t_arm - self._t0)
                msg = (3032, "1")
            self._send(msg, self._status())

    def _deactivate(self) -> None:
        """Motors off: the queue dropped, the arm braked, homing lost (the lock held)."""
        self.activated = self.homed = False
        self._homing_done_at = None
        self._queue.clear()
        self._move = None
        self._arm.command([0.0] * self.robot.n, self._t_arm - self._t0)

    # --- commands ----------------------------------------------------------------------------

    def _handle(self, raw: str) -> None:
        """Answer one command as a firmware-9 Meca500 does."""
        if not raw:
            return  # the empty command mecademicpy sends first ("not a WebSocket")
        raw = raw.lstrip("-")  # the "silent" prefix of firmware ≥ 9.2: no robot log
        name, _, rest = raw.partition("(")
        name = name.strip().lower()
        args = [a.strip() for a in rest.rstrip(")").split(",")] if rest.strip(") ") else []
        self.commands.append(raw)
        handler = getattr(self, f"_cmd_{name}", None)
        if handler is None:
            self._send((1001, f"Unknown command: {name}"))
            return
        try:
            handler(args)
        except (ValueError, IndexError):
            self._send((1003, f"Argument error in {raw}"))

    def _cmd_getrobotserial(self, args):
        self._send((2083, self.serial))

    def _cmd_getfwversionfull(self, args):
        self._send((2082, f"{self.firmware}.0-dentical-fake"))

    def _cmd_getrealtimemonitoring(self, args):
        self._send((2117, ",".join(str(c) for c in sorted(self.enabled_rt))))

    def _cmd_getmonitoringinterval(self, args):
        self._send((2116, f"{self.interval:.6f}"))

    def _cmd_setrtc(self, args):
        pass

    def _cmd_connectionwatchdog(self, args):
        pass

    def _cmd_setctrlportmonitoring(self, args):
        self._streaming = bool(int(float(args[0])))
        self._send((2096, "Monitoring on control port enabled/disabled"), self._status())

    def _cmd_synccmdqueue(self, args):
        self._send((2097, args[0]))

    def _cmd_getstatusrobot(self, args):
        with self._lock:
            self._send(self._status())

    def _cmd_activaterobot(self, args):
        with self._lock:
            if self.estopped:
                # no motor power while the E-stop holds: the robot stays deactivated
                self._send((3070, "1"), self._status())
                return
            self.activated = True
            self._send((2000, "Motors activated."), self._status())

    def _cmd_deactivaterobot(self, args):
        with self._lock:
            self._advance(time.perf_counter())
            self.deactivation_speeds_deg.append(float(np.max(np.abs(self._arm.qdot))) / DEG)
            self._deactivate()
            self._send((2004, "Motors deactivated."), self._status())

    def _cmd_home(self, args):
        if not self.activated:
            self._send((1005, "Motors are not activated."))
        elif self.homed:
            self._send((2003, "Homing already done."))
        else:
            self._homing_done_at = time.perf_counter() + self._home_time

    def _cmd_resumemotion(self, args):
        with self._lock:
            self.paused = self._arm.error is not None or self.pstopped
            self._send((2043, "Motion resumed."), self._status())

    def _cmd_pausemotion(self, args):
        with self._lock:
            self.paused = True
            self._arm.command([0.0] * self.robot.n, self._t_arm - self._t0)
            self._send((2042, "Motion paused."), self._status())

    def _cmd_clearmotion(self, args):
        with self._lock:
            # the queue is emptied and the arm brakes; the robot stays paused until ResumeMotion
            self._queue.clear()
            self._move = None
            self._arm.command([0.0] * self.robot.n, self._t_arm - self._t0)
            self.paused = True
            self._send((2044, "The motion was cleared."), self._status())

    def _cmd_reseterror(self, args):
        with self._lock:
            if self._arm.error is None:
                self._send((2006, "There was no error to reset."))
                return
            self._arm.reset_error()
            self._send((2005, "The error was reset."), self._status())

    def _six(self, args) -> list[float]:
        vals = [float(a) for a in args]
        if len(vals) != 6 or not all(math.isfinite(v) for v in vals):
            raise ValueError(args)
        return vals

    def _cmd_settrf(self, args):
        trf = self._six(args)
        with self._lock:
            self.trf = trf
            self._T_flange_tool = tool_transform_from_settrf(trf)
            ev = self._rt(2229, self._ts())
        self._broadcast(ev)

    def _cmd_setwrf(self, args):
        wrf = self._six(args)
        with self._lock:
            self.wrf = wrf
            self._T_wrf_base = np.linalg.inv(tool_transform_from_settrf(wrf))
            ev = self._rt(2228, self._ts())
        self._broadcast(ev)

    def _cmd_setveltimeout(self, args):
        t = float(args[0])
        if not 0.001 <= t <= 1.0:
            raise ValueError(t)
        with self._lock:
            self._arm.set_vel_timeout(t)

    def _cmd_setmonitoringinterval(self, args):
        t = float(args[0])
        if not 0.001 <= t <= 1.0:
            raise ValueError(t)
        self.interval = t

    def _cmd_setrealtimemonitoring(self, args):
        if [a.lower() for a in args] == ["all"]:
            self.enabled_rt = set(OPTIONAL)
        else:
            self.enabled_rt = {int(a) for a in args if a} & set(OPTIONAL)
        self._cmd_getrealtimemonitoring(args)

    def _cmd_movejointsvel(self, args):
        t = time.perf_counter()
        self.move_times.append(t)
        self.move_arrivals.append(self._arrival)
        qdot = self._six(args)
        with self._lock:
            if not self.activated:
                self._send((1005, "Motors are not activated."))
            elif not self.homed:
                self._send((1006, "Homing has not been performed."))
            elif self._arm.error is not None:
                self._send((1011, "The robot is in error."))
            elif not self.paused:
                self._advance(t)  # the command acts from its arrival on
                self._arm.command([v * DEG for v in qdot], t - self._t0)

    def _cmd_movejoints(self, args):
        q = self._six(args)
        with self._lock:
            if not self.activated:
                self._send((1005, "Motors are not activated."))
                return
            if not self.homed:
                self._send((1006, "Homing has not been performed."))
                return
            if self._arm.error is not None:
                self._send((1011, "The robot is in error."))
                return
            qr = np.asarray(q) * DEG
            lo, hi = np.asarray(self.robot.lower), np.asarray(self.robot.upper)
            if np.any(qr < lo - 1e-9) or np.any(qr > hi + 1e-9):
                raise ValueError(q)  # an argument error [1003], as the robot refuses it
            self._queue.append(("move", qr))

    def _cmd_setcheckpoint(self, args):
        n = int(float(args[0]))
        with self._lock:
            self._queue.append(("checkpoint", n))

    def _cmd_setjointvel(self, args):
        p = float(args[0])
        if not 0.001 <= p <= 100.0:
            raise ValueError(p)
        self.joint_vel_percent = p

    def _get_rt(self, code: int) -> None:
        with self._lock:
            self._send(self._rt(code, self._ts()))

    def _cmd_getrtjointpos(self, args):
        self._get_rt(2210)

    def _cmd_getrttargetjointpos(self, args):
        self._get_rt(2200)

    def _cmd_getrtcartpos(self, args):
        self._get_rt(2211)

    def _cmd_getrttargetcartpos(self, args):
        self._get_rt(2201)

    def _cmd_getrtjointvel(self, args):
        self._get_rt(2212)

    def _cmd_getrttrf(self, args):
        self._get_rt(2229)

    def _cmd_getrtwrf(self, args):
        self._get_rt(2228)

    def _cmd_getjoints(self, args):
        with self._lock:
            self._send((2026, ",".join(f"{v:.6f}" for v in (self._arm.q / DEG).tolist())))

    def _cmd_getpose(self, args):
        with self._lock:
            self._send((2027, ",".join(f"{v:.6f}" for v in self._pose())))


class _JointMove:
    """One MoveJoints: a cosine joint-space profile, all joints arriving together.

    The duration keeps every joint under ``fraction`` of its speed limit and its acceleration
    cap; :meth:`command` gives the velocity that makes the lagging simulated arm
    follow it (feed-forward, the lag's compensation, and a proportional correction). The
    profile uses 80 % of the acceleration cap, leaving the correction room to act.
    """

    def __init__(self, q0: np.ndarray, q1: np.ndarray, t0: float, robot: SerialRobot,
                 fraction: float, accel_max) -> None:
        self.q0, self.dq, self.t0 = np.asarray(q0, float), np.asarray(q1, float) - q0, t0
        self.q1 = np.asarray(q1, float)
        vmax = np.where(np.isfinite(robot.vmax), robot.vmax, 1.0) * max(fraction, 1e-5)
        amax = np.broadcast_to(np.asarray(accel_max, float), self.dq.shape) * 0.8
        d = np.abs(self.dq)
        # cosine profile: peak speed π·d/(2T), peak acceleration π²·d/(2T²)
        self.T = float(max(np.max(math.pi * d / (2.0 * vmax)),
                           np.max(math.pi * np.sqrt(d / (2.0 * amax))), 1e-3))

    def command(self, now: float, q: np.ndarray, tau: float) -> tuple[list[float], bool]:
        """Velocity (rad/s) at ``now``, and whether the move is over."""
        s = min(max((now - self.t0) / self.T, 0.0), 1.0)
        w = math.pi / self.T
        q_ref = self.q0 + self.dq * (0.5 - 0.5 * math.cos(math.pi * s))
        v_ff = self.dq * 0.5 * w * math.sin(math.pi * s) if s < 1.0 else 0.0 * self.dq
        a_ff = self.dq * 0.5 * w * w * math.cos(math.pi * s) if s < 1.0 else 0.0 * self.dq
        err = q_ref - q
        if s >= 1.0 and (np.max(np.abs(self.q1 - q)) < MOVE_TOLERANCE
                         or now - self.t0 > self.T + MOVE_GRACE):
            return [0.0] * len(q), True
        gain = 1.0 / (4.0 * tau) if tau > 0 else 50.0
        return (v_ff + tau * a_ff + gain * err).tolist(), False


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m dentical.backends.fakes.meca500 [--host H] [--port P] [--monitor-port M]``."""
    import argparse

    ap = argparse.ArgumentParser(description="A fake Meca500 R3 (firmware 9) for rehearsals.")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=10000)
    ap.add_argument("--monitor-port", type=int, default=10001)
    ap.add_argument("--trf", default="0,0,0,0,0,0", help="TRF it starts with (mm, deg)")
    ns = ap.parse_args(argv)
    trf = [float(v) for v in ns.trf.split(",")]
    with FakeMeca500(host=ns.host, port=ns.port, trf=trf, monitor_port=ns.monitor_port) as fake:
        print(f"fake Meca500 listening on {fake.address}, monitoring port {fake.monitor_port} "
              "(Ctrl-C stops it)", flush=True)
        from dentical.backends.fakes import wait_for_ctrl_c

        wait_for_ctrl_c()


if __name__ == "__main__":  # pragma: no cover
    main()


def _recv_stamped(sock: socket.socket) -> tuple[bytes, float]:
    """Read what is there, with the kernel's receive stamp (s, CLOCK_REALTIME; NaN if none)."""
    data, anc, _, _ = sock.recvmsg(65536, socket.CMSG_SPACE(16))
    for level, kind, raw in anc:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(raw) >= 16:
            sec, ns = struct.unpack("qq", raw[:16])
            return data, sec + ns * 1e-9
    return data, math.nan
