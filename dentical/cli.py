"""The ``dentical`` command line: a thin, lazily loaded shell over the library.

Each command lives in ``dentical/commands/<name>.py`` and is imported only when invoked, so
``dentical --help`` starts without numpy, scipy, sympy, matplotlib or Pinocchio. Commands
only parse options and render results; the work is done by library functions.
"""

from __future__ import annotations

import os
import sys
import warnings

import click

from dentical import __version__
from dentical.commands._lazy import LazyGroup

# name -> (module:attribute, one-line help shown by --help without importing the module)
COMMANDS: dict[str, tuple[str, str]] = {
    "fk": ("dentical.commands.kinematics:fk", "Forward kinematics: flange or tool pose (mm, deg)."),
    "jacobian": (
        "dentical.commands.kinematics:jacobian_cmd",
        "Jacobian in the base, flange, tool or analytic frame.",
    ),
    "kinematics": (
        "dentical.commands.kinematics_group:kinematics",
        "Symbolic derivation and cross-checks (numpy, sympy, Pinocchio).",
    ),
    "tcp": ("dentical.commands.tcp:tcp", "Tool-centre point from N touches of one point."),
    "axis": ("dentical.commands.axis:axis", "Insertion axis from two or more file lengths → SetTrf."),
    "gravity-fit": (
        "dentical.commands.gravity:gravity_fit",
        "Sensor bias, tool mass and centre of mass from static poses.",
    ),
    "gravity-plan": (
        "dentical.commands.gravity:gravity_plan",
        "Plan well-conditioned static poses for gravity-fit.",
    ),
    "run": ("dentical.commands.run:run", "Drag or drill under admittance control (--sim)."),
    "replay": ("dentical.commands.replay:replay",
               "Replay recorded rig data through the live controllers (rotation, admittance)."),
    "plot": ("dentical.commands.plot:plot", "Plot a run log: forces, depth, current, states (PNG)."),
    "experiment": ("dentical.commands.experiment:experiment",
                   "The design document's experiments, many seeded simulations (admittance, ...)."),
    "files": ("dentical.commands.files:files", "The file logbook: each NiTi file's uses and fatigue."),
    "synth": ("dentical.commands.synth:synth", "Generate reproducible synthetic sample data."),
    "profile": ("dentical.commands.profile:profile", "Show the calibration profile (TOML)."),
    "robot": ("dentical.commands.robot:robot", "The Meca500 arm: check its connection, state and FK."),
    "ft": ("dentical.commands.ft:ft", "The Net F/T force/torque sensor: mean, noise, rate."),
    "spindle": ("dentical.commands.spindle:spindle", "The CiA 402 spindle drive over CANopen: check it."),
    "record": ("dentical.commands.record:record",
               "Record poses and averaged wrenches for tcp and gravity-fit."),
}


def _fail(message: str, code: int) -> None:
    click.echo(f"dentical: error: {message}", err=True)
    sys.exit(code)


class DenticalGroup(LazyGroup):
    """Top-level group: every failure becomes one line on stderr and a non-zero exit.

    Exit codes: 2 bad input or usage (also degenerate geometry), 3 device, 1 internal error.
    ``DENTICAL_DEBUG=1`` shows the traceback of internal errors.
    """

    def main(self, args=None, prog_name=None, **extra):
        from dentical.errors import DenticalError

        extra.pop("standalone_mode", None)
        # results are checked for finiteness where they are made; numpy's floating-point
        # RuntimeWarnings are noise on a terminal, never the message
        warnings.filterwarnings("ignore", category=RuntimeWarning)
        try:
            rv = super().main(args=args, prog_name=prog_name or "dentical",
                              standalone_mode=False, **extra)
        except click.exceptions.Exit as exc:
            sys.exit(exc.exit_code)
        except click.Abort:
            _fail("aborted", 130)
        except click.UsageError as exc:
            hint = ""
            if exc.ctx is not None:
                hint = f" (see '{exc.ctx.command_path} --help')"
            _fail(exc.format_message() + hint, exc.exit_code)
        except click.ClickException as exc:
            _fail(exc.format_message(), exc.exit_code)
        except DenticalError as exc:
            from dentical.commands._common import remedy_hint

            _fail(str(exc) + remedy_hint(exc), exc.exit_code)
        except BrokenPipeError:
            sys.exit(0)
        except (ConnectionError, TimeoutError) as exc:
            _fail(f"device unreachable: {exc.strerror or exc}", 3)
        except OSError as exc:
            # the file system said no (missing directory, permission, full disk): a user problem
            where = f"{exc.filename}: " if exc.filename else ""
            _fail(f"{where}{exc.strerror or exc}", 2)
        except KeyboardInterrupt:
            _fail("interrupted", 130)
        except Exception as exc:  # noqa: BLE001 - the last line of defence: no tracebacks
            if os.environ.get("DENTICAL_DEBUG"):
                raise
            _fail(f"internal error: {type(exc).__name__}: {exc} (DENTICAL_DEBUG=1 shows where)", 1)
        sys.exit(rv if isinstance(rv, int) else 0)


@click.group(cls=DenticalGroup, lazy=COMMANDS, invoke_without_command=True,
             context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="dentical")
@click.pass_context
def cli(ctx: click.Context) -> None:
    """dentical: calibration, kinematics and control for robot-assisted root-canal treatment.

    Poses are Mecademic's: x, y, z in mm and α, β, γ in degrees (mobile XYZ).
    Every command takes --json for scripting, and -o FILE to also write its result
    (JSON, or CSV for batch commands; '-o -': that result alone on standard output).
    """
    if ctx.invoked_subcommand is None:
        click.echo(ctx.get_help())


def main() -> None:
    """Console-script entry point."""
    cli.main()


if __name__ == "__main__":  # pragma: no cover
    main()
