"""``dentical robot check``: reach the Meca500, report its state, compare its pose with dentical's FK."""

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
    robot_model_option,
    trf_from_options,
    trf_option,
    warn,
)

#: a pose difference beyond these (mm, deg) is reported as a model or TRF mismatch; the robot
#: reports its pose to 1 µm and 0.001°, dentical's FK is exact to far below that
FK_WARN_MM = 0.05
FK_WARN_DEG = 0.05


@click.group("robot")
def robot() -> None:
    """The Meca500 arm (docs/hardware-meca500.md)."""


@robot.command("check")
@click.option("--robot", "address", required=True, metavar="HOST[:PORT]",
              help="The robot's address; the control port defaults to 10000.")
@trf_option
@click.option("--profile", "profile_path", type=click.Path(dir_okay=False), default=None,
              help="Without --trf: compare under the profile's [axis].settrf instead of the "
                   "robot's own TRF.")
@robot_model_option
@json_option
@output_option()
def check(address, trf, profile_path, robot_model, as_json, output):
    """Connect (without activating or moving), report model, firmware, serial, state and joints.

    The robot's own pose (GetPose, under the TRF it holds) is compared with dentical's FK of
    the same joints: fk_error_mm and fk_error_deg near 0 mean the robot model and the TRF
    agree. With --trf or --profile dentical uses that TRF instead, so a robot whose TRF was
    not set from the profile shows a large difference. A refusing or silent robot fails
    within 5 s (exit 3).

    \b
    Examples:
      dentical robot check --robot 192.168.0.100
      dentical robot check --robot 192.168.0.100:10000 --profile dentibot.toml --json
    """
    check_outputs({"-o": output}, inputs=[profile_path, robot_model])
    from dentical.backends.meca500 import check as check_robot
    from dentical.kinematics.model_files import load_robot_model

    model = load_robot_model(robot_model)
    trf_v = trf_from_options(trf, profile_path)
    info, d_mm, d_deg = check_robot(address, model, trf_v)
    warnings = []
    if d_mm > FK_WARN_MM or d_deg > FK_WARN_DEG:
        under = "the given TRF" if trf_v is not None else "the robot's TRF"
        warnings.append(f"the robot's pose and dentical's FK ({model.name}, under {under}) differ "
                        f"by {d_mm:.3f} mm and {d_deg:.3f} deg: a wrong robot model, or a TRF "
                        "not set from the profile")
    if info.error:
        warnings.append(info.error)
    for w in warnings:
        warn(w)
    def tidy(v):
        return [round(float(x), 9) + 0.0 for x in v]  # no -0.0 or round-off in the JSON

    doc = {
        "address": info.address,
        "model": info.model,
        "firmware": info.firmware,
        "serial": info.serial,
        "activated": info.activated,
        "homed": info.homed,
        "error": info.error,
        "joints": tidy(info.joints_deg),
        "pose": tidy(info.pose_mm_deg),
        "trf": tidy(info.trf_mm_deg),
        "wrf": tidy(info.wrf_mm_deg),
        "fk_trf": tidy(info.trf_mm_deg if trf_v is None else trf_v),
        "fk_error_mm": d_mm,
        "fk_error_deg": d_deg,
        "units": {"joints": "deg", "pose": "mm, deg (mobile XYZ)", "trf": "mm, deg",
                  "fk_error": "mm, deg"},
        "warnings": warnings,
    }
    deliver(output, as_json, doc, lambda: _render(info, d_mm, d_deg, model.name))


def _render(info, d_mm: float, d_deg: float, model_name: str) -> None:
    def six(v, digits=3):
        return ", ".join(fmt(float(x), digits) for x in v)

    state = ("in error" if info.error else
             "activated, homed" if info.activated and info.homed else
             "activated, not homed" if info.activated else "not activated")
    rows = [
        ("address", info.address),
        ("model", info.model),
        ("firmware", info.firmware),
        ("serial", info.serial),
        ("state", state),
        ("joints [deg]", six(info.joints_deg)),
        ("pose [mm, deg]", six(info.pose_mm_deg)),
        ("TRF [mm, deg]", six(info.trf_mm_deg)),
        ("WRF [mm, deg]", six(info.wrf_mm_deg)),
        (f"FK error vs {model_name} [mm]", fmt(d_mm, 4)),
        (f"FK error vs {model_name} [deg]", fmt(d_deg, 4)),
    ]
    console().print(make_table(f"Meca500 at {info.address}", ("", "value"), rows))
