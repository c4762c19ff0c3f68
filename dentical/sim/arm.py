"""Simulated Meca500 joint-velocity tracking, as ``MoveJointsVel`` behaves (docs/simulation.md#arm).

What the plant reproduces (docs/simulation.md#arm, docs/devices.md#velocity-commands-and-the-watchdog):

* **Tracking.** Each joint's velocity follows the commanded q̇ through a first-order lag of time
  constant τ (default 30 ms, inside the 20–50 ms the simulator page asks for), with the change
  of velocity per step capped by an acceleration limit. Small commands (the admittance loop's)
  see the lag; large steps see the cap.
* **Watchdog.** A command holds until the velocity timeout (``SetVelTimeout``, default 0.05 s)
  has passed without a new one; then the arm decelerates to rest at a constant deceleration.
* **Joint limits.** The arm slows down so as to stop *at* a limit (less an optional margin) and
  never moves past it, the way ``MoveJointsVel`` halts short of the limits instead of faulting.
  There is no singularity fault: this is a joint-space plant.
* **Errors.** :meth:`SimArm.inject_error` puts the arm in error: it stops like after a timeout
  and refuses commands until :meth:`SimArm.reset_error`.
* **Commands above the joint speed limits** are clamped to ``robot.vmax`` joint by joint.

Not here: the 1–3 ms timing jitter, the text protocol and the real-time data messages are the
backend's (it calls :meth:`SimArm.command` when a command is handled and :meth:`SimArm.step` with
its own, jittered, time steps). The arm is deterministic; it draws no random numbers.

Per-tick cost: plain Python floats over the joints (numpy's per-call overhead on 6-element
arrays would cost more than the arithmetic). Units: rad, rad/s, rad/s², s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dentical.errors import InputError
from dentical.kinematics.robot import SerialRobot
from dentical.sim._checks import check

__all__ = ["ArmParams", "SimArm"]

#: ``SetVelTimeout`` accepts 0.001–1 s (docs/devices.md#velocity-commands-and-the-watchdog)
VEL_TIMEOUT_RANGE = (0.001, 1.0)


@dataclass(frozen=True)
class ArmParams:
    """Parameters of the simulated arm (SI).

    Attributes
    ----------
    tau : float
        Time constant of the velocity lag (s); 0 leaves only the acceleration cap. Default
        0.030 s, the middle of the 20–50 ms of docs/simulation.md#arm.
    accel_max : float or tuple of float
        Acceleration cap per joint (rad/s²), one value for all joints or one per joint. Default
        20 rad/s² (≈ 1150 °/s²): an assumption, not a Mecademic figure; it makes a full-speed
        step on joint 1 (2.6 rad/s) take ≈ 0.13 s, while admittance-sized commands
        (≲ 0.5 rad/s) stay in the first-order regime.
    stop_decel : float
        Deceleration (rad/s²) after the velocity timeout and after an error. Default 20 rad/s².
    vel_timeout : float
        Velocity timeout (s), as ``SetVelTimeout``: 0.001–1 s, default 0.05 s.
    limit_margin : float
        The arm stops this far (rad) inside ``robot.lower``/``robot.upper``. Default 0: it stops
        at the limit.
    """

    tau: float = 0.030
    accel_max: float | tuple[float, ...] = 20.0
    stop_decel: float = 20.0
    vel_timeout: float = 0.05
    limit_margin: float = 0.0

    def __post_init__(self) -> None:
        check("tau", self.tau, 0.0, 1.0, "s")
        acc = self.accel_max if isinstance(self.accel_max, Sequence) else (self.accel_max,)
        if len(acc) == 0:
            raise InputError("accel_max: give one value or one per joint, got none")
        for a in acc:
            check("accel_max", a, 0.0, 1e4, "rad/s^2", open_lo=True)
        check("stop_decel", self.stop_decel, 0.0, 1e4, "rad/s^2", open_lo=True)
        check("vel_timeout", self.vel_timeout, *VEL_TIMEOUT_RANGE, "s")
        check("limit_margin", self.limit_margin, 0.0, 0.5, "rad")


class SimArm:
    """A joint-velocity-controlled arm: first-order lag, acceleration cap, watchdog, soft limits.

    Parameters
    ----------
    robot : SerialRobot
        Supplies the joint count, the limits ``lower``/``upper`` (rad) and ``vmax`` (rad/s).
    params : ArmParams, optional
        Defaults if omitted.
    rng : numpy.random.Generator, optional
        Accepted for a constructor uniform with the other plants; the arm is deterministic and
        does not use it (timing jitter belongs to the backend).
    q0 : array_like, shape (n,), optional
        Initial joint angles (rad); zeros if omitted. Must lie within the limits less the margin.

    Raises
    ------
    dentical.errors.InputError
        ``q0`` of the wrong length, not finite, or outside the limits; ``accel_max`` with a
        number of values other than 1 or n.

    Notes
    -----
    One tick: call :meth:`command` whenever a velocity command is handled, and :meth:`step`
    once per simulation step with that step's duration. Both take the time ``t`` (s) on one
    clock; the watchdog compares them.
    """

    __slots__ = ("params", "_n", "_lo", "_hi", "_vmax", "_amax", "_q", "_v", "_cmd", "_t_cmd",
                 "_timeout", "_error")

    def __init__(self, robot: SerialRobot, params: ArmParams | None = None,
                 rng: np.random.Generator | None = None, q0=None) -> None:
        self.params = params if params is not None else ArmParams()
        n = robot.n
        self._n = n
        m = self.params.limit_margin
        self._lo = [float(x) + m for x in robot.lower]
        self._hi = [float(x) - m for x in robot.upper]
        self._vmax = [float(x) for x in robot.vmax]
        acc = self.params.accel_max
        acc = list(acc) if isinstance(acc, Sequence) else [acc] * n
        if len(acc) != n:
            raise InputError(f"accel_max: give one value or {n} (one per joint), got {len(acc)}")
        self._amax = [float(a) for a in acc]
        q = [0.0] * n if q0 is None else [float(x) for x in np.asarray(q0, dtype=float).reshape(-1)]
        if len(q) != n:
            raise InputError(f"q0: expected {n} joint angles, got {len(q)}")
        for i, (qi, lo, hi) in enumerate(zip(q, self._lo, self._hi)):
            if not (lo <= qi <= hi):
                raise InputError(f"q0: joint {i + 1} at {qi:g} rad is outside its limits "
                                 f"[{lo:g}, {hi:g}] rad (less the margin)")
        self._q = q
        self._v = [0.0] * n
        self._cmd = [0.0] * n
        self._t_cmd = -math.inf
        self._timeout = self.params.vel_timeout
        self._error: str | None = None

    # --- state ------------------------------------------------------------------------------

    @property
    def q(self) -> np.ndarray:
        """Joint angles (rad), shape (n,); a copy."""
        return np.array(self._q)

    @property
    def qdot(self) -> np.ndarray:
        """Actual joint velocities (rad/s), shape (n,); a copy."""
        return np.array(self._v)

    @property
    def commanded(self) -> np.ndarray:
        """The command being held (rad/s, after clamping to vmax), shape (n,)."""
        return np.array(self._cmd)

    @property
    def error(self) -> str | None:
        """The injected error message, or None when the arm is healthy."""
        return self._error

    @property
    def vel_timeout(self) -> float:
        """Velocity timeout in effect (s)."""
        return self._timeout

    def set_vel_timeout(self, seconds: float) -> None:
        """Change the velocity timeout, as ``SetVelTimeout`` (0.001–1 s)."""
        self._timeout = check("vel_timeout", seconds, *VEL_TIMEOUT_RANGE, "s")

    def holding(self, t: float) -> bool:
        """True if a command is in force at time ``t`` (s): no error and within the timeout."""
        return self._error is None and (t - self._t_cmd) < self._timeout

    # --- inputs -----------------------------------------------------------------------------

    def command(self, qdot, t: float) -> bool:
        """Accept a joint-velocity command, as ``MoveJointsVel``.

        Parameters
        ----------
        qdot : array_like, shape (n,)
            Joint velocities (rad/s); each is clamped to ±``robot.vmax``.
        t : float
            Time the command is handled (s).

        Returns
        -------
        bool
            False (command ignored) while the arm is in error.

        Raises
        ------
        dentical.errors.InputError
            Wrong length or a value that is not finite.
        """
        if self._error is not None:
            return False
        vals = qdot.tolist() if isinstance(qdot, np.ndarray) else list(qdot)
        if len(vals) != self._n:
            raise InputError(f"qdot: expected {self._n} joint velocities, got {len(vals)}")
        # one sum tells whether any value may be NaN or infinite (cheaper than a test per joint)
        if not math.isfinite(sum(vals)):
            for i, v in enumerate(vals):
                if not math.isfinite(v):
                    raise InputError(f"qdot: joint {i + 1} velocity {v!r} is not finite")
        self._cmd = [vm if v > vm else -vm if v < -vm else float(v) for v, vm in zip(vals, self._vmax)]
        self._t_cmd = float(t)
        return True

    def inject_error(self, message: str) -> None:
        """Put the arm in error (it stops at ``stop_decel`` and refuses commands)."""
        self._error = str(message)

    def reset_error(self) -> None:
        """Clear the error. The old command is dropped: the arm stays at rest until commanded."""
        self._error = None
        self._cmd = [0.0] * self._n
        self._t_cmd = -math.inf

    # --- dynamics ---------------------------------------------------------------------------

    def step(self, dt: float, t: float) -> None:
        """Advance the arm by ``dt`` seconds from time ``t``.

        Parameters
        ----------
        dt : float
            Step (s), > 0; the backend's actual (jittered) step.
        t : float
            Time at the start of the step (s), on the clock of :meth:`command`.
        """
        if not dt > 0.0:
            raise InputError(f"dt = {dt!r} s must be positive")
        q, v, lo, hi, amax = self._q, self._v, self._lo, self._hi, self._amax
        limit = self._limit
        if self.holding(t):
            tau = self.params.tau
            # exact factor of the first-order lag over dt (never oscillates, whatever dt)
            a = math.exp(-dt / tau) if tau > 0.0 else 0.0
            b, ib = 1.0 - a, tau * (1.0 - a)
            cmd = self._cmd
            for i in range(self._n):
                v0, vc = v[i], cmd[i]
                dv = (vc - v0) * b
                cap = amax[i] * dt
                if -cap <= dv <= cap:
                    v1 = v0 + dv
                    dq = vc * dt + (v0 - vc) * ib  # exact integral of the exponential approach
                else:
                    v1 = v0 + (cap if dv > 0.0 else -cap)
                    dq = 0.5 * (v0 + v1) * dt  # exact at constant acceleration
                qi = q[i]
                qn = qi + dq
                # the limit logic only where the joint could reach a limit within its braking
                # distance (v²/2a) or this step: the common case stays a few float operations
                ad = amax[i] * dt
                if v1 >= 0.0:
                    near = qn >= hi[i] or v1 * (v1 + ad) > 2.0 * amax[i] * (hi[i] - qi) - ad * ad
                else:
                    near = qn <= lo[i] or v1 * (v1 - ad) > 2.0 * amax[i] * (qi - lo[i]) - ad * ad
                if near:
                    q[i], v[i] = limit(qi, v1, dq, lo[i], hi[i], amax[i], dt)
                else:
                    q[i], v[i] = qn, v1
        else:
            dec = self.params.stop_decel
            for i in range(self._n):
                v0 = v[i]
                if v0 == 0.0:
                    continue
                if abs(v0) <= dec * dt:  # comes to rest within this step
                    v1, dq = 0.0, v0 * abs(v0) / (2.0 * dec)
                else:
                    v1 = v0 - math.copysign(dec * dt, v0)
                    dq = 0.5 * (v0 + v1) * dt
                q[i], v[i] = limit(q[i], v1, dq, lo[i], hi[i], amax[i], dt)

    @staticmethod
    def _limit(q: float, v1: float, dq: float, lo: float, hi: float, amax: float,
               dt: float) -> tuple[float, float]:
        """Apply a joint limit to one joint's step: brake so as to stop at it, never pass it."""
        ad = amax * dt
        braked = False
        if v1 > 0.0 and hi < math.inf:
            vstop = ad * _stop_steps((hi - q if hi > q else 0.0) / (ad * dt))
            if v1 >= vstop:
                v1, dq, braked = vstop, vstop * dt, True
        elif v1 < 0.0 and lo > -math.inf:
            vstop = ad * _stop_steps((q - lo if q > lo else 0.0) / (ad * dt))
            if -v1 >= vstop:
                v1, dq, braked = -vstop, -vstop * dt, True
        qn = q + dq
        # arriving at the limit: stop there; a braked joint reports its last (≤ a·dt) speed
        # for this step and rests on the next, so that no step changes speed by more than a·dt
        if qn >= hi:
            return (hi if q <= hi else q), (v1 if (v1 < 0.0 or braked) else 0.0)
        if qn <= lo:
            return (lo if q >= lo else q), (v1 if (v1 > 0.0 or braked) else 0.0)
        return qn, v1


def _stop_steps(room: float) -> float:
    """Largest speed, in units of a·dt, from which slowing by a·dt per step stops within ``room``.

    ``room`` is in units of a·dt². From a speed of m units (q advancing by the new speed times
    dt each step) a joint covers m + (m − 1) + … + (m − F) units, F = ⌊m⌋, before it rests: the
    inverse of that piecewise-linear sum. Unlike √(2·a·room), it needs no last step of more
    than a·dt, and the speed falls by exactly one unit per step down to rest at the limit.
    """
    F = math.floor((math.sqrt(1.0 + 8.0 * room) - 1.0) * 0.5)
    return F + (room - 0.5 * F * (F + 1)) / (F + 1)
