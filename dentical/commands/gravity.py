"""``dentical gravity-fit`` and ``dentical gravity-plan``: sensor bias, tool weight, pose plans."""

from __future__ import annotations

import click

from dentical.commands._common import (
    SEED,
    check_outputs,
    console,
    deliver,
    emit_json,
    finite_option,
    fmt,
    json_option,
    make_table,
    output_option,
    parse_floats,
    parse_trf,
    robot_model_option,
    trf_from_options,
    trf_option,
    warn,
)
from dentical.errors import InputError

sensor_mount_option = click.option(
    "--sensor-mount", default=None, metavar="X,Y,Z,A,B,G",
    help="Sensor frame in the flange frame (mm, deg, mobile XYZ). Default: identity.",
)


def _mount(text):
    """``--sensor-mount`` → (values in mm/deg, T_flange_sensor in m)."""
    from dentical.kinematics.payload import T_flange_sensor

    vals = [0.0] * 6 if text is None else parse_trf(text, "--sensor-mount")
    return vals, T_flange_sensor(vals)


#: plausible ranges of the noise options: below, χ² means nothing; above, no F/T sensor
NOISE_FORCE_RANGE = (1e-6, 100.0)  # N
NOISE_TORQUE_RANGE = (1e-8, 10.0)  # N·m


def _check_noise(noise_force, noise_torque):
    finite_option("--noise-force", noise_force, *NOISE_FORCE_RANGE, "N")
    finite_option("--noise-torque", noise_torque, *NOISE_TORQUE_RANGE, "N·m")


# --- gravity-fit --------------------------------------------------------------------------------


@click.command("gravity-fit")
@click.argument("static_csv", type=click.Path(dir_okay=False, allow_dash=True))
@sensor_mount_option
@click.option(
    "--model", type=click.Choice(["standard", "tilt"]), default="standard", show_default=True,
    help="standard: gravity along −z of the base. tilt: gravity direction free (tilted base).",
)
@click.option("--holdout", type=click.IntRange(min=0), default=0, show_default=True,
              help="Keep K poses out of the fit and report residuals on them.")
@click.option("--drift", is_flag=True, help="Also fit a linear bias drift (needs a t column).")
@click.option("--noise-force", type=float, default=None, metavar="N",
              help="Expected noise per averaged sample (N) for χ², 1e-6 to 100. Default 0.025.")
@click.option("--noise-torque", type=float, default=None, metavar="NM",
              help="Expected noise per averaged sample (N·m) for χ², 1e-8 to 10. Default 0.001.")
@click.option("--max-condition", type=float, default=None,
              help="Refuse above this column-scaled condition number (1 to 1e6). Default 30.")
@click.option("--profile", type=click.Path(dir_okay=False), default=None,
              help="Store the result as [gravity] in this calibration profile (TOML).")
@click.option("--plot", type=click.Path(dir_okay=False), default=None,
              help="Draw residuals per pose and axis to this PNG.")
