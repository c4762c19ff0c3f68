"""Replay of recorded rig data: ``dentical replay rotation`` on a 10-minute 1 kHz trace.

The trace is the recorded-style session of :mod:`dentical.sim.traces` drawn for 600 s at 1 kHz
(600 000 rows of ``t_s,current_mA,fz_N,tz_Nmm``; 236 jams, 446 artefacts, a retract at the
end). Two rows from one set of timings of the whole command (``--json``, the CSV read
included):

* against the issue's budget, 2 s: ratio = wall time / 2 s, goal ≤ 1;
* against a floor measured in the same run: a bare Python process that imports numpy and
  ``numpy.loadtxt``-s the same file (start-up plus the read, nothing of dentical), goal ≤ 2:
  what dentical adds (its imports, the checks of every cell, the state machine and the JSON)
  costs at most as much again.
"""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

from _util import failed_row, median_command_pair, python_floor, row

ROWS = 600_000
BUDGET_S = 2.0


def run() -> list[dict]:
    from dentical.sim.traces import rotation_scenario, sample_trace, write_trace

    figure = f"dentical replay rotation, {ROWS:,} rows at 1 kHz (whole command)".replace(",", " ")
    rows = []
    with tempfile.TemporaryDirectory(prefix="dentical-bench-") as tmp:
        big = Path(tmp) / "trace_10min.csv"
        write_trace(big, sample_trace(rotation_scenario(duration=ROWS / 1000.0), 1000.0))
        floor_code = (f"import numpy; numpy.loadtxt({str(big)!r}, delimiter=',', skiprows=1)")
        floor = "python + numpy.loadtxt of the same file"
        try:
            wall, floor_s = median_command_pair(
                ["dentical", "replay", "rotation", str(big), "--json"], python_floor(floor_code),
                repeat=5)
        except (subprocess.CalledProcessError, FileNotFoundError):
            return [failed_row(figure, 1.0, "s", "the issue's 2 s budget"),
                    failed_row(figure, 2.0, "s", floor)]
    rows.append(row(figure, wall, BUDGET_S, 1.0, 1.0, "s", "the issue's 2 s budget"))
    rows.append(row(figure, wall, floor_s, 2.0, 1.0, "s", floor))
    return rows
