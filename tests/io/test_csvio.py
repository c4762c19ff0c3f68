"""The unit-aware CSV reader: defaults, suffixes, errors that name line and column."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dentical.errors import InputError
from dentical.io.csvio import format_csv, parse_header, read_table, write_csv


def write(tmp_path, text, name="in.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_mecademic_defaults_are_mm_and_deg(tmp_path):
    p = write(tmp_path, "x,y,z,alpha,beta,gamma\n100,-20,300,90,-45,180\n")
    t = read_table(p, require=("pose",))
    np.testing.assert_allclose(t.poses()[0], [0.1, -0.02, 0.3, math.pi / 2, -math.pi / 4, math.pi])
    assert t.units["x"] == "mm" and t.units["alpha"] == "deg"


@pytest.mark.parametrize(
    "header, value, expected",
    [
        ("x_m", "0.25", 0.25),
        ("x_mm", "250", 0.25),
        ("x [mm]", "250", 0.25),
        ("X_MM", "250", 0.25),
        ("x(um)", "250000", 0.25),
        ("alpha_rad", "1.5", 1.5),
        ("alpha_deg", "90", math.pi / 2),
        ("j1_rad", "0.5", 0.5),
        ("q1", "90", math.pi / 2),
        ("fx_N", "2.5", 2.5),
        ("fx_mN", "2500", 2.5),
        ("tz_Nmm", "120", 0.12),
        ("tz [N·m]", "0.12", 0.12),
        ("tz_Nm", "0.12", 0.12),
        ("mz", "0.12", 0.12),
    ],
)
def test_unit_suffixes(tmp_path, header, value, expected):
    p = write(tmp_path, f'"{header}",label\n{value},a\n')
    t = read_table(p)
    (col,) = t.columns
    assert t.columns[col][0] == pytest.approx(expected, rel=1e-15)
    assert t.extra == {"label": ["a"]}


def test_wrench_and_joints_in_one_file(tmp_path):
    text = "# recorded 2026-12-13\n\nj1,j2,j3,j4,j5,j6,fx,fy,fz,tx,ty,tz_Nmm\n" \
           "0,10,20,30,40,50,0.1,0.2,-1.3,0,0,5\n"
    t = read_table(write(tmp_path, text), require=("joints", "wrench"))
    np.testing.assert_allclose(t.joints()[0], np.radians([0, 10, 20, 30, 40, 50]))
    np.testing.assert_allclose(t.wrenches()[0], [0.1, 0.2, -1.3, 0, 0, 0.005])
    assert t.lines.tolist() == [4]
    assert t.where(0).endswith("line 4")


def test_more_than_six_joints(tmp_path):
    """Arms from --robot-model may have up to 12 joints: j7.. are read, and asked for by n."""
    t = read_table(write(tmp_path, "j1,j2,j3,j4,j5,j6,j7_rad,q8\n1,2,3,4,5,6,0.5,90\n"))
    np.testing.assert_allclose(t.joints(8)[0], np.r_[np.radians([1, 2, 3, 4, 5, 6]), 0.5, np.pi / 2])
    np.testing.assert_allclose(t.joints()[0], np.radians([1, 2, 3, 4, 5, 6]))
    with pytest.raises(InputError, match="missing column\\(s\\) j9 .*needs j1..j9"):
        t.joints(9)
    np.testing.assert_allclose(t.joints(2)[0], np.radians([1, 2]))


def test_semicolon_delimiter(tmp_path):
    t = read_table(write(tmp_path, "j1;j2;j3;j4;j5;j6\n1;2;3;4;5;6\n"))
    np.testing.assert_allclose(t.joints()[0], np.radians([1, 2, 3, 4, 5, 6]))


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "empty file"),
        ("x,y,z,alpha,beta,gamma\n", "0 data row(s)"),
        ("x,y,z,alpha,beta,gamma\n1,2,3,4,5\n", "line 2: 5 field(s), the header has 6"),
        ("x,y,z,alpha,beta,gamma\n1,2,3,4,5,6\n1,2,abc,4,5,6\n", "line 3, column 3 (z): 'abc'"),
        ("x,y,z,alpha,beta,gamma\n1,2,nan,4,5,6\n", "line 2, column 3 (z): value nan is not finite"),
        ("x,y,z,alpha,beta\n1,2,3,4,5\n", "missing column(s) gamma"),
        (
            "x_deg,y,z,alpha,beta,gamma\n1,2,3,4,5,6\n",
            "column 1: column 'x_deg': unit 'deg' is not a length unit",
        ),
        ("x,x_m,y,z,alpha,beta,gamma\n1,2,3,4,5,6,7\n", "column 'x' appears twice"),
        ("x,y,z,alpha_mm,beta,gamma\n1,2,3,4,5,6\n", "unit 'mm' is not an angle unit"),
        ("a,b,c\n1,2,3\n", "no known columns"),
    ],
)
def test_errors_name_line_and_column(tmp_path, text, message):
    p = write(tmp_path, text)
    with pytest.raises(InputError) as exc:
        read_table(p, require=("pose",))
    assert message in str(exc.value)
    assert str(p) in str(exc.value)
    assert "\n" not in str(exc.value)


def test_one_of_names_both_alternatives(tmp_path):
    p = write(tmp_path, "fx,fy,fz,tx,ty,tz\n0,0,0,0,0,0\n")
    with pytest.raises(InputError, match="x,y,z,alpha,beta,gamma or j1,j2,j3,j4,j5,j6"):
        read_table(p, one_of=("pose", "joints"))


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_table(tmp_path / "nope.csv")
    with pytest.raises(InputError, match="is a directory"):
        read_table(tmp_path)


def test_stdin(monkeypatch):
    import io

    monkeypatch.setattr("sys.stdin", io.StringIO("j1,j2,j3,j4,j5,j6\n0,0,0,0,90,0\n"))
    t = read_table("-")
    assert t.source == "<stdin>"
    assert t.joints()[0, 4] == pytest.approx(math.pi / 2)


def test_parse_header_unknown_names_are_not_columns():
    assert parse_header("label") == (None, None)
    assert parse_header("pose_id") == (None, None)
    assert parse_header("beta") == ("beta", "deg")


def test_write_csv_round_trip(tmp_path):
    out = tmp_path / "sub" / "poses.csv"
    rows = np.array([[1.5, -2.25, 3.0, 10.0, 20.0, 30.0]])
    write_csv(out, ("x", "y", "z", "alpha", "beta", "gamma"), rows)
    t = read_table(out)
    np.testing.assert_allclose(t.poses()[0], np.r_[rows[0, :3] * 1e-3, np.radians(rows[0, 3:])])
    assert format_csv(("a",), [[1.0]]) == "a\n1\n"
