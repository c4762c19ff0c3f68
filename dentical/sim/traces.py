"""Recorded-style motor-current traces of the real rig, with their ground truth.

The sample ``data/sample_traces/rotation_trace.csv`` (and its 100 Hz twin) comes from here, so
tests can build it again and know what is in it (docs/replay.md#rotation-traces). A scenario is
drawn once, in continuous time, from a seed; sampling it at 1 kHz or at 100 Hz gives two
recordings of the same session. The figures are the rig's
(docs/control.md#current-on-the-real-rig):

* **idle** about 40 mA: white noise (σ 10 mA) plus the commutation ripple (18 mA at the
  300 rpm rotation's 5 Hz, 8 mA at 35 Hz): 40 ± 35 mA;
* **cutting load**: a smooth sub-threshold bump of 40–120 mA (σ 0.1–0.3 s) before each jam;
* **motor start** at t = 0: an inrush of 1.6–2.0 A for 10 ms, decaying in 4 ms (over 400 mA
  for about 16 ms);
* **jams**: the load climbs from 0.30 A through 0.4 A at ``t0`` to 0.55 A at ``t0`` + 9 ms, then
  the drive's current (the reversal's start) reads ``peak`` (1.6–3.5 A) falling by 30 % until
  ``t0 + length``, when the freed file drops back to idle: over 400 mA for ``length``
  (22–40 ms, so at least two samples at 100 Hz);
* **direction changes**: every reversal and resume that the live guard made shows a smaller
  inrush (0.8–1.4 A for 6–12 ms), blanked by the guard;
* **artefacts**: single samples of 2–10 A (every third at the drive's 10 A full scale), away
  from every jam and start;
* **the end**: a burst of three jams within 2 s, which the guard answers with RETRACT; the
  spindle stops and the current falls to 2 ± 2 mA until the recording ends;
* **quantisation**: the drive reports its current in steps of 4 mA (‰ of a 4 A rating).

Two columns of the F/T sensor ride along (``fz_N``, the pecking force, and ``tz_Nmm``, the file
torque), for the replay to keep and ignore. Direction-change inrushes and the stop depend on
the guard's decisions, so :func:`sample_trace` runs the live state machine
(:mod:`dentical.control.rotation`, default parameters) on the trace it is building, as the rig
did. Units: s and A inside; the CSV speaks ``t_s``, ``current_mA``, ``fz_N``, ``tz_Nmm``.
"""

from __future__ import annotations

import bisect
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from dentical.control.rotation import STATES, RotationParams, replay_trace
from dentical.errors import InputError
from dentical.io.csvio import write_csv
from dentical.io.units import MM

__all__ = [
    "RATES_HZ",
    "SAMPLE_FILES",
    "Jam",
    "RotationScenario",
    "SampledTrace",
    "rotation_scenario",
    "sample_trace",
    "write_samples",
    "write_trace",
]

#: the seed of the shipped samples
SEED = 2026
#: the rates the shipped samples are recorded at (Hz)
RATES_HZ = (1000.0, 100.0)
#: rate (Hz) -> file name of the shipped sample
SAMPLE_FILES = {1000.0: "rotation_trace.csv", 100.0: "rotation_trace_100hz.csv"}
#: the drive's current step (A)
LSB = 0.004
IDLE = 0.040


@dataclass(frozen=True)
class Jam:
    """One jam excursion: over 400 mA from ``t0`` for ``length`` (s), peaking at ``peak`` (A)."""

    t0: float
    length: float
    peak: float


@dataclass(frozen=True)
class RotationScenario:
    """A recording session in continuous time (s, A), independent of the sample rate.

    Attributes
    ----------
    seed : int
    duration : float
        Length of the recording (s).
    inrush_peak : float
        Start-up inrush (A) at t = 0.
    jams : tuple of Jam
        Every jam, in time order; the last three fall within 2 s (the burst).
    spikes : tuple of (float, float)
        ``(time, value)`` of each artefact (s, A).
    loads : tuple of (float, float, float)
        ``(centre, half-width, height)`` of each cutting-load bump (s, s, A).
    """

    seed: int
    duration: float
    inrush_peak: float
    jams: tuple[Jam, ...]
    spikes: tuple[tuple[float, float], ...]
    loads: tuple[tuple[float, float, float], ...]

    def truth(self) -> dict:
        """What a replay with the default guard must find (JSON-ready)."""
        return {
            "seed": self.seed,
            "duration_s": self.duration,
            "reversals": len(self.jams),
            "jams": [{"t0_s": j.t0, "duration_ms": j.length * 1e3, "peak_mA": j.peak * 1e3}
                     for j in self.jams],
            "spikes_ignored": len(self.spikes),
            "spikes": [{"t_s": t, "value_mA": v * 1e3} for t, v in self.spikes],
            "retracts": 1,
            "inrush_peak_mA": self.inrush_peak * 1e3,
        }


