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
  data older than ``link_timeout`` or the robot's error status come back as
  :attr:`ArmState.error`, a message naming the robot connection, so the supervisor stops.
* :meth:`~Meca500Arm.command_velocity` sends one ``MoveJointsVel`` (deg/s, clamped to the
  joint speed limits) and returns; it never raises: a failure shows in the next ``read()``.
  Send one every tick, well inside the velocity timeout. Once the arm is ready it writes the
  command to the control socket itself, from the caller's thread, rather than queueing it for
  mecademicpy's sending thread: the hand-over cost that thread's wait for the interpreter's
  lock, up to a millisecond. Nothing else is sent meanwhile, so nothing is overtaken; the
  first command that must go through mecademicpy (``ClearMotion``) ends the direct path.
* :meth:`~Meca500Arm.stop` commands zero velocity; with the robot in error it sends
  ``ClearMotion`` instead (once per error), which empties the motion queue.
* :meth:`~Meca500Arm.close` (also on leaving a ``with`` block, by an exception or Ctrl-C)
  stops, deactivates the robot it activated and disconnects.

For recording (``dentical record``, docs/hardware-record.md), outside any control loop:

* :meth:`~Meca500Arm.snapshot` returns a :class:`RobotReading` of one monitoring cycle: the
  joints, the robot's pose (``GetPose``: the TRF in the WRF) and the TRF and WRF it holds.
