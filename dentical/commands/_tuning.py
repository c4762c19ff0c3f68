"""The drag controller's tuning options, one definition for ``run`` and ``replay admittance``.

``--mass``, ``--damping`` and ``--deadband`` mean the same in both commands and are validated
in one place, :func:`dentical.runtime.config.run_config` (a bad value: one line naming the
option). Defaults are the drag preset's (docs/control.md#starting-values).
"""

from __future__ import annotations

import click

__all__ = ["damping_option", "deadband_option", "mass_option", "tuning_options"]

mass_option = click.option(
    "--mass", type=float, default=None, metavar="KG",
    help="Drag: translational admittance mass M (default 5 kg: τ = M/B = 50 ms).")
damping_option = click.option(
    "--damping", type=float, default=None, metavar="NS_M",
    help="Drag: translational admittance damping B (default 100 N·s/m).")
deadband_option = click.option(
    "--deadband", type=float, default=None, metavar="N",
    help="Drag: force deadband pick-up on x, y, z (default 0.4 N, 1 % of the Mini40's range; "
         "drop-out half of it; the torques keep 0.02 N·m).")


def tuning_options(command):
    """Decorate a command with ``--mass``, ``--damping`` and ``--deadband`` (in that order)."""
    for option in (deadband_option, damping_option, mass_option):
        command = option(command)
    return command
