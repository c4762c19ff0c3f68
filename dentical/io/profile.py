"""The calibration profile: one TOML file that carries results from step to step.

``dentical tcp`` → ``dentical axis`` → ``dentical gravity-fit`` → ``dentical run`` each read
what they need from it and write their own section, so no number is retyped. Values in the
file are in the units their key names (``tcp_mm``, ``mass_kg``, ``alpha_deg``).

Sections (each owned by the command that writes it)::

    [meta]            written on every save: dentical version, time of last update
    [tcp.<name>]      dentical tcp --profile P --name NAME  (default name "default")
    [axis]            dentical axis --profile P; holds settrf = [x, y, z, α, β, γ] (mm, deg)
    [gravity]         dentical gravity-fit --profile P
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import re
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dentical.errors import InputError
from dentical.io.atomic import write_text_atomic

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def load_profile(path: str | Path, *, must_exist: bool = False) -> dict[str, Any]:
    """Read a profile; an absent file is an empty profile unless ``must_exist``."""
    p = Path(path)
    if not p.exists():
        if must_exist:
            raise InputError(f"{path}: no such profile file")
        return {}
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not a valid TOML profile ({exc})") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None


def get_section(profile: Mapping[str, Any], dotted: str, *, source: str = "profile") -> Any:
    """Return ``profile[a][b]...`` for ``dotted = "a.b"``, or raise a one-line error."""
    node: Any = profile
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise InputError(f"{source}: no [{dotted}] section (run the step that writes it first)")
        node = node[part]
    return node


def _deep_merge(base: dict, new: Mapping) -> dict:
    for k, v in new.items():
        if isinstance(v, Mapping) and isinstance(base.get(k), dict):
            _deep_merge(base[k], v)
        else:
            base[k] = dict(v) if isinstance(v, Mapping) else v
    return base


def update_profile(path: str | Path, section: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """Replace ``[section]`` (dotted for sub-tables) with ``values`` and save atomically.

    Other sections are kept. Returns the whole profile as written.
    """
    from dentical import __version__

    profile = load_profile(path)
    parts = section.split(".")
    node = profile
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = dict(values)
    profile["meta"] = {
        "dentical_version": __version__,
        "updated": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    write_text_atomic(path, dumps_toml(profile))
    return profile


def _string(s: str) -> str:
    # JSON's escapes are valid TOML basic-string escapes; TOML also forbids a raw DEL
    return json.dumps(s, ensure_ascii=False).replace("\x7f", "\\u007f")


def _key(k: str) -> str:
    return k if _BARE_KEY.match(k) else _string(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(float(v))  # plain repr: numpy 2 writes np.float64(...)
    if isinstance(v, str):
        return _string(v)
    if hasattr(v, "tolist"):  # numpy scalars and arrays
        return _value(v.tolist())
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps_toml(data: Mapping[str, Any]) -> str:
    """Serialise nested dicts of numbers, strings, booleans and lists as TOML."""
    out: list[str] = []

    def emit(table: Mapping[str, Any], prefix: str) -> None:
        scalars = {k: v for k, v in table.items() if not isinstance(v, Mapping)}
        tables = {k: v for k, v in table.items() if isinstance(v, Mapping)}
        if prefix and (scalars or not tables):
            out.append(f"\n[{prefix}]")
        for k, v in scalars.items():
            out.append(f"{_key(k)} = {_value(v)}")
        for k, v in tables.items():
            emit(v, f"{prefix}.{_key(k)}" if prefix else _key(k))

    emit(data, "")
    return "\n".join(out).lstrip("\n") + "\n"
