"""The chapter-6 experiments: ``experiment repetitive --trials 100``, whole command.

Two figures, as the issue asks: with ``--jobs 1`` and with every core. Floors: for one
process, the same kind of runs through the library in this process (the first 10 canals'
20 runs, scaled by 10: the command's own cost is what the ratio shows); for all cores, the
one-process time divided by the number of cores (perfect scaling).
"""

from __future__ import annotations

import subprocess
import time

from _util import command, command_env, failed_row, row

TRIALS = 100
SAMPLE = 10


def _command_seconds(jobs: int) -> float:
    args = command(["dentical", "experiment", "repetitive", "--trials", str(TRIALS),
                    "--jobs", str(jobs), "--json"])
    t0 = time.perf_counter()
    subprocess.run(args, capture_output=True, check=True, env=command_env())
    return time.perf_counter() - t0


def run() -> list[dict]:
    from dentical.runtime.experiments import default_jobs, drill_trials, run_trials

    cores = default_jobs()
    trials = [t for pair in zip(drill_trials(SAMPLE, reverse=True), drill_trials(SAMPLE, reverse=False))
              for t in pair]
    t0 = time.perf_counter()
    run_trials(trials, jobs=1)
    floor1 = (time.perf_counter() - t0) * TRIALS / SAMPLE
    rows = []
    fig1 = f"experiment repetitive --trials {TRIALS} --jobs 1 (whole command)"
    what1 = f"library runs of {SAMPLE} canals in-process, ×{TRIALS // SAMPLE}"
    try:
        t1 = _command_seconds(1)
        rows.append(row(fig1, t1, floor1, 1.15, 1.0, "s", what1))
    except (subprocess.CalledProcessError, FileNotFoundError):
        rows.append(failed_row(fig1, 1.15, "s", what1))
        return rows
    fig2 = f"experiment repetitive --trials {TRIALS} --jobs {cores} (all cores, whole command)"
    what2 = f"the one-process time / {cores} cores"
    try:
        rows.append(row(fig2, _command_seconds(cores), t1 / cores, 1.3, 1.0, "s", what2))
    except (subprocess.CalledProcessError, FileNotFoundError):
        rows.append(failed_row(fig2, 1.3, "s", what2))
    return rows
