"""``dentical tcp POSES.csv``: tool-centre point from N touches of one point."""

from __future__ import annotations

import re

import click

from dentical.commands._common import (
    check_outputs,
    console,
    deliver,
    finite_option,
    fmt,
    json_option,
    make_table,
    output_option,
    robot_model_option,
    warn,
)

_NAME_RE = re.compile(r"^[A-Za-z0-9_-]+$")


def tcp_json(res) -> dict:
    """The ``--json`` document: keys exactly as documented (mm, deg)."""
    import numpy as np

    from dentical.kinematics.api import settrf_line

    return {
        "tcp": res.tcp * 1e3,
        "pivot": res.pivot * 1e3,
        "rms": res.rms * 1e3,
        "max": res.max * 1e3,
        "residuals": res.residuals * 1e3,
        "sigma_tcp": res.sigma_tcp * 1e3,
        "cov_tcp": res.cov_tcp * 1e6,  # mm²; lets `axis` propagate correlations too
        "condition": res.condition,
        "max_rotation_deg": float(np.degrees(res.max_rotation)),
        "outliers": [int(i) for i in res.outliers],
        "n_poses": res.n_poses,
        "settrf": settrf_line(list(res.tcp * 1e3) + [0.0, 0.0, 0.0]),
    }


def tcp_entry(res, source: str):
    """The ``[tcp.<name>]`` profile entry of a result (SI)."""
    from dentical.io.profile import TcpEntry

    return TcpEntry(tcp=res.tcp, pivot=res.pivot, sigma_tcp=res.sigma_tcp, cov_tcp=res.cov_tcp,
                    rms=res.rms, n_poses=res.n_poses, n_used=res.n_used,
                    outliers=tuple(int(i) for i in res.outliers), robust=bool(res.robust),
                    source=source)


