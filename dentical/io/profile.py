"""The calibration profile: the one owner of the TOML file that carries results from step to step.

``dentical tcp`` → ``dentical axis`` → ``dentical gravity-fit`` → ``dentical run`` each read what
they need from one file and store their own section, so no number is retyped. This module is the
only code that reads, validates or writes that file; commands and the runtime go through it.

In the file, every value is in the unit its key names (``tcp_mm``, ``mass_kg``, ``alpha_deg``;
``settrf`` is SetTrf's mm and deg). In memory, every section is a frozen dataclass in SI (m, rad,
kg, N, N·m, s). Sections::

    [meta]            schema = 1, dentical_version, updated (written on every save)
    [tcp.<name>]      TcpEntry: a tip found by `tcp` (name "long", "short", ...)
    [axis]            AxisSection: the insertion axis and the SetTrf it gives
    [gravity]         GravitySection: payload mass, centre of mass and sensor bias

Loading checks every known key (type, length, finiteness; booleans are not numbers) and refuses a
bad one in one line naming the file and the key. Saving edits the file in place with ``tomlkit``,
so the user's comments, key order and tables dentical does not know survive, and writes it
atomically: a failed save leaves the old file as it was.
"""

from __future__ import annotations

import datetime as _dt
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from dentical.errors import Advice, InputError
from dentical.io.atomic import write_text_atomic
from dentical.io.units import DEG, MM

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "SCHEMA_VERSION",
    "AxisSection",
    "GravitySection",
    "Profile",
    "TcpEntry",
    "load_profile",
    "update_profile",
]

#: version of the profile layout; a file with a larger one was written by a newer dentical
SCHEMA_VERSION = 1

_SETTRF_SCALE = (MM, MM, MM, DEG, DEG, DEG)
#: tool frames and sensor mounts beyond these (mm, deg) are refused, as joint angles are
_SETTRF_LIMIT = (1e4, 1e4, 1e4, 1e5, 1e5, 1e5)


# --- fields: one line per key, TOML units ↔ SI ------------------------------------------------


@dataclass(frozen=True)
class _Key:
    """One profile key: its TOML name, the dataclass attribute, its kind and unit.

    ``kind`` is ``"number"``, ``"vector"`` (``n`` numbers), ``"matrix"`` (``n``×``n``),
    ``"int"``, ``"ints"``, ``"bool"``, ``"str"``, ``"strmap"`` (names to strings) or
    ``"vectormap"`` (names to ``n`` numbers). File value × ``scale`` = SI.
    """

    name: str
    attr: str
    kind: str
    n: int = 0
    scale: float | tuple[float, ...] = 1.0
    unit: str = ""
    required: bool = False
    #: largest plausible magnitude in file units (one, or one per vector entry); beyond it a
    #: value is a unit slip or a garbled file, refused like an absurd CSV cell
    limit: float | tuple[float, ...] | None = None


def _describe(v: Any) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, str):
        return f"the text {v!r}" if len(v) <= 20 else "text"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, (list, tuple)):
        return f"{len(v)}" if all(_is_number(x) for x in v) else "a list with non-numbers"
    if isinstance(v, Mapping):
        return "a table"
    if isinstance(v, (_dt.date, _dt.time)):
        return "a date/time"
    return type(v).__name__


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _expect(key: _Key) -> str:
    unit = f" ({key.unit})" if key.unit else ""
    return {
        "number": f"a number{unit}",
        "vector": f"{key.n} numbers{unit}",
        "matrix": f"a {key.n}×{key.n} list of numbers{unit}",
        "int": "a whole number",
        "ints": "a list of whole numbers",
        "bool": "true or false",
        "str": "a string",
        "strmap": "a table of strings",
        "vectormap": f"a table of {key.n} numbers each{unit}",
    }[key.kind]


