"""The file logbook: records, totals, retirement, crash safety and refusals of bad databases."""

from __future__ import annotations

import math
import signal
import sqlite3
import subprocess
import sys
import textwrap

import pytest

from dentical.errors import InputError
from dentical.io.logbook import (
    APPLICATION_ID,
    DAMAGE_LIMIT,
    REVERSAL_LIMIT,
    SCHEMA_VERSION,
    Logbook,
    RunUsage,
    default_path,
    over_limits,
)


@pytest.fixture(autouse=True)
def _no_real_home(tmp_path, monkeypatch):
    """Nothing here may reach the user's own logbook: every default points into tmp_path."""
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv("DENTICAL_LOGBOOK", str(tmp_path / "env.sqlite"))


@pytest.fixture
def path(tmp_path):
    return tmp_path / "book" / "logbook.sqlite"


@pytest.fixture
def book(path):
    with Logbook(path) as b:
        yield b


def test_default_path_follows_the_environment(tmp_path):
    assert default_path() == tmp_path / "env.sqlite"
    assert default_path({"DENTICAL_LOGBOOK": "/a/b.sqlite", "XDG_DATA_HOME": "/x"}) == \
        default_path({"DENTICAL_LOGBOOK": "/a/b.sqlite"})
    assert str(default_path({"XDG_DATA_HOME": "/x"})) == "/x/dentical/logbook.sqlite"
    home = tmp_path / "home"
    assert default_path({}) == home / ".local/share/dentical/logbook.sqlite"
    # the XDG spec: a relative XDG_DATA_HOME is ignored
    assert default_path({"XDG_DATA_HOME": "rel"}) == home / ".local/share/dentical/logbook.sqlite"
    assert not home.exists()  # computing a path creates nothing


def _run(book, fid, usage: RunUsage, reason="completed", **kw):
    run_id, start = book.start_run(fid, mode=kw.get("mode", "drill"), seed=kw.get("seed", 0),
                                   kind=kw.get("kind", "sim"))
    return book.finish_run(run_id, usage, reason), start


def test_runs_accumulate_into_the_files_totals(book):
    usages = [RunUsage(120.5, 2, 0.0151, 0.0125, 30.0), RunUsage(80.25, 0, 0.0099, 0.25, 20.0),
              RunUsage(10.0, 5, 0.0172, 0.0, 3.0)]
    starts = []
    for u in usages:
        rec, start = _run(book, "F-1", u)
        starts.append(start)
        assert rec.status == "finished" and rec.damage_start == start
        assert math.isclose(rec.peak_torque_Ncm, u.peak_torque * 100.0)  # N·m → N·cm
    # each run starts from the damage of the runs before it
    assert starts == pytest.approx([0.0, 0.0125, 0.2625])
    f = book.require_file("F-1")
    assert f.uses == 3 and f.interrupted == 0 and not f.retired and f.status == "in use"
    assert f.revolutions == pytest.approx(sum(u.revolutions for u in usages))
    assert f.reversals == 7
    assert f.peak_torque_Ncm == pytest.approx(1.72)
    assert f.damage == pytest.approx(0.2625)
    assert [r.id for r in book.runs("F-1")] == [1, 2, 3]
    _run(book, "F-2", RunUsage(1.0))
    assert [x.id for x in book.files()] == ["F-1", "F-2"]


def test_records_survive_reopening(path):
    with Logbook(path) as b:
        _run(b, "F-1", RunUsage(5.0, 1, 0.01, 0.1, 2.0))
    with Logbook(path, create=False) as b:
        assert b.require_file("F-1").damage == pytest.approx(0.1)
        assert b.runs("F-1")[0].stop_reason == "completed"


def test_a_missing_logbook_reads_as_empty_and_is_not_created(tmp_path):
    p = tmp_path / "none" / "logbook.sqlite"
    with Logbook(p, create=False) as b:
        assert b.files() == [] and b.file("F-1") is None
        with pytest.raises(InputError, match="not in the logbook"):
            b.require_file("F-1")
    assert not p.parent.exists()


def test_an_empty_file_is_read_as_empty_and_started_on_first_write(tmp_path):
    """What a reader sees while the first run is still creating the logbook."""
    p = tmp_path / "logbook.sqlite"
    p.touch()
    with Logbook(p, create=False) as b:
        assert b.files() == []
    assert p.read_bytes() == b""
    with Logbook(p) as b, Logbook(p) as c:  # two writers: one creates, the other finds it
        b.add_file("F-1")
        assert [f.id for f in c.files()] == ["F-1"]


def test_a_retired_file_is_refused_and_keeps_its_first_retirement(book):
    _run(book, "F-1", RunUsage(5.0))
    rec = book.retire("F-1", "unwound flutes")
    assert rec.retired and rec.retire_reason == "unwound flutes" and rec.retired_at
    with pytest.raises(InputError, match=r"file 'F-1' was retired on .*: unwound flutes"):
        book.start_run("F-1", mode="drill", seed=0, kind="sim")
    again = book.retire("F-1", "another reason")
    assert again.retire_reason == "unwound flutes" and again.retired_at == rec.retired_at
    assert book.require_file("F-1").uses == 1  # the refused run left no row
    with pytest.raises(InputError, match="'F-9': not in the logbook"):
        book.retire("F-9")


