"""The controller chain of one run, built once from a :class:`RunConfig`: what runs live and on replay.

``dentical run`` (:func:`dentical.runtime.loop.run_loop`) and ``dentical replay admittance``
(:mod:`dentical.runtime.replay_admittance`) both build their per-tick objects here, so a
recorded drag log goes through exactly the compensation, filter, admittance, velocity mapping
and supervisor, with exactly the limits, that the live loop would use (docs/replay.md):

* :class:`~dentical.control.wrench.WrenchCompensator` with the profile's payload and the tool
  frame in the sensor frame, and ``R_tool_sensor`` to orient the sensor from the tool pose;
* :class:`Tare`: the software bias taken on the first ``tare_time`` s (docs/control.md);
* :class:`~dentical.control.filters.WrenchFilter` with the mode's deadband;
* :class:`~dentical.control.admittance.Admittance` (drag), and in drilling the
  :class:`~dentical.control.drilling.DrillController` and the rotation guard;
* :class:`~dentical.control.velocity.VelocityMapper` with the mode's twist clamp and the
  workspace box around the start tip;
* :class:`~dentical.control.supervisor.Supervisor` with the same box and the joint limits.

Building costs nothing per tick: the loops copy these objects into local variables once.
Units: SI (m, rad, N, N·m, s).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from dentical.control.admittance import Admittance
from dentical.control.drilling import DrillController
from dentical.control.filters import WrenchFilter
from dentical.control.rotation import RotationStateMachine
from dentical.control.supervisor import SafetyLimits, Supervisor
from dentical.control.velocity import MapperParams, VelocityMapper
from dentical.control.wrench import T_sensor_tool, WrenchCompensator
from dentical.kinematics.pinocchio_model import PinocchioKinematics
from dentical.kinematics.robot import SerialRobot
from dentical.runtime.config import RunConfig, workspace_box

__all__ = ["DRAG_TWIST_MAX", "DRILL_TWIST_MAX", "ControlChain", "Tare", "build_chain"]

#: largest tool twist per axis (m/s, rad/s): dragging at a brisk hand speed, drilling slowly
DRAG_TWIST_MAX = (0.05, 0.05, 0.05, 0.5, 0.5, 0.5)
DRILL_TWIST_MAX = (0.005, 0.005, 0.005, 0.1, 0.1, 0.1)


class Tare:
    """The software bias of the compensated wrench: its mean over the first ``ticks`` samples.

    The first ``tare_time`` s the arm holds still, out of contact, and the mean of the
    compensated wrench becomes its zero. What it removes is the calibration's residual at this
    orientation (and the sensor's bias drift since the gravity fit), which would otherwise sit
    above the drill's fine deadband and drive the tool on its own. Without a payload model
    (no ``[gravity]``) it is the whole bias.

    Parameters
    ----------
    tare_time : float
        Averaging time (s).
    rate : float
        Sample rate (Hz); ``ticks = max(1, round(tare_time·rate))``.

    Attributes
    ----------
    ticks : int
        Samples averaged.
    offset : tuple of 6 float
        The mean (N, N·m) once the tare is complete, zeros before.
    """

    __slots__ = ("ticks", "n", "_sum", "offset")

    def __init__(self, tare_time: float, rate: float):
        self.ticks = max(1, round(tare_time * rate))
        self.n = 0
        self._sum = [0.0] * 6
        self.offset = (0.0,) * 6

    def add(self, wrench: Sequence[float]) -> bool:
        """Add one compensated wrench (N, N·m); True on the sample that completes the tare."""
        self.n += 1
        self._sum = [a + b for a, b in zip(self._sum, wrench)]
        if self.n == self.ticks:
            self.offset = tuple(v / self.n for v in self._sum)
            return True
        return False


@dataclass(frozen=True)
class ControlChain:
    """The per-tick objects of one run, configured (see the module docstring).

    Attributes
    ----------
    kin : PinocchioKinematics
        FK and the tool Jacobian with the run's tool frame.
    comp : WrenchCompensator
    R_tool_sensor : ndarray, shape (3, 3)
        The sensor's axes in the tool frame: ``R_BS = R_BT·R_tool_sensor``.
    tare : Tare
    filt : WrenchFilter
    admittance : Admittance
    mapper : VelocityMapper
    supervisor : Supervisor
    limits : SafetyLimits
        The supervisor's limits, with the workspace box filled in.
    tip0, axis0 : list of 3 float
        The start tip (m) and tool z axis, base frame.
    box : ((3 float), (3 float))
        The workspace box around the start tip (m, base frame).
    drill : DrillController or None
        Drilling only.
    rotation : RotationStateMachine or None
        Drilling only.
    """

    kin: PinocchioKinematics
    comp: WrenchCompensator
    R_tool_sensor: np.ndarray
    tare: Tare
    filt: WrenchFilter
    admittance: Admittance
    mapper: VelocityMapper
    supervisor: Supervisor
    limits: SafetyLimits
    tip0: list[float]
    axis0: list[float]
    box: tuple[tuple[float, ...], tuple[float, ...]]
    drill: DrillController | None
    rotation: RotationStateMachine | None


def build_chain(config: RunConfig, robot: SerialRobot, q0: np.ndarray) -> ControlChain:
    """Configure every per-tick object of a run, from its configuration and start joints.

    Parameters
    ----------
    config : RunConfig
    robot : SerialRobot
        The arm (joint limits and speed limits for the mapper and the supervisor).
    q0 : array_like, shape (n,)
        Joints at the start (rad): the workspace box is centred on this tip.

    Returns
    -------
    ControlChain
    """
    kin = PinocchioKinematics(robot, config.T_flange_tool)
    comp = WrenchCompensator(config.gravity, T_sensor_tool(config.T_flange_sensor,
                                                           config.T_flange_tool))
    R_tool_sensor = config.T_flange_tool[:3, :3].T @ config.T_flange_sensor[:3, :3]
    T0, _ = kin.fk_jacobian(np.asarray(q0, dtype=float), "tool")
    tip0, axis0 = T0[:3, 3].tolist(), T0[:3, 2].tolist()
    box = workspace_box(np.asarray(tip0))
    limits = (config.limits if config.limits.workspace is not None
              else replace(config.limits, workspace=box))
    drilling = config.mode == "drill"
    # twist clamp (docs/control.md#safety-layer row 4): bounds speed whatever the force
    twist_max = DRILL_TWIST_MAX if drilling else DRAG_TWIST_MAX
    return ControlChain(
        kin=kin, comp=comp, R_tool_sensor=R_tool_sensor,
        tare=Tare(config.tare_time, config.rate),
        filt=WrenchFilter(on=config.deadband),
        admittance=Admittance(config.admittance),
        mapper=VelocityMapper(MapperParams.for_robot(robot, box=box, twist_max=twist_max)),
        supervisor=Supervisor(limits, q_lower=tuple(robot.lower), q_upper=tuple(robot.upper)),
        limits=limits, tip0=tip0, axis0=axis0, box=box,
        drill=DrillController(config.drill) if drilling else None,
        rotation=RotationStateMachine(config.rotation) if drilling else None,
    )
