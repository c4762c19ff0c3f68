"""``dentical fk`` and ``dentical jacobian`` through click's runner and the installed script."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest


def test_fk_zero_pose_json(run):
    r = run("fk", "--joints", "0,0,0,0,0,0", "--json")
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    np.testing.assert_allclose(data["pose"], [190, 0, 308, 0, 90, 0], atol=1e-9)
    assert np.array(data["matrix"]).shape == (4, 4)
    assert data["matrix"][0][3] == pytest.approx(190.0)
    assert data["frame"] == "flange"


def test_fk_with_trf_moves_the_point(run):
    r = run("fk", "--joints", "0,0,0,0,90,0", "--trf", "0,0,100,0,0,0", "--json")
    data = json.loads(r.stdout)
    # flange z points down at this pose, so a 100 mm tool reaches 100 mm lower
    np.testing.assert_allclose(data["pose"][:3], [120, 0, 238 - 100], atol=1e-9)
    assert data["frame"] == "tool"


def test_fk_human_table(run):
    r = run("fk", "--joints", "0,0,0,0,0,0")
    assert r.exit_code == 0
    assert "x [mm]" in r.stdout and "190.000000" in r.stdout and "308.000000" in r.stdout


@pytest.mark.parametrize(
    "args, message",
    [
        (("fk", "--joints", "1,2,3"), "--joints: expected 6 comma-separated numbers, got 3"),
        (("fk", "--joints", "1,2,3,x,5,6"), "--joints: value 4 ('x') is not a number"),
        (("fk", "--joints", "1,2,3,inf,5,6"), "is not finite"),
        (("fk",), "give exactly one of --joints"),
        (("fk", "--joints", "0,0,0,0,0,0", "--trf", "1,2"), "--trf: expected 6"),
        (("jacobian", "--joints", "0,0,0,0,0,0", "--frame", "analytic"), "beta = +90.0 deg"),
        (("jacobian", "--joints", "0,0,0,0,0,0", "--frame", "nope"), "Invalid value for '--frame'"),
        (("fk", "--joints-file", "/nonexistent.csv"), "/nonexistent.csv: no such file"),
    ],
)
def test_bad_input_is_one_line_exit_2(run, args, message):
    r = run(*args)
    assert r.exit_code == 2
    assert message in r.stderr
    assert r.stderr.count("\n") == 1
    assert "Traceback" not in r.output


def test_out_of_limits_warns_and_computes(run):
    r = run("fk", "--joints", "200,0,0,0,0,0", "--json")
    assert r.exit_code == 0
    assert "j1 = 200.000 deg is outside" in r.stderr
    assert json.loads(r.stdout)["warnings"]


def test_batch_fk_csv(run, tmp_path, meca500, rng):
    from dentical.kinematics.forward import T_base_flange
    from dentical.kinematics.rotations import pose_from_transform

    q = np.degrees(meca500.random_configurations(5, rng))
    src = tmp_path / "joints.csv"
    src.write_text("j1,j2,j3,j4,j5,j6\n" + "\n".join(",".join(f"{v:.9f}" for v in row) for row in q))
    out = tmp_path / "poses.csv"
    r = run("fk", "--joints-file", str(src), "-o", str(out))
    assert r.exit_code == 0, r.output
    lines = out.read_text().splitlines()
    assert lines[0] == "x,y,z,alpha,beta,gamma" and len(lines) == 6
    got = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    ref = pose_from_transform(T_base_flange(meca500, np.radians(q))) * np.r_[[1e3] * 3, [180 / np.pi] * 3]
    np.testing.assert_allclose(got, ref, atol=1e-6)
    # with -o the CSV goes to the file only; standard output says where it went
    assert r.stdout.startswith("wrote 5 flange poses") and "x,y,z" not in r.stdout
    r = run("fk", "--joints-file", str(src), "-o", "-")
    assert r.stdout.splitlines()[0] == "x,y,z,alpha,beta,gamma"


def test_batch_fk_reports_bad_row(run, tmp_path):
    src = tmp_path / "joints.csv"
    src.write_text("j1,j2,j3,j4,j5,j6\n0,0,0,0,0,0\n0,0,zero,0,0,0\n")
    r = run("fk", "--joints-file", str(src))
    assert r.exit_code == 2
    assert "line 3, column 3 (j3): 'zero' is not a number" in r.stderr


def test_batch_fk_from_stdin(run):
    r = run("fk", "--joints-file", "-", input="j1,j2,j3,j4,j5,j6\n0,0,0,0,0,0\n")
    assert r.exit_code == 0
    assert r.stdout.splitlines()[1].startswith("190.000000,0.000000,308.000000")


def test_jacobian_json_units_and_values(run, meca500):
    from dentical.kinematics.jacobian import jacobian

    q = "10,-20,30,0,45,0"
    r = run("jacobian", "--joints", q, "--frame", "flange", "--json")
    assert r.exit_code == 0
    data = json.loads(r.stdout)
    assert data["units"] == {"linear_rows": "mm/rad", "angular_rows": "rad/rad"}
    J = np.array(data["jacobian"])
    ref = jacobian(meca500, np.radians([10, -20, 30, 0, 45, 0]), "flange")
    np.testing.assert_allclose(J[:3], ref[:3] * 1e3, atol=1e-9)
    np.testing.assert_allclose(J[3:], ref[3:], atol=1e-12)
    assert data["sigma_min"] > 0.1 and data["singularity"]["near"] == []


def test_jacobian_warns_at_wrist_singularity(run):
    r = run("jacobian", "--joints", "0,0,0,0,0,0")
    assert r.exit_code == 0
    assert "near a singularity (wrist" in r.stderr
    assert "σ_min" in r.stdout


def test_output_file_is_written_atomically(run, tmp_path):
    out = tmp_path / "fk.json"
    r = run("fk", "--joints", "0,0,0,0,0,0", "--json", "-o", str(out))
    assert r.exit_code == 0 and r.stdout == ""
    assert json.loads(out.read_text())["pose"][0] == pytest.approx(190)
    r = run("fk", "--joints", "0,0,0,0,0,0", "-o", str(tmp_path / "missing" / "x.json"))
    assert r.exit_code == 2 and "does not exist" in r.stderr


def test_help_does_not_import_heavy_modules():
    code = (
        "import sys; from dentical.cli import cli\n"
        "try:\n    cli.main(['--help'])\nexcept SystemExit:\n    pass\n"
        "heavy = [m for m in ('numpy', 'scipy', 'sympy', 'matplotlib', 'pinocchio') if m in sys.modules]\n"
        "print('HEAVY=' + ','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "HEAVY="


def test_installed_entry_point():
    exe = shutil.which("dentical", path=str(__import__("pathlib").Path(sys.executable).parent))
    assert exe, "the dentical console script is not installed next to this python"
    out = subprocess.run([exe, "fk", "--joints", "0,0,0,0,0,0", "--json"], capture_output=True,
                         text=True, check=True)
    assert json.loads(out.stdout)["pose"][2] == pytest.approx(308.0)
    bad = subprocess.run([exe, "fk", "--joints", "1,2"], capture_output=True, text=True)
    assert bad.returncode == 2
    assert bad.stderr.startswith("dentical: error: --joints") and "Traceback" not in bad.stderr


def test_tool_frame_from_profile(run, tmp_path):
    prof = tmp_path / "dentibot.toml"
    prof.write_text("[axis]\nsettrf = [0.0, 0.0, 100.0, 0.0, 0.0, 0.0]\n")
    r = run("fk", "--joints", "0,0,0,0,90,0", "--profile", str(prof), "--json")
    assert r.exit_code == 0, r.output
    np.testing.assert_allclose(json.loads(r.stdout)["pose"][:3], [120, 0, 138], atol=1e-9)
    r = run("fk", "--joints", "0,0,0,0,90,0", "--profile", str(tmp_path / "none.toml"))
    assert r.exit_code == 2 and "no such profile" in r.stderr
    empty = tmp_path / "empty.toml"
    empty.write_text("[tcp.default]\ntcp_mm = [1.0, 2.0, 3.0]\n")
    r = run("jacobian", "--joints", "0,0,0,0,90,0", "--profile", str(empty))
    assert r.exit_code == 2 and r"no [axis] section" in r.stderr


def test_file_system_errors_are_one_line(run, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    r = run("synth", "tcp", str(blocker / "sub"))  # mkdir under a file: an OSError deep inside
    assert r.exit_code == 2, r.output
    assert r.stderr.startswith(f"dentical: error: {blocker}") and r.stderr.count("\n") == 1
    r = run("fk", "--joints-file", "-", "-o", "/proc/nope/poses.csv",
            input="j1,j2,j3,j4,j5,j6\n0,0,0,0,0,0\n")
    assert r.exit_code == 2 and "does not exist" in r.stderr
    assert "Traceback" not in r.output


def test_fk_json_has_no_round_off_noise(run):
    """The test vector of docs/kinematics.md#test-vectors comes out exactly, as the README shows it."""
    data = json.loads(run("fk", "--joints", "0,0,0,0,0,0", "--json").stdout)
    assert data["pose"] == [190.0, 0.0, 308.0, 0.0, 90.0, 0.0]
    assert data["matrix"][:3] == [[0.0, 0.0, 1.0, 190.0], [0.0, 1.0, 0.0, 0.0],
                                  [-1.0, 0.0, 0.0, 308.0]]