def _read_value(key: _Key, v: Any, where: str) -> Any:
    """A file value checked against ``key`` and converted to SI; raises a one-line InputError."""

    def bad(got: str | None = None) -> InputError:
        return InputError(f"{where}.{key.name} must be {_expect(key)}, got {got or _describe(v)}")

    def finite(x: Any) -> float:
        if not _is_number(x):
            raise bad()
        x = float(x)
        if not math.isfinite(x):
            raise bad(f"{x:g}")
        return x

    def plausible(x: float, i: int) -> float:
        if key.limit is not None:
            lim = key.limit if isinstance(key.limit, (int, float)) else key.limit[i]
            if abs(x) > lim:
                unit = key.unit.split(", ")[0 if i < 3 else -1] if key.unit else ""
                raise InputError(f"{where}.{key.name}: value {i + 1} ({x:g}{' ' + unit if unit else ''})"
                                 f" is beyond ±{lim:g}; is it in the right unit?")
        return x

    k = key.kind
    if k == "number":
        return plausible(finite(v), 0) * key.scale
    if k in ("vector", "matrix"):
        if not isinstance(v, list) or len(v) != key.n:
            raise bad()
        if k == "vector":
            vals = [plausible(finite(x), i) for i, x in enumerate(v)]
            return np.array(vals) * np.asarray(key.scale)
        if not all(isinstance(row, list) and len(row) == key.n for row in v):
            raise bad()
        return np.array([[finite(x) for x in row] for row in v]) * key.scale
    if k == "int":
        if not isinstance(v, int) or isinstance(v, bool):
            raise bad()
        return int(v)
    if k == "ints":
        if not isinstance(v, list) or not all(isinstance(x, int) and not isinstance(x, bool)
                                              for x in v):
            raise bad("something else")
        return tuple(int(x) for x in v)
    if k == "bool":
        if not isinstance(v, bool):
            raise bad()
        return v
    if k == "str":
        if not isinstance(v, str):
            raise bad()
        return v
    if k == "strmap":
        if not isinstance(v, Mapping) or not all(isinstance(x, str) for x in v.values()):
            raise bad()
        return dict(v)
    if k == "vectormap":
        if not isinstance(v, Mapping):
            raise bad()
        one = _Key(key.name, key.attr, "vector", key.n, key.scale, key.unit)
        return {name: _read_value(one, x, f"{where}.{key.name}") for name, x in v.items()}
    raise AssertionError(k)  # pragma: no cover


def _round15(a: np.ndarray) -> np.ndarray:
    """``a`` to 15 significant digits: far below any measurement, and a 30° that went through
    radians (29.999999999999996) comes back as the 30.0 the user typed."""
    return np.vectorize(lambda x: float(f"{x:.15g}"), otypes=[float])(a)


def _write_value(key: _Key, v: Any, where: str) -> Any:
    """An SI value → the plain TOML value in the key's unit; refuses non-finite numbers."""
    k = key.kind
    if k in ("number", "vector", "matrix"):
        a = np.asarray(v, dtype=float) / np.asarray(key.scale)
        if not np.all(np.isfinite(a)):
            raise InputError(f"{where}.{key.name}: refusing to store a non-finite value "
                             f"({np.array2string(a, precision=4)})")
        a = _round15(a)
        return float(a) if k == "number" else a.tolist()
    if k == "int":
        return int(v)
    if k == "ints":
        return [int(x) for x in v]
    if k == "bool":
        return bool(v)
    if k == "str":
        return str(v)
    if k == "strmap":
        return {str(a): str(b) for a, b in v.items()}
    if k == "vectormap":
        one = _Key(key.name, key.attr, "vector", key.n, key.scale, key.unit)
        return {str(a): _write_value(one, b, f"{where}.{key.name}") for a, b in v.items()}
    raise AssertionError(k)  # pragma: no cover


class _Section:
    """Mixin: a frozen dataclass whose fields map to TOML keys through ``KEYS``."""

    KEYS: tuple[_Key, ...] = ()

    @classmethod
    def from_toml(cls, table: Any, where: str):
        """Validate a TOML table (file units) and build the section in SI.

        ``where`` names the table in messages, e.g. ``"dentibot.toml: [axis]"``.
        """
        if not isinstance(table, Mapping):
            raise InputError(f"{where} must be a table, got {_describe(table)}")
        values: dict[str, Any] = {}
        for key in cls.KEYS:
            if key.name not in table:
                if key.required:
                    raise InputError(f"{where} has no {key.name} ({_expect(key)})")
                continue
            values[key.attr] = _read_value(key, table[key.name], where)
        return cls(**values)

    def to_toml(self, where: str = "profile") -> dict[str, Any]:
        """The section in file units, only the keys that have a value."""
        out = {}
        for key in self.KEYS:
            v = getattr(self, key.attr)
            if v is not None:
                out[key.name] = _write_value(key, v, where)
        return out


# --- the sections ---------------------------------------------------------------------------


