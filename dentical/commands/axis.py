"""``dentical axis``: insertion axis from the tips of two or more files → ``SetTrf`` line."""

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
    parse_floats,
    robot_model_option,
    warn,
)

_TIP_HELP = (
    "an x,y,z tip (mm, flange frame), a pose/joints CSV (solved as `dentical tcp` does), "
    "a `dentical tcp --json` result, or a [tcp.NAME] entry of --profile"
)


def axis_json(res, gamma_deg: float | None = None) -> dict:
    """The ``--json`` document (deg, mm); ``sigma_deg`` only when the uncertainty is known.

    ``gamma_deg`` is the user's γ as typed, so 30 stays 30 and not 29.999999999999996.
    """
    import math

    from dentical.kinematics.api import settrf_line

    doc = {
        "direction": res.direction,
        "alpha": math.degrees(res.alpha),
        "beta": math.degrees(res.beta),
        "gamma": math.degrees(res.gamma) if gamma_deg is None else float(gamma_deg),
        "tcp": res.tcp * 1e3,
        "settrf": settrf_line(_settrf_mm_deg(res, gamma_deg)),
    }
    if res.sigma is not None:
        doc["sigma_deg"] = math.degrees(res.sigma)
    return doc


def _settrf_mm_deg(res, gamma_deg: float | None = None) -> list[float]:
    """``[x, y, z, α, β, γ]`` in mm and deg, as plain floats (TOML-safe)."""
    import math

    g = math.degrees(res.gamma) if gamma_deg is None else float(gamma_deg)
    return [float(v) * 1e3 for v in res.tcp] + [math.degrees(res.alpha), math.degrees(res.beta), g]


@click.command("axis")
@click.option("--long", "long_src", default=None, metavar="TIP", help="Long file: " + _TIP_HELP + ".")
@click.option("--short", "short_src", default=None, metavar="TIP", help="Short file (same forms).")
@click.option("--tips", "tips", multiple=True, metavar="TIP:LENGTH",
              help="Fit a line through N ≥ 2 tips; LENGTH is the file length in mm. Repeatable.")
@click.option("--profile", type=click.Path(dir_okay=False), default=None,
              help="Read [tcp.long] and [tcp.short] (or named entries) and write [axis].")
@click.option("--tip", "which", default="long", show_default=True, metavar="long|short|LENGTH",
              help="Working file whose tip goes into SetTrf; with --tips also a file length (mm).")
@click.option("--gamma", "gamma_deg", type=float, default=0.0, show_default=True,
              help="γ of the SetTrf (deg): the tool's spin about its axis.")
