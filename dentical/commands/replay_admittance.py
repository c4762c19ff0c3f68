"""``dentical replay admittance``: a recorded drag log through the live drag controller."""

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
from dentical.commands._tuning import tuning_options


@click.command("admittance")
@click.argument("log", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--profile", type=click.Path(dir_okay=False), required=True,
              help="Calibration profile: [axis] (the tool frame, required) and [gravity] (the "
                   "payload; without it the wrench is biased on the first 0.1 s).")
@tuning_options
@json_option
@output_option("CSV: per row t, the tip wrench, the twist, the joint velocities, the flags")
def admittance(log, profile, mass, damping, deadband, as_json, output):
    """Replay LOG (t, j1..j6, fx..tz; any `run --log`) through the drag controller, open loop.

    Each row goes through the compensation, tare, low-pass and deadband, admittance, velocity
    mapping and supervisor that `dentical run --mode drag` uses, with --mass, --damping and
    --deadband as there. The summary says where the deadband held the tool, where a clamp
    acted, and whether the supervisor would have stopped the run (and when).

    \b
    Examples:
      dentical replay admittance data/sample_drag/drag_log.csv --profile data/sample_drag/dentibot.toml
      dentical replay admittance drag.csv --profile P --damping 60 -o out/replay.csv --json
    """
    check_outputs({"-o": output}, inputs=[log, profile])
    from dentical.io.profile import load_profile
    from dentical.runtime.replay_admittance import read_drag_log, replay_admittance, replay_config

    prof = load_profile(profile, must_exist=True)
    prof.require_axis()
    for w in prof.stale_axis_warnings():
        warn(w)
    cfg = replay_config(prof, mass=mass, damping=damping, deadband=deadband)
    data = read_drag_log(log)
    for note in cfg.notes:
        warn(note)
    res = replay_admittance(data, cfg)
    doc = res.document()
    if output and output != "-":
        doc["output"] = output
    deliver(output, as_json, doc, lambda: _render(doc),
            file_text=res.csv_text() if output else None)


def _render(doc: dict) -> None:
    n = doc["n_rows"]

    def share(k: int) -> str:
        return f"{k} of {n} rows ({100.0 * k / n:.1f} %)"

    stop = ("none" if doc["stop_reason"] is None
            else f"{doc['stop_reason']} at t = {doc['stop_t_s']:.3f} s: {doc['stop_detail']}")
    rows = [
        ("log", f"{doc['log']}: {n} rows at {doc['rate_hz']:g} Hz"),
        ("tare (commands zero)", f"first {doc['tare_s']:g} s"),
        ("admittance", f"M = {doc['mass_kg']:g} kg, B = {doc['damping_Ns_m']:g} N·s/m, "
                       f"deadband {doc['deadband_N']:g} N"),
        ("largest contact force", f"{fmt(doc['max_force_N'], 3)} N"),
        ("largest commanded speed", f"{fmt(doc['max_speed_mm_s'], 2)} mm/s"),
        ("deadband held the tool", share(doc["deadband_rows"])),
        ("a clamp acted", share(doc["clamped_rows"])),
        ("supervisor stop", stop),
    ]
    if doc.get("output"):
        rows.append(("output", doc["output"]))
    console().print(make_table("dentical replay admittance", ("", "value"), rows))
