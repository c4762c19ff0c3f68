"""``read_table(numbers=..., text=...)``: columns the reader does not interpret, on request."""

from __future__ import annotations

import numpy as np
import pytest

from dentical.errors import InputError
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
