"""One CSV reader for poses, joints, wrenches and run logs, unit-aware; one atomic CSV writer.

Headers use Mecademic names in mm and degrees (``x,y,z,alpha,beta,gamma``; ``j1..j6``) and ATI
names in N and N·m (``fx,fy,fz,tx,ty,tz``). A unit suffix overrides the default: ``x_m``,
``alpha_rad``, ``fx_N``, ``tz_Nmm`` (also written ``tz [Nmm]``, ``tz_N*mm``). Values come back
in SI. Columns the reader does not know are kept as text in :attr:`Table.extra`; a caller
that knows some of them (a run log's ``depth_mm``, ``rotation``) names them to
:func:`read_table` (``numbers=``, ``text=``) to have them checked and parsed with the rest.

Reading
-------
Files and standard input are UTF-8 (a BOM is dropped), with ``\\n`` or ``\\r\\n`` line ends;
blank lines and lines starting with ``#`` are skipped; the delimiter is a comma, or a semicolon
or tab when the header has no comma.

There are two paths to one result. The fast path hands the data lines to numpy's C parser
(:func:`numpy.loadtxt`) in one call and checks every value with array operations; a file with
text columns (a run log's ``rotation``, ``phase``, ``safety``) goes through it in one pass too,
as records whose text cells become a few distinct values and a code per row
(:meth:`Table.categories`). The reference path reads line by line with :mod:`csv` and
:func:`float`. The fast path only answers when it can vouch for the file (plain ASCII data lines
without quotes or control characters, every number a number numpy parses, every line with the
header's number of fields); otherwise, and to name the file, line and column of a bad cell, the
reference path runs. Both give the same values, line numbers and messages.

Plausibility bounds
-------------------
A cell beyond its quantity's bound (:data:`dentical.io.units.PLAUSIBLE_MAX_SI`, compared in SI
after the unit conversion) is refused with its line and column, as an input mistake, before it
can reach a solver:

========  ======================  =====================================================
length    \\|x\\| ≤ 1e3 m           the Meca500 reaches 0.33 m
angle     \\|a\\| ≤ 1e5 deg         as ``dentical.kinematics.api.MAX_ABS_JOINT_DEG``
force     \\|f\\| ≤ 1e5 N           a Mini40 measures up to 240 N
torque    \\|t\\| ≤ 1e4 N·m         a Mini40 measures a few N·m
time      \\|t\\| ≤ 1e10 s          317 years: a Unix time in s passes, one in ms does not
========  ======================  =====================================================

Writing
-------
:func:`write_csv` (and :func:`format_csv` for the text) formats a whole array with one
printf-style ``%`` per block of rows and writes it atomically.
"""

from __future__ import annotations

import codecs
import csv
import io
import math
import os
import re
import stat
import sys
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dentical.errors import InputError
from dentical.io.atomic import atomic_open
from dentical.io.units import DEFAULT_UNIT, PLAUSIBLE_MAX_SI, UNIT_FACTORS, UNIT_SYMBOL

POSE_COLUMNS = ("x", "y", "z", "alpha", "beta", "gamma")
JOINT_COLUMNS = ("j1", "j2", "j3", "j4", "j5", "j6")
#: joint columns of arms with more joints than the Meca500 (``--robot-model``)
MAX_JOINTS = 12
WRENCH_COLUMNS = ("fx", "fy", "fz", "tx", "ty", "tz")

#: column groups a caller can ask for
GROUPS: dict[str, tuple[str, ...]] = {
    "pose": POSE_COLUMNS,
    "joints": JOINT_COLUMNS,
    "wrench": WRENCH_COLUMNS,
}

#: canonical column -> physical quantity
QUANTITY: dict[str, str] = {
    **{c: "length" for c in POSE_COLUMNS[:3]},
    **{c: "angle" for c in POSE_COLUMNS[3:]},
    **{f"j{i}": "angle" for i in range(1, MAX_JOINTS + 1)},
    **{c: "force" for c in WRENCH_COLUMNS[:3]},
    **{c: "torque" for c in WRENCH_COLUMNS[3:]},
    "t": "time",
    "current": "current",  # motor current (plain ``current`` means mA)
}

#: accepted spellings -> canonical column
ALIASES: dict[str, str] = {
    **{c: c for c in QUANTITY},
    **{f"q{i}": f"j{i}" for i in range(1, MAX_JOINTS + 1)},
    **{f"theta{i}": f"j{i}" for i in range(1, MAX_JOINTS + 1)},
    "mx": "tx", "my": "ty", "mz": "tz",
    "time": "t", "timestamp": "t",
}

# "name", "name_unit", "name unit", "name [unit]" or "name (unit)"; a unit is letters with
# "·", ".", "*" (N·mm, N.mm, N*mm) or a micro sign (refused below, with a hint)
_HEADER_RE = re.compile(
    r"^\s*([A-Za-z][A-Za-z0-9]*?)\s*"
    r"(?:[_\s]\s*([A-Za-zµμ·.*]+)|\[\s*([^\]]+)\]|\(\s*([^)]+)\))?\s*$"
)
_DECIMAL_COMMA_RE = re.compile(r"[+-]?\d*,\d+(?:[eE][+-]?\d+)?")


