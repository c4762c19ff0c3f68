"""``read_table(numbers=..., text=...)``: columns the reader does not interpret, on request."""

from __future__ import annotations

import numpy as np
import pytest

from dentical.errors import InputError
from dentical.io import csvio
from dentical.io.csvio import read_table

LOG = """\
t_s,fx_N,depth_mm,rpm,rotation,note
0.000,0.5,0.0000,0.0,IDLE,a
0.001,0.6,0.0125,300.0,CUT, spaced
# a comment between rows
0.002,0.7,nan,-300.0,REVERSE,
"""


@pytest.fixture(params=["fast", "reference"])
def log_file(request, tmp_path):
    """The same log twice: as written (numpy's path), and with a quoted cell in a comment-free
    row, which only the line-by-line reader takes."""
    text = LOG if request.param == "fast" else LOG.replace(",a\n", ',"a"\n')
    p = tmp_path / "log.csv"
    p.write_text(text, encoding="utf-8")
    return p


def test_named_numbers_and_text_come_back_as_written(log_file):
    t = read_table(log_file, numbers=("depth_mm", "rpm"), text=("rotation", "note"))
    np.testing.assert_array_equal(t.numbers["rpm"], [0.0, 300.0, -300.0])
    np.testing.assert_array_equal(t.numbers["depth_mm"][:2], [0.0, 0.0125])  # mm, as written
    assert np.isnan(t.numbers["depth_mm"][2])  # nan is a number here; the caller judges it
    assert t.extra["rotation"] == ["IDLE", "CUT", "REVERSE"]
    assert t.extra["note"] == ["a", "spaced", ""]  # stripped, as every text cell
    assert t.extra["depth_mm"] == ["0.0000", "0.0125", "nan"]  # still there as text
    np.testing.assert_allclose(t.columns["t"], [0.0, 0.001, 0.002])  # the rest as before
    assert list(t.lines) == [2, 3, 5]


def test_without_the_options_nothing_changes(log_file):
    t = read_table(log_file)
    assert t.numbers == {} and "rpm" in t.extra and "depth_mm" not in t.columns


@pytest.mark.parametrize("kw, message", [
    ({"numbers": ("depth_mm", "speed")}, r"missing column\(s\) speed$"),
    ({"text": ("phase",)}, r"missing column\(s\) phase$"),
    ({"numbers": ("rotation",)}, r"line 2, column 5 \(rotation\): 'IDLE' is not a number"),
])
def test_a_named_column_missing_or_not_numbers_is_refused(log_file, kw, message):
    with pytest.raises(InputError, match=message):
        read_table(log_file, **kw)


def test_a_named_column_twice_in_the_header_is_refused(tmp_path):
    p = tmp_path / "twice.csv"
    p.write_text("t,rpm,rpm\n0,1,2\n", encoding="utf-8")
    with pytest.raises(InputError, match="column 'rpm' appears twice"):
        read_table(p, numbers=("rpm",))
    assert read_table(p).extra["rpm"] == ["1", "2"]  # unnamed, as before


# --------------------------------------------------------------------------------------------
# a run log's state columns: one pass of numpy's parser, the same table as the reference reader

STATES = ("IDLE", "START", "CUT", "REVERSE", "RESUME")


