"""Bad input crossed with every command: one line, exit 2, no internal error, nothing lost.

A corpus of malformed recordings, broken profiles and out-of-range option values is run
through each command that reads them. Every run must

* exit 2 with exactly one line on standard error, ``dentical: error: …``;
* never say ``internal error``, print a traceback or leak a numpy RuntimeWarning;
* leave every input file and the user's profile byte for byte as they were.
"""

from __future__ import annotations

import hashlib
import re
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from dentical.cli import cli

DATA = Path(__file__).resolve().parents[2] / "data"
POSES = DATA / "sample_poses" / "tcp_long_12.csv"
SHORT = DATA / "sample_poses" / "tcp_short_12.csv"
JOINTS = DATA / "sample_poses" / "tcp_long_12_joints.csv"
STATIC = DATA / "sample_gravity" / "static.csv"

GOOD_PROFILE = """\
# the user's own profile: comments and tables dentical does not know must survive
[lab]
operator = "ana"

[tcp.long]
tcp_mm = [79.9, 0.1, 77.9]

[tcp.short]
tcp_mm = [75.9, 0.4, 73.9]

[axis]
settrf = [79.9, 0.1, 77.9, 3.0, -4.0, 0.0]
"""


def _pose_csv(*rows: str, header: str = "x,y,z,alpha,beta,gamma") -> str:
    return "\n".join([header, *rows]) + "\n"


GOOD_ROW = "190,0,308,0,90,0"

#: name -> bytes of a bad recording (pose, joints or static wrench CSV)
BAD_CSV: dict[str, bytes] = {
    "empty": b"",
    "header-only": b"x,y,z,alpha,beta,gamma\n",
    "binary": b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR",
    "latin1": "x,y,z,alpha,beta,gamma\n# café\n190,0,308,0,90,0\n".encode("latin-1"),
    "no-known-columns": b"a,b,c\n1,2,3\n",
    "text-cell": _pose_csv(GOOD_ROW, "190,0,abc,0,90,0").encode(),
    "nan-cell": _pose_csv(GOOD_ROW, "190,0,nan,0,90,0").encode(),
    "inf-cell": _pose_csv(GOOD_ROW, "190,0,inf,0,90,0").encode(),
    "huge-cell": _pose_csv(GOOD_ROW, "1e308,0,308,0,90,0").encode(),
    "ragged-row": _pose_csv(GOOD_ROW, "190,0,308,0").encode(),
    "unknown-unit": _pose_csv(GOOD_ROW, header="x_km,y,z,alpha,beta,gamma").encode(),
    "wrong-unit": _pose_csv(GOOD_ROW, header="x_deg,y,z,alpha,beta,gamma").encode(),
    "duplicate-column": _pose_csv("1,2,3,4,5,6,7", header="x,y,z,alpha,beta,gamma,x").encode(),
    "decimal-comma": b"x;y;z;alpha;beta;gamma\n190,5;0;308;0;90;0\n",
    "absurd-joints": b"j1,j2,j3,j4,j5,j6\n1e200,0,0,0,0,0\n",
    "huge-torque": b"j1,j2,j3,j4,j5,j6,fx,fy,fz,tx,ty,tz\n0,0,0,0,90,0,0,0,1,1e308,0,0\n",
    "huge-time": b"t,j1,j2,j3,j4,j5,j6,fx,fy,fz,tx,ty,tz\n1e308,0,0,0,0,90,0,0,0,1,0,0,0\n",
}

#: name -> bytes of a bad calibration profile
BAD_PROFILE: dict[str, bytes] = {
    "broken-toml": b"[axis\nsettrf = [1, 2",
    "latin1-comment": "# café\n[axis]\nsettrf = [0, 0, 0, 0, 0, 0]\n".encode("latin-1"),
    "binary": b"\x00\x01\x02\x03 not toml",
    "settrf-text": b'[axis]\nsettrf = ["a", 0, 0, 0, 0, 0]\n',
    "settrf-nested": b"[axis]\nsettrf = [[0, 0], 0, 0, 0, 0, 0]\n",
    "settrf-short": b"[axis]\nsettrf = [0, 0, 0]\n",
    "settrf-nan": b"[axis]\nsettrf = [nan, 0, 0, 0, 0, 0]\n",
    "settrf-bool": b"[axis]\nsettrf = [true, 0, 0, 0, 0, 0]\n",
    "tcp-string": b'tcp = "x"\n',
    "axis-array": b"[[axis]]\nsettrf = [0, 0, 0, 0, 0, 0]\n",
    "datetime": b"[tcp.long]\ntcp_mm = 1979-05-27T07:32:00Z\n",
    "newer-schema": b"[meta]\nschema = 99\n",
    "gravity-inf-mass": (b"[gravity]\nmass_kg = inf\ncom_mm = [0, 0, 0]\nforce_bias_N = [0, 0, 0]\n"
                         b"torque_bias_Nm = [0, 0, 0]\n"),
}


