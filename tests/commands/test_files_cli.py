"""``dentical run --file-id`` and ``dentical files``: records, limits, retirement, crashes, refusals."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

from dentical.io.logbook import Logbook, RunUsage
from dentical.runtime.sample_drag import SAMPLE_PROFILE

#: the sample handpiece's profile: [axis] and [gravity] as the sample calibration data give them
PROFILE = SAMPLE_PROFILE

FILE_KEYS = {"id", "created", "retired", "retired_at", "retire_reason", "uses", "interrupted",
             "revolutions", "reversals", "peak_torque_Ncm", "damage", "last_used", "status",
             "over_limits"}
RUN_KEYS = {"id", "file_id", "started", "updated", "ended", "mode", "seed", "kind", "revolutions",
            "reversals", "peak_torque_Ncm", "damage", "damage_start", "run_seconds",
            "stop_reason", "status"}


@pytest.fixture(autouse=True)
def book_path(tmp_path, monkeypatch):
    """The default logbook of these tests, in tmp_path (never the user's own)."""
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    p = tmp_path / "logbook.sqlite"
    monkeypatch.setenv("DENTICAL_LOGBOOK", str(p))
    return p


@pytest.fixture
def profile(tmp_path):
    p = tmp_path / "dentibot.toml"
    p.write_text(PROFILE, encoding="utf-8")
    return p


def _drill(run, profile, *args):
    return run("run", "--sim", "--mode", "drill", "--duration", "1.5", "--profile", profile,
               "--json", *args)


def _seed(path, file_id, damages, reversals=0):
    """Earlier runs of a file, recorded through the library."""
    with Logbook(path) as book:
        for d in damages:
            run_id, _ = book.start_run(file_id, mode="drill", seed=0, kind="sim")
            book.finish_run(run_id, RunUsage(100.0, reversals, 0.012, d, 30.0), "completed")


def test_runs_are_recorded_and_listed(run, profile, book_path, tmp_path):
    docs = []
    for seed in (0, 1):
        r = _drill(run, profile, "--file-id", "F-1", "--seed", seed)
        assert r.exit_code == 0, r.output
        docs.append(json.loads(r.stdout)["file"])
    f = docs[-1]
    assert set(f) == {"id", "run_id", "logbook", "revolutions", "reversals", "peak_torque_Ncm",
                      "damage_start", "damage_added", "damage_total", "damage_from_current",
                      "status"}
    assert f["logbook"] == str(book_path) and f["status"] == "finished" and f["run_id"] == 2
    # 1.5 s drill: 0.2 s tare, then 300 rpm (less the spindle's 10 ms lag): ≈ 6.5 rev
    assert 6.0 < f["revolutions"] < 6.6
    r = run("files", "--json")
    assert r.exit_code == 0 and r.stderr == ""
    doc = json.loads(r.stdout)
    assert set(doc) == {"logbook", "limits", "files"}
    assert doc["limits"] == {"damage": 0.5, "reversals": 20}
    (rec,) = doc["files"]
    assert set(rec) == FILE_KEYS
    assert rec["uses"] == 2 and rec["status"] == "in use" and rec["over_limits"] == []
    assert rec["revolutions"] == pytest.approx(sum(d["revolutions"] for d in docs))
    r = run("files", "show", "F-1", "--json")
    runs = json.loads(r.stdout)["runs"]
    assert [set(x) for x in runs] == [RUN_KEYS] * 2
    assert [x["seed"] for x in runs] == [0, 1] and {x["kind"] for x in runs} == {"sim"}
    assert run("files", "--json", "show", "F-1").stdout == r.stdout  # the group's --json too
    r = run("files")
    assert r.exit_code == 0 and "F-1" in r.stdout and "in use" in r.stdout
    out = tmp_path / "files.json"  # -o: the JSON to a file as well, the table on stdout
    r = run("files", "-o", out)
    assert r.exit_code == 0 and "F-1" in r.stdout
    assert json.loads(out.read_text()) == json.loads(run("files", "--json").stdout)
    other = tmp_path / "other.sqlite"  # --logbook overrides the environment
    assert _drill(run, profile, "--file-id", "F-2", "--logbook", other).exit_code == 0
    assert [x["id"] for x in json.loads(run("files", "--json", "--logbook", other).stdout)
            ["files"]] == ["F-2"]


def test_the_run_starts_from_the_files_damage(run, profile, book_path):
    _seed(book_path, "F-1", [0.125, 0.25])
    r = _drill(run, profile, "--file-id", "F-1")
    f = json.loads(r.stdout)["file"]
    assert f["damage_start"] == pytest.approx(0.375)
    # read back from the simulated file at the end: it did start with the logbook's sum
    assert f["damage_total"] == pytest.approx(0.375 + f["damage_added"])
    assert json.loads(run("files", "show", "F-1", "--json").stdout)["runs"][-1][
        "damage_start"] == pytest.approx(0.375)


def test_files_past_a_limit_are_warned_about(run, book_path):
    _seed(book_path, "F-1", [0.3, 0.3])
    _seed(book_path, "F-2", [0.1], reversals=25)
    _seed(book_path, "F-3", [0.1])
    r = run("files", "--json")
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 2 and all(x.startswith("dentical: warning: ") for x in lines)
    assert "'F-1': fatigue damage 0.600" in lines[0] and "'F-2': 25 reversals" in lines[1]
    doc = json.loads(r.stdout)  # the warnings stay out of the JSON text, in over_limits
    assert [len(f["over_limits"]) for f in doc["files"]] == [1, 1, 0]
    r = run("files", "--damage-limit", "0.7", "--reversal-limit", "30")
    assert r.exit_code == 0 and r.stderr == ""
    assert run("files", "--damage-limit", "0").exit_code == 2
    # a retired file is not warned about
    assert run("files", "retire", "F-1").exit_code == 0
    assert "F-1" not in run("files").stderr


def test_the_runs_warn_too(run, profile, book_path):
    _seed(book_path, "F-1", [0.6])
    r = _drill(run, profile, "--file-id", "F-1")
    assert r.exit_code == 0 and "fatigue damage 0.600 has reached the limit 0.5" in r.stderr


def test_a_retired_file_is_refused(run, profile, book_path, one_line_error, tmp_path):
    _seed(book_path, "F-1", [0.1])
    r = run("files", "retire", "F-1", "--reason", "unwound flutes", "--json")
    assert r.exit_code == 0, r.output
    f = json.loads(r.stdout)["file"]
    assert f["retired"] and f["status"] == "retired" and f["retire_reason"] == "unwound flutes"
    log = tmp_path / "never.csv"
    one_line_error(_drill(run, profile, "--file-id", "F-1", "--log", log),
                   "file 'F-1' was retired on", "unwound flutes")
    assert not log.exists()
    assert json.loads(run("files", "--json").stdout)["files"][0]["uses"] == 1
    r = run("files", "retire", "F-1")
    assert r.exit_code == 0 and "already retired" in r.stderr


@pytest.mark.parametrize("args, words", [
    (["files", "retire", "F-9"], "file 'F-9': not in the logbook"),
    (["files", "show", "F-9"], "file 'F-9': not in the logbook"),
    (["files", "show", " F"], "file id ' F'"),
])
def test_unknown_and_bad_ids_are_refused(run, book_path, one_line_error, args, words):
    _seed(book_path, "F-1", [0.1])
    one_line_error(run(*args), words)


def test_a_bad_file_id_is_refused_before_anything_runs(run, profile, one_line_error, book_path):
    one_line_error(_drill(run, profile, "--file-id", ""), "file id ''")
    assert not book_path.exists()


def test_without_a_logbook_the_list_is_empty_and_nothing_is_created(run, book_path):
    r = run("files", "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["files"] == []
    assert "no logbook at" in r.stderr and not book_path.exists()
    one_line_error = run("files", "retire", "F-1")
    assert one_line_error.exit_code == 2 and not book_path.exists()


@pytest.mark.parametrize("content", [b"hello, not a database\n",
                                     b"SQLite format 3\x00" + bytes(range(256)) * 16])
def test_a_corrupt_logbook_is_refused_and_kept(run, profile, tmp_path, one_line_error, content):
    bad = tmp_path / "bad.sqlite"
    bad.write_bytes(content)
    for args in (["files", "--logbook", bad], ["files", "show", "F-1", "--logbook", bad],
                 ["files", "retire", "F-1", "--logbook", bad]):
        one_line_error(run(*args), f"logbook {bad}")
    log = tmp_path / "never.csv"
    one_line_error(_drill(run, profile, "--file-id", "F-1", "--logbook", bad, "--log", log),
                   f"logbook {bad}")
    assert bad.read_bytes() == content and not log.exists()


def test_no_output_of_the_run_may_overwrite_the_logbook(run, profile, book_path, one_line_error):
    _seed(book_path, "F-1", [0.1])
    before = book_path.read_bytes()
    for opt in ("--log", "-o"):
        one_line_error(_drill(run, profile, "--file-id", "F-1", opt, book_path),
                       f"{opt} {book_path}: is also an input")
    assert book_path.read_bytes() == before


def test_a_newer_schema_is_refused(run, book_path, one_line_error):
    _seed(book_path, "F-1", [0.1])
    db = sqlite3.connect(book_path)
    db.execute("PRAGMA user_version = 99")
    db.close()
    one_line_error(run("files"), "schema 99 is newer", "upgrade dentical")


def test_a_run_killed_mid_way_keeps_what_it_recorded(run, profile, book_path, tmp_path):
    """SIGKILL to a drilling `dentical run` process: its row stays, with the seconds it logged."""
    env = {**os.environ, "DENTICAL_LOGBOOK": str(book_path)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "dentical", "run", "--sim", "--mode", "drill", "--duration", "60",
         "--profile", str(profile), "--file-id", "F-1", "--json"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    recorded = 0.0
    try:
        deadline = time.monotonic() + 60.0
        while recorded < 3.0 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
            if book_path.exists():
                with Logbook(book_path, create=False) as b:
                    runs = b.runs("F-1")
                recorded = runs[0].run_seconds if runs else 0.0
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read()
    assert recorded >= 3.0
    r = run("files", "show", "F-1", "--json")
    doc = json.loads(r.stdout)
    (rec,) = doc["runs"]
    assert rec["status"] == "interrupted" and rec["ended"] is None
    # at least what was seen before the kill, once a simulated second; 300 rpm after the tare
    assert rec["run_seconds"] >= recorded
    assert rec["revolutions"] == pytest.approx((rec["run_seconds"] - 0.2) * 5.0, abs=0.5)
    assert doc["file"]["interrupted"] == 1
    assert "1 interrupted" in run("files").stdout
    # the file goes on being used, carrying what it recorded
    r = _drill(run, profile, "--file-id", "F-1")
    assert r.exit_code == 0
    assert json.loads(r.stdout)["file"]["damage_start"] == pytest.approx(rec["damage"])


def test_the_cli_defaults_are_the_librarys():
    from dentical.commands import files
    from dentical.io import logbook

    assert (files.DAMAGE_LIMIT, files.REVERSAL_LIMIT) == (logbook.DAMAGE_LIMIT,
                                                         logbook.REVERSAL_LIMIT)
