"""Plant models of the simulated rig (docs/simulation.md): arm, F/T sensor, hand, canal, spindle.

Each model is a small class with a validated, frozen parameter dataclass, SI units inside
(m, rad, N, N·m, s, A; rpm at the spindle and canal APIs), and randomness only from the
``numpy.random.Generator`` it is given, so that one seed reproduces a run bit for bit. Give each
model its own generator (e.g. ``np.random.default_rng(seed).spawn(5)``) so that changing one
model's use of random numbers does not change the others'.

* :mod:`~dentical.sim.arm`: joint-velocity tracking with lag, acceleration cap, watchdog and
  joint limits (docs/simulation.md#arm);
* :mod:`~dentical.sim.sensor`: the Mini40's raw wrench with payload, drifting bias and noise
  (docs/simulation.md#forcetorque-sensor);
* :mod:`~dentical.sim.hand`: the operator's spring-damper hand (docs/simulation.md#operators-hand);
* :mod:`~dentical.sim.canal`: tooth, canal, file torque, taper lock and fracture
  (docs/simulation.md#tooth-and-canal, docs/simulation.md#file-torque-and-fracture);
* :mod:`~dentical.sim.spindle`: speed and motor current (docs/simulation.md#motor-current).

The backend (``dentical/backends/sim``) wires them together, adds timing jitter and speaks the
devices' protocols.
"""

from dentical.sim.arm import ArmParams, SimArm
from dentical.sim.canal import CanalOutput, CanalParams, FileParams, SimCanal, SimFile
from dentical.sim.hand import HandParams, SimHand
from dentical.sim.sensor import HANDPIECE, ContactMapper, SensorParams, SimForceSensor, contact_at_sensor
from dentical.sim.spindle import SimSpindle, SpindleParams

__all__ = [
    "HANDPIECE",
    "ArmParams",
    "CanalOutput",
    "CanalParams",
    "ContactMapper",
    "FileParams",
    "HandParams",
    "SensorParams",
    "SimArm",
    "SimCanal",
    "SimFile",
    "SimForceSensor",
    "SimHand",
    "SimSpindle",
    "SpindleParams",
    "contact_at_sensor",
]
