"""The control loop of ``dentical run``: read the devices, compute, check, command, log.

One tick, at the control rate (docs/control.md):

1. read the arm (q), the F/T sensor (its latest sample) and the spindle (speed, current);
2. FK and the tool Jacobian (Pinocchio), the sensor's orientation ``R_BS``;
3. remove the payload's weight and the sensor bias and move the wrench to the tool tip
   (:class:`~dentical.control.wrench.WrenchCompensator`), low-pass and deadband it;
4. the mode's law: drag's six-axis admittance, or drill's lateral admittance with the pecking
   z law, and the file-rotation guard from the motor current;
5. the safety supervisor judges the tick; its verdict overrides everything;
6. damped least squares and the clamps turn the tool twist into joint velocities;
7. command the arm and the spindle, log the tick, sleep until the next.

A safe stop zeroes the velocity and stops the spindle at once, states the reason and, in
drilling, withdraws the file along the tool axis first where that is safe (force, torque or
rotation alarms: the arm and the sensor still work). The log is written as the run goes and
closed on any exit, so a crash or a stop keeps it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from dentical.backends.base import ArmBackend, Clock, ForceSensorBackend, SpindleBackend
from dentical.control.supervisor import Verdict
from dentical.io.csvio import CsvStream
from dentical.kinematics.rotations import euler_xyz_from_matrix
from dentical.runtime.config import RunConfig
from dentical.runtime.pipeline import build_chain

__all__ = ["LOG_COLUMNS", "RunSummary", "TickInfo", "run_loop"]

_DEG = 180.0 / math.pi
#: fraction of the cutting speed the file creeps forward at while a reversal waits for the arm,
#: and the longest it waits (s)
CREEP = 0.05
CREEP_MAX = 0.025

#: the tick log's columns: (header with its unit, printf format). Known names (t, j1..j6,
#: x..gamma, fx..tz, current_mA) read back through dentical.io.csvio.read_table.
LOG_COLUMNS: tuple[tuple[str, str], ...] = (
    ("t_s", "%.4f"),
    *((f"j{i}_deg", "%.5f") for i in range(1, 7)),
    ("x_mm", "%.4f"), ("y_mm", "%.4f"), ("z_mm", "%.4f"),
    ("alpha_deg", "%.4f"), ("beta_deg", "%.4f"), ("gamma_deg", "%.4f"),
    *((f"{c}_{u}", "%.5f") for c, u in zip(("fx", "fy", "fz", "tx", "ty", "tz"),
                                          ("N", "N", "N", "Nm", "Nm", "Nm"))),
    *((f"{c}_tip_{u}", "%.5f") for c, u in zip(("fx", "fy", "fz", "tx", "ty", "tz"),
                                              ("N", "N", "N", "Nm", "Nm", "Nm"))),
    *((f"qd{i}_deg_s", "%.4f") for i in range(1, 7)),
    ("target_x_mm", "%.4f"), ("target_y_mm", "%.4f"), ("target_z_mm", "%.4f"),
    ("depth_mm", "%.4f"),
    ("rpm", "%.1f"), ("current_mA", "%.1f"),
    ("rotation", "%s"), ("phase", "%s"), ("safety", "%s"),
)


@dataclass
class TickInfo:
    """What a live display shows of the latest tick (SI)."""

    t: float
    force: float
    depth: float
    current: float
    rotation: str
    phase: str
    safety: str


@dataclass
class RunSummary:
    """The outcome of a run (SI; the command renders it in mm, deg, N·cm).

    Attributes
    ----------
    stop_reason : str
        ``"completed"``, or the safety stop's reason (``"force"``, ``"sensor"``...), or
        ``"fracture"`` when the simulated file broke.
    detail : str
        One line saying why.
    sim_seconds : float
        Run time on the loop's clock (s).
    steps : int
        Ticks run.
    wall_seconds : float
        Wall time the loop took (s).
    metrics : dict
        Per mode (drag: tracking, force, path; drill: depth, reversals, fracture, alignment,
        time to length, completeness), in SI.
    """

    stop_reason: str
    detail: str
    sim_seconds: float
    steps: int
    wall_seconds: float
    metrics: dict = field(default_factory=dict)
    tick_seconds: list[float] = field(default_factory=list)


def run_loop(
    config: RunConfig,
    arm: ArmBackend,
    sensor: ForceSensorBackend,
    spindle: SpindleBackend,
    clock: Clock,
    *,
    log: CsvStream | None = None,
    truth: dict | None = None,
    on_tick: Callable[[TickInfo], None] | None = None,
    display_every: float = 0.1,
    measure_ticks: bool = False,
    judge_deadline: bool = True,
) -> RunSummary:
    """Run the controller on the given devices until the duration ends or a safe stop.

    Parameters
    ----------
    config : RunConfig
    arm, sensor, spindle, clock
        Devices behind :mod:`dentical.backends.base`'s protocols.
    log : CsvStream, optional
        The tick log (:data:`LOG_COLUMNS`), one row every ``config.log_every`` ticks.
    truth : dict, optional
        The simulation's ground truth, kept up to date by the rig (``target``, the ``canal``
        output, ``working_length``), for the metrics and the log; None on the real rig.
    on_tick : callable, optional
        Called with a :class:`TickInfo` every ``display_every`` s of run time.
    measure_ticks : bool
        Keep every tick's compute time in the summary (for the bench).
    judge_deadline : bool
        Let late ticks stop the run. A simulation not paced to the wall clock turns it off:
        its ticks are not due at any wall time.

    Returns
    -------
    RunSummary
    """
    robot = arm.robot
    dt = config.dt
    # the chain replay builds too (runtime/pipeline.py), copied into locals: no attribute
    # lookups per tick
    chain = build_chain(config, robot, arm.read().q)
    kin, comp, R_tool_sensor, filt = chain.kin, chain.comp, chain.R_tool_sensor, chain.filt
    mapper, supervisor, admittance = chain.mapper, chain.supervisor, chain.admittance
    drill, rotation, tip0, axis0 = chain.drill, chain.rotation, chain.tip0, chain.axis0
    drilling = config.mode == "drill"
    # tare (Tare): the first `tare_time` s the arm holds still and the mean of the compensated
    # wrench becomes its zero
    tare = chain.tare
    taring = True
    offset = (0.0,) * 6
    creep_since = None

    m = _Metrics(drilling)
    zero = [0.0] * robot.n
    steps, t = 0, clock.now()
    t_end, t_next = t + config.duration, t
    wall0 = time.perf_counter()
    last_display = -math.inf
    tick_seconds = 0.0
    stop: Verdict | None = None
    withdraw_until = None
    reason, detail = "completed", f"ran the full {config.duration:g} s"
    ticks: list[float] = []
    try:
        while t < t_end - 1e-12:
            w0 = time.perf_counter()
            a = arm.read()
            sample = sensor.read()
            sp = spindle.read()
            T, J = kin.fk_jacobian(a.q, "tool")
            R_BT = T[:3, :3]
            p_tip = T[:3, 3].tolist()
            if sample is not None:
                R_BS = R_BT @ R_tool_sensor
                w_tip = comp.tool_wrench(R_BS.ravel().tolist(), sample.wrench)
                if taring:
                    if tare.add(w_tip):
                        taring = False
                        offset = tare.offset
                        if rotation is not None:
                            rotation.start()
                else:
                    w_tip = tuple([a - b for a, b in zip(w_tip, offset)])
                age = t - sample.t
                raw = sample.wrench
                ok, sensor_fault = sample.ok, sample.fault
            else:
                w_tip, age, raw, ok, sensor_fault = None, math.inf, (math.nan,) * 6, True, None
            verdict = supervisor.check(
                wrench_tip=w_tip, sample_age=age, sensor_ok=ok, robot_error=a.error,
                tick_seconds=tick_seconds if judge_deadline else 0.0, q=a.q.tolist(), tip=p_tip,
                rotation_alarm=rotation is not None and rotation.s.state == "RETRACT",
                sensor_fault=sensor_fault, spindle_fault=sp.fault,
            )
            depth = ((p_tip[0] - tip0[0]) * axis0[0] + (p_tip[1] - tip0[1]) * axis0[1]
                     + (p_tip[2] - tip0[2]) * axis0[2])
            rpm_cmd, rot_state, phase = 0.0, "", ""
            if verdict.stopped and stop is None:
                stop = verdict
                reason, detail = verdict.reason, verdict.detail
                arm.stop()
                spindle.stop()
                if drilling and verdict.reason in ("force", "torque", "rotation", "spindle"):
                    drill.withdraw()  # pull the file out along the tool axis, spindle stopped
                    withdraw_until = t + 2.0
            if stop is not None:
                if withdraw_until is not None and t < withdraw_until and w_tip is not None \
                        and not a.error:
                    wf = filt.step(w_tip, dt)
                    twist = drill.step(depth, wf, dt)
                    twist = (0.0, 0.0, min(twist[2], 0.0), 0.0, 0.0, 0.0)
                    qdot, _ = mapper.step(a.q, J, twist, dt, T_base_tool=T)
                    phase = drill.state
                    if phase == "withdrawn":
                        withdraw_until = t
                else:
                    qdot = zero
                    # a robot in error cannot withdraw: stop (ClearMotion) and end now
                    if withdraw_until is None or t >= withdraw_until or a.error:
                        arm.stop()
                        _log(log, steps, config, t, a.q, T, raw, w_tip, zero, m.target(truth),
                             depth, sp, "STOPPED", phase, f"stop:{reason}")
                        steps += 1
                        break
                arm.command_velocity(qdot)
                rot_state = "STOPPED"
            elif taring:
                qdot = zero  # hold still while the tare averages
                arm.command_velocity(qdot)
                rot_state, phase = "IDLE", "tare"
            else:
                wf = filt.step(w_tip, dt)
                if drilling:
                    cmd = rotation.step(sp.current, dt)
                    rpm_cmd, rot_state = cmd.rpm, cmd.state
                    if cmd.rpm >= 0.0:
                        creep_since = None
                    elif _advancing(J, a.qdot):
                        # a file that stops turning while the arm still presses it in is a
                        # chisel: until the arm, pulled back, stops advancing (at most
                        # CREEP_MAX), creep forward, winding a locked file 20× slower than cutting
                        creep_since = t if creep_since is None else creep_since
                        if t - creep_since < CREEP_MAX:
                            rpm_cmd = CREEP * config.rotation.cut_rpm
                    smoothed = filt.smoothed
                    # a reversing file no longer cuts: back off at once, not after the reversal
                    twist = drill.step(depth, wf, dt,
                                       pull_back=cmd.pull_back or cmd.state == "REVERSE",
                                       fz_axial=smoothed[2] if smoothed else None)
                    # deeper only while the file cuts: not over the soft force limit, not while
                    # the spindle starts, reverses or resumes (a stalled file is a chisel)
                    if twist[2] > 0.0 and (verdict.soft_force or rot_state != "CUT"):
                        twist = (*twist[:2], 0.0, *twist[3:])
                    phase = drill.state
                    if drill.done:
                        m.at_length(t)  # the alignment that matters: with the file at length
                        drill.withdraw()
                    elif phase == "withdrawn" and withdraw_until is None:
                        reason = "completed"
                        detail = (f"reached the working length at {m.time_to_length:.2f} s and "
                                  "withdrew" if m.time_to_length is not None else "withdrew")
                        arm.stop()
                        spindle.stop()
                        break
                else:
                    twist = admittance.step(wf, dt)
                qdot, _ = mapper.step(a.q, J, twist, dt, T_base_tool=T)
                arm.command_velocity(qdot)
                spindle.command_rpm(rpm_cmd)
            tick_seconds = time.perf_counter() - w0
            if measure_ticks:
                ticks.append(tick_seconds)
            if log is not None and steps % config.log_every == 0:
                _log(log, steps, config, t, a.q, T, raw, w_tip, qdot, m.target(truth), depth, sp,
                     rot_state, phase, "ok" if stop is None else f"stop:{reason}")
            fractured = m.update(t, p_tip, w_tip, truth, rotation)
            steps += 1
            if on_tick is not None and t - last_display >= display_every:
                last_display = t
                force = 0.0 if w_tip is None else math.sqrt(sum(x * x for x in w_tip[:3]))
                on_tick(TickInfo(t, force, depth, sp.current, rot_state, phase,
                                 "ok" if stop is None else f"stop:{reason}"))
            if fractured and stop is None:
                reason, detail = "fracture", f"the file fractured ({fractured}) at {t:.2f} s"
                arm.stop()
                spindle.stop()
                break
            # ticks on a fixed grid, not a period after each (late) wake: the commands keep
            # the clock's cadence; after a wake over a period late the grid starts again
            t_next += dt
            if t > t_next:  # already past the next tick: no back-to-back ticks to catch up
                t_next = t + dt
            clock.sleep_until(t_next)
            t = clock.now()
    finally:
        arm.stop()
        spindle.stop()
        if log is not None:
            log.close()
    return RunSummary(reason, detail, t - (t_end - config.duration), steps,
                      time.perf_counter() - wall0, m.result(rotation), ticks)


def _advancing(J: np.ndarray, qdot: np.ndarray) -> bool:
    """True while the tool tip still moves deeper (tool +z faster than 0.05 mm/s)."""
    return float(J[2] @ qdot) > 5e-5


def _log(log, steps, config, t, q, T, raw, w_tip, qdot, target, depth, sp, rot, phase, safety):
    if log is None:
        return
    e = euler_xyz_from_matrix(T[:3, :3]).tolist()
    p = T[:3, 3].tolist()
    wt = w_tip if w_tip is not None else (math.nan,) * 6
    log.append((
        t, *(float(v) * _DEG for v in q),
        p[0] * 1e3, p[1] * 1e3, p[2] * 1e3, e[0] * _DEG, e[1] * _DEG, e[2] * _DEG,
        *raw, *wt, *(float(v) * _DEG for v in qdot),
        target[0] * 1e3, target[1] * 1e3, target[2] * 1e3, depth * 1e3,
        sp.rpm, sp.current * 1e3, rot or "-", phase or "-", safety,
    ))


class _Metrics:
    """The run's figures, accumulated tick by tick from the loop and the simulation's truth."""

    def __init__(self, drilling: bool):
        self.drilling = drilling
        self.n = 0
        self.sq_err = 0.0
        self.max_force = 0.0
        self.path = 0.0
        self.p_prev = None
        self.depth = -math.inf
        self.max_torque = 0.0
        self.alignment = math.nan
        self.time_to_length = None
        self.fractured = None
        self.completeness = 0.0
        self._frozen_alignment = None
        self._straight_alignment = None

    def at_length(self, t: float) -> None:
        """The drill reached its target depth: freeze the alignment, note the time."""
        if self._frozen_alignment is None:
            self._frozen_alignment = self.alignment
        if self.time_to_length is None:
            self.time_to_length = t

    def target(self, truth) -> tuple[float, float, float]:
        if truth is None:
            return (math.nan,) * 3
        tg = truth.get("target")
        return tuple(tg) if tg is not None else (math.nan,) * 3

    def update(self, t, p_tip, w_tip, truth, rotation) -> str | None:
        if w_tip is not None:
            f = math.sqrt(w_tip[0] ** 2 + w_tip[1] ** 2 + w_tip[2] ** 2)
            self.max_force = max(self.max_force, f)
        if self.p_prev is not None:
            a, b = p_tip, self.p_prev
            self.path += math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)
        self.p_prev = p_tip
        if truth is None:
            return None
        tr = truth
        if not self.drilling:
            tg = tr.get("target")
            if tg is not None:
                self.sq_err += ((p_tip[0] - tg[0]) ** 2 + (p_tip[1] - tg[1]) ** 2
                                + (p_tip[2] - tg[2]) ** 2)
                self.n += 1
            return None
        out = tr.get("canal")
        if out is None:
            return None
        self.depth = max(self.depth, out.depth)
        self.max_torque = max(self.max_torque, abs(out.torque_about_axis))
        self.alignment = tr.get("alignment", out.alignment_error)
        straight = tr.get("straight_depth")
        if self._straight_alignment is None and straight is not None and out.depth >= straight:
            self._straight_alignment = self.alignment
        wl = tr.get("working_length")
        if wl and self.time_to_length is None and out.depth >= wl:
            self.time_to_length = t
        if wl:
            self.completeness = max(self.completeness, min(1.0, max(0.0, out.depth) / wl))
        self.fractured = out.fractured
        return out.fractured

    def result(self, rotation) -> dict:
        if not self.drilling:
            return {
                "tracking_rms": math.sqrt(self.sq_err / self.n) if self.n else math.nan,
                "max_force": self.max_force,
                "path_length": self.path,
            }
        return {
            "depth": self.depth if math.isfinite(self.depth) else 0.0,
            "reversals": rotation.reversals if rotation is not None else 0,
            "spikes_ignored": rotation.spikes_ignored if rotation is not None else 0,
            "file_fractured": self.fractured is not None,
            "fracture_kind": self.fractured,
            "max_torque": self.max_torque,
            "max_force": self.max_force,
            # with the canal's straight access, once the tip has gone through it (or as far as
            # it got); then with the file at length, where the curve bends it
            "alignment_error": (self._straight_alignment if self._straight_alignment is not None
                                else self.alignment),
            "alignment_at_length": self._frozen_alignment,
            "time_to_length": self.time_to_length,
            "completeness": self.completeness,
        }