@dataclass(frozen=True)
class Table:
    """Numeric columns of a CSV file, converted to SI.

    Attributes
    ----------
    source : str
        File name (``"<stdin>"`` for ``-``), used in messages.
    columns : dict of str to ndarray, shape (N,)
        Canonical column name (``"x"``, ``"j3"``, ``"tz"``...) to SI values.
    lines : ndarray of int, shape (N,)
        1-based line number in the file of each data row, for messages.
    units : dict of str to str
        Unit each known column was given in, as read from the header.
    extra : mapping of str to list of str
        Columns the reader does not interpret, as text (split out of the file on first use);
        :meth:`categories` gives one as its few distinct values and a code per row.
    numbers : dict of str to ndarray, shape (N,)
        The columns named in :func:`read_table`'s ``numbers``, by header, as written in the
        file (no unit conversion; ``nan`` cells are NaN). They stay in :attr:`extra` too.
    """

    source: str
    columns: dict[str, np.ndarray]
    lines: np.ndarray
    units: dict[str, str] = field(default_factory=dict)
    extra: Mapping[str, list[str]] = field(default_factory=dict)
    numbers: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.lines)

    def has(self, group: str) -> bool:
        """True if every column of ``group`` (``"pose"``, ``"joints"``, ``"wrench"``) exists."""
        return all(c in self.columns for c in GROUPS[group])

    def group(self, group: str) -> np.ndarray:
        """Stack a column group as an (N, 6) array in SI (m, rad, N, N·m)."""
        if not self.has(group):
            missing = [c for c in GROUPS[group] if c not in self.columns]
            raise InputError(f"{self.source}: missing column(s) {', '.join(missing)}")
        return np.column_stack([self.columns[c] for c in GROUPS[group]])

    def poses(self) -> np.ndarray:
        """(N, 6) poses ``[x, y, z, alpha, beta, gamma]`` in m and rad (mobile XYZ)."""
        return self.group("pose")

    def joints(self, n: int = 6) -> np.ndarray:
        """(N, n) joint angles ``j1..jn`` in rad (n = 6 for the Meca500)."""
        if n == 6:
            return self.group("joints")
        missing = [f"j{i}" for i in range(1, n + 1) if f"j{i}" not in self.columns]
        if missing:
            raise InputError(f"{self.source}: missing column(s) {', '.join(missing)} "
                             f"(an arm with {n} joints needs j1..j{n})")
        return np.column_stack([self.columns[f"j{i}"] for i in range(1, n + 1)])

    def wrenches(self) -> np.ndarray:
        """(N, 6) wrenches ``[fx, fy, fz, tx, ty, tz]`` in N and N·m."""
        return self.group("wrench")

    def where(self, i: int) -> str:
        """``"file: line L"`` for data row ``i`` (0-based), for messages."""
        return f"{self.source}: line {int(self.lines[i])}"

    def categories(self, header: str) -> tuple[tuple[str, ...], np.ndarray]:
        """A text column of :attr:`extra` as codes: a column of a few states, cheaply.

        Parameters
        ----------
        header : str
            A header of :attr:`extra` (``"rotation"``).

        Returns
        -------
        values : tuple of str
            The distinct (stripped) cells, sorted.
        codes : ndarray of int, shape (N,)
            Each row's index into ``values``: ``extra[header][i] == values[codes[i]]``.
        """
        if isinstance(self.extra, _LazyText):
            return self.extra.categories(header)
        return _categorize(self.extra[header])


class _LazyText(Mapping):
    """Text columns, split out of the data lines the first time one is looked at.

    The fast path parses only numbers; a run log's unknown columns are rarely read as text,
    so their text is not built unless asked for. Columns parsed already are given in ``ready``
    (lists of str) or ``coded`` (:meth:`Table.categories`, turned into lists when asked for)
    and do not trigger the split.
    """

    def __init__(self, names: Sequence[str], load: Callable[[], dict[str, list[str]]],
                 ready: Mapping[str, list[str]] | None = None,
                 coded: Mapping[str, tuple[tuple[str, ...], np.ndarray]] | None = None):
        self._names = tuple(names)
        self._load: Callable[[], dict[str, list[str]]] | None = load
        self._data: dict[str, list[str]] | None = None
        self._ready = dict(ready or {})
        self._coded = dict(coded or {})

    def _columns(self) -> dict[str, list[str]]:
        if self._data is None:
            assert self._load is not None
            self._data, self._load = self._load(), None
        return self._data

    def categories(self, key: str) -> tuple[tuple[str, ...], np.ndarray]:
        """See :meth:`Table.categories`."""
        if key in self._coded:
            return self._coded[key]
        return _categorize(self[key])

    def __getitem__(self, key: str) -> list[str]:
        if self._data is None:
            if key in self._ready:
                return self._ready[key]
            if key in self._coded:
                values, codes = self._coded[key]
                # one str object per distinct value, shared by the rows that hold it
                self._ready[key] = np.array(values, dtype=object)[codes].tolist()
                return self._ready[key]
        return self._columns()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __contains__(self, key: object) -> bool:
        return key in self._names

    def __repr__(self) -> str:
        return repr(self._columns())


def _categorize(cells: Sequence[str]) -> tuple[tuple[str, ...], np.ndarray]:
    """A text column as its distinct values (sorted) and each row's index into them."""
    values = tuple(sorted(set(cells)))
    index = {v: i for i, v in enumerate(values)}
    return values, np.fromiter((index[c] for c in cells), np.intp, len(cells))


def _coded_cells(cells: np.ndarray, words: np.ndarray) -> tuple[tuple[str, ...], np.ndarray]:
    """:func:`_categorize` of a column of ASCII bytes as numpy's parser cut it.

    ``cells`` (shape (N,)) and ``words`` (the same bytes as 64-bit words, shape (N, w)) may be
    views into numpy's records. A state column holds a handful of words in long runs: the rows
    where the cell changes are found by comparing whole words, and only the runs' cells are
    decoded.
    """
    n = len(cells)
    changes = np.ones(n, bool)
    np.not_equal(words[1:, 0], words[:-1, 0], out=changes[1:])
    for j in range(1, words.shape[1]):  # word by word: faster than any(axis=1) on (N, w)
        changes[1:] |= words[1:, j] != words[:-1, j]
    starts = np.flatnonzero(changes)
    raw, run_code = np.unique(cells[starts], return_inverse=True)
    texts = [b.decode("ascii").strip() for b in raw.tolist()]  # stripped, as every text cell
    values = tuple(sorted(set(texts)))
    code_of_raw = np.array([values.index(t) for t in texts], dtype=np.intp)
    return values, np.repeat(code_of_raw[run_code], np.diff(np.append(starts, n)))


