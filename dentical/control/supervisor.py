"""The safety supervisor: between the controller's command and the devices, nothing bypasses it.

Every tick the runtime hands the supervisor what it measured (the sensor sample, its age, the
robot's state, how late the tick is) and what the controller wants to command; the supervisor
either passes the command through or latches a **safe stop**: zero joint velocity, spindle
stopped, retract where safe, with the reason stated (docs/control.md#safety-layer, rows 10–13).

The checks, each a stop reason:

* ``force``: the compensated contact force at the tool tip over the hard limit (5 N in drilling,
  docs/control.md#safety-layer row 10); over the soft limit (3 N) it only asks the drill to stop
  advancing (``soft_force``);
* ``torque``: the contact moment at the tip over its hard limit;
* ``sensor``: no sample, a NaN or infinite value, a non-zero sensor status, or a sample older
  than ``stale_after`` (a frozen sensor must stop the robot, not drive it with the last force);
* ``robot``: the robot reports an error (or its link is lost);
* ``deadline``: ``max_late_ticks`` consecutive ticks later than ``deadline`` (the loop can no
  longer keep up, so its commands are stale too);
* ``joint`` / ``workspace``: a joint beyond its hard limit, the tool tip outside the box;
* ``rotation``: the file-rotation guard asked to retract and raised its alarm.

The stop is latched: once stopped, every later command is zero until :meth:`Supervisor.reset`.
Pure per-tick logic: no clock, no I/O; times are passed in (s).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from dentical.errors import InputError

__all__ = ["SafetyLimits", "Supervisor", "Verdict"]


@dataclass(frozen=True)
class SafetyLimits:
    """Limits of the supervisor (SI). Defaults are drilling's (docs/control.md#safety-layer).

    Attributes
    ----------
    force_soft : float
        N. Above it the drill stops advancing (no stop).
    force_hard : float
        N. Above it: safe stop, reason ``force``.
    torque_hard : float
        N·m at the tool tip. Above it: safe stop, reason ``torque``.
    stale_after : float
        s. A sensor sample older than this stops the robot (a few control periods).
    deadline : float
        s. A tick whose work took longer than this is late.
    max_late_ticks : int
        Consecutive late ticks that stop the robot.
    workspace : tuple of two 3-tuples or None
        Tool-tip box (m, base frame) ``((xmin, ymin, zmin), (xmax, ymax, zmax))``; None: none.
    """

    force_soft: float = 3.0
    force_hard: float = 5.0
    torque_hard: float = 0.5
    stale_after: float = 0.005
    deadline: float = 0.002
    max_late_ticks: int = 3
    workspace: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None

    def __post_init__(self) -> None:
        for name in ("force_soft", "force_hard", "torque_hard", "stale_after", "deadline"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"safety limit {name} = {v!r}: must be a positive number")
        if self.force_soft > self.force_hard:
            raise InputError(f"safety limits: force_soft {self.force_soft:g} N is above "
                             f"force_hard {self.force_hard:g} N")
        if self.max_late_ticks < 1:
            raise InputError(f"safety limit max_late_ticks = {self.max_late_ticks}: at least 1")
        if self.workspace is not None:
            lo, hi = self.workspace
            if not all(a < b for a, b in zip(lo, hi)):
                raise InputError(f"workspace box {self.workspace}: need min < max on each axis")


@dataclass(frozen=True)
class Verdict:
    """What the supervisor allows this tick.

    Attributes
    ----------
    stopped : bool
        A safe stop is latched: command zero velocity, stop the spindle.
    reason : str
        ``""`` while running; otherwise the stop reason (``"force"``, ``"sensor"``…).
    detail : str
        One line for the log and the user (``"contact force 5.21 N over 5 N"``).
    soft_force : bool
        The force is over the soft limit: the drill must not advance.
    """

    stopped: bool
    reason: str = ""
    detail: str = ""
    soft_force: bool = False


_RUNNING = Verdict(False)
_SOFT = Verdict(False, soft_force=True)


@dataclass
class Supervisor:
    """Latching safety checks, one call per tick (see the module docstring).

    Parameters
    ----------
    limits : SafetyLimits
    q_lower, q_upper : sequence of float
        Hard joint limits (rad).
    """

    limits: SafetyLimits = field(default_factory=SafetyLimits)
    q_lower: Sequence[float] = ()
    q_upper: Sequence[float] = ()
    _stop: Verdict | None = None
    _late: int = 0

    @property
    def stopped(self) -> Verdict | None:
        """The latched stop, or None while running."""
        return self._stop

    def reset(self) -> None:
        """Clear a latched stop (only after the cause is understood)."""
        self._stop = None
        self._late = 0

    def _latch(self, reason: str, detail: str) -> Verdict:
        self._stop = Verdict(True, reason, detail)
        return self._stop

    def check(
        self,
        *,
        wrench_tip: Sequence[float] | None,
        sample_age: float,
        sensor_ok: bool = True,
        robot_error: str | None = None,
        tick_seconds: float = 0.0,
        q: Sequence[float] = (),
        tip: Sequence[float] | None = None,
        rotation_alarm: bool = False,
        sensor_fault: str | None = None,
        spindle_fault: str | None = None,
    ) -> Verdict:
        """Judge one tick.

        Parameters
        ----------
        wrench_tip : 6 floats or None
            Compensated contact wrench at the tool tip (N, N·m), None when there is no sample.
        sample_age : float
            Age of that sample (s).
        sensor_ok : bool
            The sensor's own status (False: a non-zero Net F/T status, a lost link).
        robot_error : str or None
            The robot's error message, if any.
        tick_seconds : float
            How long the previous tick's work took (s).
        q : sequence of float
            Joint angles (rad).
        tip : 3 floats or None
            Tool-tip position in the base frame (m), for the workspace box.
        rotation_alarm : bool
            The file-rotation guard retracted and raised its alarm.
        sensor_fault : str or None
            The sensor backend's own account of a fault (with ``sensor_ok`` False).
        spindle_fault : str or None
            The spindle drive's fault or lost link, if any.

        Returns
        -------
        Verdict
        """
        if self._stop is not None:
            return self._stop
        lim = self.limits
        if robot_error:
            return self._latch("robot", f"robot error: {robot_error}")
        if wrench_tip is None or not sensor_ok:
            return self._latch("sensor", "no force/torque sample" if sensor_ok
                               else sensor_fault or "the force/torque sensor reports a fault")
        if spindle_fault:
            return self._latch("spindle", f"spindle: {spindle_fault}")
        # one sum is finite exactly when every entry is (a NaN or an inf propagates); only
        # entries near 1e308, absurd anyway, could overflow it
        if not math.isfinite(sum(wrench_tip)):
            return self._latch("sensor", "the force/torque sample is not finite (NaN or inf)")
        if sample_age > lim.stale_after:
            return self._latch("sensor", f"the force/torque sample is {sample_age * 1e3:.1f} ms "
                                         f"old (stale after {lim.stale_after * 1e3:g} ms)")
        self._late = self._late + 1 if tick_seconds > lim.deadline else 0
        if self._late >= lim.max_late_ticks:
            return self._latch("deadline", f"{self._late} ticks in a row over the "
                                           f"{lim.deadline * 1e3:g} ms deadline "
                                           f"(last {tick_seconds * 1e3:.2f} ms)")
        fx, fy, fz, tx, ty, tz = wrench_tip
        f = math.sqrt(fx * fx + fy * fy + fz * fz)
        if f > lim.force_hard:
            return self._latch("force", f"contact force {f:.2f} N over the {lim.force_hard:g} N "
                                        "hard limit")
        t = math.sqrt(tx * tx + ty * ty + tz * tz)
        if t > lim.torque_hard:
            return self._latch("torque", f"contact moment {t:.3f} N·m over the "
                                         f"{lim.torque_hard:g} N·m hard limit")
        for i, (qi, lo, hi) in enumerate(zip(q, self.q_lower, self.q_upper)):
            if not lo <= qi <= hi:
                return self._latch("joint", f"j{i + 1} = {math.degrees(qi):.2f}° is beyond its "
                                            f"limit [{math.degrees(lo):g}, {math.degrees(hi):g}]°")
        if lim.workspace is not None and tip is not None:
            lo, hi = lim.workspace
            for axis, v, a, b in zip("xyz", tip, lo, hi):
                if not a <= v <= b:
                    return self._latch("workspace", f"tool tip {axis} = {v * 1e3:.1f} mm is "
                                                    f"outside the box [{a * 1e3:g}, {b * 1e3:g}] mm")
        if rotation_alarm:
            return self._latch("rotation", "repeated file jams: the rotation guard retracted")
        return _SOFT if f > lim.force_soft else _RUNNING
