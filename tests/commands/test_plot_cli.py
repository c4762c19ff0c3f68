"""``dentical plot LOG.csv``: a log that ``dentical run --sim`` wrote, drawn and summarised."""

from __future__ import annotations

import csv
import itertools
import json

import pytest

AXIS = "[axis]\nsettrf = [79.9, 0.1, 77.9, 3.0, -4.0, 0.0]\n"


def rows_of(path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


@pytest.fixture(scope="module")
def cli_logs(tmp_path_factory):
    """Logs of ``dentical run --sim``: a 2 s drill decimated by 2, a drag with a force stop."""
    from click.testing import CliRunner

    from dentical.cli import cli

    d = tmp_path_factory.mktemp("cli_logs")
    (d / "p.toml").write_text(AXIS, encoding="utf-8")
    runs = {"drill": ["--mode", "drill", "--duration", "2", "--profile", str(d / "p.toml"),
                      "--log-every", "2"],
            "force": ["--mode", "drag", "--duration", "2", "--seed", "3", "--inject",
                      "force-spike"]}
    out = {}
    for name, args in runs.items():
        out[name] = d / f"{name}.csv"
        r = CliRunner().invoke(cli, ["run", "--sim", *args, "--log", str(out[name]), "--json"])
        assert r.exit_code in (0, 3), r.output
    return out


def test_plot_draws_beside_the_log_and_summarises_it(run, cli_logs):
    log = cli_logs["drill"]
    png = log.with_suffix(".png")
    r = run("plot", log, "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    header, rows = rows_of(log)
    states = [row[header.index("rotation")] for row in rows]
    assert doc["plot"] == str(png) and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 30_000
    assert doc["rows"] == len(rows) == 1000 and doc["mode"] == "drill"
    assert doc["period_s"] == pytest.approx(2e-3)  # --log-every 2 at 1 kHz
    assert doc["reversals"] == sum(1 for s, _ in itertools.groupby(states) if s == "REVERSE")
    assert doc["stop_reason"] is None and doc["threshold_mA"] == 400.0
    assert doc["max_depth_mm"] == pytest.approx(max(float(row[header.index("depth_mm")])
                                                    for row in rows))


def test_plot_of_a_stopped_run_names_the_stop(run, cli_logs, tmp_path):
    png = tmp_path / "force.png"
    r = run("plot", cli_logs["force"], "-o", png, "--force-limit", "8")
    assert r.exit_code == 0, r.output
    assert "force at" in r.stdout and f"wrote {png}" in r.stdout and "8 N" in r.stdout
    r = run("plot", cli_logs["force"], "-o", png, "--json")
    doc = json.loads(r.stdout)
    header, rows = rows_of(cli_logs["force"])
    first = next(row for row in rows if row[header.index("safety")] != "ok")
    assert doc["stop_reason"] == "force" and doc["mode"] == "drag"
    assert doc["stop_time_s"] == pytest.approx(float(first[0]))
    assert doc["max_force_N"] > doc["force_hard_N"] == 5.0


def test_a_window_draws_only_its_rows(run, cli_logs, tmp_path):
    r = run("plot", cli_logs["drill"], "-o", tmp_path / "w.png", "--from", "0.5", "--to", "1",
            "--json")
    doc = json.loads(r.stdout)
    _, rows = rows_of(cli_logs["drill"])
    assert doc["rows"] == sum(0.5 <= float(row[0]) <= 1.0 for row in rows)
    assert doc["t_start_s"] >= 0.5 and doc["t_end_s"] <= 1.0


def test_bad_logs_and_options_exit_2_in_one_line(run, one_line_error, cli_logs, tmp_path):
    header, rows = rows_of(cli_logs["drill"])
    no_phase = tmp_path / "no_phase.csv"
    i = header.index("phase")
    with open(no_phase, "w", newline="") as fh:
        csv.writer(fh).writerows([h for k, h in enumerate(r) if k != i] for r in [header, *rows])
    empty = tmp_path / "empty.csv"
    empty.write_text(",".join(header) + "\n")
    bad = tmp_path / "bad.csv"
    rows[4][header.index("current_mA")] = "lots"
    with open(bad, "w", newline="") as fh:
        csv.writer(fh).writerows([header, *rows])
    png = tmp_path / "x.png"
    one_line_error(run("plot", no_phase, "-o", png), "missing column(s) phase")
    one_line_error(run("plot", empty, "-o", png), "0 data row(s)")
    one_line_error(run("plot", bad, "-o", png), "line 6, column", "current_mA", "'lots'")
    one_line_error(run("plot", tmp_path / "nope.csv", "-o", png), "no such file")
    one_line_error(run("plot", cli_logs["drill"], "-o", cli_logs["drill"]), "is also an input")
    one_line_error(run("plot", cli_logs["drill"], "-o", png, "--from", "2", "--to", "1"),
                   "is not before")
    one_line_error(run("plot", cli_logs["drill"], "-o", png, "--threshold-mA", "0"),
                   "--threshold-mA")
    one_line_error(run("plot", "-", input="t_s\n0\n"), "needs -o PNG")
    assert not png.exists()  # nothing half-written


def test_the_reversal_count_is_the_entries_into_reverse(run, cli_logs, tmp_path):
    header, rows = rows_of(cli_logs["drill"])
    i = header.index("rotation")
    for start in (300, 330, 700):  # three runs of REVERSE, the first two 5 rows apart
        for row in rows[start:start + (25 if start != 330 else 10)]:
            row[i] = "REVERSE"
    edited = tmp_path / "reversals.csv"
    with open(edited, "w", newline="") as fh:
        csv.writer(fh).writerows([header, *rows])
    doc = json.loads(run("plot", edited, "-o", tmp_path / "r.png", "--json").stdout)
    states = [row[i] for row in rows]
    assert doc["reversals"] == 3 == sum(1 for s, _ in itertools.groupby(states) if s == "REVERSE")
    assert doc["reversal_times_s"] == pytest.approx([float(rows[k][0]) for k in (300, 330, 700)])
