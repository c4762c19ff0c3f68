"""``dentical synth gravity``: a static F/T dataset of the handpiece at planned poses."""

from __future__ import annotations

import click

from dentical.commands._common import (
    SEED,
    check_output_path,
    console,
    emit_json,
    json_option,
    make_table,
)


@click.command("gravity")
@click.option("-o", "--output", type=click.Path(dir_okay=False), required=True,
              help="CSV to write (atomically): pose,t_s,j1..j6,fx,fy,fz,tx_Nmm,ty_Nmm,tz_Nmm.")
@click.option("--seed", type=SEED, default=1, show_default=True, help="Noise seed.")
@click.option("--poses", type=click.IntRange(4, 100), default=16, show_default=True,
              help="Poses, planned as gravity-plan would.")
@click.option("--plan-seed", type=SEED, default=0, show_default=True, help="gravity-plan seed.")
@click.option("--passes", type=click.IntRange(1, 1000), default=1, show_default=True,
              help="Times round the poses (revisits separate drift from pose effects).")
@click.option("--rows-per-pose", type=click.IntRange(1, 10_000), default=1, show_default=True,
              help="Consecutive averaged samples per visit.")
@click.option("--drift", is_flag=True, help="Add a linear bias drift (3,-2,4 mN/min).")
@click.option("--ideal", is_flag=True,
              help="White sensor noise only: no calibration-matrix or orientation errors.")
@json_option
def synth_gravity(output, seed, poses, plan_seed, passes, rows_per_pose, drift, ideal, as_json):
    """Averaged static samples of the 170 g handpiece+adapter, Mini40 noise, model errors.

    \b
    Examples (the bundled data/sample_gravity/):
      dentical synth gravity -o data/sample_gravity/static.csv --seed 1
      dentical synth gravity -o data/sample_gravity/static_drift.csv --seed 2 --passes 2 --drift
    """
    check_output_path(output)
    import numpy as np

    from dentical.calibration import synth_gravity as S
    from dentical.calibration.gravity_plan import plan_gravity_poses
    from dentical.io.atomic import write_text_atomic

    plan = plan_gravity_poses(poses, seed=plan_seed)
    kw = ({"gain_error": 0.0, "orientation_error": 0.0, "visit_force": 0.0, "visit_torque": 0.0}
          if ideal else {})
    ds = S.synth_static(plan.q, seed=seed, rows_per_pose=rows_per_pose, passes=passes,
                        drift=drift, **kw)
    write_text_atomic(output, S.format_static_csv(ds))
    tr = ds.truth
    truth = {
        "file": output,
        "rows": int(len(ds.pose)),
        "mass_kg": tr.mass,
        "com_mm": np.asarray(tr.com) * 1e3,
        "force_bias_N": np.asarray(tr.force_bias),
        "torque_bias_Nm": np.asarray(tr.torque_bias),
        "bias_at": "t = 0 s",
        "force_drift_mN_per_min": ds.drift_force * 60e3,
        "torque_drift_mNm_per_min": ds.drift_torque * 60e3,
        "noise_force_N": S.NOISE_FORCE,
        "noise_torque_Nm": S.NOISE_TORQUE,
        "gain_error": 0.0 if ideal else S.GAIN_ERROR,
        "orientation_error_deg": 0.0 if ideal else float(np.degrees(S.ORIENTATION_ERROR)),
        "visit_force_N": 0.0 if ideal else S.VISIT_FORCE,
        "visit_torque_Nm": 0.0 if ideal else S.VISIT_TORQUE,
        "duration_s": float(ds.t[-1]),
    }
    if as_json:
        emit_json(truth)
        return
    rows = [
        ("rows", truth["rows"]),
        ("mass [g]", f"{tr.mass * 1e3:.1f}"),
        ("com [mm]", ", ".join(f"{v:.2f}" for v in truth["com_mm"])),
        ("force bias [mN]", ", ".join(f"{v * 1e3:.1f}" for v in tr.force_bias)),
        ("torque bias [mN·m]", ", ".join(f"{v * 1e3:.2f}" for v in tr.torque_bias)),
        ("drift [mN/min]", ", ".join(f"{v:.1f}" for v in truth["force_drift_mN_per_min"])),
        ("duration [s]", f"{truth['duration_s']:.0f}"),
    ]
    console().print(make_table(f"Wrote {output}: true parameters", ("", "value"), rows))
