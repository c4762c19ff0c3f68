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


# --------------------------------------------------------------------------------------------
# bad input at the reader level: encodings, line ends, delimiters, units, absurd cells

import io  # noqa: E402

from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from dentical.io import csvio  # noqa: E402
from dentical.io.units import MAX_ABS_ANGLE_DEG, PLAUSIBLE_MAX_SI  # noqa: E402

JOINTS = "j1,j2,j3,j4,j5,j6"


@pytest.fixture
def csv_bytes(tmp_path):
    """Write bytes to a file and return its path."""
    count = iter(range(10**6))

    def make(data: bytes, name: str | None = None):
        p = tmp_path / (name or f"f{next(count)}.csv")
        p.write_bytes(data)
        return p

    return make


@pytest.fixture
def reference_only(monkeypatch):
    """Switch the fast path off: every file goes through the line-by-line reference reader."""
    monkeypatch.setattr(csvio, "_read_fast", lambda *a, **k: None)


@pytest.fixture
def fast_only(monkeypatch):
    """Fail if the reference reader runs: the file must go through numpy's parser."""
    def refuse(*a, **k):
        raise AssertionError("the reference path ran")

    monkeypatch.setattr(csvio, "_read_reference", refuse)


def error_of(path, **kw) -> str:
    with pytest.raises(InputError) as exc:
        read_table(path, **kw)
    msg = str(exc.value)
    assert "\n" not in msg and len(msg) < 400, msg
    return msg


@pytest.mark.parametrize(
    "data",
    [
        b"\xef\xbb\xbfj1,j2,j3,j4,j5,j6\n1,2,3,4,5,6\n",  # UTF-8 BOM (Excel "CSV UTF-8")
        b'\xef\xbb\xbf"j1","j2","j3","j4","j5","j6"\n1,2,3,4,5,6\n',
        b"j1,j2,j3,j4,j5,j6\r\n1,2,3,4,5,6\r\n",  # CRLF
        b"\xef\xbb\xbfj1;j2;j3;j4;j5;j6\r\n1;2;3;4;5;6\r\n",
        b"j1;j2;j3;j4;j5;j6\n1;2;3;4;5;6\n",  # semicolons
        b"j1\tj2\tj3\tj4\tj5\tj6\n1\t2\t3\t4\t5\t6\n",  # tabs
        b" j1 , j2 ,j3,  j4,j5 ,j6\t\n 1 ,2 , 3,\t4,5 , 6 \n",  # whitespace around everything
        b"# recorded\n\n  \nj1,j2,j3,j4,j5,j6\n\n1,2,3,4,5,6\n\n\n",
        b"j1,j2,j3,j4,j5,j6\n1.0e0,2.,+3,4.000,5E0,6\n",
    ],
)
def test_accepted_spellings_of_one_row(csv_bytes, data):
    t = read_table(csv_bytes(data))
    np.testing.assert_allclose(t.joints()[0], np.radians([1, 2, 3, 4, 5, 6]), rtol=1e-15)
    assert len(t) == 1


def test_crlf_line_numbers_in_values_and_errors(csv_bytes):
    p = csv_bytes(b"# c\r\nj1,j2,j3,j4,j5,j6\r\n\r\n1,2,3,4,5,6\r\n1,2,3,4,5,x\r\n")
    assert "line 5, column 6 (j6): 'x' is not a number" in error_of(p)
    t = read_table(csv_bytes(b"# c\r\nj1,j2,j3,j4,j5,j6\r\n\r\n1,2,3,4,5,6\r\n0,0,0,0,0,0\r\n"))
    assert t.lines.tolist() == [4, 5]


def test_a_lone_cr_ends_a_line(csv_bytes):
    """Old Mac line ends: read as the reference reader always did."""
    t = read_table(csv_bytes(b"j1,j2,j3,j4,j5,j6\r1,2,3,4,5,6\r7,8,9,10,11,12\r"))
    assert t.lines.tolist() == [2, 3] and t.columns["j1"][1] == pytest.approx(np.radians(7))


