"""Replay a recorded motor-current trace through the live file-rotation guard, open-loop.

``dentical replay rotation TRACE.csv`` (docs/replay.md#rotation-traces). The trace is read by
:func:`dentical.io.csvio.read_table`: a current column (``current_mA``, ``current_A``; plain
``current`` is mA) and a time column (``t``, ``t_s``, ``t_ms``...) or a rate given instead;
other columns are kept and ignored. The samples then go through
:func:`dentical.control.rotation.replay_trace`, the state machine that runs live in
``dentical run`` (the same code, stepped on the recorded dt), and the result names every
reversal with the current excursion that caused it.

Definitions (what the JSON reports):

* a **reversal** is a jam the guard acted on: the median-of-3 current stayed over the
  threshold for the debounce time, outside the blanking after a start, a reversal or a resume;
* its **excursion** is the run of samples around the detection over which that median stays
  over the threshold: ``duration_ms`` is the run's length (the sum of its samples' dt),
  ``peak_mA`` its highest median (the current as the detector saw it: a one-sample artefact
  inside the excursion does not count), ``t_s`` the time of the detection;
* an **ignored spike** is a raw sample over the threshold that the median kept from ever
  reading over it while the detector was watching;
* a **retract** is the guard reaching RETRACT (``max_reversals`` reversals within ``window``):
  latched, as live, so the rest of the trace is not judged.

The guard starts (``START``, blanked) at the **motor start**: the first sample, a time given,
or, in a ``dentical run --log`` file, the first sample its ``rotation`` column shows out of
``IDLE`` (live, the guard is started when the tare ends and only then stepped, so the samples
before are not fed to it: they are ``IDLE``, as in the log).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dentical.control.rotation import STATES, RotationParams, median3, replay_trace
from dentical.errors import InputError
from dentical.io.csvio import format_csv, read_table

__all__ = ["Excursion", "RotationReplay", "Trace", "read_trace", "replay_rotation"]

#: slowest rate at which a 20 ms excursion still spans two samples (Hz)
MIN_RATE_HZ = 100.0
#: highest --rate accepted (Hz)
MAX_RATE_HZ = 1.0e5
#: a sample interval longer than this many nominal periods is reported as a gap
GAP_PERIODS = 3.0


@dataclass(frozen=True)
class Trace:
    """A recorded current trace (SI).

    Attributes
    ----------
    source : str
        File name, for messages.
    t : ndarray, shape (N,)
        Sample times (s): the file's, or ``k / rate``.
    current : ndarray, shape (N,)
        Motor current (A).
    dt : ndarray, shape (N,)
        Time since the previous sample (s); the first sample's is the first interval (or
        ``1 / rate``).
    rate_hz : float
        The given rate, or the median of the file's intervals.
    has_time : bool
        True if the file had a time column.
    start : int
        Index of the motor start: the guard is fed samples ``start`` onwards.
    start_from : str
        What set it: ``"first sample"``, ``"--motor-start"`` or ``"rotation column"``.
    lines : ndarray of int, shape (N,)
        Line of each sample in the file.
    warnings : tuple of str
    """

    source: str
    t: np.ndarray
    current: np.ndarray
    dt: np.ndarray
    rate_hz: float
    has_time: bool
    lines: np.ndarray
    start: int = 0
    start_from: str = "first sample"
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class Excursion:
    """The current excursion behind one reversal (s, A, s)."""

    t: float  #: time of the detection (s)
    peak: float  #: highest median-of-3 current of the excursion (A)
    duration: float  #: time the median stayed over the threshold (s)

    def document(self) -> dict:
        # rounded off the float noise of sums of dt and of times read from text (1e-9 ms)
        return {"t_s": round(self.t, 9), "peak_mA": round(self.peak * 1e3, 6),
                "duration_ms": round(self.duration * 1e3, 6)}


@dataclass(frozen=True)
class RotationReplay:
    """The guard's decisions on one trace.

    Attributes
    ----------
    trace : Trace
    params : RotationParams
    median : ndarray, shape (N,)
        The detector's median of 3 (A).
    states : ndarray of int8, shape (N,)
        Index into :data:`dentical.control.rotation.STATES` after each sample.
    reversal, spike : ndarray of bool, shape (N,)
        A reversal began at this sample; this sample was an ignored spike.
    jam : ndarray of bool, shape (N,)
        A jam was detected here (= ``reversal`` unless reversing is disabled).
    reversals : list of Excursion
    spikes_ignored, retracts, jams : int
    """

    trace: Trace
    params: RotationParams
    median: np.ndarray
    states: np.ndarray
    reversal: np.ndarray
    spike: np.ndarray
    jam: np.ndarray
    reversals: list[Excursion] = field(default_factory=list)
    spikes_ignored: int = 0
    retracts: int = 0
    jams: int = 0

    @property
    def state_names(self) -> np.ndarray:
        """The state after each sample, as names (shape (N,))."""
        return np.asarray(STATES)[self.states]

    def document(self) -> dict:
        """The ``--json`` result (mA, ms, s; docs/replay.md#rotation-traces)."""
        p = self.params
        return {
            "source": self.trace.source,
            "n_samples": len(self.trace.t),
            "rate_hz": float(f"{self.trace.rate_hz:.9g}"),
            "duration_s": round(float(self.trace.t[-1] - self.trace.t[0] + self.trace.dt[0]), 9),
            "motor_start_s": round(float(self.trace.t[self.trace.start]), 9),
            "threshold_mA": p.threshold * 1e3,
            "debounce_ms": p.debounce * 1e3,
            "reversals": [e.document() for e in self.reversals],
            "n_reversals": len(self.reversals),
            "jams": self.jams,
            "spikes_ignored": self.spikes_ignored,
            "retracts": self.retracts,
            "final_state": STATES[int(self.states[-1])],
        }

    def states_csv(self) -> str:
        """The ``-o STATES.csv`` text: one row per sample (``t_s``, mA, state, flags)."""
        tr = self.trace
        rows = zip(tr.t.tolist(), (tr.current * 1e3).tolist(), (self.median * 1e3).tolist(),
                   self.state_names.tolist(), self.reversal.tolist(), self.spike.tolist())
        return format_csv(["t_s", "current_mA", "median_mA", "rotation", "reversal", "spike"],
                          rows, ["%.6f", "%.1f", "%.1f", "%s", "%d", "%d"])


def read_trace(source: str | Path, rate_hz: float | None = None,
               motor_start_s: float | None = None) -> Trace:
    """Read a current trace (module notes).

    Parameters
    ----------
    source : str or Path
        CSV file, or ``"-"`` for standard input.
    rate_hz : float, optional
        Sample rate (Hz) of a trace without a time column; refused when the file has one.
    motor_start_s : float, optional
        Time (s, on the trace's clock) of the motor start; default the module notes'.

    Raises
    ------
    InputError
        No current column, a time column and a rate both (or neither), time not increasing
        (naming the line), a bad rate; and the reader's own (NaN, empty file...).
    """
    if rate_hz is not None and not (math.isfinite(rate_hz) and 0.0 < rate_hz <= MAX_RATE_HZ):
        raise InputError(f"--rate {rate_hz:g}: expected more than 0 and at most "
                         f"{MAX_RATE_HZ:g} Hz")
    table = read_table(source, min_rows=2)
    name = table.source
    if "current" not in table.columns:
        raise InputError(f"{name}: no current column (give current_mA, current_A, or current "
                         "in mA)")
    current = table.columns["current"]
    has_time = "t" in table.columns
    warnings: list[str] = []
    if has_time:
        if rate_hz is not None:
            raise InputError(f"--rate {rate_hz:g}: {name} has a time column; the samples are "
                             "timed by it (drop --rate)")
        t = table.columns["t"]
        steps = np.diff(t)
        bad = ~(steps > 0.0)
        if bad.any():
            r = int(np.argmax(bad)) + 1
            raise InputError(f"{table.where(r)}: time t = {t[r]:.9g} s does not come after the "
                             f"previous sample's {t[r - 1]:.9g} s (time must increase)")
        dt = np.concatenate((steps[:1], steps))
        rate = float(1.0 / np.median(steps))
        gap = steps > GAP_PERIODS / rate
        if gap.any():
            r = int(np.argmax(gap)) + 1
            warnings.append(f"{table.where(r)}: a gap of {steps[r - 1] * 1e3:.3g} ms "
                            f"({int(gap.sum())} gap(s) over {GAP_PERIODS:g} periods of "
                            f"{1e3 / rate:.3g} ms); each sample counts its own dt")
    else:
        if rate_hz is None:
            raise InputError(f"{name}: no time column (t, t_s, t_ms); give the sample rate "
                             "with --rate HZ")
        rate = float(rate_hz)
        t = np.arange(len(current)) / rate
        dt = np.full(len(current), 1.0 / rate)
    if rate < MIN_RATE_HZ * (1.0 - 1e-6):  # (a 100 Hz time column reads 99.99999 Hz)
        warnings.append(f"{name}: sampled at {rate:.3g} Hz, under {MIN_RATE_HZ:g} Hz: a 20 ms "
                        "excursion spans fewer than two samples and the median of 3 may take "
                        "it for a spike")
    start, start_from = 0, "first sample"
    if motor_start_s is not None:
        if not (math.isfinite(motor_start_s) and t[0] <= motor_start_s <= t[-1]):
            raise InputError(f"--motor-start {motor_start_s:g}: expected a time within the "
                             f"trace, {t[0]:.9g} to {t[-1]:.9g} s")
        start, start_from = int(np.searchsorted(t, motor_start_s - 1e-9)), "--motor-start"
    elif "rotation" in table.extra:  # a `dentical run --log` file
        running = np.flatnonzero(np.asarray(table.extra["rotation"]) != "IDLE")
        if not len(running):
            raise InputError(f"{name}: the rotation column never leaves IDLE: the motor did not "
                             "start (give --motor-start S to replay it anyway)")
        start, start_from = int(running[0]), "rotation column"
    return Trace(source=name, t=t, current=current, dt=dt, rate_hz=rate, has_time=has_time,
                 lines=table.lines, start=start, start_from=start_from,
                 warnings=tuple(warnings))


def replay_rotation(trace: Trace, params: RotationParams | None = None) -> RotationReplay:
    """Run the rotation guard open-loop on ``trace`` (started at its first sample).

    Parameters
    ----------
    trace : Trace
    params : RotationParams, optional
        The guard's settings; the live defaults if None.

    Returns
    -------
    RotationReplay
    """
    params = RotationParams() if params is None else params
    k0 = trace.start
    run = replay_trace(trace.current[k0:], trace.dt[k0:], params)
    # before the motor start the guard is not fed: IDLE, no events, and no median
    states = np.concatenate((np.full(k0, STATES.index("IDLE"), np.int8), run.states))
    none = np.zeros(k0, dtype=bool)
    jam = np.concatenate((none, run.jam))
    spike = np.concatenate((none, run.spike))
    median = np.concatenate((np.full(k0, np.nan), median3(trace.current[k0:])))
    reversal = jam & params.enabled
    over = median > params.threshold  # (NaN before the start: not over)
    # the median-over run around each detection: its bounds from the edges of `over`
    edges = np.flatnonzero(np.diff(np.concatenate(([False], over, [False])).astype(np.int8)))
    starts, ends = edges[::2], edges[1::2]  # run j covers samples starts[j] .. ends[j] - 1
    excursions = []
    for k in np.flatnonzero(reversal):
        j = int(np.searchsorted(starts, k, side="right")) - 1
        a, b = int(starts[j]), int(ends[j])
        excursions.append(Excursion(t=float(trace.t[k]), peak=float(median[a:b].max()),
                                    duration=float(trace.dt[a:b].sum())))
    retract = STATES.index("RETRACT")
    retracts = int(np.count_nonzero((states[1:] == retract) & (states[:-1] != retract))
                   + (states[0] == retract))
    m = run.machine
    return RotationReplay(trace=trace, params=params, median=median, states=states,
                          reversal=reversal, spike=spike, jam=jam, reversals=excursions,
                          spikes_ignored=m.spikes_ignored, retracts=retracts, jams=m.jams)
