"""The gravity-fit and gravity-plan commands through click."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dentical.io.profile import load_profile
from dentical.kinematics.payload import GravityParams

DATA = Path(__file__).resolve().parents[2] / "data" / "sample_gravity"
STATIC = str(DATA / "static.csv")
KEYS = {"mass_kg", "com_mm", "force_bias_N", "torque_bias_Nm", "sigma", "rms_force_N",
        "rms_torque_Nm", "max_force_N", "condition", "rank", "n_rows"}






def test_fit_json_contract(run):
    res = run("gravity-fit", STATIC, "--json")
    assert res.exit_code == 0, res.stderr
    d = json.loads(res.stdout)
    assert KEYS <= set(d)
    assert set(d["sigma"]) == {"mass_kg", "com_mm", "force_bias_N", "torque_bias_Nm"}
    assert "tilt_deg" not in d and "holdout" not in d
    assert d["rank"] == 10 and d["n_rows"] == 16
    assert 0.165 < d["mass_kg"] < 0.175 and abs(d["com_mm"][2] - 46.0) < 1.0


def test_fit_tilt_and_holdout_keys(run):
    d = json.loads(run("gravity-fit", STATIC, "--model", "tilt", "--holdout", "3", "--json").stdout)
    assert "tilt_deg" in d and "tilt_deg" in d["sigma"] and d["tilt_deg"] < 1.0
    h = d["holdout"]
    assert len(h["poses"]) == 3 and d["n_rows"] == 13
    assert {"rms_force_N", "rms_torque_Nm", "max_force_N"} <= set(h)


def test_fit_outputs_profile_plot_and_report(tmp_path, run):
    prof, png, rep = tmp_path / "p.toml", tmp_path / "r.png", tmp_path / "r.json"
    res = run("gravity-fit", STATIC, "--profile", str(prof), "--plot", str(png), "-o", str(rep))
    assert res.exit_code == 0, res.stderr
    assert "Verdict" in res.stdout
    profile = load_profile(prof)
    sec = profile.data["gravity"]
    assert sec["model"] == "standard" and sec["sensor_mount"] == [0.0] * 6
    assert set(sec["sigma"]) >= {"mass_kg", "com_mm", "force_bias_N", "torque_bias_Nm"}
    p = GravityParams.from_section(profile.require_gravity())
    d = json.loads(rep.read_text())
    assert p.mass == pytest.approx(d["mass_kg"])
    np.testing.assert_allclose(np.asarray(p.com) * 1e3, d["com_mm"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_pose_columns_give_the_same_fit(tmp_path, run):
    """The same samples given as flange poses (mm, deg) instead of joints."""
    from dentical.io.csvio import read_table
    from dentical.kinematics.forward import T_base_flange
    from dentical.kinematics.robot import meca500_r3
    from dentical.kinematics.rotations import pose_from_transform

    t = read_table(STATIC)
    pose = pose_from_transform(T_base_flange(meca500_r3(), t.joints()))
    pose[:, :3] *= 1e3
    pose[:, 3:] = np.degrees(pose[:, 3:])
    w = t.wrenches()
    lines = ["x,y,z,alpha,beta,gamma,fx_mN,fy_mN,fz_mN,tx,ty,tz"]
    for p_, w_ in zip(pose, w):
        vals = list(p_) + list(w_[:3] * 1e3) + list(w_[3:])
        lines.append(",".join(f"{v:.12g}" for v in vals))
    f = tmp_path / "poses.csv"
    f.write_text("\n".join(lines) + "\n")
    a = json.loads(run("gravity-fit", STATIC, "--json").stdout)
    b = json.loads(run("gravity-fit", str(f), "--json").stdout)
    assert b["mass_kg"] == pytest.approx(a["mass_kg"], rel=1e-8)
    np.testing.assert_allclose(b["com_mm"], a["com_mm"], atol=1e-6)


def test_sensor_mount_option(tmp_path, run, one_line_error):
    """Data recorded with the sensor turned 30° on the flange: the mount recovers the truth."""
    from dentical.calibration.gravity_plan import plan_gravity_poses
    from dentical.calibration.synth_gravity import format_static_csv, synth_static
    from dentical.io.units import pose_si_from_mecademic
    from dentical.kinematics.rotations import transform_from_pose

    mount = "0,0,12,0,0,30"
    T_flange_sensor = transform_from_pose(pose_si_from_mecademic([0, 0, 12, 0, 0, 30]))
    ds = synth_static(plan_gravity_poses(12, seed=0).q, seed=3, T_flange_sensor=T_flange_sensor,
                      gain_error=0, orientation_error=0, visit_force=0, visit_torque=0)
    f = tmp_path / "mounted.csv"
    f.write_text(format_static_csv(ds))
    good = json.loads(run("gravity-fit", str(f), "--sensor-mount", mount, "--json").stdout)
    np.testing.assert_allclose(good["com_mm"], [1.8, -2.4, 46.0], atol=0.05)
    assert good["sensor_mount"] == [0, 0, 12, 0, 0, 30]
    bad = json.loads(run("gravity-fit", str(f), "--json").stdout)
    assert bad["rms_force_N"] > 10 * good["rms_force_N"]
    one_line_error(run("gravity-fit", str(f), "--sensor-mount", "1,2,3"), "--sensor-mount")


def _write(tmp_path, text, name="s.csv"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def _cell(tmp_path, line: int, col: int, value: str) -> str:
    """The sample with line ``line`` (0-based), column ``col`` (0-based) replaced."""
    lines = Path(STATIC).read_text().splitlines()
    cells = lines[line].split(",")
    cells[col] = value
    lines[line] = ",".join(cells)
    return _write(tmp_path, "\n".join(lines) + "\n", f"bad{line}_{col}.csv")


def test_csv_errors(tmp_path, run, one_line_error):
    one_line_error(run("gravity-fit", str(tmp_path / "nope.csv")), "no such file")
    p = _write(tmp_path, "j1,j2,j3,j4,j5,j6,fx,fy,fz\n" + "0,0,0,0,0,0,1,2,3\n" * 4)
    one_line_error(run("gravity-fit", p), "missing column(s) tx, ty, tz")
    p = _write(tmp_path, "fx,fy,fz,tx,ty,tz\n" + "1,2,3,4,5,6\n" * 4)
    one_line_error(run("gravity-fit", p), "lacks the columns")
    one_line_error(run("gravity-fit", _cell(tmp_path, 5, 9, "abc")),
                   "line 6, column 10 (fy)", "'abc' is not a number")
    one_line_error(run("gravity-fit", _cell(tmp_path, 3, 3, "120")),  # j2 = 120° > 90°
                   "line 4", "j2 = 120.000 deg is outside")
    one_line_error(run("gravity-fit", _cell(tmp_path, 2, 12, "nan")), "line 3", "not finite")
    bad_unit = Path(STATIC).read_text().replace("tz_Nmm", "tz_deg")
    one_line_error(run("gravity-fit", _write(tmp_path, bad_unit, "unit.csv")),
                   "column 14", "'deg' is not a torque unit")
    no_t = [",".join(ln.split(",")[2:]) for ln in Path(STATIC).read_text().splitlines()]
    p = _write(tmp_path, "\n".join(no_t) + "\n", "no_t.csv")
    assert run("gravity-fit", p).exit_code == 0
    one_line_error(run("gravity-fit", p, "--drift"), "--drift needs a time column t")
    one_line_error(run("gravity-fit", _cell(tmp_path, 4, 0, " ")), "line 5: the pose column is empty")


def test_geometry_refusal_through_cli(tmp_path, run, one_line_error):
    rows = ["j1,j2,j3,j4,j5,j6,fx,fy,fz,tx,ty,tz"]
    for j1 in range(-60, 61, 20):  # J1 spins about the vertical: rank 6/10
        rows.append(f"{j1},10,20,30,40,50,0.1,0.2,-1.6,0.01,0.02,0.0")
    one_line_error(run("gravity-fit", _write(tmp_path, "\n".join(rows) + "\n")), "rank 6/10")
    one_line_error(run("gravity-fit", STATIC, "--holdout", "16"), "holding out 16 poses", "(lower --holdout)")


def test_drift_flag_reads_t_column(run):
    d = json.loads(run("gravity-fit", str(DATA / "static_drift.csv"), "--drift", "--json").stdout)
    assert "drift" in d and d["n_params"] == 16
    assert abs(d["drift"]["force_mN_per_min"][2] - 4.0) < 4 * d["drift"]["sigma_force_mN_per_min"][2]


def test_plan_csv_json_and_errors(tmp_path, run, one_line_error):
    out = tmp_path / "plan.csv"
    res = run("gravity-plan", "-k", "8", "--seed", "2", "-o", str(out))
    assert res.exit_code == 0, res.stderr
    assert "Predicted" in res.stdout
    q = np.loadtxt(out, delimiter=",", skiprows=1)
    assert out.read_text().startswith("j1,j2,j3,j4,j5,j6\n") and q.shape == (8, 6)
    d = json.loads(run("gravity-plan", "-k", "8", "--seed", "2", "--json").stdout)
    np.testing.assert_allclose(d["joints_deg"], q, atol=1e-4)
    assert d["predicted"]["condition"] < 3
    assert set(d["predicted"]["sigma"]) == {"mass_kg", "com_mm", "force_bias_N", "torque_bias_Nm"}
    one_line_error(run("gravity-plan", "--box", "1,2,3"), "--box")
    one_line_error(run("gravity-plan", "--box", "300,0,0,100,10,10"), "XMIN<XMAX")
    one_line_error(run("gravity-plan", "--box", "300,300,600,301,301,601"), "enlarge the box")
    one_line_error(run("gravity-plan", "-o", str(tmp_path / "no" / "x.csv")), "does not exist")


def test_plan_then_fit_round_trip(tmp_path, run):
    """A planned CSV, with wrenches recorded (here simulated), fits with the plan's quality."""
    from dentical.calibration.synth_gravity import format_static_csv, synth_static

    out = tmp_path / "plan.csv"
    assert run("gravity-plan", "-k", "12", "-o", str(out)).exit_code == 0
    q = np.radians(np.loadtxt(out, delimiter=",", skiprows=1))
    f = tmp_path / "rec.csv"
    f.write_text(format_static_csv(synth_static(q, seed=9)))
    d = json.loads(run("gravity-fit", str(f), "--json").stdout)
    assert d["condition"] < 3 and d["verdict"] in ("good", "usable")