@pytest.fixture
def workdir(tmp_path):
    """A working directory with copies of the sample data and a good profile."""
    for src in (POSES, SHORT, JOINTS, STATIC):
        shutil.copy(src, tmp_path / src.name)
    (tmp_path / "dentibot.toml").write_text(GOOD_PROFILE, encoding="utf-8")
    return tmp_path


def snapshot(d: Path) -> dict[str, str]:
    return {str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(d.rglob("*")) if p.is_file()}


def refused(args: list[str], d: Path, *, may_create: tuple[str, ...] = ()) -> str:
    """Run ``dentical ARGS`` in ``d``; assert a clean one-line refusal and nothing changed."""
    before = snapshot(d)
    r = CliRunner().invoke(cli, args, catch_exceptions=False)
    err = r.stderr
    assert r.exit_code == 2, f"exit {r.exit_code} for {args}: {err or r.stdout}"
    assert err.startswith("dentical: error: ") and err.count("\n") == 1, err
    for bad in ("internal error", "Traceback", "RuntimeWarning"):
        assert bad not in err, err
    assert not re.search(r"\d{17,}", err), f"a number printed without %g: {err}"
    after = snapshot(d)
    for name in may_create:
        after.pop(name, None)
    assert after == before, f"{args} changed files: {set(after.items()) ^ set(before.items())}"
    return err


def csv_commands(d: Path, bad: str) -> list[list[str]]:
    """Every command that reads a recording, each given ``bad`` where it expects one."""
    prof = str(d / "dentibot.toml")
    return [
        ["tcp", bad, "--profile", prof, "--name", "long"],
        ["tcp", bad, "--robust", "-o", str(d / "out.json")],
        ["axis", "--long", bad, "--short", str(d / SHORT.name), "--profile", prof],
        ["axis", "--tips", f"{bad}:25", "--tips", f"{d / SHORT.name}:21"],
        ["gravity-fit", bad, "--profile", prof, "--plot", str(d / "res.png")],
        ["gravity-fit", bad, "--model", "tilt", "--drift"],
        ["fk", "--joints-file", bad, "-o", str(d / "poses.csv")],
    ]


@pytest.mark.parametrize("case", sorted(BAD_CSV))
def test_bad_recordings(workdir, case):
    bad = workdir / f"{case}.csv"
    bad.write_bytes(BAD_CSV[case])
    for args in csv_commands(workdir, str(bad)):
        refused(args, workdir)


def test_a_directory_and_a_missing_file_as_recordings(workdir):
    for bad in (str(workdir), str(workdir / "missing.csv")):
        for args in csv_commands(workdir, bad):
            refused(args, workdir)


def profile_commands(d: Path, prof: str) -> list[list[str]]:
    """Every command that reads or writes a profile, given ``prof``."""
    return [
        ["profile", "show", prof],
        ["fk", "--joints", "0,0,0,0,90,0", "--profile", prof],
        ["jacobian", "--joints", "0,0,0,0,90,0", "--frame", "tool", "--profile", prof],
        ["gravity-plan", "-k", "8", "--profile", prof],
        ["tcp", str(d / POSES.name), "--profile", prof, "--name", "long"],
        ["axis", "--long", str(d / POSES.name), "--short", str(d / SHORT.name), "--profile", prof],
        ["axis", "--profile", prof],
        ["gravity-fit", str(d / STATIC.name), "--profile", prof],
    ]


@pytest.mark.parametrize("case", sorted(BAD_PROFILE))
def test_bad_profiles(workdir, case):
    prof = workdir / f"{case}.toml"
    prof.write_bytes(BAD_PROFILE[case])
    for args in profile_commands(workdir, str(prof)):
        refused(args, workdir)


