"""The Meca500 arm through ``mecademicpy``: an :class:`~dentical.backends.base.ArmBackend`.

:meth:`Meca500Arm.connect` opens the control connection (``HOST[:PORT]``, port 10000 by
default), activates and homes the robot, sets the tool frame (``SetTrf``, the profile's
``[axis].settrf`` in mm and deg), the velocity timeout (``SetVelTimeout``: the robot's own
watchdog, docs/devices.md#velocity-commands-and-the-watchdog) and real-time joint feedback
(``SetMonitoringInterval``, 1 ms by default, and ``SetRealTimeMonitoring`` of the actual joint
positions 2210 and velocities 2212), then waits for the first fresh sample.

How a 500 Hz loop uses it (docs/hardware-meca500.md#in-the-control-loop):

* :meth:`~Meca500Arm.read` never blocks and never talks to the robot: it returns the latest
  real-time sample that mecademicpy's receiving thread has parsed (rad, rad/s, ``t`` the
  robot's own timestamp in s). It is also the connection watchdog: a closed link, real-time
  data older than ``link_timeout``, the robot's error status, and, once the arm is ready, a
  robot that stopped itself without an error (a safety stop such as an E-stop or a PStop2,
  deactivated, no longer homed, motion paused) come back as :attr:`ArmState.error`, a message
  naming the robot, so the supervisor stops. It reads only what mecademicpy's threads have
  already parsed: no query goes to the robot.
* :meth:`~Meca500Arm.command_velocity` sends one ``MoveJointsVel`` (deg/s, clamped to the
  joint speed limits) and returns; it never raises: a failure shows in the next ``read()``.
  Send one every tick, well inside the velocity timeout. Once the arm is ready it writes the
  command to the control socket itself, from the caller's thread, rather than queueing it for
  mecademicpy's sending thread: the hand-over cost that thread's wait for the interpreter's
  lock, up to a millisecond. Nothing else is sent meanwhile, so nothing is overtaken; the
  first command that must go through mecademicpy (``ClearMotion``) ends the direct path.
* :meth:`~Meca500Arm.stop` commands zero velocity; with the robot in error or stopped (any
  ``read().error`` but a lost link) it sends ``ClearMotion`` instead (once per error), which
  empties the motion queue.
* :meth:`~Meca500Arm.close` (also on leaving a ``with`` block, by an exception or Ctrl-C)
  sends ``ClearMotion`` to a robot it activated (a ``MoveJoints`` may still be running), waits
  up to a second for the arm to come to rest, deactivates it and disconnects.

For recording (``dentical record``, docs/hardware-record.md), outside any control loop:

* :meth:`~Meca500Arm.snapshot` returns a :class:`RobotReading` of one monitoring cycle: the
  joints, the robot's pose (``GetPose``: the TRF in the WRF) and the TRF and WRF it holds.
* :meth:`~Meca500Arm.move_joints` sends one ``MoveJoints`` and blocks until the robot reports
  the motion done (mecademicpy's ``WaitIdle``: a checkpoint, then end of block); a robot error
  or a lost link raises :class:`~dentical.errors.DeviceError`. A move that does not end in
  time, or a Ctrl-C while it runs, is stopped with ``ClearMotion`` before the exception leaves.
* :meth:`Meca500Arm.monitor` connects to the **monitoring port** (10001) instead, which reads
  the robot without taking control, so a person can jog it from the MecaPortal meanwhile; it
  returns a :class:`Meca500Monitor` with ``read()``, ``snapshot()`` and ``close()``.

mecademicpy runs three threads of its own (socket receive, socket send, message handling);
all of this class's calls are made from the loop's thread. Of the client's internals it uses
one private attribute, the command socket (for ``TCP_NODELAY`` and the direct path above); the
tests against the real client cover both, and without the attribute both are skipped.
``mecademicpy`` (the ``devices`` extra) is imported on the first connection, not with this
module: without it, connecting fails in one line naming the extra.
"""

from __future__ import annotations

import logging
import math
import socket
import time
from dataclasses import dataclass

import numpy as np

from dentical.backends import needs_extra
from dentical.backends.address import split_address
from dentical.backends.base import ArmState
from dentical.errors import DenticalError, DeviceError, InputError
from dentical.io.units import DEG, MM
from dentical.kinematics.api import tool_transform_from_settrf
from dentical.kinematics.forward import T_base_tool
from dentical.kinematics.robot import MECA500_VMAX_DEG_S, SerialRobot, meca500_r3

__all__ = [
    "DEFAULT_MONITOR_PORT",
    "DEFAULT_PORT",
    "EXTRA_HINT",
    "Meca500Arm",
    "Meca500Info",
    "Meca500Monitor",
    "RobotReading",
    "check",
    "fk_error",
    "parse_address",
]

