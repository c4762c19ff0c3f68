"""The operator's hand for dragging: a spring-damper pulling the tool tip toward a moving target.

docs/simulation.md#operators-hand: the force applied to the tool (base frame) is

``F = K·(p_target − p_tip) + D·(v_target − v_tip)``, saturated at ``max_force`` (its norm),

which mirrors the design document's §6.2 experiment (a Stewart platform moving a target, tracked
with PhaseSpace markers, the robot compared with it). The default target is a slow Lissajous
figure around the start: one sine per base axis, amplitudes 20, 20 and 10 mm at 0.13, 0.21 and
0.17 Hz (inside the 10–30 mm and 0.1–0.3 Hz of a hand's slow guiding motion), with phases drawn
from the generator, faded in over the first second so that the target starts at the tip with
zero velocity. Any other trajectory can be passed as a function.

Defaults and where they come from:

* K = 300 N/m and D = 10 N·s/m: the middle of the range reported for a relaxed human hand
  holding a posture (a few hundred N/m and 5–20 N·s/m; Mussa-Ivaldi et al. 1985, Tsuji et al.
  1995). They are scenario parameters, not rig measurements.
* ``max_force`` = 10 N: an operator guiding a handpiece gently; it also keeps a large tracking
  error from turning into an unrealistic pull.
* An optional rotational spring, ``torque = K_rot·θ·k`` (θ·k the rotation vector from the tool's
  orientation to the target orientation, base frame), saturated at ``max_torque``; off by
  default (K_rot = 0).

Per-tick cost: plain floats (6 sines and cosines and some arithmetic). Units: m, m/s, N, N·m, s.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from dentical.errors import InputError
from dentical.kinematics.rotations import flat_rotation
from dentical.sim._checks import check, check_vec, generator

__all__ = ["HandParams", "SimHand", "Trajectory"]

#: a target trajectory: time (s) → (position (3,), velocity (3,)) in the base frame (m, m/s)
Trajectory = Callable[[float], tuple[Sequence[float], Sequence[float]]]


@dataclass(frozen=True)
class HandParams:
    """Parameters of the simulated hand (SI).

    Attributes
    ----------
    stiffness : float
        K (N/m); default 300.
    damping : float
        D (N·s/m); default 10.
    max_force : float
        Saturation of the force's norm (N); default 10.
    amplitude : tuple of 3 float
        Target amplitude per base axis (m); default (0.020, 0.020, 0.010).
    frequency : tuple of 3 float
        Target frequency per base axis (Hz); default (0.13, 0.21, 0.17).
    fade_in : float
        The oscillation grows from 0 to full amplitude over this time (s), with a smooth step, so
        that the target starts at the origin at rest; default 1 s.
    rot_stiffness : float
        Rotational spring (N·m/rad); default 0 (off).
    max_torque : float
        Saturation of the torque's norm (N·m); default 0.05.
    """

    stiffness: float = 300.0
    damping: float = 10.0
    max_force: float = 10.0
    amplitude: tuple[float, float, float] = (0.020, 0.020, 0.010)
    frequency: tuple[float, float, float] = (0.13, 0.21, 0.17)
    fade_in: float = 1.0
    rot_stiffness: float = 0.0
    max_torque: float = 0.05

    def __post_init__(self) -> None:
        check("stiffness", self.stiffness, 0.0, 1e5, "N/m")
        check("damping", self.damping, 0.0, 1e4, "N*s/m")
        check("max_force", self.max_force, 0.0, 200.0, "N", open_lo=True)
        check_vec("amplitude", self.amplitude, 3, 0.0, 0.5, "m")
        check_vec("frequency", self.frequency, 3, 0.0, 10.0, "Hz")
        check("fade_in", self.fade_in, 0.0, 60.0, "s")
        check("rot_stiffness", self.rot_stiffness, 0.0, 100.0, "N*m/rad")
        check("max_torque", self.max_torque, 0.0, 10.0, "N*m", open_lo=True)


class SimHand:
    """The operator's hand: spring-damper force toward a moving target.

    Parameters
    ----------
    params : HandParams, optional
        Defaults if omitted.
    rng : numpy.random.Generator, optional
        Draws the three phases of the default target (uniform in [0, 2π)); without it the
        phases are 0.
    origin : array_like, shape (3,), optional
        Centre of the default target and its position at t = 0 (m, base frame); usually the tip's
        start position. Zeros if omitted.
    trajectory : callable, optional
        ``t → (p_target, v_target)`` in the base frame (m, m/s), replacing the default figure.
    orientation : array_like, shape (3, 3), optional
        Target orientation of the tool for the rotational spring; if omitted it is the first
        ``R_tool`` passed to :meth:`wrench_base`.

    Attributes
    ----------
    held : bool
        While False the hand has let go and applies nothing.
    phases : tuple of 3 float
        Phases of the default target (rad).
    """

    def __init__(self, params: HandParams | None = None, rng: np.random.Generator | None = None,
                 origin=None, trajectory: Trajectory | None = None, orientation=None) -> None:
        self.params = p = params if params is not None else HandParams()
        rng = generator(rng, default_seed=None)
        o = (0.0, 0.0, 0.0) if origin is None else tuple(np.asarray(origin, float).reshape(3).tolist())
        if not all(math.isfinite(x) for x in o):
            raise InputError(f"origin {o!r} is not finite")
        self.origin = o
        self.phases = (0.0, 0.0, 0.0) if rng is None else tuple(rng.uniform(0.0, 2 * math.pi, 3).tolist())
        self._omega = tuple(2 * math.pi * f for f in p.frequency)
        self._traj = trajectory
        self._R_target = None if orientation is None else list(flat_rotation(orientation))
        self.held = True
        #: target position (m) of the last :meth:`wrench_base` call, for the run's ground truth
        self.last_target = o

    def target(self, t: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Target position (m) and velocity (m/s) at time ``t`` (s), base frame."""
        if self._traj is not None:
            pt, vt = self._traj(t)
            return tuple(pt), tuple(vt)  # type: ignore[return-value]
        T = self.params.fade_in
        if T > 0.0 and t < T:
            u = t / T if t > 0.0 else 0.0
            r, dr = u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / T  # smooth step and its rate
        else:
            r, dr = 1.0, 0.0
        pos, vel = [], []
        for o, A, w, ph in zip(self.origin, self.params.amplitude, self._omega, self.phases):
            s, c = math.sin(w * t + ph), math.cos(w * t + ph)
            pos.append(o + r * A * s)
            vel.append(dr * A * s + r * A * w * c)
        return (pos[0], pos[1], pos[2]), (vel[0], vel[1], vel[2])

    def target_position(self, t: float) -> tuple[float, float, float]:
        """Target position (m) at time ``t`` (s), base frame."""
        return self.target(t)[0]

    def wrench_base(self, t: float, p_tip, v_tip, R_tool=None):
        """Force and moment the hand applies to the tool at its tip, base frame.

        Parameters
        ----------
        t : float
            Time (s).
        p_tip, v_tip : sequence of 3 float
            Tip position (m) and velocity (m/s), base frame.
        R_tool : array_like, shape (3, 3), or 9 floats row-major, optional
            Tool orientation in the base; needed only for the rotational spring.

        Returns
        -------
        force_base : tuple of 3 float
            N; its norm is at most ``max_force``.
        torque_base : tuple of 3 float
            N·m about the tip; zero without ``R_tool`` or with ``rot_stiffness`` = 0.
        """
        zero = (0.0, 0.0, 0.0)
        if not self.held:
            self.last_target = self.target(t)[0]
            return zero, zero
        p = self.params
        pt, (ux, uy, uz) = self.target(t)
        self.last_target = pt
        tx, ty, tz = pt
        px, py, pz = p_tip.tolist() if isinstance(p_tip, np.ndarray) else p_tip
        vx, vy, vz = v_tip.tolist() if isinstance(v_tip, np.ndarray) else v_tip
        K, D = p.stiffness, p.damping
        fx = K * (tx - px) + D * (ux - vx)
        fy = K * (ty - py) + D * (uy - vy)
        fz = K * (tz - pz) + D * (uz - vz)
        n = math.sqrt(fx * fx + fy * fy + fz * fz)
        if n > p.max_force:  # keep the direction, cap the magnitude
            k = p.max_force / n
            fx, fy, fz = fx * k, fy * k, fz * k
        torque = zero
        if R_tool is not None and p.rot_stiffness > 0.0:
            R = flat_rotation(R_tool)
            if self._R_target is None:
                self._R_target = R
            torque = self._torque(R)
        return (fx, fy, fz), torque

    def _torque(self, R: Sequence[float]) -> tuple[float, float, float]:
        """K_rot·(rotation vector of R_target·Rᵀ), saturated; base frame."""
        a0, a1, a2, a3, a4, a5, a6, a7, a8 = self._R_target
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = R
        # E = R_target·Rᵀ (row-major), E_ij = row i of R_target · row j of R; only the entries
        # the rotation vector needs
        e01 = a0 * r3 + a1 * r4 + a2 * r5
        e02 = a0 * r6 + a1 * r7 + a2 * r8
        e10 = a3 * r0 + a4 * r1 + a5 * r2
        e12 = a3 * r6 + a4 * r7 + a5 * r8
        e20 = a6 * r0 + a7 * r1 + a8 * r2
        e21 = a6 * r3 + a7 * r4 + a8 * r5
        trace = (a0 * r0 + a1 * r1 + a2 * r2) + (a3 * r3 + a4 * r4 + a5 * r5) + (a6 * r6 + a7 * r7 + a8 * r8)
        sx = 0.5 * (e21 - e12)  # sin θ · axis, from the skew part
        sy = 0.5 * (e02 - e20)
        sz = 0.5 * (e10 - e01)
        s = math.sqrt(sx * sx + sy * sy + sz * sz)
        c = 0.5 * (trace - 1.0)
        theta = math.atan2(s, c)
        k = self.params.rot_stiffness * (theta / s if s > 1e-12 else 1.0)
        mx, my, mz = k * sx, k * sy, k * sz
        n = math.sqrt(mx * mx + my * my + mz * mz)
        if n > self.params.max_torque:
            g = self.params.max_torque / n
            mx, my, mz = mx * g, my * g, mz * g
        return (mx, my, mz)

