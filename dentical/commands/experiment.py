"""``dentical experiment``: the design document's chapter-6 experiments in simulation."""

from __future__ import annotations

import contextlib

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
    warn,
)


def _jobs_default() -> int:
    from dentical.runtime.experiments import default_jobs

    return default_jobs()


def common_options(duration: float):
    """Options every experiment shares; ``duration`` is the per-trial default (s)."""
    opts = (
        click.option("--seed", type=SEED, default=0, show_default=True,
                     help="Seed of the first trial; trial i uses seed + i."),
        click.option("--jobs", type=click.IntRange(1, 256), default=None, metavar="N",
                     help="Parallel processes (default: all cores). Results do not depend on it."),
        click.option("--rate", type=float, default=500.0, show_default=True, metavar="HZ",
                     help="Control rate of each simulated run (500 Hz: the Meca500's command "
                          "rate; see docs/experiments.md#rate)."),
        click.option("--duration", type=float, default=duration, show_default=True, metavar="S",
                     help="Length of each run (s)."),
        click.option("--profile", type=click.Path(exists=True, dir_okay=False), default=None,
                     help="Calibration profile ([axis], [gravity]); default the sample handpiece."),
        click.option("--plot", type=click.Path(dir_okay=False), default=None, metavar="PNG",
                     help="Also draw the results to a PNG."),
        output_option(),
        json_option,
    )

    def wrap(f):
        for o in reversed(opts):
            f = o(f)
        return f

    return wrap


@contextlib.contextmanager
def _progress(total: int, label: str):
    """A rich progress bar on standard error (a terminal only); yields ``update(done)``."""
    import sys

    if not sys.stderr.isatty():
        yield lambda done: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task(label, total=total)
        yield lambda done: bar.update(task, completed=done)


def _floats(text: str, name: str) -> list[float]:
    from dentical.commands._common import parse_floats

    return parse_floats(text, None, name)


def _load_profile(path: str | None):
    if path is None:
        return None
    from dentical.io.profile import load_profile

    return load_profile(path)


def _drill_profile(path: str | None, trials: int, **options):
    """The profile to drill with, the options checked first, then what was assumed said."""
    from dentical.runtime.experiments import drill_profile, drill_trials, validate

    prof, notes = drill_profile(_load_profile(path))
    validate(drill_trials(trials, profile=prof, **options)[:1])
    for note in notes:
        warn(note)
    return prof


def _run(kind: str, total: int, jobs: int | None, func, **kw) -> tuple[dict, float]:
    import time

    jobs = jobs or _jobs_default()
    t0 = time.perf_counter()
    with _progress(total, f"{kind}: {total} runs on {jobs} process{'es' if jobs > 1 else ''}") as up:
        doc = func(jobs=jobs, progress=up, **kw)
    return doc, time.perf_counter() - t0


@click.group()
def experiment() -> None:
    """The design document's chapter-6 experiments: many seeded simulations each.

    \b
      admittance  tracking of a moving hand over a grid of M and B   (§6.2)
      alignment   self-alignment of drilling to misaligned canals    (§6.3)
      repetitive  file fractures with and without auto-reverse       (§6.4)
    """


@experiment.command("admittance")
@click.option("--mass", default="1,2,5,10", show_default=True, metavar="KG,...",
              help="Translational admittance masses M to try (kg), comma-separated.")
@click.option("--damping", default="50,100,200", show_default=True, metavar="NS_M,...",
              help="Translational admittance dampings B to try (N·s/m), comma-separated.")
@click.option("--trials", type=int, default=2, show_default=True,
              help="Seeded drag runs per (M, B) cell.")
@common_options(duration=10.0)
def admittance(mass, damping, trials, seed, jobs, rate, duration, profile, plot, output, as_json):
    """Drag tracking error against a moving target over a grid of M and B.

    Each cell runs TRIALS drag simulations in which a hand pulls the tool toward a moving target
    (the design document's Stewart-platform test) and reports the tracking RMS and the peak
    force the hand needed. The best cell is the closest tracking without a safety stop.

    \b
      dentical experiment admittance --mass 2,5 --damping 50,100 --plot heat.png
    """
    from dentical.runtime.experiments import admittance_experiment

    check_outputs({"-o": output, "--plot": plot}, inputs=[profile])
    masses, dampings = _floats(mass, "--mass"), _floats(damping, "--damping")
    prof = _load_profile(profile)
    n = len(masses) * len(dampings) * trials
    doc, wall = _run("admittance", n, jobs, admittance_experiment, masses=masses,
                     dampings=dampings, trials=trials, duration=duration, rate=rate, seed=seed,
                     profile=prof)
    if plot:
        from dentical.plots.experiments import plot_admittance

        plot_admittance(doc, plot)

    def render():
        best = doc["best"]
        rows = [(f"{g['mass_kg']:g}", f"{g['damping_Ns_m']:g}", fmt(g["time_constant_ms"], 1),
                 fmt(g["tracking_rms_mm"], 2), fmt(g["max_force_N"], 2),
                 str(g["safety_stops"]) + (f" ({', '.join(g['stop_reasons'])})"
                                           if g["stop_reasons"] else ""),
                 "◀ best" if g is best or g == best else "")
                for g in doc["grid"]]
        console().print(make_table(
            f"Admittance: drag tracking over M × B ({trials} run(s) of {duration:g} s per cell, "
            f"{rate:g} Hz)",
            ["M [kg]", "B [N·s/m]", "τ = M/B [ms]", "tracking RMS [mm]", "max force [N]",
             "safety stops", ""], rows))
        _footer(n, wall, plot)
        if best is None:
            warn("every cell had a safety stop: no best M, B")

    deliver(output, as_json, doc, render)


