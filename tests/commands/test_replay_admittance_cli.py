"""``dentical replay admittance``: the bundled sample, run logs, the outputs, and refusals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dentical.io.csvio import read_table
from dentical.runtime.replay_admittance import OUTPUT_COLUMNS

DATA = Path(__file__).resolve().parents[2] / "data" / "sample_drag"
LOG, PROFILE = DATA / "drag_log.csv", DATA / "dentibot.toml"
AXIS = "[axis]\nsettrf = [79.9, 0.1, 77.9, 3.0, -4.0, 0.0]\n"
HEADER = "t,j1,j2,j3,j4,j5,j6,fx,fy,fz,tx,ty,tz"


def drag_csv(path, t, header=HEADER, cell=None):
    """A still arm and a zero wrench at times ``t``; ``cell = (row, column, text)`` replaces one."""
    rows = [[f"{v:.6f}", "0", "10", "10", "0", "70", "0"] + ["0"] * 6 for v in t]
    if cell is not None:
        rows[cell[0]][cell[1]] = cell[2]
    ncols = len(header.split(","))
    path.write_text(header + "\n" + "".join(",".join(r[:ncols]) + "\n" for r in rows),
                    encoding="utf-8")
    return path


def test_the_bundled_sample_works_out_of_the_box(run):
    r = run("replay", "admittance", LOG, "--profile", PROFILE, "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert {"n_rows", "max_force_N", "max_speed_mm_s", "deadband_rows", "clamped_rows",
            "stop_reason"} <= set(doc)
    assert doc["n_rows"] == 3000 and doc["stop_reason"] is None and doc["notes"] == []
    assert r.stderr == ""
    table = run("replay", "admittance", LOG, "--profile", PROFILE)
    assert table.exit_code == 0 and "largest commanded speed" in table.stdout
    assert "36.70 mm/s" in table.stdout and "41 of 3000 rows" in table.stdout


def test_the_csv_has_one_row_per_log_row_and_reads_back(run, tmp_path):
    out = tmp_path / "replay.csv"
    r = run("replay", "admittance", LOG, "--profile", PROFILE, "-o", out, "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)  # a CSV output: the JSON still prints
    lines = out.read_text(encoding="utf-8").splitlines()
    assert lines[0].split(",") == [c for c, _ in OUTPUT_COLUMNS] and len(lines) == 3001
    back = read_table(out)  # t_s and fx_N..tz_Nm are known columns of the one reader
    np.testing.assert_allclose(back.columns["t"], read_table(LOG).columns["t"])
    flags = np.array(back.extra["deadband"], dtype=int)
    assert set(flags) <= {0, 1} and flags.sum() == doc["deadband_rows"]
    speed = np.linalg.norm(np.column_stack([np.array(back.extra[c], float)
                                            for c in ("vx_mm_s", "vy_mm_s", "vz_mm_s")]), axis=1)
    assert speed.max() == pytest.approx(doc["max_speed_mm_s"], abs=1e-4)
    alone = run("replay", "admittance", LOG, "--profile", PROFILE, "-o", "-")
    assert alone.exit_code == 0 and alone.stdout == out.read_text(encoding="utf-8")


def test_a_run_log_replays_with_its_text_columns_ignored(run, tmp_path):
    prof = tmp_path / "p.toml"
    prof.write_text(PROFILE.read_text(encoding="utf-8"), encoding="utf-8")
    log = tmp_path / "run.csv"
    r = run("run", "--sim", "--duration", "0.5", "--profile", prof, "--log", log, "--json")
    assert r.exit_code == 0, r.output
    r = run("replay", "admittance", log, "--profile", prof, "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["n_rows"] == 500


def test_the_tuning_options_are_runs(run):
    doc = json.loads(run("replay", "admittance", LOG, "--profile", PROFILE, "--json",
                         "--mass", "1.5", "--damping", "30", "--deadband", "0.3").stdout)
    assert (doc["mass_kg"], doc["damping_Ns_m"], doc["deadband_N"]) == (1.5, 30.0, 0.3)
    assert doc["max_speed_mm_s"] > 100.0 and doc["clamped_rows"] > 1000
    assert "--deadband" in run("run", "--help").stdout  # one definition, both commands


@pytest.mark.parametrize("args, words", [
    (["--mass", "0"], "--mass 0"),
    (["--mass", "nan"], "--mass nan"),
    (["--damping", "-1"], "--damping -1"),
    (["--deadband", "-0.1"], "--deadband -0.1"),
    (["--deadband", "50"], "at most 40 N"),
])
def test_bad_tuning_values_are_refused_as_run_refuses_them(run, one_line_error, args, words):
    mine = one_line_error(run("replay", "admittance", LOG, "--profile", PROFILE, *args), words)
    theirs = one_line_error(run("run", "--sim", "--duration", "0.1", *args), words)
    assert mine == theirs


def test_without_gravity_it_warns_and_biases_on_the_first_tenth_of_a_second(run, tmp_path):
    prof = tmp_path / "axis.toml"
    prof.write_text(AXIS, encoding="utf-8")
    r = run("replay", "admittance", LOG, "--profile", prof, "--json")
    assert r.exit_code == 0, r.output
    warning = r.stderr.strip()
    assert warning.startswith("dentical: warning: ") and "\n" not in warning
    assert "no [gravity]" in warning and "first 0.1 s" in warning
    doc = json.loads(r.stdout)
    assert doc["tare_s"] == 0.1 and doc["notes"] == [warning.removeprefix("dentical: warning: ")]


def _bad_logs(tmp_path):
    t = np.arange(100) / 100.0
    back = t.copy()
    back[40] = back[39]
    gap = np.delete(t, 50)
    return {
        "no time": (drag_csv(tmp_path / "a.csv", t, header=HEADER.replace("t,", "time_of_day,")),
                    ["missing column t"]),
        "no j6": (drag_csv(tmp_path / "b.csv", t, header=HEADER.replace(",j6", "")),
                  ["missing column(s) j6"]),
        "no tz": (drag_csv(tmp_path / "c.csv", t, header=HEADER.replace(",tz", "")),
                  ["missing column(s) tz"]),
        "not increasing": (drag_csv(tmp_path / "d.csv", back),
                           ["line 42", "does not come after", "0.39"]),
        "a dropped sample": (drag_csv(tmp_path / "e.csv", gap), ["line 52", "steps by 20 ms",
                                                                 "period is 10 ms"]),
        "a NaN cell": (drag_csv(tmp_path / "f.csv", t, cell=(7, 9, "nan")), ["line 9", "fz"]),
        "too short": (drag_csv(tmp_path / "g.csv", t[:15]), ["15 rows", "tare", "0.2 s"]),
        "too slow": (drag_csv(tmp_path / "h.csv", np.arange(20) / 5.0), ["5 Hz", "10 Hz"]),
    }


@pytest.mark.parametrize("case", ["no time", "no j6", "no tz", "not increasing",
                                  "a dropped sample", "a NaN cell", "too short", "too slow"])
def test_bad_logs_are_refused_in_one_line(run, one_line_error, tmp_path, case):
    path, words = _bad_logs(tmp_path)[case]
    out = tmp_path / "out.csv"
    one_line_error(run("replay", "admittance", path, "--profile", PROFILE, "-o", out), *words)
    assert not out.exists()


def test_a_profile_without_axis_is_refused_with_the_remedy(run, one_line_error, tmp_path):
    prof = tmp_path / "empty.toml"
    prof.write_text("[lab]\nnote = 'no calibration yet'\n", encoding="utf-8")
    one_line_error(run("replay", "admittance", LOG, "--profile", prof), "no [axis]",
                   "dentical axis --profile P")
    one_line_error(run("replay", "admittance", LOG, "--profile", tmp_path / "missing.toml"),
                   "missing.toml")


def test_the_log_is_never_its_own_output(run, one_line_error, tmp_path):
    log = drag_csv(tmp_path / "log.csv", np.arange(100) / 100.0)
    before = log.read_bytes()
    one_line_error(run("replay", "admittance", log, "--profile", PROFILE, "-o", log),
                   "is also an input")
    assert log.read_bytes() == before
