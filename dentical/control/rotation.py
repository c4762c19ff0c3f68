"""File-rotation state machine: cut, reverse on a jam, retract after repeated jams.

docs/control.md#state-machine, with the real rig's figures of
docs/control.md#current-on-the-real-rig. States (:data:`STATES`):

* ``IDLE`` — spindle stopped; :meth:`RotationStateMachine.start` leaves it.
* ``START`` — motor start at the cut speed; the detector is blanked (``blanking``, 50 ms) so the
  start-up inrush (≈ 1.8 A for 10–20 ms) is not taken for a jam; then ``CUT``.
* ``CUT`` — clockwise at ``cut_rpm``; the detector watches the filtered current.
* ``REVERSE`` — counter-clockwise at ``reverse_rpm`` for ``reverse_angle`` or ``reverse_time``,
  whichever ends first; a reversal is a start too, so the detector is blanked again.
* ``RESUME`` — clockwise again (another start: blanked), asking the arm to pull back along TRF
  z (``pull_back``) for ``pull_back_time``; a jam here reverses again; then ``CUT``.
* ``RETRACT`` — after the ``max_reversals``-th reversal within ``window`` seconds, once that
  reversal has freed the file: spindle stopped, arm out, alarm. Latched until :meth:`reset`.

Jam detector (in ``CUT`` and ``RESUME``, outside blanking):

* a **median of 3** samples: a single-sample artefact (up to 10 A on the rig) never passes,
  while a real excursion (20–40 ms, 2–4 samples at the rig's 100 Hz) does;
* **debounce**: the median must stay over ``threshold`` (0.400 A, ≈ 10 σ above the idle
  37 ± 35 mA) for ``debounce`` seconds (5 ms) of sample time, each sample counting its dt. At
  100 Hz one median sample over the threshold suffices (10 ms ≥ 5 ms), i.e. two raw samples; at
  1 kHz it takes about six. Either way a 20 ms excursion is caught and a one-sample spike is not.

Every time is in seconds of sample time, accumulated from the dt of each step (no clock), so
the same recorded trace gives the same decisions at 100 Hz and at 1 kHz (to within a sample),
and a seeded run reproduces bit for bit; :func:`run_trace` replays a trace open-loop.

:func:`replay_trace` does the same on arrays, fast: it steps the machine sample by sample
except over stretches where nothing can change (in ``CUT``, or in ``RESUME`` until its
pull-back time is up; judged; with this and the two previous raw samples under the threshold:
the median cannot pass it, no jam can start and no spike can be judged). Over such a stretch
it advances the state exactly as the steps would (the same sums of dt, in the same order), so
it gives the same states, events and final state bit for bit as stepping every sample
(``fast=False``; tests/control/test_rotation.py proves it).

``enabled=False`` (the ``--no-reverse`` equivalent) keeps the spindle in ``CUT`` whatever the
current, so that files break in simulation; jams are still counted in ``jams``.

Units: A, s, rpm (signed: + clockwise, the cutting direction), rad for the reverse angle.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from dentical.errors import InputError

__all__ = [
    "STATES",
    "RotationCommand",
    "RotationParams",
    "RotationState",
    "RotationStateMachine",
    "TraceReplay",
    "median3",
    "replay_trace",
    "run_trace",
]

STATES = ("IDLE", "START", "CUT", "REVERSE", "RESUME", "RETRACT")

#: slack on time comparisons (s): absorbs the rounding of sums of dt (50 × 0.001 ≠ 0.05)
_EPS = 1e-9


class RotationCommand(NamedTuple):
    """What the spindle and the arm should do after one step.

    Attributes
    ----------
    rpm : float
        Spindle speed, signed: > 0 clockwise (cutting), < 0 counter-clockwise, 0 stopped.
    pull_back : bool
        The arm should withdraw along TRF z (``RESUME``; and ``RETRACT``, where the alarm asks
        for a full withdrawal, :meth:`dentical.control.drilling.DrillController.withdraw`).
    alarm : bool
        Repeated jams: stop, retract, tell the operator.
    state : str
        One of :data:`STATES`.
    """

    rpm: float
    pull_back: bool
    alarm: bool
    state: str


@dataclass(frozen=True)
class RotationParams:
    """Parameters of the rotation state machine (SI), validated on construction.

    Attributes
    ----------
    cut_rpm : float
        Cutting speed, clockwise (rpm); default 300, inside the 250–500 rpm of endodontic
        motors (docs/control.md#torques-and-fracture).
    reverse_rpm : float
        Reversal speed magnitude (rpm); default 300.
    reverse_angle : float or None
        Angle of a reversal (rad); default π/2 (90°, 50 ms at 300 rpm).
    reverse_time : float or None
        Duration of a reversal (s); default None. With both given, the first reached ends it.
    threshold : float
        Jam current (A); default 0.400, the real rig's.
    debounce : float
        Time the median current must stay over the threshold (s); default 0.005.
    blanking : float
        Detector blanking after every start, reversal and resume (s); default 0.050, over the
        10–20 ms inrush plus the median's delay at 100 Hz.
    max_reversals : int
        Reversals within ``window`` that end in ``RETRACT``; default 3.
    window : float
        Window for ``max_reversals`` (s); default 2.
    pull_back_time : float
        Length of ``RESUME``, during which the arm is asked to pull back (s); default 0.25
        (0.5 mm at the drill mode's 2 mm/s retract speed).
    enabled : bool
        False: never reverse (stay in ``CUT``).
    """

    cut_rpm: float = 300.0
    reverse_rpm: float = 300.0
    reverse_angle: float | None = math.pi / 2
    reverse_time: float | None = None
    threshold: float = 0.400
    debounce: float = 0.005
    blanking: float = 0.050
    max_reversals: int = 3
    window: float = 2.0
    pull_back_time: float = 0.25
    enabled: bool = True

    def __post_init__(self):
        def number(name: str, unit: str, *, zero_ok: bool = False, optional: bool = False):
            v = getattr(self, name)
            if v is None and optional:
                return None
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise InputError(f"rotation: {name} must be a number ({unit}), got {v!r}") from None
            if not ((0.0 <= v if zero_ok else 0.0 < v) and v < math.inf):
                raise InputError(f"rotation: {name} = {v!r} {unit} must be a finite number "
                                 f"{'≥' if zero_ok else '>'} 0")
            object.__setattr__(self, name, v)
            return v

        number("cut_rpm", "rpm")
        number("reverse_rpm", "rpm")
        angle = number("reverse_angle", "rad", optional=True)
        time = number("reverse_time", "s", optional=True)
        if angle is None and time is None:
            raise InputError("rotation: give reverse_angle (rad) or reverse_time (s), or both")
        number("threshold", "A")
        number("debounce", "s", zero_ok=True)
        number("blanking", "s", zero_ok=True)
        number("window", "s")
        number("pull_back_time", "s", zero_ok=True)
        n = self.max_reversals
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise InputError(f"rotation: max_reversals = {n!r} must be a whole number ≥ 1")
        object.__setattr__(self, "enabled", bool(self.enabled))

    @property
    def reverse_duration(self) -> float:
        """Length of a reversal (s): the angle at ``reverse_rpm`` or the time, the shorter."""
        out = math.inf
        if self.reverse_angle is not None:
            out = self.reverse_angle / (self.reverse_rpm * 2.0 * math.pi / 60.0)
        if self.reverse_time is not None:
            out = min(out, self.reverse_time)
        return out


@dataclass
class RotationState:
    """Mutable state of :class:`RotationStateMachine` (s, A)."""

    state: str = "IDLE"
    t: float = 0.0  #: sample time since construction or reset (s)
    state_time: float = 0.0  #: time in the current state (s)
    since_start: float = math.inf  #: time since the last motor start, reversal or resume (s)
    over_time: float = 0.0  #: time the median has been over the threshold (s)
    jam_latched: bool = False  #: this excursion has been counted
    buf: tuple[float, float] | None = None  #: the two previous raw samples (A)
    last_valid: float = 0.0  #: last finite sample (A), held over a NaN
    hist: tuple = ()  #: (raw over, median over, judged) of the two previous samples
    reversal_times: list[float] = field(default_factory=list)
    retract_after: bool = False  #: this reversal is the max_reversals-th in the window
    reversals: int = 0
    jams: int = 0
    spikes_ignored: int = 0
    invalid_samples: int = 0


class RotationStateMachine:
    """Per-tick file-rotation state machine (module notes).

    Parameters
    ----------
    params : RotationParams
    """

    __slots__ = ("params", "s", "_commands", "_rev_duration")

    def __init__(self, params: RotationParams | None = None):
        self.params = p = RotationParams() if params is None else params
        self._rev_duration = p.reverse_duration
        # the command of each state is constant: built once, returned without allocation
        self._commands = {
            "IDLE": RotationCommand(0.0, False, False, "IDLE"),
            "START": RotationCommand(p.cut_rpm, False, False, "START"),
            "CUT": RotationCommand(p.cut_rpm, False, False, "CUT"),
            "REVERSE": RotationCommand(-p.reverse_rpm, False, False, "REVERSE"),
            "RESUME": RotationCommand(p.cut_rpm, True, False, "RESUME"),
            "RETRACT": RotationCommand(0.0, True, True, "RETRACT"),
        }
        self.s = RotationState()

    # --- read-outs for the log ---

    @property
    def state(self) -> str:
        """Current state name."""
        return self.s.state

    @property
    def command(self) -> RotationCommand:
        """The command of the current state."""
        return self._commands[self.s.state]

    @property
    def reversals(self) -> int:
        """Reversals so far."""
        return self.s.reversals

    @property
    def jams(self) -> int:
        """Jams detected so far (also when reversing is disabled)."""
        return self.s.jams

    @property
    def spikes_ignored(self) -> int:
        """Raw samples over the threshold that the median kept from ever reading over it.

        A sample is judged when it has left the median's window, two samples later.
        """
        return self.s.spikes_ignored

    @property
    def invalid_samples(self) -> int:
        """Non-finite current samples, each replaced by the previous finite one."""
        return self.s.invalid_samples

    # --- commands from the runtime ---

    def start(self) -> None:
        """Start the spindle from ``IDLE`` (``START``, blanked). Ignored in any other state."""
        s = self.s
        if s.state == "IDLE":
            self._enter("START")

    def stop(self) -> None:
        """Stop the spindle (``IDLE``); a latched ``RETRACT`` stays until :meth:`reset`."""
        if self.s.state != "RETRACT":
            self._enter("IDLE")

    def reset(self) -> None:
        """Back to ``IDLE`` with every counter, the alarm and the filter cleared."""
        self.s = RotationState()

    def _enter(self, state: str) -> None:
        s = self.s
        s.state = state
        s.state_time = 0.0
        s.over_time = 0.0
        s.jam_latched = False
        if state in ("START", "REVERSE", "RESUME"):
            s.since_start = 0.0  # a motor start or direction change: blank the detector

    # --- the tick ---

    def step(self, current_A: float, dt: float) -> RotationCommand:
        """Advance one sample.

        Parameters
        ----------
        current_A : float
            Motor current (A), the torque proxy; a non-finite value is replaced by the
            previous finite one and counted in :attr:`invalid_samples`.
        dt : float
            Time since the previous sample (s), > 0.

        Returns
        -------
        RotationCommand
            For the state after this sample.
        """
        if not 0.0 < dt < math.inf:
            raise InputError(f"rotation: dt = {dt!r} s must be a positive, finite time step")
        p, s = self.params, self.s
        x = current_A
        if x - x != 0.0:  # NaN or inf
            x = s.last_valid
            s.invalid_samples += 1
        else:
            s.last_valid = x
        s.t += dt
        s.state_time += dt
        s.since_start += dt

        # median of the last three raw samples (the first sample fills the window)
        buf = s.buf
        a, b = (x, x) if buf is None else buf
        s.buf = (b, x)
        lo, hi = (a, b) if a <= b else (b, a)
        m = lo if x < lo else (hi if x > hi else x)
        thr = p.threshold

        # transitions that time drives
        state = s.state
        if state == "START":
            if s.since_start >= p.blanking - _EPS:
                s.state = state = "CUT"  # since_start carries on: the blanking is the start's
                s.state_time = 0.0
        elif state == "REVERSE":
            if s.state_time >= self._rev_duration - _EPS:
                self._enter("RETRACT" if s.retract_after else "RESUME")
                state = s.state
        elif state == "RESUME":
            if s.state_time >= p.pull_back_time - _EPS:
                s.state = state = "CUT"
                s.state_time = 0.0

        # the jam detector
        judged = (state == "CUT" or state == "RESUME") and s.since_start >= p.blanking - _EPS
        over = judged and m > thr
        if over:
            s.over_time += dt
            if not s.jam_latched and s.over_time >= p.debounce - _EPS:
                s.jam_latched = True
                s.jams += 1
                if p.enabled:
                    self._reverse()
        else:
            s.over_time = 0.0
            s.jam_latched = False

        # spike accounting: a raw sample leaves the median's window two samples after it came
        h = s.hist
        med_over = m > thr
        if len(h) == 2:
            (r0, m0, j0), (_, m1, _) = h
            if j0 and r0 and not (m0 or m1 or med_over):
                s.spikes_ignored += 1
            s.hist = (h[1], (x > thr, med_over, judged))
        else:
            s.hist = (*h, (x > thr, med_over, judged))
        return self._commands[s.state]

    def _reverse(self) -> None:
        """A jam: start a reversal, and decide whether it is the last before ``RETRACT``."""
        p, s = self.params, self.s
        s.reversals += 1
        times = [t for t in s.reversal_times if t > s.t - p.window + _EPS]
        times.append(s.t)
        s.reversal_times = times
        s.retract_after = len(times) >= p.max_reversals
        self._enter("REVERSE")


def run_trace(
    current_A: Sequence[float],
    dt: float | Sequence[float],
    params: RotationParams | None = None,
    start: bool = True,
) -> tuple[list[RotationCommand], RotationStateMachine]:
    """Replay a recorded current trace open-loop through a fresh state machine.

    Parameters
    ----------
    current_A : sequence of float, shape (N,)
        Motor current samples (A).
    dt : float or sequence of float, shape (N,)
        Sample period (s), or the time since the previous sample for each sample.
    params : RotationParams, optional
    start : bool
        Start the spindle before the first sample (the trace begins at a motor start).

    Returns
    -------
    commands : list of RotationCommand, length N
    machine : RotationStateMachine
        After the last sample (its counters).
    """
    sm = RotationStateMachine(params)
    if start:
        sm.start()
    currents = [float(c) for c in current_A]
    if isinstance(dt, (int, float)):
        dts = [float(dt)] * len(currents)
    else:
        dts = [float(d) for d in dt]
        if len(dts) != len(currents):
            raise InputError(f"rotation: {len(currents)} current samples but {len(dts)} dt values")
    return [sm.step(c, d) for c, d in zip(currents, dts)], sm


#: shortest quiet stretch worth skipping in :func:`replay_trace` (shorter ones are stepped)
_MIN_SKIP = 8


class TraceReplay(NamedTuple):
    """What :func:`replay_trace` found, sample by sample.

    Attributes
    ----------
    states : ndarray of int8, shape (N,)
        Index into :data:`STATES` of the state after each sample.
    jam : ndarray of bool, shape (N,)
        A jam was detected at this sample (a reversal began, unless reversing is disabled).
    spike : ndarray of bool, shape (N,)
        This raw sample was over the threshold and counted in ``spikes_ignored`` (the machine
        judges it two samples later, when it leaves the median's window).
    machine : RotationStateMachine
        After the last sample (its counters and state).
    """

    states: np.ndarray
    jam: np.ndarray
    spike: np.ndarray
    machine: RotationStateMachine


def median3(current_A: np.ndarray) -> np.ndarray:
    """The detector's median of 3, for a whole trace (A, shape (N,) → (N,)).

    Sample k's median is that of samples k-2, k-1 and k, the first sample standing in for the
    two before it, exactly as :meth:`RotationStateMachine.step` computes it (finite samples).
    """
    x = np.asarray(current_A, dtype=float)
    if len(x) == 0:
        return x.copy()
    a = np.concatenate((x[:1], x[:1], x[:-2]))[: len(x)]
    b = np.concatenate((x[:1], x[:-1]))
    return np.clip(x, np.minimum(a, b), np.maximum(a, b))


def replay_trace(
    current_A: Sequence[float] | np.ndarray,
    dt: float | Sequence[float] | np.ndarray,
    params: RotationParams | None = None,
    *,
    start: bool = True,
    fast: bool = True,
) -> TraceReplay:
    """Replay a current trace open-loop, as :func:`run_trace`, on arrays and fast.

    Parameters
    ----------
    current_A : array_like, shape (N,)
        Motor current samples (A); non-finite ones are held as in
        :meth:`RotationStateMachine.step`.
    dt : float or array_like, shape (N,)
        Sample period (s), or the time since the previous sample for each sample; > 0.
    params : RotationParams, optional
    start : bool
        Start the spindle before the first sample.
    fast : bool
        Skip the stretches where nothing can change (module notes); False steps every sample.
        Both give identical results.

    Returns
    -------
    TraceReplay

    Raises
    ------
    InputError
        A dt that is not a positive finite time, naming the sample; mismatched lengths.
    """
    x = np.asarray(current_A, dtype=float)
    if x.ndim != 1:
        raise InputError(f"rotation: the current trace must be one column, got shape {x.shape}")
    n = len(x)
    d = np.asarray(dt, dtype=float)
    if d.ndim == 0:
        d = np.full(n, float(d))
    elif d.shape != (n,):
        raise InputError(f"rotation: {n} current samples but {d.size} dt values")
    bad = ~((d > 0.0) & (d < math.inf))
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(f"rotation: dt = {float(d[k])!r} s at sample {k} must be a positive, "
                         "finite time step")
    sm = RotationStateMachine(params)
    if start:
        sm.start()
    p, s = sm.params, sm.s
    states = np.empty(n, dtype=np.int8)
    jam = np.zeros(n, dtype=bool)
    spike = np.zeros(n, dtype=bool)
    code = {name: i for i, name in enumerate(STATES)}
    # the samples over the threshold or not finite, where a quiet stretch ends
    loud = np.flatnonzero(~(x <= p.threshold)).tolist() + [n] if fast else [n]
    blank = p.blanking - _EPS
    pull_back_end = p.pull_back_time - _EPS
    quiet = (False, False, True)  # (raw over, median over, judged) of a quiet judged sample
    step = sm.step
    jams, spikes = s.jams, s.spikes_ignored
    k = 0
    while k < n:
        state = s.state
        if (fast and k >= 2 and (state == "CUT" or state == "RESUME") and s.since_start >= blank
                and s.over_time == 0.0 and not s.jam_latched):
            end = loud[bisect_left(loud, k - 2)]  # samples k-2 .. end-1 are quiet
            if end - k >= _MIN_SKIP:
                # exactly what the steps would do: the same additions, in the same order
                seg = d[k:end]
                st = np.cumsum(np.concatenate(([s.state_time], seg)))
                if state == "RESUME":
                    # RESUME ends at the step whose state_time reaches the pull-back time:
                    # skip up to it, and step it
                    m = int(np.searchsorted(st[1:], pull_back_end, side="left"))
                    end, seg, st = k + m, seg[:m], st[:m + 1]
                if end - k >= _MIN_SKIP:
                    s.t = float(np.cumsum(np.concatenate(([s.t], seg)))[-1])
                    s.state_time = float(st[-1])
                    s.since_start = float(np.cumsum(np.concatenate(([s.since_start], seg)))[-1])
                    s.buf = (float(x[end - 2]), float(x[end - 1]))
                    s.last_valid = float(x[end - 1])
                    s.hist = (quiet, quiet)
                    states[k:end] = code[state]
                    k = end
                    continue
        states[k] = code[step(float(x[k]), float(d[k])).state]
        if s.jams != jams:
            jams = s.jams
            jam[k] = True
        if s.spikes_ignored != spikes:
            spikes = s.spikes_ignored
            spike[k - 2] = True
        k += 1
    return TraceReplay(states, jam, spike, sm)
