"""``dentical plot LOG.csv``: a run log drawn as one PNG (forces, depth, current, states)."""

from __future__ import annotations

import click

from dentical.commands._common import (
    check_outputs,
    console,
    deliver,
    finite_option,
    fmt,
    json_option,
    make_table,
)

#: |--from|, |--to| beyond this (s) are refused, as the reader refuses such times
MAX_T = 1.0e10


@click.command("plot")
@click.argument("log", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None, metavar="PNG",
              help="The figure, written atomically. Default: the log's name with .png, beside "
                   "it (required when the log comes from standard input).")
@click.option("--from", "t_from", type=float, default=None, metavar="S",
              help="Draw from this time of the log on (s).")
@click.option("--to", "t_to", type=float, default=None, metavar="S",
              help="Draw up to this time of the log (s).")
@click.option("--threshold-mA", "threshold_mA", type=float, default=400.0, show_default=True,
              help="The jam threshold to draw: the run's --threshold-mA (the log does not "
                   "record it).")
@click.option("--force-limit", type=float, default=None, metavar="N",
              help="The hard force limit to draw: the run's --force-limit (default 5 N, soft "
                   "3 N).")
@json_option
def plot(log, output, t_from, t_to, threshold_mA, force_limit, as_json):
    """Draw a 'dentical run --log' file: tip force and torque, depth, motor current with the
    jam threshold and the reversals, and the rotation, drill and safety states.

    The summary of what was drawn (rows, reversals, the stop, the peaks) prints as a table,
    or as JSON with --json. Columns, states and stop reasons: docs/logs.md.

    \b
    Examples:
      dentical plot out/drill.csv                    # writes out/drill.png
      dentical plot out/drill.csv -o out/jam.png --from 12 --to 15 --json
    """
    from pathlib import Path

    from dentical.errors import InputError

    if output is None:
        if log == "-":
            raise InputError("a log from standard input needs -o PNG")
        output = str(Path(log).with_suffix(".png"))
    if output == "-":
        raise InputError("-o -: a PNG does not go to standard output; name a file")
    finite_option("--from", t_from, -MAX_T, MAX_T, "s")
    finite_option("--to", t_to, -MAX_T, MAX_T, "s")
    check_outputs({"-o": output}, inputs=[log])
    from dentical.plots.run_log import drawn_limits, plot_run_log, read_run_log, summarize

    limits, threshold = drawn_limits(threshold_mA, force_limit)
    run_log = read_run_log(log).window(t_from, t_to)
    plot_run_log(run_log, output, limits=limits, threshold=threshold)
    s = summarize(run_log)
    doc = {
        "log": log, "plot": output, "mode": s.mode, "rows": s.rows,
        "t_start_s": s.t_start, "t_end_s": s.t_end, "duration_s": s.duration,
        "period_s": s.period, "reversals": s.reversals,
        "reversal_times_s": list(s.reversal_times), "retract": s.retract,
        "stop_reason": s.stop_reason, "stop_time_s": s.stop_time,
        "max_force_N": s.max_force, "max_torque_Nmm": s.max_torque * 1e3,
        "max_depth_mm": s.max_depth * 1e3, "max_current_mA": s.max_current * 1e3,
        "threshold_mA": threshold * 1e3, "force_soft_N": limits.force_soft,
        "force_hard_N": limits.force_hard,
    }
    deliver(None, as_json, doc, lambda: _render(doc))


def _render(doc: dict) -> None:
    stop = ("none in the log" if doc["stop_reason"] is None
            else f"{doc['stop_reason']} at {doc['stop_time_s']:.3f} s")
    rows = [("rows", f"{doc['rows']} (one every {fmt(doc['period_s'] * 1e3, 1)} ms)"),
            ("time", f"{fmt(doc['t_start_s'], 3)} to {fmt(doc['t_end_s'], 3)} s "
                     f"({fmt(doc['duration_s'], 3)} s)"),
            ("safety stop", stop),
            ("largest tip force", f"{fmt(doc['max_force_N'], 2)} N "
                                  f"(limits {doc['force_soft_N']:g} / {doc['force_hard_N']:g} N)"),
            ("largest tip torque", f"{fmt(doc['max_torque_Nmm'], 2)} N·mm")]
    if doc["mode"] == "drill":
        rows += [("reversals", str(doc["reversals"]) + (", then RETRACT" if doc["retract"]
                                                        else "")),
                 ("deepest", f"{fmt(doc['max_depth_mm'], 2)} mm"),
                 ("largest current", f"{fmt(doc['max_current_mA'], 0)} mA "
                                     f"(threshold {doc['threshold_mA']:g} mA)")]
    c = console()
    c.print(make_table(f"dentical plot {doc['log']} ({doc['mode']})", ("", "value"), rows))
    c.print(f"wrote {doc['plot']}")
