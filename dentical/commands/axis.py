"""``dentical axis``: insertion axis from the tips of two or more files → ``SetTrf`` line."""

from __future__ import annotations

import click

from dentical.commands._common import (
    check_output_path,
    console,
    emit_json,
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


def load_tip(src: str, what: str, profile: dict | None, profile_path: str | None,
             robot_model: str | None, robust: bool):
    """One tip from any accepted source. Returns ``(tip m (3,), cov m² (3,3) or None, label)``."""
    import json
    from pathlib import Path

    import numpy as np

    from dentical.errors import InputError

    p = Path(src)
    if src != "-" and p.is_file():
        text = p.read_text(encoding="utf-8-sig", errors="replace")
        if p.suffix.lower() == ".json" or text.lstrip().startswith("{"):
            try:
                doc = json.loads(text)
            except json.JSONDecodeError as exc:
                raise InputError(f"{src}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
            if not isinstance(doc, dict) or "tcp" not in doc:
                raise InputError(f"{src}: no 'tcp' key: expected a `dentical tcp --json` result")
            tip = _three(doc["tcp"], f"{src}: tcp")
            cov = None
            if doc.get("cov_tcp") is not None:
                cov = _covariance_mm2(doc["cov_tcp"], f"{src}: cov_tcp", "run `dentical tcp --json` again")
            elif "sigma_tcp" in doc and doc["sigma_tcp"] is not None:
                # the JSON has per-axis 1σ only; the profile keeps the full covariance
                sig = _three(doc["sigma_tcp"], f"{src}: sigma_tcp")
                if np.any(sig < 0):
                    raise InputError(f"{src}: sigma_tcp must not be negative, got {sig.tolist()}")
                cov = np.diag(sig**2) * 1e-6
            return tip * 1e-3, cov, src
        from dentical.commands.tcp import solve_tcp_file

        _, res = solve_tcp_file(src, robust=robust, robot_model=robot_model)
        for w in res.warnings:
            warn(f"{src}: {w}")
        return res.tcp, res.cov_tcp, src
    if any(ch.isdigit() for ch in src) and ("," in src or ";" in src):
        return np.array(parse_floats(src, 3, what)) * 1e-3, None, src
    if profile is not None and src in profile.get("tcp", {}):
        entry = profile["tcp"][src]
        if "tcp_mm" not in entry:
            raise InputError(f"{profile_path}: [tcp.{src}] has no tcp_mm")
        tip = _three(entry["tcp_mm"], f"{profile_path}: [tcp.{src}] tcp_mm") * 1e-3
        cov = None
        if "cov_tcp_mm2" in entry:
            cov = _covariance_mm2(entry["cov_tcp_mm2"], f"{profile_path}: [tcp.{src}] cov_tcp_mm2",
                                  "run `dentical tcp --profile` again")
        return tip, cov, f"{profile_path}: tcp.{src}"
    hint = f" and no [tcp.{src}] in {profile_path}" if profile_path else ""
    raise InputError(f"{what} {src!r}: no such file, not x,y,z in mm{hint}")


def _covariance_mm2(value, what: str, fix: str):
    """A 3×3 tip covariance given in mm², checked, returned in m²."""
    import numpy as np

    from dentical.errors import InputError

    try:
        c = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        c = np.full(1, np.nan)
    if c.shape != (3, 3) or not np.all(np.isfinite(c)):
        raise InputError(f"{what} must be a 3×3 list")
    scale = max(float(np.abs(c).max()), 1e-300)
    if not np.allclose(c, c.T, rtol=0, atol=1e-9 * scale) or (
        np.linalg.eigvalsh(c)[0] < -1e-9 * scale
    ):
        raise InputError(f"{what} is not a covariance (symmetric, no negative eigenvalue); {fix}")
    return 0.5 * (c + c.T) * 1e-6


def _three(v, what: str):
    import numpy as np

    from dentical.errors import InputError

    try:
        a = np.asarray(v, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected 3 numbers, got {v!r}") from None
    if not np.all(np.isfinite(a)):
        raise InputError(f"{what}: values must be finite, got {v!r}")
    return a


def axis_json(res, gamma_deg: float | None = None) -> dict:
    """The ``--json`` document (deg, mm); ``sigma_deg`` only when the uncertainty is known.

    ``gamma_deg`` is the user's γ as typed, so 30 stays 30 and not 29.999999999999996.
    """
    import math

    from dentical.commands.tcp import settrf_line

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
@output_option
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
    from dentical.errors import InputError
    from dentical.io.profile import load_profile

    if not math.isfinite(gamma_deg):
        raise InputError(f"--gamma {gamma_deg}: must be finite")
    if output == "-":  # '-o -' is the JSON on standard output, not JSON and a table
        output, as_json = None, True
    for path in (output, profile):
        check_output_path(path)
    prof = load_profile(profile) if profile else None
    gamma = math.radians(gamma_deg)
    sources: dict[str, str] = {}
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
            Lk = parse_floats(length, 1, f"--tips {entry!r} length")[0]
            tip, cov, label = load_tip(src, "--tips", prof, profile, robot_model, robust)
            P.append(tip)
            C.append(cov)
            L.append(Lk * 1e-3)
            sources[f"{Lk:g} mm"] = label
        covs = np.array(C) if all(c is not None for c in C) else None
        tip_sel = which if which in ("long", "short") else (
            parse_floats(which, 1, "--tip")[0] * 1e-3)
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
        L, CL, labL = load_tip(long_src, "--long", prof, profile, robot_model, robust)
        S, CS, labS = load_tip(short_src, "--short", prof, profile, robot_model, robust)
        sources = {"long": labL, "short": labS}
        res = axis_from_tips(L, S, cov_long=CL, cov_short=CS, gamma=gamma, tip=which)
    for w in res.warnings:
        warn(w)
    if res.sigma is None:
        warn("the tips' uncertainty is unknown (plain x,y,z given): no 1σ angle")
    doc = axis_json(res, gamma_deg)
    if profile:
        from dentical.io.profile import update_profile

        values = {
            "settrf": _settrf_mm_deg(res, gamma_deg),
            "direction": [float(v) for v in res.direction],
            "alpha_deg": doc["alpha"],
            "beta_deg": doc["beta"],
            "gamma_deg": doc["gamma"],
            "tip": which if which in ("long", "short") else f"{which} mm",
            "separation_mm": res.separation * 1e3,
            "sources": sources,
        }
        if res.sigma is not None:
            values["sigma_deg"] = doc["sigma_deg"]
        update_profile(profile, "axis", values)
    if output:
        emit_json(doc, output)
    if as_json:
        if not output:
            emit_json(doc)
        return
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
