"""From a tool twist to safe joint velocities: damped least squares and the joint-space clamps.

docs/control.md#from-tool-twist-to-joint-velocities and docs/control.md#safety-layer (features
4–9). The twist ``ẋ = [v; ω]`` is at the TRF origin in TRF axes, so the Jacobian is dentical's
``frame="tool"`` one (:func:`dentical.kinematics.jacobian.fk_and_jacobian`), 6×n, linear rows in
m/rad, angular rows in rad/rad.

Damped least squares (docs/control.md#damped-least-squares)::

    q̇ = Jᵀ·(J·Jᵀ + λ²·I)⁻¹·ẋ

computed on the length-scaled problem (linear rows and the linear twist divided by
L = :data:`~dentical.kinematics.jacobian.CHARACTERISTIC_LENGTH` = 0.1 m, as
``dentical jacobian`` does), so that λ is dimensionless and weighs 1 mm/s like 0.01 rad/s
whatever the units. The schedule (:func:`damping_for`) is Nakamura's::

    λ = 0                                    for σ_min ≥ σ₀
    λ² = λ_max²·(1 − (σ_min/σ₀)²)            below

with σ_min the smallest singular value of the scaled Jacobian and the defaults σ₀ = 0.05,
λ_max = 0.05. Why: with the Meca500 and a 120 mm tool σ_min ≈ 0.0049 per degree of θ5 near the
wrist singularity, so σ₀ = 0.05 starts damping about 10° from it (the 25th percentile of σ_min
over the joint space is ≈ 0.055, the median ≈ 0.12, so three quarters of the workspace is
undamped). λ_max = σ₀ makes ``σ_min² + λ² = σ₀²`` below σ₀, so the gain along the weakest
direction, ``σ/(σ² + λ²)``, falls linearly from its undamped value 1/σ₀ at the threshold to 0 at
the singularity; every direction's gain is then at most 1/σ₀ = 20 everywhere:
``‖q̇‖ ≤ ‖ẋ_scaled‖/σ₀``, i.e. at most 1 rad/s of joint speed per 5 mm/s (or 0.05 rad/s) of
twist, even exactly at the singularity. The velocity clamp below bounds the rest.

:class:`VelocityMapper` runs, per tick, in this order (each stage only removes speed, so a later
stage cannot undo an earlier bound):

1. **twist clamp** (optional, feature 4): the whole twist scaled so every axis is within its
   limit, keeping its direction;
2. **workspace box** (optional, feature 9) on the twist: the tip velocity in the base frame
   ``R_base_tool·v``; a component that would carry the predicted tip ``p + v·dt`` out through a
   face is cut to land on the face (0 once there), then rotated back to TRF axes;
3. **DLS** (feature 7) on the scaled 6×n Jacobian: its singular values give σ_min and λ; then
   an LU solve when undamped (the plain inverse), a Cholesky solve of ``(J·Jᵀ + λ²·I)·y = ẋ``
   when damped;
4. **joint-velocity clamp** (feature 5): the whole q̇ scaled so that ``|q̇_i| ≤ q̇max_i``
   (default 50 % of the ``MoveJointsVel`` limits ``robot.vmax``): the direction is kept;
5. **acceleration limit** (feature 6): the change from the previous command scaled (uniformly,
   keeping its direction) so that ``|Δq̇_i| ≤ q̈max_i·dt``; the result lies between two commands
   that satisfy stage 4, so it does too;
6. **soft joint limits** (feature 8): within ``margin`` of a limit the speed *toward* it is
   scaled by (distance to the limit)/margin, 0 at and beyond it; away from it is free;
7. **workspace box** again, on the final q̇: the tip velocity predicted with the tool
   Jacobian's linear rows, ``R_base_tool·J_lin·q̇``; if it would leave the box, the whole q̇ is
   scaled down so that the predicted tip lands on the face. This catches what stages 3–6 changed.

Stages 6 and 7 take precedence over the acceleration limit (the robot's own halt at a joint
limit, or the tool leaving the box, is worse than a hard deceleration); the flags say when any
stage acted. A non-finite q̇ (NaN or inf from a NaN input) becomes zero with ``invalid`` set:
failing to "stopped" (docs/control.md#watchdogs).

The per-tick path uses plain floats except for the 6×6 linear algebra, which calls LAPACK
(``gesdd`` for the singular values, ``gesv`` or ``posv`` for the solve) through scipy's thin
wrappers: about a third of the cost of ``numpy.linalg.svd`` and ``solve``, whose per-call
overhead dominates at this size. Units: rad, rad/s, rad/s², m, m/s, s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from dentical.errors import InputError
from dentical.io.units import DEG
from dentical.kinematics.jacobian import CHARACTERISTIC_LENGTH
from dentical.kinematics.robot import SerialRobot

__all__ = [
    "LAMBDA_MAX",
    "SIGMA_0",
    "MapperParams",
    "VelocityFlags",
    "VelocityMapper",
    "damping_for",
    "dls_joint_velocities",
]

#: σ_min (length-scaled, dimensionless) below which damping starts: ≈ 10° from the wrist
#: singularity of the Meca500 with a 120 mm tool (module notes)
SIGMA_0 = 0.05
#: damping at σ_min = 0 (dimensionless); equal to σ₀, it bounds the DLS gain by 1/σ₀ everywhere
LAMBDA_MAX = 0.05
#: default fraction of robot.vmax the joint-velocity clamp allows
SPEED_FACTOR = 0.5
#: default time to reach the clamped speed from rest (s): the acceleration limit is
#: q̈max = q̇max/RAMP_TIME, i.e. 13–44 rad/s² for the Meca500 at 50 % speed; slower than a
#: force step, faster than the admittance's own 50 ms rise to 63 % of a small push
RAMP_TIME = 0.1
#: default soft-limit margin (rad): 5°, the low end of docs/control.md#safety-layer's 5–10°
MARGIN = 5.0 * DEG
#: a bound on the tool tip's speed (m/s), the Meca500's top Cartesian speed: within
#: TIP_SPEED_MAX·dt of a face of the workspace box the final box check runs; farther, no
#: command can reach a face within the tick, so it is skipped (most ticks)
TIP_SPEED_MAX = 1.0


def damping_for(sigma_min: float, sigma_0: float = SIGMA_0, lam_max: float = LAMBDA_MAX) -> float:
    """Damping λ for a smallest singular value (length-scaled Jacobian, dimensionless).

    Parameters
    ----------
    sigma_min : float
        Smallest singular value of ``diag(I/L, I)·J``.
    sigma_0 : float
        Threshold below which damping starts (default :data:`SIGMA_0`).
    lam_max : float
        Damping at σ_min = 0 (default :data:`LAMBDA_MAX`).

    Returns
    -------
    float
        ``0`` for σ_min ≥ σ₀, else ``λ_max·√(1 − (σ_min/σ₀)²)``: continuous, rising to λ_max.
    """
    if sigma_min >= sigma_0:
        return 0.0
    r = sigma_min / sigma_0
    return lam_max * math.sqrt(1.0 - r * r)


def dls_joint_velocities(
    J: np.ndarray,
    twist: np.ndarray,
    lam: float | np.ndarray,
    length: float = CHARACTERISTIC_LENGTH,
) -> np.ndarray:
    """Damped least-squares joint velocities ``q̇ = Jᵀ(JJᵀ + λ²I)⁻¹ẋ``, vectorised.

    Parameters
    ----------
    J : array_like, shape (..., 6, n)
        Geometric Jacobian, linear rows in m/rad, angular rows in rad/rad (SI).
    twist : array_like, shape (..., 6)
        ``[v; ω]`` in the Jacobian's frame and point (m/s, rad/s).
    lam : float or array_like, shape (...)
        Damping λ (dimensionless, for the length-scaled problem); 0 gives the plain
        (pseudo-)inverse and needs a full-rank J.
    length : float
        L (m): the linear rows of J and the linear twist are divided by it first, so that λ
        weighs them like the angular ones (default 0.1 m, as
        :func:`~dentical.kinematics.jacobian.singular_values`).
        ``length = 1`` gives the textbook formula on the SI Jacobian; with λ = 0 the result does
        not depend on L.

    Returns
    -------
    ndarray, shape (..., n)
        rad/s.
    """
    Js = np.array(J, dtype=float, copy=True)
    xs = np.array(twist, dtype=float, copy=True)
    Js[..., :3, :] /= length
    xs[..., :3] /= length
    lam2 = np.square(np.asarray(lam, dtype=float))[..., None, None]
    A = Js @ np.swapaxes(Js, -1, -2) + lam2 * np.eye(6)
    y = np.linalg.solve(A, xs[..., None])[..., 0]
    return np.einsum("...ji,...j->...i", Js, y)


def _floats(name: str, values, n: int | None = None) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in np.asarray(values, dtype=float).reshape(-1))
    except (TypeError, ValueError):
        raise InputError(f"velocity: {name} must be numbers, got {values!r}") from None
    if n is not None and len(out) != n:
        raise InputError(f"velocity: {name} must have {n} values, got {len(out)}")
    return out


@dataclass(frozen=True)
class MapperParams:
    """Limits of :class:`VelocityMapper` (SI), validated on construction.

    Attributes
    ----------
    qdot_max : tuple of n float
        Joint-speed clamp (rad/s), finite and > 0.
    qddot_max : tuple of n float
        Joint-acceleration limit (rad/s²), > 0 (inf: no limit).
    lower, upper : tuple of n float
        Joint limits (rad); ±inf for an unbounded joint.
    margin : float
        Soft-limit margin inside the limits (rad), ≥ 0.
    box : ((3 float), (3 float)) or None
        Workspace box ``(lo, hi)`` of the tool tip in the base frame (m), or None for none.
    twist_max : tuple of 6 float or None
        Twist clamp per TRF axis (m/s ×3, rad/s ×3), or None for none.
    sigma_0, lam_max : float
        DLS schedule (:func:`damping_for`).
    length : float
        Characteristic length of the scaling (m).
    """

    qdot_max: tuple[float, ...]
    qddot_max: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    margin: float = MARGIN
    box: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    twist_max: tuple[float, ...] | None = None
    sigma_0: float = SIGMA_0
    lam_max: float = LAMBDA_MAX
    length: float = CHARACTERISTIC_LENGTH

    def __post_init__(self):
        qd = _floats("qdot_max", self.qdot_max)
        n = len(qd)
        qdd = _floats("qddot_max", self.qddot_max, n)
        lo, hi = _floats("lower", self.lower, n), _floats("upper", self.upper, n)
        for i in range(n):
            if not 0.0 < qd[i] < math.inf:
                raise InputError(f"velocity: qdot_max of joint {i + 1} = {qd[i]!r} rad/s must be "
                                 "a finite number > 0")
            if not qdd[i] > 0.0:
                raise InputError(f"velocity: qddot_max of joint {i + 1} = {qdd[i]!r} rad/s² must "
                                 "be > 0")
            if not lo[i] < hi[i]:
                raise InputError(f"velocity: joint {i + 1} limits [{lo[i]!r}, {hi[i]!r}] rad are "
                                 "empty")
        margin = float(self.margin)
        if not 0.0 <= margin < math.inf:
            raise InputError(f"velocity: margin = {margin!r} rad must be a finite number ≥ 0")
        for i in range(n):
            if 2.0 * margin >= hi[i] - lo[i]:
                raise InputError(f"velocity: margin = {margin:g} rad leaves no range on joint "
                                 f"{i + 1} ([{lo[i]:g}, {hi[i]:g}] rad)")
        box = self.box
        if box is not None:
            if len(box) != 2:
                raise InputError("velocity: box must be (lo, hi), two points of 3 numbers (m)")
            blo, bhi = _floats("box lo", box[0], 3), _floats("box hi", box[1], 3)
            for i, axis in enumerate("xyz"):
                if not (math.isfinite(blo[i]) and math.isfinite(bhi[i]) and blo[i] < bhi[i]):
                    raise InputError(f"velocity: box {axis} range [{blo[i]!r}, {bhi[i]!r}] m must "
                                     "be finite with lo < hi")
            box = (blo, bhi)
        tmax = self.twist_max
        if tmax is not None:
            tmax = _floats("twist_max", tmax, 6)
            if not all(0.0 < v for v in tmax):
                raise InputError(f"velocity: twist_max = {tmax!r} must be > 0 on every axis")
        for name in ("sigma_0", "lam_max", "length"):
            v = float(getattr(self, name))
            if not (0.0 <= v < math.inf if name == "lam_max" else 0.0 < v < math.inf):
                raise InputError(f"velocity: {name} = {v!r} must be a finite number "
                                 f"{'≥' if name == 'lam_max' else '>'} 0")
            object.__setattr__(self, name, v)
        for name, v in (("qdot_max", qd), ("qddot_max", qdd), ("lower", lo), ("upper", hi),
                        ("margin", margin), ("box", box), ("twist_max", tmax)):
            object.__setattr__(self, name, v)

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.qdot_max)

    @classmethod
    def for_robot(
        cls,
        robot: SerialRobot,
        speed_factor: float = SPEED_FACTOR,
        ramp_time: float = RAMP_TIME,
        margin: float = MARGIN,
        box=None,
        twist_max=None,
        sigma_0: float = SIGMA_0,
        lam_max: float = LAMBDA_MAX,
    ) -> MapperParams:
        """Limits derived from a robot model.

        Parameters
        ----------
        robot : SerialRobot
            Its ``vmax`` (rad/s, the ``MoveJointsVel`` limits) and joint limits (rad).
        speed_factor : float
            Fraction of ``vmax`` allowed, in (0, 1]; default 0.5.
        ramp_time : float
            Acceleration limit as ``q̈max = q̇max/ramp_time`` (s); default 0.1 s.
        margin : float
            Soft-limit margin (rad); default 5°.
        box, twist_max, sigma_0, lam_max
            As the attributes.
        """
        sf = float(speed_factor)
        if not 0.0 < sf <= 1.0:
            raise InputError(f"velocity: speed_factor = {sf!r} must lie in (0, 1]")
        rt = float(ramp_time)
        if not 0.0 < rt < math.inf:
            raise InputError(f"velocity: ramp_time = {rt!r} s must be a finite number > 0")
        vmax = np.asarray(robot.vmax, dtype=float)
        if not np.all(np.isfinite(vmax)):
            raise InputError(f"velocity: robot {robot.name!r} has joints without a speed limit; "
                             "give qdot_max explicitly")
        qd = sf * vmax
        return cls(qdot_max=tuple(qd), qddot_max=tuple(qd / rt), lower=tuple(robot.lower),
                   upper=tuple(robot.upper), margin=margin, box=box, twist_max=twist_max,
                   sigma_0=sigma_0, lam_max=lam_max)


class VelocityFlags(NamedTuple):
    """Which stages of :class:`VelocityMapper` acted on one tick, and the DLS figures (for the log).

    Attributes
    ----------
    twist, box, damped, velocity, accel, joint_limit, invalid : bool
        Twist clamp; workspace box (either stage); λ > 0; joint-velocity clamp; acceleration
        limit; soft joint limit; non-finite result replaced by zero.
    sigma_min : float
        Smallest singular value of the length-scaled Jacobian.
    lam : float
        Damping used.
    """

    twist: bool
    box: bool
    damped: bool
    velocity: bool
    accel: bool
    joint_limit: bool
    invalid: bool
    sigma_min: float
    lam: float


def _lapack():
    """The three LAPACK calls of the mapper, cheap per call (≈ 1 µs for a 6×6 solve).

    numpy's own gufuncs (``numpy.linalg._umath_linalg``) when present: ``numpy.linalg.solve``
    wraps the same call in ≈ 4 µs of Python, and scipy.linalg's wrappers would cost the command
    ≈ 0.2 s of import. The public numpy functions are the fallback.
    """
    try:
        from numpy.linalg import _umath_linalg as U

        solve1 = U.solve1
    except (ImportError, AttributeError):  # pragma: no cover - another numpy
        solve1 = np.linalg.solve

    try:
        svd = U.svd  # the singular values alone, without numpy.linalg.svd's ≈ 4 µs of Python
    except (NameError, AttributeError):  # pragma: no cover - another numpy
        def svd(a):
            return np.linalg.svd(a, compute_uv=False)

    def gesdd(a, compute_uv=0):
        return None, svd(a), None, 0

    # no errstate here: it costs more than the solve. Both systems are regular by construction
    # (J only undamped above σ₀; J·Jᵀ + λ²·I positive definite), so only a non-finite J can
    # fail, and its NaNs reach step()'s final check

    def gesv(a, b):
        return None, None, solve1(a, b), 0

    def posv(a, b):
        return None, solve1(a, b), 0

    return gesdd, gesv, posv


class VelocityMapper:
    """Per-tick tool twist → joint velocities with every clamp (order in the module notes).

    Parameters
    ----------
    params : MapperParams
        E.g. ``MapperParams.for_robot(meca500_r3(), box=((0.1, -0.1, 0.0), (0.3, 0.1, 0.3)))``.

    Notes
    -----
    State: the previous command (rad/s), which the acceleration limit works against; zero at
    construction and after :meth:`reset` (the robot at rest). When a stage cannot compute a
    result (a non-finite J, or an arm with fewer than 6 joints and λ = 0, where J·Jᵀ is
    singular) the command is zero with ``invalid`` set, and the previous command becomes zero.
    """

    __slots__ = ("params", "_prev", "_scale_rows", "_inv_len", "_gesdd", "_gesv", "_posv", "_amax",
                 "_qmax", "_smin", "_age", "_n")

    #: σ_min is taken from a fresh SVD every this many ticks, and at once when it is near σ₀:
    #: it changes slowly with q (a few ms to move noticeably at admittance speeds), and the
    #: SVD is a third of the step's cost
    SVD_EVERY = 10

    def __init__(self, params: MapperParams):
        self._gesdd, self._gesv, self._posv = _lapack()
        self.params = params
        n = params.n
        self._prev = (0.0,) * n
        self._inv_len = 1.0 / params.length
        self._scale_rows = np.array([[self._inv_len]] * 3 + [[1.0]] * 3)
        self._qmax = params.qdot_max
        self._n = n
        self._amax = params.qddot_max
        self._smin = 0.0
        self._age = self.SVD_EVERY

    @property
    def previous(self) -> tuple[float, ...]:
        """The last command (rad/s)."""
        return self._prev

    def reset(self) -> None:
        """Forget the previous command (the robot is at rest)."""
        self._prev = (0.0,) * self.params.n
        self._age = self.SVD_EVERY

    def _dls(self, J: np.ndarray, tw: Sequence[float]) -> tuple[list[float], float, float] | None:
        """q̇ (list, rad/s), σ_min and λ for the scaled problem; None if LAPACK fails (non-finite J)."""
        p = self.params
        # singular values only (half the cost of a full SVD), of the length-scaled J, refreshed
        # every SVD_EVERY ticks or at once within 2σ₀ of a singularity, then one linear solve
        self._age += 1
        if self._age >= self.SVD_EVERY or self._smin < 2.0 * p.sigma_0:
            _, s, _, info = self._gesdd(J * self._scale_rows, compute_uv=0)
            if info != 0:
                return None
            self._smin, self._age = float(s[-1]), 0
        smin = self._smin
        lam = damping_for(smin, p.sigma_0, p.lam_max)
        if lam == 0.0 and J.shape[1] == 6:
            # undamped (σ_min ≥ σ₀ > 0, so J is invertible): the plain inverse, by LU; scaling
            # rows of J and ẋ alike leaves J⁻¹ẋ as it is, so the unscaled system is solved
            _, _, x, info = self._gesv(J, np.array(tw, dtype=float))
            if info != 0:
                return None
            return x.tolist(), smin, lam
        Js = J * self._scale_rows
        k = self._inv_len
        xs = np.array((tw[0] * k, tw[1] * k, tw[2] * k, tw[3], tw[4], tw[5]))
        # damped, or not square: the normal equations of DLS, (Js·Jsᵀ + λ²·I)·y = ẋs, q̇ = Jsᵀ·y
        A = Js @ Js.T
        A.flat[::7] += lam * lam
        _, y, info = self._posv(A, xs)
        if info != 0:
            return None
        return (y @ Js).tolist(), smin, lam

    def step(
        self,
        q: Sequence[float],
        J_tool: np.ndarray,
        twist_tool: Sequence[float],
        dt: float,
        T_base_tool: np.ndarray | None = None,
    ) -> tuple[tuple[float, ...], VelocityFlags]:
        """Joint velocities for one tick.

        Parameters
        ----------
        q : sequence of n float
            Joint angles (rad).
        J_tool : ndarray, shape (6, n)
            Geometric Jacobian at the TRF origin in TRF axes (``frame="tool"``), m/rad, rad/rad.
        twist_tool : sequence of 6 float
            Desired ``[v; ω]`` of the tool tip in TRF axes (m/s, rad/s).
        dt : float
            Tick length (s), > 0.
        T_base_tool : ndarray, shape (4, 4), optional
            Tool frame in the base frame (m); required when the params have a box.

        Returns
        -------
        qdot : tuple of n float
            Joint velocities (rad/s).
        flags : VelocityFlags
        """
        if not 0.0 < dt < math.inf:
            raise InputError(f"velocity: dt = {dt!r} s must be a positive, finite time step")
        p = self.params
        n = self._n
        f_twist = f_box = f_vel = f_acc = f_lim = f_inv = False
        tw = tuple(twist_tool)

        # 1. twist clamp: one scale for all axes keeps the direction. Each stage below finds
        # the axis most over its limit with one comprehension (the common case: none is) and
        # scales by that axis's limit / value
        tmax = p.twist_max
        if tmax is not None:
            ratio = [(v if v >= 0.0 else -v) / m for v, m in zip(tw, tmax)]
            worst = max(ratio)
            if worst > 1.0:
                k = ratio.index(worst)
                s = tmax[k] / abs(tw[k])
                tw = tuple([v * s for v in tw])
                f_twist = True

        # 2. workspace box on the twist, in the base frame
        box = p.box
        if box is not None:
            if T_base_tool is None:
                raise InputError("velocity: the workspace box needs T_base_tool")
            Tf = T_base_tool.ravel().tolist() if isinstance(T_base_tool, np.ndarray) else \
                [float(x) for row in T_base_tool for x in row]
            r00, r01, r02, px, r10, r11, r12, py, r20, r21, r22, pz = Tf[:12]
            pos = (px, py, pz)
            vt0, vt1, vt2 = tw[0], tw[1], tw[2]
            vb = [r00 * vt0 + r01 * vt1 + r02 * vt2,
                  r10 * vt0 + r11 * vt1 + r12 * vt2,
                  r20 * vt0 + r21 * vt1 + r22 * vt2]
            cut = False
            for i in range(3):
                v = vb[i]
                if v > 0.0:
                    room = (box[1][i] - pos[i]) / dt
                    if v > room:
                        vb[i] = room if room > 0.0 else 0.0
                        cut = True
                elif v < 0.0:
                    room = (box[0][i] - pos[i]) / dt
                    if v < room:
                        vb[i] = room if room < 0.0 else 0.0
                        cut = True
            if cut:
                b0, b1, b2 = vb  # back to TRF axes: Rᵀ·v
                tw = (r00 * b0 + r10 * b1 + r20 * b2, r01 * b0 + r11 * b1 + r21 * b2,
                      r02 * b0 + r12 * b1 + r22 * b2, tw[3], tw[4], tw[5])
                f_box = True

        # 3. damped least squares
        J = J_tool if isinstance(J_tool, np.ndarray) else np.asarray(J_tool, dtype=float)
        res = self._dls(J, tw)
        if res is None:
            nan = math.nan
            self._prev = (0.0,) * n
            return self._prev, VelocityFlags(f_twist, f_box, False, False, False, False, True, nan, nan)
        qd, smin, lam = res

        # 4. joint-velocity clamp, uniform
        qmax = self._qmax
        ratio = [(v if v >= 0.0 else -v) / m for v, m in zip(qd, qmax)]
        worst = max(ratio)
        if worst > 1.0:
            k = ratio.index(worst)
            s = qmax[k] / abs(qd[k])
            qd = [v * s for v in qd]
            f_vel = True

        # 5. acceleration limit against the previous command, uniform on the change
        prev, amax = self._prev, self._amax
        ratio = [(v - v0 if v >= v0 else v0 - v) / a for v, v0, a in zip(qd, prev, amax)]
        worst = max(ratio)
        if worst > dt:
            k = ratio.index(worst)
            s = amax[k] * dt / abs(qd[k] - prev[k])
            qd = [v0 + s * (v - v0) for v, v0 in zip(qd, prev)]
            f_acc = True

        # 6. soft joint limits: only the speed toward a near limit is reduced
        qv = q.tolist() if isinstance(q, np.ndarray) else q
        margin = p.margin
        for i in range(n):
            v = qd[i]
            if v > 0.0:
                d = p.upper[i] - qv[i]
            elif v < 0.0:
                d = qv[i] - p.lower[i]
            else:
                continue
            if d <= 0.0:  # at or beyond the limit: nothing further out
                qd[i] = 0.0
                f_lim = True
            elif d < margin:
                qd[i] = v * d / margin
                f_lim = True

        # 7. workspace box on the final command, predicted with the Jacobian's linear rows
        # (skipped farther than TIP_SPEED_MAX·dt from every face: no command gets there)
        near = TIP_SPEED_MAX * dt
        if box is not None and (px - box[0][0] < near or py - box[0][1] < near
                                or pz - box[0][2] < near or box[1][0] - px < near
                                or box[1][1] - py < near or box[1][2] - pz < near):
            Jl = J[:3].tolist()
            vt = [sum([a * b for a, b in zip(row, qd)]) for row in Jl]
            vb = [r00 * vt[0] + r01 * vt[1] + r02 * vt[2],
                  r10 * vt[0] + r11 * vt[1] + r12 * vt[2],
                  r20 * vt[0] + r21 * vt[1] + r22 * vt[2]]
            s = 1.0
            for i in range(3):
                v = vb[i]
                if v > 0.0:
                    room = (box[1][i] - pos[i]) / dt
                elif v < 0.0:
                    room = (box[0][i] - pos[i]) / dt
                else:
                    continue
                # v and room share a sign when the face is ahead; otherwise the tip is at or
                # beyond it and moving out: stop
                r = room / v
                if r < s:
                    s = r if r > 0.0 else 0.0
            if s < 1.0:
                qd = [v * s for v in qd]
                f_box = True

        total = sum(qd)
        if total - total != 0.0:  # NaN or inf anywhere: fail to stopped
            qd = [0.0] * n
            f_inv = True
        out = tuple(qd)
        self._prev = out
        return out, VelocityFlags(f_twist, f_box, lam > 0.0, f_vel, f_acc, f_lim, f_inv, smin, lam)
