"""The configuration of one run: what to do, with which parameters, from which profile.

:class:`RunConfig` gathers everything the loop needs, in SI, validated once before anything
moves: the mode and its controller parameters, the tool and sensor frames and the payload from
the calibration profile, the safety limits, the rate, the duration and the log. Building one
from options is :func:`run_config`; a bad value is refused in one line naming the option
(docs/control.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from dentical.control.admittance import DRAG, AdmittanceParams
from dentical.control.drilling import DEADBAND as DRILL_DEADBAND
from dentical.control.drilling import DrillParams
from dentical.control.filters import DEADBAND_ON
from dentical.control.rotation import RotationParams
from dentical.control.supervisor import SafetyLimits
from dentical.errors import InputError
from dentical.io.profile import Profile
from dentical.io.units import DEG
from dentical.kinematics.api import tool_transform_from_settrf
from dentical.kinematics.payload import GravityParams, T_flange_sensor_from_section
from dentical.sim.sensor import HANDPIECE

__all__ = ["DEFAULT_Q0_DEG", "DEFAULT_TRF_MM_DEG", "RunConfig", "rotation_params", "run_config"]

#: the start pose: flange pointing down over the workspace, far from every singularity
DEFAULT_Q0_DEG = (0.0, 10.0, 10.0, 0.0, 70.0, 0.0)
#: the tool frame when a drag run has no profile: the sample handpiece (mm, deg)
DEFAULT_TRF_MM_DEG = (79.9, 0.1, 77.9, 3.0, -4.0, 0.0)
#: half-size of the workspace box around the start tip (m)
BOX_HALF = 0.06


@dataclass(frozen=True)
class RunConfig:
    """One run, in SI (see the module docstring).

    Attributes
    ----------
    mode : {"drag", "drill"}
    duration : float
        s.
    rate : float
        Control rate (Hz).
    seed : int
    q0 : tuple of float
        Start joints (rad).
    T_flange_tool, T_flange_sensor : ndarray, shape (4, 4)
        From ``[axis]`` and ``[gravity].sensor_mount`` (m).
    gravity : GravityParams
        The payload estimate the controller compensates (``[gravity]``).
    admittance : AdmittanceParams
        Drag mode's M and B.
    drill : DrillParams
    rotation : RotationParams
    limits : SafetyLimits
    notes : list of str
        What was assumed (no ``[gravity]``, the default tool...), for the user.
    """

    mode: str
    duration: float
    rate: float
    seed: int
    q0: tuple[float, ...]
    T_flange_tool: np.ndarray
    T_flange_sensor: np.ndarray
    gravity: GravityParams
    admittance: AdmittanceParams = DRAG
    drill: DrillParams = field(default_factory=DrillParams)
    rotation: RotationParams = field(default_factory=RotationParams)
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    deadband: tuple[float, ...] = DEADBAND_ON
    tare_time: float = 0.2
    log_every: int = 1
    realtime: bool = False
    inject: str | None = None
    notes: tuple[str, ...] = ()

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return 1.0 / self.rate


def _positive(name: str, value: float, lo: float, hi: float, unit: str, *,
              zero_ok: bool = False) -> float:
    """``value`` in (lo, hi] (or [lo, hi] with ``zero_ok``), else a one-line InputError."""
    ok = isinstance(value, (int, float)) and math.isfinite(value) and value <= hi and (
        value >= lo if zero_ok else value > lo)
    if not ok:
        low = f"at least {lo:g}" if zero_ok else f"more than {lo:g}"
        raise InputError(f"{name} {value:g}: expected {low} and at most {hi:g} {unit}")
    return float(value)


def run_config(
    *,
    mode: str,
    duration: float,
    rate: float,
    seed: int,
    profile: Profile | None,
    reverse: bool = True,
    mass: float | None = None,
    damping: float | None = None,
    deadband: float | None = None,
    threshold_mA: float = 400.0,
    debounce_ms: float = 5.0,
    reverse_deg: float | None = 90.0,
    reverse_ms: float | None = None,
    max_reversals: int = 3,
    window_s: float = 2.0,
    force_limit: float | None = None,
    log_every: int = 1,
    realtime: bool = False,
    inject: str | None = None,
) -> RunConfig:
    """Validate the options of ``dentical run`` and build the configuration.

    Parameters
    ----------
    mass, damping : float, optional
        Drag mode's translational M (kg) and B (N·s/m); the rotational axes keep the preset.
    deadband : float, optional
        Drag mode's force deadband pick-up on x, y, z (N, 0 to 40: the Mini40's Fx, Fy range);
        the drop-out is half of it and the torques keep theirs.
    threshold_mA, debounce_ms, reverse_deg, reverse_ms, max_reversals, window_s
        The file-rotation guard (docs/control.md#state-machine).
    force_limit : float, optional
        The hard force stop (N); default 5 N.

    Raises
    ------
    InputError
        One line naming the option, or a drill run whose profile has no ``[axis]``.
    """
    if mode not in ("drag", "drill"):
        raise InputError(f"--mode {mode!r}: expected drag or drill")
    duration = _positive("--duration", duration, 0.0, 3600.0, "s")
    rate = _positive("--rate", rate, 0.0, 10_000.0, "Hz")
    if rate < 10.0:
        raise InputError(f"--rate {rate:g}: at least 10 Hz (the velocity timeout is 50 ms)")
    if not isinstance(log_every, int) or log_every < 1:
        raise InputError(f"--log-every {log_every!r}: a whole number of ticks, at least 1")
    notes: list[str] = []
    axis = profile.axis if profile is not None else None
    if axis is None:
        if mode == "drill":
            where = profile.path if profile is not None else "no --profile"
            raise InputError(f"drilling needs the insertion axis: {where} has no [axis]",
                             remedy="axis")
        notes.append("no [axis] in the profile: the tool frame is the sample handpiece's "
                     "SetTrf(" + ",".join(f"{v:g}" for v in DEFAULT_TRF_MM_DEG) + ")")
        T_flange_tool = tool_transform_from_settrf(DEFAULT_TRF_MM_DEG)
    else:
        T_flange_tool = tool_transform_from_settrf(axis.settrf_mm_deg)
    gsec = profile.gravity if profile is not None else None
    if gsec is None:
        notes.append("no [gravity] in the profile: compensating the nominal handpiece payload")
        gravity, T_flange_sensor = HANDPIECE, np.eye(4)
    else:
        gravity, T_flange_sensor = (GravityParams.from_section(gsec),
                                    T_flange_sensor_from_section(gsec))
    adm = DRAG
    if mass is not None or damping is not None:
        M, B = list(adm.M), list(adm.B)
        if mass is not None:
            M[:3] = [_positive("--mass", mass, 0.0, 100.0, "kg")] * 3
        if damping is not None:
            B[:3] = [_positive("--damping", damping, 0.0, 1e5, "N·s/m")] * 3
        adm = replace(adm, M=tuple(M), B=tuple(B))
    band = DRILL_DEADBAND if mode == "drill" else DEADBAND_ON
    if deadband is not None:
        on = _positive("--deadband", deadband, 0.0, 40.0, "N", zero_ok=True)
        if mode == "drag":
            band = (on,) * 3 + band[3:]
    rot = rotation_params(reverse=reverse, threshold_mA=threshold_mA, debounce_ms=debounce_ms,
                          reverse_deg=reverse_deg, reverse_ms=reverse_ms,
                          max_reversals=max_reversals, window_s=window_s)
    limits = SafetyLimits() if force_limit is None else SafetyLimits(
        force_hard=_positive("--force-limit", force_limit, 0.0, 100.0, "N"),
        force_soft=min(3.0, 0.6 * force_limit))
    return RunConfig(
        mode=mode, duration=duration, rate=rate, seed=seed,
        q0=tuple(v * DEG for v in DEFAULT_Q0_DEG), T_flange_tool=T_flange_tool,
        T_flange_sensor=T_flange_sensor, gravity=gravity, admittance=adm, rotation=rot,
        limits=limits, deadband=band,
        log_every=log_every, realtime=realtime, inject=inject, notes=tuple(notes),
    )


def rotation_params(
    *,
    reverse: bool = True,
    threshold_mA: float = 400.0,
    debounce_ms: float = 5.0,
    reverse_deg: float | None = 90.0,
    reverse_ms: float | None = None,
    max_reversals: int = 3,
    window_s: float = 2.0,
) -> RotationParams:
    """The file-rotation guard from the options of ``run`` and ``replay rotation``.

    Parameters
    ----------
    reverse : bool
        False: never reverse (``--no-reverse``); jams are still counted.
    threshold_mA, debounce_ms : float
        Jam current (mA) and how long the median must stay over it (ms).
    reverse_deg, reverse_ms : float or None
        A reversal's angle (deg) and time (ms); the first reached ends it.
    max_reversals : int
        Reversals within ``window_s`` (s) that end in RETRACT.

    Raises
    ------
    InputError
        One line naming the option (docs/control.md#state-machine).
    """
    return RotationParams(
        threshold=_positive("--threshold-mA", threshold_mA, 0.0, 1e5, "mA") * 1e-3,
        debounce=_positive("--debounce-ms", debounce_ms, 0.0, 1e4, "ms", zero_ok=True) * 1e-3,
        reverse_angle=None if reverse_deg is None else
        _positive("--reverse-deg", reverse_deg, 0.0, 3600.0, "deg") * DEG,
        reverse_time=None if reverse_ms is None else
        _positive("--reverse-ms", reverse_ms, 0.0, 1e4, "ms") * 1e-3,
        max_reversals=max_reversals, window=_positive("--window", window_s, 0.0, 3600.0, "s"),
        enabled=reverse,
    )


def workspace_box(tip0: np.ndarray) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The tool-tip box around the start tip (m, base frame): ±60 mm."""
    lo = tuple(float(v - BOX_HALF) for v in tip0)
    hi = tuple(float(v + BOX_HALF) for v in tip0)
    return lo, hi