def parse_header(name: str) -> tuple[str | None, str | None]:
    """Split a header into (canonical column, unit) or (None, None) if not a known quantity.

    Raises
    ------
    InputError
        A known column with a unit that does not fit its quantity (``x_deg``) or that is not
        a unit at all (``x_km``).
    """
    m = _HEADER_RE.match(name)
    if not m:
        return None, None
    base = m.group(1).lower()
    unit = next((u for u in m.group(2, 3, 4) if u), None)
    canon = ALIASES.get(base)
    if canon is None:
        # a whole header such as "alpha_rad" may also be a plain unknown column like "label"
        return None, None
    quantity = QUANTITY[canon]
    if unit is None:
        return canon, DEFAULT_UNIT[quantity]
    key = unit.lower().replace("·", "").replace(".", "").replace("*", "")
    if key not in UNIT_FACTORS[quantity]:
        known = ", ".join(UNIT_FACTORS[quantity])
        if any(key in units for units in UNIT_FACTORS.values()):
            raise InputError(
                f"column {name.strip()!r}: unit {unit!r} is not "
                f"{'an' if quantity[0] in 'aeiou' else 'a'} {quantity} unit (use one of {known})"
            )
        hint = "; write µ as u" if ("µ" in unit or "μ" in unit) else ""
        raise InputError(f"column {name.strip()!r}: unknown unit {unit!r} "
                         f"(known {quantity} units: {known}{hint})")
    return canon, key


# --------------------------------------------------------------------------------------------
# reading: the source


@dataclass
class _Source:
    name: str  # for messages
    data: bytes  # the file, without a UTF-8 BOM
    path: str | None = None  # a regular file numpy may read again by name
    stamp: tuple | None = None  # its (device, inode, size, mtime) when read


def _read_source(source: str | Path) -> _Source:
    if str(source) == "-":
        stream = sys.stdin
        buffer = getattr(stream, "buffer", None)
        raw = buffer.read() if buffer is not None else stream.read()
        if isinstance(raw, str):  # a text stream without bytes underneath (tests, IDEs)
            try:
                raw = raw.encode("utf-8", "surrogateescape")
            except UnicodeEncodeError:
                raise InputError("<stdin>: not UTF-8 text; send the CSV as UTF-8") from None
        return _Source("<stdin>", _strip_bom("<stdin>", raw))
    name = str(source)
    try:
        with open(source, "rb") as fh:
            st = os.fstat(fh.fileno())
            raw = fh.read()
    except FileNotFoundError:
        raise InputError(f"{name}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{name}: is a directory, expected a CSV file") from None
    except OSError as exc:
        raise InputError(f"{name}: cannot read ({exc.strerror})") from None
    if stat.S_ISDIR(st.st_mode):  # some systems open a directory without complaint
        raise InputError(f"{name}: is a directory, expected a CSV file")
    regular = stat.S_ISREG(st.st_mode)
    return _Source(name, _strip_bom(name, raw), path=name if regular else None,
                   stamp=_stamp(st) if regular else None)


def _stamp(st: os.stat_result) -> tuple:
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def _stamp_of(path: str) -> tuple | None:
    try:
        return _stamp(os.stat(path))
    except OSError:
        return None


def _strip_bom(name: str, raw: bytes) -> bytes:
    if raw.startswith(codecs.BOM_UTF8):
        return raw[len(codecs.BOM_UTF8):]
    if raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        raise InputError(f"{name}: UTF-16 text, expected UTF-8 (save the CSV as UTF-8)")
    return raw


