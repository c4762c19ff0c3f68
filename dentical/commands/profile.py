"""``dentical profile``: show the calibration profile that carries results between steps."""

from __future__ import annotations

import click

from dentical.commands._common import emit_json, json_option


@click.group("profile")
def profile() -> None:
    """Inspect the calibration profile (TOML) written by tcp, axis and gravity-fit."""


@profile.command("show")
@click.argument("path", type=click.Path(dir_okay=False))
@json_option
def show(path, as_json):
    """Check the profile PATH and print it as TOML (values in the units their keys name).

    --json prints the same values as JSON. A profile with a bad key is refused, naming it.
    """
    import sys

    from dentical.io.profile import load_profile

    prof = load_profile(path, must_exist=True)
    if as_json:
        emit_json(prof.data)
        return
    from pathlib import Path

    text = Path(path).read_text(encoding="utf-8-sig")
    if sys.stdout.isatty():
        from rich.syntax import Syntax

        from dentical.commands._common import console

        console().print(Syntax(text, "toml", theme="ansi_dark", background_color="default"))
    else:
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
