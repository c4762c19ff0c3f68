"""The design document's chapter-6 experiments, as many seeded simulated runs.

Each experiment is a list of :class:`Trial` (one ``dentical run --sim`` each), run by
:func:`run_trials` in parallel processes and summarised in a plain, JSON-ready dict
(docs/experiments.md):

* :func:`admittance_experiment` — drag runs over a grid of the admittance's M and B: how closely
  the tool follows the hand's moving target (tracking RMS) and how hard the hand must pull
  (peak force), as with the design document's Stewart platform (§6.2);
* :func:`alignment_experiment` — drill runs into canals drawn 3–8° and 1–2 mm off the starting
  tool axis: does the compliant drill reach working length, how well does it align, how long
  does it take (§6.3);
* :func:`repetitive_experiment` — the same canals drilled with and without auto-reverse:
  how many files break (§6.4).

Every trial is seeded on its own (seed ``seed0 + i``) and the results are gathered in trial
order, so a summary is the same whatever the number of processes. Wall times are not part of
a summary for the same reason.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from dentical.errors import InputError
from dentical.io.profile import AxisSection, Profile

__all__ = [
    "DEFAULT_RATE",
    "Trial",
    "admittance_experiment",
    "alignment_experiment",
    "default_jobs",
    "repetitive_experiment",
    "run_trials",
    "validate",
    "stats",
]

#: control rate of the experiments (Hz): the Meca500 takes a velocity command every 2 ms, so
#: 500 Hz is the real rig's rate; results match 1 kHz runs (docs/experiments.md#rate) at half
#: the cost
DEFAULT_RATE = 500.0
#: most trials of one experiment
MAX_TRIALS = 10_000


@dataclass(frozen=True)
class Trial:
    """One simulated run of an experiment: ``run_config`` keywords and what to keep.

    Attributes
    ----------
    options : dict
        Keyword arguments of :func:`dentical.runtime.config.run_config` (``mode``, ``seed``,
        ``duration``, ``rate``, ``mass``...), without ``profile``.
    profile : Profile or None
    tags : dict
        Copied into the trial's result (the grid cell, the arm of the comparison).
    """

    options: dict
    profile: Profile | None = None
    tags: dict = field(default_factory=dict)


def default_jobs() -> int:
    """All the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _run_one(trial: Trial) -> dict:
    """Run one trial in this process; its ``--json`` document without wall-clock figures."""
    from dentical.runtime.config import run_config
    from dentical.runtime.session import simulate

    cfg = run_config(profile=trial.profile, **trial.options)
    doc = simulate(cfg).document()
    for key in ("wall_seconds", "realtime_factor", "log", "notes"):
        doc.pop(key, None)
    doc.update(trial.tags)
    return doc


def run_trials(trials: Sequence[Trial], jobs: int = 1,
               progress: Callable[[int], None] | None = None) -> list[dict]:
    """Run every trial, in ``jobs`` processes; results in trial order.

    Parameters
    ----------
    trials : sequence of Trial
    jobs : int
        Worker processes (1: in this process).
    progress : callable, optional
        Called with the number of trials finished so far, after each one.

    Returns
    -------
    list of dict
        One run summary per trial (``dentical run --json`` keys, plus the trial's tags).
    """
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
        raise InputError(f"--jobs {jobs!r}: expected a whole number ≥ 1")
    validate(trials)
    results: list[dict | None] = [None] * len(trials)
    if jobs == 1 or len(trials) <= 1:
        for i, t in enumerate(trials):
            results[i] = _run_one(t)
            if progress:
                progress(i + 1)
        return results  # type: ignore[return-value]

    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # forkserver: workers fork from a clean server that has imported the runtime once, never
    # from this process (whose progress-bar thread a plain fork could copy mid-lock)
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["dentical.runtime.session"])
    with ProcessPoolExecutor(max_workers=min(jobs, len(trials)), mp_context=ctx) as pool:
        futures = {pool.submit(_run_one, t): i for i, t in enumerate(trials)}
        done = 0
        try:
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                done += 1
                if progress:
                    progress(done)
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    return results  # type: ignore[return-value]


def validate(trials: Sequence[Trial]) -> None:
    """Build every trial's configuration once: a bad option is one line before any run starts."""
    from dentical.runtime.config import run_config

    for t in trials:
        run_config(profile=t.profile, **t.options)


