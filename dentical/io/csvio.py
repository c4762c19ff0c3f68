"""One CSV reader for poses, joints and wrenches, unit-aware; one atomic CSV writer.

Headers use Mecademic names in mm and degrees (``x,y,z,alpha,beta,gamma``; ``j1..j6``) and ATI
names in N and N·m (``fx,fy,fz,tx,ty,tz``). A unit suffix overrides the default: ``x_m``,
``alpha_rad``, ``fx_N``, ``tz_Nmm`` (also written ``tz [Nmm]``). Values come back in SI.
Columns the reader does not know are kept as text in :attr:`Table.extra`.
"""

from __future__ import annotations

import csv
import io
import math
import re
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dentical.errors import InputError
from dentical.io.atomic import atomic_open
from dentical.io.units import DEFAULT_UNIT, UNIT_FACTORS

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
}

#: accepted spellings -> canonical column
ALIASES: dict[str, str] = {
    **{c: c for c in QUANTITY},
    **{f"q{i}": f"j{i}" for i in range(1, MAX_JOINTS + 1)},
    **{f"theta{i}": f"j{i}" for i in range(1, MAX_JOINTS + 1)},
    "mx": "tx", "my": "ty", "mz": "tz",
    "time": "t", "timestamp": "t",
}

# "name", "name_unit", "name unit", "name [unit]" or "name (unit)"
_HEADER_RE = re.compile(
    r"^\s*([A-Za-z][A-Za-z0-9]*?)\s*"
    r"(?:[_\s]\s*([A-Za-z·.]+)|\[\s*([^\]]+)\]|\(\s*([^)]+)\))?\s*$"
)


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
    extra : dict of str to list of str
        Columns the reader does not interpret, as text.
    """

    source: str
    columns: dict[str, np.ndarray]
    lines: np.ndarray
    units: dict[str, str] = field(default_factory=dict)
    extra: dict[str, list[str]] = field(default_factory=dict)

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


def parse_header(name: str) -> tuple[str | None, str | None]:
    """Split a header into (canonical column, unit) or (None, None) if not a known quantity.

    Raises
    ------
    InputError
        A known column with a unit that does not fit its quantity (``x_deg``).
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
        raise InputError(
            f"column {name.strip()!r}: unit {unit!r} is not {'an' if quantity[0] in 'aeiou' else 'a'} "
            f"{quantity} unit (use one of {known})"
        )
    return canon, key


def _open_text(source: str | Path) -> tuple[str, str]:
    if str(source) == "-":
        return "<stdin>", sys.stdin.read()
    path = Path(source)
    try:
        return str(source), path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"{source}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{source}: is a directory, expected a CSV file") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{source}: not a text file ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise InputError(f"{source}: cannot read ({exc.strerror})") from None


def read_table(
    source: str | Path,
    *,
    require: Sequence[str] = (),
    one_of: Sequence[str] = (),
    min_rows: int = 1,
) -> Table:
    """Read a CSV of poses, joints and/or wrenches into SI arrays.

    Blank lines and lines starting with ``#`` are skipped. The delimiter is a comma (a
    semicolon or tab is detected when the header has no comma).

    Parameters
    ----------
    source : str or Path
        File name, or ``"-"`` for standard input.
    require : sequence of str
        Column groups that must all be present (``"pose"``, ``"joints"``, ``"wrench"``).
    one_of : sequence of str
        Column groups of which at least one must be present.
    min_rows : int
        Fewest data rows accepted.

    Raises
    ------
    InputError
        With the file, line and column of the first problem.
    """
    name, text = _open_text(source)
    records = [
        (lineno, line)
        for lineno, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not records:
        raise InputError(f"{name}: empty file, expected a header line and data rows")
    header_line = records[0][1]
    delimiter = ","
    if "," not in header_line:
        delimiter = ";" if ";" in header_line else ("\t" if "\t" in header_line else ",")
    rows = list(csv.reader([r[1] for r in records], delimiter=delimiter))
    header = [h.strip() for h in rows[0]]

    canon_of: list[str | None] = []
    units: dict[str, str] = {}
    for col, h in enumerate(header, start=1):
        try:
            canon, unit = parse_header(h)
        except InputError as exc:
            raise InputError(f"{name}: line {records[0][0]}, column {col}: {exc}") from None
        if canon is not None:
            if canon in units:
                raise InputError(f"{name}: column {canon!r} appears twice in the header")
            units[canon] = unit
        canon_of.append(canon)

    if not units:
        raise InputError(
            f"{name}: no known columns in header {header_line.strip()!r} "
            f"(expected e.g. {','.join(POSE_COLUMNS)} or {','.join(JOINT_COLUMNS)})"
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

    data = rows[1:]
    if len(data) < min_rows:
        raise InputError(f"{name}: {len(data)} data row(s), need at least {min_rows}")
    values = {c: np.empty(len(data)) for c in units}
    extra: dict[str, list[str]] = {h: [] for h, c in zip(header, canon_of) if c is None and h}
    factors = {c: UNIT_FACTORS[QUANTITY[c]][u] for c, u in units.items()}
    for i, row in enumerate(data):
        lineno = records[i + 1][0]
        if len(row) != len(header):
            raise InputError(
                f"{name}: line {lineno}: {len(row)} field(s), the header has {len(header)}"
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
                ) from None
            if not math.isfinite(v):
                raise InputError(f"{name}: line {lineno}, column {col} ({h}): value {v} is not finite")
            values[canon][i] = v * factors[canon]
    lines = np.array([r[0] for r in records[1:]], dtype=int)
    return Table(source=name, columns=values, lines=lines, units=units, extra=extra)


def format_csv(header: Sequence[str], rows: Iterable[Sequence[float]], fmt: str = "{:.9g}") -> str:
    """Format numeric rows as CSV text with a header line."""
    buf = io.StringIO()
    buf.write(",".join(header) + "\n")
    for row in rows:
        buf.write(",".join(fmt.format(v) for v in row) + "\n")
    return buf.getvalue()


def write_csv(
    path: str | Path | None,
    header: Sequence[str],
    rows: Iterable[Sequence[float]],
    fmt: str = "{:.9g}",
) -> None:
    """Write CSV atomically to ``path``, or to standard output if ``path`` is None or ``-``."""
    text = format_csv(header, rows, fmt)
    if path is None or str(path) == "-":
        sys.stdout.write(text)
        return
    with atomic_open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(text)
