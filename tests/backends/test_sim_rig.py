"""The simulated rig behind the device protocols: protocols, seeding, the command link."""

from __future__ import annotations

import numpy as np
import pytest

from dentical.backends.base import ArmBackend, Clock, ForceSensorBackend, SpindleBackend
from dentical.backends.sim import SimRig, SimScenario
from dentical.errors import InputError
from dentical.kinematics.api import tool_transform_from_settrf
from dentical.sim.sensor import HANDPIECE

Q0 = tuple(np.radians([0.0, 10.0, 10.0, 0.0, 70.0, 0.0]))


def scenario(**kw):
    args = dict(mode="drag", seed=1, q0=Q0, payload=HANDPIECE, T_flange_sensor=np.eye(4),
                T_flange_tool=tool_transform_from_settrf([79.9, 0.1, 77.9, 3, -4, 0]),
                duration=1.0)
    args.update(kw)
    return SimScenario(**args)


def test_the_rig_speaks_the_device_protocols(meca500):
    rig = SimRig(meca500, scenario())
    assert isinstance(rig.arm, ArmBackend) and isinstance(rig.sensor, ForceSensorBackend)
    assert isinstance(rig.spindle, SpindleBackend) and isinstance(rig.clock, Clock)
    s = rig.sensor.read()
    assert s is not None and len(s.wrench) == 6 and s.ok
    # at rest, out of contact: the sensor reads the payload's weight and bias (≈ 1.7 N)
    assert 1.2 < np.linalg.norm(s.wrench[:3]) < 2.2
    rig.clock.sleep_until(0.01)
    assert rig.clock.now() == pytest.approx(0.01) and rig.sensor.read().t == pytest.approx(0.01)


def test_a_command_arrives_after_the_link_latency(meca500):
    rig = SimRig(meca500, scenario(latency=(0.002, 0.002)))
    rig.arm.command_velocity([0.1, 0, 0, 0, 0, 0])
    rig.clock.sleep_until(0.001)
    rig.clock.sleep_until(0.002)
    assert rig.arm.read().qdot[0] == 0.0  # still in flight
    rig.clock.sleep_until(0.003)
    assert rig.arm.read().qdot[0] > 0.0


def test_seeds_make_the_world(meca500):
    a = SimRig(meca500, scenario(mode="drill", seed=4))
    b = SimRig(meca500, scenario(mode="drill", seed=4))
    c = SimRig(meca500, scenario(mode="drill", seed=5))
    assert a.canal.tilt == b.canal.tilt and a.canal.tilt != c.canal.tilt
    assert np.radians(3) <= a.canal.tilt <= np.radians(8)


def test_bad_scenarios_are_refused():
    with pytest.raises(InputError, match="expected drag or drill"):
        scenario(mode="fly")
    with pytest.raises(InputError, match="--inject 'meteor'"):
        scenario(inject="meteor")
