"""``dentical kinematics …`` through click's CliRunner."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dentical.kinematics import check as C

DATA = Path(__file__).resolve().parents[2] / "dentical" / "data"






def test_check_passes_json(run):
    r = run("kinematics", "check", "--n", "200", "--json")
    assert r.exit_code == 0, r.output
    res = json.loads(r.stdout)
    assert res["passed"] and res["n"] == 200 and len(res["rows"]) == 31
    assert "test TRF" in r.stderr  # the note goes to stderr, not into the JSON


def test_check_human_table(run):
    r = run("kinematics", "check", "--n", "100", "--trf", "0,0,100,0,0,0")
    assert r.exit_code == 0, r.output
    assert "PASS" in r.stdout and "np–pin" in r.stdout and "sym–FD" in r.stdout
    assert "TRF 0,0,100,0,0,0" in r.stdout


def test_check_failure_exits_1_with_one_line(monkeypatch, run):
    real = C.fk_and_jacobian

    def broken(robot, q, T=None, frame="base"):
        Tq, J = real(robot, q, T, frame)
        return Tq, J * (1 + 1e-6)

    monkeypatch.setattr(C, "fk_and_jacobian", broken)
    r = run("kinematics", "check", "--n", "50")
    assert r.exit_code == 1
    err = [ln for ln in r.stderr.splitlines() if ln.startswith("dentical: error:")]
    assert len(err) == 1 and "kinematics check failed" in err[0] and "numpy vs" in err[0]
    assert "Traceback" not in r.output
    assert "FAIL" in r.stdout
    # failing cells are marked (rendered red), not printed as literal markup
    assert "✗" in r.stdout and "[red]" not in r.stdout and "[/red]" not in r.stdout


def test_check_output_file(tmp_path, run):
    out = tmp_path / "check.json"
    r = run("kinematics", "check", "--n", "50", "--json", "-o", str(out))
    assert r.exit_code == 0 and json.loads(out.read_text())["passed"]
    assert r.stdout == ""  # --json with -o: the file only
    # without --json: the table on stdout, the JSON in the file (the one -o convention)
    out.unlink()
    r = run("kinematics", "check", "--n", "50", "-o", str(out))
    assert r.exit_code == 0 and "np–pin" in r.stdout and json.loads(out.read_text())["passed"]
    r = run("kinematics", "check", "--n", "50", "-o", "-")
    assert r.exit_code == 0 and json.loads(r.stdout)["passed"]  # '-o -': the JSON alone


@pytest.mark.parametrize(
    "args, match",
    [
        (["--trf", "1,2,3"], "--trf: expected 6"),
        (["--robot-model", "nope.toml"], "nope.toml: no such robot model file"),
        (["--n", "0"], "--n"),
        (["--seed", "-1"], "--seed"),
        (["-o", "/nonexistent/dir/x.json"], "does not exist"),
    ],
)
def test_check_bad_input(args, match, run):
    r = run("kinematics", "check", *args)
    assert r.exit_code == 2
    assert match in r.stderr and r.stderr.count("\n") == 1


def test_bad_model_file_one_line(tmp_path, run):
    p = tmp_path / "bad.toml"
    p.write_text("[[joint]]\nalpha_deg = 0\n")
    r = run("kinematics", "model", "--robot-model", str(p))
    assert r.exit_code == 2
    assert r.stderr.strip() == f"dentical: error: {p}: joint 1: missing a_mm or a_m"


def test_model_json_meca500(run):
    r = run("kinematics", "model", "--json")
    assert r.exit_code == 0
    res = json.loads(r.stdout)
    j = res["joints"]
    assert [x["offset_deg"] for x in j] == pytest.approx([0, -90, 0, 0, 0, 180])
    assert [x["d_mm"] for x in j] == pytest.approx([135, 0, 0, 120, 0, 70])
    assert [x["vmax_deg_s"] for x in j] == pytest.approx([150, 150, 180, 300, 300, 500])
    assert j[2]["min_deg"] == pytest.approx(-135)


def test_model_from_toml_and_urdf(tmp_path, run):
    r = run("kinematics", "model", "--robot-model", str(DATA / "meca500_r3.toml"))
    assert r.exit_code == 0 and "135.000" in r.stdout and "Meca500 R3" in r.stdout
    from dentical.kinematics.model_files import urdf_from_robot
    from dentical.kinematics.robot import meca500_r3

    u = tmp_path / "m.urdf"
    u.write_text(urdf_from_robot(meca500_r3()))
    r = run("kinematics", "model", "--robot-model", str(u), "--json")
    res = json.loads(r.stdout)
    assert res["convention"] == "URDF serial chain"
    np.testing.assert_allclose(res["joints"][0]["fixed_pose_mm_deg"], [0, 0, 135, 0, 0, 0], atol=1e-9)


def test_symbolic_plain_latex_json(tmp_path, run):
    r = run("kinematics", "symbolic")
    assert r.exit_code == 0
    assert "T06[3,4] = " in r.stdout and "Jg6[6,6] = 1" in r.stdout and "mm" in r.stdout
    out = tmp_path / "app8.tex"
    r = run("kinematics", "symbolic", "--latex", "-o", str(out))
    assert r.exit_code == 0 and out.read_text().count(r"\\") == 84
    r = run("kinematics", "symbolic", "--json")
    res = json.loads(r.stdout)
    assert res["Jg0"][3][0] == "0" and res["Jg0"][5][0] == "1"  # z1 = base z
    assert len(res["T06"]) == 4 and res["T06"][3] == ["0", "0", "0", "1"]


def test_symbolic_refuses_urdf(tmp_path, run):
    from dentical.kinematics.model_files import urdf_from_robot
    from dentical.kinematics.robot import meca500_r3

    u = tmp_path / "m.urdf"
    u.write_text(urdf_from_robot(meca500_r3()))
    r = run("kinematics", "symbolic", "--robot-model", str(u))
    assert r.exit_code == 2 and "needs a DH table" in r.stderr


def test_codegen_small_robot(tmp_path, monkeypatch, run):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    p = tmp_path / "r.toml"
    p.write_text("[[joint]]\nalpha_deg=0\na_mm=0\nd_mm=50\n[[joint]]\nalpha_deg=-90\na_mm=20\nd_mm=0\n")
    out = tmp_path / "gen.py"
    r = run("kinematics", "codegen", "--robot-model", str(p), "-o", str(out))
    assert r.exit_code == 0 and out.exists()
    ns: dict = {}
    exec(out.read_text(), ns)
    T, J0, J6 = ns["fk_jacobians"](np.zeros(2))
    np.testing.assert_allclose(T[:3, 3], [0.02, 0, 0.05])
    r = run("kinematics", "codegen", "--robot-model", str(p), "--json")
    res = json.loads(r.stdout)
    assert Path(res["path"]).parent == tmp_path / "cache" / "dentical"


def test_symbolic_robot_name_is_not_markup(tmp_path, monkeypatch, run):
    """A robot called "arm [red] [/x]" is printed as is, not parsed as rich markup."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    p = tmp_path / "r.toml"
    p.write_text('name = "arm [red] [/x]"\n[[joint]]\nalpha_deg=0\na_mm=0\nd_mm=50\n'
                 "[[joint]]\nalpha_deg=0\na_mm=300\nd_mm=0\n")
    r = run("kinematics", "symbolic", "--robot-model", str(p))
    assert r.exit_code == 0 and "arm [red] [/x]: T06" in r.stdout