def test_disturbed_row_is_named(tmp_path, run):
    """A sample 0.3 N off (a bump) is flagged by file and line; the fit still runs."""
    lines = Path(STATIC).read_text().splitlines()
    cells = lines[7].split(",")
    cells[10] = f"{float(cells[10]) + 0.3:.5f}"  # fz of data row 7, file line 8
    lines[7] = ",".join(cells)
    res = run("gravity-fit", _write(tmp_path, "\n".join(lines) + "\n", "bump.csv"), "--json")
    assert res.exit_code == 0
    assert "bump.csv: line 8: force residual is" in res.stderr
    assert any("line 8" in w for w in json.loads(res.stdout)["warnings"])
    assert "line 8" not in run("gravity-fit", STATIC).stderr


def test_profile_compensates_the_recording(tmp_path, run):
    """Through the profile (mm, N units), the runtime compensator leaves the fit residuals."""
    from dentical.calibration.gravity import sensor_orientations
    from dentical.control.wrench import WrenchCompensator
    from dentical.io.csvio import read_table
    from dentical.kinematics.payload import T_flange_sensor_from_section

    prof = tmp_path / "p.toml"
    for model in ("standard", "tilt"):
        d = json.loads(run("gravity-fit", STATIC, "--model", model, "--profile", str(prof),
                           "--json").stdout)
        sec = load_profile(prof).require_gravity()
        comp = WrenchCompensator(GravityParams.from_section(sec))
        t = read_table(STATIC)
        R = sensor_orientations(t, T_flange_sensor_from_section(sec))
        res = np.array([comp.sensor_wrench(r, w) for r, w in zip(R, t.wrenches())])
        assert np.sqrt(np.mean(res[:, :3] ** 2)) == pytest.approx(d["rms_force_N"], rel=1e-9)
        assert np.sqrt(np.mean(res[:, 3:] ** 2)) == pytest.approx(d["rms_torque_Nm"], rel=1e-9)
        if model == "tilt":
            np.testing.assert_allclose(sec.gravity_direction_base,
                                       d["gravity_direction_base"], rtol=1e-12)


