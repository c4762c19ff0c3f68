"""Simulated handpiece spindle: speed, angle and motor current (docs/simulation.md#motor-current).

The speed follows the command through a short first-order lag (default 10 ms). The reported motor
current is

``i = i0 + |τ_load|/k_t + inrush + noise``, with occasional single-sample artefact spikes,

matching the real rig's trace (docs/control.md#current-on-the-real-rig): idle 37 ± 35 mA, a
400 mA reversal threshold, 10 A single-sample artefacts, ≈ 1.8 A for 10–20 ms at every start.

Choice of k_t (the effective torque constant referred to the file, N·m/A): 0.04 N·m/A
(4 N·cm/A). Then

* the operating torque of rotary files, 0.8–2.2 N·cm (docs/control.md#torques-and-fracture),
  reads 200–550 mA above idle: "a few hundred mA"; the default canal's cutting torque
  (≈ 0.9–1.2 N·cm deep in the canal) reads 260–340 mA in total, below the rig's 400 mA
  threshold by about 2σ of the noise;
* the 400 mA threshold corresponds to 1.45 N·cm, between that cutting torque and the default
  file's fracture torque (2.0 N·cm, :mod:`dentical.sim.canal`), so a lock (torque ramping at
  5–20 N·cm/s) crosses the threshold 30–50 ms before it breaks the file;
* a lock followed by a reversal reads 1.6–3.5 A, as on the rig: the jammed torque
  (≈ 0.4 A) plus the reversal's inrush (1.8 A, a reversal being a start), inside an excursion
  of 20–40 ms (detection plus inrush). A linear law alone cannot give 1.6–3.5 A from a locked
  file without a torque (≥ 6 N·cm) that would have broken it: the rig's peaks are the drive's
  start current, which is why the detector is blanked after every start.

The current is reported as a magnitude, whatever the direction of rotation and of the load.
The inrush is a rectangular pulse (amplitude 1.8 A ± 10 %, duration uniform in 10–20 ms, both
drawn per start) at every start from rest and at every reversal of the commanded direction.
Artefact spikes arrive as a Poisson process in time (default 0.2 /s); a spike replaces one
sample by a value uniform in [½, 1]·10 A.

Randomness comes only from the ``numpy.random.Generator`` passed in (noise drawn in blocks):
same seed and calls → bit-identical currents. Units: rpm at the API (rev/min, positive =
clockwise seen from the handpiece, i.e. about the tool's +z), rad/s and rad inside, N·m, A, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dentical.errors import InputError
from dentical.sim._checks import check, generator

__all__ = ["RPM", "SimSpindle", "SpindleParams"]

#: rad/s per rpm
RPM = 2.0 * math.pi / 60.0
#: noise samples drawn per numpy call
BLOCK = 4096


@dataclass(frozen=True)
class SpindleParams:
    """Parameters of the simulated spindle and its current (SI except rpm).

    Attributes
    ----------
    tau : float
        Speed lag (s); default 0.010.
    max_rpm : float
        Commands are clamped to ±max_rpm (rpm); default 1000 (the rig runs up to 600 or more).
    k_t : float
        Effective torque constant at the file (N·m/A); default 0.04 (see the module notes).
    i0 : float
        Idle current (A); default 0.037.
    noise : float
        1σ white noise of the current (A); default 0.035.
    inrush : float
        Inrush amplitude at a start (A); default 1.8.
    inrush_spread : float
        Relative half-range of the inrush amplitude drawn per start; default 0.1.
    inrush_duration : tuple of 2 float
        Range of the inrush duration drawn per start (s); default (0.010, 0.020).
    inrush_on_reversal : bool
        A reversal of the commanded direction is a start too (docs/simulation.md#motor-current);
        default True.
    spike_rate : float
        Artefact spikes per second (Poisson); default 0.2. 0 disables them.
    spike_max : float
        Largest spike (A); default 10.
    rest_rpm : float
        Below this speed (rpm) the spindle counts as at rest for starting; default 1.
    """

    tau: float = 0.010
    max_rpm: float = 1000.0
    k_t: float = 0.04
    i0: float = 0.037
    noise: float = 0.035
    inrush: float = 1.8
    inrush_spread: float = 0.1
    inrush_duration: tuple[float, float] = (0.010, 0.020)
    inrush_on_reversal: bool = True
    spike_rate: float = 0.2
    spike_max: float = 10.0
    rest_rpm: float = 1.0

    def __post_init__(self) -> None:
        check("tau", self.tau, 0.0, 1.0, "s")
        check("max_rpm", self.max_rpm, 0.0, 1e5, "rpm", open_lo=True)
        check("k_t", self.k_t, 0.0, 10.0, "N*m/A", open_lo=True)
        check("i0", self.i0, -1.0, 10.0, "A")
        check("noise", self.noise, 0.0, 5.0, "A")
        check("inrush", self.inrush, 0.0, 50.0, "A")
        check("inrush_spread", self.inrush_spread, 0.0, 1.0, "")
        d = self.inrush_duration
        if not isinstance(d, tuple) or len(d) != 2:
            raise InputError(f"inrush_duration: expected (min, max) in s, got {d!r}")
        lo = check("inrush_duration[0]", d[0], 0.0, 1.0, "s")
        check("inrush_duration[1]", d[1], lo, 1.0, "s")
        check("spike_rate", self.spike_rate, 0.0, 1e3, "1/s")
        check("spike_max", self.spike_max, 0.0, 1e3, "A")
        check("rest_rpm", self.rest_rpm, 0.0, 100.0, "rpm")


class SimSpindle:
    """The spindle: lagged speed, cumulative angle, and the current the drive reports.

    Parameters
    ----------
    params : SpindleParams, optional
        Defaults if omitted.
    rng : numpy.random.Generator, optional
        Source of the noise, the spike times and the inrush draws; ``default_rng(0)`` if omitted.
    """

    def __init__(self, params: SpindleParams | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.params = params if params is not None else SpindleParams()
        self._rng = rng = generator(rng)
        self._w = 0.0  # actual speed (rad/s)
        self._wc = 0.0  # commanded speed (rad/s)
        self._angle = 0.0
        self._t = 0.0  # time since construction (s)
        self._start_pending = False
        self._inrush_until = -math.inf
        self._inrush_amp = 0.0
        # spike times by exponential gaps: one draw per spike, exact for any step size
        self._next_spike = self._t + self._gap()
        self._noise: list[float] = []
        self._k = BLOCK
        self.starts = 0  # number of starts (each with an inrush) so far

    def _gap(self) -> float:
        r = self.params.spike_rate
        return float(self._rng.exponential(1.0 / r)) if r > 0.0 else math.inf

    # --- state ------------------------------------------------------------------------------

    @property
    def rpm(self) -> float:
        """Actual speed (rpm)."""
        return self._w / RPM

    @property
    def omega(self) -> float:
        """Actual speed (rad/s) about the tool's +z."""
        return self._w

    @property
    def commanded_rpm(self) -> float:
        """The speed being commanded (rpm, after clamping)."""
        return self._wc / RPM

    @property
    def angle(self) -> float:
        """Angle turned since construction (rad, signed, cumulative), for reversal by angle."""
        return self._angle

    # --- inputs -----------------------------------------------------------------------------

    def command(self, rpm: float) -> None:
        """Set the speed (rpm; clamped to ±max_rpm). A start from rest or a reversal draws an inrush."""
        r = float(rpm)
        if not math.isfinite(r):
            raise InputError(f"rpm {rpm!r} is not finite")
        m = self.params.max_rpm
        r = m if r > m else -m if r < -m else r
        new = r * RPM
        if new != 0.0:
            s_new = new > 0.0
            was_cmd = self._wc != 0.0 and ((self._wc > 0.0) == s_new)
            at_rest = abs(self._w) < self.params.rest_rpm * RPM
            same_way = (self._w > 0.0) == s_new
            if not was_cmd and (at_rest or (not same_way and self.params.inrush_on_reversal)):
                self._start_pending = True
        self._wc = new

    def stop(self) -> None:
        """Command zero speed."""
        self.command(0.0)

    # --- dynamics ---------------------------------------------------------------------------

    def step(self, dt: float, load_torque: float = 0.0) -> float:
        """Advance by ``dt`` and return the current the drive reports for this sample.

        Parameters
        ----------
        dt : float
            Step (s), > 0.
        load_torque : float
            Torque on the file (N·m), either sign (e.g. ``CanalOutput.torque_about_axis``).

        Returns
        -------
        float
            Motor current (A).
        """
        if not dt > 0.0:
            raise InputError(f"dt = {dt!r} s must be positive")
        p = self.params
        t0 = self._t
        if self._start_pending:
            self._start_pending = False
            lo, hi = p.inrush_duration
            u = self._rng.random(2).tolist()
            self._inrush_until = t0 + lo + (hi - lo) * u[0]
            self._inrush_amp = p.inrush * (1.0 + p.inrush_spread * (2.0 * u[1] - 1.0))
            self.starts += 1
        # exact first-order lag and its angle integral
        w0, wc = self._w, self._wc
        a = math.exp(-dt / p.tau) if p.tau > 0.0 else 0.0
        self._w = wc + (w0 - wc) * a
        self._angle += wc * dt + (w0 - wc) * p.tau * (1.0 - a)
        self._t = t1 = t0 + dt
        if self._k >= BLOCK:
            self._noise = self._rng.standard_normal(BLOCK).tolist()
            self._k = 0
        n = self._noise[self._k]
        self._k += 1
        i = p.i0 + abs(float(load_torque)) / p.k_t + p.noise * n
        if t0 < self._inrush_until:
            i += self._inrush_amp
        if t1 >= self._next_spike:
            # one artefact sample; several due within one long step still give one
            while self._next_spike <= t1:
                self._next_spike += self._gap()
            i = p.spike_max * (0.5 + 0.5 * float(self._rng.random()))
        return i
