"""The loop on the rig's protocols: ``dentical run --robot --ft`` against the fakes at 500 Hz.

The fake Meca500 and the coupled fake Net F/T (``dentical.backends.fakes.rig``) run in this
process; the run in a subprocess of its own, as on the rig. Figures:

* the cadence of ``MoveJointsVel`` at the fake robot: the median interval between the kernel's
  receive stamps of the commands (``FakeMeca500.move_arrivals``: what a robot's network
  interface would see, free of the fake's own scheduling), against the 2 ms period;
* its jitter: the 99th percentile of |interval − 2 ms|, against the issue's 1 ms budget;
* the loop's own lateness: the 99th percentile of how late its ticks woke, same budget;
* for context, this machine's own scheduling: how much a real-time thread that does nothing
  but sleep 0.5 ms oversleeps, over 10 s with nothing else running: its 99th percentile against
  the same 1 ms budget (no program can keep a better cadence than that), and its worst against
  the supervisor's 5 ms staleness limit (a machine that fails it stops runs on staleness by
  itself, docs/hardware.md#timing; a virtual machine shared with others can).

A run that ends on a timing stop (the sensor's staleness, the deadline) is tried again, three
times at most; the figures are the first completed run's, or the longest run's if none did.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from _util import PYTHON, command, command_env, failed_row, row

PERIOD = 0.002
STALE_AFTER = 0.005
TRIES = 3
PROFILE = Path(__file__).resolve().parents[1] / "data" / "sample_drag" / "dentibot.toml"
FIGS = ("MoveJointsVel cadence at the fake robot, 500 Hz (median interval)",
        "MoveJointsVel jitter at the fake robot, 99th percentile",
        "loop tick lateness, 99th percentile")
PROBE = """
import os, time
try:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(20))
except (AttributeError, OSError):
    pass
pc = time.perf_counter
end, over = pc() + 10.0, []
while pc() < end:
    t = pc()
    time.sleep(5e-4)
    over.append(pc() - t - 5e-4)
over.sort()
print(over[int(0.99 * len(over))], over[-1])
"""


def _one_run():
    """One 10 s drag against a fresh fake rig: (summary or None, arrival stamps)."""
    from dentical.backends.fakes.rig import FakeRig

    with FakeRig() as rig, tempfile.TemporaryDirectory() as d:
        args = command(["dentical", "run", *rig.run_options(), "--spindle", "sim", "--profile",
                        str(PROFILE), "--mode", "drag", "--duration", "10", "--yes", "--json",
                        "--log", str(Path(d) / "log.csv")])
        try:
            out = subprocess.run(args, capture_output=True, env=command_env(), text=True,
                                 timeout=60)
        except (subprocess.TimeoutExpired, FileNotFoundError):
            return None, np.array([])
        try:
            doc = json.loads(out.stdout)
        except json.JSONDecodeError:
            doc = None
        return doc, np.array(rig.arm.move_arrivals)


def run() -> list[dict]:
    probe = subprocess.run([PYTHON, "-c", PROBE], capture_output=True, text=True, check=True)
    p99, stall = (float(v) for v in probe.stdout.split())
    machine = [row("this machine alone: a real-time thread's oversleep, 99th percentile (context)",
                   p99, 1e-3, 1.0, 1e3, "ms", "the issue's 1 ms budget"),
               row("this machine alone: a real-time thread's worst oversleep in 10 s (context)",
                   stall, STALE_AFTER, 1.0, 1e3, "ms", "the supervisor's 5 ms staleness limit")]
    best, tries = None, 0
    while tries < TRIES:
        tries += 1
        doc, arrivals = _one_run()
        if doc is None or "timing" not in doc:
            continue
        if best is None or doc.get("sim_seconds", 0) > best[0].get("sim_seconds", 0):
            best = (doc, arrivals)
        if doc.get("stop_reason") == "completed":
            break
    if best is None or len(best[1]) < 100:
        return [failed_row(FIGS[0], 1.05, "ms", "the 2 ms period"),
                failed_row(FIGS[1], 1.0, "ms", "the 1 ms budget"),
                failed_row(FIGS[2], 1.0, "ms", "the 1 ms budget"), *machine]
    doc, arrivals = best
    note = "" if doc["stop_reason"] == "completed" else f", run stopped on {doc['stop_reason']}"
    note += f"; {tries} tr{'y' if tries == 1 else 'ies'}"
    # the steady part: after the tare's first ticks, before the stop
    dt = np.diff(arrivals[50:-5])
    dt = dt[np.isfinite(dt)]
    med = statistics.median(dt.tolist())
    p99 = float(np.percentile(np.abs(dt - PERIOD), 99))
    late = doc["timing"]["p99_ms"] * 1e-3
    return [row(FIGS[0] + note, med, PERIOD, 1.05, 1e3, "ms", "the 2 ms period"),
            row(FIGS[1], p99, 1e-3, 1.0, 1e3, "ms", "the issue's 1 ms budget"),
            row(FIGS[2], late, 1e-3, 1.0, 1e3, "ms", "the issue's 1 ms budget"), *machine]
