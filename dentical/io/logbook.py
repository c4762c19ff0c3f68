"""The file logbook: every NiTi file's runs and accumulated fatigue, in a local SQLite database.

Endodontic files fail from accumulated cyclic fatigue (docs/logbook.md#why-a-logbook), so a
file's history matters as much as one run's torque peak. The logbook keeps, per file, every run
with its revolutions, reversals, peak torque and the fatigue damage it added (an increment of
Miner's sum), and whether the file has been retired.

Crash safety (docs/logbook.md#crash-safety): a run's row is inserted when the run starts and
updated as it goes, each write its own committed transaction in WAL mode with
``synchronous=FULL``, so a crash (a killed process, a power cut) loses at most the last
interval. A row still ``running`` whose process no longer exists is reported as
``interrupted``, with what it had recorded.

The database file is never destroyed: a file that is not SQLite, is damaged, belongs to
another program or has a newer schema is refused with one line (:class:`InputError`) and left
exactly as it was.

Units: revolutions (turns, either direction), peak torque in N·cm (the unit file torques are
quoted in; docs/control.md#torques-and-fracture), damage dimensionless (fracture at 1), times
as ISO-8601 UTC strings, simulated or rig run time in s.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import socket
import sqlite3
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from dentical.errors import InputError

__all__ = [
    "APPLICATION_ID",
    "DAMAGE_LIMIT",
    "REVERSAL_LIMIT",
    "SCHEMA_VERSION",
    "FileRecord",
    "Logbook",
    "RunRecord",
    "RunUsage",
    "default_path",
    "over_limits",
]

#: the logbook's schema; a database with a newer one is refused (upgrade dentical)
SCHEMA_VERSION = 1
#: SQLite ``application_id`` of a dentical logbook ("DTLB"), so another program's database is
#: recognised and left alone
APPLICATION_ID = 0x44544C42
#: the first 16 bytes of every SQLite 3 database file
_MAGIC = b"SQLite format 3\x00"
#: how long a write waits for another process holding the database (s)
BUSY_TIMEOUT = 5.0
#: longest file identifier (characters)
MAX_ID = 64
#: warn when a file's Miner's sum reaches this: half of Miner's 1.0, below the lowest sum at
#: failure in Miner's own tests (0.61; docs/logbook.md#limits)
DAMAGE_LIMIT = 0.5
#: warn when a file has been reversed out of this many jams (taper locks), each a torsional
#: overload near the fracture torque: dentical's choice, about five canals of the rehearsal
#: scenario (docs/logbook.md#limits)
REVERSAL_LIMIT = 20
_NCM = 100.0  # N·cm per N·m
_STATUSES = ("running", "finished", "crashed")

_SCHEMA = f"""
CREATE TABLE files (
    id            TEXT PRIMARY KEY,
    created       TEXT NOT NULL,
    retired       INTEGER NOT NULL DEFAULT 0 CHECK (retired IN (0, 1)),
    retired_at    TEXT,
    retire_reason TEXT
);
CREATE TABLE runs (
    id              INTEGER PRIMARY KEY AUTOINCREMENT,
    file_id         TEXT NOT NULL REFERENCES files(id),
    started         TEXT NOT NULL,
    updated         TEXT NOT NULL,
    ended           TEXT,
    mode            TEXT NOT NULL,
    seed            INTEGER,
    kind            TEXT NOT NULL CHECK (kind IN ('sim', 'real')),
    revolutions     REAL NOT NULL DEFAULT 0,
    reversals       INTEGER NOT NULL DEFAULT 0,
    peak_torque_Ncm REAL NOT NULL DEFAULT 0,
    damage          REAL NOT NULL DEFAULT 0,
    damage_start    REAL NOT NULL DEFAULT 0,
    run_seconds     REAL NOT NULL DEFAULT 0,
    stop_reason     TEXT,
    status          TEXT NOT NULL CHECK (status IN {_STATUSES!r}),
    host            TEXT NOT NULL,
    pid             INTEGER NOT NULL
);
CREATE INDEX runs_by_file ON runs(file_id, id);
PRAGMA application_id = {APPLICATION_ID};
PRAGMA user_version = {SCHEMA_VERSION};
"""


def default_path(env: Mapping[str, str] | None = None) -> Path:
    """Where the logbook lives unless ``--logbook`` says otherwise.

    ``$DENTICAL_LOGBOOK`` if set, else ``$XDG_DATA_HOME/dentical/logbook.sqlite``, else
    ``~/.local/share/dentical/logbook.sqlite`` (the XDG base-directory default).

    Parameters
    ----------
    env : mapping, optional
        The environment (default ``os.environ``).
    """
    env = os.environ if env is None else env
    if env.get("DENTICAL_LOGBOOK"):
        return Path(env["DENTICAL_LOGBOOK"]).expanduser()
    base = env.get("XDG_DATA_HOME") or ""
    # the XDG spec: a relative $XDG_DATA_HOME is invalid and ignored
    root = Path(base) if base and Path(base).is_absolute() else Path.home() / ".local" / "share"
    return root / "dentical" / "logbook.sqlite"


@dataclass(frozen=True)
class RunUsage:
    """What one run has done to a file so far (SI).

    Attributes
    ----------
    revolutions : float
        ∫|rpm| dt / 60: turns in either direction (rev).
    reversals : int
        Jams the rotation guard reversed out of.
    peak_torque : float
        Largest |torque| on the file (N·m).
    damage : float
        Fatigue damage this run added: the increment of Miner's sum (dimensionless).
    run_seconds : float
        Run time so far (s).
    """

    revolutions: float = 0.0
    reversals: int = 0
    peak_torque: float = 0.0
    damage: float = 0.0
    run_seconds: float = 0.0

    def __post_init__(self) -> None:
        for name in ("revolutions", "peak_torque", "damage", "run_seconds"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise InputError(f"run usage: {name} = {v!r} must be a finite number ≥ 0")
        if not (isinstance(self.reversals, int) and self.reversals >= 0):
            raise InputError(f"run usage: reversals = {self.reversals!r} must be a whole number ≥ 0")


@dataclass(frozen=True)
class RunRecord:
    """One run of a file, as recorded.

    ``status`` is ``running``, ``finished``, ``crashed`` (the run raised and said so) or
    ``interrupted`` (still ``running`` in the database, but its process is gone).
    """

    id: int
    file_id: str
    started: str
    updated: str
    ended: str | None
    mode: str
    seed: int | None
    kind: str
    revolutions: float
    reversals: int
    peak_torque_Ncm: float
    damage: float
    damage_start: float
    run_seconds: float
    stop_reason: str | None
    status: str

    def as_dict(self) -> dict:
        """The JSON form (keys as the attributes)."""
        return dict(self.__dict__)


@dataclass(frozen=True)
class FileRecord:
    """One file and the totals of its runs.

    Attributes
    ----------
    id, created : str
    retired : bool
    retired_at, retire_reason : str or None
    uses : int
        Runs recorded (interrupted ones included: the file did turn).
    interrupted : int
        Runs whose process ended without finishing its record.
    revolutions, reversals, peak_torque_Ncm, damage : totals (rev, count, N·cm max, Miner's sum)
    last_used : str or None
    """

    id: str
    created: str
    retired: bool
    retired_at: str | None
    retire_reason: str | None
    uses: int
    interrupted: int
    revolutions: float
    reversals: int
    peak_torque_Ncm: float
    damage: float
    last_used: str | None

    @property
    def status(self) -> str:
        """``retired`` or ``in use``."""
        return "retired" if self.retired else "in use"

    def as_dict(self) -> dict:
        """The JSON form (keys as the attributes, plus ``status``)."""
        return {**self.__dict__, "status": self.status}


def over_limits(rec: FileRecord, damage_limit: float = DAMAGE_LIMIT,
                reversal_limit: int = REVERSAL_LIMIT) -> list[str]:
    """The limits a file has reached, each as one line (empty when none; docs/logbook.md#limits).

    Parameters
    ----------
    rec : FileRecord
    damage_limit : float
        Miner's sum (dimensionless) at which to warn.
    reversal_limit : int
        Reversals at which to warn.
    """
    out = []
    if rec.damage >= damage_limit:
        out.append(f"file {rec.id!r}: fatigue damage {rec.damage:.3f} has reached the limit "
                   f"{damage_limit:g} (Miner's sum; fracture at 1): retire it")
    if rec.reversals >= reversal_limit:
        out.append(f"file {rec.id!r}: {rec.reversals} reversals out of jams have reached the "
                   f"limit {reversal_limit}: retire it")
    return out


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def check_file_id(file_id: str) -> str:
    """A file identifier: 1–64 printable characters, no surrounding spaces.

    Raises
    ------
    InputError
        Naming the identifier.
    """
    if not isinstance(file_id, str) or not file_id or file_id != file_id.strip() \
            or len(file_id) > MAX_ID or not file_id.isprintable():
        raise InputError(f"file id {file_id!r}: expected 1 to {MAX_ID} printable characters "
                         "without surrounding spaces")
    return file_id


def _alive(host: str, pid: int) -> bool:
    """True if the process that wrote a ``running`` row may still be running it."""
    if host != socket.gethostname():
        return True  # cannot tell from here: trust the row
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # exists, owned by someone else
    return True


class Logbook:
    """An open logbook (use as a context manager, or call :meth:`close`).

    Parameters
    ----------
    path : str or Path, optional
        The database; default :func:`default_path`.
    create : bool
        Create the database (and its directory) when missing. Without it a missing logbook is
        read as empty and nothing is written to disk.

    Raises
    ------
    InputError
        One line naming the path: not an SQLite file, damaged, another program's database, a
        newer schema, or not readable.
    """

    def __init__(self, path: str | os.PathLike | None = None, *, create: bool = True):
        self.path = Path(path) if path is not None else default_path()
        self._db: sqlite3.Connection | None = None
        self._create = create
        if not self.path.exists():
            if not create:
                return
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise InputError(f"logbook {self.path}: cannot create its directory "
                                 f"({exc.strerror or exc})") from None
        elif self.path.is_dir():
            raise InputError(f"logbook {self.path}: is a directory, expected a file")
        else:
            self._check_header()
        try:
            self._db = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT, isolation_level=None)
        except sqlite3.Error as exc:
            raise InputError(f"logbook {self.path}: cannot open it ({exc})") from None
        try:
            self._init()
        except BaseException:
            self.close()
            raise

    # --- opening --------------------------------------------------------------------------

    def _check_header(self) -> None:
        """Refuse a non-SQLite file before SQLite sees it (nothing is written to it)."""
        try:
            with open(self.path, "rb") as fh:
                head = fh.read(len(_MAGIC))
        except OSError as exc:
            raise InputError(f"logbook {self.path}: cannot read it ({exc.strerror or exc})") from None
        if head and head != _MAGIC:
            raise InputError(f"logbook {self.path}: not an SQLite database (left as it is; "
                             "give another --logbook or move this file aside)")

    def _init(self) -> None:
        with self._guard():
            db = self._db
            version = db.execute("PRAGMA user_version").fetchone()[0]
            app = db.execute("PRAGMA application_id").fetchone()[0]
            tables = {r[0] for r in db.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
            if version > SCHEMA_VERSION and app == APPLICATION_ID:
                raise InputError(f"logbook {self.path}: schema {version} is newer than this "
                                 f"dentical's ({SCHEMA_VERSION}); upgrade dentical")
            if app != APPLICATION_ID and (tables or version):
                raise InputError(f"logbook {self.path}: an SQLite database of another program, "
                                 "not a dentical logbook (left as it is)")
            if not tables:
                if not self._create:
                    self.close()  # an empty file: read as an empty logbook, write nothing
                    return
                db.execute("PRAGMA journal_mode = WAL")
                self._create_schema()
            elif not {"files", "runs"} <= tables:
                raise InputError(f"logbook {self.path}: damaged (tables {sorted(tables)}, "
                                 "expected files and runs; left as it is)")
            elif db.execute("PRAGMA journal_mode").fetchone()[0] != "wal":
                db.execute("PRAGMA journal_mode = WAL")
            # every commit reaches the disk before the run goes on: a power cut keeps it too
            db.execute("PRAGMA synchronous = FULL")
            db.execute("PRAGMA foreign_keys = ON")

    def _create_schema(self) -> None:
        """Create the tables, unless another process did since we looked (one transaction)."""
        db = self._db
        db.execute("BEGIN IMMEDIATE")
        try:
            if db.execute("SELECT COUNT(*) FROM sqlite_master WHERE type = 'table'").fetchone()[0]:
                db.execute("ROLLBACK")
                return
            for stmt in _SCHEMA.split(";"):
                if stmt.strip():
                    db.execute(stmt)
        except BaseException:
            db.execute("ROLLBACK")
            raise
        db.execute("COMMIT")

    @contextmanager
    def _guard(self) -> Iterator[None]:
        """Turn SQLite's errors into one line naming the logbook."""
        try:
            yield
        except sqlite3.DatabaseError as exc:
            msg = str(exc)
            if "not a database" in msg or "malformed" in msg:
                msg = "damaged or not an SQLite database (left as it is)"
            raise InputError(f"logbook {self.path}: {msg}") from None
        except sqlite3.Error as exc:
            raise InputError(f"logbook {self.path}: {exc}") from None

    def close(self) -> None:
        """Close the database (idempotent)."""
        if self._db is not None:
            self._db.close()
            self._db = None

    def __enter__(self) -> Logbook:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _write(self, sql: str, args: tuple = ()) -> sqlite3.Cursor:
        """One statement in its own committed transaction."""
        if self._db is None:
            raise InputError(f"logbook {self.path}: not opened for writing")
        with self._guard():
            self._db.execute("BEGIN IMMEDIATE")
            try:
                cur = self._db.execute(sql, args)
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")
            return cur

    def _read(self, sql: str, args: tuple = ()) -> list[tuple]:
        if self._db is None:
            return []
        with self._guard():
            return self._db.execute(sql, args).fetchall()

    # --- files ----------------------------------------------------------------------------

    def files(self) -> list[FileRecord]:
        """Every file with the totals of its runs, oldest first."""
        rows = self._read(_FILES_SQL + " GROUP BY f.id ORDER BY f.created, f.id")
        return [self._file(r) for r in rows]

    def file(self, file_id: str) -> FileRecord | None:
        """One file, or None if the logbook does not know it."""
        rows = self._read(_FILES_SQL + " WHERE f.id = ? GROUP BY f.id", (check_file_id(file_id),))
        return self._file(rows[0]) if rows else None

    def require_file(self, file_id: str) -> FileRecord:
        """One file; an unknown id is refused in one line."""
        rec = self.file(file_id)
        if rec is None:
            raise InputError(f"file {file_id!r}: not in the logbook {self.path}")
        return rec

    def add_file(self, file_id: str) -> FileRecord:
        """Register a file (a no-op if it is already known); returns its record."""
        self._write("INSERT OR IGNORE INTO files (id, created) VALUES (?, ?)",
                    (check_file_id(file_id), _now()))
        return self.require_file(file_id)

    def retire(self, file_id: str, reason: str | None = None) -> FileRecord:
        """Mark a file discarded; an already retired file keeps its first retirement."""
        self.require_file(file_id)
        self._write("UPDATE files SET retired = 1, retired_at = ?, retire_reason = ? "
                    "WHERE id = ? AND retired = 0", (_now(), reason, file_id))
        return self.require_file(file_id)

    def _file(self, r: tuple) -> FileRecord:
        (fid, created, retired, retired_at, reason, uses, revs, revl, peak, damage, last) = r
        interrupted = sum(1 for run in self.runs(fid) if run.status == "interrupted") if uses else 0
        return FileRecord(fid, created, bool(retired), retired_at, reason, int(uses), interrupted,
                          float(revs), int(revl), float(peak), float(damage), last)

    # --- runs -----------------------------------------------------------------------------

    def runs(self, file_id: str) -> list[RunRecord]:
        """A file's runs, in the order they started."""
        rows = self._read(f"SELECT {_RUN_COLUMNS} FROM runs WHERE file_id = ? ORDER BY id",
                          (file_id,))
        return [_run(r) for r in rows]

    def run(self, run_id: int) -> RunRecord:
        """One run by its id."""
        rows = self._read(f"SELECT {_RUN_COLUMNS} FROM runs WHERE id = ?", (run_id,))
        if not rows:
            raise InputError(f"run {run_id}: not in the logbook {self.path}")
        return _run(rows[0])

    def check_usable(self, file_id: str) -> None:
        """Refuse a retired file in one line naming it and when it was retired; an unknown one
        passes (its first run registers it). Nothing is written."""
        rec = self.file(file_id)
        if rec is not None and rec.retired:
            why = f": {rec.retire_reason}" if rec.retire_reason else ""
            raise InputError(f"file {file_id!r} was retired on {rec.retired_at}{why}; "
                             "use another file")

    def start_run(self, file_id: str, *, mode: str, seed: int | None, kind: str) -> tuple[int, float]:
        """Record that a run of ``file_id`` starts; register the file on its first use.

        Returns
        -------
        run_id : int
        damage_start : float
            The file's accumulated damage (Miner's sum of its earlier runs), which the run
            carries: the simulated file starts with it.

        Raises
        ------
        InputError
            A retired file (one line naming it and when it was retired), a bad id or kind.
        """
        if kind not in ("sim", "real"):
            raise InputError(f"run kind {kind!r}: expected sim or real")
        self.check_usable(file_id)
        rec = self.add_file(file_id)
        now = _now()
        cur = self._write(
            "INSERT INTO runs (file_id, started, updated, mode, seed, kind, damage_start, status, "
            "host, pid) VALUES (?, ?, ?, ?, ?, ?, ?, 'running', ?, ?)",
            (file_id, now, now, mode, seed, kind, rec.damage, socket.gethostname(), os.getpid()))
        return int(cur.lastrowid), rec.damage

    def update_run(self, run_id: int, usage: RunUsage) -> None:
        """Record a running run's usage so far (one committed transaction)."""
        self._write("UPDATE runs SET updated = ?, revolutions = ?, reversals = ?, "
                    "peak_torque_Ncm = ?, damage = ?, run_seconds = ? WHERE id = ?",
                    (_now(), *_usage(usage), run_id))

    def finish_run(self, run_id: int, usage: RunUsage, stop_reason: str,
                   status: str = "finished") -> RunRecord:
        """Record a run's final usage, why it stopped and how it ended (finished or crashed)."""
        if status not in ("finished", "crashed"):
            raise InputError(f"run status {status!r}: expected finished or crashed")
        now = _now()
        self._write("UPDATE runs SET updated = ?, ended = ?, revolutions = ?, reversals = ?, "
                    "peak_torque_Ncm = ?, damage = ?, run_seconds = ?, stop_reason = ?, "
                    "status = ? WHERE id = ?",
                    (now, now, *_usage(usage), stop_reason, status, run_id))
        return self.run(run_id)


_RUN_COLUMNS = ("id, file_id, started, updated, ended, mode, seed, kind, revolutions, reversals, "
                "peak_torque_Ncm, damage, damage_start, run_seconds, stop_reason, status, host, pid")
_FILES_SQL = (
    "SELECT f.id, f.created, f.retired, f.retired_at, f.retire_reason, COUNT(r.id), "
    "COALESCE(SUM(r.revolutions), 0), COALESCE(SUM(r.reversals), 0), "
    "COALESCE(MAX(r.peak_torque_Ncm), 0), COALESCE(SUM(r.damage), 0), MAX(r.started) "
    "FROM files f LEFT JOIN runs r ON r.file_id = f.id"
)


def _usage(u: RunUsage) -> tuple:
    return (u.revolutions, u.reversals, u.peak_torque * _NCM, u.damage, u.run_seconds)


def _run(r: tuple) -> RunRecord:
    *cols, status, host, pid = r
    if status == "running" and not _alive(host, pid):
        status = "interrupted"
    return RunRecord(*cols, status)
