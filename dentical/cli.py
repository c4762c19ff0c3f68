"""The ``dentical`` command line: a thin, lazily loaded shell over the library.

Each command lives in ``dentical/commands/<name>.py`` and is imported only when invoked, so
``dentical --help`` starts without numpy, scipy, sympy, matplotlib or Pinocchio. Commands
only parse options and render results; the work is done by library functions.
"""

from __future__ import annotations

import importlib
import os
import sys

import click

from dentical import __version__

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
    "synth": ("dentical.commands.synth:synth", "Generate reproducible synthetic sample data."),
    "profile": ("dentical.commands.profile:profile", "Show the calibration profile (TOML)."),
}


class LazyGroup(click.Group):
    """A click group whose subcommands are imported on first use.

    ``lazy`` maps a command name to ``(\"module:attribute\", short help)``.
    """

    def __init__(self, *args, lazy: dict[str, tuple[str, str]] | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.lazy = dict(lazy or {})

    def list_commands(self, ctx):
        return sorted(set(super().list_commands(ctx)) | set(self.lazy))

    def get_command(self, ctx, name):
        if name in self.commands:
            return self.commands[name]
        if name not in self.lazy:
            return None
        module, attr = self.lazy[name][0].split(":")
        cmd = getattr(importlib.import_module(module), attr)
        self.add_command(cmd, name)
        return cmd

    def format_commands(self, ctx, formatter):
        rows = []
        for name in self.list_commands(ctx):
            if name in self.lazy:
                rows.append((name, self.lazy[name][1]))
            else:
                cmd = self.commands[name]
                rows.append((name, cmd.get_short_help_str(formatter.width)))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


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
            _fail(str(exc), exc.exit_code)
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


@click.group(cls=DenticalGroup, lazy=COMMANDS, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="dentical")
def cli() -> None:
    """dentical: calibration, kinematics and control for robot-assisted root-canal treatment.

    Poses are Mecademic's: x, y, z in mm and α, β, γ in degrees (mobile XYZ).
    Every command takes --json for scripting.
    """


def main() -> None:
    """Console-script entry point."""
    cli.main()


if __name__ == "__main__":  # pragma: no cover
    main()
