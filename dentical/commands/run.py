"""``dentical run --sim``: drag or drill under admittance control, with the safety supervisor."""

from __future__ import annotations

import click

from dentical.commands._common import (
    SEED,
    check_outputs,
    console,
    deliver,
    fmt,
    json_option,
    make_table,
    output_option,
    spindle_watchdog_option,
    warn,
)
from dentical.commands._tuning import rotation_extra_options, rotation_options, tuning_options
from dentical.commands.files import logbook_option

FAULTS = ("force-spike", "sensor-dropout", "robot-error")


@click.command("run")
@click.option("--sim", is_flag=True, help="Run on the simulated rig (no hardware).")
@click.option("--robot", default=None, metavar="HOST[:PORT]",
              help="The real Meca500 (port 10000 by default); needs --ft as well.")
@click.option("--ft", default=None, metavar="HOST[:RDT_PORT]",
              help="The real Net F/T box (RDT port 49152 by default).")
@click.option("--ft-http-port", type=click.IntRange(1, 65535), default=80, show_default=True,
              metavar="PORT", help="The Net F/T box's web port (its netftapi2.xml).")
@click.option("--spindle", default=None, metavar="can:IFACE:CHANNEL:NODE|sim",
              help="The spindle drive with real devices (CiA 402 over CANopen), or 'sim' for a "
                   "simulated motor; required to drill on the rig.")
@spindle_watchdog_option
@click.option("--yes", is_flag=True, help="Do not ask before the real arm moves.")
@click.option("--mode", type=click.Choice(["drag", "drill"]), default="drag", show_default=True,
              help="drag: all six axes follow the hand. drill: self-aligning pecking with the "
                   "file-rotation guard.")
@click.option("--duration", type=float, default=None, metavar="S",
              help="Run length (s). Default 10 for drag, 60 for drill.")
@click.option("--seed", type=SEED, default=0, show_default=True,
              help="Seed of every random draw of the simulation (reproducible runs).")
@click.option("--profile", type=click.Path(dir_okay=False), default=None,
              help="Calibration profile: [axis] (the tool frame; required to drill) and "
                   "[gravity] (the payload to compensate).")
@click.option("--rate", type=float, default=None, metavar="HZ",
              help="Control rate: default 1000 in simulation, 500 on the rig (the Meca500 takes a "
                   "velocity command every 2 ms).")
@click.option("--no-reverse", is_flag=True,
              help="Turn the file-rotation guard off (for comparison: files break).")
@click.option("--realtime", is_flag=True,
              help="Pace the simulation to the wall clock (rehearsal); otherwise as fast as it can.")
@click.option("--log", "log_path", type=click.Path(dir_okay=False), default=None, metavar="CSV",
              help="Log every tick (joints, pose, wrenches, commands, current, states) to CSV.")
@click.option("--log-every", type=click.IntRange(1, 10_000), default=1, show_default=True,
              metavar="N", help="Log one tick in N.")
@click.option("--inject", type=click.Choice(FAULTS), default=None,
              help="Inject a fault at a seeded time in the middle of the run.")
@tuning_options
@rotation_options  # --threshold-mA, --debounce-ms, --reverse-deg (shared with replay)
@rotation_extra_options  # --reverse-ms, --max-reversals, --window
@click.option("--force-limit", type=float, default=None, metavar="N",
              help="Hard contact-force stop (N; default 5, soft limit 3).")
@json_option
@output_option()
# the file logbook (docs/logbook.md)
@click.option("--file-id", default=None, metavar="ID",
              help="Record this run in the file logbook under the file ID (a retired file is "
                   "refused); the simulated file starts with the damage recorded for it.")
