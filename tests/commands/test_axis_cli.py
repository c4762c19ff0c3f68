"""`dentical axis` through the CLI: every input form, profile round trip, bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parents[2] / "data" / "sample_poses"
TRUTH = json.loads((DATA / "truth.json").read_text())
KEYS = {"direction", "alpha", "beta", "gamma", "tcp", "settrf"}
LONG, SHORT, XLONG = (DATA / f"tcp_{k}_12.csv" for k in ("long", "short", "xlong"))






def test_pose_csvs_json_keys_and_truth(run):
    r = run("axis", "--long", LONG, "--short", SHORT, "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert set(doc) == KEYS | {"sigma_deg"}
    s = doc["sigma_deg"]
    assert 0.1 < s < 1.0
    assert doc["alpha"] == pytest.approx(TRUTH["alpha_deg"], abs=3 * s)
    assert doc["beta"] == pytest.approx(TRUTH["beta_deg"], abs=3 * s)
    assert doc["gamma"] == 0
    assert np.linalg.norm(doc["direction"]) == pytest.approx(1.0)
    tcp = json.loads(run("tcp", LONG, "--json").stdout)["tcp"]
    assert np.allclose(doc["tcp"], tcp)
    a, b = doc["alpha"], doc["beta"]
    assert doc["settrf"] == "SetTrf({:.3f},{:.3f},{:.3f},{:.3f},{:.3f},0)".format(*tcp, a, b)


def test_plain_tips_no_sigma_and_gamma_and_short_tip(run):
    d = np.array(TRUTH["axis_direction"])
    long = np.array(TRUTH["tips_mm"]["long"])
    short = long - 6 * d
    r = run("axis", "--long", ",".join(map(str, long)), "--short", ",".join(map(str, short)),
            "--json", "--gamma", "30", "--tip", "short")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert set(doc) == KEYS
    assert "no 1σ angle" in r.stderr
    assert doc["alpha"] == pytest.approx(TRUTH["alpha_deg"], abs=1e-5)
    assert doc["beta"] == pytest.approx(TRUTH["beta_deg"], abs=1e-5)
    assert doc["gamma"] == 30 and np.allclose(doc["tcp"], short)
    assert doc["settrf"].endswith(",30.000)")


def test_tcp_json_inputs(tmp_path, run):
    lj, sj = tmp_path / "l.json", tmp_path / "s.json"
    assert run("tcp", LONG, "-o", lj).exit_code == 0
    assert run("tcp", SHORT, "-o", sj).exit_code == 0
    a = json.loads(run("axis", "--long", lj, "--short", sj, "--json").stdout)
    b = json.loads(run("axis", "--long", LONG, "--short", SHORT, "--json").stdout)
    assert a["alpha"] == pytest.approx(b["alpha"], abs=1e-9)
    # the JSON carries the full covariance: the same 1σ as solving the CSVs directly
    assert a["sigma_deg"] == pytest.approx(b["sigma_deg"], rel=1e-9)
    # a JSON with per-axis σ only (older or hand-written) still works, approximately
    for f in (lj, sj):
        doc = json.loads(f.read_text())
        del doc["cov_tcp"]
        f.write_text(json.dumps(doc))
    c = json.loads(run("axis", "--long", lj, "--short", sj, "--json").stdout)
    assert c["sigma_deg"] == pytest.approx(b["sigma_deg"], rel=0.3)
    doc["cov_tcp"] = [[1, 0, 0], [0, -1, 0], [0, 0, 1]]
    sj.write_text(json.dumps(doc))
    r = run("axis", "--long", lj, "--short", sj)
    assert r.exit_code == 2 and "cov_tcp is not a covariance" in r.stderr


def test_profile_round_trip(tmp_path, run):
    prof = tmp_path / "dentibot.toml"
    assert run("tcp", LONG, "--profile", prof, "--name", "long").exit_code == 0
    assert run("tcp", SHORT, "--profile", prof, "--name", "short").exit_code == 0
    r = run("axis", "--profile", prof, "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    ref = json.loads(run("axis", "--long", LONG, "--short", SHORT, "--json").stdout)
    for k in ("alpha", "beta", "sigma_deg"):
        assert doc[k] == pytest.approx(ref[k], rel=1e-9)
    from dentical.io.profile import load_profile

    p = load_profile(prof).data
    ax = p["axis"]
    assert np.allclose(ax["settrf"], [*doc["tcp"], doc["alpha"], doc["beta"], 0.0])
    assert ax["tip"] == "long" and ax["sigma_deg"] == pytest.approx(doc["sigma_deg"])
    assert ax["alpha_deg"] == pytest.approx(doc["alpha"]) and len(ax["direction"]) == 3
    assert set(p["tcp"]) == {"long", "short"}  # other sections kept


def test_tips_line_fit(tmp_path, run, one_line_error):
    r = run("axis", "--tips", f"{LONG}:25", "--tips", f"{SHORT}:21", "--tips", f"{XLONG}:31",
            "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    pair = json.loads(run("axis", "--long", LONG, "--short", SHORT, "--json").stdout)
    assert doc["sigma_deg"] < pair["sigma_deg"]
    assert doc["alpha"] == pytest.approx(TRUTH["alpha_deg"], abs=3 * doc["sigma_deg"])
    assert doc["beta"] == pytest.approx(TRUTH["beta_deg"], abs=3 * doc["sigma_deg"])
    assert np.allclose(doc["tcp"], TRUTH["tips_mm"]["xlong"], atol=0.1)  # longest file
    r = run("axis", "--tips", f"{LONG}:25", "--tips", f"{SHORT}:21", "--tip", "25", "--json")
    assert np.allclose(json.loads(r.stdout)["tcp"], TRUTH["tips_mm"]["long"], atol=0.1)
    assert "no single file" in one_line_error(
        run("axis", "--tips", f"{LONG}:25", "--tips", f"{SHORT}:21", "--tip", "30"))
    # profile entries as tip sources
    prof = tmp_path / "p.toml"
    run("tcp", LONG, "--profile", prof, "--name", "long")
    run("tcp", SHORT, "--profile", prof, "--name", "short")
    r = run("axis", "--profile", prof, "--tips", "long:25", "--tips", "short:21", "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["alpha"] == pytest.approx(pair["alpha"], abs=1e-9)


def test_near_flange_x_warns(run):
    r = run("axis", "--long", "10,0,1", "--short", "0,0,0", "--json")
    assert r.exit_code == 0 and "near ±90°" in r.stderr
    assert json.loads(r.stdout)["beta"] == pytest.approx(math.degrees(math.atan2(10, 1)))


@pytest.mark.parametrize(
    "args, expect",
    [
        (["--long", "79.9,0.1,77.9", "--short", "79.9,0.1,77.9"], "apart"),
        (["--long", "79.9,0.1,77.9", "--short", "79.9,0.1,77.6"], "apart"),
        (["--long", "1,2", "--short", "0,0,0"], "expected 3"),
        (["--long", "nofile.csv", "--short", "0,0,0"], "no such file"),
        (["--tips", "1,2,3:25"], "at least two"),
        (["--tips", "1,2,3", "--tips", "0,0,0:20"], "TIP:LENGTH"),
        (["--tips", "1,2,3:25", "--tips", "0,0,0:25"], "all equal"),
        (["--long", "1,2,3", "--tips", "1,2,3:5", "--tips", "0,0,0:1"], "not both"),
        (["--long", "1,2,3"], "--short"),
        (["--long", "1,2,3", "--short", "0,0,0", "--tip", "25"], "use long or short"),
        (["--long", "1,2,3", "--short", "0,0,0", "--gamma", "nan"], "finite"),
    ],
)
def test_bad_input(args, expect, run, one_line_error):
    assert expect in one_line_error(run("axis", *args))


def test_bad_json_and_profile(tmp_path, run, one_line_error):
    j = tmp_path / "x.json"
    j.write_text('{"pivot": [1, 2, 3]}')
    assert "no 'tcp' key" in one_line_error(run("axis", "--long", j, "--short", "0,0,0"))
    j.write_text("{nope")
    assert "not valid JSON" in one_line_error(run("axis", "--long", j, "--short", "0,0,0"))
    prof = tmp_path / "empty.toml"
    prof.write_text("")
    assert "[tcp.long]" in one_line_error(run("axis", "--profile", prof))
    j.write_text('{"tcp": [79.9, 0.1, 77.9], "sigma_tcp": [0.02, -0.02, 0.02]}')
    assert "negative" in one_line_error(run("axis", "--long", j, "--short", "79.9,0.1,73.9"))
    # a covariance with a negative variance would cancel the other tip's: refused
    prof.write_text(
        "[tcp.long]\ntcp_mm = [79.9, 0.1, 77.9]\n"
        "cov_tcp_mm2 = [[-1, 0, 0], [0, -1, 0], [0, 0, -1]]\n"
        "[tcp.short]\ntcp_mm = [79.9, 0.1, 73.9]\n"
        "cov_tcp_mm2 = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n"
    )
    assert "not a covariance" in one_line_error(run("axis", "--profile", prof))


def test_exact_profile_tips_in_a_line_fit(tmp_path, run):
    prof = tmp_path / "p.toml"
    zero = "cov_tcp_mm2 = [[0, 0, 0], [0, 0, 0], [0, 0, 0]]\n"
    prof.write_text(
        f"[tcp.long]\ntcp_mm = [79.9, 0.1, 77.9]\n{zero}"
        f"[tcp.short]\ntcp_mm = [79.9, 0.1, 73.9]\n{zero}"
    )
    r = run("axis", "--profile", prof, "--tips", "long:25", "--tips", "short:21", "--json")
    assert r.exit_code == 0, r.output  # was an internal LinAlgError
    doc = json.loads(r.stdout)
    assert doc["sigma_deg"] == 0.0 and doc["alpha"] == pytest.approx(0.0, abs=1e-9)
