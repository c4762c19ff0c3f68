"""The loop on the rig's protocols: ``dentical run --robot --ft`` against the fakes at 500 Hz.

The fake Meca500 and the coupled fake Net F/T (``dentical.backends.fakes.rig``) run in this
process; the run in a subprocess of its own, as on the rig. Figures: the cadence of
``MoveJointsVel`` as the fake robot received them (median interval against the 2 ms period),
its jitter (99th percentile of |interval − 2 ms|, against the issue's 1 ms budget) and the
loop's own lateness (99th percentile of how late the ticks woke, against the same budget).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from _util import command, command_env, failed_row, row

PERIOD = 0.002
PROFILE = Path(__file__).resolve().parents[1] / "data" / "sample_drag" / "dentibot.toml"


def run() -> list[dict]:
    from dentical.backends.fakes.rig import FakeRig

    figs = ("MoveJointsVel cadence at the fake robot, 500 Hz (median interval)",
            "MoveJointsVel jitter at the fake robot, 99th percentile",
            "loop tick lateness, 99th percentile")
    with FakeRig() as rig, tempfile.TemporaryDirectory() as d:
        args = command(["dentical", "run", *rig.run_options(), "--spindle", "sim", "--profile",
                        str(PROFILE), "--mode", "drag", "--duration", "10", "--yes", "--json",
                        "--log", str(Path(d) / "log.csv")])
        try:
            out = subprocess.run(args, capture_output=True, check=True, env=command_env(),
                                 text=True).stdout
        except (subprocess.CalledProcessError, FileNotFoundError):
            return [failed_row(figs[0], 1.05, "ms", "the 2 ms period"),
                    failed_row(figs[1], 1.0, "ms", "the 1 ms budget"),
                    failed_row(figs[2], 1.0, "ms", "the 1 ms budget")]
        doc = json.loads(out)
        times = np.array(rig.arm.move_times)
    # the steady part: after the tare's first ticks, before the stop
    dt = np.diff(times[50:-5])
    med = statistics.median(dt.tolist())
    p99 = float(np.percentile(np.abs(dt - PERIOD), 99))
    late = doc["timing"]["p99_ms"] * 1e-3
    return [row(figs[0], med, PERIOD, 1.05, 1e3, "ms", "the 2 ms period"),
            row(figs[1], p99, 1e-3, 1.0, 1e3, "ms", "the issue's 1 ms budget"),
            row(figs[2], late, 1e-3, 1.0, 1e3, "ms", "the issue's 1 ms budget")]