@dataclass(frozen=True)
class TcpEntry(_Section):
    """``[tcp.<name>]``: one tool-centre point found by ``tcp`` (SI).

    Attributes
    ----------
    tcp : ndarray, shape (3,)
        Tip in the flange frame (m).
    pivot : ndarray, shape (3,) or None
        The touched point in the base frame (m).
    sigma_tcp : ndarray, shape (3,) or None
        1σ of the tip per flange axis (m).
    cov_tcp : ndarray, shape (3, 3) or None
        Covariance of the tip (m²).
    rms : float or None
        RMS distance of the tip points from the pivot (m).
    """

    tcp: np.ndarray
    pivot: np.ndarray | None = None
    sigma_tcp: np.ndarray | None = None
    cov_tcp: np.ndarray | None = None
    rms: float | None = None
    n_poses: int | None = None
    n_used: int | None = None
    outliers: tuple[int, ...] | None = None
    robust: bool | None = None
    source: str | None = None

    KEYS = (
        _Key("tcp_mm", "tcp", "vector", 3, MM, "mm", required=True, limit=1e4),
        _Key("pivot_mm", "pivot", "vector", 3, MM, "mm"),
        _Key("sigma_tcp_mm", "sigma_tcp", "vector", 3, MM, "mm"),
        _Key("cov_tcp_mm2", "cov_tcp", "matrix", 3, MM * MM, "mm²"),
        _Key("rms_mm", "rms", "number", 0, MM, "mm"),
        _Key("n_poses", "n_poses", "int"),
        _Key("n_used", "n_used", "int"),
        _Key("outliers", "outliers", "ints"),
        _Key("robust", "robust", "bool"),
        _Key("source", "source", "str"),
    )

    @classmethod
    def from_toml(cls, table: Any, where: str) -> TcpEntry:
        entry = super().from_toml(table, where)
        if entry.cov_tcp is not None:
            c = entry.cov_tcp
            scale = max(float(np.abs(c).max()), 1e-300)
            if not np.allclose(c, c.T, rtol=0, atol=1e-9 * scale) or (
                np.linalg.eigvalsh(0.5 * (c + c.T))[0] < -1e-9 * scale
            ):
                raise InputError(f"{where}.cov_tcp_mm2 is not a covariance (symmetric, no "
                                 "negative eigenvalue); solve the TCP again")
        if entry.sigma_tcp is not None and np.any(entry.sigma_tcp < 0):
            raise InputError(f"{where}.sigma_tcp_mm must not be negative")
        return entry


@dataclass(frozen=True)
class AxisSection(_Section):
    """``[axis]``: the insertion axis and the tool frame it gives (SI).

    Attributes
    ----------
    settrf : ndarray, shape (6,)
        The tool frame in the flange frame as SetTrf values in SI: x, y, z (m), α, β, γ
        (rad, mobile XYZ). ``T_flange_tool`` is built from it by
        :func:`dentical.kinematics.forward.T_flange_tool_from_settrf`.
    direction : ndarray, shape (3,) or None
        Unit insertion direction in the flange frame.
    sigma : float or None
        1σ angle of the axis (rad).
    sources : dict of str to str or None
        Where each tip came from (``{"long": "p.toml: tcp.long", ...}``).
    tips : dict of str to ndarray, shape (3,), or None
        The tips the axis was computed from (m), by the same names, so that a TCP entry
        solved again later shows the axis is stale.
    """

    settrf: np.ndarray
    direction: np.ndarray | None = None
    alpha: float | None = None
    beta: float | None = None
    gamma: float | None = None
    sigma: float | None = None
    tip: str | None = None
    separation: float | None = None
    sources: dict[str, str] | None = None
    tips: dict[str, np.ndarray] | None = None

    KEYS = (
        _Key("settrf", "settrf", "vector", 6, _SETTRF_SCALE, "mm, deg", required=True,
             limit=_SETTRF_LIMIT),
        _Key("direction", "direction", "vector", 3),
        _Key("alpha_deg", "alpha", "number", 0, DEG, "deg"),
        _Key("beta_deg", "beta", "number", 0, DEG, "deg"),
        _Key("gamma_deg", "gamma", "number", 0, DEG, "deg"),
        _Key("sigma_deg", "sigma", "number", 0, DEG, "deg"),
        _Key("tip", "tip", "str"),
        _Key("separation_mm", "separation", "number", 0, MM, "mm"),
        _Key("sources", "sources", "strmap"),
        _Key("tips_mm", "tips", "vectormap", 3, MM, "mm"),
    )

    @property
    def settrf_mm_deg(self) -> list[float]:
        """``[x, y, z, α, β, γ]`` in mm and deg, as SetTrf takes them."""
        return _round15(np.asarray(self.settrf) / np.asarray(_SETTRF_SCALE)).tolist()


