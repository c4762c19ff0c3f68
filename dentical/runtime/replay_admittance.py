"""Replay a recorded drag log open loop through the live drag controller.

docs/replay.md#drag-logs-admittance. A drag log holds, per sample, the joints the arm reported
and the raw wrench the F/T sensor gave, at a uniform rate: recorded on the rig
(``t, j1..j6, fx..tz``) or written by ``dentical run --log``. :func:`replay_admittance` runs
each row through the objects the live loop builds (:func:`dentical.runtime.pipeline.build_chain`),
in the live loop's order:

1. FK and the tool Jacobian of the recorded joints, the sensor's orientation;
2. the payload compensation and the move to the tool tip (:class:`WrenchCompensator`);
3. the tare on the first ``tare_time`` s (commands zero meanwhile, as live);
4. the supervisor's checks (force, torque, joint limits, workspace box);
5. the low-pass and the deadband, the admittance, and the velocity mapping with every clamp.

So with the parameters of the recording, the replay gives back the commands the live loop
sent (to the log's precision); with others, what the live loop would have commanded at each
recorded state, for the same forces. The loop is open: the recorded arm moved as it did, not
as the new commands would have moved it, and the hand's forces answered the old motion.

The supervisor does not cut the replay short: its first stop is reported (reason and time)
and the rows after it are computed as if it had not happened.

Without ``[gravity]`` the profile has no payload model: the wrench is biased on the first
:data:`BIAS_TIME` s instead (the tare alone, with no weight compensated as the tool turns).

Units: SI inside; :meth:`AdmittanceReplay.csv_text` and :meth:`AdmittanceReplay.document`
speak mm/s, deg/s, N and N·m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from dentical.errors import InputError
from dentical.io.csvio import format_csv, read_table
from dentical.io.profile import Profile
from dentical.kinematics.model_files import load_robot_model
from dentical.kinematics.payload import GravityParams
from dentical.kinematics.robot import SerialRobot
from dentical.runtime.config import RunConfig, run_config
from dentical.runtime.pipeline import build_chain

__all__ = [
    "BIAS_TIME",
    "OUTPUT_COLUMNS",
    "AdmittanceReplay",
    "DragLog",
    "ReplayStop",
    "read_drag_log",
    "replay_admittance",
    "replay_config",
]

#: without [gravity], the wrench is biased on this first part of the log (s)
BIAS_TIME = 0.1
#: the control rates the live loop accepts (Hz), as ``dentical run --rate``
RATE_RANGE = (10.0, 10_000.0)
#: a step of t may differ from the log's period by this fraction (timestamp jitter, rounding
#: of t to a few decimals); a dropped or repeated sample is a step of 0 or 2 periods
STEP_TOLERANCE = 0.25

_DEG = 180.0 / math.pi

#: the -o CSV: (header with its unit, printf format)
OUTPUT_COLUMNS: tuple[tuple[str, str], ...] = (
    ("t_s", "%.6f"),
    *((f"{c}_{u}", "%.6f") for c, u in zip(("fx", "fy", "fz", "tx", "ty", "tz"),
                                          ("N", "N", "N", "Nm", "Nm", "Nm"))),
    *((f"{c}_mm_s", "%.5f") for c in ("vx", "vy", "vz")),
    *((f"{c}_deg_s", "%.5f") for c in ("wx", "wy", "wz")),
    *((f"qd{i}_deg_s", "%.5f") for i in range(1, 7)),
    ("deadband", "%d"), ("clamped", "%d"),
)


@dataclass(frozen=True)
class DragLog:
    """A drag log, read and checked (SI).

    Attributes
    ----------
    source : str
        The file, for messages.
    t : ndarray, shape (N,)
        Time of each row (s), increasing at a uniform rate.
    q : ndarray, shape (N, 6)
        Joints (rad).
    wrench : ndarray, shape (N, 6)
        Raw sensor wrench ``[f; τ]`` in the sensor frame (N, N·m).
    rate : float
        Sample rate (Hz).
    lines : ndarray of int, shape (N,)
        Line of each row in the file.
    """

    source: str
    t: np.ndarray
    q: np.ndarray
    wrench: np.ndarray
    rate: float
    lines: np.ndarray

    def __len__(self) -> int:
        return len(self.t)


def read_drag_log(source: str | Path) -> DragLog:
    """Read a drag log: ``t`` (s), ``j1..j6`` (deg), ``fx..tz`` (N, N·m), unit suffixes allowed.

    Any ``dentical run --log`` file qualifies (``t_s``, ``j1_deg``..., ``fx_N``...); its other
    columns (the tip wrench, the commands, the states) are ignored.

    Parameters
    ----------
    source : str or Path
        A CSV file, or ``-`` for standard input.

    Returns
    -------
    DragLog

    Raises
    ------
    InputError
        A missing column, a cell that is not a finite number, a time that does not increase or
        steps unevenly, or a rate outside 10 Hz–10 kHz: one line naming the file and line.
    """
    tab = read_table(source, require=("joints", "wrench"), min_rows=2)
    if "t" not in tab.columns:
        raise InputError(f"{tab.source}: missing column t (the time of each row, in s; or "
                         "t_ms, t_us)")
    t = tab.columns["t"]
    step = np.diff(t)
    back = np.flatnonzero(step <= 0.0)
    if len(back):
        k = int(back[0]) + 1
        raise InputError(f"{tab.where(k)}: t = {t[k]:.9g} s does not come after the previous "
                         f"row's {t[k - 1]:.9g} s: the rows must be in time order, one per sample")
    period = float(np.median(step))
    uneven = np.flatnonzero(np.abs(step - period) > STEP_TOLERANCE * period)
    if len(uneven):
        k = int(uneven[0]) + 1
        raise InputError(f"{tab.where(k)}: t steps by {step[k - 1] * 1e3:.6g} ms where the log's "
                         f"period is {period * 1e3:.6g} ms: the replay needs evenly sampled rows "
                         "(a dropped or repeated sample?)")
    rate = (len(t) - 1) / float(t[-1] - t[0])
    # a recorder's nominal rate is a whole number of Hz; the mean step of a few thousand
    # timestamps rounded to 0.1 ms misses it by ~1e-5
    if abs(rate - round(rate)) <= 1e-4 * rate:
        rate = float(round(rate))
    lo, hi = RATE_RANGE
    if not lo <= rate <= hi:
        raise InputError(f"{tab.source}: sampled at {rate:.6g} Hz; the controllers run at "
                         f"{lo:g} Hz to {hi:g} Hz")
    return DragLog(source=tab.source, t=t, q=tab.joints(), wrench=tab.wrenches(), rate=rate,
                   lines=tab.lines)


def replay_config(profile: Profile, *, mass: float | None = None, damping: float | None = None,
                  deadband: float | None = None) -> RunConfig:
    """The drag configuration the live loop would run with this profile and these options.

    Built before the log is read, so that a bad option is refused first; its rate (1 kHz)
    becomes the log's in :func:`replay_admittance`.

    Parameters
    ----------
    profile : Profile
        Needs ``[axis]`` (the tool frame); ``[gravity]`` (the payload) is optional.
    mass, damping, deadband : float, optional
        ``--mass`` (kg), ``--damping`` (N·s/m), ``--deadband`` (N), validated as
        ``dentical run`` validates them (:func:`dentical.runtime.config.run_config`).

    Returns
    -------
    RunConfig
        Its ``notes`` say what was assumed (the bias without ``[gravity]``).

    Raises
    ------
    InputError
        No ``[axis]`` (with the remedy), or an option out of range.
    """
    profile.require_axis()
    cfg = run_config(mode="drag", duration=1.0, rate=1000.0, seed=0, profile=profile, mass=mass,
                     damping=damping, deadband=deadband)
    if profile.gravity is None:
        # no payload model: nothing but the bias on the first BIAS_TIME s (the live tare)
        cfg = replace(cfg, gravity=GravityParams(mass=0.0, com=(0.0, 0.0, 0.0)),
                      tare_time=BIAS_TIME,
                      notes=(f"{profile.path} has no [gravity]: the wrench is biased on the first "
                             f"{BIAS_TIME:g} s of the log, and the payload's weight is not "
                             "compensated as the tool turns",))
    return cfg


@dataclass(frozen=True)
class ReplayStop:
    """The supervisor's first stop on a replay: where the live loop would have stopped."""

    row: int
    t: float
    reason: str
    detail: str