@robot_model_option
@json_option
@output_option()
def gravity_fit(static_csv, sensor_mount, model, holdout, drift, noise_force, noise_torque,
                max_condition, profile, plot, robot_model, as_json, output):
    """Tool mass, centre of mass and sensor bias from static samples (STATIC_CSV).

    Each row is one averaged static sample: a pose (x,y,z,alpha,beta,gamma, recorded with
    TRF and WRF at zero) or joints (j1..j6), and a wrench fx,fy,fz (N), tx,ty,tz (N·m; unit
    suffixes such as tz_Nmm are honoured). A t column (s) enables --drift. -o FILE also
    writes the JSON report; --profile stores the result as [gravity].

    \b
    Examples:
      dentical gravity-fit data/sample_gravity/static.csv
      dentical gravity-fit static.csv --holdout 3 --plot residuals.png
      dentical gravity-fit static.csv --model tilt --profile dentibot.toml --json
    """
    check_outputs({"-o": output, "--plot": plot, "--profile": profile}, inputs=[static_csv])
    _check_noise(noise_force, noise_torque)
    finite_option("--max-condition", max_condition, 1.0, 1e6)
    from dentical.calibration import gravity as G
    from dentical.calibration.gravity import report as gravity_report
    from dentical.errors import GeometryError

    mount_vals, T_flange_sensor = _mount(sensor_mount)
    if profile:  # a broken profile is refused before any work or output, not after
        from dentical.io.profile import load_profile

        load_profile(profile)
    from dentical.io.csvio import read_table
    from dentical.kinematics.model_files import load_robot_model

    table = read_table(static_csv, require=("wrench",), one_of=("pose", "joints"), min_rows=3)
    if drift and "t" not in table.columns:
        raise InputError(f"{table.source}: --drift needs a time column t (s) in the header")
    robot = load_robot_model(robot_model) if table.has("joints") or robot_model else None
    notes: list[str] = []
    R_BS = G.sensor_orientations(table, T_flange_sensor, robot, notes)
    for n in notes:
        warn(n)
    # a pose column groups rows by label (revisits, jittery angles); else equal orientations
    pose_of_row, labels = None, None
    if "pose" in table.extra:
        blank = [i for i, v in enumerate(table.extra["pose"]) if not v.strip()]
        if blank:
            raise InputError(f"{table.where(blank[0])}: the pose column is empty (label every "
                             "row, or remove the column to group rows by orientation)")
        pose_of_row, labels = G.poses_from_labels(table.extra["pose"])
    try:
        fit = G.fit_gravity(
            R_BS, table.wrenches(), model=model, t=table.columns.get("t"), drift=drift,
            holdout=holdout, pose_of_row=pose_of_row,
            noise_force=noise_force or G.NOISE_FORCE, noise_torque=noise_torque or G.NOISE_TORQUE,
            max_condition=max_condition or G.CONDITION_MAX,
        )
    except (GeometryError, InputError) as exc:
        if str(exc).startswith(table.source):
            raise
        raise type(exc)(f"{table.source}: {exc}", remedy=exc.remedy) from None
    summary = gravity_report.fit_summary(fit, sensor_mount=mount_vals, source=table.source,
                                         where=table.where, pose_labels=labels)
    for w in summary["warnings"]:
        warn(w)
    if plot:
        _plot_residuals(fit, plot, table.source, labels)
    if profile:
        from dentical.io.profile import GravitySection, update_profile

        section = GravitySection.from_toml(gravity_report.profile_section(summary),
                                           f"{profile}: [gravity]")
        update_profile(profile, section)
    deliver(output, as_json, summary, lambda: _render_fit(summary, fit, profile, plot, output))


def _render_fit(s, fit, profile, plot, output):
    sg = s["sigma"]
    rows = [("mass [g]", fmt(s["mass_kg"] * 1e3, 2), fmt(sg["mass_kg"] * 1e3, 2))]
    for i, ax in enumerate("xyz"):
        rows.append((f"com {ax} [mm]", fmt(s["com_mm"][i], 2), fmt(sg["com_mm"][i], 2)))
    for i, ax in enumerate("xyz"):
        rows.append((f"force bias {ax} [mN]", fmt(s["force_bias_N"][i] * 1e3, 2),
                     fmt(sg["force_bias_N"][i] * 1e3, 2)))
    for i, ax in enumerate("xyz"):
        rows.append((f"torque bias {ax} [mN·m]", fmt(s["torque_bias_Nm"][i] * 1e3, 3),
                     fmt(sg["torque_bias_Nm"][i] * 1e3, 3)))
    if "tilt_deg" in s:
        rows.append(("base tilt [deg]", fmt(s["tilt_deg"], 3), fmt(sg["tilt_deg"], 3)))
    if "drift" in s:
        d = s["drift"]
        for i, ax in enumerate("xyz"):
            rows.append((f"force drift {ax} [mN/min]", fmt(d["force_mN_per_min"][i], 2),
                         fmt(d["sigma_force_mN_per_min"][i], 2)))
        for i, ax in enumerate("xyz"):
            rows.append((f"torque drift {ax} [mN·m/min]", fmt(d["torque_mNm_per_min"][i], 3),
                         fmt(d["sigma_torque_mNm_per_min"][i], 3)))
    c = console()
    c.print(make_table(
        f"Gravity fit ({s['model']} model) — {s['n_rows']} rows, {s['n_poses']} poses, "
        f"sensor frame", ("parameter", "value", "1σ"), rows))
    q = [
        ("RMS residual force / torque",
         f"{s['rms_force_N'] * 1e3:.2f} mN / {s['rms_torque_Nm'] * 1e3:.3f} mN·m"),
        ("max residual force / torque",
         f"{s['max_force_N'] * 1e3:.2f} mN / {s['max_torque_Nm'] * 1e3:.3f} mN·m"),
        ("reduced χ²", f"{s['chi2_reduced']:.3g} (noise {s['noise_force_N'] * 1e3:g} mN, "
                       f"{s['noise_torque_Nm'] * 1e3:g} mN·m; dof {s['dof']})"),
        ("rank", f"{s['rank']}/{s['n_params']}"),
        ("condition (column-scaled)", f"{s['condition']:.3g} (refused above {s['max_condition']:g})"),
        ("gravity directions", f"≥ {s['n_directions']} distinct (≥ 5° apart)"),
    ]
    if "holdout" in s:
        h = s["holdout"]
        q.append((f"hold-out ({len(h['poses'])} poses)",
                  f"RMS {h['rms_force_N'] * 1e3:.2f} mN / {h['rms_torque_Nm'] * 1e3:.3f} mN·m, "
                  f"max {h['max_force_N'] * 1e3:.2f} mN"))
    c.print(make_table("Quality", ("", ""), q, show_header=False))
    colour = {"good": "green", "usable": "yellow", "poor": "red"}[s["verdict"]]
    c.print(f"Verdict: [{colour}]{s['verdict']}[/{colour}] — {s['verdict_reason']}")
    for label, path in (("profile \\[gravity]", profile), ("plot", plot), ("report", output)):
        if path:
            c.print(f"Wrote {label}: {path}")