def _decode(name: str, data: bytes) -> str:
    """The text of a UTF-8 file; one line naming the first bad byte otherwise."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise InputError(f"{name}: line {line}: not UTF-8 text (byte 0x{data[exc.start]:02x}: "
                         f"{exc.reason}); save the CSV as UTF-8") from None


def _delimiter(header_line: str) -> str:
    if "," in header_line:
        return ","
    return ";" if ";" in header_line else ("\t" if "\t" in header_line else ",")


# --------------------------------------------------------------------------------------------
# reading: the header, shared by both paths


@dataclass
class _Layout:
    header: list[str]  # stripped header cells
    canon_of: list[str | None]  # canonical column of each, None for an unknown one
    units: dict[str, str]  # canonical column -> unit key, in header order
    delimiter: str

    @property
    def numeric(self) -> list[int]:
        """0-based indices of the known (numeric) columns, in file order."""
        return [i for i, c in enumerate(self.canon_of) if c is not None]

    @property
    def extra_names(self) -> list[str]:
        return list(dict.fromkeys(h for h, c in zip(self.header, self.canon_of) if c is None and h))

    def factor(self, canon: str) -> float:
        return UNIT_FACTORS[QUANTITY[canon]][self.units[canon]]


def _layout(name: str, header_lineno: int, header_line: str, cells: list[str],
            delimiter: str, require: Sequence[str], one_of: Sequence[str]) -> _Layout:
    header = [h.strip() for h in cells]
    canon_of: list[str | None] = []
    units: dict[str, str] = {}
    for col, h in enumerate(header, start=1):
        try:
            canon, unit = parse_header(h)
        except InputError as exc:
            raise InputError(f"{name}: line {header_lineno}, column {col}: {exc}") from None
        if canon is not None:
            if canon in units:
                raise InputError(f"{name}: column {canon!r} appears twice in the header")
            units[canon] = unit
        canon_of.append(canon)

    if not units:
        hint = ""
        if len(header) == 1 and len(header_line.split()) > 1:
            hint = "; separate the columns with ',', ';' or a tab"
        raise InputError(
            f"{name}: no known columns in header {header_line.strip()!r} "
            f"(expected e.g. {','.join(POSE_COLUMNS)} or {','.join(JOINT_COLUMNS)}{hint})"
        )
    for g in require:
        missing = [c for c in GROUPS[g] if c not in units]
        if missing:
            raise InputError(
                f"{name}: missing column(s) {', '.join(missing)} (need {','.join(GROUPS[g])})"
            )
    if one_of and not any(all(c in units for c in GROUPS[g]) for g in one_of):
        wanted = " or ".join(",".join(GROUPS[g]) for g in one_of)
        raise InputError(f"{name}: header {header_line.strip()!r} lacks the columns {wanted}")
    return _Layout(header, canon_of, units, delimiter)


def _check_named(name: str, layout: _Layout, numbers: Sequence[str],
                 text: Sequence[str]) -> None:
    """Refuse a header without the uninterpreted columns a caller named (read_table)."""
    have = set(layout.extra_names)
    named = list(dict.fromkeys((*numbers, *text)))
    missing = [c for c in named if c not in have]
    if missing:
        raise InputError(f"{name}: missing column(s) {', '.join(missing)}")
    for c in named:
        if layout.header.count(c) > 1:
            raise InputError(f"{name}: column {c!r} appears twice in the header")


def _too_few_rows(name: str, n: int, min_rows: int) -> InputError:
    return InputError(f"{name}: {n} data row(s), need at least {min_rows}")


def _bad_value(name: str, lineno: int, col: int, h: str, canon: str, unit: str,
               v: float, v_si: float) -> str | None:
    """The message for a parsed cell that is not finite or not plausible, else None."""
    if not math.isfinite(v):
        return f"{name}: line {lineno}, column {col} ({h}): value {v:g} is not finite"
    quantity = QUANTITY[canon]
    bound = PLAUSIBLE_MAX_SI[quantity]
    if abs(v_si) <= bound:
        return None
    sym = UNIT_SYMBOL[unit]
    limit = bound / UNIT_FACTORS[quantity][unit]
    where = f"column {col}" if h == canon else f"column {col}, {h}"
    if canon.startswith("j"):  # the style of dentical.kinematics.api.check_joint_magnitudes
        return (f"{name}: line {lineno}: {canon} = {v:g} {sym} is not a plausible joint angle "
                f"({where}; |q| ≤ {limit:g} {sym}; joints are in degrees, or suffixed _rad)")
    return (f"{name}: line {lineno}: {canon} = {v:g} {sym} is not a plausible {quantity} "
            f"({where}; |{canon}| ≤ {limit:g} {sym})")


# --------------------------------------------------------------------------------------------
# reading


def read_table(
    source: str | Path,
    *,
    require: Sequence[str] = (),
    one_of: Sequence[str] = (),
    min_rows: int = 1,
    numbers: Sequence[str] = (),
    text: Sequence[str] = (),
) -> Table:
    """Read a CSV of poses, joints, wrenches and/or a run log into SI arrays.

    Blank lines and lines starting with ``#`` are skipped. The delimiter is a comma (a
    semicolon or tab is detected when the header has no comma).

    Parameters
    ----------
    source : str or Path
        File name, or ``"-"`` for standard input (the same encoding rules).
    require : sequence of str
        Column groups that must all be present (``"pose"``, ``"joints"``, ``"wrench"``).
    one_of : sequence of str
        Column groups of which at least one must be present.
    min_rows : int
        Fewest data rows accepted.
    numbers : sequence of str
        Headers of columns the reader does not interpret (``depth_mm``, ``rpm``) that must be
        present and hold numbers in every row: parsed into :attr:`Table.numbers` as written,
        without unit conversion. ``nan`` and ``inf`` are numbers here; the caller judges them.
    text : sequence of str
        Headers of such columns that must be present, read as text (:attr:`Table.extra`)
        at once (faster than the first look-up of a lazily split column).

    Raises
    ------
    InputError
        With the file, line and column of the first problem, or the missing columns named.
    """
    src = _read_source(source)
    decoded = None if src.data.isascii() else _decode(src.name, src.data)  # refuses non-UTF-8
    numbers, text = tuple(numbers), tuple(text)
    head = _find_header(src.data, decoded)
    if head is not None:
        lineno, header_line, body_at, body_chars = head
        delimiter = _delimiter(header_line)
        spans = '"' in header_line and len(list(csv.reader([header_line, "0"],
                                                           delimiter=delimiter))) != 2
        if not spans:  # (a quote left open in the header swallows the next lines)
            cells = next(csv.reader([header_line], delimiter=delimiter))
            layout = _layout(src.name, lineno, header_line, cells, delimiter, require, one_of)
            _check_named(src.name, layout, numbers, text)
            ascii_body = decoded is None or len(decoded) - body_chars == len(src.data) - body_at
            if ascii_body:
                table = _read_fast(src, layout, lineno, body_at, min_rows, numbers, text)
                if table is not None:
                    return table
    if decoded is None:
        decoded = src.data.decode("ascii")
    return _read_reference(src.name, decoded, require, one_of, min_rows, numbers, text)


def _find_header(data: bytes, text: str | None) -> tuple[int, str, int, int] | None:
    """The header: (1-based line, its text, byte and character offsets of the next line).

    None if the file has no line that is neither blank nor a comment. Only the beginning of
    a long file is split into lines.
    """
    total = len(data) if text is None else len(text)
    n = 1 << 16
    while True:
        complete = n >= total
        prefix = data[:n].decode("ascii") if text is None else text[:n]
        pos = 0
        for k, line in enumerate(prefix.splitlines(keepends=True), start=1):
            end = pos + len(line)
            if not complete and end >= len(prefix):
                break  # the line may go on past the prefix (or its "\r" be followed by "\n")
            if line.strip() and not line.lstrip().startswith("#"):
                body_at = end if text is None else len(text[:end].encode("utf-8"))
                return k, line.splitlines()[0], body_at, end
            pos = end
        if complete:
            return None
        n *= 4


#: bytes that keep a data line off the fast path: quotes (the csv module's to read), line
#: separators of str.splitlines, NUL, and the separators \x1c..\x1f that numpy strips around a
#: number while float() refuses them; a '#' may only start a line (a comment), a CR only end one
_NOT_FAST = bytes([34, 0, 0x0B, 0x0C, 0x1C, 0x1D, 0x1E, 0x1F])
#: what bytes.translate deletes to leave line ends, '#' and the bytes above: one pass
_ORDINARY = bytes(sorted(set(range(256)) - set(_NOT_FAST) - {10, 13, ord("#")}))


def _read_fast(src: _Source, layout: _Layout, header_lineno: int, body_at: int,
               min_rows: int, numbers: Sequence[str] = (),
               text: Sequence[str] = ()) -> Table | None:
    """The table through numpy's parser, or None when only the reference path can tell.

    The data lines (``src.data[body_at:]``) are ASCII.
    """
    data = src.data
    end = len(data)
    while end > body_at and data[end - 1] in b"\r\n":
        end -= 1  # trailing line ends (blank lines after the data)
    if end == body_at:
        return None  # no data rows: the reference path says so, cheaply
    # what is left of the data lines once ordinary bytes are deleted: "\n" (one per line),
    # "\r", "#" and the bytes of _NOT_FAST
    rest = data.translate(None, _ORDINARY)
    rest = rest[len(data[:body_at].translate(None, _ORDINARY)):len(rest) - (len(data) - end)]
    if rest.translate(None, b"\n\r#"):
        return None  # a byte of _NOT_FAST
    if b"\r" in rest and rest.count(b"\r") != data.count(b"\r\n", body_at, end):
        return None  # a lone CR ends a line for the reference reader only
    comments = b"#" in rest
    n_lines = rest.count(b"\n") + 1

    ncols = len(layout.header)
    numeric = layout.numeric
    lt = _LineTable(data, body_at, end) if comments else None
    parse_from: bytes | str
    if lt is not None:
        if not lt.comments_start_lines() or not len(lt.data_lines()):
            return None  # a '#' inside a line (a cell the reference path must name), or no data
        parse_from = lt.without_comments()
    elif (src.path is not None and data.count(b"\n", 0, body_at) == header_lineno
          and data.count(b"\r", 0, body_at) == data.count(b"\r\n", 0, body_at)):
        parse_from = src.path  # numpy reads a named file faster than a buffer
    else:
        parse_from = data[body_at:end]

    kinds = _kinds(data, body_at, end, layout, numbers, text)
    got = _parse(parse_from, layout, header_lineno, kinds, numbers)
    if isinstance(parse_from, str) and _stamp_of(parse_from) != src.stamp:
        # the file changed while numpy read it again (a log still being written): what was
        # read first is the file
        got = _parse(data[body_at:end], layout, header_lineno, kinds, numbers)
    if got is None:
        return None
    a, every = got.known, got.every
    if not got.fields_checked:  # the known columns alone: check every line's field count
        lt = lt or _LineTable(data, body_at, end)
        if not lt.fields_are(layout.delimiter, ncols):
            return None

    n = len(a)
    if n == 0:
        return None
    if lt is None and n != n_lines:
        lt = _LineTable(data, body_at, end)  # blank lines among the data: find the rows' lines
    if lt is None:
        lines = np.arange(header_lineno + 1, header_lineno + 1 + n)
    else:
        rows = lt.data_lines()
        if len(rows) != n:
            return None
        lines = rows + (header_lineno + 1)
    if n < min_rows:
        raise _too_few_rows(src.name, n, min_rows)

    canon = [layout.canon_of[i] for i in numeric]
    factors = np.array([layout.factor(c) for c in canon])
    bounds = np.array([PLAUSIBLE_MAX_SI[QUANTITY[c]] for c in canon])
    si = np.multiply(a.T, factors[:, None])  # (k, N), one contiguous row per column
    # |cell| ≤ bound for every cell of a row iff its extremes are within (a nan fails both)
    if not (np.all(si.min(axis=1) >= -bounds) and np.all(si.max(axis=1) <= bounds)):
        ok = np.abs(si) <= bounds[:, None]  # the reference's test, cell by cell
        if not ok.all():
            r = int(np.argmax(~ok.all(axis=0)))
            j = int(np.argmax(~ok[:, r]))
            i = numeric[j]
            msg = _bad_value(src.name, int(lines[r]), i + 1, layout.header[i], canon[j],
                             layout.units[canon[j]], float(a[r, j]), float(si[j, r]))
            if msg is None:  # cannot happen: the same comparison, one cell at a time
                return None
            raise InputError(msg)

    nums, ready = got.numbers or {}, {}
    rest_numbers = () if got.numbers is not None else numbers
    rest_text = [h for h in text if h not in got.coded]
    if rest_numbers or rest_text:
        body = parse_from if isinstance(parse_from, bytes) else data[body_at:end]
        named = _named_fast(body, layout, n, every, rest_numbers, rest_text)
        if named is None:
            return None  # a named column numpy cannot vouch for: the reference path names it
        nums, ready = {**nums, **named[0]}, named[1]

    extra_names = layout.extra_names
    extra: Mapping[str, list[str]] = {}
    if extra_names:
        extra = _LazyText(extra_names, lambda: _text_columns(data[body_at:end], layout, n),
                          ready, got.coded)
    return Table(source=src.name, columns={c: si[j] for j, c in enumerate(canon)},
                 lines=lines, units=dict(layout.units), extra=extra, numbers=nums)


def _named_fast(body: bytes, layout: _Layout, n: int, every: np.ndarray | None,
                numbers: Sequence[str], text: Sequence[str],
                ) -> tuple[dict[str, np.ndarray], dict[str, list[str]]] | None:
    """The columns named in ``numbers`` and ``text`` through numpy's parser (data lines
    ``body`` without comments), or None if a cell of ``numbers`` is not a number it parses.

    ``every`` holds every column when all of them were numbers already.
    """
    def index(h: str) -> int:
        return layout.header.index(h)  # the first of repeated names, as _text_columns keeps

    nums: dict[str, np.ndarray] = {}
    if numbers:
        idx = [index(h) for h in numbers]
        if every is not None:
            got = every[:, idx]
        else:
            got = _loadtxt(body, layout.delimiter, 0, idx)
            if got is None or len(got) != n:
                return None
        nums = {h: np.ascontiguousarray(got[:, j]) for j, h in enumerate(numbers)}
    ready: dict[str, list[str]] = {}
    if text:
        idx = [index(h) for h in text]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                cells = np.loadtxt(io.BytesIO(body), dtype=str, delimiter=layout.delimiter,
                                   comments=None, quotechar=None, usecols=idx, ndmin=2,
                                   encoding="utf-8")
        except (ValueError, UnicodeError):
            cells = None
        if cells is not None and len(cells) == n:
            # stripped, as the reference path's cells are
            ready = {h: np.char.strip(cells[:, j]).tolist() for j, h in enumerate(text)}
    return nums, ready


@dataclass
class _Parsed:
    """What one pass of numpy's parser over the data lines gave."""

    known: np.ndarray  # (N, k) the known columns, in file order
    fields_checked: bool  # numpy saw every line with the header's number of fields
    every: np.ndarray | None = None  # (N, ncols) every column, when all are numbers
    numbers: dict[str, np.ndarray] | None = None  # read_table's ``numbers``, when parsed too
    #: text columns (unique headers) as :meth:`Table.categories`
    coded: dict[str, tuple[tuple[str, ...], np.ndarray]] = field(default_factory=dict)


