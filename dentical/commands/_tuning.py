"""The controllers' tuning options, defined once for ``run`` and the replays.

* drag: ``--mass``, ``--damping`` and ``--deadband`` (``run``, ``replay admittance``), validated
  in :func:`dentical.runtime.config.run_config`; defaults are the drag preset's
  (docs/control.md#starting-values);
* the file-rotation guard: ``--threshold-mA``, ``--debounce-ms``, ``--reverse-deg`` and
  ``--reverse-ms``, ``--max-reversals``, ``--window`` (``run``, ``replay rotation``), validated
  in :func:`dentical.runtime.config.rotation_params` (docs/control.md#state-machine).

A bad value is refused in one line naming the option, the same in every command.
"""

from __future__ import annotations

import click

__all__ = [
    "damping_option",
    "deadband_option",
    "mass_option",
    "rotation_extra_options",
    "rotation_options",
    "tuning_options",
]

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


def rotation_options(f):
    """The file-rotation guard's options, shared by ``run`` and ``replay rotation``.

    ``--threshold-mA``, ``--debounce-ms``, ``--reverse-deg``: the names, defaults and help are
    defined once here; the values are validated by
    :func:`dentical.runtime.config.rotation_params` (docs/control.md#state-machine).
    """
    for opt in reversed((
        click.option("--threshold-mA", "threshold_mA", type=float, default=400.0,
                     show_default=True,
                     help="Motor current over which the file counts as jammed (mA)."),
        click.option("--debounce-ms", type=float, default=5.0, show_default=True,
                     help="How long the current must stay over the threshold (ms)."),
        click.option("--reverse-deg", type=float, default=90.0, show_default=True,
                     help="Reverse by this angle (deg) when jammed."),
    )):
        f = opt(f)
    return f


def rotation_extra_options(f):
    """More of the rotation guard: ``--reverse-ms``, ``--max-reversals``, ``--window``.

    :func:`dentical.runtime.config.rotation_params` takes them too; ``replay rotation`` has
    them (a command adds both decorators to have all six).
    """
    for opt in reversed((
        click.option("--reverse-ms", type=float, default=None, metavar="MS",
                     help="Also end a reversal after this time (ms); the first of angle and "
                          "time reached ends it."),
        click.option("--max-reversals", type=click.IntRange(1, 1000), default=3,
                     show_default=True,
                     help="Reversals within --window that end in RETRACT (stop and alarm)."),
        click.option("--window", "window_s", type=float, default=2.0, show_default=True,
                     metavar="S", help="Window for --max-reversals (s)."),
    )):
        f = opt(f)
    return f
