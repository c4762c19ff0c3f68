"""Drill mode: pecking along tool +z toward the working length, compliant laterally.

docs/control.md#drilling-and-self-alignment. The twist that :class:`DrillController` returns
(TRF axes, at the file tip) combines:

* **x, y, θx, θy** — the admittance law (:class:`~dentical.control.admittance.Admittance`, the
  :data:`~dentical.control.admittance.DRILL` preset) with a zero force set-point, so that
  contact with the canal wall moves the file toward the canal's axis (self-alignment);
* **z** — the peck law below;
* **θz** — 0: the spindle turns the file, the arm does not.

Sign convention (docs/conventions.md#twists-and-wrenches): the wrench is the force applied *to*
the tool by the environment, and tool +z points deeper into the canal. While the file presses
in, the tooth's reaction pushes it back out, along −z: it reads as a **negative** fz. The peck
law works on the axial resistance ``F = −fz`` (N, > 0 while pressing in); a positive fz (a pull
deeper) is treated as no resistance.

Axial feed law (continuous in F, so that it cannot chatter at the limit)::

    F ≤ F_set             v_z = feed_speed
    F_set < F ≤ F_lim     v_z = feed_speed·(F_lim − F)/(F_lim − F_set)      (slow down)
    F > F_lim             v_z = −retract_speed·min(1, (F − F_lim)/(F_lim − F_set))   (back off)

Pecking, on the depth d along the start's +z (m, relative to the start), phases in
:attr:`DrillController.state`:

* ``advance`` — feed law toward the stroke goal; the first goal is ``d₀ + peck``;
* ``retract`` — at retract speed, back by ``retract``; then the next goal is
  ``goal − retract + peck`` (each stroke advances ``peck`` from where the last retract ended,
  so the file gains ``peck − retract`` per stroke), capped at the working length;
* ``done`` — the working length is reached: z holds (it only backs off above the limit);
* ``pull_back`` — entered when the rotation state machine asks for it
  (``pull_back`` turning True, docs/control.md#state-machine): back by
  ``pull_back_distance`` at retract speed, hold while the request lasts, then return to the
  interrupted phase with its goal;
* ``withdraw`` / ``withdrawn`` — after :meth:`DrillController.withdraw` (the rotation alarm):
  back to the start depth at retract speed, then hold.

No clock: every duration comes from the dt passed in, so a run is reproducible bit for bit.
Units: m, m/s, N, s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

from dentical.control.admittance import DRILL, Admittance, AdmittanceParams
from dentical.errors import InputError

__all__ = [
    "DrillController",
    "DrillParams",
    "DrillState",
    "PHASES",
    "feed_velocity",
]

#: phase names of :attr:`DrillController.state`
PHASES = ("advance", "retract", "pull_back", "done", "withdraw", "withdrawn")

#: depth tolerance (m) when comparing with goals: 1 nm absorbs the rounding of d + v·dt
_EPS = 1e-9

#: deadband of the drill mode (N, N·m; docs/control.md#drilling-and-self-alignment). The canal
#: aligns the file with lateral forces of a few tenths of a newton at the tip and moments of a
#: few mN·m from the shaft at the orifice: drag's 1 %-of-full-scale band (0.4 N, 20 mN·m)
#: would hide both. It holds after the run's tare (the compensated wrench zeroed at the start
#: pose): 3σ of the sensor noise carried to the tip and low-passed (≈ 5 mN, 0.05 mN·m).
DEADBAND = (0.01, 0.01, 0.4, 0.0001, 0.0001, 0.02)

#: axes the drill mode leaves to the lateral admittance (x, y, θx, θy); z and θz are its own
_LATERAL = (True, True, False, True, True, False)


@dataclass(frozen=True)
class DrillParams:
    """Drill-mode parameters (SI), validated on construction.

    Attributes
    ----------
    target_depth : float
        Working length to reach, along tool +z from the start (m); default 18 mm.
    peck : float
        Advance per stroke (m); default 1.5 mm.
    retract : float
        Withdrawal after each stroke (m), < ``peck``; default 1 mm.
    feed_speed : float
        Advance speed below the force set-point (m/s); default 0.5 mm/s.
    retract_speed : float
        Speed of retracts, pull-backs, withdrawal and the fastest back-off (m/s); default 2 mm/s.
    force_setpoint : float
        Axial resistance ``−fz`` up to which the file feeds at full speed (N); default 1 N, the
        design document's ``Fz_des``.
    force_limit : float
        Axial resistance at which advancing stops; above it the arm backs off (N); default
        2.5 N, below the safety layer's 3 N soft stop (docs/control.md#safety-layer, feature 10)
        and inside the 1.25–3.05 N measured while drilling.
    pull_back_distance : float
        Distance of a pull-back requested by the rotation state machine (m); default 0.5 mm.
    lateral : AdmittanceParams
        Admittance of x, y, θx, θy (its z and θz are forced non-compliant); default
        :data:`~dentical.control.admittance.DRILL`.
    """

    target_depth: float = 0.018
    peck: float = 2.0e-3
    retract: float = 0.5e-3
    feed_speed: float = 1.0e-3
    retract_speed: float = 2.0e-3
    force_setpoint: float = 1.0
    force_limit: float = 2.5
    pull_back_distance: float = 0.5e-3
    lateral: AdmittanceParams = DRILL

    def __post_init__(self):
        def positive(name: str, unit: str, allow_zero: bool = False) -> float:
            v = getattr(self, name)
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise InputError(f"drilling: {name} must be a number ({unit}), got {v!r}") from None
            ok = (0.0 <= v if allow_zero else 0.0 < v) and v < math.inf
            if not ok:
                raise InputError(f"drilling: {name} = {v!r} {unit} must be a finite number "
                                 f"{'≥' if allow_zero else '>'} 0")
            object.__setattr__(self, name, v)
            return v

        positive("target_depth", "m")
        peck = positive("peck", "m")
        retract = positive("retract", "m", allow_zero=True)
        positive("feed_speed", "m/s")
        positive("retract_speed", "m/s")
        sp = positive("force_setpoint", "N", allow_zero=True)
        lim = positive("force_limit", "N")
        positive("pull_back_distance", "m", allow_zero=True)
        if not retract < peck:
            raise InputError(f"drilling: retract = {retract:g} m must be less than peck = "
                             f"{peck:g} m, or the file never gets deeper")
        if not sp < lim:
            raise InputError(f"drilling: force_setpoint = {sp:g} N must be below "
                             f"force_limit = {lim:g} N")
        if not isinstance(self.lateral, AdmittanceParams):
            raise InputError("drilling: lateral must be AdmittanceParams")


def feed_velocity(F: float, params: DrillParams) -> float:
    """Axial velocity of the feed law for an axial resistance F (module notes).

    Parameters
    ----------
    F : float
        Axial resistance ``−fz`` (N): > 0 while the tooth pushes the file back.
    params : DrillParams

    Returns
    -------
    float
        Commanded velocity along tool +z (m/s): ``feed_speed`` at or below the set-point,
        falling linearly to 0 at the limit, negative (backing off) above it, never faster
        than ``−retract_speed``.
    """
    sp, lim = params.force_setpoint, params.force_limit
    if F <= sp:
        return params.feed_speed
    if F <= lim:
        return params.feed_speed * (lim - F) / (lim - sp)
    over = (F - lim) / (lim - sp)
    return -params.retract_speed * (over if over < 1.0 else 1.0)


@dataclass
class DrillState:
    """Mutable state of :class:`DrillController` (m for depths).

    Attributes
    ----------
    phase : str
        One of :data:`PHASES`.
    goal : float or None
        Depth the current stroke advances to (None before the first step).
    retract_to : float
        Depth the current retract goes back to.
    resume : str
        Phase a pull-back returns to.
    pull_back_from : float
        Depth where the current pull-back began.
    pull_back_prev : bool
        The previous tick's pull-back request (a pull-back starts on its rising edge).
    strokes : int
        Completed advances (one per peck).
    """

    phase: str = "advance"
    goal: float | None = None
    retract_to: float = 0.0
    resume: str = "advance"
    pull_back_from: float = 0.0
    pull_back_prev: bool = False
    strokes: int = 0


class DrillController:
    """Drill-mode twist: lateral admittance plus the pecking z law (module notes).

    Parameters
    ----------
    params : DrillParams
    """

    __slots__ = ("params", "lateral", "s")

    def __init__(self, params: DrillParams | None = None):
        self.params = DrillParams() if params is None else params
        lat = self.params.lateral
        mask = tuple(c and keep for c, keep in zip(lat.compliant, _LATERAL))
        self.lateral = Admittance(replace(lat, compliant=mask))
        self.s = DrillState()

    @property
    def state(self) -> str:
        """Current phase name (for the log)."""
        return self.s.phase

    @property
    def done(self) -> bool:
        """True once the working length has been reached."""
        return self.s.phase == "done"

    def reset(self) -> None:
        """Start over: the next step's depth is the new reference for the first stroke."""
        self.lateral.reset()
        self.s = DrillState()

    def withdraw(self) -> None:
        """Abort: back to the start depth (0) at retract speed, then hold (the rotation alarm)."""
        self.s.phase = "withdraw"

    def step(
        self,
        depth: float,
        wrench_tool_filtered: Sequence[float],
        dt: float,
        pull_back: bool = False,
        fz_axial: float | None = None,
    ) -> tuple[float, ...]:
        """One tick of the drill mode.

        Parameters
        ----------
        depth : float
            Current depth of the file tip along the start's tool +z, relative to the start (m).
        wrench_tool_filtered : sequence of 6 float
            Filtered wrench applied to the tool, at the tip in TRF axes (N, N·m); its x, y, θx,
            θy drive the lateral admittance, and its fz the feed law unless ``fz_axial`` is
            given.
        dt : float
            Tick length (s), > 0.
        pull_back : bool
            The rotation state machine's request (:class:`~dentical.control.rotation.RotationCommand`);
            a pull-back starts when it turns True.
        fz_axial : float, optional
            fz for the feed law (N, applied-force sign), e.g. the low-passed wrench before the
            deadband (:attr:`~dentical.control.filters.WrenchFilter.smoothed`), which does not
            understate the tooth's reaction by the band.

        Returns
        -------
        tuple of 6 float
            Twist ``[v; ω]`` in TRF axes (m/s, rad/s); ω_z = 0.
        """
        lat = self.lateral.step(wrench_tool_filtered, dt)  # validates dt
        p, s = self.params, self.s
        fz = wrench_tool_filtered[2] if fz_axial is None else fz_axial
        F = -fz if fz < 0.0 else 0.0  # resistance to insertion; a pull deeper counts as none
        if s.goal is None:
            s.goal = min(p.target_depth, depth + p.peck)
        if pull_back and not s.pull_back_prev and s.phase not in ("withdraw", "withdrawn"):
            if s.phase != "pull_back":
                s.resume = s.phase
            s.phase = "pull_back"
            s.pull_back_from = depth
        s.pull_back_prev = bool(pull_back)

        phase = s.phase
        if phase == "advance":
            if depth >= s.goal - _EPS:
                s.strokes += 1
                if s.goal >= p.target_depth - _EPS:
                    phase = "done"
                else:
                    phase = "retract"
                    s.retract_to = s.goal - p.retract
        elif phase == "retract":
            if depth <= s.retract_to + _EPS:
                phase = "advance"
                s.goal = min(p.target_depth, s.retract_to + p.peck)
        elif phase == "pull_back":
            if depth <= s.pull_back_from - p.pull_back_distance + _EPS and not pull_back:
                phase = s.resume
        elif phase == "withdraw":
            if depth <= _EPS:
                phase = "withdrawn"
        s.phase = phase

        # z velocity of the (possibly new) phase; approaches are capped so that one tick never
        # carries the commanded motion past its goal
        if phase == "advance":
            vz = feed_velocity(F, p)
            if vz > 0.0:
                cap = (s.goal - depth) / dt
                vz = vz if vz < cap else (cap if cap > 0.0 else 0.0)
        elif phase == "retract":
            vz = -_capped(p.retract_speed, depth - s.retract_to, dt)
        elif phase == "pull_back":
            vz = -_capped(p.retract_speed, depth - (s.pull_back_from - p.pull_back_distance), dt)
        elif phase == "withdraw":
            vz = -_capped(p.retract_speed, depth, dt)
        else:  # done, withdrawn: hold, but still back off from an excessive axial force
            vz = feed_velocity(F, p)
            vz = vz if vz < 0.0 else 0.0
        # a retract or pull-back that is slower than the force law's back-off yields to it
        if phase in ("retract", "pull_back", "withdraw"):
            vb = feed_velocity(F, p)
            if vb < vz:
                vz = vb
        return (lat[0], lat[1], vz, lat[3], lat[4], 0.0)


def _capped(speed: float, remaining: float, dt: float) -> float:
    """``speed``, reduced so that one tick does not pass the goal ``remaining`` away (≥ 0)."""
    if remaining <= 0.0:
        return 0.0
    cap = remaining / dt
    return speed if speed < cap else cap
