"""``dentical synth``: reproducible synthetic sample data (fixed seeds)."""

from __future__ import annotations

import click

from dentical.commands._lazy import LazyGroup

SYNTH_COMMANDS = {
    "tcp": ("dentical.commands.synth_tcp:synth_tcp", "Touch poses of one point (TCP and axis data)."),
    "gravity": (
        "dentical.commands.synth_gravity:synth_gravity",
        "Static F/T samples of the handpiece at planned poses.",
    ),
}


@click.group(cls=LazyGroup, lazy=SYNTH_COMMANDS)
def synth() -> None:
    """Generate reproducible synthetic sample data (the files in data/ come from here)."""