@pytest.mark.parametrize("data, message", [
    (b"j1;j2;j3;j4;j5;j6\n1,5;2,3;0;0;0;0\n",
     "line 2, column 1 (j1): '1,5' is not a number; a decimal comma? write 1.5, not 1,5"),
    (b"x;y;z;alpha;beta;gamma\n190;0;308,25;0;90;0\n", "column 3 (z): '308,25'"),
    (b"j1;j2;j3;j4;j5;j6\n1,2,3,4,5,6\n",
     "line 2: 1 field(s), the header has 6 (the header is separated by ';', this line by ',')"),
    (b"j1 j2 j3 j4 j5 j6\n1 2 3 4 5 6\n", "separate the columns with ',', ';' or a tab"),
])
def test_delimiter_mistakes_get_a_hint(csv_bytes, data, message):
    assert message in error_of(csv_bytes(data))


@pytest.mark.parametrize("header, message", [
    ("x_km", "column 'x_km': unknown unit 'km' (known length units: m, mm, um, cm)"),
    ("x_µm", "unknown unit 'µm' (known length units: m, mm, um, cm; write µ as u)"),
    ("x [μm]", "unknown unit 'μm'"),
    ("t_h", "unknown unit 'h' (known time units: s, ms, us)"),
    ("x_deg", "unit 'deg' is not a length unit (use one of m, mm, um, cm)"),
])
def test_unknown_unit_is_named_not_a_missing_column(csv_bytes, header, message):
    cols = ["x", "y", "z", "alpha", "beta", "gamma", "t", "tx"]
    hdr = ",".join(header if c == header.split("_")[0].split(" ")[0] else c for c in cols)
    msg = error_of(csv_bytes(f"{hdr}\n{','.join(['1'] * len(cols))}\n".encode()), require=("pose",))
    assert message in msg and "missing column" not in msg
    assert "line 1, column " in msg


@pytest.mark.parametrize("header, factor", [("tx_N*mm", 1e-3), ("tx [N*mm]", 1e-3),
                                            ("tx_N.mm", 1e-3), ("tx_N·m", 1.0)])
def test_torque_units_written_with_a_product_sign(csv_bytes, header, factor):
    t = read_table(csv_bytes(f'"{header}",fx\n2,0\n'.encode()))
    assert t.columns["tx"][0] == pytest.approx(2 * factor)


def test_directory_given_as_a_file(tmp_path):
    assert error_of(tmp_path) == f"{tmp_path}: is a directory, expected a CSV file"