def test_pose_column_groups_revisits_with_jitter(tmp_path, run):
    """Joint angles that jitter by 0.001 deg between passes: the pose column keeps one pose."""
    lines = (DATA / "static_drift.csv").read_text().splitlines()
    out = [lines[0]]
    for k, ln in enumerate(lines[1:]):
        cells = ln.split(",")
        if k >= 16:  # second pass
            cells[2] = f"{float(cells[2]) + 0.001:.4f}"
        out.append(",".join(cells))
    p = _write(tmp_path, "\n".join(out) + "\n", "jitter.csv")
    d = json.loads(run("gravity-fit", p, "--holdout", "2", "--json").stdout)
    assert d["n_poses"] == 14 and d["n_rows"] == 28
    assert all(isinstance(v, int) for v in d["holdout"]["poses"])
    no_pose = _write(tmp_path, "\n".join(",".join(ln.split(",")[1:]) for ln in out) + "\n",
                     "nopose.csv")
    png = tmp_path / "nopose.png"
    d = json.loads(run("gravity-fit", no_pose, "--holdout", "2", "--plot", str(png), "--json").stdout)
    assert d["n_poses"] == 30  # without it every pass counts as its own poses
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_units_mistakes_are_caught(tmp_path, run, one_line_error):
    text = Path(STATIC).read_text()
    one_line_error(run("gravity-fit", _write(tmp_path, text.replace("_Nmm", ""), "nmm.csv")),
                   "centre of mass", "torque units")
    big = [text.splitlines()[0]]
    for ln in text.splitlines()[1:]:
        c = ln.split(",")
        c[8:11] = [f"{float(v) * 1e3:.3f}" for v in c[8:11]]
        big.append(",".join(c))
    res = run("gravity-fit", _write(tmp_path, "\n".join(big) + "\n", "mn.csv"), "--json")
    assert res.exit_code == 0 and "forces in mN without a unit suffix" in res.stderr
    assert json.loads(res.stdout)["verdict"] == "poor"