#: the Meca500's control port (docs/devices.md#connection-and-framing)
DEFAULT_PORT = 10000
#: the Meca500's monitoring port (docs/devices.md#connection-and-framing)
DEFAULT_MONITOR_PORT = 10001
#: what to install when mecademicpy is missing
EXTRA_HINT = needs_extra("the Meca500 backend", "mecademicpy")
#: how long a TCP connection may take, refusals retried (s)
CONNECT_TIMEOUT = 0.5
#: real-time data older than this (s) means the link is lost: 100 monitoring intervals at
#: 1 ms, far above the client threads' scheduling hiccups, far below a human's reaction
LINK_TIMEOUT = 0.1
#: real-time codes of the actual joint positions and velocities
#: (docs/devices.md#real-time-data-and-monitoring)
RT_JOINT_POS, RT_JOINT_VEL = 2210, 2212
#: the robot's error codes whose text is kept for the error message (motion, drive, torque
#: limit, collision, work zone, internal error): a short list, as mecademicpy compares every
#: incoming message with it
ERROR_CODES = (3005, 3006, 3027, 3029, 3041, 3049)
#: the safety stops of mecademicpy's ``RobotSafetyStatus.stop_mask`` (MxSafeStopCategory bits),
#: each with its name and the status code that reports it; none is an error to mecademicpy
SAFETY_STOPS = ((0x01, "E-stop", 3070), (0x02, "PStop1", 3069), (0x04, "PStop2", 3032),
                (0x10, "operation mode", 3080), (0x20, "enabling device released", 3081),
                (0x40, "voltage fluctuation", 3082), (0x80, "reboot", 3083),
                (0x100, "redundancy fault", 3084), (0x200, "standstill fault", 3085),
                (0x400, "connection dropped", 3086), (0x800, "minor error", 3087))
#: how long close() waits for the arm to come to rest after its ClearMotion (s)
REST_TIMEOUT = 1.0
#: the arm is at rest when its target joints move slower than this (deg/s), judged over at
#: least REST_SPAN s (the robot reports joints to about 0.001°)
REST_SPEED, REST_SPAN = 0.1, 0.02
#: a monitoring connection whose cycles stop advancing for this long (s) is stalled: 60
#: cycles at the robot's default interval (1/60 s)
MONITOR_LINK_TIMEOUT = 1.0


def _mecademicpy():
    """``mecademicpy.robot``, or a one-line refusal naming the extra (exit 2)."""
    try:
        import mecademicpy.robot as mdr
    except ImportError:
        raise DenticalError(EXTRA_HINT) from None
    # its log goes to the application's handlers if there are any, never straight to stderr
    # (Python's last-resort handler would print its warnings beside our one-line errors)
    lg = logging.getLogger("mecademicpy")
    if not any(isinstance(h, logging.NullHandler) for h in lg.handlers):
        lg.addHandler(logging.NullHandler())
    return mdr


def parse_address(text: str) -> tuple[str, int]:
    """``HOST[:PORT]`` → (IPv4 address, port); the port defaults to 10000.

    Raises
    ------
    InputError
        A malformed address or port, or a host name that does not resolve.
    """
    host, port = split_address(str(text), DEFAULT_PORT, "--robot")
    try:
        # mecademicpy wants an IP address; resolve a host name here
        ip = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_STREAM)[0][4][0]
    except OSError:
        raise InputError(f"--robot {text!r}: host {host!r} does not resolve") from None
    return ip, port


@dataclass(frozen=True)
class Meca500Info:
    """What ``dentical robot check`` reports of a Meca500.

    Attributes
    ----------
    address : str
        ``host:port`` connected to.
    model, firmware, serial : str
        As the robot names itself (``Meca500 R3``, ``9.3.0.1234``, ``M500-0042``).
    activated, homed : bool
    error : str or None
        The robot's error, if it is in error.
    joints_deg : ndarray, shape (6,)
        Joint angles (deg), as ``GetJoints`` reports them.
    pose_mm_deg : ndarray, shape (6,)
        The TRF in the WRF as ``GetPose`` reports it: x, y, z (mm), α, β, γ (deg, mobile XYZ).
    trf_mm_deg, wrf_mm_deg : ndarray, shape (6,)
        The tool and world frames the robot holds (mm, deg).
    """

    address: str
    model: str
    firmware: str
    serial: str
    activated: bool
    homed: bool
    error: str | None
    joints_deg: np.ndarray
    pose_mm_deg: np.ndarray
    trf_mm_deg: np.ndarray
    wrf_mm_deg: np.ndarray


@dataclass(frozen=True)
class RobotReading:
    """One monitoring cycle of the robot, in the robot's own units (mm, deg).

    Attributes
    ----------
    t : float
        The robot's timestamp of the cycle (s).
    joints_deg : ndarray, shape (6,)
        The joint set (deg): the target joints of the cycle, where the robot holds the arm
        (at rest the encoders agree with it to the servo error, far below 0.001°).
    pose_mm_deg : ndarray, shape (6,)
        The robot's pose of the same cycle, as ``GetPose`` reports it: the TRF in the WRF,
        x, y, z (mm), α, β, γ (deg, mobile XYZ).
    trf_mm_deg, wrf_mm_deg : ndarray, shape (6,)
        The tool and world frames the robot held (mm, deg, as ``SetTrf``/``SetWrf``).
    """

    t: float
    joints_deg: np.ndarray
    pose_mm_deg: np.ndarray
    trf_mm_deg: np.ndarray
    wrf_mm_deg: np.ndarray


