"""``dentical fk`` and ``dentical jacobian``: Meca500 (or any model) kinematics at the edges."""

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
    trf_from_options,
    trf_option,
    warn,
)
from dentical.errors import InputError

POSE_HEADER = ("x", "y", "z", "alpha", "beta", "gamma")
#: σ_min of the length-scaled Jacobian below which a configuration is called near-singular
SIGMA_MIN_WARN = 0.02


def _robot(path):
    from dentical.kinematics.robot import load_robot_model

    return load_robot_model(path)


def _joints(text: str, robot) -> list[float]:
    return parse_floats(text, robot.n, "--joints")


profile_option = click.option(
    "--profile", "profile_path", type=click.Path(dir_okay=False), default=None,
    help="Calibration profile: without --trf, use its [axis].settrf as the tool frame.",
)


@click.command("fk")
@click.option("--joints", "joints", metavar="J1,...,J6", help="Joint angles in deg.")
@click.option(
    "--joints-file", type=click.Path(dir_okay=False, allow_dash=True),
    help="CSV with j1..j6 (deg, or suffixed _rad): batch FK, one pose row per input row.",
)
@trf_option
@profile_option
@robot_model_option
@json_option
@output_option
def fk(joints, joints_file, trf, profile_path, robot_model, as_json, output):
    """Forward kinematics: the FRF pose (or the TRF with --trf) in the base frame.

    Poses are x, y, z in mm and α, β, γ in deg (mobile XYZ), as GetPose reports them.

    \b
    Examples:
      dentical fk --joints 0,0,0,0,0,0
      dentical fk --joints 10,-20,30,0,45,0 --trf 79.9,0.1,77.9,0,0,0 --json
      dentical fk --joints-file joints.csv -o poses.csv
    """
    if (joints is None) == (joints_file is None):
        raise InputError("give exactly one of --joints J1,...,J6 or --joints-file FILE")
    check_output_path(output)
    robot = _robot(robot_model)
    trf_v = trf_from_options(trf, profile_path)
    from dentical.kinematics.api import forward_kinematics

    if joints is not None:
        res = forward_kinematics(robot, _joints(joints, robot), trf_v)
        for w in res.warnings:
            warn(w)
        if as_json:
            emit_json(
                {
                    "frame": res.frame,
                    "pose": res.pose,
                    "matrix": res.matrix,
                    "units": {"pose": "mm, deg (mobile XYZ)", "matrix_translation": "mm"},
                    "warnings": res.warnings,
                },
                output,
            )
            return
        _render_pose(res, robot, output)
        return

    import numpy as np

    from dentical.io.csvio import read_table, write_csv
    from dentical.io.units import DEG
    from dentical.kinematics.api import limit_warnings

    table = read_table(joints_file, require=("joints",))
    q_deg = table.joints() / DEG
    n_out = 0
    for i in range(len(table)):
        ws = limit_warnings(robot, q_deg[i] * DEG, table.where(i))
        n_out += bool(ws)
        if ws and n_out <= 5:
            warn(ws[0])
    if n_out > 5:
        warn(f"{n_out} rows in all have joints outside the limits")
    res = forward_kinematics(robot, q_deg, trf_v)
    if as_json:
        emit_json({"frame": res.frame, "poses": res.pose, "units": "mm, deg (mobile XYZ)"}, output)
        return
    # rounding to 1 nm / 1 µdeg first avoids printing round-off as "-0.000000"
    write_csv(output, POSE_HEADER, np.round(np.asarray(res.pose), 6) + 0.0, fmt="{:.6f}")


def _render_pose(res, robot, output):
    labels = ("x [mm]", "y [mm]", "z [mm]", "α [deg]", "β [deg]", "γ [deg]")
    rows = [(lab, fmt(float(v), 6)) for lab, v in zip(labels, res.pose)]
    c = console()
    what = "TRF (tool)" if res.frame == "tool" else "FRF (flange)"
    c.print(make_table(f"{what} pose in the base frame — {robot.name}", ("", "value"), rows))
    m = res.matrix
    mrows = [[fmt(float(v), 6) for v in m[i]] for i in range(4)]
    c.print(make_table("Transform T_base_" + res.frame + " (translation in mm)",
                       ("col 1", "col 2", "col 3", "col 4"), mrows))
    if output:
        from dentical.commands._common import dumps_json, write_output

        write_output(output, dumps_json({"frame": res.frame, "pose": res.pose, "matrix": m}))