def stats(values: Sequence[float | None]) -> dict:
    """``{"mean", "median", "max", "n"}`` of the finite values (None when there are none)."""
    import statistics

    v = [float(x) for x in values if x is not None and math.isfinite(x)]
    if not v:
        return {"mean": None, "median": None, "max": None, "n": 0}
    return {"mean": statistics.fmean(v), "median": statistics.median(v), "max": max(v), "n": len(v)}


def _trials_count(trials: int) -> int:
    if isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials <= MAX_TRIALS:
        raise InputError(f"--trials {trials!r}: expected a whole number from 1 to {MAX_TRIALS}")
    return trials


def drill_profile(profile: Profile | None) -> tuple[Profile, list[str]]:
    """The profile to drill with: the user's (it must have ``[axis]``), or the sample tool's.

    Without a profile the simulation drills with the sample handpiece's tool frame
    (:data:`dentical.runtime.config.DEFAULT_TRF_MM_DEG`) and says so.
    """
    if profile is not None:
        profile.require_axis()
        return profile, []
    import numpy as np

    from dentical.io.units import DEG
    from dentical.runtime.config import DEFAULT_TRF_MM_DEG

    mm_deg = np.asarray(DEFAULT_TRF_MM_DEG, dtype=float)
    settrf = np.concatenate([mm_deg[:3] * 1e-3, mm_deg[3:] * DEG])
    note = ("no --profile: drilling with the sample handpiece's tool frame SetTrf("
            + ",".join(f"{v:g}" for v in DEFAULT_TRF_MM_DEG) + ")")
    return Profile(path="(sample handpiece)", axis=AxisSection(settrf=settrf)), [note]


# --- the three experiments ----------------------------------------------------------------------


def admittance_trials(masses: Sequence[float], dampings: Sequence[float], trials: int, *,
                      duration: float = 10.0, rate: float = DEFAULT_RATE, seed: int = 0,
                      profile: Profile | None = None) -> list[Trial]:
    """Drag trials over the M × B grid (kg, N·s/m); ``trials`` seeds per cell."""
    trials = _trials_count(trials)
    if not masses or not dampings:
        raise InputError("--mass and --damping need at least one value each")
    return [Trial({"mode": "drag", "seed": seed + k, "duration": duration, "rate": rate,
                   "mass": float(m), "damping": float(b)}, profile,
                  {"mass_kg": float(m), "damping_Ns_m": float(b)})
            for m in masses for b in dampings for k in range(trials)]


def admittance_summary(results: Sequence[dict], masses: Sequence[float],
                       dampings: Sequence[float]) -> dict:
    """One row per (M, B): mean tracking RMS (mm), peak force (N), safety stops; the best."""
    grid = []
    for m in masses:
        for b in dampings:
            cell = [r for r in results if r["mass_kg"] == m and r["damping_Ns_m"] == b]
            rms = stats([r["tracking_rms_mm"] for r in cell])
            stops = [r["stop_reason"] for r in cell if r["stop_reason"] != "completed"]
            grid.append({
                "mass_kg": float(m), "damping_Ns_m": float(b),
                "time_constant_ms": 1e3 * m / b,
                "tracking_rms_mm": rms["mean"], "tracking_rms_max_mm": rms["max"],
                "max_force_N": max(r["max_force_N"] for r in cell),
                "path_length_mm": stats([r["path_length_mm"] for r in cell])["mean"],
                "trials": len(cell), "safety_stops": len(stops), "stop_reasons": sorted(set(stops)),
            })
    # the best cell tracks closest among those that never stopped
    clean = [g for g in grid if g["safety_stops"] == 0 and g["tracking_rms_mm"] is not None]
    best = min(clean, key=lambda g: g["tracking_rms_mm"]) if clean else None
    return {"grid": grid, "best": best}


def admittance_experiment(masses: Sequence[float], dampings: Sequence[float], trials: int = 2,
                          *, jobs: int = 1, progress=None, **kw) -> dict:
    """Run :func:`admittance_trials` and summarise (:func:`admittance_summary`)."""
    ts = admittance_trials(masses, dampings, trials, **kw)
    doc = admittance_summary(run_trials(ts, jobs, progress), masses, dampings)
    doc.update(trials_per_cell=trials, duration_s=ts[0].options["duration"],
               rate_hz=ts[0].options["rate"], seed=ts[0].options["seed"])
    return doc


def drill_trials(trials: int, *, reverse: bool = True, duration: float = 60.0,
                 rate: float = DEFAULT_RATE, seed: int = 0, profile: Profile | None = None,
                 **options) -> list[Trial]:
    """Drill trials on ``trials`` seeded canals; ``options`` go to ``run_config``."""
    trials = _trials_count(trials)
    prof, _ = drill_profile(profile)
    return [Trial({"mode": "drill", "seed": seed + k, "duration": duration, "rate": rate,
                   "reverse": reverse, **options}, prof, {"reverse": reverse})
            for k in range(trials)]