#: bytes kept of a text cell numpy cuts out, tried in turn (multiples of 8: cells compare as
#: 64-bit words): a state (``stop:workspace``) fits the first, narrow enough to cost little;
#: a cell that fills the last sends the file to the number-only parse
_CELL_BYTES = (16, 64)


def _kinds(data: bytes, body_at: int, end: int, layout: _Layout, numbers: Sequence[str],
           text: Sequence[str]) -> list[str] | None:
    """How numpy should parse each column: ``"f"`` a number, ``"S"`` text to keep, ``"-"``
    text to skip. None when no column is text to keep (every column is parsed as a number
    then) or the first data line does not fit the header.

    The known and ``numbers`` columns are numbers. Another column (with a name of its own) is
    kept if named in ``text`` or if its cell in the first data line is not a number (a state);
    the others are only counted, their text split out of the lines if ever asked for.
    """
    pos = body_at
    while True:  # the first data line (the fast path's comments start a line)
        stop = data.find(b"\n", pos, end)
        line = data[pos:end if stop < 0 else stop]
        if line.strip() and not line.startswith(b"#"):
            break
        if stop < 0:
            return None
        pos = stop + 1
    cells = line.decode("ascii").split(layout.delimiter)
    header = layout.header
    if len(cells) != len(header):
        return None
    kinds = []
    for h, canon, cell in zip(header, layout.canon_of, cells):
        kind = "f" if canon is not None or h in numbers else "-"
        if kind == "-" and h and header.count(h) == 1:  # repeated names share one list
            try:
                float(cell)
            except ValueError:
                kind = "S"
            if h in text:
                kind = "S"
        kinds.append(kind)
    return kinds if "S" in kinds else None