@pytest.mark.parametrize("data, message", [
    ("x,y,z,alpha,beta,gamma\n# café\n1,2,3,4,5,6\n".encode("latin-1"),
     "line 2: not UTF-8 text (byte 0xe9"),
    ("j1,j2,j3,j4,j5,j6,label\n1,2,3,4,5,6,é\n".encode("cp1252"), "not UTF-8 text"),
    ("j1,j2,j3,j4,j5,j6\n1,2,3,4,5,6\n".encode("utf-16"), "UTF-16 text, expected UTF-8"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff", "not UTF-8 text"),
])
def test_non_utf8_is_refused_in_one_line(csv_bytes, data, message):
    p = csv_bytes(data)
    msg = error_of(p)
    assert msg.startswith(f"{p}: ") and message in msg


@pytest.mark.parametrize("data", [b"\xef\xbb\xbfj1,j2,j3,j4,j5,j6\r\n0,0,0,0,90,0\r\n",
                                  b"j1,j2,j3,j4,j5,j6\n0,0,0,0,90,0\n"])
@pytest.mark.parametrize("wrap", ["bytes", "text"])
def test_stdin_follows_the_file_rules(monkeypatch, data, wrap):
    if wrap == "bytes":  # a real stdin: bytes underneath a text layer
        stream = io.TextIOWrapper(io.BytesIO(data), encoding="utf-8")
    else:  # a text-only stream: it was decoded already
        stream = io.StringIO(data.decode("utf-8"))
    monkeypatch.setattr("sys.stdin", stream)
    t = read_table("-")
    assert t.source == "<stdin>" and t.joints()[0, 4] == pytest.approx(math.pi / 2)


def test_stdin_refuses_non_utf8_like_a_file(monkeypatch):
    data = "j1,j2,j3,j4,j5,j6,label\n1,2,3,4,5,6,café\n".encode("latin-1")
    monkeypatch.setattr("sys.stdin", io.TextIOWrapper(io.BytesIO(data), encoding="latin-1"))
    assert error_of("-").startswith("<stdin>: line 2: not UTF-8 text")


@pytest.mark.parametrize("header, cell, message", [
    ("fx", "1e308", "line 2: fx = 1e+308 N is not a plausible force (column 7; |fx| ≤ 100000 N)"),
    ("t", "1e308", "line 2: t = 1e+308 s is not a plausible time (column 7; |t| ≤ 1e+10 s)"),
    ("t_ms", "-1e15", "t = -1e+15 ms is not a plausible time (column 7, t_ms; |t| ≤ 1e+13 ms)"),
    ("x", "1e7", "line 2: x = 1e+07 mm is not a plausible length (column 7; |x| ≤ 1e+06 mm)"),
    ("tz_Nmm", "2e7", "tz = 2e+07 N·mm is not a plausible torque (column 7, tz_Nmm; |tz| ≤ 1e+07"),
    ("alpha", "-2e5", "alpha = -200000 deg is not a plausible angle"),
    ("q7", "1e9", "line 2: j7 = 1e+09 deg is not a plausible joint angle (column 7, q7; "
                  "|q| ≤ 100000 deg; joints are in degrees, or suffixed _rad)"),
    ("j7_rad", "1e4", "j7 = 10000 rad is not a plausible joint angle (column 7, j7_rad; "
                      "|q| ≤ 1745.33 rad"),
    ("fx", "inf", "line 2, column 7 (fx): value inf is not finite"),
    ("fx", "-nan", "line 2, column 7 (fx): value nan is not finite"),
])
def test_absurd_cells_are_refused_with_line_and_column(csv_bytes, header, cell, message):
    p = csv_bytes(f"{JOINTS},{header}\n0,0,0,0,0,0,{cell}\n".encode())
    msg = error_of(p)
    assert msg.startswith(f"{p}: ") and message in msg
    assert "1" * 30 not in msg and "0" * 30 not in msg  # %g, not 309 digits


@pytest.mark.parametrize("header, cell", [("fx", "1e5"), ("fx", "-1e5"), ("t", "1e10"),
                                          ("x_m", "1000"), ("x", "1e6"), ("j1", "1e5"),
                                          ("tz", "1e4"), ("t_ms", "1.7e12")])
def test_bounds_themselves_are_accepted(csv_bytes, header, cell):
    t = read_table(csv_bytes(f"{header}\n{cell}\n".encode()))
    assert len(t) == 1


def test_joint_bound_is_the_kinematics_bound():
    from dentical.kinematics.api import MAX_ABS_JOINT_DEG

    assert MAX_ABS_ANGLE_DEG == MAX_ABS_JOINT_DEG
    assert PLAUSIBLE_MAX_SI["angle"] == pytest.approx(np.radians(MAX_ABS_JOINT_DEG))


def test_first_bad_cell_in_file_order_is_named(csv_bytes):
    """Several bad cells: the first one reading left to right, top to bottom."""
    rows = ["0,0,0,0,0,0"] * 50 + ["0,0,0,0,2e5,inf", "0,1e9,0,0,0,0"]
    p = csv_bytes(("j1,j2,j3,j4,j5,j6\n" + "\n".join(rows) + "\n").encode())
    assert "line 52: j5 = 200000 deg is not a plausible joint angle (column 5;" in error_of(p)


# --------------------------------------------------------------------------------------------
# the fast path: used for ordinary files, and always the same answer as the reference


def _numeric(n_rows: int, header: str = JOINTS, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-170, 170, (n_rows, len(header.split(","))))


def _text(a: np.ndarray, header: str = JOINTS, sep: str = ",", eol: str = "\n") -> str:
    return header.replace(",", sep) + eol + eol.join(sep.join(f"{v:.6f}" for v in r) for r in a) + eol


FAST_FILES = {
    "plain": lambda a: _text(a).encode(),
    "crlf": lambda a: _text(a, eol="\r\n").encode(),
    "bom-semicolon": lambda a: b"\xef\xbb\xbf" + _text(a, sep=";").encode(),
    "comments-and-blanks": lambda a: ("# a recording\n\n" + _text(a).replace("\n", "\n\n", 3)
                                      .replace("\n\n", "\n# pause\n", 1) + "\n\n").encode(),
    "no-final-newline": lambda a: _text(a).rstrip("\n").encode(),
    "quoted-header": lambda a: _text(a).replace("j1,", '"j1",', 1).encode(),
    "unicode-header": lambda a: ("# Σ\n" + _text(a).replace("j1,", "j1 [deg],", 1)).encode(),
}


@pytest.mark.parametrize("kind", sorted(FAST_FILES))
def test_fast_path_reads_ordinary_files(csv_bytes, fast_only, kind):
    a = _numeric(500)
    t = read_table(csv_bytes(FAST_FILES[kind](a)))
    np.testing.assert_allclose(t.joints(), np.radians(np.round(a, 6)), rtol=1e-15)
    assert t.lines[0] >= 2 and np.all(np.diff(t.lines) >= 1) and len(t) == 500


def test_fast_path_many_columns_and_unknown_ones(csv_bytes, fast_only):
    """A 1 kHz run log: 40 columns, 21 of them unknown (kept as text, built on demand)."""
    header = ",".join(["t", *JOINTS.split(","), *POSE, *WRENCH] + [f"aux{i}" for i in range(21)])
    a = _numeric(2000, header, seed=1)
    a[:, 0] = np.arange(2000) * 1e-3
    t = read_table(csv_bytes(_text(a, header).encode()))
    assert list(t.columns) == header.split(",")[:19]
    np.testing.assert_allclose(t.columns["t"], np.round(a[:, 0], 6))
    np.testing.assert_allclose(t.wrenches()[:, 3], np.round(a[:, 16], 6))
    assert len(t.extra) == 21 and "aux20" in t.extra and "nope" not in t.extra
    assert t.extra["aux3"][:2] == [f"{v:.6f}" for v in a[:2, 22]]


def test_fast_path_text_column(csv_bytes, fast_only):
    """A label column (the pose of a gravity recording) does not push the file off the fast path."""
    p = csv_bytes(b"pose,j1,j2,j3,j4,j5,j6,note\np1,1,2,3,4,5,6, left \np2,0,0,0,0,0,0,\n")
    t = read_table(p)
    assert t.extra == {"pose": ["p1", "p2"], "note": ["left", ""]}
    assert isinstance(t.extra, csvio.Mapping) and dict(t.extra) == t.extra


def _same_tables(t1, t2):
    assert t1.source == t2.source and t1.units == t2.units
    assert list(t1.columns) == list(t2.columns)
    for c in t1.columns:
        np.testing.assert_array_equal(t1.columns[c], t2.columns[c])
    np.testing.assert_array_equal(t1.lines, t2.lines)
    assert dict(t1.extra) == dict(t2.extra)


# files where the fast path must hand over to the reference reader, or agree with it
VARIANTS = [
    "j1,j2,j3,j4,j5,j6\n1,2,3,4,5,6\n  \n7,8,9,10,11,12\n",  # whitespace-only line
    "j1,j2,j3,j4,j5,j6\n1,2,3,4,5,6\n  # indented comment\n7,8,9,10,11,12\n",
    "j1,j2,j3,j4,j5,j6,label\n1,2,3,4,5,6,\"a, b\"\n",  # quoted cell with a comma
    "j1,j2,j3,j4,j5,j6,label\n1,2,3,4,5,6,a#1\n",  # '#' inside a cell
    "j1,j2,j3,j4,j5,j6,label\n1,2,3,4,5,6,é\n",  # non-ASCII data line
    "j1,j2,j3,j4,j5,j6\n1_0,2,3,4,5,6\n",  # float() reads 1_0, numpy does not
    "j1,j2,j3,j4,j5,j6\n١,2,3,4,5,6\n",  # an Arabic-Indic digit
    "j1,j2,j3,j4,j5,j6\n1\x1f,2,3,4,5,6\n",  # numpy strips \x1f, float() does not
    "j1,j2,j3,j4,j5,j6\n1,2,3\x0c,4,5,6\n",  # a form feed splits the line for str.splitlines
    "j1,j2,j3,j4,j5,j6\n1,2,3,4,5,6,\n",  # trailing delimiter
    "j1,j2,j3,j4,j5,j6,\n1,2,3,4,5,6,\n",  # empty header name
    "j1,j2,j3,j4,j5,j6,x\n1,2,3,4,5,6\n",  # a row short of a known column
    "j1,j2,j3,j4,j5,j6,a\n1,2,3,4,5,6\n1,2,3,4,5,6,7,8\n",  # ragged beside an unknown column
    "j1,j2,j3,j4,j5,j6,a,a\n1,2,3,4,5,6,x,y\n7,8,9,10,11,12,z,w\n",  # repeated unknown name
    "j1,j2,j3,j4,j5,j6\n# only a comment\n",
    "\"j1,j2\n1,2\n",  # a quote left open in the header
    "j1,j2,j3,j4,j5,j6\n1,2,3,4,5,6\n1,2,3,4,5,nan\n",
    "j1,j2,j3,j4,j5,j6\n1,2,3,4,5,6\n1,2,3,4,5,-inf\n",
    "j1,j2,j3,j4,j5,j6\n" + "1,2,3,4,5,6\n" * 3 + "1,2,3,4,5\n",
    "j1,j2,j3,j4,j5,j6\r\n1,2,3,4,5,6\r\n\r\n\r\n1,2,3,4,5,1e6\r\n",
    "t,fx,fy,fz,tx,ty,tz\n1e9,1,2,3,4,5,6\n2e10,1,2,3,4,5,6\n",
    "x;y;z;alpha;beta;gamma\n190;0;308;0;90;0\n190,5;0;308;0;90;0\n",
    "x\n1\n\n\n",
    "\n\n# nothing\n",
    "x\n\n   \n",
]


@pytest.mark.parametrize("text", VARIANTS)
def test_fast_path_agrees_with_the_reference(csv_bytes, monkeypatch, text):
    p = csv_bytes(text.encode("utf-8"))

    def outcome():
        try:
            return read_table(p, min_rows=1)
        except InputError as exc:
            return str(exc)

    fast = outcome()
    monkeypatch.setattr(csvio, "_read_fast", lambda *a, **k: None)
    ref = outcome()
    if isinstance(ref, str):
        assert fast == ref
    else:
        _same_tables(fast, ref)


cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(-1e6, 1e6).map(lambda v: f" {v:.3f}"),
    st.integers(-10**6, 10**6).map(str),
    st.sampled_from(["", " ", "abc", "1,5", "1e400", "-0", "+.5", "5.", "1_0", "#", '"1"', "\t2"]),
)