def test_human_output_with_o_writes_the_json(run, tmp_path):
    for cmd in (("fk", "--joints", "10,-20,30,0,45,0"),
                ("jacobian", "--joints", "10,-20,30,0,45,0")):
        out = tmp_path / f"{cmd[0]}.json"
        r = run(*cmd, "-o", str(out))
        assert r.exit_code == 0 and "[mm" in r.stdout  # the table still goes to the terminal
        assert json.loads(out.read_text()) == json.loads(run(*cmd, "--json").stdout)


@pytest.mark.parametrize("args", [("fk", "--joints", "1e300,0,0,0,0,0"),
                                  ("jacobian", "--joints", "0,0,0,0,0,2e5")])
def test_absurd_joint_angles_are_refused(run, args):
    r = run(*args)
    assert r.exit_code == 2 and "is not a plausible joint angle" in r.stderr
    assert r.stderr.count("\n") == 1


def test_batch_absurd_row_is_named(run, tmp_path):
    src = tmp_path / "j.csv"
    src.write_text("j1,j2,j3,j4,j5,j6\n0,0,0,0,0,0\n0,0,0,0,1e9,0\n")
    r = run("fk", "--joints-file", str(src))
    assert r.exit_code == 2 and f"{src}: line 3: j5 = 1e+09 deg" in r.stderr


