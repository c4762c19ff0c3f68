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

``enabled=False`` (the ``--no-reverse`` equivalent) keeps the spindle in ``CUT`` whatever the
current, so that files break in simulation; jams are still counted in ``jams``.

Units: A, s, rpm (signed: + clockwise, the cutting direction), rad for the reverse angle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

from dentical.errors import InputError

__all__ = [
    "STATES",
    "RotationCommand",
    "RotationParams",
    "RotationState",
    "RotationStateMachine",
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
