"""Shared pieces of the CLI: options, number parsing, outputs, JSON and rich rendering, warnings.

The output convention, the same for every command:

* the result (a table, a tree) prints on standard output; ``--json`` prints JSON instead;
* ``-o FILE`` also writes the machine-readable result to FILE, atomically: JSON, or CSV for
  the batch commands (``fk --joints-file``, ``gravity-plan``); with ``--json``, a JSON FILE
  leaves standard output empty, while a batch command still prints its JSON there;
* ``-o -`` writes that machine-readable result alone to standard output (no table).

No output may be one of the command's inputs, and no two outputs may be the same file.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import click

from dentical.errors import InputError

json_option = click.option("--json", "as_json", is_flag=True,
                           help="Print machine-readable JSON instead of tables.")


def output_option(what: str = "JSON"):
    """``-o/--output``: where the machine-readable result (``what``) is also written."""
    return click.option(
        "-o", "--output", type=click.Path(dir_okay=False, allow_dash=True), default=None,
        metavar="FILE",
        help=f"Also write the result ({what}) to FILE, atomically; '-o -' writes it alone to "
             "standard output.",
    )


robot_model_option = click.option(
    "--robot-model", type=click.Path(dir_okay=False), default=None,
    help="Robot model: a DH table (.toml) or a URDF. Default: the built-in Meca500 R3.",
)
trf_option = click.option(
    "--trf", default=None, metavar="X,Y,Z,A,B,G",
    help="Tool frame in the flange frame, as SetTrf values (mm, deg).",
)

spindle_watchdog_option = click.option(
    "--spindle-watchdog", type=click.FloatRange(0.0, 60.0), default=0.1, show_default=True,
    metavar="S", help="The drive faults, stopping the motor, if dentical's CAN heartbeat stops "
                      "for this long (0x1016, 0x6007); 0 for a drive that cannot watch.")


#: a random seed: numpy takes any non-negative integer; 32 bits are plenty and print well
SEED = click.IntRange(0, 2**32 - 1)

#: |x|, |y|, |z| of a tool frame beyond this (mm) are refused as input mistakes
MAX_TRF_MM = 1.0e4
#: |α|, |β|, |γ| beyond this (deg) likewise, as joint angles are
MAX_TRF_DEG = 1.0e5


def parse_floats(text: str, n: int | None, name: str, *, bound: float | Sequence[float] | None = None,
                 unit: str = "") -> list[float]:
    """Parse ``"1,2,3"`` into finite floats; exactly ``n`` of them unless n is None.

    ``bound`` (one for all, or one per value) refuses magnitudes beyond it as input mistakes.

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
        if bound is not None:
            b = bound if isinstance(bound, (int, float)) else bound[i - 1]
            if abs(v) > b:
                u = unit if isinstance(unit, str) else unit[i - 1]
                raise InputError(f"{name}: value {i} ({v:g}) is beyond ±{b:g}{' ' + u if u else ''}; "
                                 "is it in the right unit?")
        out.append(v)
    return out


def parse_trf(text: str, name: str = "--trf") -> list[float]:
    """A tool frame ``x,y,z,α,β,γ`` (mm, deg), bounded as joint angles are."""
    return parse_floats(text, 6, name, bound=[MAX_TRF_MM] * 3 + [MAX_TRF_DEG] * 3,
                        unit=["mm"] * 3 + ["deg"] * 3)


def finite_option(name: str, value: float | None, lo: float, hi: float, unit: str = "") -> None:
    """Refuse an option value that is not finite or outside [lo, hi] (None passes)."""
    if value is None:
        return
    u = f" {unit}" if unit else ""
    if not math.isfinite(value) or not lo <= value <= hi:
        raise InputError(f"{name} {value:g}: expected {lo:g} to {hi:g}{u}")


# --- JSON ----------------------------------------------------------------------------------------


def to_jsonable(obj: Any) -> Any:
    """Convert numpy arrays and scalars (recursively) to plain Python for ``json``."""
    if hasattr(obj, "tolist"):
        return to_jsonable(obj.tolist())
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None  # JSON has no NaN/inf
    return obj


def dumps_json(obj: Any) -> str:
    return json.dumps(to_jsonable(obj), indent=2, ensure_ascii=False) + "\n"


def emit_json(obj: Any, output: str | None = None) -> None:
    """Print ``obj`` as JSON, or write it atomically to ``output`` (``-``: standard output)."""
    write_output(output or "-", dumps_json(obj))