@dataclass(frozen=True)
class SampledTrace:
    """A scenario sampled at one rate: the columns of the recording (SI), shape (N,) each.

    Attributes
    ----------
    rate_hz : float
    t : ndarray
        Sample times (s), ``k / rate``.
    current : ndarray
        Motor current (A), quantised to :data:`LSB`.
    fz, tz : ndarray
        Axial force (N) and torque about the tool axis (N·m).
    """

    rate_hz: float
    t: np.ndarray
    current: np.ndarray
    fz: np.ndarray
    tz: np.ndarray


def rotation_scenario(seed: int = SEED, duration: float = 15.0) -> RotationScenario:
    """Draw a session (module notes): jams every 2.55 s, a burst of three at the end, artefacts.

    Parameters
    ----------
    seed : int
    duration : float
        s, at least 14 (four spaced jams, then the burst ending near 13 s); longer sessions
        have more spaced jams (one per 2.55 s) and artefacts (0.75 /s).
    """
    if not 14.0 <= duration <= 86_400.0:
        raise InputError(f"rotation scenario: duration = {duration!r} s must be within 14 s "
                         "and a day")
    rng = np.random.default_rng([seed, 0])
    # jams at least 2 s apart (no RETRACT), then three within 2 s (RETRACT), 2 s before the end
    spaced = 1.8 + 2.55 * np.arange(int((duration - 1.8 - 5.4) // 2.55) + 1)
    nominal = np.concatenate((spaced, spaced[-1] + np.array([2.2, 2.9, 3.6])))
    t0 = nominal + rng.uniform(-0.1, 0.1, len(nominal))
    lengths = rng.uniform(0.022, 0.040, len(nominal))
    peaks = rng.uniform(1.6, 3.5, len(nominal))
    jams = tuple(Jam(float(a), float(b), float(c)) for a, b, c in zip(t0, lengths, peaks))
    # artefacts before the burst, at least 0.5 s from any jam and 0.3 s after the start
    burst = float(t0[-3])
    n_spikes = int(round(0.75 * (burst - 0.6)))
    spikes: list[tuple[float, float]] = []
    while len(spikes) < n_spikes:
        ts = float(rng.uniform(0.3, burst - 0.6))
        k = int(np.searchsorted(t0, ts))
        near = [t0[j] for j in (k - 1, k) if 0 <= j < len(t0)]
        m = bisect.bisect(spikes, (ts,))
        others = [spikes[j][0] for j in (m - 1, m) if 0 <= j < len(spikes)]
        if all(abs(ts - tj) > 0.5 for tj in near) and all(abs(ts - o) > 0.2 for o in others):
            # every third at the drive's 10 A full scale, the others anywhere from 2 A
            value = 10.0 if len(spikes) % 3 == 0 else float(rng.uniform(2.0, 10.0))
            spikes.insert(m, (ts, value))
    loads = tuple((float(j.t0 - rng.uniform(0.1, 0.3)), float(rng.uniform(0.1, 0.3)),
                   float(rng.uniform(0.04, 0.12))) for j in jams)
    return RotationScenario(seed=seed, duration=float(duration),
                            inrush_peak=float(rng.uniform(1.6, 2.0)), jams=jams,
                            spikes=tuple(spikes), loads=loads)


def _span(t: np.ndarray, a: float, b: float) -> slice:
    """The samples with ``a <= t < b`` (t increasing)."""
    return slice(int(np.searchsorted(t, a, "left")), int(np.searchsorted(t, b, "left")))


def sample_trace(scenario: RotationScenario, rate_hz: float) -> SampledTrace:
    """Record ``scenario`` at ``rate_hz`` (module notes): deterministic for a scenario and rate.

    Parameters
    ----------
    scenario : RotationScenario
    rate_hz : float
        Hz, 100 to 10 000.

    Returns
    -------
    SampledTrace
    """
    if not 100.0 <= rate_hz <= 10_000.0:
        raise InputError(f"rotation trace: rate = {rate_hz!r} Hz must be within 100 to 10000 Hz")
    rng = np.random.default_rng([scenario.seed, int(rate_hz)])
    n = int(round(scenario.duration * rate_hz))
    t = np.arange(n) / rate_hz
    i = (IDLE + 0.018 * np.sin(2 * np.pi * 5.0 * t) + 0.008 * np.sin(2 * np.pi * 35.0 * t + 1.0)
         + rng.normal(0.0, 0.010, n))
    for centre, sigma, height in scenario.loads:
        w = _span(t, centre - 5 * sigma, centre + 5 * sigma)
        i[w] += height * np.exp(-0.5 * ((t[w] - centre) / sigma) ** 2)
    w = _span(t, 0.0, 0.060)
    i[w] = np.maximum(i[w], np.where(t[w] < 0.010, scenario.inrush_peak,
                                     scenario.inrush_peak * np.exp(-(t[w] - 0.010) / 0.004)))
    for jam in scenario.jams:
        # the load climbs 16.7 mA/ms: 0.30 A at t0 - 6 ms, the threshold at t0, 0.55 A at
        # t0 + 9 ms; then the drive's current, falling by 30 % until t0 + length
        w = _span(t, jam.t0 - 0.006, jam.t0 + 0.009)
        i[w] = 0.40 + (t[w] - jam.t0) * (0.10 / 0.006)
        w2 = _span(t, jam.t0 + 0.009, jam.t0 + jam.length)
        i[w2] = jam.peak * (1.0 - 0.3 * (t[w2] - (jam.t0 + 0.009)) / (jam.length - 0.009))
        w = slice(w.start, w2.stop)
        i[w] += rng.normal(0.0, 0.010, w.stop - w.start)
    for ts, value in scenario.spikes:
        i[int(round(ts * rate_hz))] = value
    i = np.maximum(i, 0.0)

    # what the live guard did: direction-change inrushes, and the stop after RETRACT
    states = replay_trace(_quantise(i), 1.0 / rate_hz, RotationParams()).states
    codes = [STATES.index("REVERSE"), STATES.index("RESUME")]
    entered = np.flatnonzero((states[1:] != states[:-1]) & np.isin(states[1:], codes)) + 1
    for k in entered:
        peak, length = rng.uniform(0.8, 1.4), rng.uniform(0.006, 0.012)
        w = _span(t, t[k], t[k] + length)
        i[w] = np.maximum(i[w], peak)
    stop = np.flatnonzero(states == STATES.index("RETRACT"))
    if len(stop):
        i[stop[0]:] = np.abs(rng.normal(0.002, 0.002, n - stop[0]))
    current = _quantise(i)

    # the F/T columns: pecking force, more while jammed; torque following the load current
    fz = 0.8 + 0.4 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * rng.standard_normal(n)
    fz += 0.6 * (current > 0.4)
    tz = 10.0 * MM * np.minimum(np.maximum(i - IDLE, 0.0), 2.5) + 0.0005 * rng.standard_normal(n)
    return SampledTrace(rate_hz=float(rate_hz), t=t, current=current, fz=fz, tz=tz)


def _quantise(i: np.ndarray) -> np.ndarray:
    return np.round(i / LSB) * LSB


def write_trace(path: str | Path, trace: SampledTrace) -> None:
    """Write a sampled trace as the rig's CSV (``t_s,current_mA,fz_N,tz_Nmm``), atomically."""
    decimals = "%.3f" if trace.rate_hz >= 1000.0 else "%.2f"
    write_csv(path, ["t_s", "current_mA", "fz_N", "tz_Nmm"],
              np.column_stack([trace.t, trace.current * 1e3, trace.fz, trace.tz / MM]),
              [decimals, "%.0f", "%.3f", "%.2f"], negative_zeros=False)


def write_samples(directory: str | Path, seed: int = SEED) -> list[Path]:
    """Write the shipped samples (1 kHz and 100 Hz) and ``truth.json`` into ``directory``.

    Running it again reproduces every file byte for byte.

    Returns
    -------
    list of Path
        The files written.
    """
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    scenario = rotation_scenario(seed)
    out = []
    for rate in RATES_HZ:
        path = d / SAMPLE_FILES[rate]
        write_trace(path, sample_trace(scenario, rate))
        out.append(path)
    truth = {**scenario.truth(), "files": {SAMPLE_FILES[r]: r for r in RATES_HZ},
             "scenario": asdict(scenario)}
    path = d / "truth.json"
    path.write_text(json.dumps(truth, indent=2) + "\n", encoding="utf-8")
    out.append(path)
    return out