@experiment.command("alignment")
@click.option("--trials", type=int, default=20, show_default=True,
              help="Seeded drill runs, each into a canal drawn 3–8° and 1–2 mm off the tool axis.")
@common_options(duration=60.0)
def alignment(trials, seed, jobs, rate, duration, profile, plot, output, as_json):
    """Self-alignment of drilling over random canal misalignments.

    Each trial drills one canal drawn 3–8° and 1–2 mm off the starting tool axis: the time to
    working length, the completeness (the fraction of the working length reached), the final
    alignment error with the canal's access and any fracture.

    \b
      dentical experiment alignment --trials 40 --plot alignment.png
    """
    from dentical.runtime.experiments import alignment_experiment

    doc, wall = _drill_experiment("alignment", alignment_experiment, trials, trials, seed, jobs,
                                  rate, duration, profile, plot, output)

    def render():
        rows = []
        for label, key, unit, digits in (("alignment error", "alignment_error_deg", "deg", 2),
                                         ("time to working length", "time_to_length_s", "s", 1),
                                         ("completeness", "completeness", "", 3),
                                         ("canal tilt (drawn)", "canal_tilt_deg", "deg", 2)):
            s = doc[key]
            rows.append((f"{label}" + (f" [{unit}]" if unit else ""), fmt(s["mean"], digits),
                         fmt(s["median"], digits), fmt(s["max"], digits), str(s["n"])))
        console().print(make_table(
            f"Alignment: {doc['trials']} drill runs ({duration:g} s max, {rate:g} Hz): "
            f"{doc['reached_length']} reached working length, {doc['fractures']} fracture(s), "
            f"{doc['safety_stops']} safety stop(s)",
            ["metric", "mean", "median", "max", "runs"], rows))
        _footer(trials, wall, plot)

    deliver(output, as_json, doc, render)


@experiment.command("repetitive")
@click.option("--trials", type=int, default=20, show_default=True,
              help="Seeded canals, each drilled once with and once without auto-reverse.")
@common_options(duration=60.0)
def repetitive(trials, seed, jobs, rate, duration, profile, plot, output, as_json):
    """File fractures with and without auto-reverse, on the same canals.

    Each seed draws one canal, file and taper-lock history; it is drilled once with the
    file-rotation guard and once with it off (--no-reverse). The table counts fractures,
    rotation alarms and runs that reached working length in each arm.

    \b
      dentical experiment repetitive --trials 100 --plot repetitive.png
    """
    from dentical.runtime.experiments import repetitive_experiment

    doc, wall = _drill_experiment("repetitive", repetitive_experiment, 2 * trials, trials, seed,
                                  jobs, rate, duration, profile, plot, output)

    def render():
        w, wo = doc["with_reverse"], doc["without_reverse"]
        rows = [(label, str(w[key]), str(wo[key])) for label, key in (
            ("trials", "trials"), ("fractures", "fractures"), ("  torsional", "torsional"),
            ("  fatigue", "fatigue"), ("reached working length", "reached_length"),
            ("rotation alarms (retract)", "rotation_alarms"))]
        rows.append(("reversals per run (mean)", fmt(w["reversals"]["mean"], 2),
                     fmt(wo["reversals"]["mean"], 2)))
        rows.append(("peak torque (median) [N·cm]", fmt(w["max_torque_Ncm"]["median"], 2),
                     fmt(wo["max_torque_Ncm"]["median"], 2)))
        console().print(make_table(
            f"Repetitive: {trials} canals, each drilled with and without auto-reverse "
            f"({duration:g} s max, {rate:g} Hz)", ["", "with reverse", "without reverse"], rows))
        console().print(f"auto-reverse saved {doc['files_saved']} file(s) that broke without it; "
                        f"lost {doc['files_lost']} that survived without it.")
        _footer(2 * trials, wall, plot)

    deliver(output, as_json, doc, render)


def _drill_experiment(kind: str, func, runs: int, trials: int, seed: int, jobs: int | None,
                      rate: float, duration: float, profile: str | None, plot: str | None,
                      output: str | None) -> tuple[dict, float]:
    """``alignment`` or ``repetitive`` (``func``): ``runs`` drill runs, plotted if asked."""
    check_outputs({"-o": output, "--plot": plot}, inputs=[profile])
    prof = _drill_profile(profile, trials, duration=duration, rate=rate, seed=seed)
    doc, wall = _run(kind, runs, jobs, func, trials=trials, duration=duration, rate=rate,
                     seed=seed, profile=prof)
    if plot:
        from dentical.plots.experiments import plot_alignment, plot_repetitive

        {"alignment": plot_alignment, "repetitive": plot_repetitive}[kind](doc, plot)
    return doc, wall


def _footer(n: int, wall: float, plot: str | None) -> None:
    console().print(f"[dim]{n} simulated runs in {wall:.1f} s[/dim]"
                    + (f"; plot: {plot}" if plot else ""))
