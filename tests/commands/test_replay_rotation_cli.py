"""``dentical replay rotation``: JSON keys, the states CSV, the plot, options, and refusals."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[2] / "data" / "sample_traces"
TRACE = DATA / "rotation_trace.csv"
TRACE_100 = DATA / "rotation_trace_100hz.csv"
TRUTH = json.loads((DATA / "truth.json").read_text())
#: the keys the issue names, and the few more the command gives
KEYS = {"n_samples", "rate_hz", "threshold_mA", "reversals", "n_reversals", "spikes_ignored",
        "retracts"}


def _json(run, *args):
    r = run("replay", "rotation", *args, "--json")
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def test_json_keys_and_values(run):
    doc = _json(run, TRACE)
    assert KEYS <= set(doc)
    assert set(doc) - KEYS == {"source", "duration_s", "motor_start_s", "debounce_ms", "jams",
                               "final_state"}
    assert (doc["n_samples"], doc["rate_hz"], doc["threshold_mA"]) == (15000, 1000.0, 400.0)
    assert doc["n_reversals"] == len(doc["reversals"]) == TRUTH["reversals"]
    assert doc["spikes_ignored"] == TRUTH["spikes_ignored"] and doc["retracts"] == 1
    assert all(set(e) == {"t_s", "peak_mA", "duration_ms"} for e in doc["reversals"])
    for e, jam in zip(doc["reversals"], TRUTH["jams"]):
        assert 0 <= e["t_s"] - jam["t0_s"] <= 0.01
        assert e["duration_ms"] == pytest.approx(jam["duration_ms"], abs=2.0)


def test_100Hz_and_1kHz_give_the_same_reversals(run):
    a, b = _json(run, TRACE), _json(run, TRACE_100)
    assert a["n_reversals"] == b["n_reversals"] == 7 and b["rate_hz"] == 100.0
    for ea, eb in zip(a["reversals"], b["reversals"]):
        assert abs(ea["t_s"] - eb["t_s"]) <= 0.020
    assert (a["spikes_ignored"], a["retracts"]) == (b["spikes_ignored"], b["retracts"])


def test_table_and_outputs(run, tmp_path):
    states, png = tmp_path / "states.csv", tmp_path / "replay.png"
    r = run("replay", "rotation", TRACE_100, "-o", states, "--plot", png)
    assert r.exit_code == 0, r.output
    assert "reversals" in r.stdout and "spikes ignored" in r.stdout and "RETRACT" in r.stdout
    assert f"wrote states: {states}" in r.stdout
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = states.read_text().splitlines()
    assert lines[0] == "t_s,current_mA,median_mA,rotation,reversal,spike"
    assert len(lines) == 1 + 1500
    assert sum(ln.endswith(",1,0") for ln in lines) == 7  # the reversals
    assert sum(ln.endswith(",0,1") for ln in lines) == 8  # the ignored spikes
    # -o - : the CSV alone on standard output
    r = run("replay", "rotation", TRACE_100, "-o", "-")
    assert r.exit_code == 0 and r.stdout.splitlines() == lines


def test_a_trace_without_time_and_rate_options(run, tmp_path):
    p = tmp_path / "untimed.csv"
    rows = TRACE_100.read_text().splitlines()[1:]
    p.write_text("current_mA,fz_N\n" + "".join(f"{r.split(',')[1]},{r.split(',')[2]}\n"
                                              for r in rows))
    doc = _json(run, p, "--rate", "100")
    assert doc["n_reversals"] == 7 and doc["rate_hz"] == 100.0
    assert [e["t_s"] for e in doc["reversals"]] == [e["t_s"] for e in _json(run, TRACE_100)["reversals"]]


@pytest.mark.parametrize("args, check", [
    (["--threshold-mA", "5000"], lambda d: d["n_reversals"] == 0 and d["threshold_mA"] == 5000),
    (["--no-reverse"], lambda d: d["n_reversals"] == 0 and d["jams"] >= 7),
    (["--max-reversals", "4"], lambda d: d["retracts"] == 0),
    (["--window", "0.5"], lambda d: d["retracts"] == 0),
    (["--debounce-ms", "45"], lambda d: d["n_reversals"] == 0),
    (["--reverse-deg", "180", "--reverse-ms", "20"], lambda d: d["n_reversals"] == 7),
])
def test_the_guard_options(run, args, check):
    assert check(_json(run, TRACE, *args))


def test_the_options_are_run_s(run):
    """The same names and defaults as `dentical run` (one shared definition)."""
    from dentical.commands.replay_rotation import rotation
    from dentical.commands.run import run as run_cmd

    def opts(cmd):
        return {o.name: (o.opts, o.default) for o in cmd.params}

    mine, theirs = opts(rotation), opts(run_cmd)
    for name in ("threshold_mA", "debounce_ms", "reverse_deg"):
        assert mine[name] == theirs[name]


@pytest.mark.parametrize("args, fragments", [
    (["--threshold-mA", "0"], ["--threshold-mA 0"]),
    (["--debounce-ms", "-1"], ["--debounce-ms -1"]),
    (["--reverse-deg", "nan"], ["--reverse-deg"]),
    (["--window", "0"], ["--window 0"]),
    (["--max-reversals", "0"], ["--max-reversals"]),
    (["--rate", "100"], ["has a time column", "drop --rate"]),
])
def test_bad_options_exit_2_in_one_line(run, one_line_error, args, fragments):
    one_line_error(run("replay", "rotation", TRACE_100, *args), *fragments)


@pytest.mark.parametrize("text, fragments", [
    ("t_s,fz_N\n0,1\n0.01,1\n", ["no current column"]),
    ("t_s,current_mA\n0,40\n0.02,40\n0.01,40\n", ["line 4", "time must increase"]),
    ("current_mA\n40\n40\n", ["no time column", "--rate"]),
    ("t_s,current_mA\n0,40\n0.01,NaN\n", ["line 3", "not finite"]),
    ("", ["empty file"]),
])
def test_bad_traces_exit_2_in_one_line(run, one_line_error, tmp_path, text, fragments):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    out = tmp_path / "states.csv"
    one_line_error(run("replay", "rotation", p, "-o", out), *fragments)
    assert not out.exists()


def test_outputs_may_not_overwrite_the_trace(run, one_line_error, tmp_path):
    p = tmp_path / "t.csv"
    p.write_bytes(TRACE_100.read_bytes())
    one_line_error(run("replay", "rotation", p, "-o", p), "is also an input")
    one_line_error(run("replay", "rotation", p, "--plot", tmp_path), "is a directory")
    assert p.read_bytes() == TRACE_100.read_bytes()