@click.option("--robust", is_flag=True, help="Reject outliers when solving pose CSVs.")
@robot_model_option
@json_option
@output_option()
def axis(long_src, short_src, tips, profile, which, gamma_deg, robust, robot_model, as_json,
         output):
    """Insertion axis from tips found with files of different lengths → SetTrf line.

    Direction t̂ = (long − short)/|long − short| (or a line through --tips), then
    β = asin(t̂x), α = atan2(−t̂y, t̂z), γ = --gamma. Prints SetTrf(x,y,z,α,β,γ) with the
    working file's tip, in mm and deg; the 1σ angle when the tips' uncertainty is known.
    """
    import math

    import numpy as np

    from dentical.calibration.axis import axis_from_tips, fit_axis_line
    from dentical.calibration.sources import load_tip
    from dentical.errors import InputError
    from dentical.io.profile import load_profile

    if not math.isfinite(gamma_deg) or abs(gamma_deg) > 1e5:
        raise InputError(f"--gamma {gamma_deg:g}: expected a finite angle in deg")
    gamma_deg = 180.0 - (180.0 - gamma_deg) % 360.0  # into (−180°, 180°], exact for whole degrees
    tip_files = [long_src, short_src, *(t.rpartition(":")[0] for t in tips)]
    check_outputs({"-o": output, "--profile": profile}, inputs=tip_files)
    # tips named by entry only (no files given): the profile must exist
    from_profile = not tips and not (long_src and short_src)
    prof = load_profile(profile, must_exist=from_profile) if profile else None

    def tip(src, what):
        t = load_tip(src, what, prof, robot_model=robot_model, robust=robust)
        for w in t.warnings:
            warn(w)
        return t

    gamma = math.radians(gamma_deg)
    sources: dict[str, str] = {}
    tips_used: dict = {}
    if tips:
        if long_src or short_src:
            raise InputError("give either --long/--short or --tips, not both")
        if len(tips) < 2:
            raise InputError("--tips needs at least two TIP:LENGTH entries")
        P, C, L = [], [], []
        for entry in tips:
            src, sep, length = entry.rpartition(":")
            if not sep or not src:
                raise InputError(f"--tips {entry!r}: expected TIP:LENGTH, e.g. long.csv:25")
            Lk = parse_floats(length, 1, f"--tips {entry!r} length", bound=1e3, unit="mm")[0]
            t = tip(src, "--tips")
            P.append(t.tip)
            C.append(t.cov)
            L.append(Lk * 1e-3)
            sources[f"{Lk:g} mm"] = t.label
            tips_used[f"{Lk:g} mm"] = t.tip
        covs = np.array(C) if all(c is not None for c in C) else None
        tip_sel = which if which in ("long", "short") else (
            parse_floats(which, 1, "--tip", bound=1e3, unit="mm")[0] * 1e-3)
        res = fit_axis_line(np.array(P), np.array(L), covs=covs, gamma=gamma, tip=tip_sel)
    else:
        if which not in ("long", "short"):
            raise InputError(f"--tip {which!r}: use long or short (a length only with --tips)")
        if prof is not None:
            long_src = long_src or "long"
            short_src = short_src or "short"
        if not long_src or not short_src:
            raise click.UsageError(
                "give --long and --short, or --tips TIP:LENGTH ..., or --profile holding "
                "[tcp.long] and [tcp.short]"
            )
        tl, ts = tip(long_src, "--long"), tip(short_src, "--short")
        sources = {"long": tl.label, "short": ts.label}
        tips_used = {"long": tl.tip, "short": ts.tip}
        res = axis_from_tips(tl.tip, ts.tip, cov_long=tl.cov, cov_short=ts.cov, gamma=gamma,
                             tip=which)
    for w in res.warnings:
        warn(w)
    if res.sigma is None:
        warn("the tips' uncertainty is unknown (plain x,y,z given): no 1σ angle")
    doc = axis_json(res, gamma_deg)
    if profile:
        from dentical.io.profile import AxisSection, update_profile

        update_profile(profile, AxisSection(
            settrf=np.concatenate([res.tcp, [res.alpha, res.beta, gamma]]),
            direction=res.direction, alpha=res.alpha, beta=res.beta, gamma=gamma,
            sigma=res.sigma, tip=which if which in ("long", "short") else f"{which} mm",
            separation=res.separation, sources=sources, tips=tips_used,
        ))
    deliver(output, as_json, doc, lambda: _render(res, doc, which, output, profile))


def _render(res, doc, which, output, profile):
    import math

    con = console()
    working = which if which in ("long", "short") else f"{which} mm"
    sig = lambda s: "" if s is None else f" ± {math.degrees(s):.3f}"  # noqa: E731
    rows = [
        ("direction t̂ (flange)", ", ".join(f"{v + 0.0:.5f}" for v in res.direction)),
        ("α", f"{math.degrees(res.alpha):.3f}{sig(res.sigma_alpha)} deg"),
        ("β", f"{math.degrees(res.beta):.3f}{sig(res.sigma_beta)} deg"),
        ("γ", f"{math.degrees(res.gamma):.3f} deg (chosen)"),
        ("1σ axis angle", "unknown" if res.sigma is None else f"{math.degrees(res.sigma):.3f} deg"),
        ("tip separation", f"{fmt(res.separation * 1e3, 3)} mm"),
        (f"TCP ({working} file)", ", ".join(fmt(v, 3) for v in res.tcp * 1e3) + " mm"),
    ]
    if res.scale is not None:
        rows.append(("line fit: tip mm per mm length", f"{res.scale:.3f}"))
    con.print(make_table("insertion axis", ["figure", "value"], rows))
    con.print(doc["settrf"], markup=False)
    for label, path in (("result", output), ("profile", profile)):
        if path:
            con.print(f"wrote {label}: {path}", markup=False)
