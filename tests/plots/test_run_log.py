"""The run-log figure: reading a log back, its summary, the envelope, the PNG, bad logs."""

from __future__ import annotations

import csv
import itertools
import math
import struct

import numpy as np
import pytest

from dentical.errors import InputError
from dentical.plots.run_log import (
    envelope,
    plot_run_log,
    read_run_log,
    reversal_starts,
    summarize,
)
from dentical.runtime.loop import LOG_COLUMNS


def _rows(path):
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def png_size(path) -> tuple[int, int]:
    """(width, height) in pixels from a PNG's IHDR, after checking its signature."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def column(path, name) -> list[str]:
    header, rows = _rows(path)
    i = header.index(name)
    return [r[i] for r in rows]


def test_the_reader_knows_every_column_it_needs_by_the_loops_own_names():
    names = {c for c, _ in LOG_COLUMNS}
    needed = {"t_s", "depth_mm", "current_mA", "rotation", "phase", "safety",
              "fx_tip_N", "fy_tip_N", "fz_tip_N", "tx_tip_Nm", "ty_tip_Nm", "tz_tip_Nm"}
    assert needed <= names


def test_a_drill_log_reads_back_as_the_csv_module_reads_it(logs):
    log = read_run_log(logs["drill"])
    header, rows = _rows(logs["drill"])
    assert len(log) == len(rows) == 2500 and log.mode == "drill"
    col = {h: i for i, h in enumerate(header)}
    np.testing.assert_allclose(log.t, [float(r[col["t_s"]]) for r in rows])
    np.testing.assert_allclose(log.depth, [float(r[col["depth_mm"]]) * 1e-3 for r in rows])
    np.testing.assert_allclose(log.current, [float(r[col["current_mA"]]) * 1e-3 for r in rows])
    np.testing.assert_allclose(log.wrench[:, 2], [float(r[col["fz_tip_N"]]) for r in rows])
    np.testing.assert_allclose(log.wrench[:, 5], [float(r[col["tz_tip_Nm"]]) for r in rows])
    assert log.rotation.tolist() == [r[col["rotation"]] for r in rows]
    assert log.safety.tolist() == [r[col["safety"]] for r in rows]
    assert log.lines[0] == 2 and log.lines[-1] == len(rows) + 1


def test_a_drag_log_is_drag(logs):
    log = read_run_log(logs["drag"])
    assert log.mode == "drag" and set(log.rotation.tolist()) <= {"IDLE", "-"}


def test_the_summary_against_the_rows(logs):
    header, rows = _rows(logs["force"])
    col = {h: i for i, h in enumerate(header)}
    s = summarize(read_run_log(logs["force"]))
    first_stop = next(r for r in rows if r[col["safety"]] != "ok")
    assert s.stop_reason == "force" == first_stop[col["safety"]].removeprefix("stop:")
    assert s.stop_time == pytest.approx(float(first_stop[col["t_s"]]))
    f = [math.sqrt(sum(float(r[col[c]]) ** 2 for c in ("fx_tip_N", "fy_tip_N", "fz_tip_N")))
         for r in rows]
    assert s.max_force == pytest.approx(max(f)) and s.max_force > 5.0  # over the hard limit
    assert s.rows == len(rows) and s.period == pytest.approx(1e-3)
    assert s.duration == pytest.approx(float(rows[-1][0]) - float(rows[0][0]))
    assert summarize(read_run_log(logs["drill"])).stop_reason is None


@pytest.mark.parametrize("runs", [[(100, 50)], [(0, 30), (400, 50), (451, 50), (2000, 500)]])
def test_reversals_are_the_entries_into_reverse(edited_log, runs):
    def edit(header, rows):
        i = header.index("rotation")
        for start, n in runs:
            for r in rows[start:start + n]:
                r[i] = "REVERSE"
    path = edited_log(edit)
    states = column(path, "rotation")
    expected = sum(1 for state, _ in itertools.groupby(states) if state == "REVERSE")
    log = read_run_log(path)
    s = summarize(log)
    assert s.reversals == expected == len(reversal_starts(log.rotation))
    firsts = [i for i, v in enumerate(states) if v == "REVERSE" and (i == 0 or
                                                                       states[i - 1] != v)]
    assert list(s.reversal_times) == pytest.approx([float(column(path, "t_s")[i])
                                                    for i in firsts])


def test_a_window_keeps_the_rows_inside_it(logs):
    log = read_run_log(logs["drill"])
    w = log.window(0.5, 1.25)
    inside = (log.t >= 0.5) & (log.t <= 1.25)
    assert len(w) == int(inside.sum()) and w.t[0] >= 0.5 and w.t[-1] <= 1.25
    np.testing.assert_array_equal(w.depth, log.depth[inside])
    assert log.window() is log
    with pytest.raises(InputError, match=r"no rows after 99 s \(the log runs from 0 to"):
        log.window(99.0, None)
    with pytest.raises(InputError, match="is not before"):
        log.window(1.0, 0.5)


def test_the_envelope_keeps_a_one_sample_spike_and_the_gaps():
    t = np.arange(100_000) * 1e-3
    y = np.sin(t)
    y[12_345] = 10.0  # a one-sample artefact
    y[50_000] = -7.0
    y[80_000:80_500] = np.nan  # a gap wider than a bin
    tx, ty = envelope(t, y, bins=1000)
    assert len(tx) == len(ty) == 2000
    assert np.nanmax(ty) == 10.0 and np.nanmin(ty) == -7.0
    assert np.isnan(ty).any()  # the gap stays a gap
    assert np.all(np.diff(tx) >= 0)
    # every bin covers its samples: outside the gap, the envelope bounds the trace
    lo, hi = ty[0::2], ty[1::2]
    k = np.minimum((np.arange(len(t)) * 1000) // len(t), 999)
    ok = ~np.isnan(y)
    assert np.all(lo[k][ok] <= y[ok]) and np.all(y[ok] <= hi[k][ok])
    short_t, short_y = envelope(t[:100], y[:100], bins=1000)
    np.testing.assert_array_equal(short_t, t[:100])
    np.testing.assert_array_equal(short_y, y[:100])


def test_the_figures_are_pngs_of_plausible_size(logs, tmp_path):
    drill, drag = tmp_path / "drill.png", tmp_path / "drag.png"
    plot_run_log(read_run_log(logs["drill"]), drill)
    plot_run_log(read_run_log(logs["force"]), drag)
    (wd, hd), (wg, hg) = png_size(drill), png_size(drag)
    assert 1000 <= wd <= 2000 and wd == wg
    assert hg < hd  # a drag log has no depth and current panels
    assert drill.stat().st_size > 30_000 and drag.stat().st_size > 20_000
    assert not list(tmp_path.glob("*.tmp*"))  # written atomically


def _drop(name):
    def edit(header, rows):
        i = header.index(name)
        del header[i]
        for r in rows:
            del r[i]
    return edit


def _cell(name, row, value):
    def edit(header, rows):
        rows[row][header.index(name)] = value
    return edit


def _empty(header, rows):
    rows.clear()


@pytest.mark.parametrize("edit, message", [
    (_drop("depth_mm"), r"missing column\(s\) depth_mm"),
    (_drop("safety"), r"missing column\(s\) safety"),
    (_drop("current_mA"), r"missing column\(s\) current_mA"),
    (_empty, r"0 data row\(s\), need at least 1"),
    (_cell("depth_mm", 9, "deep"), r"line 11, column 35 \(depth_mm\): 'deep' is not a number"),
    (_cell("fz_tip_N", 4, "1,5"), r"line 6.*fz_tip_N.*decimal comma"),
    (_cell("depth_mm", 3, "nan"), r"line 5, column depth_mm: 'nan' is not a finite number"),
    (_cell("current_mA", 7, "x"), r"line 9, column 37 \(current_mA\): 'x' is not a number"),
    (_cell("rotation", 20, "SPIN"), r"line 22, column rotation: unknown state 'SPIN'"),
    (_cell("safety", 2, "stop"), r"line 4, column safety: unknown state 'stop'"),
    (_cell("t_s", 30, "0.0"), r"line 32, column t_s: time 0 s does not increase"),
])
def test_a_bad_log_is_refused_in_one_line_naming_where(edited_log, edit, message):
    path = edited_log(edit)
    with pytest.raises(InputError, match=message) as exc:
        read_run_log(path)
    assert "\n" not in str(exc.value) and str(path.name) in str(exc.value)


def test_a_tick_without_a_sensor_sample_is_drawn_as_a_gap(edited_log, tmp_path):
    # the loop writes nan into the tip wrench when the sensor gave nothing that tick
    def edit(header, rows):
        for name in ("fx_tip_N", "fy_tip_N", "fz_tip_N", "tx_tip_Nm", "ty_tip_Nm", "tz_tip_Nm"):
            for r in rows[500:520]:
                r[header.index(name)] = "nan"
    log = read_run_log(edited_log(edit))
    assert np.isnan(log.wrench[500:520]).all() and np.isfinite(summarize(log).max_force)
    plot_run_log(log, tmp_path / "gap.png")
    png_size(tmp_path / "gap.png")