@given(rows=st.lists(st.lists(cells, min_size=3, max_size=4), min_size=1, max_size=6),
       eol=st.sampled_from(["\n", "\r\n"]), blank=st.booleans())
def test_fast_path_agrees_with_the_reference_on_anything(tmp_path_factory, rows, eol, blank):
    lines = ["x,fy,t_ms"] + [",".join(r) for r in rows]
    if blank:
        lines.insert(2, "")
    p = tmp_path_factory.mktemp("h") / "h.csv"
    p.write_bytes((eol.join(lines) + eol).encode())

    def outcome(fast: bool):
        saved = csvio._read_fast
        if not fast:
            csvio._read_fast = lambda *a, **k: None
        try:
            return read_table(p)
        except InputError as exc:
            return str(exc)
        finally:
            csvio._read_fast = saved

    fast, ref = outcome(True), outcome(False)
    if isinstance(ref, str) or isinstance(fast, str):
        assert fast == ref
    else:
        _same_tables(fast, ref)


def test_reference_path_names_the_same_cell(csv_bytes, reference_only):
    p = csv_bytes(b"x,y,z,alpha,beta,gamma\n1,2,3,4,5,6\n1,2,abc,4,5,6\n")
    assert "line 3, column 3 (z): 'abc' is not a number" in error_of(p)