* :meth:`~Meca500Arm.move_joints` sends one ``MoveJoints`` and blocks until the robot reports
  the motion done (mecademicpy's ``WaitIdle``: a checkpoint, then end of block); a robot error
  or a lost link raises :class:`~dentical.errors.DeviceError`.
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
        arm = cls(client, where, robot, link_timeout=link_timeout, deactivate=activate)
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
        self._wait(r.ActivateRobot, r.WaitActivated, home_timeout, "activate")
        if not r.GetStatusRobot().homing_state:
            self._wait(r.Home, r.WaitHomed, home_timeout, "home")
        if trf is not None:
            r.SetTrf(*[float(v) for v in trf])
        r.SetVelTimeout(float(vel_timeout))
        r.SetMonitoringInterval(float(interval))
        r.SetRealTimeMonitoring(RT_JOINT_POS, RT_JOINT_VEL)
        if r.GetStatusRobot(synchronous_update=True, timeout=timeout).pause_motion_status:
            r.ResumeMotion()  # after a ClearMotion or an error reset the robot stays paused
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
        if self._fault is None:
            try:
                if not r.IsConnected():
                    self._fault = f"robot connection {self.address} lost (the link closed)"
                else:
                    jp = r.GetRtJointPos(include_timestamp=True, synchronous_update=False)
                    jv = r.GetRtJointVel(include_timestamp=True, synchronous_update=False)
            except Exception as exc:  # noqa: BLE001 - the data not enabled yet, or the link gone
                if r.IsConnected():
                    return None
                self._fault = f"robot connection {self.address} lost ({exc})"
        now = time.perf_counter()
        if self._fault is None and jp.timestamp == 0:
            return None  # nothing received since SetRealTimeMonitoring
        if self._fault is not None:
            self._state = self._state._replace(error=self._fault, qdot=np.zeros(self._n))
            return self._state
        if jp.timestamp != self._ts:
            self._ts, self._fresh = jp.timestamp, now
        elif now - self._fresh > self._link_timeout:
            self._fault = (f"robot connection {self.address}: no real-time data for "
                           f"{(now - self._fresh) * 1e3:.0f} ms (link lost)")
        error = self._fault or self._robot_error()
        self._state = ArmState(jp.timestamp * 1e-6, np.array(jp.data, dtype=float) * DEG,
                               np.array(jv.data, dtype=float) * DEG, error)
        return self._state

    def _robot_error(self) -> str | None:
        """The robot's own error (2007 status), with its message when one of ERROR_CODES came."""
        if not self._r.GetStatusRobot().error_status:
            if self._cleared or self._error_text is not None:
                self._cleared, self._error_text = False, None  # reset: a later error is new
                self._arm_error_event()
            return None
        ev = self._error_event
        if self._error_text is None and ev is not None and ev.is_set():
            msg = ev.wait(0)
            self._error_text = f"{msg.data} [{msg.id}]"
        what = self._error_text or "error status set"
        return f"robot {self.address} in error: {what}"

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
                self._stream.sendall(b"MoveJointsVel(%s)\0" % ",".join(map(repr, deg_s)).encode())
            else:
                self._r.MoveJointsVel(deg_s)
        except Exception as exc:  # noqa: BLE001 - reported by the next read(), never raised here
            self._fault = f"robot connection {self.address}: MoveJointsVel failed ({exc})"

    def stop(self) -> None:
        """Stop now: zero velocity; with the robot in error, ``ClearMotion`` (once per error)."""
        if self._fault is not None:
            return
        if self._state.error is not None or self._r.GetStatusRobot().error_status:
            if not self._cleared:
                self._cleared = True
                # ClearMotion goes through mecademicpy's queue: no later command may overtake it
                self._stream = None
                try:
                    self._r.ClearMotion()
                except Exception as exc:  # noqa: BLE001
                    self._fault = f"robot connection {self.address}: ClearMotion failed ({exc})"
            return
        self._send(self._zero)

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
        except Exception as exc:  # noqa: BLE001 - mecademicpy's interrupts, timeouts, link loss
            st = self.read()
            if st.error is not None:
                raise DeviceError(st.error) from None
            if type(exc).__name__ == "TimeoutException":
                raise DeviceError(f"robot {self.address}: the move to {_six(q)} deg did not end "
                                  f"within {timeout:g} s") from None
            raise DeviceError(f"robot {self.address}: the move to {_six(q)} deg failed "
                              f"({type(exc).__name__}: {exc})") from None
        st = self.read()
        if st.error is not None:
            raise DeviceError(st.error)

    @classmethod
    def monitor(cls, address: str, robot: SerialRobot | None = None, *,
                port: int = DEFAULT_MONITOR_PORT, timeout: float = 2.0) -> Meca500Monitor:
        """Connect to the monitoring port: read the robot without taking control.

        Parameters
        ----------
        address : str
            ``HOST[:PORT]`` as for :meth:`connect`; only the host is used.
        port : int
            The monitoring port (10001 on a Meca500).
        timeout : float
            The greeting (s); a refusing robot fails within CONNECT_TIMEOUT.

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
        mon = Meca500Monitor(client, where, robot if robot is not None else meca500_r3(), timeout)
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

        Safe to call twice and after the link is lost; it never raises.
        """
        if self._closed:
            return
        self._closed = True
        r = self._r
        try:
            if r.IsConnected() and self._deactivate:
                st = r.GetStatusRobot()
                if st.error_status:
                    r.ClearMotion()
                elif st.activation_state:
                    r.MoveJointsVel(self._zero)
                r.DeactivateRobot()
                r.WaitDeactivated(timeout=2.0)
        except Exception:  # noqa: BLE001 - shutting down: the robot's own timeout stops it
            pass
        finally:
            try:
                r.Disconnect()
            except Exception:  # noqa: BLE001
                pass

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

    Attributes
    ----------
    robot : SerialRobot
    address : str
        ``host:port`` of the monitoring connection.
    """

    def __init__(self, client, address: str, robot: SerialRobot, timeout: float = 2.0) -> None:
        self._r = client
        self.address = address
        self.robot = robot
        self._timeout = float(timeout)
        self._closed = False

    def read(self) -> ArmState:
        """The latest joints (rad; velocities zero: the monitoring port carries none by default).

        A lost link or the robot's error status comes back in ``error``.
        """
        n = self.robot.n
        try:
            connected = self._r.IsConnected()
            jt = self._r.GetRtTargetJointPos(include_timestamp=True, synchronous_update=False)
            err = self._r.GetStatusRobot().error_status
        except Exception as exc:  # noqa: BLE001
            return ArmState(0.0, np.zeros(n), np.zeros(n), f"robot monitoring {self.address} lost ({exc})")
        error = None if connected else f"robot monitoring connection {self.address} lost"
        if error is None and err:
            error = f"robot {self.address} in error"
        return ArmState(jt.timestamp * 1e-6, np.array(jt.data[:n], dtype=float) * DEG, np.zeros(n), error)

    def snapshot(self, timeout: float | None = None) -> RobotReading:
        """Joints, pose, TRF and WRF of the latest cycle (mm, deg), as :meth:`Meca500Arm.snapshot`."""
        return _reading(self._r, self.address, self._timeout if timeout is None else timeout,
                        query_frames=False)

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