def test_analytic_near_gimbal_lock_warns(run):
    r = run("jacobian", "--joints", "0,0,0,0,2,0", "--frame", "analytic", "--json")
    assert r.exit_code == 0
    assert "beta = +88.000 deg is near ±90 deg" in r.stderr


PLANAR_2R = """name = "planar 2R"
[[joint]]
alpha_deg = 0
a_mm = 0
d_mm = 0
[[joint]]
alpha_deg = 0
a_mm = 300
d_mm = 0
"""


def test_other_arm_batch_fk_and_jacobian(run, tmp_path):
    """A 2R arm from a DH file: batch FK reads j1,j2; singularities are not named."""
    model = tmp_path / "2r.toml"
    model.write_text(PLANAR_2R)
    src = tmp_path / "j.csv"
    src.write_text("j1,j2_rad\n90,0\n0,1.5707963267948966\n")
    r = run("fk", "--joints-file", str(src), "--robot-model", str(model))
    assert r.exit_code == 0, r.output
    got = np.array([[float(v) for v in ln.split(",")] for ln in r.stdout.splitlines()[1:]])
    # the flange is at the second joint, 300 mm along the first link
    np.testing.assert_allclose(got, [[0, 300, 0, 0, 0, 90], [300, 0, 0, 0, 0, 90]], atol=1e-6)
    src.write_text("j1\n90\n")
    r = run("fk", "--joints-file", str(src), "--robot-model", str(model))
    assert r.exit_code == 2 and "missing column(s) j2" in r.stderr
    r = run("jacobian", "--joints", "10,20", "--robot-model", str(model))
    assert r.exit_code == 0 and "spherical wrist" in r.stdout
    data = json.loads(run("jacobian", "--joints", "10,20", "--robot-model", str(model),
                          "--json").stdout)
    assert data["singularity"]["wrist_deg"] is None and np.array(data["jacobian"]).shape == (6, 2)