E308 = "1e308"


def option_cases(d: Path) -> list[list[str]]:
    poses, static, prof = str(d / POSES.name), str(d / STATIC.name), str(d / "dentibot.toml")
    return [
        ["gravity-fit", static, "--noise-force", E308, "--profile", prof],
        ["gravity-fit", static, "--noise-force", "1e-308", "--profile", prof],
        ["gravity-fit", static, "--noise-torque", "5e-324", "--profile", prof],
        ["gravity-fit", static, "--max-condition", "nan", "--profile", prof],
        ["gravity-fit", static, "--max-condition", "inf"],
        ["gravity-fit", static, "--sensor-mount", f"{E308},0,0,0,0,0"],
        ["gravity-plan", "--margin-deg", "nan"],
        ["gravity-plan", "--seed", "-1"],
        ["gravity-plan", "--box", "nan,0,0,1,1,1"],
        ["gravity-plan", "--trf", f"{E308},0,0,0,0,0"],
        ["synth", "tcp", str(d / "synth"), "--seed", "-1"],
        ["synth", "gravity", "-o", str(d / "synth.csv"), "--seed", "-1"],
        ["tcp", poses, "--robust", "--threshold", E308, "--profile", prof],
        ["tcp", poses, "--threshold", "nan"],
        ["tcp", poses, "--name", "bad name", "--profile", prof],
        ["axis", "--tips", f"{poses}:{E308}", "--tips", f"{d / SHORT.name}:21", "--profile", prof],
        ["axis", "--long", poses, "--short", str(d / SHORT.name), "--gamma", E308],
        ["fk", "--joints", "0,0,0,0,90,0", "--trf", f"{E308},0,0,0,0,0"],
        ["fk", "--joints", "0,0,0,0,90,0", "--trf", "0,0,0,0,0,1e300"],
        ["jacobian", "--joints", "0,0,0,0,90,0", "--trf", f"0,{E308},0,0,0,0"],
        ["fk", "--joints", "nan,0,0,0,0,0"],
        ["fk", "--joints", "1e308,0,0,0,0,0"],
        ["jacobian", "--joints", "0,0,0"],
        ["kinematics", "check", "--n", "10", "--trf", f"{E308},0,0,0,0,0"],
    ]


def test_out_of_range_options(workdir):
    for args in option_cases(workdir):
        refused(args, workdir)


def test_outputs_that_are_inputs_are_refused(workdir):
    poses, static = str(workdir / POSES.name), str(workdir / STATIC.name)
    prof = str(workdir / "dentibot.toml")
    for args in (
        ["tcp", poses, "-o", poses],
        ["tcp", poses, "--plot", poses],
        ["tcp", poses, "--profile", poses],
        ["tcp", poses, "-o", prof, "--profile", prof],
        ["axis", "--long", poses, "--short", str(workdir / SHORT.name), "-o", poses],
        ["gravity-fit", static, "-o", static],
        ["gravity-fit", static, "--plot", static],
        ["gravity-fit", static, "--profile", static],
        ["fk", "--joints-file", str(workdir / JOINTS.name), "-o", str(workdir / JOINTS.name)],
        ["tcp", poses, "-o", str(workdir)],
    ):
        err = refused(args, workdir)
        assert "input" in err or "same file" in err or "directory" in err, err


def test_one_pose_label_for_every_row(workdir):
    lines = (workdir / STATIC.name).read_text().splitlines()
    head, rows = lines[0], lines[1:]
    one = [head] + [",".join(["1", *r.split(",")[1:]]) for r in rows]
    bad = workdir / "one-label.csv"
    bad.write_text("\n".join(one) + "\n")
    refused(["gravity-fit", str(bad), "--profile", str(workdir / "dentibot.toml")], workdir)


def test_a_one_joint_model_is_checked_not_crashed(workdir):
    """A one-joint arm used to end in an internal error; it is a valid (if small) model."""
    model = workdir / "one.toml"
    model.write_text('name = "one"\n[[joint]]\nalpha_deg = 0\na_mm = 0\nd_mm = 100\n')
    r = CliRunner().invoke(cli, ["kinematics", "check", "--n", "10", "--robot-model", str(model),
                                 "--json"])
    assert r.exit_code == 0, r.stderr
    assert __import__("json").loads(r.stdout)["passed"]