def test_file_changed_while_read_falls_back(csv_bytes, monkeypatch):
    """numpy reads a named file again: if it changed meanwhile, what was read first wins."""
    p = csv_bytes(_text(_numeric(20)).encode())
    original = csvio._loadtxt

    def rewrite_then_load(source, *args):
        if isinstance(source, str):
            p.write_text(_text(_numeric(30, seed=9)))
        return original(source, *args)

    monkeypatch.setattr(csvio, "_loadtxt", rewrite_then_load)
    assert len(read_table(p)) == 20


# --------------------------------------------------------------------------------------------
# the one writer


POSE = POSE_COLUMNS = ("x", "y", "z", "alpha", "beta", "gamma")
WRENCH = ("fx", "fy", "fz", "tx", "ty", "tz")


@pytest.mark.parametrize("fmt, expected", [
    ("%.3f", "1.500,-0.000,100000.000\n"),
    ("{:.3f}", "1.500,-0.000,100000.000\n"),
    ("%.9g", "1.5,-1e-09,100000\n"),
    (["%d", "%.1f", "%.2e"], "1,-0.0,1.00e+05\n"),
])
def test_format_csv_formats(fmt, expected):
    assert format_csv(("a", "b", "c"), np.array([[1.5, -1e-9, 1e5]]), fmt) == "a,b,c\n" + expected