def _parse(source: bytes | str, layout: _Layout, skip: int, kinds: list[str] | None,
           numbers: Sequence[str]) -> _Parsed | None:
    """The data lines through numpy's parser, in one pass when ``kinds`` says which columns
    are text; None if that pass and the number-only one both fail."""
    if kinds is not None:
        for cell_bytes in _CELL_BYTES:
            try:
                got = _records(source, layout, skip, kinds, numbers, cell_bytes)
            except _CutShort:
                continue
            if got is not None:
                return got
            break
    return _numbers(source, layout, skip)


class _CutShort(Exception):
    """A text cell as long as its field in numpy's records: perhaps cut short."""


def _records(source: bytes | str, layout: _Layout, skip: int, kinds: list[str],
             numbers: Sequence[str], cell_bytes: int) -> _Parsed | None:
    """Every column in one pass, as records: the known columns' numbers first, then
    ``numbers``, the kept text cells (``cell_bytes`` each) and one byte of each skipped cell.

    numpy checks each line's number of fields. None if a cell does not parse as its kind;
    :class:`_CutShort` if a kept text cell fills its field.
    """
    header, numeric = layout.header, layout.numeric
    floats = [*numeric, *(header.index(h) for h in numbers)]
    texts = [i for i, k in enumerate(kinds) if k == "S"]
    skipped = [i for i, k in enumerate(kinds) if k == "-"]
    offset = {i: 8 * j for j, i in enumerate(floats)}
    at = 8 * len(floats)
    offset.update({i: at + cell_bytes * j for j, i in enumerate(texts)})
    at += cell_bytes * len(texts)
    offset.update({i: at + j for j, i in enumerate(skipped)})
    width = -(-(at + len(skipped)) // 8) * 8  # whole 64-bit words: the views below
    size = {"f": "f8", "S": f"S{cell_bytes}", "-": "S1"}
    dtype = np.dtype({"names": [f"c{i}" for i in range(len(header))],
                      "formats": [size[k] for k in kinds],
                      "offsets": [offset[i] for i in range(len(header))], "itemsize": width})
    rec = _loadtxt(source, layout.delimiter, skip, None, dtype)
    if rec is None:
        return None
    rec = rec.reshape(-1)  # ndmin=2 keeps a structured array 1-D; a lone row comes as (1,)
    n = len(rec)
    values = rec.view(np.float64).reshape(n, width // 8)
    raw = rec.view(np.uint8).reshape(n, width)
    words = rec.view(np.uint64).reshape(n, width // 8)
    coded = {}
    for i in texts:
        if raw[:, offset[i] + cell_bytes - 1].any():
            raise _CutShort
        w = offset[i] // 8
        coded[header[i]] = _coded_cells(rec[f"c{i}"], words[:, w:w + cell_bytes // 8])
    k = len(numeric)
    return _Parsed(known=values[:, :k], fields_checked=True,
                   numbers={h: values[:, k + j].copy() for j, h in enumerate(numbers)},
                   coded=coded)


def _numbers(source: bytes | str, layout: _Layout, skip: int) -> _Parsed | None:
    """Every column if all are numbers, else the known columns alone; None if neither parses.

    In the second case the caller checks the lines' field counts, which numpy does not.
    """
    ncols, numeric = len(layout.header), layout.numeric
    a = _loadtxt(source, layout.delimiter, skip, None)
    if a is not None and a.shape[1] == ncols:
        return _Parsed(known=a[:, numeric] if len(numeric) < ncols else a, fields_checked=True,
                       every=a)
    if len(numeric) == ncols:
        return None
    a = _loadtxt(source, layout.delimiter, skip, numeric)
    return None if a is None else _Parsed(known=a, fields_checked=False)


def _loadtxt(source: bytes | str, delimiter: str, skip: int, usecols: list[int] | None,
             dtype: np.dtype | type = float) -> np.ndarray | None:
    """numpy's C parser on the data lines (a named file is read past its header)."""
    named = isinstance(source, str)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data"
            return np.loadtxt(
                source if named else io.BytesIO(source), dtype=dtype, delimiter=delimiter,
                comments=None, quotechar=None, usecols=usecols, ndmin=2,
                skiprows=skip if named else 0, encoding="utf-8",  # a BOM is in a skipped line
            )
    except (ValueError, UnicodeError, OSError):
        return None


class _LineTable:
    """Where each data line starts and ends (``data[start:end]``, ASCII), with array operations."""

    def __init__(self, data: bytes, start: int, end: int):
        self.b = np.frombuffer(data, np.uint8, count=end - start, offset=start)
        nl = np.flatnonzero(self.b == 10)
        self.starts = np.concatenate(([0], nl + 1))
        self.ends = np.concatenate((nl, [len(self.b)]))  # exclusive, before "\n"
        length = self.ends - self.starts
        cr = np.zeros(len(length), bool)
        cr[length > 0] = self.b[self.ends[length > 0] - 1] == 13
        self.length = length
        self.blank = (length - cr) == 0
        first = np.full(len(length), -1)
        first[~self.blank] = self.b[self.starts[~self.blank]]
        self.comment = first == ord("#")

    def comments_start_lines(self) -> bool:
        """True if every '#' is in a line that starts with '#' (a comment line)."""
        hashes = np.flatnonzero(self.b == ord("#"))
        line = np.searchsorted(self.starts, hashes, side="right") - 1
        return bool(self.comment[line].all())

    def without_comments(self) -> bytes:
        keep = np.repeat(~self.comment, self.length + 1)[: len(self.b)]
        return self.b[keep].tobytes()

    def data_lines(self) -> np.ndarray:
        """0-based indices of the lines that hold data (not blank, not comments)."""
        return np.flatnonzero(~(self.blank | self.comment))

    def fields_are(self, delimiter: str, ncols: int) -> bool:
        """True if every data line has ``ncols`` fields."""
        rows = self.data_lines()
        d = np.flatnonzero(self.b == ord(delimiter))
        count = np.searchsorted(d, self.ends[rows]) - np.searchsorted(d, self.starts[rows])
        return bool(np.all(count == ncols - 1))


def _text_columns(body: bytes, layout: _Layout, n: int) -> dict[str, list[str]]:
    """The unknown columns as stripped text, as the reference path builds them."""
    rows = [ln.split(layout.delimiter) for ln in body.decode("ascii").splitlines()
            if ln.strip() and not ln.lstrip().startswith("#")]
    assert len(rows) == n
    wanted = [(i, h) for i, (h, c) in enumerate(zip(layout.header, layout.canon_of))
              if c is None and h]
    extra: dict[str, list[str]] = {h: [] for _, h in wanted}
    if len(extra) == len(wanted):
        for i, h in wanted:
            extra[h] = [r[i].strip() for r in rows]
    else:  # repeated names share one list, row by row
        for r in rows:
            for i, h in wanted:
                extra[h].append(r[i].strip())
    return extra


def _read_reference(name: str, text: str, require: Sequence[str], one_of: Sequence[str],
                    min_rows: int, numbers: Sequence[str] = (),
                    text_columns: Sequence[str] = ()) -> Table:
    """The line-by-line reader: the reference for values, line numbers and every message."""
    records = [
        (lineno, line)
        for lineno, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not records:
        raise InputError(f"{name}: empty file, expected a header line and data rows")
    header_line = records[0][1]
    delimiter = _delimiter(header_line)
    reader = csv.reader([r[1] for r in records], delimiter=delimiter)
    layout = _layout(name, records[0][0], header_line, next(reader), delimiter, require, one_of)
    _check_named(name, layout, numbers, text_columns)
    header, canon_of = layout.header, layout.canon_of

    data = list(reader)
    if len(data) < min_rows:
        raise _too_few_rows(name, len(data), min_rows)
    values = {c: np.empty(len(data)) for c in layout.units}
    extra: dict[str, list[str]] = {h: [] for h, c in zip(header, canon_of) if c is None and h}
    factors = {c: layout.factor(c) for c in layout.units}
    for i, row in enumerate(data):
        lineno = records[i + 1][0]
        if len(row) != len(header):
            raise InputError(
                f"{name}: line {lineno}: {len(row)} field(s), the header has {len(header)}"
                + _fields_hint(records[i + 1][1], delimiter, len(row), len(header))
            )
        for col, (h, canon, cell) in enumerate(zip(header, canon_of, row), start=1):
            if canon is None:
                if h:
                    extra[h].append(cell.strip())
                continue
            try:
                v = float(cell)
            except ValueError:
                raise InputError(
                    f"{name}: line {lineno}, column {col} ({h}): {cell.strip()!r} is not a number"
                    + _number_hint(cell)
                ) from None
            v_si = v * factors[canon]
            msg = _bad_value(name, lineno, col, h, canon, layout.units[canon], v, v_si)
            if msg:
                raise InputError(msg)
            values[canon][i] = v_si
    lines = np.array([r[0] for r in records[1:]], dtype=int)
    nums = {h: _named_numbers(name, lines, header.index(h) + 1, h, extra[h]) for h in numbers}
    return Table(source=name, columns=values, lines=lines, units=dict(layout.units), extra=extra,
                 numbers=nums)


def _named_numbers(name: str, lines: np.ndarray, col: int, h: str,
                   cells: list[str]) -> np.ndarray:
    """A column named in ``read_table(numbers=...)`` as floats; the first bad cell named."""
    out = np.empty(len(cells))
    for i, cell in enumerate(cells):
        try:
            out[i] = float(cell)
        except ValueError:
            raise InputError(f"{name}: line {int(lines[i])}, column {col} ({h}): {cell!r} is "
                             "not a number" + _number_hint(cell)) from None
    return out


def _number_hint(cell: str) -> str:
    if _DECIMAL_COMMA_RE.fullmatch(cell.strip()):
        return ("; a decimal comma? write 1.5, not 1,5 (export the CSV with '.' as the decimal "
                "separator)")
    return ""


def _fields_hint(line: str, delimiter: str, n: int, expected: int) -> str:
    others = [d for d in (",", ";", "\t") if d != delimiter and d in line]
    if n < expected and others:
        shown = {"\t": "tabs"}.get(others[0], repr(others[0]))
        return f" (the header is separated by {delimiter!r}, this line by {shown})"
    return ""


# --------------------------------------------------------------------------------------------
# writing

_PRINTF_RE = re.compile(r"%[-+ #0]*\d*(?:\.\d+)?[eEfFgGd]")
_FORMAT_RE = re.compile(r"\{:([+ ]?#?0?\d*(?:\.\d+)?[eEfFgG])\}")
# the sign of a cell printed as a negative zero ("-0", "-0.000", "-0.00e+00"), at the start of
# a cell or after its padding
_ZERO = r"(?=(?:0+\.?0*|\.0+)(?:[eE][+-]?\d+)?(?:[,\n]|$))"
_NEGATIVE_ZERO_RE = re.compile(r"(?<![^,\n])-" + _ZERO)
_PADDED_NEGATIVE_ZERO_RE = re.compile(r"(?<= )-" + _ZERO)


def _printf(spec: str) -> str:
    """A printf-style conversion from ``"%.6f"`` or the equivalent ``"{:.6f}"``."""
    if _PRINTF_RE.fullmatch(spec):
        return spec
    m = _FORMAT_RE.fullmatch(spec)
    if m:
        return "%" + m.group(1)
    raise ValueError(f"unsupported CSV number format {spec!r} (use e.g. '%.6f' or '%.9g')")


def _csv_chunks(header: Sequence[str], rows: Iterable[Sequence] | np.ndarray,
                fmt: str | Sequence[str], negative_zeros: bool) -> Iterator[str]:
    specs = [fmt] * len(header) if isinstance(fmt, str) else list(fmt)
    specs = [f if f == "%s" else _printf(f) for f in specs]
    if len(specs) != len(header):
        raise ValueError(f"{len(specs)} formats for {len(header)} columns")
    text_cells = "%s" in specs
    if text_cells:  # mixed rows: numbers and names (a state), kept as they are
        rows = [tuple(r) for r in rows]
        if any(len(r) != len(specs) for r in rows):
            raise ValueError(f"CSV rows must have {len(specs)} cells each")
    else:
        if not isinstance(rows, np.ndarray) and not isinstance(rows, Sequence):
            rows = list(rows)
        rows = np.asarray(rows, dtype=float)
        if rows.size == 0:
            rows = rows.reshape(0, len(header))
        if rows.ndim != 2 or rows.shape[1] != len(specs):
            raise ValueError(f"CSV rows must be a 2-D array of {len(specs)} columns, "
                             f"got shape {rows.shape}")
    yield ",".join(header) + "\n"
    line = ",".join(specs) + "\n"
    step = max(1, 65536 // max(1, len(specs)))
    for i in range(0, len(rows), step):
        block = rows[i:i + step]
        flat = [v for r in block for v in r] if text_cells else block.ravel().tolist()
        text = (line * len(block)) % tuple(flat)
        if not negative_zeros:
            text = _PADDED_NEGATIVE_ZERO_RE.sub(" ", _NEGATIVE_ZERO_RE.sub("", text))
        yield text


def format_csv(header: Sequence[str], rows: Iterable[Sequence] | np.ndarray,
               fmt: str | Sequence[str] = "%.9g", *, negative_zeros: bool = True) -> str:
    """Rows of numbers (and, with ``"%s"`` formats, text cells) as CSV text with a header line.

    Parameters
    ----------
    header : sequence of str
        Column names, written as they are.
    rows : array_like, shape (N, k), or sequence of N rows of k cells
        The numbers; rows may mix in text cells (names such as a state, without commas or
        quotes) where ``fmt`` says ``"%s"``.
    fmt : str or sequence of str
        One printf-style format (``"%.6f"``; ``"{:.6f}"`` is also understood) for every
        column, or one per column.
    negative_zeros : bool
        False to print a cell that rounds to zero without its minus sign (``0.000``, not
        ``-0.000``).
    """
    return "".join(_csv_chunks(header, rows, fmt, negative_zeros))


def write_csv(
    path: str | Path | None,
    header: Sequence[str],
    rows: Iterable[Sequence[float]] | np.ndarray,
    fmt: str | Sequence[str] = "%.9g",
    *,
    negative_zeros: bool = True,
) -> None:
    """Write CSV atomically to ``path``, or to standard output if ``path`` is None or ``-``.

    The arguments are those of :func:`format_csv`; the text is formatted and written in
    blocks of rows.
    """
    chunks = _csv_chunks(header, rows, fmt, negative_zeros)
    if path is None or str(path) == "-":
        for chunk in chunks:
            sys.stdout.write(chunk)
        return
    first = next(chunks)  # bad arguments raise before the file is touched
    with atomic_open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(first)
        for chunk in chunks:
            fh.write(chunk)


class CsvStream:
    """A CSV file written row by row as it happens (a run log), flushed as it goes.

    Unlike :func:`write_csv`, which writes a finished table atomically, a stream writes into
    the file itself so that what was logged survives a crash or a safety stop: rows are
    buffered and written every ``flush_rows`` rows, and :meth:`close` (also on an exception,
    as a context manager) writes the rest and syncs the file to disk.

    Parameters
    ----------
    path : str or Path
        The file (created or truncated).
    header : sequence of str
        Column names, with their units (``t_s``, ``j1_deg``, ``fx_N``...), so that
        :func:`read_table` reads the log back.
    formats : sequence of str
        One printf conversion per column: ``"%.6f"`` for numbers, ``"%s"`` for text cells.
    flush_rows : int
        Rows buffered between writes (at 1 kHz, 100 rows: the log is never more than 0.1 s
        behind).
    """

    def __init__(self, path: str | Path, header: Sequence[str], formats: Sequence[str],
                 flush_rows: int = 100):
        if len(header) != len(formats):
            raise ValueError(f"{len(formats)} formats for {len(header)} columns")
        specs = [f if f == "%s" else _printf(f) for f in formats]
        self._line = ",".join(specs) + "\n"
        self._rows: list[tuple] = []
        self._flush_rows = max(1, int(flush_rows))
        self.path = str(path)
        self.rows_written = 0
        self._fh = open(path, "w", encoding="utf-8", newline="")  # noqa: SIM115 - closed in close()
        self._fh.write(",".join(header) + "\n")
        self._fh.flush()

    def append(self, row: tuple) -> None:
        """Add one row (a tuple of numbers and strings, in column order)."""
        self._rows.append(row)
        if len(self._rows) >= self._flush_rows:
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows and hand them to the operating system."""
        if self._rows:
            n = len(self._rows)
            self._fh.write((self._line * n) % tuple(v for r in self._rows for v in r))
            self._rows.clear()
            self.rows_written += n
        self._fh.flush()

    def close(self) -> None:
        """Write what is left, sync it to disk and close (idempotent)."""
        if self._fh.closed:
            return
        try:
            self.flush()
            os.fsync(self._fh.fileno())
        finally:
            self._fh.close()

    def __enter__(self) -> CsvStream:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
