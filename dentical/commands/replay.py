"""``dentical replay``: recorded rig data through the same controller code that runs live."""

from __future__ import annotations

import click

from dentical.commands._lazy import LazyGroup

SUBCOMMANDS = {
    "rotation": ("dentical.commands.replay_rotation:rotation",
                 "The file-rotation state machine on a recorded motor-current trace."),
    "admittance": ("dentical.commands.replay_admittance:admittance",
                   "Wrench processing, admittance and velocity mapping on a recorded drag log."),
}


@click.group(cls=LazyGroup, lazy=SUBCOMMANDS)
def replay() -> None:
    """Replay recorded rig data open-loop through the live controllers."""
