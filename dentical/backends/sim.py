"""The simulated rig behind the device interfaces: arm, F/T sensor, spindle and clock.

:class:`SimRig` owns the plant models of :mod:`dentical.sim` (the arm, the sensor with the
handpiece's weight, the operator's hand or the tooth and canal, the spindle) and exposes them
through the same protocols as the real devices (:mod:`dentical.backends.base`), so the runtime
cannot tell them apart. Time is simulated: :meth:`SimClock.sleep_until` integrates the plants up
to the requested time, and the run is as fast as the computer allows unless ``realtime`` paces
it to the wall clock. Everything is seeded: one seed, one run, bit for bit
(docs/simulation.md).

Faults for rehearsal (``inject``), each at a seeded time in the middle half of the run:

* ``force-spike``: one sensor sample with a 20 N spike on fz;
* ``sensor-dropout``: the sensor delivers nothing for 0.5 s;
* ``robot-error``: the arm goes into error (as a Meca500 motion error) and halts.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from dentical.backends.base import ArmState, SpindleState, WrenchSample
from dentical.control.wrench import T_sensor_tool
from dentical.errors import InputError
from dentical.kinematics.payload import GravityParams
from dentical.kinematics.pinocchio_model import PinocchioKinematics
from dentical.kinematics.robot import SerialRobot
from dentical.sim.arm import ArmParams, SimArm
from dentical.sim.canal import CanalParams, SimCanal
from dentical.sim.hand import HandParams, SimHand
from dentical.sim.sensor import ContactMapper, SensorParams, SimForceSensor
from dentical.sim.spindle import SimSpindle, SpindleParams

__all__ = ["FAULTS", "SimClock", "SimRig", "SimScenario"]

FAULTS = ("force-spike", "sensor-dropout", "robot-error")


@dataclass(frozen=True)
class SimScenario:
    """What the simulated world is (SI).

    Attributes
    ----------
    mode : {"drag", "drill"}
        The operator's hand pulls the tool (drag), or a tooth with a canal waits below it.
    seed : int
        One seed for every random draw of the run.
    q0 : tuple of float
        Starting joint angles (rad).
    payload : GravityParams
        The true weight and bias below the sensor (the controller has only its estimate).
    T_flange_sensor, T_flange_tool : ndarray, shape (4, 4)
        Where the sensor and the tool really are on the flange (m).
    duration : float
        Length of the run (s), for placing an injected fault.
    inject : str or None
        One of :data:`FAULTS`.
    file_damage : float
        Fatigue damage the drilling file already carries (Miner's sum, from the file logbook;
        docs/logbook.md#the-damage-carries-into-the-simulation): a worn file breaks sooner.
    """

    mode: str
    seed: int
    q0: tuple[float, ...]
    payload: GravityParams
    T_flange_sensor: np.ndarray
    T_flange_tool: np.ndarray
    duration: float
    inject: str | None = None
    #: range of the delay (s) between sending a velocity command and the arm acting on it:
    #: the 1–3 ms of timing jitter of docs/simulation.md#arm, drawn per command
    latency: tuple[float, float] = (0.001, 0.003)
    arm: ArmParams = ArmParams()
    sensor_noise: bool = True
    hand: HandParams = HandParams()
    #: twice the canal model's own taper-lock rate: the rehearsal scenario should see the
    #: rotation guard act (and a file without it break) within one filing, ≈ 30 s of cutting
    canal: CanalParams = CanalParams(lock_rate=0.15)
    spindle: SpindleParams = SpindleParams()
    file_damage: float = 0.0

    def __post_init__(self) -> None:
        if self.mode not in ("drag", "drill"):
            raise InputError(f"mode {self.mode!r}: expected drag or drill")
        if self.inject is not None and self.inject not in FAULTS:
            raise InputError(f"--inject {self.inject!r}: expected one of {', '.join(FAULTS)}")


class SimClock:
    """Simulated time; sleeping integrates the rig's plants up to the wake-up time.

    With ``realtime`` it also waits for the wall clock, so a rehearsal runs at the rig's pace.
    """

    def __init__(self, rig: SimRig, realtime: bool = False):
        self._rig = rig
        self._realtime = realtime
        self._wall0 = time.perf_counter()

    def now(self) -> float:
        """Simulated time (s)."""
        return self._rig.t

    def sleep_until(self, t: float) -> None:
        """Advance the simulation to ``t`` (s); in real time, also wait for the wall clock."""
        self._rig.advance(t - self._rig.t)
        if self._realtime:
            delay = self._wall0 + t - time.perf_counter()
            if delay > 0:
                time.sleep(delay)


class SimRig:
    """The simulated arm, sensor, spindle and world, behind the device protocols.

    Parameters
    ----------
    robot : SerialRobot
    scenario : SimScenario
    realtime : bool
        Pace :attr:`clock` to the wall clock.

    Attributes
    ----------
    arm, sensor, spindle : the device interfaces (ArmBackend, ForceSensorBackend,
        SpindleBackend) of this rig.
    clock : SimClock
    truth : dict
        What the plants know and the controller does not (tip position, canal output...),
        for the run's summary and the log's ground truth.
    """

    def __init__(self, robot: SerialRobot, scenario: SimScenario, realtime: bool = False):
        self.robot = robot
        self.scenario = sc = scenario
        rng = np.random.default_rng(sc.seed)
        # independent streams per plant: adding a draw to one never shifts another
        r_arm, r_sensor, r_world, r_spindle, r_fault, r_link = rng.spawn(6)
        self._arm = SimArm(robot, sc.arm, r_arm, q0=sc.q0)
        self._kin = PinocchioKinematics(robot, sc.T_flange_tool)
        noise = {} if sc.sensor_noise else {"noise_force": 0.0, "noise_torque": 0.0}
        self._sensor = SimForceSensor(SensorParams(payload=sc.payload, **noise), r_sensor)
        self._contact = ContactMapper(T_sensor_tool(sc.T_flange_sensor, sc.T_flange_tool))
        self._R_tool_sensor = (np.asarray(sc.T_flange_tool)[:3, :3].T
                               @ np.asarray(sc.T_flange_sensor)[:3, :3])
        self._spindle = SimSpindle(sc.spindle, r_spindle)
        self.t = 0.0
        T = self._kin.fk(np.asarray(sc.q0), "tool").copy()
        self._p_tip = T[:3, 3].tolist()
        self._R_tool = T[:3, :3]
        self._T_flat = T.ravel().tolist()
        self._v_tip = (0.0, 0.0, 0.0)
        self.tip0 = T[:3, 3].copy()
        self.axis0 = T[:3, 2].copy()
        self.hand = SimHand(sc.hand, r_world, origin=self.tip0) if sc.mode == "drag" else None
        self.canal = (SimCanal(sc.canal, r_world, tip0=self.tip0, axis0=self.axis0)
                      if sc.mode == "drill" else None)
        if self.canal is not None:
            self.canal.file.damage = sc.file_damage  # the file's history, from the logbook
        self._load = 0.0
        # the link to the robot: a velocity command takes effect `latency` after it is sent,
        # in the order sent
        self._latency = sc.latency
        self._link_rng = r_link
        self._queue: list[tuple[float, list[float]]] = []
        self._sample: WrenchSample | None = None
        self._seq = 0
        self._current = sc.spindle.i0
        self.fault_at = (float(r_fault.uniform(0.25, 0.75)) * sc.duration
                         if sc.inject else math.inf)
        self.fault_done = False
        self.truth: dict = {"target": tuple(self.tip0), "canal": None,
                            "working_length": None, "straight_depth": None}
        if self.canal is not None:
            self.truth["working_length"] = self.canal.working_length
            # the drawn misalignment of the canal with the starting tool axis
            self.truth["canal_tilt"] = self.canal.tilt
            self.truth["canal_offset"] = self.canal.offset
            cp = self.canal.params
            # where the canal starts to curve: the straight access ends there
            self.truth["straight_depth"] = (cp.curve_start if cp.curve_angle > 0.0
                                            else self.canal.working_length)
            self._canal_axis = self.canal.axis.tolist()
        self.arm = _Arm(self)
        self.sensor = _Sensor(self)
        self.spindle = _Spindle(self)
        self.clock = SimClock(self, realtime)
        self._measure()

    # --- the world between two ticks ------------------------------------------------------------

    def advance(self, dt: float) -> None:
        """Integrate every plant by ``dt`` (s) and take the sensor's next sample."""
        if dt <= 0:
            return
        t = self.t + dt
        q = self._queue
        while q and q[0][0] <= self.t + 1e-12:
            qdot = q.pop(0)[1]
            self._arm.command(qdot, self.t)  # the watchdog counts from its arrival
        self._arm.step(dt, self.t)
        self._current = self._spindle.step(dt, self._load)
        self.t = t
        if not self.fault_done and t >= self.fault_at:
            self._inject()
        p_prev = self._p_tip
        T = self._kin.fk(self._arm.q, "tool")
        self._R_tool = T[:3, :3]
        self._T_flat = Tf = T.ravel().tolist()
        p = [Tf[3], Tf[7], Tf[11]]
        self._p_tip = p
        self._v_tip = ((p[0] - p_prev[0]) / dt, (p[1] - p_prev[1]) / dt, (p[2] - p_prev[2]) / dt)
        self._measure(dt)

    def _send(self, qdot: list[float]) -> None:
        """Queue a velocity command; it arrives after the link's latency, never before the last."""
        lo, hi = self._latency
        delay = lo + (hi - lo) * float(self._link_rng.random()) if hi > 0.0 else 0.0
        t_arrive = self.t + delay
        if self._queue and t_arrive < self._queue[-1][0]:
            t_arrive = self._queue[-1][0]
        if delay == 0.0 and not self._queue:
            self._arm.command(qdot, self.t)
            return
        self._queue.append((t_arrive, qdot))

    def _inject(self) -> None:
        self.fault_done = True
        kind = self.scenario.inject
        if kind == "force-spike":
            self._sensor.spike(20.0, axis=2)
        elif kind == "sensor-dropout":
            self._sensor.dropout(0.5)
        elif kind == "robot-error":
            self._arm.inject_error("simulated motion error [3005]")

    def _measure(self, dt: float = 0.0) -> None:
        """Contact forces at the current pose, the sensor's sample, the spindle's load."""
        p, R, Tf = self._p_tip, self._R_tool, self._T_flat
        Rf = Tf[0:3] + Tf[4:7] + Tf[8:11]  # row-major: the plants take plain floats
        if self.hand is not None:
            f_base, m_base = self.hand.wrench_base(self.t, p, self._v_tip, Rf)
            self.truth["target"] = self.hand.last_target
            self._load = 0.0
        elif dt > 0:
            out = self.canal.step(dt, p, (Rf[2], Rf[5], Rf[8]), self._v_tip, self._spindle.rpm)
            self.truth["canal"] = out
            # alignment with the canal's (straight) access axis: in the curved apical part the
            # file bends and a straight tool cannot follow the local tangent
            a = self._canal_axis
            c = Rf[2] * a[0] + Rf[5] * a[1] + Rf[8] * a[2]
            self.truth["alignment"] = math.acos(max(-1.0, min(1.0, c)))
            f_base, m_base = out.force_base, out.moment_base
            self._load = -out.torque_about_axis  # the file's resistance loads the motor
        else:
            f_base, m_base = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        contact = self._contact.base(Rf, f_base, m_base)
        w = self._sensor.sample(self.t, (R @ self._R_tool_sensor).ravel().tolist(), contact)
        if w is not None:
            self._seq += 1
            self._sample = WrenchSample(self.t, w, True, self._seq)

    @property
    def tip(self) -> np.ndarray:
        """The true tool-tip position (m, base frame)."""
        return np.array(self._p_tip)


class _Arm:
    """ArmBackend of the simulated rig (rad, rad/s: no unit conversion needed)."""

    def __init__(self, rig: SimRig):
        self._rig = rig
        self.robot = rig.robot

    def read(self) -> ArmState:
        a = self._rig._arm
        return ArmState(self._rig.t, a.q, a.qdot, a.error)  # the arm hands out copies

    def command_velocity(self, qdot) -> None:
        self._rig._send(list(qdot))

    def stop(self) -> None:
        self._rig._send([0.0] * self.robot.n)


class _Sensor:
    """ForceSensorBackend of the simulated rig."""

    def __init__(self, rig: SimRig):
        self._rig = rig

    def read(self) -> WrenchSample | None:
        return self._rig._sample


class _Spindle:
    """SpindleBackend of the simulated rig."""

    def __init__(self, rig: SimRig):
        self._rig = rig

    def command_rpm(self, rpm: float) -> None:
        self._rig._spindle.command(rpm)

    def read(self) -> SpindleState:
        s = self._rig._spindle
        return SpindleState(s.rpm, self._rig._current)

    def stop(self) -> None:
        self._rig._spindle.stop()