def _reading(client, where: str, timeout: float, query_frames: bool) -> RobotReading:
    """The latest complete cycle of ``client`` (mecademicpy's stable real-time copy).

    ``query_frames`` asks for the TRF and WRF when the cycle does not carry them (the
    control port sends them only on request); the monitoring port sends them as events.
    """
    try:
        if not client.IsConnected():
            raise DeviceError(f"robot connection {where} lost (the link closed)")
        rt = client.GetRobotRtData(synchronous_update=False)
        trf, wrf = rt.rt_trf, rt.rt_wrf
        if query_frames and (trf.timestamp == 0 or wrf.timestamp == 0):
            trf = client.GetRtTrf(include_timestamp=True, synchronous_update=True, timeout=timeout)
            wrf = client.GetRtWrf(include_timestamp=True, synchronous_update=True, timeout=timeout)
    except DeviceError:
        raise
    except Exception as exc:  # noqa: BLE001 - mecademicpy's timeouts and a closed link
        raise DeviceError(f"robot {where} stopped answering ({type(exc).__name__}: {exc})") from None
    jt, pose = rt.rt_target_joint_pos, rt.rt_target_cart_pos
    if jt.timestamp == 0 or pose.timestamp == 0:
        raise DeviceError(f"robot {where}: no real-time joints and pose received yet")
    if trf.timestamp == 0 or wrf.timestamp == 0:
        raise DeviceError(f"robot {where}: the robot sent no TRF and WRF (real-time codes 2229, "
                          "2228)")
    return RobotReading(jt.timestamp * 1e-6, np.array(jt.data[:6], dtype=float),
                        np.array(pose.data[:6], dtype=float), np.array(trf.data[:6], dtype=float),
                        np.array(wrf.data[:6], dtype=float))


def fk_error(robot: SerialRobot, info: Meca500Info, trf_mm_deg=None) -> tuple[float, float]:
    """How far dentical's FK of the robot's joints is from the pose the robot reports.

    Parameters
    ----------
    robot : SerialRobot
        dentical's model of the arm.
    info : Meca500Info
        The robot's joints, pose, TRF and WRF.
    trf_mm_deg : sequence of 6 float, optional
        The tool frame for dentical's FK (mm, deg); the robot's own TRF if omitted. Giving the
        profile's ``settrf`` shows a robot whose TRF was not set from it.

    Returns
    -------
    (float, float)
        Position difference (mm) and rotation angle between the two orientations (deg).
    """
    trf = info.trf_mm_deg if trf_mm_deg is None else trf_mm_deg
    T_fk = T_base_tool(robot, np.asarray(info.joints_deg, dtype=float) * DEG,
                       tool_transform_from_settrf(trf))
    # GetPose is in the WRF: bring dentical's base-frame pose into it
    T_fk = np.linalg.inv(tool_transform_from_settrf(info.wrf_mm_deg)) @ T_fk
    T_robot = tool_transform_from_settrf(info.pose_mm_deg)
    d_mm = float(np.linalg.norm(T_fk[:3, 3] - T_robot[:3, 3])) / MM
    c = (float(np.trace(T_fk[:3, :3].T @ T_robot[:3, :3])) - 1.0) / 2.0
    return d_mm, math.degrees(math.acos(max(-1.0, min(1.0, c))))


def check(address: str, robot: SerialRobot | None = None, trf_mm_deg=None,
          timeout: float = 2.0) -> tuple[Meca500Info, float, float]:
    """Connect without activating, read the robot's state, compare its pose with dentical's FK.

    Parameters
    ----------
    address : str
        ``HOST[:PORT]``.
    robot : SerialRobot, optional
        dentical's model (default: the built-in Meca500 R3).
    trf_mm_deg : sequence of 6 float, optional
        Tool frame for dentical's FK (mm, deg); the robot's own TRF if omitted.
    timeout : float
        Connecting and each query (s): a refusing or silent robot fails within about 2 × this.

    Returns
    -------
    (Meca500Info, float, float)
        The robot's report, and :func:`fk_error` (mm, deg).
    """
    robot = robot if robot is not None else meca500_r3()
    with Meca500Arm.connect(address, robot, activate=False, timeout=timeout) as arm:
        info = arm.info(timeout)
    d_mm, d_deg = fk_error(robot, info, trf_mm_deg)
    return info, d_mm, d_deg