@pytest.mark.parametrize("bad", ["", " F", "F\n1", "x" * 65])
def test_bad_file_ids_are_refused(book, bad):
    with pytest.raises(InputError, match="file id"):
        book.start_run(bad, mode="drill", seed=0, kind="sim")


@pytest.mark.parametrize("usage, words", [
    (dict(revolutions=-1.0), "revolutions"),
    (dict(damage=math.nan), "damage"),
    (dict(peak_torque=math.inf), "peak_torque"),
    (dict(reversals=1.5), "reversals"),
])
def test_bad_usages_are_refused(usage, words):
    with pytest.raises(InputError, match=words):
        RunUsage(**usage)


def test_limits(book):
    _run(book, "F-1", RunUsage(1.0, REVERSAL_LIMIT - 1, 0.0, DAMAGE_LIMIT - 1e-6))
    f = book.require_file("F-1")
    assert over_limits(f) == []
    _run(book, "F-1", RunUsage(1.0, 1, 0.0, 1e-6))
    lines = over_limits(book.require_file("F-1"))
    assert len(lines) == 2 and "fatigue damage 0.500" in lines[0] and "20 reversals" in lines[1]
    assert over_limits(book.require_file("F-1"), damage_limit=0.9, reversal_limit=100) == []


_CRASH = textwrap.dedent("""
    import os, signal, sys
    from dentical.io.logbook import Logbook, RunUsage
    book = Logbook(sys.argv[1])
    run_id, _ = book.start_run("F-1", mode="drill", seed=3, kind="sim")
    for k in range(1, 4):  # three seconds of a run, each recorded
        book.update_run(run_id, RunUsage(10.0 * k, k, 0.001 * k, 0.01 * k, float(k)))
    os.kill(os.getpid(), signal.SIGKILL)  # no finally, no close: a crash
""")


def test_a_killed_process_loses_nothing_it_recorded(path):
    r = subprocess.run([sys.executable, "-c", _CRASH, str(path)], capture_output=True, timeout=60)
    assert r.returncode == -signal.SIGKILL, r.stderr
    with Logbook(path) as b:
        (run,) = b.runs("F-1")
        assert run.status == "interrupted" and run.ended is None and run.stop_reason is None
        assert (run.revolutions, run.reversals, run.run_seconds) == (30.0, 3, 3.0)
        assert run.peak_torque_Ncm == pytest.approx(0.3) and run.damage == pytest.approx(0.03)
        f = b.require_file("F-1")
        assert f.uses == 1 and f.interrupted == 1 and f.damage == pytest.approx(0.03)
        # the next run carries the interrupted run's damage
        _, start = b.start_run("F-1", mode="drill", seed=4, kind="sim")
        assert start == pytest.approx(0.03)
        assert b.runs("F-1")[-1].status == "running"  # this process is alive


def test_a_crashed_run_says_so(book):
    run_id, _ = book.start_run("F-1", mode="drag", seed=None, kind="real")
    rec = book.finish_run(run_id, RunUsage(3.0), "crashed: RuntimeError", status="crashed")
    assert rec.status == "crashed" and rec.kind == "real" and rec.seed is None
    with pytest.raises(InputError, match="status"):
        book.finish_run(run_id, RunUsage(), "x", status="running")
    with pytest.raises(InputError, match="kind"):
        book.start_run("F-1", mode="drill", seed=0, kind="virtual")


def test_the_database_is_wal_with_the_schema_version(path, book):
    _run(book, "F-1", RunUsage(1.0))
    db = sqlite3.connect(path)
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    assert db.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
    db.close()


def _other_program(p):
    db = sqlite3.connect(p)
    db.execute("CREATE TABLE notes (x)")
    db.commit()
    db.close()


def _newer(p):
    Logbook(p).close()
    db = sqlite3.connect(p)
    db.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    db.close()


def _damaged(p):
    p.write_bytes(b"SQLite format 3\x00" + bytes(range(256)) * 32)  # a page header of noise


def _text(p):
    p.write_text("not a database\n")


@pytest.mark.parametrize("make, words", [
    (_text, "not an SQLite database"),
    (_damaged, "damaged or not an SQLite database"),
    (_other_program, "another program"),
    (_newer, f"schema {SCHEMA_VERSION + 1} is newer"),
])
def test_a_bad_database_is_refused_in_one_line_and_left_as_it_was(tmp_path, make, words):
    p = tmp_path / "logbook.sqlite"
    make(p)
    before = p.read_bytes()
    for create in (True, False):
        with pytest.raises(InputError, match=words) as exc:
            with Logbook(p, create=create) as b:
                b.files()
        assert "\n" not in str(exc.value) and str(p) in str(exc.value)
    assert p.read_bytes() == before
    assert sorted(x.name for x in tmp_path.iterdir()) == ["logbook.sqlite"]


def test_a_directory_is_refused(tmp_path):
    with pytest.raises(InputError, match="is a directory"):
        Logbook(tmp_path)