def _plot_residuals(fit, path, source, pose_labels=None):
    """Residuals per pose (x) and axis (colour), force above torque, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from dentical.io.atomic import atomic_open

    poses = fit.pose_of_row
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    colours = ("tab:red", "tab:green", "tab:blue")
    groups = [(fit.fit_rows, fit.residuals, "o", "fit")]
    if fit.holdout is not None:
        groups.append((fit.holdout.rows, fit.holdout.residuals, "x", "held out"))
    for ax, (lo, scale, unit, rms) in zip(
        axes, ((0, 1e3, "force residual [mN]", fit.rms_force),
               (3, 1e3, "torque residual [mN·m]", fit.rms_torque))
    ):
        for rows, res, marker, label in groups:
            for k in range(3):
                x = poses[rows] + 1 + (k - 1) * 0.2
                ax.plot(x, res[:, lo + k] * scale, marker, color=colours[k], ls="none",
                        label=f"{'xyz'[k]} ({label})" if len(groups) > 1 else "xyz"[k], ms=5)
        ax.axhspan(-rms * scale, rms * scale, color="0.85", zorder=0, label="±RMS (fit)")
        ax.axhline(0, color="0.4", lw=0.8)
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
    if fit.holdout is not None:
        for p in fit.holdout.poses:
            for ax in axes:
                ax.axvspan(p + 0.6, p + 1.4, color="gold", alpha=0.25, zorder=0)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, ncol=min(len(labels), 7), fontsize=8, loc="upper center",
               bbox_to_anchor=(0.5, 0.95), frameon=False)
    axes[1].set_xlabel("pose")
    n_p = int(poses.max()) + 1
    axes[1].set_xticks(np.arange(1, n_p + 1), labels=pose_labels)
    fig.suptitle(f"gravity-fit residuals ({fit.model} model): {source}")
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)


# --- gravity-plan -------------------------------------------------------------------------------


@click.command("gravity-plan")
@click.option("-k", "--count", type=click.IntRange(4, 100), default=12, show_default=True,
              help="Number of poses to plan (12-24 recommended).")
@click.option("--box", default="100,-200,100,320,200,420", show_default=True,
              metavar="XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX",
              help="Box (mm, base frame) the tool tip must stay in.")
@click.option("--margin-deg", type=float, default=10.0, show_default=True,
              help="Distance kept from every joint limit (deg).")
@click.option("--max-tool-up-deg", type=click.FloatRange(0, 180), default=180.0,
              show_default=True,
              help="Largest angle of the tool axis from straight down (90 = horizontal).")
@click.option("--noise-force", type=float, default=0.025, show_default=True,
              help="Noise per averaged sample (N) for the predicted 1σ, 1e-6 to 100.")
@click.option("--noise-torque", type=float, default=0.001, show_default=True,
              help="Noise per averaged sample (N·m) for the predicted 1σ, 1e-8 to 10.")
@click.option("--seed", type=SEED, default=0, show_default=True,
              help="Random seed (reproducible), 0 to 2³²−1.")
@sensor_mount_option
@trf_option
@click.option("--profile", type=click.Path(dir_okay=False), default=None,
              help="Read the tool frame from [axis].settrf of this profile (unless --trf).")
@robot_model_option
@json_option
@output_option("CSV: j1..j6 in deg")
def gravity_plan(count, box, margin_deg, max_tool_up_deg, noise_force, noise_torque, seed,
                 sensor_mount, trf, profile, robot_model, as_json, output):
    """Propose reachable, well-conditioned static poses for gravity-fit.

    Joint configurations stay within the joint limits less a margin, keep the tool tip
    in the box and avoid the wrist, elbow and shoulder singularities; their gravity
    directions in the sensor frame make a D-optimal, well-conditioned fit; they are ordered
    to minimise the joint-move time from the zero configuration. -o writes j1..j6 (deg) to
    record (`-o -`: to standard output, alone).

    \b
    Examples:
      dentical gravity-plan -k 16 -o poses.csv
      dentical gravity-plan --box 150,-150,150,300,150,400 --margin-deg 15 --json
    """
    check_outputs({"-o": output}, inputs=[profile, robot_model])
    if output == "-" and as_json:
        raise InputError("-o - and --json would both write to standard output: give -o a file")
    finite_option("--margin-deg", margin_deg, 0.0, 360.0, "deg")
    _check_noise(noise_force, noise_torque)
    import numpy as np

    from dentical.calibration.gravity_plan import plan_gravity_poses
    from dentical.io.units import DEG, MM
    from dentical.kinematics.api import tool_transform_from_settrf
    from dentical.kinematics.model_files import load_robot_model

    b = parse_floats(box, 6, "--box", bound=1e4, unit="mm")
    lo, hi = np.array(b[:3]) * MM, np.array(b[3:]) * MM
    if np.any(lo >= hi):
        raise InputError(f"--box {box}: need XMIN<XMAX, YMIN<YMAX, ZMIN<ZMAX")
    _, T_flange_sensor = _mount(sensor_mount)
    trf_v = trf_from_options(trf, profile)  # --profile is asked for its [axis]: strict
    T_flange_tool = tool_transform_from_settrf(trf_v)
    robot = load_robot_model(robot_model)
    plan = plan_gravity_poses(
        count, robot=robot, T_flange_sensor=T_flange_sensor, T_flange_tool=T_flange_tool, box=(lo, hi),
        margin=margin_deg * DEG, max_tool_up=max_tool_up_deg * DEG, noise_force=noise_force,
        noise_torque=noise_torque, seed=seed,
    )
    q_deg = np.round(plan.q / DEG, 4) + 0.0
    p = plan.predicted
    summary = {
        "count": count,
        "joints_deg": q_deg,
        "tip_mm": np.round(plan.tip / MM, 3),
        "tool_tilt_deg": np.round(plan.tool_tilt / DEG, 2),
        "gravity_sensor": np.round(plan.g_sensor, 5),
        "predicted": {
            "condition": p["condition"],
            "rank": p["rank"],
            "noise_force_N": noise_force,
            "noise_torque_Nm": noise_torque,
            "sigma": {
                "mass_kg": p["mass"],
                "com_mm": np.asarray(p["com"]) / MM,
                "force_bias_N": p["force_bias"],
                "torque_bias_Nm": p["torque_bias"],
            },
        },
        "move_time_s": plan.move_time,
        "path_outside_box": plan.path_outside,
        "candidates": plan.n_candidates,
        "seed": seed,
        "tool_frame": "TRF " + ",".join(f"{v:g}" for v in trf_v) if trf_v else "flange",
    }
    if plan.path_outside:
        warn(f"{plan.path_outside} move(s) between planned poses take the tip out of the box on "
             "the way (joint-interpolated); watch those moves or add an intermediate pose")
    if output:
        from dentical.io.csvio import write_csv

        write_csv(output, [f"j{i + 1}" for i in range(robot.n)], q_deg, fmt="{:.4f}")
    if as_json:
        emit_json(summary)
        return
    if output == "-":  # the CSV alone on stdout, ready to pipe
        return
    rows = []
    for i in range(count):
        rows.append((i + 1, *[f"{v:.1f}" for v in q_deg[i]], f"{plan.tool_tilt[i] / DEG:.0f}",
                     ",".join(f"{v:.0f}" for v in plan.tip[i] / MM)))
    from rich import box as rich_box

    c = console()
    tool = "flange" if trf_v is None else ("TRF from --trf" if trf else "TRF from [axis]")
    c.print(make_table(
        f"Gravity plan: {count} poses in visiting order (joints in deg; tip = {tool})",
        ("#", "j1", "j2", "j3", "j4", "j5", "j6", "tilt°", "tip x,y,z [mm]"), rows,
        box=rich_box.SIMPLE_HEAD, pad_edge=False))
    sg = summary["predicted"]["sigma"]
    c.print(make_table(
        f"Predicted for noise {noise_force * 1e3:g} mN, {noise_torque * 1e3:g} mN·m per sample",
        ("", "1σ"),
        [("condition (column-scaled)", f"{p['condition']:.3g}"),
         ("mass [g]", fmt(sg["mass_kg"] * 1e3, 3)),
         ("com x,y,z [mm]", ", ".join(fmt(v, 3) for v in sg["com_mm"])),
         ("force bias x,y,z [mN]", ", ".join(fmt(v * 1e3, 2) for v in sg["force_bias_N"])),
         ("torque bias x,y,z [mN·m]", ", ".join(fmt(v * 1e3, 3) for v in sg["torque_bias_Nm"])),
         ("move time at speed limits [s]", f"{plan.move_time:.1f}")],
    ))
    if output:
        c.print(f"Wrote {output} (j1..j6 in deg): record a static wrench at each row, motor off, "
                "4-10 s settle, then average.")