def _run_row(r: dict) -> dict:
    """What an experiment keeps of one drill run (mm, deg, N·cm, s)."""
    return {
        "seed": r["seed"], "reverse": r["reverse"], "stop_reason": r["stop_reason"],
        "reached_length": r["time_to_length_s"] is not None,
        "time_to_length_s": r["time_to_length_s"], "completeness": r["completeness"],
        "alignment_error_deg": r["alignment_error_deg"],
        "canal_tilt_deg": r.get("canal_tilt_deg"), "canal_offset_mm": r.get("canal_offset_mm"),
        "reversals": r["reversals"], "fractured": r["file_fractured"], "fracture": r["fracture"],
        "max_torque_Ncm": r["max_torque_Ncm"], "max_force_N": r["max_force_N"],
        "sim_seconds": r["sim_seconds"],
    }


def alignment_summary(results: Sequence[dict]) -> dict:
    """Trials, reached length, fractures, and mean/median/max of the alignment metrics."""
    rows = [_run_row(r) for r in results]
    return {
        "trials": len(rows),
        "reached_length": sum(r["reached_length"] for r in rows),
        "fractures": sum(r["fractured"] for r in rows),
        "safety_stops": sum(r["stop_reason"] not in ("completed", "fracture") for r in rows),
        "alignment_error_deg": stats([r["alignment_error_deg"] for r in rows]),
        "time_to_length_s": stats([r["time_to_length_s"] for r in rows]),
        "completeness": stats([r["completeness"] for r in rows]),
        "canal_tilt_deg": stats([r["canal_tilt_deg"] for r in rows]),
        "runs": rows,
    }


def alignment_experiment(trials: int = 20, *, jobs: int = 1, progress=None, **kw) -> dict:
    """Drill ``trials`` random canals (reverse on) and summarise (:func:`alignment_summary`)."""
    ts = drill_trials(trials, **kw)
    doc = alignment_summary(run_trials(ts, jobs, progress))
    doc.update(duration_s=ts[0].options["duration"], rate_hz=ts[0].options["rate"],
               seed=ts[0].options["seed"])
    return doc


def _arm_summary(rows: Sequence[dict]) -> dict:
    return {
        "trials": len(rows),
        "fractures": sum(r["fractured"] for r in rows),
        "torsional": sum(r["fracture"] == "torsional" for r in rows),
        "fatigue": sum(r["fracture"] == "fatigue" for r in rows),
        "reached_length": sum(r["reached_length"] for r in rows),
        "rotation_alarms": sum(r["stop_reason"] == "rotation" for r in rows),
        "reversals": stats([r["reversals"] for r in rows]),
        "max_torque_Ncm": stats([r["max_torque_Ncm"] for r in rows]),
        "time_to_length_s": stats([r["time_to_length_s"] for r in rows]),
    }


def repetitive_summary(results: Sequence[dict]) -> dict:
    """Fractures and outcomes with and without auto-reverse, on the same seeded canals."""
    rows = [_run_row(r) for r in results]
    with_r = [r for r in rows if r["reverse"]]
    without = [r for r in rows if not r["reverse"]]
    # the paired view: the files auto-reverse saved, and any it lost that the bare motor kept
    by_seed = {r["seed"]: r for r in without}
    saved = sum(1 for r in with_r if not r["fractured"] and by_seed.get(r["seed"], {}).get("fractured"))
    lost = sum(1 for r in with_r if r["fractured"] and not by_seed.get(r["seed"], {}).get("fractured", True))
    return {"with_reverse": _arm_summary(with_r), "without_reverse": _arm_summary(without),
            "files_saved": saved, "files_lost": lost, "runs": rows}


def repetitive_experiment(trials: int = 20, *, jobs: int = 1, progress=None, **kw) -> dict:
    """Each of ``trials`` canals drilled with and without auto-reverse (same seed, same canal)."""
    ts = [t for pair in zip(drill_trials(trials, reverse=True, **kw),
                            drill_trials(trials, reverse=False, **kw)) for t in pair]
    doc = repetitive_summary(run_trials(ts, jobs, progress))
    doc.update(duration_s=ts[0].options["duration"], rate_hz=ts[0].options["rate"],
               seed=ts[0].options["seed"])
    return doc