@logbook_option
def run(sim, robot, ft, ft_http_port, spindle, spindle_watchdog, yes, mode, duration, seed, profile, rate,
        no_reverse, realtime, log_path, log_every,
        inject, mass, damping, deadband, threshold_mA, debounce_ms, reverse_deg, reverse_ms,
        max_reversals, window_s, force_limit, as_json, output, file_id, logbook_path):
    """Drag the tool by hand or drill a canal, with every safety limit, on the simulated rig.

    Exit 0 when the run completes, 3 on a safety stop (force, sensor, robot, deadline,
    rotation alarm) or a fractured file; the summary (table or --json) says why.

    \b
    Examples:
      dentical run --sim --mode drag --duration 10
      dentical run --sim --mode drill --profile out/dentibot.toml --log out/drill.csv
      dentical run --sim --mode drill --profile out/dentibot.toml --inject sensor-dropout --json
    """
    from dentical.errors import InputError

    real = robot is not None or ft is not None or spindle is not None
    if sim and real:
        raise InputError("--sim runs without hardware: leave out --robot, --ft and --spindle "
                         "(or --sim to use them)")
    if not sim and not real:
        raise InputError("give --sim for the simulated rig, or --robot and --ft (and --spindle "
                         "to drill) for the real one")
    if real:
        _check_real_options(robot, ft, spindle, mode, realtime, inject)
    check_outputs({"--log": log_path, "-o": output}, inputs=[profile])
    from dentical.io.profile import load_profile
    from dentical.runtime.config import run_config

    prof = load_profile(profile, must_exist=True) if profile else None
    if real:
        _require_calibration(prof)
    if duration is None:
        duration = 10.0 if mode == "drag" else 60.0
    if rate is None:
        rate = 500.0 if real else 1000.0
    cfg = run_config(mode=mode, duration=duration, rate=rate, seed=seed, profile=prof,
                     reverse=not no_reverse, mass=mass, damping=damping, deadband=deadband,
                     threshold_mA=threshold_mA, debounce_ms=debounce_ms, reverse_deg=reverse_deg,
                     reverse_ms=reverse_ms, max_reversals=max_reversals, window_s=window_s,
                     force_limit=force_limit, log_every=log_every, realtime=realtime,
                     inject=inject)
    for note in cfg.notes:
        warn(note)
    if real:
        from dentical.runtime.devices import DeviceOptions

        return _run_real(cfg, prof, DeviceOptions(robot=robot, ft=ft, ft_http_port=ft_http_port,
                                                  spindle=spindle or "sim",
                                                  spindle_watchdog=spindle_watchdog),
                         yes, log_path, as_json, output, file_id, logbook_path)
    from dentical.runtime.session import simulate, simulate_logged

    book = _open_logbook(file_id, logbook_path, {"--log": log_path, "-o": output})

    def execute(on_tick):
        if book is None:
            return simulate(cfg, log_path=log_path, on_tick=on_tick), None
        return simulate_logged(cfg, book, file_id, log_path=log_path, on_tick=on_tick)

    _report(execute, book, file_id, as_json, output)


def _report(execute, book, file_id, as_json, output, extra=None) -> None:
    """Run ``execute(on_tick) → (result, record)`` under the live line, then report the run.

    The logbook (if any) is closed whatever happens; ``extra(doc)`` adds to the summary. Exit 3
    on a safety stop or a fractured file.
    """
    from dentical.runtime.session import file_document

    live = None if as_json or output == "-" else _live_display()
    try:
        result, record = execute(live.update if live else None)
    finally:
        if live is not None:
            live.stop()
        if book is not None:
            book.close()
    doc = result.document()
    if book is not None:
        doc["file"] = file_document(result, record, book)
        _warn_file_limits(book.path, file_id)
    if extra is not None:
        extra(doc)
    deliver(output, as_json, doc, lambda: _render(doc))
    if doc["stop_reason"] != "completed":
        raise click.exceptions.Exit(3)


def _check_real_options(robot, ft, spindle, mode, realtime, inject) -> None:
    """What a run on the real rig needs and cannot take, refused before anything connects."""
    from dentical.errors import InputError

    if robot is None or ft is None:
        raise InputError("the real rig needs both --robot HOST[:PORT] and --ft HOST[:RDT_PORT]")
    if mode == "drill" and spindle is None:
        raise InputError("drilling on the rig needs --spindle can:IFACE:CHANNEL:NODE (or "
                         "--spindle sim for a simulated motor)")
    for flag, given in (("--realtime", realtime), ("--inject", inject)):
        if given:
            raise InputError(f"{flag} is for --sim runs only (the rig runs in real time and "
                             "its faults are real)")


def _require_calibration(prof) -> None:
    """The rig moves with the calibrated tool frame and payload, never with defaults."""
    from dentical.errors import InputError

    if prof is None:
        raise InputError("the real rig needs --profile with [axis] and [gravity]: the tool "
                         "frame and the payload to compensate", remedy="axis")
    prof.require_axis()
    prof.require_gravity()


def _run_real(cfg, prof, options, yes, log_path, as_json, output, file_id=None,
              logbook_path=None):
    """Confirm, connect, run the loop on the rig, report; exit 3 on a safety stop."""
    from dentical.kinematics.robot import meca500_r3
    from dentical.runtime.devices import jitter_figures, open_rig
    from dentical.runtime.session import run_on_rig

    robot, spindle = options.robot, options.spindle
    book = _open_logbook(file_id, logbook_path, {"--log": log_path, "-o": output})
    trf = prof.require_axis().settrf_mm_deg
    try:
        if not yes:
            # before connecting: activation homes the arm, which moves it
            click.confirm(f"The arm at {robot} will be activated and homed, then move under "
                          f"{cfg.mode} control for up to {cfg.duration:g} s (spindle: "
                          f"{spindle}). Keep a hand on the e-stop. Start?", abort=True, err=True)
        with open_rig(options, meca500_r3(), trf, rate=cfg.rate, seed=cfg.seed) as rig:

            def execute(on_tick):
                return run_on_rig(cfg, rig, log_path=log_path, on_tick=on_tick, logbook=book,
                                  file_id=file_id)

            def extra(doc):
                doc["devices"] = dict(rig.describe)
                doc["timing"] = jitter_figures(rig.clock.lateness)
                doc["sensor_lost"] = rig.sensor.lost

            _report(execute, book, file_id, as_json, output, extra)
    finally:
        if book is not None:
            book.close()  # also after a refused start or an unreachable device (idempotent)


