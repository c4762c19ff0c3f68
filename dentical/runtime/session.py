"""One simulated session: build the rig for a configuration, run the loop, report.

The same :func:`dentical.runtime.loop.run_loop` will drive the real devices; only the
construction of the backends differs (docs/simulation.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dentical.backends.sim import SimRig, SimScenario
from dentical.io.csvio import CsvStream
from dentical.kinematics.model_files import load_robot_model
from dentical.runtime.config import RunConfig
from dentical.runtime.loop import LOG_COLUMNS, RunSummary, run_loop

__all__ = ["SessionResult", "simulate"]


@dataclass
class SessionResult:
    """A finished simulated run: the configuration, the loop's summary and the log's path."""

    config: RunConfig
    summary: RunSummary
    working_length: float | None
    log: str | None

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
            )
        doc["log"] = self.log
        doc["notes"] = list(c.notes)
        return doc


def simulate(config: RunConfig, *, log_path: str | None = None, on_tick=None,
             robot_model: str | None = None, measure_ticks: bool = False) -> SessionResult:
    """Run ``config`` on a fresh simulated rig seeded with ``config.seed``.

    The simulated world's truth: the tool and sensor sit where the profile says, and the
    payload is the profile's ``[gravity]`` (the nominal handpiece without one). The sensor's
    bias then drifts and its samples are noisy, as on the rig.
    """
    robot = load_robot_model(robot_model)
    scenario = SimScenario(mode=config.mode, seed=config.seed, q0=config.q0, payload=config.gravity,
                           T_flange_sensor=config.T_flange_sensor,
                           T_flange_tool=config.T_flange_tool, duration=config.duration,
                           inject=config.inject)
    rig = SimRig(robot, scenario, realtime=config.realtime)
    log = None
    if log_path:
        log = CsvStream(log_path, [c for c, _ in LOG_COLUMNS], [f for _, f in LOG_COLUMNS])
    summary = run_loop(config, rig.arm, rig.sensor, rig.spindle, rig.clock, log=log,
                       truth=rig.truth, on_tick=on_tick, measure_ticks=measure_ticks,
                       judge_deadline=config.realtime)
    wl = rig.truth.get("working_length")
    return SessionResult(config, summary, wl, log_path)