def write_output(output: str, text: str) -> None:
    """Write a text result atomically (``-`` means standard output)."""
    if output == "-":
        sys.stdout.write(text)
        return
    from dentical.io.atomic import write_text_atomic

    write_text_atomic(output, text)


def deliver(output: str | None, as_json: bool, doc: Any, render: Callable[[], None],
            file_text: str | None = None) -> None:
    """Finish a command by the output convention (module docstring).

    Parameters
    ----------
    output : str or None
        ``-o``: a file, ``-`` or None.
    as_json : bool
        ``--json``.
    doc : dict
        The JSON document.
    render : callable
        Prints the human result (tables).
    file_text : str, optional
        What ``-o`` writes when it is not the JSON (CSV for batch commands).
    """
    text = dumps_json(doc) if file_text is None else file_text
    if output == "-":
        sys.stdout.write(text)
        return
    if output:
        write_output(output, text)
    if as_json:
        # a JSON file already holds the document; a CSV file does not, so print it as well
        if not output or file_text is not None:
            sys.stdout.write(dumps_json(doc))
        return
    render()


# --- checks before any work --------------------------------------------------------------------


def check_output_path(output: str | None, label: str = "-o") -> None:
    """Fail early, before any work, if ``output`` is a directory or its directory is missing."""
    if not output or output == "-":
        return
    from dentical.io.atomic import output_kind

    if output_kind(output) == "directory":
        raise InputError(f"{label} {output}: is a directory, expected a file name")
    parent = Path(output).parent
    if str(parent) and not parent.exists():
        raise InputError(f"{output}: directory {parent} does not exist")


def check_outputs(outputs: Mapping[str, str | None], inputs: Sequence[str | None] = ()) -> None:
    """Refuse, before any work, outputs that would destroy an input or each other.

    Parameters
    ----------
    outputs : mapping of option name to path
        ``{"-o": ..., "--plot": ..., "--profile": ...}``; None and ``-`` are skipped.
    inputs : sequence of paths
        Files the command reads (``-`` and None are skipped).
    """
    from dentical.io.atomic import same_file

    given = [(k, v) for k, v in outputs.items() if v and v != "-"]
    for label, path in given:
        check_output_path(path, label)
        for src in inputs:
            if src and src != "-" and Path(src).exists() and same_file(path, src):
                raise InputError(f"{label} {path}: is also an input of this command; refusing to "
                                 "overwrite it (write the result to another file)")
    for i, (la, a) in enumerate(given):
        for lb, b in given[i + 1:]:
            if same_file(a, b):
                raise InputError(f"{la} and {lb} name the same file ({a}): give each its own")


# --- rendering ---------------------------------------------------------------------------------


def console():
    """A rich console on standard output; not hard-wrapped at 80 columns when piped."""
    from rich.console import Console

    if sys.stdout.isatty():
        return Console(highlight=False)
    return Console(highlight=False, width=1000, soft_wrap=True)


#: remedy key of a library error or advice (dentical.errors) -> how to do it on the command line
REMEDIES: dict[str, str] = {
    "tcp": "run 'dentical tcp POSES.csv --profile P --name NAME'",
    "axis": "run 'dentical axis --profile P'",
    "gravity": "run 'dentical gravity-fit STATIC.csv --profile P'",
    "force": "add --force to accept it",
    "robust": "rerun with --robust to reject them",
    "holdout": "lower --holdout",
    "frame": "give --frame base or tool",
}


def remedy_hint(obj: Any) -> str:
    """`` (how to fix it on the command line)`` for an error or advice with a remedy key."""
    hint = REMEDIES.get(getattr(obj, "remedy", None) or "")
    return f" ({hint})" if hint else ""


def warn(message: str) -> None:
    """One warning line on standard error (never mixed into JSON on stdout)."""
    click.echo(f"dentical: warning: {message}{remedy_hint(message)}", err=True)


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


def trf_from_options(trf: str | None, profile_path: str | None) -> list[float] | None:
    """The tool frame as SetTrf values (mm, deg): ``--trf``, else ``[axis].settrf`` of the profile.

    Returns None when neither is given. A profile given without a usable ``[axis]`` is an
    error: the user asked for its tool frame. A stale ``[axis]`` (its tips changed since) warns.
    """
    if trf is not None:
        return parse_trf(trf)
    if profile_path is None:
        return None
    from dentical.io.profile import load_profile

    prof = load_profile(profile_path, must_exist=True)
    axis = prof.require_axis()
    for w in prof.stale_axis_warnings():
        warn(w)
    return axis.settrf_mm_deg