@dataclass(frozen=True)
class GravitySigma(_Section):
    """``[gravity.sigma]``: 1σ of the identified payload parameters (SI)."""

    mass: float | None = None
    com: np.ndarray | None = None
    force_bias: np.ndarray | None = None
    torque_bias: np.ndarray | None = None
    tilt: float | None = None

    KEYS = (
        _Key("mass_kg", "mass", "number", 0, 1.0, "kg"),
        _Key("com_mm", "com", "vector", 3, MM, "mm"),
        _Key("force_bias_N", "force_bias", "vector", 3, 1.0, "N"),
        _Key("torque_bias_Nm", "torque_bias", "vector", 3, 1.0, "N·m"),
        _Key("tilt_deg", "tilt", "number", 0, DEG, "deg"),
    )


_PER_MIN_MN = 1e-3 / 60.0  # mN/min → N/s (and mN·m/min → N·m/s)


@dataclass(frozen=True)
class GravitySection(_Section):
    """``[gravity]``: the payload below the sensor and the sensor's bias, in the sensor frame (SI).

    Attributes
    ----------
    mass : float
        Payload mass (kg).
    com : ndarray, shape (3,)
        Centre of mass in the sensor frame (m).
    force_bias, torque_bias : ndarray, shape (3,)
        Sensor offsets (N, N·m).
    sensor_mount : ndarray, shape (6,) or None
        The sensor frame in the flange frame, x, y, z (m), α, β, γ (rad, mobile XYZ);
        None is the identity.
    gravity_direction_base : ndarray, shape (3,) or None
        Gravity direction in the base frame when the tilt model found one; None is −z.
    force_drift, torque_drift : ndarray, shape (3,) or None
        Linear bias drift (N/s, N·m/s) about ``bias_time`` (s).
    """

    mass: float
    com: np.ndarray
    force_bias: np.ndarray
    torque_bias: np.ndarray
    model: str | None = None
    sensor_mount: np.ndarray | None = None
    gravity_direction_base: np.ndarray | None = None
    tilt: float | None = None
    force_drift: np.ndarray | None = None
    torque_drift: np.ndarray | None = None
    bias_time: float | None = None
    rms_force: float | None = None
    rms_torque: float | None = None
    condition: float | None = None
    n_rows: int | None = None
    source: str | None = None
    sigma: GravitySigma | None = None

    KEYS = (
        _Key("model", "model", "str"),
        _Key("mass_kg", "mass", "number", 0, 1.0, "kg", required=True, limit=1e3),
        _Key("com_mm", "com", "vector", 3, MM, "mm", required=True, limit=1e4),
        _Key("force_bias_N", "force_bias", "vector", 3, 1.0, "N", required=True, limit=1e5),
        _Key("torque_bias_Nm", "torque_bias", "vector", 3, 1.0, "N·m", required=True, limit=1e4),
        _Key("sensor_mount", "sensor_mount", "vector", 6, _SETTRF_SCALE, "mm, deg",
             limit=_SETTRF_LIMIT),
        _Key("rms_force_N", "rms_force", "number", 0, 1.0, "N"),
        _Key("rms_torque_Nm", "rms_torque", "number", 0, 1.0, "N·m"),
        _Key("condition", "condition", "number"),
        _Key("n_rows", "n_rows", "int"),
        _Key("source", "source", "str"),
        _Key("tilt_deg", "tilt", "number", 0, DEG, "deg"),
        _Key("gravity_direction_base", "gravity_direction_base", "vector", 3),
        _Key("force_drift_mN_per_min", "force_drift", "vector", 3, _PER_MIN_MN, "mN/min"),
        _Key("torque_drift_mNm_per_min", "torque_drift", "vector", 3, _PER_MIN_MN, "mN·m/min"),
        _Key("bias_time_s", "bias_time", "number", 0, 1.0, "s"),
    )

    @classmethod
    def from_toml(cls, table: Any, where: str) -> GravitySection:
        sec = super().from_toml(table, where)
        if not sec.mass > 0:
            raise InputError(f"{where}.mass_kg = {sec.mass:g} is not positive; identify the "
                             "payload again")
        g = sec.gravity_direction_base
        if g is not None and not np.linalg.norm(g) > 0:
            raise InputError(f"{where}.gravity_direction_base is a zero vector")
        if "sigma" in table:
            sec = replace(sec, sigma=GravitySigma.from_toml(table["sigma"], where + ".sigma"))
        return sec

    def to_toml(self, where: str = "profile") -> dict[str, Any]:
        out = super().to_toml(where)
        if self.sigma is not None:
            out["sigma"] = self.sigma.to_toml(where + ".sigma")
        return out