def _open_logbook(file_id, logbook_path, outputs):
    """The logbook for ``--file-id`` (None without it), opened before anything runs.

    No output of the run may be the logbook: it is never overwritten.
    """
    if file_id is None:
        if logbook_path is not None:
            warn("--logbook without --file-id: this run is not recorded")
        return None
    from dentical.io.logbook import Logbook, check_file_id, default_path

    check_file_id(file_id)
    path = logbook_path or default_path()
    check_outputs(outputs, inputs=[str(path)])
    book = Logbook(path)
    try:
        book.check_usable(file_id)  # a retired file: refused before anything runs or moves
    except BaseException:
        book.close()
        raise
    return book


def _warn_file_limits(path, file_id) -> None:
    from dentical.io.logbook import Logbook, over_limits

    with Logbook(path) as book:
        for line in over_limits(book.require_file(file_id)):
            warn(line)


class _LiveDisplay:
    """Force, depth, current and states on the terminal, about ten times a second."""

    def __init__(self):
        import time

        from rich.live import Live

        self._time = time.perf_counter
        self._last = 0.0
        self._live = Live("", console=console(), refresh_per_second=10, transient=True)
        self._live.start()

    def update(self, tick) -> None:
        now = self._time()
        if now - self._last < 0.1:
            return
        self._last = now
        self._live.update(
            f"t {tick.t:7.2f} s   force {tick.force:5.2f} N   depth {tick.depth * 1e3:6.2f} mm   "
            f"current {tick.current * 1e3:6.0f} mA   rotation {tick.rotation or '-':8}   "
            f"phase {tick.phase or '-':9}   {tick.safety}")

    def stop(self) -> None:
        self._live.stop()


def _live_display():
    import sys

    return _LiveDisplay() if sys.stdout.isatty() else None


def _render(doc: dict) -> None:
    rows = [("stop reason", doc["stop_reason"]), ("detail", doc["detail"]),
            ("simulated time", f"{doc['sim_seconds']:.3f} s ({doc['steps']} steps)"),
            ("speed", f"{doc['realtime_factor']:.1f}× real time")]
    if doc.get("devices"):  # the real rig: its devices and how well the ticks kept time
        tm = doc["timing"]
        rows[2:4] = [("run time", f"{doc['sim_seconds']:.3f} s ({doc['steps']} ticks at "
                                  f"{doc['rate_hz']:g} Hz)"),
                     ("tick lateness", f"median {fmt(tm['median_ms'], 3)} ms, 99 % "
                                       f"{fmt(tm['p99_ms'], 3)} ms, max {fmt(tm['max_ms'], 2)} ms"),
                     *((k, str(v)) for k, v in doc["devices"].items()),
                     ("F/T records lost", str(doc["sensor_lost"]))]
    if doc["mode"] == "drag":
        if not doc.get("devices"):  # the tracking error needs the simulated hand's target
            rows.append(("tracking error RMS", f"{fmt(doc['tracking_rms_mm'], 2)} mm"))
        rows += [("largest contact force", f"{fmt(doc['max_force_N'], 2)} N"),
                 ("tip path length", f"{fmt(doc['path_length_mm'], 1)} mm")]
    else:
        ttl = doc["time_to_length_s"]
        rows += [("depth reached", f"{fmt(doc['depth_mm'], 2)} mm of "
                                   f"{fmt(doc['working_length_mm'], 1)} mm "
                                   f"({100 * doc['completeness']:.0f} %)"),
                 ("time to working length", "not reached" if ttl is None else f"{ttl:.2f} s"),
                 ("alignment error (straight access)", f"{fmt(doc['alignment_error_deg'], 2)}°"),
                 ("alignment error at length", "—" if doc["alignment_at_length_deg"] is None
                  else f"{fmt(doc['alignment_at_length_deg'], 2)}° (the curve bends the file)"),
                 ("reversals", str(doc["reversals"])),
                 ("largest file torque", f"{fmt(doc['max_torque_Ncm'], 2)} N·cm"),
                 ("file fractured", "yes" if doc["file_fractured"] else "no")]
    if doc.get("log"):
        rows.append(("log", doc["log"]))
    if doc.get("file"):
        f = doc["file"]
        rows += [("file", f"{f['id']} (run {f['run_id']} in {f['logbook']})"),
                 ("file revolutions", fmt(f["revolutions"], 1)),
                 ("file fatigue damage", f"+{fmt(f['damage_added'], 4)} → {fmt(f['damage_total'], 4)} "
                                         "(Miner's sum; fracture at 1)")]
    colour = "green" if doc["stop_reason"] == "completed" else "red"
    c = console()
    where = "on the rig" if doc.get("devices") else f"--sim (seed {doc['seed']})"
    c.print(make_table(f"dentical run --mode {doc['mode']} {where}",
                       ("", "value"), rows))
    c.print(f"[{colour}]{doc['stop_reason']}[/{colour}]")