def render_plot(res, path: str, title: str) -> None:
    """Per-pose residual bars and the tip points around the pivot, written atomically."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from dentical.io.atomic import write_bytes_atomic

    r_um = res.residual_vectors * 1e6
    d_um = res.residuals * 1e6
    bad = np.zeros(res.n_poses, bool)
    bad[res.outliers] = True
    colors = np.where(bad, "tab:red", "tab:blue")
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), gridspec_kw={"width_ratios": [1.4, 1, 1]})
    ax = axes[0]
    ax.bar(np.arange(res.n_poses), d_um, color=colors)
    ax.axhline(res.rms * 1e6, color="k", lw=1, ls="--", label=f"RMS {res.rms * 1e3:.3f} mm")
    ax.set_xlabel("pose (0-based data row)")
    ax.set_ylabel("distance of tip from pivot [µm]")
    ax.set_title("per-pose residual" + (" (red: outlier)" if bad.any() else ""))
    if bad.any() and (~bad).any() and d_um[bad].max() > 10 * d_um[~bad].max():
        ax.set_yscale("log")  # outliers would flatten the inlier bars
    ax.legend(loc="upper right", fontsize=8)
    lim = 1.15 * max(float(np.max(np.abs(r_um[~bad]))) if (~bad).any() else 1.0, 1e-3)
    theta = np.linspace(0, 2 * np.pi, 200)
    for ax, (i, j), lab in zip(axes[1:], [(0, 1), (0, 2)], [("x", "y"), ("x", "z")]):
        ax.scatter(r_um[~bad, i], r_um[~bad, j], c="tab:blue", s=22, label="tip R·t + p − c")
        if bad.any():
            inside = np.all(np.abs(r_um[bad][:, [i, j]]) <= lim, axis=1)
            ax.scatter(r_um[bad][inside, i], r_um[bad][inside, j], c="tab:red", s=22,
                       marker="x", label="outlier")
            if not inside.all():
                ax.text(0.02, 0.02, f"{int((~inside).sum())} outlier(s) off scale",
                        transform=ax.transAxes, fontsize=8, color="tab:red")
        s = res.sigma * 1e6
        if np.isfinite(s) and s > 0:
            ax.plot(s * np.cos(theta), s * np.sin(theta), "k--", lw=0.8, label="σ̂")
        ax.plot([0], [0], "k+", ms=12)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.set_xlabel(f"base {lab[0]} [µm]")
        ax.set_ylabel(f"base {lab[1]} [µm]")
        ax.set_title(f"tip points around the pivot ({lab[0]}{lab[1]})")
        ax.grid(alpha=0.3)
    axes[1].legend(loc="upper right", fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_bytes_atomic(path, buf.getvalue())


def _outlier_rows(outliers, lines) -> str:
    """"rows 0, 4 (lines 5, 9)": 0-based data rows, as in --json, and the lines of the file."""
    if len(outliers) == 0:
        return "none"
    rows = ", ".join(str(int(i)) for i in outliers)
    if lines is None:
        return f"rows {rows}"
    return f"rows {rows} (lines {', '.join(str(int(lines[i])) for i in outliers)})"


def render_human(res, source: str, lines=None) -> None:
    """Rich tables: the answer, its quality and the line to paste.

    ``lines`` (N,) are the file line numbers of the data rows, to name the outliers by.
    """
    import numpy as np
    from rich.markup import escape

    from dentical.calibration.tcp import format_direction
    from dentical.kinematics.api import settrf_line

    con = console()
    source = escape(source)  # a file name like "run[2].csv" is not rich markup
    s = res.sigma_tcp * 1e3
    rows = [
        ("tip in flange (TCP)", *(fmt(v, 4) for v in res.tcp * 1e3)),
        ("  1σ", *(fmt(v, 4) for v in s)),
        ("pivot in base", *(fmt(v, 4) for v in res.pivot * 1e3)),
    ]
    con.print(make_table(f"TCP from {res.n_used} of {res.n_poses} poses ({source})",
                         ["mm", "x", "y", "z"], rows))
    q = [
        ("residual mean / max / RMS", f"{fmt(res.mean * 1e3)} / {fmt(res.max * 1e3)} / "
                                      f"{fmt(res.rms * 1e3)} mm"),
        ("σ̂ (touch noise per axis)", f"{fmt(res.sigma * 1e3)} mm"),
    ]
    for k in range(3):
        q.append((f"principal 1σ #{k + 1}",
                  f"{fmt(res.principal_sigma[k] * 1e3)} mm along "
                  f"{format_direction(res.principal_directions[:, k])}"))
    q += [
        ("condition (worst/best 1σ)", f"{res.condition:.2f}"),
        ("largest rotation between poses", f"{np.degrees(res.max_rotation):.1f}°"),
        ("outliers " + ("rejected" if res.robust else "flagged (kept)"),
         _outlier_rows(res.outliers, lines)),
    ]
    con.print(make_table("quality", ["figure", "value"], q))
    con.print(f"verdict: {res.verdict()}", markup=False)
    con.print(settrf_line(list(res.tcp * 1e3) + [0, 0, 0]), markup=False)


@click.command("tcp")
@click.argument("poses", metavar="POSES.csv")
@click.option("--robust", is_flag=True,
              help="Reject outliers (LMedS RANSAC over 3-pose sets + refinement).")
@click.option("--force", is_flag=True, help="Accept an orientation spread below 15°.")
@click.option("--threshold", "threshold_mm", type=float, default=None, metavar="MM",
              help="Fixed outlier distance in mm instead of the data-driven 4σ̂.")
@click.option("--profile", type=click.Path(dir_okay=False), default=None,
              help="Save the result into this calibration profile as [tcp.NAME].")
@click.option("--name", default="default", show_default=True,
              help="Profile entry name, e.g. long or short.")
@click.option("--plot", type=click.Path(dir_okay=False), default=None, metavar="PNG",
              help="Draw per-pose residuals and tip points around the pivot.")
@robot_model_option
@json_option
@output_option()
def tcp(poses, robust, force, threshold_mm, profile, name, plot, robot_model, as_json, output):
    """Tool-centre point from N touches of one fixed point.

    POSES.csv holds flange poses x,y,z,alpha,beta,gamma (mm, deg; GetPose recorded with TRF
    and WRF at zero) or joints j1..j6 (deg, FK of the robot model). '-' reads stdin.
    Prints the tip in the flange frame, its 1σ, the quality figures and the SetTrf line.
    -o FILE also writes the JSON result; --profile stores it as [tcp.NAME].
    """
    from dentical.errors import Advice, InputError

    if not _NAME_RE.match(name):
        raise InputError(f"--name {name!r}: use letters, digits, '_' or '-'")
    finite_option("--threshold", threshold_mm, 1e-6, 1e3, "mm")
    if threshold_mm is not None and not threshold_mm > 0:
        raise InputError(f"--threshold {threshold_mm:g}: must be a positive distance in mm")
    check_outputs({"-o": output, "--plot": plot, "--profile": profile}, inputs=[poses])
    prior = None
    if profile:  # a broken profile is refused before any work or output, not after
        from dentical.io.profile import load_profile

        prior = load_profile(profile)
    from dentical.calibration.sources import solve_tcp_file

    notes: list[str] = []
    table, res = solve_tcp_file(poses, robust=robust, force=force, robot_model=robot_model,
                                threshold=None if threshold_mm is None else threshold_mm * 1e-3,
                                notes=notes)
    for n in notes:
        warn(n)
    for w in res.warnings:
        warn(Advice.where(table.source, w))
    doc = tcp_json(res)
    # the plot first: it is the step most likely to fail, and then nothing else is written
    if plot:
        render_plot(res, plot, f"dentical tcp {table.source}: {res.verdict()}")
    if profile:
        from dentical.io.profile import update_profile

        update_profile(profile, tcp_entry(res, table.source), name=name)
        if name == "default":
            again = " (replacing the previous one)" if "default" in prior.tcp else ""
            warn(f"stored as [tcp.default] in {profile}{again}; `dentical axis --profile` reads "
                 "[tcp.long] and [tcp.short]: store each file's tip with --name long|short")

    def render():
        render_human(res, table.source, table.lines)
        for label, path in (("result", output), ("profile", profile), ("plot", plot)):
            if path:
                console().print(f"wrote {label}: {path}", markup=False)

    deliver(output, as_json, doc, render)