def test_plan_refuses_impossible_margins_and_limits(run, one_line_error):
    one_line_error(run("gravity-plan", "--margin-deg", "200"), "no range for joint 1")
    one_line_error(run("gravity-plan", "--max-tool-up-deg", "5"), "raise the tool-up limit")


def test_dash_output_is_the_machine_readable_result_alone(tmp_path, run, one_line_error):
    res = run("gravity-fit", STATIC, "-o", "-")
    assert res.exit_code == 0 and json.loads(res.stdout)["n_rows"] == 16
    res = run("gravity-plan", "-k", "5", "-o", "-")
    assert res.exit_code == 0 and res.stdout.startswith("j1,") and len(res.stdout.splitlines()) == 6
    one_line_error(run("gravity-plan", "-k", "5", "-o", "-", "--json"), "standard output")


def test_plan_profile_without_axis_is_an_error(tmp_path, run, one_line_error):
    """--profile is read for its [axis] TRF: silently planning for the flange would misplace the box."""
    prof = tmp_path / "p.toml"
    prof.write_text("[meta]\nx = 1\n")
    one_line_error(run("gravity-plan", "--profile", str(prof)), "no [axis] section")
    prof.write_text("[axis]\nsettrf = [79.9, 0.1, 77.9, 0.0, 0.0, 0.0]\n")
    a = json.loads(run("gravity-plan", "-k", "6", "--profile", str(prof), "--json").stdout)
    b = json.loads(run("gravity-plan", "-k", "6", "--trf", "79.9,0.1,77.9,0,0,0", "--json").stdout)
    assert a["joints_deg"] == b["joints_deg"] and a["tool_frame"].startswith("TRF 79.9")
