"""Admittance without a spring: per-axis mass-damper ``M·ẍ + B·ẋ = f`` in the tool frame.

docs/control.md#admittance-without-a-spring. Per TRF axis (x, y, z, θx, θy, θz) the compensated,
filtered wrench component f drives a velocity v with static gain 1/B and time constant
τ = M/B. Over one tick the force is held (it is one sensor sample), and the ODE
``M·v̇ = f − B·v`` is integrated exactly (docs/control.md#exact-discretisation)::

    a     = exp(−B·dt/M)
    v_k+1 = a·v_k + (1 − a)·f_k/B

so the step is stable and exact at the sample instants for every dt, including a jittering
measured dt. M = 0 is the pure damper of the real rig's logs (a = 0, v = f/B).

Sign (docs/control.md#sign-and-frame-on-the-real-rig): the wrench is the force applied *to*
the tool, and the tool moves *with* it, ``v = +f/B`` in steady state. With the opposite sign a
contact force would pull the robot into the obstacle — a runaway.

Axes that are not ``compliant`` are held at zero velocity (their coefficients are zero, so no
branch is needed per tick): e.g. tool z and θz while drilling.

Units: M in kg (translation) and kg·m² (rotation), B in N·s/m and N·m·s/rad, wrench in N and
N·m, twist in m/s and rad/s, dt in s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dentical.errors import InputError

__all__ = [
    "AXES",
    "DRAG",
    "DRILL",
    "Admittance",
    "AdmittanceParams",
    "discretise",
]

#: names of the six TRF axes, in twist/wrench order
AXES = ("x", "y", "z", "θx", "θy", "θz")
_UNITS_M = ("kg",) * 3 + ("kg·m²",) * 3
_UNITS_B = ("N·s/m",) * 3 + ("N·m·s/rad",) * 3


def _six(name: str, values: Sequence[float]) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError) as e:
        raise InputError(f"admittance: {name} must be 6 numbers, one per TRF axis: {e}") from None
    if len(out) != 6:
        raise InputError(f"admittance: {name} must be 6 numbers (x, y, z, θx, θy, θz), "
                         f"got {len(out)}")
    return out


@dataclass(frozen=True)
class AdmittanceParams:
    """Per-axis mass and damping in the TRF, and which axes are compliant.

    Attributes
    ----------
    M : tuple of 6 float
        Virtual mass (kg, kg, kg, kg·m², kg·m², kg·m²), finite and ≥ 0 (0: pure damper).
    B : tuple of 6 float
        Damping (N·s/m ×3, N·m·s/rad ×3), finite and > 0.
    compliant : tuple of 6 bool
        Axes that follow the law; the others are held at zero velocity.

    Raises
    ------
    dentical.errors.InputError
        A value that is not finite, M < 0 or B ≤ 0; the message names the axis.
    """

    M: tuple[float, ...]
    B: tuple[float, ...]
    compliant: tuple[bool, ...] = (True,) * 6

    def __post_init__(self):
        M, B = _six("M", self.M), _six("B", self.B)
        mask = tuple(bool(c) for c in self.compliant)
        if len(mask) != 6:
            raise InputError(f"admittance: compliant must be 6 flags, got {len(mask)}")
        for i, axis in enumerate(AXES):
            # M = 0 is allowed (docs/control.md#exact-discretisation): a pure damper
            if not 0.0 <= M[i] < math.inf:
                raise InputError(f"admittance: M on axis {axis} = {M[i]!r} {_UNITS_M[i]} must be "
                                 "a finite number ≥ 0")
            if not 0.0 < B[i] < math.inf:
                raise InputError(f"admittance: B on axis {axis} = {B[i]!r} {_UNITS_B[i]} must be "
                                 "a finite number > 0 (B = 0 is a free mass that keeps drifting)")
        object.__setattr__(self, "M", M)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "compliant", mask)

    @classmethod
    def from_time_constants(
        cls,
        B_lin: float,
        tau_lin: float,
        B_rot: float,
        tau_rot: float,
        compliant: Sequence[bool] = (True,) * 6,
    ) -> AdmittanceParams:
        """Params from a damping and a time constant τ = M/B for translation and rotation.

        Parameters
        ----------
        B_lin : float
            Translational damping (N·s/m), on x, y, z.
        tau_lin : float
            Translational time constant (s).
        B_rot : float
            Rotational damping (N·m·s/rad), on θx, θy, θz.
        tau_rot : float
            Rotational time constant (s).
        compliant : sequence of 6 bool
        """
        return cls(
            M=(B_lin * tau_lin,) * 3 + (B_rot * tau_rot,) * 3,
            B=(float(B_lin),) * 3 + (float(B_rot),) * 3,
            compliant=tuple(compliant),
        )

    @property
    def tau(self) -> tuple[float, ...]:
        """Time constants M/B per axis (s)."""
        return tuple(m / b for m, b in zip(self.M, self.B))


#: dragging: the middle of docs/control.md#starting-values — B = 100 N·s/m (a 5 N push moves the
#: tool at 50 mm/s), rotational B = 0.5 N·m·s/rad, τ = 50 ms on every axis (M = 5 kg,
#: 0.025 kg·m²); all six axes compliant.
DRAG = AdmittanceParams.from_time_constants(100.0, 0.050, 0.5, 0.050)

#: drilling self-alignment (docs/control.md#drilling-and-self-alignment): x, y, θx, θy compliant;
#: z (the peck law) and θz (the spindle) held. The stiff end of the starting ranges
#: (B = 150 N·s/m, 1 N·m·s/rad; τ = 50 ms) because the file is in contact with the canal wall,
#: where a lighter admittance is closer to contact instability; a 1 N lateral wall contact still
#: moves the tip at 6.7 mm/s toward the canal's axis.
DRILL = AdmittanceParams.from_time_constants(
    150.0, 0.050, 0.002, 0.050, compliant=(True, True, False, True, True, False)
)


def _coefficients(M: Sequence[float], B: Sequence[float], mask: Sequence[bool], dt: float):
    """Per-axis (a, g) with ``v ← a·v + g·f``: a = exp(−B·dt/M), g = (1 − a)/B; 0, 0 if held."""
    a_out, g_out = [], []
    for m, b, c in zip(M, B, mask):
        if not c:
            a_out.append(0.0)
            g_out.append(0.0)
        elif m == 0.0:
            a_out.append(0.0)
            g_out.append(1.0 / b)
        else:
            x = -b * dt / m
            a_out.append(math.exp(x))
            g_out.append(-math.expm1(x) / b)  # expm1: accurate when B·dt/M is tiny
    return tuple(a_out), tuple(g_out)


def discretise(params: AdmittanceParams, dt: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact step coefficients, vectorised over dt: ``v ← a·v + g·f`` per axis.

    Parameters
    ----------
    params : AdmittanceParams
    dt : float or array_like, shape (...)
        Time step (s), > 0.

    Returns
    -------
    a : ndarray, shape (..., 6)
        ``exp(−B·dt/M)`` (0 where M = 0 or the axis is held).
    g : ndarray, shape (..., 6)
        ``(1 − a)/B`` (m/s per N, rad/s per N·m; 0 on held axes).
    """
    dt = np.asarray(dt, dtype=float)[..., None]
    if not np.all((dt > 0) & np.isfinite(dt)):
        raise InputError("admittance: dt must be a positive, finite time step (s)")
    M, B = np.array(params.M), np.array(params.B)
    mask = np.array(params.compliant)
    with np.errstate(divide="ignore"):
        x = np.where(M > 0, -B * dt / np.where(M > 0, M, 1.0), -np.inf)
    a = np.where(mask, np.exp(x), 0.0)
    g = np.where(mask, -np.expm1(x) / B, 0.0)
    return a, g


