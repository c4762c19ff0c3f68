"""One simulated session: build the rig for a configuration, run the loop, report.

The same :func:`dentical.runtime.loop.run_loop` will drive the real devices; only the
construction of the backends differs (docs/simulation.md).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

from dentical.backends.sim import SimRig, SimScenario
from dentical.errors import InputError
from dentical.io.csvio import CsvStream
from dentical.io.logbook import Logbook, RunRecord, RunUsage
from dentical.kinematics.model_files import load_robot_model
from dentical.runtime.config import RunConfig
from dentical.runtime.filelife import FileMeter
from dentical.runtime.loop import CREEP_MAX, LOG_COLUMNS, RunSummary, run_loop

__all__ = ["SessionResult", "file_document", "run_on_rig", "simulate", "simulate_logged"]


@dataclass
class SessionResult:
    """A finished simulated run: the configuration, the loop's summary and the log's path."""

    config: RunConfig
    summary: RunSummary
    working_length: float | None
    log: str | None
    #: what the run did to the file (with ``meter_file``), and the damage it started with
    usage: RunUsage | None = None
    file_damage: float = 0.0
    #: the motor current's estimate of the damage added (docs/logbook.md), beside the model's
    damage_from_current: float | None = None
    #: the drawn misalignment of the canal with the starting tool axis (rad, m), drill only
    canal_tilt: float | None = None
    canal_offset: float | None = None

    def document(self) -> dict:
        """The ``--json`` summary (mm, deg, N, N·cm, s), see the README."""
        s, c = self.summary, self.config
        doc = {
            "mode": c.mode,
            "seed": c.seed,
            "stop_reason": s.stop_reason,
            "detail": s.detail,
            "sim_seconds": s.sim_seconds,
            "steps": s.steps,
            "wall_seconds": s.wall_seconds,
            "realtime_factor": s.sim_seconds / s.wall_seconds if s.wall_seconds > 0 else math.inf,
            "rate_hz": c.rate,
        }
        m = s.metrics
        if c.mode == "drag":
            doc.update(tracking_rms_mm=m["tracking_rms"] * 1e3, max_force_N=m["max_force"],
                       path_length_mm=m["path_length"] * 1e3)
        else:
            doc.update(
                depth_mm=m["depth"] * 1e3,
                working_length_mm=(self.working_length or math.nan) * 1e3,
                reversals=m["reversals"],
                spikes_ignored=m["spikes_ignored"],
                file_fractured=m["file_fractured"],
                fracture=m["fracture_kind"],
                max_torque_Ncm=m["max_torque"] * 100.0,
                max_force_N=m["max_force"],
                alignment_error_deg=math.degrees(m["alignment_error"]),
                alignment_at_length_deg=(None if m["alignment_at_length"] is None
                                         else math.degrees(m["alignment_at_length"])),
                time_to_length_s=m["time_to_length"],
                completeness=m["completeness"],
                canal_tilt_deg=None if self.canal_tilt is None else math.degrees(self.canal_tilt),
                canal_offset_mm=None if self.canal_offset is None else self.canal_offset * 1e3,
            )
        doc["log"] = self.log
        doc["notes"] = list(c.notes)
        return doc


def simulate(config: RunConfig, *, log_path: str | None = None, on_tick=None,
             robot_model: str | None = None, measure_ticks: bool = False,
             file_damage: float = 0.0, meter_file: bool = False, on_usage=None,
             usage_every: float = 1.0) -> SessionResult:
    """Run ``config`` on a fresh simulated rig seeded with ``config.seed``.

    The simulated world's truth: the tool and sensor sit where the profile says, and the
    payload is the profile's ``[gravity]`` (the nominal handpiece without one). The sensor's
    bias then drifts and its samples are noisy, as on the rig.

    Parameters
    ----------
    file_damage : float
        Miner's sum the drilling file starts with (from the logbook): a worn file breaks sooner.
    meter_file : bool
        Count what the run does to the file (revolutions, reversals, peak torque, damage added:
        :class:`~dentical.runtime.filelife.FileMeter`) into ``SessionResult.usage``. Implied by
        ``on_usage``.
    on_usage : callable, optional
        Called with a :class:`~dentical.io.logbook.RunUsage` (the run so far) every
        ``usage_every`` s of run time, and once more if the run raises, before the exception
        goes on: what a crash would otherwise lose.
    """
    if not (math.isfinite(file_damage) and file_damage >= 0.0):
        raise InputError(f"file damage {file_damage!r}: expected a finite Miner's sum ≥ 0")
    robot = load_robot_model(robot_model)
    scenario = SimScenario(mode=config.mode, seed=config.seed, q0=config.q0, payload=config.gravity,
                           T_flange_sensor=config.T_flange_sensor,
                           T_flange_tool=config.T_flange_tool, duration=config.duration,
                           inject=config.inject, file_damage=file_damage)
    rig = SimRig(robot, scenario, realtime=config.realtime)
    meter = None
    spindle = rig.spindle
    if meter_file or on_usage is not None:
        meter = spindle = FileMeter(
            rig.spindle, rig.clock, truth=rig.truth,
            hold_off=config.rotation.reverse_duration + CREEP_MAX)

    def usage() -> RunUsage:
        f = rig.canal.file if rig.canal is not None else None
        return meter.usage(0.0 if f is None else f.damage - file_damage, rig.t)

    hook = on_tick if on_usage is None else _every(usage_every, lambda t: on_usage(usage()),
                                                   on_tick)
    log = _open_log(log_path)
    try:
        summary = run_loop(config, rig.arm, rig.sensor, spindle, rig.clock, log=log,
                           truth=rig.truth, on_tick=hook, measure_ticks=measure_ticks,
                           judge_deadline=config.realtime)
    except BaseException:
        if on_usage is not None:
            # what the run did up to the crash; the crash itself, not a failing record, goes on
            with contextlib.suppress(Exception):
                on_usage(usage())
        raise
    wl = rig.truth.get("working_length")
    result = SessionResult(config, summary, wl, log_path, file_damage=file_damage,
                           canal_tilt=rig.truth.get("canal_tilt"),
                           canal_offset=rig.truth.get("canal_offset"))
    if meter is not None:
        u = usage()
        m = summary.metrics
        # the loop's own counts where it has them: the same reads, the authoritative figures
        result.usage = RunUsage(u.revolutions, m.get("reversals", u.reversals),
                                max(u.peak_torque, m.get("max_torque", 0.0)), u.damage,
                                summary.sim_seconds)
        result.damage_from_current = meter.current.damage
    return result


def file_document(result: SessionResult, record: RunRecord, logbook: Logbook) -> dict:
    """The ``file`` entry of ``run --file-id``'s JSON (rev, N·cm, Miner's sum), see the README.

    ``damage_total`` is the simulated file's Miner's sum at the end (the logbook's earlier sum
    plus this run's); ``damage_from_current`` is what the real rig's current-based estimate
    would have recorded for this run (docs/logbook.md#damage-from-the-motor-current).
    """
    return {
        "id": record.file_id,
        "run_id": record.id,
        "logbook": str(logbook.path),
        "revolutions": record.revolutions,
        "reversals": record.reversals,
        "peak_torque_Ncm": record.peak_torque_Ncm,
        "damage_start": record.damage_start,
        "damage_added": record.damage,
        "damage_total": record.damage_start + record.damage,
        "damage_from_current": result.damage_from_current,
        "status": record.status,
    }


def simulate_logged(config: RunConfig, logbook: Logbook, file_id: str, **kw) -> tuple[
        SessionResult, RunRecord]:
    """:func:`simulate` one run of the file ``file_id``, recorded in ``logbook`` as it goes.

    The run's row is written before the run starts, updated every simulated second and
    completed at the end, each in its own committed transaction (docs/logbook.md#crash-safety);
    a run that raises is recorded as ``crashed`` with what it had done, then the exception goes
    on. The simulated file starts with the damage the logbook has summed for it.

    Parameters
    ----------
    config : RunConfig
    logbook : Logbook
    file_id : str
    **kw
        Passed to :func:`simulate` (``log_path``, ``on_tick``...).

    Returns
    -------
    result : SessionResult
    record : RunRecord
        The run as the logbook now has it.

    Raises
    ------
    InputError
        A retired file, before anything runs.
    """
    rec = _Recording(logbook, file_id, mode=config.mode, seed=config.seed, kind="sim")
    try:
        result = simulate(config, file_damage=rec.damage_start, on_usage=rec.update, **kw)
    except BaseException as exc:
        rec.crashed(exc)
        raise
    return result, rec.finish(result.usage, result.summary.stop_reason)


def run_on_rig(config: RunConfig, rig, *, log_path: str | None = None, on_tick=None,
               logbook: Logbook | None = None, file_id: str | None = None,
               usage_every: float = 1.0) -> tuple[SessionResult, RunRecord | None]:
    """Run ``config`` on connected devices (:func:`dentical.runtime.devices.open_rig`).

    The same loop as :func:`simulate`, on the wall clock, judging deadlines; there is no
    simulated world, so the summary's canal figures (depth in the canal, alignment,
    completeness) are absent. The log is written as the run goes and closed on any exit.

    With ``logbook`` and ``file_id`` the run is recorded as :func:`simulate_logged` records a
    simulated one, every ``usage_every`` s and at the end, with the damage estimated from the
    motor current (docs/logbook.md#damage-from-the-motor-current).

    Returns
    -------
    result : SessionResult
    record : RunRecord or None
        The run as the logbook has it (None without a logbook).
    """
    log = _open_log(log_path)
    if logbook is None or file_id is None:
        summary = run_loop(config, rig.arm, rig.sensor, rig.spindle, rig.clock, log=log,
                           truth=None, on_tick=on_tick, judge_deadline=True)
        return SessionResult(config, summary, None, log_path), None
    rec = _Recording(logbook, file_id, mode=config.mode, seed=None, kind="real")
    meter = FileMeter(rig.spindle, rig.clock,
                      hold_off=config.rotation.reverse_duration + CREEP_MAX)
    t0 = rig.clock.now()

    def usage() -> RunUsage:
        return meter.usage(None, rig.clock.now() - t0)  # None: the current's damage estimate

    try:
        summary = run_loop(config, rig.arm, rig.sensor, meter, rig.clock, log=log, truth=None,
                           on_tick=_every(usage_every, lambda t: rec.update(usage()), on_tick,
                                          start=t0),
                           judge_deadline=True)
    except BaseException as exc:
        with contextlib.suppress(Exception):
            rec.last = usage()
        rec.crashed(exc)
        raise
    result = SessionResult(config, summary, None, log_path, file_damage=rec.damage_start)
    result.usage = meter.usage(None, summary.sim_seconds)
    result.damage_from_current = result.usage.damage
    return result, rec.finish(result.usage, summary.stop_reason)


# --- shared by the simulated and the real sessions ------------------------------------------


def _open_log(log_path: str | None) -> CsvStream | None:
    """The tick log (LOG_COLUMNS), written as the run goes; None without a path."""
    if not log_path:
        return None
    return CsvStream(log_path, [c for c, _ in LOG_COLUMNS], [f for _, f in LOG_COLUMNS])


def _every(seconds: float, fn, then=None, start: float = 0.0):
    """A tick hook calling ``fn(t)`` every ``seconds`` of run time, then ``then(tick)``."""
    last = [start]

    def hook(tick):
        if tick.t - last[0] >= seconds:
            last[0] = tick.t
            fn(tick.t)
        if then is not None:
            then(tick)

    return hook


class _Recording:
    """One run's row in the file logbook (docs/logbook.md#crash-safety).

    Written when the run starts (:meth:`Logbook.start_run`: a retired file is refused there),
    updated as it goes, finished at the end; :meth:`crashed` records a raising run with the
    last usage it had, leaving the exception to its caller.
    """

    def __init__(self, logbook: Logbook, file_id: str, *, mode: str, seed: int | None,
                 kind: str):
        self._book = logbook
        self.run_id, self.damage_start = logbook.start_run(file_id, mode=mode, seed=seed,
                                                           kind=kind)
        self.last = RunUsage()

    def update(self, usage: RunUsage) -> None:
        self.last = usage
        self._book.update_run(self.run_id, usage)

    def crashed(self, exc: BaseException) -> None:
        with contextlib.suppress(Exception):  # the logbook may be what failed: raise the cause
            self._book.finish_run(self.run_id, self.last, f"crashed: {type(exc).__name__}",
                                  status="crashed")

    def finish(self, usage: RunUsage, stop_reason: str) -> RunRecord:
        return self._book.finish_run(self.run_id, usage, stop_reason)