# --- the profile ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Profile:
    """A whole calibration profile, validated, in SI.

    Attributes
    ----------
    path : str
        The file it was read from (for messages).
    tcp : dict of str to TcpEntry
        ``[tcp.<name>]`` entries.
    axis : AxisSection or None
    gravity : GravitySection or None
    schema : int
        ``[meta].schema`` of the file (1 for files written before the key existed).
    data : dict
        The whole file as plain TOML values (file units), unknown tables included.
    """

    path: str
    tcp: dict[str, TcpEntry] = field(default_factory=dict)
    axis: AxisSection | None = None
    gravity: GravitySection | None = None
    schema: int = SCHEMA_VERSION
    data: dict[str, Any] = field(default_factory=dict)

    @property
    def exists(self) -> bool:
        """True when the file held anything."""
        return bool(self.data)

    def tcp_entry(self, name: str) -> TcpEntry:
        """``[tcp.<name>]``, or a one-line error saying which entries there are."""
        if name not in self.tcp:
            have = ", ".join(sorted(self.tcp)) or "none"
            raise InputError(f"{self.path}: no [tcp.{name}] entry (entries: {have}); solve and "
                             f"store the TCP named {name!r} first", remedy="tcp")
        return self.tcp[name]

    def require_axis(self) -> AxisSection:
        """``[axis]``, or a one-line error saying how to get it."""
        if self.axis is None:
            raise InputError(f"{self.path}: no [axis] section with settrf = [x, y, z, α, β, γ]; "
                             "compute the insertion axis and store it first", remedy="axis")
        return self.axis

    def stale_axis_warnings(self) -> list[str]:
        """Warnings for an ``[axis]`` whose ``[tcp.NAME]`` tips changed since it was computed."""
        axis = self.axis
        if axis is None or not axis.sources or not axis.tips:
            return []
        out = []
        for role, label in axis.sources.items():
            if ": tcp." not in label or role not in axis.tips:
                continue  # from a file or typed numbers: nothing here to compare with
            name = label.rpartition(": tcp.")[2]
            entry = self.tcp.get(name)
            if entry is None:
                out.append(Advice(f"{self.path}: [axis] was computed from [tcp.{name}], which "
                                  "is no longer in the profile", remedy="axis"))
                continue
            moved = float(np.linalg.norm(entry.tcp - axis.tips[role]))
            if moved > 1e-9:
                out.append(Advice(f"{self.path}: [tcp.{name}] changed since [axis] was computed "
                                  f"from it (the tip moved {moved * 1e3:.4g} mm): [axis] is "
                                  "stale, compute the axis again", remedy="axis"))
        return out

    def require_gravity(self) -> GravitySection:
        """``[gravity]``, or a one-line error saying how to get it."""
        if self.gravity is None:
            raise InputError(f"{self.path}: no [gravity] section; identify the payload and store "
                             "it first", remedy="gravity")
        return self.gravity


_SECTION_OF = {TcpEntry: "tcp", AxisSection: "axis", GravitySection: "gravity"}


