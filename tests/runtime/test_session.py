"""``dentical run --sim`` end to end: determinism, faults, the default drill, the log."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from dentical.cli import cli
from dentical.io.csvio import read_table
from dentical.runtime.session import simulate


def test_a_seeded_run_reproduces_its_log_bit_for_bit(config, tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    simulate(config("drag", 0.5, seed=7), log_path=str(a))
    simulate(config("drag", 0.5, seed=7), log_path=str(b))
    assert a.read_bytes() == b.read_bytes()
    simulate(config("drag", 0.5, seed=8), log_path=str(b))
    assert a.read_bytes() != b.read_bytes()


def test_the_log_reads_back_through_the_one_reader(config, tmp_path):
    log = tmp_path / "run.csv"
    res = simulate(config("drag", 0.3), log_path=str(log))
    t = read_table(log)
    assert len(t) == res.summary.steps == 300
    np.testing.assert_allclose(np.diff(t.columns["t"]), 1e-3, atol=1e-9)
    assert t.has("joints") and t.has("pose") and t.has("wrench")  # j1..j6, x..gamma, fx..tz
    assert "current" in t.columns or "current_mA" in t.extra
    assert set(t.extra["safety"]) == {"ok"}


@pytest.mark.parametrize("fault, reason", [
    ("force-spike", "force"),
    ("sensor-dropout", "sensor"),
    ("robot-error", "robot"),
])
def test_each_injected_fault_ends_in_a_safe_stop_with_an_intact_log(config, tmp_path, fault,
                                                                     reason):
    log = tmp_path / "run.csv"
    res = simulate(config("drag", 2.0, seed=3, inject=fault), log_path=str(log))
    s = res.summary
    assert s.stop_reason == reason, s.detail
    assert 0.4 < s.sim_seconds < 1.6  # the fault comes in the middle half of the run
    t = read_table(log)  # the log is whole: every row parses
    assert t.extra["safety"][-1] == f"stop:{reason}"
    assert np.all(np.isfinite(t.columns["j1"]))
    # the last commanded joint velocity is zero
    assert all(float(t.extra[f"qd{i}_deg_s"][-1]) == 0.0 for i in range(1, 7))


def test_drag_tracks_the_hand(config):
    res = simulate(config("drag", 5.0, seed=1))
    m = res.document()
    assert m["stop_reason"] == "completed"
    assert 1.0 < m["tracking_rms_mm"] < 15.0  # a spring-damper hand: it lags, but follows
    assert m["path_length_mm"] > 30.0 and m["max_force_N"] < 5.0


def test_the_default_drill_advances_reverses_and_keeps_the_file(config):
    """The issue's default expectations, on one seed (the bench runs more)."""
    res = simulate(config("drill", 60.0, seed=0))
    d = res.document()
    assert d["stop_reason"] == "completed", d["detail"]
    assert not d["file_fractured"]
    assert d["reversals"] >= 1
    assert d["completeness"] > 0.9 and d["time_to_length_s"] is not None
    assert d["max_force_N"] < 5.0
    # self-aligned: from the drawn 3–8° to within 1° of the canal's straight access
    assert d["alignment_error_deg"] < 1.0
    assert d["alignment_at_length_deg"] is not None


def test_without_reverse_files_break(config):
    broken = 0
    for seed in range(3):
        d = simulate(config("drill", 60.0, seed=seed, reverse=False)).document()
        broken += d["file_fractured"]
        if d["file_fractured"]:
            assert d["stop_reason"] == "fracture" and d["reversals"] == 0
    assert broken >= 2


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_the_command_prints_its_summary_and_exits_3_on_a_stop(profile_path, tmp_path):
    r = run("run", "--sim", "--mode", "drag", "--duration", "0.3", "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["stop_reason"] == "completed" and doc["steps"] == 300
    assert {"tracking_rms_mm", "max_force_N", "path_length_mm", "sim_seconds"} <= set(doc)
    log = tmp_path / "stop.csv"
    r = run("run", "--sim", "--duration", "1", "--inject", "robot-error", "--json",
            "--profile", profile_path, "--log", log)
    assert r.exit_code == 3
    doc = json.loads(r.stdout)
    assert doc["stop_reason"] == "robot" and "3005" in doc["detail"]
    assert log.exists() and read_table(log).extra["safety"][-1] == "stop:robot"


@pytest.mark.parametrize("args, words", [
    (["--duration", "-1"], "--duration -1"),
    (["--rate", "0"], "--rate 0"),
    (["--mass", "0"], "--mass 0"),
    (["--mass", "nan"], "--mass nan"),
    (["--damping", "-5"], "--damping -5"),
    (["--mode", "drill"], "drilling needs the insertion axis"),
    (["--threshold-mA", "0"], "--threshold-mA 0"),
    ([], "give --sim"),
])
def test_bad_options_are_refused_before_anything_runs(tmp_path, args, words):
    log = tmp_path / "never.csv"
    base = ["run"] if args == [] else ["run", "--sim"]
    r = run(*base, *args, "--log", log)
    assert r.exit_code == 2, r.output
    err = r.stderr.strip()
    assert err.startswith("dentical: error: ") and "\n" not in err and words in err, err
    assert not log.exists()


def test_a_drill_without_an_axis_names_the_remedy(tmp_path):
    prof = tmp_path / "p.toml"
    prof.write_text("[tcp.long]\ntcp_mm = [1, 2, 3]\n")
    r = run("run", "--sim", "--mode", "drill", "--profile", prof)
    assert r.exit_code == 2 and "no [axis]" in r.stderr and "dentical axis" in r.stderr


def test_realtime_factor_is_reported(config):
    d = simulate(config("drag", 0.2)).document()
    assert d["realtime_factor"] > 1.0 and math.isclose(d["sim_seconds"], 0.2, abs_tol=2e-3)


def test_the_command_offers_exactly_the_rigs_faults():
    """`dentical run` lists the faults without importing the rig (start-up); they must agree."""
    from dentical.backends.sim import FAULTS as RIG
    from dentical.commands.run import FAULTS as CLI

    assert CLI == RIG
