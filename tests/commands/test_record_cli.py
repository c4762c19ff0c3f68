"""``dentical record`` against the fake rig (the fake Meca500 and a Net F/T that weighs the handpiece)."""

from __future__ import annotations

import json
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from dentical.io.units import DEG

pytest.importorskip("mecademicpy")
pytest.importorskip("pynetft")

from dentical.backends.fakes.rig import START_DEG, FakeRig  # noqa: E402
from dentical.sim.sensor import HANDPIECE  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "data"
#: quick: 30 records (30 ms), no settle, full joint speed
FAST = ("--samples", "30", "--settle", "0", "--joint-vel", "100")
#: five wrist orientations a few tens of degrees apart: well spread gravity directions
STATIC_PLAN = np.array([START_DEG, (0, 10, 10, 0, 30, 0), (0, 10, 10, 60, 30, 0),
                        (0, 10, 10, 60, 30, 90), (0, 10, 10, -30, 50, 150)], dtype=float)


@pytest.fixture(scope="module")
def rig():
    with FakeRig() as r:
        yield r


def _options(rig, with_ft=True):
    ft = ["--ft", rig.ft.address, "--ft-http-port", str(rig.ft.http_port)] if with_ft else []
    return ["--robot", rig.arm.address, *ft]


def _plan(tmp_path, rows, name="plan.csv") -> Path:
    p = tmp_path / name
    p.write_text("j1,j2,j3,j4,j5,j6\n" + "".join(",".join(f"{v:g}" for v in r) + "\n" for r in rows))
    return p


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_plan_mode_records_a_static_dataset_that_gravity_fit_reads_as_it_is(rig, tmp_path, run):
    out = tmp_path / "static.csv"
    r = run("record", *_options(rig), "--plan", _plan(tmp_path, STATIC_PLAN), "-o", out, "--yes",
            *FAST, "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["poses"] == 5 and doc["file"] == str(out) and doc["stop_reason"] == "completed"
    assert all(max(p["std"].values()) < 0.01 for p in doc["records"])  # the fake's 2 mN noise
    text = out.read_text()
    assert text.startswith("# dentical record (plan") and "fx_std_N" in text
    # the robot was released: deactivated after the plan
    assert not rig.arm.activated

    fit = run("gravity-fit", out, "--json")
    assert fit.exit_code == 0, fit.output
    g = json.loads(fit.stdout)
    assert g["mass_kg"] == pytest.approx(HANDPIECE.mass, abs=0.5e-3)
    assert np.allclose(g["com_mm"], np.array(HANDPIECE.com) * 1e3, atol=0.5)
    assert np.allclose(g["force_bias_N"], HANDPIECE.force_bias, atol=5e-3)


def test_plan_mode_records_touches_that_tcp_solves(rig, tmp_path, run):
    """Four joint sets of the sample recording pivot the long file's tip: tcp finds it again."""
    joints = np.loadtxt(DATA / "sample_poses/tcp_long_12_joints.csv", delimiter=",", comments="#",
                        skiprows=4)[[3, 4, 5, 6]]
    out = tmp_path / "touches.csv"
    r = run("record", *_options(rig, with_ft=False), "--plan", _plan(tmp_path, joints), "-o", out,
            "--yes", *FAST)
    assert r.exit_code == 0, r.output
    assert "4 poses recorded" in r.stdout
    tcp = run("tcp", out, "--json")
    assert tcp.exit_code == 0, tcp.output
    truth = json.loads((DATA / "sample_poses/truth.json").read_text())["tips_mm"]["long"]
    assert np.allclose(json.loads(tcp.stdout)["tcp"], truth, atol=0.3)


def test_interactive_mode_takes_a_pose_per_enter_and_stops_at_q(rig, tmp_path, run):
    out = tmp_path / "here.csv"
    r = run("record", *_options(rig), "--monitor-port", rig.arm.monitor_port, "-o", out,
            *FAST, "--json", input="\n\nq\nignored\n")
    assert r.exit_code == 0, r.output
    assert r.stderr.count("press Enter to take pose") == 3
    assert "pose 2: joints" in r.stderr
    doc = json.loads(r.stdout)
    assert doc["poses"] == 2 and doc["stop_reason"] == "finished"
    from dentical.io.csvio import read_table

    t = read_table(str(out), require=("wrench", "pose", "joints"))
    assert np.allclose(t.joints() / DEG, rig.arm.joints_deg, atol=0.01)
    assert np.allclose(t.wrenches().std(axis=0), 0.0, atol=0.01)  # the same place twice


def test_interactive_mode_ends_at_end_of_input_and_without_a_pose_writes_nothing(rig, tmp_path, run):
    out = tmp_path / "none.csv"
    r = run("record", *_options(rig, with_ft=False), "--monitor-port", rig.arm.monitor_port,
            "-o", out, input="")
    assert r.exit_code == 2 and "no pose was taken" in r.stderr
    assert not out.exists()


def test_a_robot_error_mid_plan_keeps_the_poses_so_far_and_exits_3(rig, tmp_path, run):
    from dentical.backends.meca500 import Meca500Arm

    out = tmp_path / "cut.csv"
    plan = _plan(tmp_path, STATIC_PLAN[:4])

    def inject_after_first_pose():
        deadline = time.monotonic() + 10.0
        while not out.exists() and time.monotonic() < deadline:
            time.sleep(0.002)
        rig.arm.inject_error()

    th = threading.Thread(target=inject_after_first_pose, daemon=True)
    th.start()
    r = run("record", *_options(rig), "--plan", plan, "-o", out, "--yes", *FAST)
    th.join()
    try:
        assert r.exit_code == 3, r.output
        line = r.stderr.strip().splitlines()[-1]
        assert line.startswith("dentical: error: robot ") and "[3005]" in line
        assert "saved in" in line and str(out) in line
        assert "Traceback" not in r.output
        kept = [ln for ln in out.read_text().splitlines() if ln and not ln.startswith("#")]
        assert 2 <= len(kept) <= 3  # the header and the pose(s) taken before the error
    finally:
        Meca500Arm.connect(rig.arm.address, reset_error=True).close()  # for the next test


def test_a_plan_outside_the_limits_is_refused_before_any_connection(tmp_path, run, one_line_error):
    plan = _plan(tmp_path, [(0, 0, 0, 0, 60, 0), (0, 0, 0, 0, 60, 200)])
    t = time.monotonic()
    r = run("record", "--robot", f"127.0.0.1:{_free_port()}", "--plan", plan, "-o",
            tmp_path / "x.csv", "--yes")
    one_line_error(r, "line 3: j6 = 200.000 deg is outside", "nothing was moved")
    assert time.monotonic() - t < 2.0
    assert not (tmp_path / "x.csv").exists()


def test_no_robot_fails_fast_in_one_line(tmp_path, run):
    port = _free_port()
    for extra in ([], ["--plan", _plan(tmp_path, [START_DEG]), "--yes"]):
        t = time.monotonic()
        r = run("record", "--robot", f"127.0.0.1:{port}", "--monitor-port", port, *extra,
                "-o", tmp_path / "x.csv")
        assert time.monotonic() - t < 5.0
        assert r.exit_code == 3, r.output
        text = r.stderr.strip()
        assert "\n" not in text and text.startswith("dentical: error: robot 127.0.0.1:") \
            and "refused" in text, text


def test_the_plan_mode_asks_before_moving(rig, tmp_path, run):
    r = run("record", *_options(rig), "--plan", _plan(tmp_path, [START_DEG]), "-o",
            tmp_path / "x.csv", input="n\n")
    assert r.exit_code != 0 and "Start?" in r.stderr
    assert not rig.arm.activated and not (tmp_path / "x.csv").exists()