@click.command("jacobian")
@click.option("--joints", "joints", required=True, metavar="J1,...,J6", help="Joint angles in deg.")
@click.option(
    "--frame", type=click.Choice(["base", "flange", "tool", "analytic"]), default="base",
    show_default=True,
    help="base = thesis Jg0; flange = Jg6; tool = at the TRF origin in TRF axes; "
    "analytic = mobile-XYZ Euler rates.",
)
@trf_option
@profile_option
@robot_model_option
@json_option
@output_option
def jacobian_cmd(joints, frame, trf, profile_path, robot_model, as_json, output):
    """Jacobian of one configuration; linear rows in mm/rad, angular rows in rad/rad.

    \b
    Examples:
      dentical jacobian --joints 10,-20,30,0,45,0 --frame base
      dentical jacobian --joints 10,-20,30,0,45,0 --frame tool --trf 79.9,0.1,77.9,0,0,0 --json
    """
    check_output_path(output)
    robot = _robot(robot_model)
    trf_v = trf_from_options(trf, profile_path)
    from dentical.kinematics.api import jacobian_at

    res = jacobian_at(robot, _joints(joints, robot), frame, trf_v)
    warnings = list(res.warnings)
    sigma_min = float(res.sigma[-1])
    if res.singularities or sigma_min < SIGMA_MIN_WARN:
        names = ", ".join(res.singularities) or "unnamed"
        warnings.append(f"near a singularity ({names}): sigma_min = {sigma_min:.3g}")
    for w in warnings:
        warn(w)
    if as_json:
        rep = res.report
        emit_json(
            {
                "frame": frame,
                "jacobian": res.jacobian,
                "units": {"linear_rows": "mm/rad", "angular_rows": "rad/rad"},
                "rows": ["vx", "vy", "vz", "wx", "wy", "wz"] if frame != "analytic"
                else ["vx", "vy", "vz", "alpha_dot", "beta_dot", "gamma_dot"],
                "sigma_min": sigma_min,
                "singular_values": res.sigma,
                "singularity": {
                    "near": res.singularities,
                    "wrist_deg": rep.wrist_deg,
                    "elbow_deg": rep.elbow_deg,
                    "shoulder_mm": rep.shoulder_mm,
                },
                "warnings": warnings,
            },
            output,
        )
        return
    J = res.jacobian
    rows_lin = ("vx [mm/rad]", "vy [mm/rad]", "vz [mm/rad]")
    rows_ang = (
        ("ωx [rad/rad]", "ωy [rad/rad]", "ωz [rad/rad]") if frame != "analytic"
        else ("α̇ [rad/rad]", "β̇ [rad/rad]", "γ̇ [rad/rad]")
    )
    rows = [(lab, *[fmt(float(v), 4) for v in J[i]]) for i, lab in enumerate(rows_lin + rows_ang)]
    cols = ("",) + tuple(f"J{i + 1}" for i in range(J.shape[1]))
    c = console()
    c.print(make_table(f"Jacobian ({frame} frame) — {robot.name}", cols, rows))
    rep = res.report
    verdict = "[red]near " + ", ".join(res.singularities) + " singularity[/red]" if res.singularities \
        else ("[yellow]ill-conditioned[/yellow]" if sigma_min < SIGMA_MIN_WARN else "[green]regular[/green]")
    c.print(
        f"σ_min = {sigma_min:.4g} (length-scaled by 0.1 m), manipulability = {float(res.sigma.prod()):.4g}; "
        f"wrist {rep.wrist_deg:.1f}°, elbow {rep.elbow_deg:.1f}°, shoulder {rep.shoulder_mm:.1f} mm "
        f"from singular: {verdict}"
    )
    if output:
        from dentical.commands._common import dumps_json, write_output

        write_output(output, dumps_json({"frame": frame, "jacobian": J}))
