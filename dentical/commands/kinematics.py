"""``dentical fk`` and ``dentical jacobian``: Meca500 (or any model) kinematics at the edges."""

from __future__ import annotations

import math
import sys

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
    trf_from_options,
    trf_option,
    warn,
)
from dentical.errors import InputError

POSE_HEADER = ("x", "y", "z", "alpha", "beta", "gamma")
#: σ_min of the length-scaled Jacobian below which a configuration is called near-singular
SIGMA_MIN_WARN = 0.02


def _robot(path):
    from dentical.kinematics.model_files import load_robot_model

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
@output_option("JSON; CSV of x..gamma with --joints-file")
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
    check_outputs({"-o": output}, inputs=[joints_file, profile_path, robot_model])
    robot = _robot(robot_model)
    trf_v = trf_from_options(trf, profile_path)
    units = {"pose": "mm, deg (mobile XYZ)"}
    if joints is not None:
        from dentical.kinematics.api import forward_kinematics

        res = forward_kinematics(robot, _joints(joints, robot), trf_v)
        for w in res.warnings:
            warn(w)
        payload = {
            "frame": res.frame,
            "pose": _tidy_pose(res.pose, 9),  # 1e-9 mm and deg: round-off below this is noise
            "matrix": _tidy_matrix(res.matrix),
            "units": {**units, "matrix_translation": "mm"},
            "warnings": res.warnings,
        }
        deliver(output, as_json, payload, lambda: _render_pose(res, robot))
        return

    from dentical.io.csvio import format_csv, read_table
    from dentical.kinematics.api import forward_kinematics_table

    res = forward_kinematics_table(robot, read_table(joints_file), trf_v)
    for w in res.warnings:
        warn(w)
    payload = {"frame": res.frame, "poses": _tidy_pose(res.pose, 9), "units": units,
               "warnings": res.warnings}
    # rounding to 1 nm / 1 µdeg first avoids printing round-off as "-0.000000"
    text = format_csv(POSE_HEADER, _tidy_pose(res.pose, 6), fmt="%.6f")
    # the batch result is the CSV: on standard output when there is no -o, else one line
    # saying where it went (a 100 000-row table is no table)
    def render():
        if output:
            console().print(f"wrote {len(res.pose)} {res.frame} poses (x, y, z mm; α, β, γ deg) "
                            f"to {output}", markup=False)
        else:
            sys.stdout.write(text)

    deliver(output, as_json, payload, render, file_text=text)


def _tidy(a, decimals: int):
    """``a`` rounded to ``decimals``, without negative zeros: round-off is not printed."""
    import numpy as np

    return np.round(np.asarray(a, dtype=float), decimals) + 0.0


def _tidy_pose(pose, decimals: int):
    """Poses (..., 6) in mm and deg, rounded; an angle rounded onto −180° is reported as +180°,
    keeping the (−180°, 180°] range of :func:`~dentical.kinematics.rotations.euler_xyz_from_matrix`."""
    p = _tidy(pose, decimals)
    ang = p[..., 3:]
    ang[ang == -180.0] = 180.0
    return p


def _tidy_matrix(m):
    """A 4×4 transform (translation in mm) with rotation entries to 1e-15, translation to 1e-12 mm."""
    m = _tidy(m, 15)
    m[..., :3, 3] = _tidy(m[..., :3, 3], 12)
    return m


def _render_pose(res, robot):
    labels = ("x [mm]", "y [mm]", "z [mm]", "α [deg]", "β [deg]", "γ [deg]")
    rows = [(lab, fmt(float(v), 6)) for lab, v in zip(labels, res.pose)]
    c = console()
    what = "TRF (tool)" if res.frame == "tool" else "FRF (flange)"
    c.print(make_table(f"{what} pose in the base frame — {robot.name}", ("", "value"), rows))
    m = res.matrix
    mrows = [[fmt(float(v), 6) for v in m[i]] for i in range(4)]
    c.print(make_table("Transform T_base_" + res.frame + " (translation in mm)",
                       ("col 1", "col 2", "col 3", "col 4"), mrows))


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
@output_option()
def jacobian_cmd(joints, frame, trf, profile_path, robot_model, as_json, output):
    """Jacobian of one configuration; linear rows in mm/rad, angular rows in rad/rad.

    \b
    Examples:
      dentical jacobian --joints 10,-20,30,0,45,0 --frame base
      dentical jacobian --joints 10,-20,30,0,45,0 --frame tool --trf 79.9,0.1,77.9,0,0,0 --json
    """
    check_outputs({"-o": output}, inputs=[profile_path, robot_model])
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
    rep = res.report
    payload = {
        "frame": frame,
        "jacobian": res.jacobian,
        "units": {"linear_rows": "mm/rad", "angular_rows": "rad/rad"},
        "rows": ["vx", "vy", "vz", "wx", "wy", "wz"] if frame != "analytic"
        else ["vx", "vy", "vz", "alpha_dot", "beta_dot", "gamma_dot"],
        "sigma_min": sigma_min,
        "singular_values": res.sigma,
        "manipulability": float(res.sigma.prod()),
        "singularity": {  # distances are null for arms not shaped like the Meca500
            "near": res.singularities,
            "wrist_deg": rep.wrist_deg,
            "elbow_deg": rep.elbow_deg,
            "shoulder_mm": rep.shoulder_mm,
        },
        "warnings": warnings,
    }
    deliver(output, as_json, payload, lambda: _render_jacobian(res, robot, frame, sigma_min))


def _render_jacobian(res, robot, frame, sigma_min):
    rep = res.report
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
    if res.singularities:
        verdict = "[red]near " + ", ".join(res.singularities) + " singularity[/red]"
    elif sigma_min < SIGMA_MIN_WARN:
        verdict = "[yellow]ill-conditioned[/yellow]"
    else:
        verdict = "[green]regular[/green]"
    if math.isnan(rep.wrist_deg):
        where = ("singularities not named (needs a 6R arm with a spherical wrist and parallel "
                 "axes 2, 3)")
    else:
        where = (f"wrist {rep.wrist_deg:.1f}°, elbow {rep.elbow_deg:.1f}°, shoulder "
                 f"{rep.shoulder_mm:.1f} mm from singular")
    c.print(
        f"σ_min = {sigma_min:.4g} (length-scaled by 0.1 m), manipulability = "
        f"{float(res.sigma.prod()):.4g}; {where}: {verdict}"
    )

