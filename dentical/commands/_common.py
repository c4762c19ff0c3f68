"""Shared pieces of the CLI: options, number parsing, JSON and rich rendering, warnings."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import click

from dentical.errors import InputError

json_option = click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON.")
output_option = click.option(
    "-o", "--output", type=click.Path(dir_okay=False), default=None,
    help="Write the result to this file (atomically) instead of standard output.",
)
robot_model_option = click.option(
    "--robot-model", type=click.Path(dir_okay=False), default=None,
    help="Robot model: a DH table (.toml) or a URDF. Default: the built-in Meca500 R3.",
)
trf_option = click.option(
    "--trf", default=None, metavar="X,Y,Z,A,B,G",
    help="Tool frame in the flange frame, as SetTrf values (mm, deg).",
)


def parse_floats(text: str, n: int | None, name: str) -> list[float]:
    """Parse ``"1,2,3"`` into floats; exactly ``n`` of them unless n is None.

    Raises
    ------
    InputError
        Naming the option and the offending value.
    """
    parts = [p.strip() for p in str(text).replace(";", ",").split(",")]
    if parts == [""]:
        parts = []
    if n is not None and len(parts) != n:
        raise InputError(f"{name}: expected {n} comma-separated numbers, got {len(parts)} ({text!r})")
    out = []
    for i, p in enumerate(parts, start=1):
        try:
            v = float(p)
        except ValueError:
            raise InputError(f"{name}: value {i} ({p!r}) is not a number") from None
        if not math.isfinite(v):
            raise InputError(f"{name}: value {i} ({p!r}) is not finite")
        out.append(v)
    return out


def to_jsonable(obj: Any) -> Any:
    """Convert numpy arrays and scalars (recursively) to plain Python for ``json``."""
    if hasattr(obj, "tolist"):
        return to_jsonable(obj.tolist())
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None  # JSON has no NaN/inf
    return obj


def dumps_json(obj: Any) -> str:
    return json.dumps(to_jsonable(obj), indent=2) + "\n"


def emit_json(obj: Any, output: str | None = None) -> None:
    """Print ``obj`` as JSON, or write it atomically to ``output``."""
    text = dumps_json(obj)
    if output and output != "-":
        from dentical.io.atomic import write_text_atomic

        write_text_atomic(output, text)
    else:
        sys.stdout.write(text)


def write_output(output: str, text: str) -> None:
    """Write a text result atomically (``-`` means standard output)."""
    if output == "-":
        sys.stdout.write(text)
        return
    from dentical.io.atomic import write_text_atomic

    write_text_atomic(output, text)


def console():
    """A rich console on standard output."""
    from rich.console import Console

    return Console(highlight=False)


def warn(message: str) -> None:
    """One warning line on standard error (never mixed into JSON on stdout)."""
    click.echo(f"dentical: warning: {message}", err=True)


def make_table(
    title: str, columns: Sequence[str], rows: Sequence[Sequence[Any]], markup: bool = False, **kw
):
    """A rich table with right-aligned numeric columns after the first.

    Cells are escaped (so ``"x [mm]"`` prints as is) unless ``markup`` is True.
    """
    from rich.markup import escape
    from rich.table import Table

    kw.setdefault("min_width", len(title) + 2)  # keep the title on one line
    table = Table(title=escape(title), title_justify="left", **kw)
    for i, c in enumerate(columns):
        table.add_column(escape(c), justify="left" if i == 0 else "right")
    for r in rows:
        table.add_row(*[str(x) if markup else escape(str(x)) for x in r])
    return table


def fmt(v: float, digits: int = 4) -> str:
    """Fixed-point number for tables (no scientific notation for ordinary values)."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    if abs(v) >= 1e7:
        return f"{v:.{digits}g}"
    if abs(v) < 0.5 * 10 ** (-digits):
        v = 0.0  # no "-0.0000" or 1e-17 round-off noise in tables
    return f"{v:.{digits}f}"


def check_output_path(output: str | None) -> None:
    """Fail early, before any work, if ``output``'s directory does not exist."""
    if output and output != "-":
        parent = Path(output).parent
        if str(parent) and not parent.exists():
            raise InputError(f"{output}: directory {parent} does not exist")


def trf_from_options(trf: str | None, profile_path: str | None, strict: bool = True):
    """The tool frame as SetTrf values (mm, deg): ``--trf``, else ``[axis].settrf`` of the profile.

    Returns None when neither gives one. With ``strict``, a profile without a usable
    ``[axis].settrf`` is an error (the user asked for it); otherwise it is ignored.
    """
    if trf is not None:
        return parse_floats(trf, 6, "--trf")
    if profile_path is None:
        return None
    from dentical.io.profile import load_profile

    axis = load_profile(profile_path, must_exist=strict).get("axis")
    v = axis.get("settrf") if isinstance(axis, dict) else None
    if isinstance(v, list) and len(v) == 6:
        return [float(x) for x in v]
    if strict:
        what = "no [axis] section" if axis is None else "[axis] has no settrf = [x, y, z, α, β, γ]"
        raise InputError(f"{profile_path}: {what} (run 'dentical axis --profile' first)")
    return None