class Meca500Arm:
    """A Meca500 behind the :class:`~dentical.backends.base.ArmBackend` protocol.

    Build it with :meth:`connect` (the constructor takes an already connected client). Use it
    as a context manager, or call :meth:`close`. The module docstring says how a control loop
    uses it.

    Attributes
    ----------
    robot : SerialRobot
        dentical's model of the arm (joint count, speed limits).
    address : str
        ``host:port``.
    """

    def __init__(self, client, address: str, robot: SerialRobot, *, link_timeout: float = LINK_TIMEOUT,
                 deactivate: bool = False) -> None:
        self._r = client
        self.address = address
        self.robot = robot
        self._n = robot.n
        self._link_timeout = float(link_timeout)
        self._deactivate = deactivate
        vmax = [float(v) / DEG for v in robot.vmax]
        self._vmax_deg = [v if math.isfinite(v) else d for v, d in zip(vmax, MECA500_VMAX_DEG_S)]
        self._zero = [0.0] * self._n
        self._state = ArmState(0.0, np.zeros(self._n), np.zeros(self._n), None)
        self._ts = None  # the robot's timestamp of the latest sample (µs)
        self._fresh = time.perf_counter()  # when that sample was first seen
        self._fault: str | None = None  # a lost link: permanent for this connection
        self._cleared = False  # ClearMotion sent for the current robot error
        self._own_pause = False  # the robot is paused by our ClearMotion, not by itself
        self._pause_seen = False  # ... and its status has said paused since
        self._ready = False  # _prepare done: from here on a stop without error is reported too
        self._error_event = None
        self._error_text: str | None = None
        self._closed = False
        #: the command socket once the arm is ready to stream (see _send), else None
        self._stream: socket.socket | None = None
        self._arm_error_event()

    # --- construction ------------------------------------------------------------------------

    @classmethod
    def connect(cls, address: str, robot: SerialRobot | None = None, *, trf_mm_deg=None,
                vel_timeout: float = 0.05, monitoring_interval: float = 0.001,
                activate: bool = True, reset_error: bool = False, timeout: float = 2.0,
                home_timeout: float = 40.0, link_timeout: float = LINK_TIMEOUT) -> Meca500Arm:
        """Connect to the Meca500 at ``HOST[:PORT]`` and make it ready for velocity commands.

        Parameters
        ----------
        address : str
            ``HOST[:PORT]``; the port defaults to 10000.
        robot : SerialRobot, optional
            dentical's model of the arm (default: the built-in Meca500 R3).
        trf_mm_deg : sequence of 6 float, optional
            ``SetTrf`` values (mm, deg): the profile's ``[axis].settrf``. Omitted: the robot's
            TRF is left as it is.
        vel_timeout : float
            ``SetVelTimeout`` (s, 0.001–1): the arm stops by itself this long after the last
            velocity command.
        monitoring_interval : float
            ``SetMonitoringInterval`` (s, 0.001–1): the real-time data period; 1 ms or the
            loop period.
        activate : bool
            Activate, home and configure the robot (False: connect only, as ``robot check``
            does; then only :meth:`info` and :meth:`close` are of use).
        reset_error : bool
            A robot already in error is refused unless this is True (then ``ResetError``).
        timeout : float
            The greeting and each query (s): a silent robot fails within about this, a
            refusing one within CONNECT_TIMEOUT (0.5 s).
        home_timeout : float
            Activation and homing, each (s).
        link_timeout : float
            Real-time data older than this (s) is reported as a lost link.

        Raises
        ------
        DeviceError
            The robot refuses or does not answer, is busy with another client, is in error, or
            fails to activate or home; one line naming ``host:port``.
        InputError
            A malformed address or an out-of-range setting.
        """
        for name, v in (("vel_timeout", vel_timeout), ("monitoring_interval", monitoring_interval)):
            if not 0.001 <= v <= 1.0:
                raise InputError(f"{name} {v:g} s: the Meca500 accepts 0.001 to 1 s")
        mdr = _mecademicpy()
        ip, port = parse_address(address)
        where = f"{ip}:{port}"
        robot = robot if robot is not None else meca500_r3()
        client = mdr.Robot()
        client.default_timeout = timeout  # also bounds the wait for the greeting
        try:
            # the TCP connection itself: a robot on the LAN accepts in milliseconds, and
            # mecademicpy retries a refusal for this long (made for a rebooting robot)
            client.Connect(where, disconnect_on_exception=False, timeout=CONNECT_TIMEOUT,
                           set_rtc=mdr.SetRtcMode.DONT_SET_RTC)
        except Exception as exc:  # noqa: BLE001 - every way of failing becomes one line
            raise DeviceError(_connect_failure(where, exc, timeout)) from None
        sock = getattr(client, "_command_socket", None)
        if sock is not None:
            # mecademicpy leaves Nagle's algorithm on: each small MoveJointsVel would wait for
            # the ACK of the previous one, and 2 ms commands arrive in bursts of 20 ms
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        # deactivate stays False until ActivateRobot goes out: a robot refused before (in
        # error, say) is left exactly as this session found it
        arm = cls(client, where, robot, link_timeout=link_timeout)
        try:
            if activate:
                arm._prepare(trf_mm_deg, vel_timeout, monitoring_interval, reset_error,
                             timeout, home_timeout)
        except BaseException:  # Ctrl-C too: never leave the robot activated behind us
            arm.close()
            raise
        return arm

    def _prepare(self, trf, vel_timeout, interval, reset_error, timeout, home_timeout) -> None:
        """Activate, home, set the frames and the feedback; wait for the first sample."""
        r = self._r
        st = r.GetStatusRobot(synchronous_update=True, timeout=timeout)
        if st.error_status:
            if not reset_error:
                raise DeviceError(f"robot {self.address} is in error: look at why (its web "
                                  "interface), then reset it (ResetError) before a run")
            r.ResetError()
        self._deactivate = True  # from here on the robot is ours to deactivate
        self._wait(r.ActivateRobot, r.WaitActivated, home_timeout, "activate")
        if not r.GetStatusRobot().homing_state:
            self._wait(r.Home, r.WaitHomed, home_timeout, "home")
        if trf is not None:
            r.SetTrf(*[float(v) for v in trf])
        r.SetVelTimeout(float(vel_timeout))
        r.SetMonitoringInterval(float(interval))
        r.SetRealTimeMonitoring(RT_JOINT_POS, RT_JOINT_VEL)
        if r.GetStatusRobot(synchronous_update=True, timeout=timeout).pause_motion_status:
            # after a ClearMotion or an error reset the robot stays paused; wait for the status
            # that says resumed, or the first read() would report the pause as a stop
            self._wait(r.ResumeMotion, r.WaitMotionResumed, timeout, "resume motion")
        deadline = time.perf_counter() + timeout
        while self._sample() is None or self._state.error is not None:
            if time.perf_counter() > deadline:
                raise DeviceError(f"robot {self.address}: no real-time joint data within "
                                  f"{timeout:g} s after SetRealTimeMonitoring")
            time.sleep(interval)
        # every command above was answered, so mecademicpy's sending queue is empty: from here
        # on MoveJointsVel may go straight to the socket without overtaking any of them
        sock = getattr(r, "_command_socket", None)
        self._stream = sock if isinstance(sock, socket.socket) else None
        self._ready = True

    def _wait(self, send, wait, timeout: float, what: str) -> None:
        try:
            send()
            wait(timeout=timeout)
        except Exception as exc:  # noqa: BLE001 - mecademicpy's timeouts and aborts
            raise DeviceError(f"robot {self.address}: could not {what} within {timeout:g} s "
                              f"({type(exc).__name__}: {exc})") from None

    # --- the loop's calls --------------------------------------------------------------------

    def read(self) -> ArmState:
        """The latest joint state (rad, rad/s); never blocks. Errors are in ``error``."""
        s = self._sample()
        return self._state if s is None else s

    def _sample(self) -> ArmState | None:
        """Refresh :attr:`_state` from the client's latest real-time data; None if none yet."""
        r = self._r
        jp = jv = None
        if self._fault is None:
            try:
                if not r.IsConnected():
                    self._fault = f"robot connection {self.address} lost (the link closed)"
                else:
                    jp = r.GetRtJointPos(include_timestamp=True, synchronous_update=False)
                    jv = r.GetRtJointVel(include_timestamp=True, synchronous_update=False)
            except Exception as exc:  # noqa: BLE001 - the data not enabled yet, or the link gone
                if not r.IsConnected():
                    self._fault = f"robot connection {self.address} lost ({exc})"
                jp = None  # still connected: no sample this time, a stale one for the watchdog
        if self._fault is not None:
            self._state = self._state._replace(error=self._fault, qdot=np.zeros(self._n))
            return self._state
        now = time.perf_counter()
        if jp is not None and jp.timestamp != 0:
            if jp.timestamp != self._ts:
                self._ts, self._fresh = jp.timestamp, now
            self._state = ArmState(jp.timestamp * 1e-6, np.array(jp.data, dtype=float) * DEG,
                                   np.array(jv.data, dtype=float) * DEG, None)
        elif self._ts is None:
            return None  # nothing received since SetRealTimeMonitoring
        if now - self._fresh > self._link_timeout:
            self._fault = (f"robot connection {self.address}: no real-time data for "
                           f"{(now - self._fresh) * 1e3:.0f} ms (link lost)")
            self._state = self._state._replace(error=self._fault, qdot=np.zeros(self._n))
            return self._state
        self._state = self._state._replace(error=self._robot_error())
        return self._state

    def _robot_error(self) -> str | None:
        """The robot's error (2007 status), with its message when one of ERROR_CODES came.

        Once the arm is ready (:attr:`_ready`), also a robot that stopped itself without an
        error: a safety stop, deactivated, not homed, or paused by anything but our own
        ``ClearMotion``. Only the client's cached status is read, never the robot.
        """
        st = self._r.GetStatusRobot()
        if st.error_status:
            ev = self._error_event
            if self._error_text is None and ev is not None and ev.is_set():
                msg = ev.wait(0)
                self._error_text = f"{msg.data} [{msg.id}]"
            what = self._error_text or "error status set"
            return f"robot {self.address} in error: {what}"
        if self._error_text is not None:
            self._error_text = None  # the error was reset: a later one is new
            self._arm_error_event()
        # our ClearMotion's pause lasts until the robot has been seen paused, then not
        if st.pause_motion_status:
            self._pause_seen = self._own_pause
        elif self._pause_seen:
            self._own_pause = self._pause_seen = False
        why = self._stop_reasons(st) if self._ready else []
        if not why:
            self._cleared = False  # nothing to stop for: a later stop gets its ClearMotion
            return None
        return f"robot {self.address} stopped: {', '.join(why)}"

    def _stop_reasons(self, st) -> list[str]:
        """Why a robot without error status does not move: safety stops, state, pause."""
        why = []
        mask = self._safety_mask()
        if mask:
            if mask & 0x01:
                mask &= ~0x800  # mecademicpy flags a minor error with every E-stop
            why += [f"{name} [{code}]" for bit, name, code in SAFETY_STOPS if mask & bit]
        if not st.activation_state:
            why.append("deactivated")
        elif not st.homing_state:
            why.append("no longer homed")
        elif st.pause_motion_status and not self._own_pause and not mask:
            why.append("motion paused")
        return why

    def _safety_mask(self) -> int:
        """mecademicpy's safety stop mask (active and awaiting reset); 0 if it has none."""
        try:
            return int(self._r.GetSafetyStatus().stop_mask)
        except Exception:  # noqa: BLE001 - a client without it: the status flags still say it
            return 0

    def _arm_error_event(self) -> None:
        try:
            self._error_event = self._r.GetInterruptableEvent(list(ERROR_CODES))
        except Exception:  # noqa: BLE001 - a client without events: the status alone says it
            self._error_event = None

    def command_velocity(self, qdot) -> None:
        """Joint velocities (rad/s, shape (n,)), sent as ``MoveJointsVel`` in deg/s.

        Each is clamped to the joint's speed limit. Does not block; nothing is sent while the
        link is lost (the robot's velocity timeout stops it) or the robot is in error.
        """
        if self._fault is not None or self._state.error is not None:
            return
        vals = qdot.tolist() if isinstance(qdot, np.ndarray) else list(qdot)
        out = []
        for v, vm in zip(vals, self._vmax_deg):
            d = v / DEG
            # NaN fails both comparisons: it is sent as 0, never as "nan"
            out.append(round(vm if d > vm else -vm if d < -vm else d if d == d else 0.0, 4))
        self._send(out)

    def _send(self, deg_s: list[float]) -> None:
        try:
            if self._stream is not None:
                # straight onto the socket from the loop's thread: through mecademicpy's queue
                # each command waited for its sending thread to win the interpreter's lock,
                # 0.3–1 ms at the 99th percentile (docs/hardware-meca500.md#in-the-control-loop)
                data = b"MoveJointsVel(%s)\0" % ",".join(map(repr, deg_s)).encode()
                # never blocking: a robot that stops reading its control port while the link
                # stays up would fill the send buffer, and a blocking send would hang the loop
                # (mecademicpy's receive thread makes the socket blocking, with no timeout)
                try:
                    sent = self._stream.send(data, socket.MSG_DONTWAIT)
                except BlockingIOError:
                    sent = 0
                if sent != len(data):
                    self._stream = None
                    self._fault = (f"robot connection {self.address}: the robot stopped reading "
                                   "its commands (the send buffer is full; link lost)")
            else:
                self._r.MoveJointsVel(deg_s)
        except Exception as exc:  # noqa: BLE001 - reported by the next read(), never raised here
            self._fault = f"robot connection {self.address}: MoveJointsVel failed ({exc})"

    def stop(self) -> None:
        """Stop now: zero velocity; with an error reported, ``ClearMotion`` (once per error)."""
        if self._fault is not None:
            return
        if self._state.error is not None or self._r.GetStatusRobot().error_status:
            if not self._cleared:
                self._cleared = True
                self._clear_motion()
            return
        self._send(self._zero)

    def _clear_motion(self) -> None:
        """``ClearMotion``: the motion queue emptied, the arm braked, the robot left paused."""
        # through mecademicpy's queue: no later command may overtake it
        self._stream = None
        try:
            st = self._r.GetStatusRobot()
            # the pause it leaves is ours, unless the robot had paused by itself already
            self._own_pause = bool(st.error_status or not st.pause_motion_status)
            self._pause_seen = False
            self._r.ClearMotion()
        except Exception as exc:  # noqa: BLE001 - reported by the next read()
            self._fault = f"robot connection {self.address}: ClearMotion failed ({exc})"

    # --- recording: readings and point-to-point moves ----------------------------------------

    def snapshot(self, timeout: float = 2.0) -> RobotReading:
        """Joints, pose, TRF and WRF of the latest monitoring cycle (mm, deg); see RobotReading.

        Raises
        ------
        DeviceError
            The link is lost or the robot is in error (one line naming ``host:port``).
        """
        st = self.read()
        if st.error is not None:
            raise DeviceError(st.error)
        return _reading(self._r, self.address, timeout, query_frames=True)

    def move_joints(self, q_deg, timeout: float = 60.0, joint_vel_percent: float | None = None) -> None:
        """``MoveJoints`` to ``q_deg`` (deg, shape (6,)) and wait until the robot is idle.

        Parameters
        ----------
        q_deg : sequence of 6 float
            Target joints (deg); the caller checks them against the limits first.
        timeout : float
            Longest wait for the move (s).
        joint_vel_percent : float, optional
            ``SetJointVel`` first: percent (0.001–100) of the joints' speed limits.

        Raises
        ------
        DeviceError
            A robot error during the move (its message), a lost link, or no end within
            ``timeout``: one line naming ``host:port``.

        Whatever ends the wait early (a timeout, an interruption, Ctrl-C) sends ``ClearMotion``
        first while the link is up, so the arm never goes on moving behind the exception.
        """
        if self._fault is not None:
            raise DeviceError(self._fault)
        q = [float(v) for v in q_deg]
        r = self._r
        try:
            if joint_vel_percent is not None:
                r.SetJointVel(float(joint_vel_percent))
            r.MoveJoints(*q)
            r.WaitIdle(timeout=timeout)
        except BaseException as exc:  # noqa: BLE001 - mecademicpy's interrupts, timeouts, link loss
            if self._fault is None and r.IsConnected():
                self._clear_motion()  # the move may still be running: never leave it so
            if not isinstance(exc, Exception):
                raise  # Ctrl-C: stopped, and on its way out
            st = self.read()
            if st.error is not None:
                raise DeviceError(st.error) from None
            if type(exc).__name__ == "TimeoutException":
                raise DeviceError(f"robot {self.address}: the move to {_six(q)} deg did not end "
                                  f"within {timeout:g} s (stopped)") from None
            raise DeviceError(f"robot {self.address}: the move to {_six(q)} deg failed "
                              f"({type(exc).__name__}: {exc})") from None
        st = self.read()
        if st.error is not None:
            raise DeviceError(st.error)

    @classmethod
    def monitor(cls, address: str, robot: SerialRobot | None = None, *,
                port: int = DEFAULT_MONITOR_PORT, timeout: float = 2.0,
                link_timeout: float = MONITOR_LINK_TIMEOUT) -> Meca500Monitor:
        """Connect to the monitoring port: read the robot without taking control.

        Parameters
        ----------
        address : str
            ``HOST[:PORT]`` as for :meth:`connect`; only the host is used.
        port : int
            The monitoring port (10001 on a Meca500).
        timeout : float
            The greeting (s); a refusing robot fails within CONNECT_TIMEOUT.
        link_timeout : float
            Monitoring cycles that stop advancing for this long (s) mean a stalled link.

        Raises
        ------
        DeviceError
            The robot refuses or does not answer, naming ``host:port``.
        """
        mdr = _mecademicpy()
        ip, _ = parse_address(address)
        if not 0 < int(port) < 65536:
            raise InputError(f"monitoring port {port} is outside 1-65535")
        where = f"{ip}:{int(port)}"
        client = mdr.Robot()
        client.default_timeout = timeout
        try:
            client.Connect(where, monitor_mode=True, disconnect_on_exception=False,
                           timeout=CONNECT_TIMEOUT, set_rtc=mdr.SetRtcMode.DONT_SET_RTC)
        except Exception as exc:  # noqa: BLE001
            msg = _connect_failure(where, exc, timeout)
            raise DeviceError(msg.replace("control port, 10000", "monitoring port, 10001")) from None
        mon = Meca500Monitor(client, where, robot if robot is not None else meca500_r3(), timeout,
                             link_timeout)
        deadline = time.perf_counter() + timeout
        try:
            # the first complete cycle: joints, pose, and the frames sent on connection
            while True:
                try:
                    return mon if mon.snapshot() is not None else mon
                except DeviceError:
                    if time.perf_counter() > deadline or not client.IsConnected():
                        raise
                time.sleep(0.005)
        except BaseException:
            mon.close()
            raise

    # --- information and shutdown ------------------------------------------------------------

    def info(self, timeout: float = 2.0) -> Meca500Info:
        """Model, firmware, serial, state, joints, pose, TRF and WRF, each queried now.

        Raises
        ------
        DeviceError
            The robot stops answering.
        """
        r = self._r
        try:
            ri = r.GetRobotInfo()
            st = r.GetStatusRobot(synchronous_update=True, timeout=timeout)
            joints = r.GetRtTargetJointPos(synchronous_update=True, timeout=timeout)
            pose = r.GetRtTargetCartPos(synchronous_update=True, timeout=timeout)
            trf = r.GetRtTrf(synchronous_update=True, timeout=timeout)
            wrf = r.GetRtWrf(synchronous_update=True, timeout=timeout)
        except Exception as exc:  # noqa: BLE001
            raise DeviceError(f"robot {self.address} stopped answering ({type(exc).__name__}: "
                              f"{exc})") from None
        error = None
        if st.error_status:
            error = self._robot_error()
        v = ri.version
        return Meca500Info(
            address=self.address, model=f"{ri.model} R{ri.revision}",
            firmware=f"{v.major}.{v.minor}.{v.patch}.{v.build}", serial=ri.serial,
            activated=bool(st.activation_state), homed=bool(st.homing_state), error=error,
            joints_deg=np.array(joints, dtype=float), pose_mm_deg=np.array(pose, dtype=float),
            trf_mm_deg=np.array(trf, dtype=float), wrf_mm_deg=np.array(wrf, dtype=float))

    def close(self) -> None:
        """Stop, deactivate the robot if :meth:`connect` activated it, and disconnect.

        A robot activated or in error gets ``ClearMotion`` first: it empties the motion queue
        and brakes, where a zero ``MoveJointsVel`` would wait behind a ``MoveJoints`` still
        running. An activated arm then gets up to REST_TIMEOUT to come to rest before the
        motors go off (a Ctrl-C meanwhile cuts the wait short, and is raised once the robot is
        deactivated). Safe to call twice and after the link is lost; it raises nothing else.
        """
        if self._closed:
            return
        self._closed = True
        r = self._r
        interrupted = False
        try:
            if r.IsConnected() and self._deactivate:
                st = r.GetStatusRobot()
                if st.error_status or st.activation_state:
                    self._stream = None
                    r.ClearMotion()
                    if st.activation_state and not st.error_status:
                        try:
                            self._wait_rest(REST_TIMEOUT)
                        except KeyboardInterrupt:
                            interrupted = True  # a second Ctrl-C: deactivate now, then leave
                r.DeactivateRobot()
                r.WaitDeactivated(timeout=2.0)
        except Exception:  # noqa: BLE001 - shutting down: the robot's own timeout stops it
            pass
        finally:
            try:
                r.Disconnect()
            except Exception:  # noqa: BLE001
                pass
        if interrupted:
            raise KeyboardInterrupt

    def _wait_rest(self, timeout: float) -> None:
        """Wait up to ``timeout`` (s) until the target joints (2200, always sent) stand still."""
        r = self._r
        deadline = time.perf_counter() + timeout
        ref = None
        while time.perf_counter() < deadline and r.IsConnected():
            jt = r.GetRtTargetJointPos(include_timestamp=True, synchronous_update=False)
            if jt.timestamp != 0:
                if ref is None:
                    ref = jt
                elif (dt := (jt.timestamp - ref.timestamp) * 1e-6) >= REST_SPAN:
                    if max(abs(a - b) for a, b in zip(jt.data, ref.data)) < REST_SPEED * dt:
                        return
                    ref = jt
            time.sleep(0.002)

    def __enter__(self) -> Meca500Arm:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _six(v) -> str:
    return ",".join(f"{float(x):.3f}" for x in v)