@dataclass(frozen=True)
class AdmittanceReplay:
    """The replay of a drag log, row by row (SI).

    Attributes
    ----------
    source : str
    t : ndarray, shape (N,)
        s.
    wrench : ndarray, shape (N, 6)
        Compensated contact wrench at the tool tip in TRF axes (N, N·m); during the tare, before
        the tare is subtracted (as the live log has it).
    twist : ndarray, shape (N, 6)
        The admittance's commanded tool twist in the TRF, before the mapper's clamps (m/s,
        rad/s); zero during the tare.
    qdot : ndarray, shape (N, 6)
        Joint velocities the live loop would command (rad/s), after every clamp.
    deadband : ndarray of bool, shape (N,)
        The deadband held every axis: the admittance's input was zero.
    clamped : ndarray of bool, shape (N,)
        A clamp of the velocity mapper acted: twist, workspace box, joint speed, acceleration
        or soft joint limit.
    rate : float
        Hz.
    tare_rows : int
        Rows of the tare (commands zero).
    stop : ReplayStop or None
        The supervisor's first stop.
    config : RunConfig
    """

    source: str
    t: np.ndarray
    wrench: np.ndarray
    twist: np.ndarray
    qdot: np.ndarray
    deadband: np.ndarray
    clamped: np.ndarray
    rate: float
    tare_rows: int
    stop: ReplayStop | None
    config: RunConfig

    def document(self) -> dict:
        """The ``--json`` summary (N, mm/s, s; see docs/replay.md#drag-logs-admittance)."""
        adm = self.config.admittance
        stop = self.stop
        return {
            "log": self.source,
            "n_rows": len(self.t),
            "rate_hz": self.rate,
            "tare_s": self.tare_rows / self.rate,
            "max_force_N": float(np.max(np.linalg.norm(self.wrench[:, :3], axis=1))),
            "max_speed_mm_s": float(np.max(np.linalg.norm(self.twist[:, :3], axis=1))) * 1e3,
            "deadband_rows": int(np.count_nonzero(self.deadband)),
            "clamped_rows": int(np.count_nonzero(self.clamped)),
            "stop_reason": None if stop is None else stop.reason,
            "stop_t_s": None if stop is None else stop.t,
            "stop_detail": None if stop is None else stop.detail,
            "mass_kg": adm.M[0],
            "damping_Ns_m": adm.B[0],
            "deadband_N": self.config.deadband[0],
            "notes": list(self.config.notes),
        }

    def csv_text(self) -> str:
        """The ``-o`` CSV (:data:`OUTPUT_COLUMNS`): one row per log row."""
        rows = np.column_stack([
            self.t, self.wrench, self.twist[:, :3] * 1e3, self.twist[:, 3:] * _DEG,
            self.qdot * _DEG, self.deadband, self.clamped,
        ])
        return format_csv([c for c, _ in OUTPUT_COLUMNS], rows, [f for _, f in OUTPUT_COLUMNS],
                          negative_zeros=False)


