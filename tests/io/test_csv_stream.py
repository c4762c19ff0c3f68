"""The run log's writer: rows reach the file as they come, and a crash keeps them."""

from __future__ import annotations

import numpy as np
import pytest

from dentical.io.csvio import CsvStream, read_table

HEADER = ["t_s", "j1_deg", "fz_N", "state"]
FORMATS = ["%.4f", "%.6f", "%.6f", "%s"]


def test_rows_read_back_through_the_one_reader(tmp_path):
    p = tmp_path / "log.csv"
    with CsvStream(p, HEADER, FORMATS, flush_rows=7) as log:
        for k in range(50):
            log.append((k * 1e-3, 10.0 + k, -0.5 * k, "CUT" if k < 30 else "REVERSE"))
    t = read_table(p)
    assert len(t) == 50 and log.rows_written == 50
    np.testing.assert_allclose(t.columns["j1"], np.radians(10.0 + np.arange(50)))  # deg → rad
    np.testing.assert_allclose(t.columns["t"], np.arange(50) * 1e-3)
    assert t.extra["state"][29:31] == ["CUT", "REVERSE"]


def test_a_crash_keeps_what_was_flushed_and_the_rest_on_close(tmp_path):
    p = tmp_path / "log.csv"
    with pytest.raises(RuntimeError), CsvStream(p, HEADER, FORMATS, flush_rows=10) as log:
        for k in range(25):
            log.append((k * 1e-3, 0.0, 0.0, "CUT"))
            if k == 20:
                # mid-run, before the context closes: the first two blocks are on disk already
                assert p.read_text().count("\n") == 1 + 20
        raise RuntimeError("the loop died")
    assert p.read_text().count("\n") == 1 + 25  # closing flushed the last rows too


def test_formats_must_match_the_header(tmp_path):
    with pytest.raises(ValueError, match="3 formats for 4 columns"):
        CsvStream(tmp_path / "x.csv", HEADER, FORMATS[:3])
