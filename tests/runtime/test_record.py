"""The recording procedures against the fake Meca500 and the fake rig, through mecademicpy and pynetft."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dentical.errors import InputError
from dentical.io.units import DEG, pose_mecademic_from_si
from dentical.kinematics.forward import T_base_flange
from dentical.kinematics.robot import meca500_r3
from dentical.kinematics.rotations import pose_from_transform

pytest.importorskip("mecademicpy")
pytest.importorskip("pynetft")

from dentical.backends.fakes.meca500 import FakeMeca500  # noqa: E402
from dentical.backends.fakes.rig import FakeRig  # noqa: E402
from dentical.backends.meca500 import Meca500Arm  # noqa: E402
from dentical.backends.netft import NetFTSensor  # noqa: E402
from dentical.runtime import record as R  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "data"
TRF = (79.9, 0.1, 77.9, 2.8, -4.2, 0.0)
WRF = (10.0, -20.0, 5.0, 0.0, 0.0, 30.0)
FAST = R.StillSettings(window=0.03, timeout=5.0, settle=0.0, samples=20)


def _flange_fk(q_deg):
    return pose_mecademic_from_si(pose_from_transform(T_base_flange(meca500_r3(), np.asarray(q_deg) * DEG)))


def test_flange_pose_takes_the_robots_pose_back_through_its_trf_and_wrf():
    q = (10.0, 20.0, 5.0, -30.0, 60.0, 45.0)
    with FakeMeca500(q0_deg=q, trf=TRF, wrf=WRF) as fake, \
            Meca500Arm.monitor(fake.address, port=fake.monitor_port) as mon:
        reading = R.wait_still(mon, FAST)
    assert np.allclose(reading.trf_mm_deg, TRF) and np.allclose(reading.wrf_mm_deg, WRF)
    assert np.allclose(reading.joints_deg, q)
    assert np.allclose(R.flange_pose(reading), _flange_fk(q), atol=1e-5)


def test_interactive_while_another_client_jogs_gives_a_tcp_dataset(tmp_path):
    """The monitor watches while a control client (the MecaPortal's part) moves the arm."""
    import json

    from dentical.calibration.sources import solve_tcp_file
    from dentical.io.csvio import read_table

    plan = read_table(DATA / "sample_poses/tcp_long_12_joints.csv").joints() / DEG
    targets = plan[[0, 3, 6, 9]]
    with FakeMeca500(q0_deg=targets[0], trf=TRF) as fake, \
            Meca500Arm.connect(fake.address) as jog, \
            Meca500Arm.monitor(fake.address, port=fake.monitor_port) as mon:
        def ask(k):
            if k > len(targets):
                return "q"
            jog.move_joints(targets[k - 1], timeout=10.0, joint_vel_percent=100.0)
            return ""

        out = tmp_path / "touches.csv"
        writer = R.PoseWriter(str(out), False, R.header_lines(mon.address, None, FAST, "interactive"))
        result = R.record_interactive(mon, None, writer, ask, FAST)
    assert result.stop_reason == "finished" and len(result.poses) == 4
    text = out.read_text()
    assert "TRF 79.9,0.1,77.9,2.8,-4.2,0" in text  # the frame the poses were taken under
    _, res = solve_tcp_file(str(out))
    truth = json.loads((DATA / "sample_poses/truth.json").read_text())["tips_mm"]["long"]
    # the sample joints carry 0.03 mm of touch noise; four of them pin the tip within ~0.1 mm
    assert np.allclose(res.tcp / 1e-3, truth, atol=0.3)


def test_a_robot_error_mid_plan_keeps_the_poses_taken(tmp_path):
    plan = np.array([[0, 10, 10, 0, 70, 0], [0, 10, 10, 30, 60, 0], [0, 10, 10, -30, 50, 60.0]])
    out = tmp_path / "static.csv"
    with FakeRig() as rig, Meca500Arm.connect(rig.arm.address, link_timeout=R.RECORD_LINK_TIMEOUT) as arm, \
            NetFTSensor(rig.ft.host, rig.ft.rdt_port, rig.ft.http_port) as ft:
        writer = R.PoseWriter(str(out), True)

        def on_pose(p):
            if p.index == 1:
                rig.arm.inject_error()

        result = R.record_plan(arm, ft, plan, writer, FAST, joint_vel_percent=100.0,
                               on_pose=on_pose)
    assert "in error" in result.stop_reason and "[3005]" in result.stop_reason
    assert len(result.poses) == 1
    from dentical.io.csvio import read_table

    t = read_table(str(out), require=("wrench",))
    assert len(t.lines) == 1 and np.allclose(t.joints()[0] / DEG, plan[0], atol=0.01)


def test_a_plan_outside_the_limits_is_refused_with_its_line(tmp_path):
    p = tmp_path / "plan.csv"
    p.write_text("j1,j2,j3,j4,j5,j6\n0,0,0,0,60,0\n0,0,0,0,130,0\n")
    with pytest.raises(InputError, match=r"line 3: j5 = 130.000 deg is outside .*nothing was moved"):
        R.read_plan(str(p), meca500_r3())