def replay_admittance(log: DragLog, config: RunConfig,
                      robot: SerialRobot | None = None) -> AdmittanceReplay:
    """Run a drag log through the live drag chain, open loop (module docstring).

    Parameters
    ----------
    log : DragLog
    config : RunConfig
        A drag configuration (:func:`replay_config`); it runs at the log's rate.
    robot : SerialRobot, optional
        The arm; default the built-in Meca500 R3.

    Returns
    -------
    AdmittanceReplay

    Raises
    ------
    InputError
        A log no longer than the tare, or joints that are not the robot's.
    """
    if config.mode != "drag":
        raise InputError(f"replay admittance: a drag configuration is needed, got {config.mode}")
    config = replace(config, rate=log.rate, duration=float(log.t[-1] - log.t[0]))
    robot = load_robot_model(None) if robot is None else robot
    if log.q.shape[1] != robot.n:
        raise InputError(f"{log.source}: {log.q.shape[1]} joints, the {robot.name} has {robot.n}")
    n = len(log)
    chain = build_chain(config, robot, log.q[0])
    if n <= chain.tare.ticks:
        raise InputError(f"{log.source}: {n} rows ({(n - 1) / log.rate:.3g} s) at {log.rate:g} Hz; "
                         f"the tare alone takes the first {config.tare_time:g} s "
                         f"({chain.tare.ticks} rows): a drag log must be longer")
    # the live loop's drag tick (runtime/loop.py), with the recorded joints and raw wrench in
    # place of the devices: a fresh sample every row, a robot without error, no late ticks
    kin, comp, R_tool_sensor, filt = chain.kin, chain.comp, chain.R_tool_sensor, chain.filt
    mapper, supervisor, admittance, tare = chain.mapper, chain.supervisor, chain.admittance, chain.tare
    band = filt.deadband
    dt = config.dt
    q_rows, raw_rows, t_rows = log.q, log.wrench.tolist(), log.t.tolist()
    wrench = np.empty((n, 6))
    twist = np.zeros((n, 6))
    qdot = np.zeros((n, robot.n))
    held = np.zeros(n, dtype=bool)
    clamped = np.zeros(n, dtype=bool)
    taring = True
    offset = (0.0,) * 6
    stop = None
    for k in range(n):
        q = q_rows[k]
        T, J = kin.fk_jacobian(q, "tool")
        R_BS = T[:3, :3] @ R_tool_sensor
        w_tip = comp.tool_wrench(R_BS.ravel().tolist(), raw_rows[k])
        if taring:
            if tare.add(w_tip):
                taring = False
                offset = tare.offset
        else:
            w_tip = tuple(a - b for a, b in zip(w_tip, offset))
        wrench[k] = w_tip
        verdict = supervisor.check(wrench_tip=w_tip, sample_age=0.0, q=q.tolist(),
                                   tip=T[:3, 3].tolist())
        if verdict.stopped and stop is None:
            stop = ReplayStop(k, t_rows[k], verdict.reason, verdict.detail)
        if taring:
            continue  # the arm holds still while the tare averages
        tw = admittance.step(filt.step(w_tip, dt), dt)
        qd, flags = mapper.step(q, J, tw, dt, T_base_tool=T)
        twist[k] = tw
        qdot[k] = qd
        held[k] = not any(band.active)
        clamped[k] = flags.twist or flags.box or flags.velocity or flags.accel or flags.joint_limit
    return AdmittanceReplay(source=log.source, t=log.t, wrench=wrench, twist=twist, qdot=qdot,
                            deadband=held, clamped=clamped, rate=log.rate,
                            tare_rows=chain.tare.ticks, stop=stop, config=config)
