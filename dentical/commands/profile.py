"""``dentical profile``: show the calibration profile that carries results between steps."""

from __future__ import annotations

import click

from dentical.commands._common import console, emit_json, json_option


@click.group("profile")
def profile() -> None:
    """Inspect the calibration profile (TOML) written by tcp, axis and gravity-fit."""


@profile.command("show")
@click.argument("path", type=click.Path(dir_okay=False))
@json_option
def show(path, as_json):
    """Print every section of the profile PATH."""
    from dentical.io.profile import load_profile

    data = load_profile(path, must_exist=True)
    if as_json:
        emit_json(data)
        return
    from rich.markup import escape
    from rich.tree import Tree

    tree = Tree(f"[bold]{escape(str(path))}[/bold]")

    def add(node, table, prefix=""):
        for k, v in table.items():
            if isinstance(v, dict):
                add(node.add(f"[bold]{escape('[' + prefix + k + ']')}[/bold]"), v, prefix + k + ".")
            else:
                node.add(escape(f"{k} = {_short(v)}"))

    add(tree, data)
    console().print(tree)


def _short(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list):
        return "[" + ", ".join(_short(x) for x in v) + "]"
    return repr(v) if isinstance(v, str) else str(v)