def _read_text(path: Path) -> str | None:
    """The file's text, None if absent; one-line errors for everything else."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected a TOML profile") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    if b"\x00" in raw:
        raise InputError(f"{path}: not a TOML profile (binary file)")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                         f"{exc.start}); save the profile as UTF-8") from None


def parse_profile(text: str, source: str) -> Profile:
    """Validate profile text and build the typed sections. Raises a one-line InputError."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{source}: not a valid TOML profile ({exc})") from None
    schema = SCHEMA_VERSION
    meta = data.get("meta")
    if meta is not None:
        if not isinstance(meta, Mapping):
            raise InputError(f"{source}: [meta] must be a table, got {_describe(meta)}")
        if "schema" in meta:
            schema = _read_value(_Key("schema", "schema", "int"), meta["schema"], f"{source}: [meta]")
            if schema > SCHEMA_VERSION:
                raise InputError(f"{source}: written by a newer dentical (profile schema {schema}, "
                                 f"this version reads up to {SCHEMA_VERSION}); upgrade dentical")
            if schema < 1:
                raise InputError(f"{source}: [meta].schema = {schema} is not a profile schema")
    tcp: dict[str, TcpEntry] = {}
    if "tcp" in data:
        entries = data["tcp"]
        if not isinstance(entries, Mapping):
            raise InputError(f"{source}: [tcp] must hold named tables [tcp.NAME], got "
                             f"{_describe(entries)}")
        for name, table in entries.items():
            tcp[name] = TcpEntry.from_toml(table, f"{source}: [tcp.{name}]")
    axis = AxisSection.from_toml(data["axis"], f"{source}: [axis]") if "axis" in data else None
    gravity = (GravitySection.from_toml(data["gravity"], f"{source}: [gravity]")
               if "gravity" in data else None)
    return Profile(path=source, tcp=tcp, axis=axis, gravity=gravity, schema=schema, data=data)


def load_profile(path: str | Path, *, must_exist: bool = False) -> Profile:
    """Read and validate a profile; an absent file is an empty profile unless ``must_exist``.

    Raises
    ------
    InputError
        A missing file (with ``must_exist``), a file that is not UTF-8 TOML, or a known key
        with the wrong type, length or a non-finite value, naming the file and the key.
    """
    text = _read_text(Path(path))
    if text is None:
        if must_exist:
            raise InputError(f"{path}: no such profile file")
        return Profile(path=str(path))
    return parse_profile(text, str(path))


def _set_table(parent, name: str, values: Mapping[str, Any], known: Sequence[str]) -> None:
    """Write ``values`` into ``parent[name]`` in place, keeping unknown keys and comments.

    Known keys that ``values`` lacks are removed: they belong to an older result. A nested
    table (``[gravity.sigma]``, ``[axis.sources]``) is dentical's own and replaced whole.
    """
    import tomlkit

    if name not in parent or not isinstance(parent[name], Mapping):
        parent[name] = tomlkit.table()
    table = parent[name]
    for k in [k for k in table if k in known and k not in values]:
        del table[k]
    for k, v in values.items():
        if isinstance(v, Mapping):
            _set_table(table, k, v, list(table[k]) if isinstance(table.get(k), Mapping) else [])
        else:
            table[k] = v


def update_profile(path: str | Path, *sections: Any, name: str | None = None) -> Profile:
    """Store sections into the profile at ``path`` and save it atomically.

    Parameters
    ----------
    path : str or Path
        The profile; created if absent.
    *sections : TcpEntry, AxisSection or GravitySection
        What to store. A ``TcpEntry`` is stored as ``[tcp.<name>]``.
    name : str, optional
        The TCP entry name (required with a TcpEntry).

    Returns
    -------
    Profile
        The profile as written, validated again.

    Raises
    ------
    InputError
        The existing file is not a valid profile (it is then left as it was), or a value is
        not finite.
    """
    import tomlkit

    from dentical import __version__

    p = Path(path)
    text = _read_text(p)
    if text is not None:
        parse_profile(text, str(p))  # never build on a broken file
    doc = tomlkit.parse(text or "")
    if "meta" not in doc:
        doc["meta"] = tomlkit.table()  # first in a new file; filled in below
    for sec in sections:
        kind = _SECTION_OF[type(sec)]
        known = [k.name for k in type(sec).KEYS] + (["sigma"] if kind == "gravity" else [])
        if kind == "tcp":
            if not name:
                raise ValueError("a TcpEntry needs a name")
            if "tcp" not in doc:
                doc["tcp"] = tomlkit.table(is_super_table=True)
            _set_table(doc["tcp"], name, sec.to_toml(f"{p}: [tcp.{name}]"), known)
        else:
            _set_table(doc, kind, sec.to_toml(f"{p}: [{kind}]"), known)
    meta = {
        "schema": SCHEMA_VERSION,
        "dentical_version": __version__,
        "updated": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    _set_table(doc, "meta", meta, list(meta))
    out = tomlkit.dumps(doc)
    prof = parse_profile(out, str(p))  # what is written must read back
    write_text_atomic(p, out)
    return prof