class Admittance:
    """Per-tick admittance: wrench at the tool tip (TRF) in, tool twist (TRF) out.

    Parameters
    ----------
    params : AdmittanceParams
        Default :data:`DRAG`.

    Notes
    -----
    Plain-float arithmetic. The coefficients are recomputed only when dt changes (six
    ``exp`` calls), so a constant-rate loop pays for them once.
    """

    __slots__ = ("params", "_v", "_dt", "_a", "_g")

    def __init__(self, params: AdmittanceParams = DRAG):
        self.params = params
        self._v = (0.0,) * 6
        self._dt = -1.0
        self._a = self._g = (0.0,) * 6

    @property
    def velocity(self) -> tuple[float, ...]:
        """The current twist (m/s ×3, rad/s ×3) in the TRF."""
        return self._v

    def reset(self) -> None:
        """Back to rest (zero twist)."""
        self._v = (0.0,) * 6

    def step(self, wrench_tool: Sequence[float], dt: float) -> tuple[float, ...]:
        """Advance one tick.

        Parameters
        ----------
        wrench_tool : sequence of 6 float
            ``[f; τ]`` applied to the tool, at the tip in TRF axes (N, N·m), held over the tick.
        dt : float
            Tick length (s), > 0: the measured dt of this tick.

        Returns
        -------
        tuple of 6 float
            Twist ``[v; ω]`` of the tool tip in TRF axes at the end of the tick (m/s, rad/s).
        """
        if dt != self._dt:
            if not 0.0 < dt < math.inf:
                raise InputError(f"admittance: dt = {dt!r} s must be a positive, finite time step")
            p = self.params
            self._a, self._g = _coefficients(p.M, p.B, p.compliant, dt)
            self._dt = dt
        a0, a1, a2, a3, a4, a5 = self._a
        g0, g1, g2, g3, g4, g5 = self._g
        v0, v1, v2, v3, v4, v5 = self._v
        f0, f1, f2, f3, f4, f5 = wrench_tool
        v = (a0 * v0 + g0 * f0, a1 * v1 + g1 * f1, a2 * v2 + g2 * f2,
             a3 * v3 + g3 * f3, a4 * v4 + g4 * f4, a5 * v5 + g5 * f5)
        self._v = v
        return v
