"""The run's device policies on real protocols: a spindle fault on CANopen, the sensor guard.

The spindle drive is the fake CiA 402 node on python-can's virtual bus, driven through the real
backend (canopen); the arm and the sensor are the simulated rig's, paced to the wall clock so
that the drive's real-time messages arrive as they would.
"""

from __future__ import annotations

import threading
import time

from dentical.backends.fakes.cia402 import FakeCia402Drive
from dentical.backends.sim import SimRig, SimScenario
from dentical.backends.spindle_canopen import CanAddress, CanopenSpindle
from dentical.kinematics.robot import meca500_r3
from dentical.runtime.devices import switch_interval
from dentical.runtime.loop import run_loop


def _wall_paced_rig(cfg) -> SimRig:
    """The simulated arm and sensor of a drill, paced to the wall clock as the drive is."""
    return SimRig(meca500_r3(), SimScenario(mode="drill", seed=0, q0=cfg.q0, payload=cfg.gravity,
                                            T_flange_sensor=cfg.T_flange_sensor,
                                            T_flange_tool=cfg.T_flange_tool,
                                            duration=cfg.duration), realtime=True)


def test_a_spindle_fault_stops_the_drill(config):
    cfg = config("drill", duration=3.0)
    rig = _wall_paced_rig(cfg)
    with switch_interval(2e-4), FakeCia402Drive("loop-test", 4) as drive, \
            CanopenSpindle.connect(CanAddress("virtual", "loop-test", 4), enable=True) as spindle:
        timer = threading.Timer(1.0, lambda: drive.fault(0x2310))
        timer.start()
        try:
            summary = run_loop(cfg, rig.arm, rig.sensor, spindle, rig.clock, truth=rig.truth,
                               judge_deadline=False)
        finally:
            timer.cancel()
        assert summary.stop_reason == "spindle", summary.detail
        assert "spindle" in summary.detail and summary.sim_seconds < 2.9
        assert spindle.read().fault is not None


def test_a_drill_on_the_drive_keeps_its_watchdog_fed(config):
    # the loop's read() and command_rpm() every tick keep the heartbeat going: no false stop
    cfg = config("drill", duration=1.5)
    rig = _wall_paced_rig(cfg)
    with switch_interval(2e-4), FakeCia402Drive("loop-watch", 4) as drive, \
            CanopenSpindle.connect(CanAddress("virtual", "loop-watch", 4), enable=True,
                                   watchdog=0.1) as spindle:
        summary = run_loop(cfg, rig.arm, rig.sensor, spindle, rig.clock, truth=rig.truth,
                           judge_deadline=False)
        assert summary.stop_reason == "completed", summary.detail
        assert drive.watchdog_fired_at is None and not spindle._beat.silenced
        t_end = time.monotonic() + 0.5  # the loop's own stop at the end, confirmed
        while drive.state != "SWITCHED ON" and time.monotonic() < t_end:
            spindle.read()
            time.sleep(0.002)
        assert drive.state == "SWITCHED ON"
    assert drive._get(0x1016, 1) == 0  # closed cleanly: told to stop watching