def test_format_csv_without_negative_zeros():
    rows = [[-1e-9, -0.0, -0.5, -1e-7, 0.0]]
    assert format_csv("abcde", rows, "%.6f", negative_zeros=False) == \
        "a,b,c,d,e\n0.000000,0.000000,-0.500000,0.000000,0.000000\n"
    assert format_csv("ab", [[-0.0, -3.0]], "%.3e", negative_zeros=False) == \
        "a,b\n0.000e+00,-3.000e+00\n"
    assert format_csv("ab", [[-0.0, -1e-30]], "%g", negative_zeros=False) == "a,b\n0,-1e-30\n"
    assert format_csv("ab", [[-1e-9, -1e-20]], "%8.3f", negative_zeros=False) == "a,b\n   0.000,   0.000\n"


def test_format_csv_matches_str_format_per_cell(rng):
    """The vectorised writer prints exactly what per-cell str.format printed, in many blocks."""
    a = np.concatenate([rng.normal(0, 1e3, (70_000, 3)), np.full((1, 3), np.nan),
                        np.array([[np.inf, -np.inf, -0.0]])])
    expected = "x,y,z\n" + "".join(",".join(f"{v:.9g}" for v in r) + "\n" for r in a)
    assert format_csv(("x", "y", "z"), a) == expected
    assert format_csv(("x", "y", "z"), (list(r) for r in a)) == expected  # any iterable


def test_format_csv_writes_text_cells_where_asked(tmp_path):
    rows = [(0.001, 41.96, "CUT"), (0.002, 452.0, "REVERSE")]
    text = format_csv(("t_s", "current_mA", "rotation"), rows, ["%.3f", "%.1f", "%s"])
    assert text == "t_s,current_mA,rotation\n0.001,42.0,CUT\n0.002,452.0,REVERSE\n"
    (tmp_path / "s.csv").write_text(text)
    t = read_table(tmp_path / "s.csv", text=("rotation",))
    assert list(t.extra["rotation"]) == ["CUT", "REVERSE"]
    with pytest.raises(ValueError, match="3 cells"):
        format_csv(("a", "b", "c"), [(1.0, "x")], ["%.1f", "%s", "%s"])


@pytest.mark.parametrize("fmt", ["{}", "{:.3}", "{:,.2f}", "%.3q", "{:-.3f}"])
def test_unsupported_formats_are_refused(fmt):
    with pytest.raises(ValueError, match="unsupported CSV number format"):
        format_csv(("a",), [[1.0]], fmt)


def test_format_csv_shapes():
    assert format_csv(("a", "b"), []) == "a,b\n"
    with pytest.raises(ValueError, match="2 formats for 3 columns"):
        format_csv(("a", "b", "c"), [[1, 2, 3]], ["%d", "%d"])


def test_write_csv_is_atomic_and_leaves_the_old_file_on_error(tmp_path):
    out = tmp_path / "out.csv"
    out.write_text("old\n")
    with pytest.raises(ValueError):
        write_csv(out, ("a",), [[1.0]], "{:zz}")
    with pytest.raises(ValueError):  # fails while formatting: the file is left as it was
        write_csv(out, ("a",), [[1.0]] * 70_000 + [[math.nan]], "%d")
    assert out.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]
    write_csv(out, ("a",), [[2.0]], "%d")
    assert out.read_text() == "a\n2\n"


def test_write_csv_to_stdout(capsys):
    write_csv("-", ("a", "b"), np.array([[1.0, 2.0]]), "%.1f")
    write_csv(None, ("c",), [[3.0]])
    assert capsys.readouterr().out == "a,b\n1.0,2.0\nc\n3\n"


def test_written_csv_reads_back_exactly(tmp_path, rng):
    a = rng.normal(0, 100, (1000, 6))
    out = tmp_path / "w.csv"
    write_csv(out, WRENCH, a, "%.17g")
    np.testing.assert_array_equal(read_table(out).wrenches(), a)
