"""What a run does to the file: revolutions, reversals, peak torque and fatigue damage.

:class:`FileMeter` sits in front of any spindle backend (simulated or real) and counts, at
every tick the loop reads the spindle, what the file goes through; the logbook
(:mod:`dentical.io.logbook`) records it (docs/logbook.md#what-is-recorded).

* **Revolutions**: ∫|rpm| dt / 60, by the trapezoid rule between consecutive reads of the
  actual speed, in either direction and whether or not the file is in a canal.
* **Reversals**: the commanded speed turning negative, the rotation guard's ``REVERSE``. A
  reversal that the drill briefly interrupts (the file creeps forward while the arm backs off,
  at most :data:`dentical.runtime.loop.CREEP_MAX`) counts once: edges closer than the
  reversal's length plus that wait are one reversal.
* **Peak torque**: on the simulated rig the canal's true torque on the file; on the real rig
  the current's estimate (below).
* **Fatigue damage** (Miner's sum): on the simulated rig the file model's own
  (:class:`dentical.sim.canal.SimFile`), which counts revolutions in the canal's curve; on the
  real rig, where the curvature is unknown, :class:`CurrentFatigue` estimates it from the motor
  current (docs/logbook.md#damage-from-the-motor-current).

Units: rpm, A, s, N·m; damage dimensionless (fracture at 1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from dentical.errors import InputError
from dentical.io.logbook import RunUsage
from dentical.sim.canal import FileParams, SimFile
from dentical.sim.spindle import SpindleParams

__all__ = ["CurrentFatigue", "CurrentFatigueParams", "FileMeter", "fatigue_from_current"]

_MM = 1e-3
_SPINDLE = SpindleParams()


@dataclass(frozen=True)
class CurrentFatigueParams:
    """How the motor current is read as file load (SI; docs/logbook.md#damage-from-the-motor-current).

    Attributes
    ----------
    k_t : float
        Effective torque constant at the file (N·m/A); default 0.04, the value that reproduces
        the rig's current trace (:mod:`dentical.sim.spindle`).
    i0 : float
        Idle current (A); default 0.037, the rig's.
    engaged : float
        Current over which the file counts as cutting, i.e. loaded in a canal (A); default
        0.150: 0.45 N·cm, about the baseline cutting torque τ0 of the file model (0.4 N·cm) and
        3.2σ of the idle noise (37 ± 35 mA) above the idle, which a median of three passes
        about once in 10⁶ idle samples.
    blanking : float
        After every start or reversal the current is ignored this long (s), so the start-up
        inrush (≈ 1.8 A for 10–20 ms) counts neither as load nor as torque; default 0.050, the
        rotation guard's.
    radius, angle : float
        The canal curvature every engaged revolution is assumed to bend the file through (m,
        rad); defaults 5 mm and 45°, a severe curve (Pruett et al. 1997 tested 2 and 5 mm,
        30–60°): an upper bound for canals no more curved than that.
    file : FileParams
        The file's fatigue life (N_ref cycles at r_ref, θ_ref), as the simulator's model.
    """

    k_t: float = _SPINDLE.k_t
    i0: float = _SPINDLE.i0
    engaged: float = 0.150
    blanking: float = 0.050
    radius: float = 5 * _MM
    angle: float = math.radians(45.0)
    file: FileParams = field(default_factory=FileParams)

    def __post_init__(self) -> None:
        for name, lo, hi, unit in (("k_t", 0.0, 10.0, "N*m/A"), ("i0", -1.0, 10.0, "A"),
                                   ("engaged", -1.0, 100.0, "A"), ("blanking", 0.0, 10.0, "s"),
                                   ("radius", 0.0, 1.0, "m"), ("angle", 0.0, math.pi, "rad")):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and lo <= v <= hi and math.isfinite(v)):
                raise InputError(f"current fatigue: {name} = {v!r} {unit}: expected {lo:g} to "
                                 f"{hi:g}")
        if self.engaged <= self.i0:
            raise InputError(f"current fatigue: engaged = {self.engaged:g} A must be above the "
                             f"idle current {self.i0:g} A")

    @property
    def cycles_to_failure(self) -> float:
        """N_f at the assumed curvature (cycles), from the file model's law."""
        return SimFile(self.file).cycles_to_failure(self.radius, self.angle)


class CurrentFatigue:
    """Miner's sum and peak torque estimated sample by sample from the motor current.

    A revolution counts as one bending cycle at the assumed curvature when the file is loaded:
    the median of the last three current samples (a one-sample artefact never counts) is over
    ``engaged``, outside the blanking after a start or a reversal. Damage = engaged
    revolutions / N_f. The torque is ``k_t·(i − i0)`` of the same median.

    Parameters
    ----------
    params : CurrentFatigueParams, optional
    """

    def __init__(self, params: CurrentFatigueParams | None = None):
        self.params = p = params if params is not None else CurrentFatigueParams()
        self._n_f = p.cycles_to_failure
        self._buf: tuple[float, float] | None = None
        self._last = p.i0
        self._sign = 0
        self._since_start = math.inf
        self.engaged_revolutions = 0.0
        self.peak_torque = 0.0

    @property
    def damage(self) -> float:
        """Miner's sum so far (dimensionless)."""
        return self.engaged_revolutions / self._n_f

    def update(self, dt: float, rpm_command: float, rpm: float, current_A: float) -> None:
        """One sample: ``dt`` since the last (s), commanded and actual speed (rpm), current (A)."""
        p = self.params
        x = current_A if math.isfinite(current_A) else self._last  # a lost sample: hold
        self._last = x
        sign = (rpm_command > 0.0) - (rpm_command < 0.0)
        if sign != self._sign:
            if sign != 0:
                self._since_start = 0.0  # a start or a reversal: the inrush follows
            self._sign = sign
        a, b = (x, x) if self._buf is None else self._buf
        self._buf = (b, x)
        lo, hi = (a, b) if a <= b else (b, a)
        m = lo if x < lo else (hi if x > hi else x)
        self._since_start += dt
        if self._since_start >= p.blanking - 1e-9 and m > p.engaged:
            self.engaged_revolutions += abs(rpm) * dt / 60.0
            tau = p.k_t * (m - p.i0)
            if tau > self.peak_torque:
                self.peak_torque = tau


def fatigue_from_current(t: Sequence[float], current_A: Sequence[float],
                         rpm: float | Sequence[float],
                         params: CurrentFatigueParams | None = None) -> CurrentFatigue:
    """Estimate a recorded run's fatigue damage and peak torque from its motor current.

    Parameters
    ----------
    t : sequence of float, shape (N,)
        Sample times (s), increasing.
    current_A : sequence of float, shape (N,)
        Motor current (A).
    rpm : float or sequence of float, shape (N,)
        Spindle speed (rpm; negative reverses): a column of the trace, or the constant cutting
        speed when the trace has none.
    params : CurrentFatigueParams, optional

    Returns
    -------
    CurrentFatigue
        With ``damage``, ``engaged_revolutions`` and ``peak_torque`` (N·m).

    Raises
    ------
    InputError
        Lengths that differ, or a time that does not increase (naming the sample).
    """
    n = len(t)
    speeds = [float(rpm)] * n if isinstance(rpm, (int, float)) else [float(v) for v in rpm]
    if len(current_A) != n or len(speeds) != n:
        raise InputError(f"current trace: {n} times, {len(current_A)} currents and "
                         f"{len(speeds)} speeds; expected as many of each")
    est = CurrentFatigue(params)
    for k in range(n):
        dt = float(t[k]) - float(t[k - 1]) if k else 0.0
        if k and not dt > 0.0:
            raise InputError(f"current trace: time does not increase at sample {k + 1} "
                             f"({float(t[k - 1]):g} s, then {float(t[k]):g} s)")
        est.update(dt, speeds[k], speeds[k], float(current_A[k]))
    return est


class FileMeter:
    """A spindle backend in front of another, counting what the file goes through.

    Parameters
    ----------
    spindle : SpindleBackend
        The real or simulated drive.
    clock : Clock
        The loop's clock (the time of each read).
    hold_off : float
        Negative command edges closer than this (s) are one reversal.
    truth : dict, optional
        The simulated rig's truth; its ``canal`` output gives the true torque on the file.
        Without it (the real rig) the peak torque is the current's estimate.
    fatigue : CurrentFatigueParams, optional
        For the current-based estimate, which always runs (on the simulated rig, beside the
        model's damage, as a check of the estimate).
    """

    def __init__(self, spindle, clock, *, hold_off: float, truth: dict | None = None,
                 fatigue: CurrentFatigueParams | None = None):
        self._inner = spindle
        self._clock = clock
        self._truth = truth
        self._hold_off = hold_off
        self.current = CurrentFatigue(fatigue)
        self.revolutions = 0.0
        self.reversals = 0
        self.peak_torque = 0.0
        self._cmd = 0.0
        self._t: float | None = None
        self._rpm = 0.0
        self._last_reversal = -math.inf

    def command_rpm(self, rpm: float) -> None:
        if rpm < 0.0 <= self._cmd:
            t = self._clock.now()
            if t - self._last_reversal > self._hold_off:
                self.reversals += 1
            self._last_reversal = t
        self._cmd = rpm
        self._inner.command_rpm(rpm)

    def read(self):
        s = self._inner.read()
        t = self._clock.now()
        if self._t is not None and t > self._t:
            dt = t - self._t
            self.revolutions += 0.5 * (abs(s.rpm) + abs(self._rpm)) * dt / 60.0
            self.current.update(dt, self._cmd, s.rpm, s.current)
        self._t, self._rpm = t, s.rpm
        out = self._truth.get("canal") if self._truth is not None else None
        if out is not None:
            tau = abs(out.torque_about_axis)
            if tau > self.peak_torque:
                self.peak_torque = tau
        return s

    def stop(self) -> None:
        self._cmd = 0.0
        self._inner.stop()

    def usage(self, damage: float | None, run_seconds: float) -> RunUsage:
        """The counts so far; ``damage`` None takes the current's estimate (the real rig)."""
        peak = self.peak_torque if self._truth is not None else self.current.peak_torque
        return RunUsage(revolutions=self.revolutions, reversals=self.reversals, peak_torque=peak,
                        damage=self.current.damage if damage is None else max(0.0, damage),
                        run_seconds=max(0.0, run_seconds))