class Meca500Monitor:
    """A read-only connection to a Meca500's monitoring port (:meth:`Meca500Arm.monitor`).

    It never commands the robot, so another client (the MecaPortal, a pendant program) may
    hold the control port and jog the arm meanwhile. The data arrive at the monitoring
    interval the controlling client set (1/60 s by default).

    A link that stalls without closing would leave mecademicpy's last cycle in place for its
    own 10 s timeout, so the cycles are watched here: :meth:`read` reports data that has not
    advanced for ``link_timeout`` as an error, and :meth:`snapshot` returns only a cycle known
    to be at most that old (after a long pause between calls it waits for the next cycle).

    Attributes
    ----------
    robot : SerialRobot
    address : str
        ``host:port`` of the monitoring connection.
    """

    def __init__(self, client, address: str, robot: SerialRobot, timeout: float = 2.0,
                 link_timeout: float = MONITOR_LINK_TIMEOUT) -> None:
        self._r = client
        self.address = address
        self.robot = robot
        self._timeout = float(timeout)
        self._link_timeout = float(link_timeout)
        self._closed = False
        # the latest cycle's timestamp, and the local times between which it arrived: after
        # the previous look (_seen_lo), no later than the look that first saw it (_seen_hi)
        self._t: float | None = None
        self._checked = self._seen_lo = self._seen_hi = time.perf_counter()

    def _age(self, t: float) -> tuple[float, float]:
        """Bounds (s, at least and at most) on how old the cycle stamped ``t`` is now."""
        now = time.perf_counter()
        if t != self._t:
            self._t, self._seen_lo, self._seen_hi = t, self._checked, now
        self._checked = now
        return now - self._seen_hi, now - self._seen_lo

    def _stalled(self, age: float) -> str:
        return (f"robot monitoring connection {self.address}: no new data for {age:.1f} s "
                "(the link stalled)")

    def read(self) -> ArmState:
        """The latest joints (rad; velocities zero: the monitoring port carries none by default).

        A lost or stalled link or the robot's error status comes back in ``error``. Never
        blocks; a stall is seen only by a caller that reads more often than ``link_timeout``.
        """
        n = self.robot.n
        try:
            connected = self._r.IsConnected()
            jt = self._r.GetRtTargetJointPos(include_timestamp=True, synchronous_update=False)
            err = self._r.GetStatusRobot().error_status
        except Exception as exc:  # noqa: BLE001
            return ArmState(0.0, np.zeros(n), np.zeros(n), f"robot monitoring {self.address} lost ({exc})")
        error = None if connected else f"robot monitoring connection {self.address} lost"
        if error is None and jt.timestamp != 0:
            at_least, _ = self._age(jt.timestamp * 1e-6)
            if at_least > self._link_timeout:
                error = self._stalled(at_least)
        if error is None and err:
            error = f"robot {self.address} in error"
        return ArmState(jt.timestamp * 1e-6, np.array(jt.data[:n], dtype=float) * DEG, np.zeros(n), error)

    def snapshot(self, timeout: float | None = None) -> RobotReading:
        """Joints, pose, TRF and WRF of the latest cycle (mm, deg), as :meth:`Meca500Arm.snapshot`.

        Raises
        ------
        DeviceError
            The link is lost, or no cycle newer than ``link_timeout`` comes within that time
            (a stalled link): one line naming ``host:port``.
        """
        timeout = self._timeout if timeout is None else timeout
        deadline = time.perf_counter() + self._link_timeout
        while True:
            reading = _reading(self._r, self.address, timeout, query_frames=False)
            at_least, at_most = self._age(reading.t)
            if at_most <= self._link_timeout:
                return reading
            if time.perf_counter() > deadline:
                raise DeviceError(self._stalled(at_least))
            time.sleep(0.002)  # not seen arriving lately: wait for the next cycle

    def info(self) -> dict:
        """Model, firmware and serial as far as the monitoring greeting tells them."""
        try:
            ri = self._r.GetRobotInfo()
            v = ri.version
            return {"model": f"{ri.model} R{ri.revision}",
                    "firmware": f"{v.major}.{v.minor}.{v.patch}", "serial": ri.serial or ""}
        except Exception:  # noqa: BLE001
            return {}

    def close(self) -> None:
        """Disconnect (idempotent; never raises)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._r.Disconnect()
        except Exception:  # noqa: BLE001
            pass

    def __enter__(self) -> Meca500Monitor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _connect_failure(where: str, exc: BaseException, timeout: float) -> str:
    """One line for a failed ``Connect``, from the cause mecademicpy wraps."""
    chain, e = [], exc
    while e is not None and len(chain) < 8:
        chain.append(e)
        e = e.__cause__ or e.__context__
    text = " ".join(str(x) for x in chain)
    if "3001" in text:
        return (f"robot {where} is busy: another client holds its control port (close the "
                "web interface or the other program)")
    if any(isinstance(x, ConnectionRefusedError) for x in chain) or "refused" in text.lower():
        return (f"robot {where} refused the connection (is the robot on, and the port its "
                "control port, 10000?)")
    if any(isinstance(x, (TimeoutError, socket.timeout)) for x in chain) or "timeout" in text.lower():
        return (f"robot {where} did not answer (cable, address, power? "
                "or not a Meca500)")
    return f"robot {where}: cannot connect within {timeout:g} s ({type(chain[-1]).__name__}: {chain[-1]})"
