"""`dentical tcp` through the CLI: sample data, JSON keys, outputs, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parents[2] / "data" / "sample_poses"
TRUTH = json.loads((DATA / "truth.json").read_text())
# the keys, plus cov_tcp (3×3, mm²) so that `axis` can propagate correlations
KEYS = {"tcp", "pivot", "rms", "max", "residuals", "sigma_tcp", "cov_tcp", "condition",
        "max_rotation_deg", "outliers", "n_poses", "settrf"}






def test_json_keys_and_values_sample_12(run):
    r = run("tcp", DATA / "tcp_long_12.csv", "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert set(doc) == KEYS
    tip = np.array(doc["tcp"])
    sig = np.array(doc["sigma_tcp"])
    assert np.all(np.abs(tip - TRUTH["tips_mm"]["long"]) < 4 * sig + 1e-3)
    assert np.all(sig < 0.05)
    assert np.allclose(doc["pivot"], TRUTH["pivot_mm"], atol=0.2)
    assert doc["n_poses"] == 12 and len(doc["residuals"]) == 12 and doc["outliers"] == []
    assert doc["rms"] == pytest.approx(np.sqrt(np.mean(np.square(doc["residuals"]))))
    assert doc["max"] == pytest.approx(max(doc["residuals"]))
    assert doc["max_rotation_deg"] > 30 and doc["condition"] < 3
    assert doc["settrf"] == "SetTrf({:.3f},{:.3f},{:.3f},0,0,0)".format(*tip)


def test_joints_csv_gives_the_same_tip(run):
    a = json.loads(run("tcp", DATA / "tcp_long_12.csv", "--json").stdout)
    b = json.loads(run("tcp", DATA / "tcp_long_12_joints.csv", "--json").stdout)
    assert np.allclose(a["tcp"], b["tcp"], atol=1e-3)  # both files are rounded to 1e-6


def test_unit_suffixes_and_stdin(run):
    text = (DATA / "tcp_long_12.csv").read_text().splitlines()
    rows = [ln for ln in text if ln and not ln.startswith("#")][1:]
    conv = ["x_m,y_m,z_m,alpha_rad,beta_rad,gamma_rad"]
    for ln in rows:
        v = np.array([float(x) for x in ln.split(",")])
        conv.append(",".join(repr(float(x)) for x in np.r_[v[:3] / 1e3, np.radians(v[3:])]))
    r = run("tcp", "-", "--json", input="\n".join(conv) + "\n")
    assert r.exit_code == 0, r.output
    ref = json.loads(run("tcp", DATA / "tcp_long_12.csv", "--json").stdout)
    assert np.allclose(json.loads(r.stdout)["tcp"], ref["tcp"], atol=1e-9)


def test_human_output_has_verdict_and_settrf(run):
    r = run("tcp", DATA / "tcp_long_12.csv")
    assert r.exit_code == 0
    assert "verdict: good: 1σ" in r.stdout
    assert "SetTrf(79.8" in r.stdout and "principal 1σ" in r.stdout


def test_four_pose_set_warns_few_poses(run):
    r = run("tcp", DATA / "tcp_4pose.csv", "--json")
    assert r.exit_code == 0
    assert "only 4 poses" in r.stderr
    json.loads(r.stdout)  # warnings never pollute the JSON


def test_outlier_set_default_flags_robust_rejects(run):
    bad = TRUTH["outlier_rows"]
    r = run("tcp", DATA / "tcp_outliers_12.csv", "--json")
    doc = json.loads(r.stdout)
    assert doc["outliers"] == bad and "--robust" in r.stderr
    r = run("tcp", DATA / "tcp_outliers_12.csv", "--json", "--robust")
    rob = json.loads(r.stdout)
    assert rob["outliers"] == bad
    assert np.linalg.norm(np.array(rob["tcp"]) - TRUTH["tips_mm"]["long"]) < 0.15
    assert np.linalg.norm(np.array(doc["tcp"]) - TRUTH["tips_mm"]["long"]) > 0.2


def test_output_profile_and_plot(tmp_path, run):
    out, prof, png = tmp_path / "r.json", tmp_path / "p.toml", tmp_path / "res.png"
    r = run("tcp", DATA / "tcp_long_12.csv", "-o", out, "--profile", prof, "--name", "long",
            "--plot", png)
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    assert set(doc) == KEYS
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from dentical.io.profile import load_profile

    entry = load_profile(prof).data["tcp"]["long"]
    assert np.allclose(entry["tcp_mm"], doc["tcp"])
    assert np.allclose(entry["sigma_tcp_mm"], doc["sigma_tcp"])
    C = np.array(entry["cov_tcp_mm2"])
    assert C.shape == (3, 3) and np.allclose(np.sqrt(np.diag(C)), doc["sigma_tcp"])
    assert entry["n_poses"] == 12 and entry["rms_mm"] == pytest.approx(doc["rms"])
    assert entry["source"].endswith("tcp_long_12.csv")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.toml", "r.json", "res.png"]
    # --json with -o: the file, nothing on stdout
    r = run("tcp", DATA / "tcp_long_12.csv", "--json", "-o", out)
    assert r.exit_code == 0 and r.stdout == ""
    # -o -: the JSON alone on stdout (no table after it)
    r = run("tcp", DATA / "tcp_long_12.csv", "-o", "-")
    assert r.exit_code == 0 and json.loads(r.stdout) == doc
    r = run("axis", "--long", "79.9,0.1,77.9", "--short", "79.9,0.1,73.9", "-o", "-")
    assert r.exit_code == 0 and json.loads(r.stdout)["settrf"] == "SetTrf(79.900,0.100,77.900,0,0,0)"


def test_output_failure_leaves_old_file(tmp_path, monkeypatch, run):
    out = tmp_path / "r.json"
    out.write_text("old")
    import dentical.io.atomic as atomic

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(atomic.os, "replace", boom)
    r = run("tcp", DATA / "tcp_long_12.csv", "-o", out)
    assert r.exit_code != 0
    assert out.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["r.json"]


@pytest.mark.parametrize(
    "content, expect",
    [
        ("x,y,z,alpha,beta,gamma\n1,2,3,4,5,6\n1,2,3,4,5,7\n", "needs at least 3"),
        ("x,y,z,alpha,beta,gamma\n1,2,3,4,5,6\n1,2,oops,4,5,6\n1,2,3,4,5,6\n",
         "line 3, column 3 (z): 'oops' is not a number"),
        ("x,y,z,alpha,beta\n1,2,3,4,5\n", "lacks the columns"),
        ("x_deg,y,z,alpha,beta,gamma\n1,2,3,4,5,6\n", "not a length unit"),
        ("j1,j2,j3,j4,j5,j6\n0,0,0,0,0,0\n200,0,0,0,90,0\n0,0,0,0,45,0\n", "j1 = 200.000 deg"),
        ("", "empty file"),
    ],
)
def test_bad_csv_one_line_errors(tmp_path, content, expect, run, one_line_error):
    f = tmp_path / "bad.csv"
    f.write_text(content)
    msg = one_line_error(run("tcp", f))
    assert expect in msg and "bad.csv" in msg


def test_degenerate_sets_refused(tmp_path, run, one_line_error):
    # every pose a spin about flange z: the tip's z is unobservable
    rows = ["x,y,z,alpha,beta,gamma"]
    from dentical.kinematics.rotations import transform_from_pose

    tip = np.array([79.9, 0.1, 77.9])
    for g in np.linspace(-60, 60, 7):
        T = transform_from_pose(np.r_[0, 0, 0, np.radians([180, 0, g])])
        p = np.array([200, 0, 100]) - T[:3, :3] @ tip
        rows.append(",".join(f"{v:.9f}" for v in [*p, 180, 0, g]))
    f = tmp_path / "spin.csv"
    f.write_text("\n".join(rows) + "\n")
    msg = one_line_error(run("tcp", f))
    assert "cannot be observed" in msg and "1.000)" in msg and "spin.csv" in msg
    # a narrow spread: refused, then accepted with --force
    rows = ["x,y,z,alpha,beta,gamma"]
    rng = np.random.default_rng(0)
    for _ in range(8):
        e = np.r_[180, 0, 0] + rng.normal(0, 3, 3)
        T = transform_from_pose(np.r_[0, 0, 0, np.radians(e)])
        p = np.array([200, 0, 100]) - T[:3, :3] @ tip
        rows.append(",".join(f"{v:.9f}" for v in [*p, *e]))
    f = tmp_path / "narrow.csv"
    f.write_text("\n".join(rows) + "\n")
    msg = one_line_error(run("tcp", f))
    assert "--force" in msg and "alpha_rad" not in msg
    r = run("tcp", f, "--force", "--json")
    assert r.exit_code == 0 and "spread" in r.stderr


def test_radians_under_degree_headers_get_a_hint(tmp_path, run, one_line_error):
    text = (DATA / "tcp_long_12.csv").read_text().splitlines()
    rows = [ln for ln in text if ln and not ln.startswith("#")]
    conv = [rows[0]]
    for ln in rows[1:]:
        v = np.array([float(x) for x in ln.split(",")])
        conv.append(",".join(repr(float(x)) for x in np.r_[v[:3], np.radians(v[3:])]))
    f = tmp_path / "rad.csv"
    f.write_text("\n".join(conv) + "\n")
    msg = one_line_error(run("tcp", f))
    assert "below 15°" in msg and "alpha_rad,beta_rad,gamma_rad" in msg
    # a genuinely narrow set in degrees gets no such hint (see test_degenerate_sets_refused)


def test_plot_of_outlier_set(tmp_path, run):
    png = tmp_path / "o.png"
    r = run("tcp", DATA / "tcp_outliers_12.csv", "--plot", png, "--json")
    assert r.exit_code == 0, r.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_options(tmp_path, run, one_line_error):
    assert "no such file" in one_line_error(run("tcp", tmp_path / "missing.csv"))
    assert "--name" in one_line_error(run("tcp", DATA / "tcp_long_12.csv", "--name", "a b"))
    assert "does not exist" in one_line_error(
        run("tcp", DATA / "tcp_long_12.csv", "-o", tmp_path / "nodir" / "x.json")
    )
    assert "--threshold" in one_line_error(
        run("tcp", DATA / "tcp_long_12.csv", "--threshold", "-1")
    )
    # a broken profile is refused before anything is written
    bad = tmp_path / "bad.toml"
    bad.write_text("[[oops\n")
    out = tmp_path / "r.json"
    msg = one_line_error(run("tcp", DATA / "tcp_long_12.csv", "--profile", bad, "-o", out))
    assert "not a valid TOML" in msg and not out.exists()


def test_human_output_names_outliers_by_row_and_line(run):
    from dentical.io.csvio import read_table

    path = DATA / "tcp_outliers_12.csv"
    rows = json.loads(run("tcp", path, "--robust", "--json").stdout)["outliers"]
    assert rows, "the sample outlier set must have outliers"
    lines = read_table(path).lines[rows]
    r = run("tcp", path, "--robust")
    assert r.exit_code == 0
    expected = (f"rows {', '.join(map(str, rows))} "
                f"(lines {', '.join(str(int(v)) for v in lines)})")
    assert expected in r.stdout
