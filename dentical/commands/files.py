"""``dentical files``: the file logbook, each NiTi file's uses, revolutions, reversals and fatigue."""

from __future__ import annotations

import click

from dentical.commands._common import (
    check_outputs,
    console,
    deliver,
    fmt,
    json_option,
    make_table,
    output_option,
    warn,
)

# the limits' defaults, repeated here so that `files --help` does not import the library
# (tests/commands/test_files_cli.py checks that they agree with dentical.io.logbook)
DAMAGE_LIMIT = 0.5
REVERSAL_LIMIT = 20


def logbook_option(f):
    """``--logbook PATH``: the database (default from the environment, docs/logbook.md)."""
    return click.option(
        "--logbook", "logbook_path", type=click.Path(dir_okay=False), default=None,
        metavar="PATH",
        help="The logbook (default $DENTICAL_LOGBOOK, else $XDG_DATA_HOME/dentical/"
             "logbook.sqlite, else ~/.local/share/dentical/logbook.sqlite).")(f)


def _path(ctx: click.Context, given: str | None):
    """The subcommand's --logbook, else the group's, else the default."""
    from pathlib import Path

    from dentical.io.logbook import default_path

    given = given or (ctx.obj or {}).get("logbook")
    return Path(given) if given else default_path()


def _limit_options(f):
    f = click.option("--reversal-limit", type=click.IntRange(1, 10**9), default=REVERSAL_LIMIT,
                     show_default=True, metavar="N",
                     help="Warn when a file has been reversed out of this many jams.")(f)
    return click.option("--damage-limit", type=click.FloatRange(0.0, 10.0, min_open=True),
                        default=DAMAGE_LIMIT, show_default=True, metavar="D",
                        help="Warn when a file's fatigue damage (Miner's sum, fracture at 1) "
                             "reaches D.")(f)


@click.group("files", invoke_without_command=True)
@logbook_option
@_limit_options
@json_option
@output_option()
@click.pass_context
def files(ctx, logbook_path, damage_limit, reversal_limit, as_json, output):
    """The file logbook: every file's uses, revolutions, reversals, peak torque and fatigue.

    `dentical run --sim --file-id ID` records each run of a file; without a subcommand this
    lists every file, and warns (on stderr) about files past the damage or reversal limit.

    \b
    Examples:
      dentical files
      dentical files show F-0042
      dentical files retire F-0042 --reason "unwound flutes"
    """
    # a subcommand takes the group's --logbook and --json too (`files --json show ID`)
    ctx.obj = {"logbook": logbook_path, "json": as_json}
    if ctx.invoked_subcommand is not None:
        return
    from dentical.io.logbook import Logbook, over_limits

    path = _path(ctx, logbook_path)
    check_outputs({"-o": output}, inputs=[str(path)])
    with Logbook(path, create=False) as book:
        recs = book.files()
    if not path.exists():
        warn(f"no logbook at {path} yet: 'dentical run --sim --file-id ID' starts one")
    rows = []
    for r in recs:
        over = [] if r.retired else over_limits(r, damage_limit, reversal_limit)
        for line in over:
            warn(line)
        rows.append({**r.as_dict(), "over_limits": over})
    doc = {"logbook": str(path), "limits": {"damage": damage_limit, "reversals": reversal_limit},
           "files": rows}
    deliver(output, as_json, doc, lambda: _render_list(doc))


@files.command("show")
@click.argument("file_id", metavar="ID")
@logbook_option
@json_option
@output_option()
@click.pass_context
def show(ctx, file_id, logbook_path, as_json, output):
    """One file's runs, oldest first (unknown ID: exit 2)."""
    from dentical.io.logbook import Logbook

    path = _path(ctx, logbook_path)
    check_outputs({"-o": output}, inputs=[str(path)])
    with Logbook(path, create=False) as book:
        rec = book.require_file(file_id)
        runs = book.runs(file_id)
    doc = {"logbook": str(path), "file": rec.as_dict(), "runs": [r.as_dict() for r in runs]}
    deliver(output, as_json or ctx.obj["json"], doc, lambda: _render_show(doc))


@files.command("retire")
@click.argument("file_id", metavar="ID")
@click.option("--reason", default=None, help="Why it was discarded (kept in the logbook).")
@logbook_option
@json_option
@click.pass_context
def retire(ctx, file_id, reason, logbook_path, as_json):
    """Mark a file discarded: `dentical run --file-id` refuses it from now on (unknown ID: exit 2)."""
    from dentical.io.logbook import Logbook

    path = _path(ctx, logbook_path)
    with Logbook(path, create=False) as book:
        before = book.require_file(file_id)
        rec = book.retire(file_id, reason)
    if before.retired:
        warn(f"file {file_id!r} was already retired on {before.retired_at}; kept as it was")
    doc = {"logbook": str(path), "file": rec.as_dict()}
    deliver(None, as_json or ctx.obj["json"], doc, lambda: console().print(
        f"retired file {rec.id!r} on {rec.retired_at}"
        + (f" ({rec.retire_reason})" if rec.retire_reason else "")
        + f" after {rec.uses} runs, damage {rec.damage:.3f}"))


def _uses(f: dict) -> str:
    return f"{f['uses']}" + (f" ({f['interrupted']} interrupted)" if f["interrupted"] else "")


def _render_list(doc: dict) -> None:
    c = console()
    if not doc["files"]:
        c.print(f"no files in {doc['logbook']}")
        return
    rows = [(f["id"], f["status"] + (" — over limit" if f["over_limits"] else ""), _uses(f),
             fmt(f["revolutions"], 1), f["reversals"], fmt(f["peak_torque_Ncm"], 2),
             fmt(f["damage"], 4), f["last_used"] or "—") for f in doc["files"]]
    lim = doc["limits"]
    c.print(make_table(f"File logbook {doc['logbook']} (limits: damage {lim['damage']:g}, "
                       f"{lim['reversals']} reversals)",
                       ("file", "status", "uses", "revolutions", "reversals",
                        "peak torque [N·cm]", "damage (Miner)", "last used"), rows))


def _render_show(doc: dict) -> None:
    f = doc["file"]
    c = console()
    head = [("status", f["status"] + (f" on {f['retired_at']}" if f["retired"] else "")),
            ("uses", _uses(f)), ("revolutions", fmt(f["revolutions"], 1)),
            ("reversals", str(f["reversals"])),
            ("peak torque", f"{fmt(f['peak_torque_Ncm'], 2)} N·cm"),
            ("fatigue damage (Miner's sum)", f"{fmt(f['damage'], 4)} (fracture at 1)")]
    if f["retire_reason"]:
        head.append(("retired because", f["retire_reason"]))
    c.print(make_table(f"File {f['id']} (since {f['created']})", ("", "value"), head))
    if not doc["runs"]:
        c.print("no runs recorded")
        return
    rows = [(r["id"], r["started"], f"{r['mode']} ({r['kind']}, seed {r['seed']})",
             fmt(r["run_seconds"], 1), fmt(r["revolutions"], 1), r["reversals"],
             fmt(r["peak_torque_Ncm"], 2), fmt(r["damage"], 4), r["stop_reason"] or "—",
             r["status"]) for r in doc["runs"]]
    c.print(make_table("Runs", ("run", "started", "mode", "time [s]", "revolutions",
                                "reversals", "peak torque [N·cm]", "damage added", "stop",
                                "status"), rows))
