"""Wrench conditioning before the admittance: a first-order low-pass and a hysteresis deadband.

Safety features 1 and 2 of docs/control.md#safety-layer:

* :class:`LowPass` — first-order low-pass per axis, exactly discretised for the measured dt of
  each tick: ``y ← y + α·(x − y)`` with ``α = 1 − exp(−2π·fc·dt)`` (the exact response of
  ``τ·ẏ + y = x`` to an input held over dt, as in docs/control.md#exact-discretisation), so the
  filter keeps its cut-off when the loop runs slower than planned or dt jitters. The state is
  initialised from the first sample: no start-up transient from zero.
* :class:`Deadband` — per-axis deadband with hysteresis, so that the residual
  gravity-compensation error (≈ 0.02–0.03 N RMS, more after drift) cannot make the robot creep.
* :class:`WrenchFilter` — the two in the order the runtime uses: low-pass, then deadband.

The deadband's law (per axis, ``y = |x|``; output ``sign(x)·max(y − b, 0)``):

* an axis at rest outputs 0 until ``y > on``; it then becomes *active* with the subtracted band
  ``b = on``, so the output starts from 0 (continuous at the pick-up edge);
* while the axis is active, ``b`` relaxes from ``on`` to ``off`` as the input grows:
  ``b ← max(off, min(b, 2·on − y))`` (never growing back while active);
* the axis drops out (output 0, ``b`` back to ``on``) only when ``y < off``.

Why this form: a deadband that subtracts a fixed band cannot be both continuous and hysteretic
(continuity at pick-up needs the band ``on`` subtracted; continuity at drop-out needs ``off``;
a fixed band makes the hysteresis invisible in the output). Relaxing the band with the input
(not with time) gives both: an axis at rest needs ``on`` to start moving (creep rejection),
one that is being pushed keeps passing forces down to ``off`` (a light feel when the hand
eases), the output is a continuous function of the input path everywhere (slope 2 while the
band relaxes, over ``on < y < 2·on − off``, and 1 after), and the law has no time in it, so a
recorded trace gives the same output at any sample rate.

Batch versions (:func:`low_pass`, :func:`deadband`) run the same recursions over a recorded
(N, n) array for analysis and replay; the classes are plain-float per-tick code, because a
numpy call (≈ 1 µs) costs more than the whole 6-axis update.

Units: the filters are unit-agnostic; for the wrench ``[f; τ]`` in N and N·m, fc in Hz, dt in s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dentical.errors import InputError

__all__ = [
    "DEADBAND_OFF",
    "DEADBAND_ON",
    "Deadband",
    "LowPass",
    "WRENCH_CUTOFF_HZ",
    "WrenchFilter",
    "deadband",
    "low_pass",
    "low_pass_alpha",
]

#: default wrench cut-off (Hz): well above the admittance bandwidth 1/(2πτ) ≈ 1.6–8 Hz
#: (docs/control.md#safety-layer, feature 2), well below the 500 Hz Nyquist limit at 1 kHz
WRENCH_CUTOFF_HZ = 20.0

#: deadband pick-up per axis (N, N, N, N·m, N·m, N·m): 1 % of the Mini40's full scale
#: (docs/control.md#starting-values). Fz uses the 0.4 N of Fx, Fy, not 1 % of its wider range
#: (1.2 N), which would hide the 1 N drilling force set-point.
DEADBAND_ON = (0.4, 0.4, 0.4, 0.02, 0.02, 0.02)
#: deadband drop-out per axis: half the pick-up
DEADBAND_OFF = tuple(0.5 * v for v in DEADBAND_ON)

_TWO_PI = 2.0 * math.pi


def _check_dt(dt: float) -> float:
    dt = float(dt)
    if not 0.0 < dt < math.inf:  # also refuses NaN
        raise InputError(f"dt = {dt!r} s must be a positive, finite time step")
    return dt


def low_pass_alpha(fc: float, dt: float) -> float:
    """Smoothing factor of the exact first-order low-pass, ``α = 1 − exp(−2π·fc·dt)``.

    Parameters
    ----------
    fc : float
        Cut-off frequency (Hz), > 0.
    dt : float
        Sample period (s), > 0.

    Returns
    -------
    float
        α in (0, 1): the fraction of the step made in one sample.
    """
    return -math.expm1(-_TWO_PI * fc * dt)


def _check_fc(fc: float) -> float:
    fc = float(fc)
    if not 0.0 < fc < math.inf:
        raise InputError(f"low-pass: fc = {fc!r} Hz must be a positive, finite cut-off frequency")
    return fc


# --- per tick (plain floats) -------------------------------------------------------------------


class LowPass:
    """First-order low-pass per axis, exact for any dt (docs/control.md#exact-discretisation).

    Parameters
    ----------
    fc : float
        Cut-off frequency (Hz), the same on every axis; default 20 Hz (:data:`WRENCH_CUTOFF_HZ`).
    n : int
        Number of axes (6 for a wrench).

    Notes
    -----
    ``step`` returns ``y_k = y_{k−1} + α·(x_k − y_{k−1})``; the first sample initialises
    ``y``. A unit step from rest therefore reads ``1 − (1 − α)^k`` k samples after the step.
    α is recomputed only when dt changes.
    """

    __slots__ = ("fc", "n", "_y", "_dt", "_alpha")

    def __init__(self, fc: float = WRENCH_CUTOFF_HZ, n: int = 6):
        self.fc = _check_fc(fc)
        self.n = int(n)
        self._y: tuple[float, ...] | None = None
        self._dt = -1.0
        self._alpha = 0.0

    @property
    def value(self) -> tuple[float, ...] | None:
        """The last output (same units as the input), None before the first sample."""
        return self._y

    def reset(self) -> None:
        """Forget the state: the next sample initialises it again."""
        self._y = None

    def step(self, x: Sequence[float], dt: float) -> tuple[float, ...]:
        """Filter one sample.

        Parameters
        ----------
        x : sequence of n float
            The sample (e.g. a wrench, N and N·m).
        dt : float
            Time since the previous sample (s), > 0; ignored on the first sample.

        Returns
        -------
        tuple of n float
        """
        y = self._y
        if y is None:
            self._y = y = tuple(float(v) for v in x)
            if len(y) != self.n:
                self._y = None
                raise InputError(f"low-pass: expected {self.n} values, got {len(y)}")
            return y
        if dt != self._dt:
            self._alpha = low_pass_alpha(self.fc, _check_dt(dt))
            self._dt = dt
        a = self._alpha
        self._y = y = tuple([yi + a * (xi - yi) for xi, yi in zip(x, y)])
        return y


@dataclass(frozen=True)
class _Band:
    on: tuple[float, ...]
    off: tuple[float, ...]


def _check_band(on: Sequence[float], off: Sequence[float] | None) -> _Band:
    on_t = tuple(float(v) for v in on)
    off_t = tuple(0.5 * v for v in on_t) if off is None else tuple(float(v) for v in off)
    if len(off_t) != len(on_t):
        raise InputError(f"deadband: 'on' has {len(on_t)} axes but 'off' has {len(off_t)}")
    for i, (a, b) in enumerate(zip(on_t, off_t)):
        if not (0.0 <= a < math.inf):
            raise InputError(f"deadband: on[{i}] = {a!r} must be a finite number ≥ 0")
        if not (0.0 <= b <= a):
            raise InputError(f"deadband: off[{i}] = {b!r} must lie in [0, on[{i}] = {a!r}]")
    return _Band(on_t, off_t)


class Deadband:
    """Per-axis deadband with hysteresis, continuous in its input (law in the module notes).

    Parameters
    ----------
    on : sequence of float
        Pick-up threshold per axis (input units; default :data:`DEADBAND_ON`, N and N·m).
    off : sequence of float, optional
        Drop-out threshold per axis, ``0 ≤ off ≤ on``; default ``0.5·on``. ``off = on`` gives
        a plain deadband, ``on = 0`` passes the axis through.

    Raises
    ------
    dentical.errors.InputError
        A negative or non-finite threshold, or ``off > on``; the message names the axis.
    """

    __slots__ = ("on", "off", "_twice_on", "_band", "_active")

    def __init__(self, on: Sequence[float] = DEADBAND_ON, off: Sequence[float] | None = None):
        band = _check_band(on, off)
        self.on, self.off = band.on, band.off
        self._twice_on = tuple(2.0 * v for v in self.on)
        self._band = list(self.on)
        self._active = [False] * len(self.on)

    @property
    def active(self) -> tuple[bool, ...]:
        """Per axis, whether the axis is passing its input (for the log and the supervisor)."""
        return tuple(self._active)

    def reset(self) -> None:
        """All axes back to rest."""
        self._band = list(self.on)
        self._active = [False] * len(self.on)

    def step(self, x: Sequence[float]) -> tuple[float, ...]:
        """Apply the deadband to one sample.

        Parameters
        ----------
        x : sequence of n float

        Returns
        -------
        tuple of n float
            ``sign(x)·max(|x| − b, 0)`` on active axes, 0 on axes at rest.
        """
        out = []
        band, active, on, off, two_on = self._band, self._active, self.on, self.off, self._twice_on
        for i, xi in enumerate(x):
            y = xi if xi >= 0.0 else -xi
            if active[i]:
                if y < off[i]:
                    active[i] = False
                    band[i] = on[i]
                    out.append(0.0)
                    continue
            elif y > on[i]:
                active[i] = True
            else:
                out.append(0.0)
                continue
            # the band only shrinks while active, towards off, as the input grows past on
            b = two_on[i] - y
            if b < band[i]:
                band[i] = b if b > off[i] else off[i]
            d = y - band[i]
            if d <= 0.0:
                out.append(0.0)
            else:
                out.append(d if xi >= 0.0 else -d)
        return tuple(out)


class WrenchFilter:
    """The wrench conditioning of the control tick: :class:`LowPass`, then :class:`Deadband`.

    Parameters
    ----------
    fc : float
        Low-pass cut-off (Hz), default 20 Hz.
    on, off : sequence of 6 float
        Deadband thresholds (N, N, N, N·m, N·m, N·m); defaults :data:`DEADBAND_ON`, half of it.

    Notes
    -----
    :attr:`smoothed` is the low-passed wrench before the deadband. The drilling mode reads its
    axial force from it (:class:`dentical.control.drilling.DrillController`), since the band
    would understate the tooth's reaction by up to ``on``.
    """

    __slots__ = ("low_pass", "deadband")

    def __init__(self, fc: float = WRENCH_CUTOFF_HZ, on: Sequence[float] = DEADBAND_ON,
                 off: Sequence[float] | None = None):
        self.deadband = Deadband(on, off)
        self.low_pass = LowPass(fc, len(self.deadband.on))

    @property
    def smoothed(self) -> tuple[float, ...] | None:
        """The last low-passed wrench, before the deadband (N, N·m)."""
        return self.low_pass.value

    def reset(self) -> None:
        """Reset both stages."""
        self.low_pass.reset()
        self.deadband.reset()

    def step(self, wrench: Sequence[float], dt: float) -> tuple[float, ...]:
        """Filter one compensated wrench sample.

        Parameters
        ----------
        wrench : sequence of 6 float
            ``[f; τ]`` at the tool tip in TRF axes (N, N·m).
        dt : float
            Time since the previous sample (s).

        Returns
        -------
        tuple of 6 float
            N, N·m.
        """
        return self.deadband.step(self.low_pass.step(wrench, dt))


# --- batch (numpy) -----------------------------------------------------------------------------


def low_pass(samples: np.ndarray, dt: float | np.ndarray, fc: float = WRENCH_CUTOFF_HZ) -> np.ndarray:
    """:class:`LowPass` over a recorded array, row by row.

    Parameters
    ----------
    samples : array_like, shape (N, n)
    dt : float or array_like, shape (N,)
        Sample period (s), or the time since the previous row for each row (the first is
        ignored).
    fc : float
        Cut-off (Hz).

    Returns
    -------
    ndarray, shape (N, n)
    """
    x = np.asarray(samples, dtype=float)
    if x.ndim != 2:
        raise InputError(f"low_pass: samples must be a 2-D (N, n) array, got shape {x.shape}")
    fc = _check_fc(fc)
    dts = np.broadcast_to(np.asarray(dt, dtype=float), (len(x),))
    if len(x) > 1 and not np.all((dts[1:] > 0) & np.isfinite(dts[1:])):
        raise InputError("low_pass: every dt must be a positive, finite time step (s)")
    alpha = -np.expm1(-_TWO_PI * fc * dts)
    y = np.empty_like(x)
    if len(x):
        y[0] = x[0]
    for k in range(1, len(x)):  # a recursion: each row needs the previous output
        y[k] = y[k - 1] + alpha[k] * (x[k] - y[k - 1])
    return y


def deadband(samples: np.ndarray, on: Sequence[float] = DEADBAND_ON,
             off: Sequence[float] | None = None) -> np.ndarray:
    """:class:`Deadband` over a recorded array (N, n), vectorised across the axes."""
    x = np.asarray(samples, dtype=float)
    band_p = _check_band(on, off)
    if x.ndim != 2 or x.shape[1] != len(band_p.on):
        raise InputError(f"deadband: samples must be (N, {len(band_p.on)}), got shape {x.shape}")
    on_a, off_a = np.array(band_p.on), np.array(band_p.off)
    band = on_a.copy()
    active = np.zeros(len(on_a), dtype=bool)
    out = np.zeros_like(x)
    for k in range(len(x)):
        y = np.abs(x[k])
        drop = active & (y < off_a)
        active = (active & ~drop) | (~active & (y > on_a))
        band = np.where(active, np.maximum(off_a, np.minimum(band, 2.0 * on_a - y)), on_a)
        out[k] = np.where(active, np.sign(x[k]) * np.maximum(y - band, 0.0), 0.0)
    return out
