"""``dentical replay rotation``: the file-rotation guard, open-loop, on a recorded current trace."""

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
from dentical.commands._tuning import rotation_extra_options, rotation_options


@click.command("rotation")
@click.argument("trace", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--rate", "rate_hz", type=float, default=None, metavar="HZ",
              help="Sample rate of a trace without a time column (Hz).")
@click.option("--motor-start", "motor_start_s", type=float, default=None, metavar="S",
              help="Time of the motor start (s): the guard starts there. Default: the first "
                   "sample, or where a run log's rotation column leaves IDLE.")
@rotation_options  # the same --threshold-mA, --debounce-ms, --reverse-deg as `run`
@rotation_extra_options
@click.option("--no-reverse", is_flag=True,
              help="Count the jams without reversing (the guard stays in CUT).")
@click.option("--plot", type=click.Path(dir_okay=False), default=None, metavar="PNG",
              help="Draw the trace, the threshold, the reversals and the ignored spikes.")
@json_option
@output_option("the state at every sample, CSV")
def rotation(trace, rate_hz, motor_start_s, threshold_mA, debounce_ms, reverse_deg, reverse_ms, max_reversals,
             window_s, no_reverse, plot, as_json, output):
    """Run the file-rotation state machine on a recorded motor-current trace.

    TRACE.csv has a current column (current_mA, current_A; plain current is mA) and a time
    column t (s; t_ms...) or, without one, give --rate. Other columns are kept and ignored.
    '-' reads stdin. The guard is the one `dentical run` uses, started at the motor start
    (the first sample, --motor-start, or a `run --log` file's own).

    \b
    Examples:
      dentical replay rotation data/sample_traces/rotation_trace.csv
      dentical replay rotation trace.csv --threshold-mA 500 --plot out/replay.png
      dentical replay rotation trace.csv -o out/states.csv --json
    """
    check_outputs({"-o": output, "--plot": plot}, inputs=[trace])
    from dentical.runtime.config import rotation_params
    from dentical.runtime.replay_rotation import read_trace, replay_rotation

    params = rotation_params(reverse=not no_reverse, threshold_mA=threshold_mA,
                             debounce_ms=debounce_ms, reverse_deg=reverse_deg,
                             reverse_ms=reverse_ms, max_reversals=max_reversals,
                             window_s=window_s)
    tr = read_trace(trace, rate_hz, motor_start_s)
    for w in tr.warnings:
        warn(w)
    result = replay_rotation(tr, params)
    doc = result.document()
    if plot:  # first: the step most likely to fail, and then nothing else is written
        from dentical.plots.replay import plot_rotation_replay

        plot_rotation_replay(result, plot)
    file_text = result.states_csv() if output else None

    def render():
        _render(doc)
        for label, path in (("states", output), ("plot", plot)):
            if path:
                console().print(f"wrote {label}: {path}", markup=False)

    deliver(output, as_json, doc, render, file_text=file_text)


def _render(doc: dict) -> None:
    c = console()
    rows = [("samples", f"{doc['n_samples']} at {doc['rate_hz']:.4g} Hz "
                        f"({doc['duration_s']:.3f} s)"),
            ("motor start", f"{doc['motor_start_s']:.3f} s"),
            ("threshold", f"{fmt(doc['threshold_mA'], 0)} mA for {fmt(doc['debounce_ms'], 1)} ms"),
            ("reversals", str(doc["n_reversals"])),
            ("jams detected", str(doc["jams"])),
            ("spikes ignored", str(doc["spikes_ignored"])),
            ("retracts", str(doc["retracts"])),
            ("final state", doc["final_state"])]
    c.print(make_table(f"dentical replay rotation {doc['source']}", ("", "value"), rows))
    if doc["reversals"]:
        c.print(make_table("reversals (the excursion behind each)",
                           ("#", "t [s]", "peak [mA]", "duration [ms]"),
                           [(k, fmt(e["t_s"], 3), fmt(e["peak_mA"], 0), fmt(e["duration_ms"], 1))
                            for k, e in enumerate(doc["reversals"], start=1)]))