def _run_log(n: int, eol: str = "\n", seed: int = 0, safety_tail: str = "stop:force",
             phases: tuple[str, str] = ("advance", "pull_back")) -> str:
    """A run-log-like file: known and unknown numbers, three state columns in runs."""
    rng = np.random.default_rng(seed)
    header = "t_s,j1_deg,x_mm,fz_N,fz_tip_N,depth_mm,rpm,current_mA,rotation,phase,safety"
    rows = []
    for i in range(n):
        state = STATES[(i // 7) % len(STATES)]
        phase = phases[i % 50 >= 30]
        safety = "ok" if i < n - 3 else safety_tail
        j1, x, fz, tip, depth, current = rng.normal(0, 50, 6)
        rows.append(f"{i * 1e-3:.4f},{j1:.5f},{x:.4f},{fz:.5f},{tip:.5f},{depth:.4f},"
                    f"{300.0 * (i % 3 - 1):.1f},{current:.1f},{state},{phase},{safety}")
    return header + eol + eol.join(rows) + eol


def _read_both(path, **kw):
    """The table through the fast path (the reference reader refused) and the reference one."""
    saved = csvio._read_reference

    def refuse(*a, **k):
        raise AssertionError("the reference path ran")

    csvio._read_reference = refuse
    try:
        fast = read_table(path, **kw)
    finally:
        csvio._read_reference = saved
    saved_fast = csvio._read_fast
    csvio._read_fast = lambda *a, **k: None
    try:
        ref = read_table(path, **kw)
    finally:
        csvio._read_fast = saved_fast
    return fast, ref


def _assert_same(fast, ref):
    assert list(fast.columns) == list(ref.columns) and fast.units == ref.units
    for c in ref.columns:  # bit for bit: the same doubles, nan and -0.0 included
        assert fast.columns[c].tobytes() == ref.columns[c].tobytes(), c
    assert list(fast.numbers) == list(ref.numbers)
    for h in ref.numbers:
        assert fast.numbers[h].tobytes() == ref.numbers[h].tobytes(), h
    np.testing.assert_array_equal(fast.lines, ref.lines)
    assert list(fast.extra) == list(ref.extra)
    for h in ("rotation", "phase", "safety"):
        assert fast.extra[h] == ref.extra[h], h
        (values, codes), (ref_values, ref_codes) = fast.categories(h), ref.categories(h)
        assert values == ref_values and codes.tolist() == ref_codes.tolist(), h
    assert dict(fast.extra) == dict(ref.extra)


VARIANT_LOGS = {
    "plain": lambda: _run_log(400),
    "crlf": lambda: _run_log(400, eol="\r\n"),
    "comments-blanks-and-spaces": lambda: ("# dentical run\n" + _run_log(400)
                                           .replace(",CUT,", ", CUT ,")
                                           .replace("\n0.0100,", "\n\n# a pause\n0.0100,", 1)),
    "a state of 20 characters": lambda: _run_log(400, safety_tail="stop:" + "w" * 15),
    "a state of 70 characters": lambda: _run_log(400, safety_tail="stop:" + "w" * 65),
    "states alike in their first 8 bytes": lambda: _run_log(400, phases=("withdraw_a",
                                                                         "withdraw_b")),
    "nan and -0": lambda: _run_log(400).replace(",300.0,", ",nan,", 5).replace(
        "\n0.0000,", "\n-0.0000,", 1),
}


@pytest.mark.parametrize("kind", sorted(VARIANT_LOGS))
@pytest.mark.parametrize("named", [True, False], ids=["plot's arguments", "no arguments"])
def test_a_run_log_reads_the_same_through_both_paths(tmp_path, kind, named):
    p = tmp_path / "run.csv"
    p.write_bytes(VARIANT_LOGS[kind]().encode())
    kw = {"numbers": ("fz_tip_N", "depth_mm", "rpm"),
          "text": ("rotation", "phase", "safety")} if named else {}
    fast, ref = _read_both(p, **kw)
    _assert_same(fast, ref)
    assert len(fast) == 400 and set(fast.categories("rotation")[0]) == set(STATES)
    if kind == "comments-blanks-and-spaces":
        assert fast.extra["rotation"][14] == "CUT"  # stripped, as every text cell


def test_a_run_log_is_parsed_in_one_pass(tmp_path, monkeypatch):
    """Known, named numbers and state columns together: numpy reads the file once."""
    p = tmp_path / "run.csv"
    p.write_text(_run_log(300))
    calls = []
    original = csvio._loadtxt
    monkeypatch.setattr(csvio, "_loadtxt", lambda *a: calls.append(a[3:]) or original(*a))
    t = read_table(p, numbers=("fz_tip_N", "depth_mm"), text=("rotation", "phase", "safety"))
    assert len(calls) == 1 and calls[0][0] is None  # every column, in one pass
    values, codes = t.categories("rotation")
    assert values == tuple(sorted(STATES))
    expected = [STATES[(i // 7) % 5] for i in range(300)]  # as _run_log wrote them
    assert [values[c] for c in codes] == expected == t.extra["rotation"]
    assert t.categories("safety")[0] == ("ok", "stop:force")
    # a state column nobody named is coded too (replay rotation reads it)
    assert read_table(p).categories("phase")[0] == ("advance", "pull_back")


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.replace("\n0.0100,", "\n0.0100x,", 1), r"line 12, column 1 \(t_s\): "
                                                         r"'0.0100x' is not a number"),
    (lambda s: s.replace(",300.0,", ",fast,", 1), r"line \d+, column 7 \(rpm\): 'fast' is not "
                                                   "a number"),
    (lambda s: s.replace(",advance,", ",advance,,", 1), r"line 2: 12 field\(s\), the header "
                                                         "has 11"),
    (lambda s: s.replace(",IDLE,", ",IDLE,advance,ok\n", 1), r"line 3: 2 field\(s\), the "
                                                                  "header has 11"),
])
def test_bad_cells_of_a_run_log_are_named(tmp_path, edit, message):
    p = tmp_path / "run.csv"
    p.write_text(edit(_run_log(50)))
    with pytest.raises(InputError, match=message):
        read_table(p, numbers=("rpm",), text=("rotation",))
