"""The gravity fit in named units: the ``--json`` summary, warnings, verdict, profile section.

:func:`fit_summary` turns a :class:`dentical.calibration.gravity.GravityFit` (SI) into plain
numbers in the units the CLI and the profile speak (mm, N, N·m, mN/min), adds the warnings
(disturbed rows, weak conditioning, few poses, implausible weight, poor hold-out) and the
verdict; :func:`profile_section` is the ``[gravity]`` table stored from it.
"""

from __future__ import annotations

import numpy as np

from dentical.calibration.gravity.identifiability import CONDITION_WARN, SENSOR_FORCE_RANGE
from dentical.calibration.gravity.results import GravityFit
from dentical.kinematics.payload import G0


def fit_summary(
    fit: GravityFit, sensor_mount=(0.0,) * 6, source: str = "", where=None, pose_labels=None
) -> dict:
    """The fit as plain numbers in named units, with warnings and a verdict.

    Keys follow the ``--json`` contract of ``dentical gravity-fit`` (``mass_kg``, ``com_mm``,
    ``force_bias_N``, ``torque_bias_Nm``, ``sigma``, ``rms_force_N``, ``rms_torque_Nm``,
    ``max_force_N``, ``condition``, ``rank``, ``n_rows``; ``tilt_deg`` for the tilt model;
    ``holdout`` when used) plus diagnostics. ``where(i)`` names input row i in warnings
    (e.g. :meth:`dentical.io.csvio.Table.where`); default "row i+1". ``pose_labels`` (from
    :func:`poses_from_labels`) names the held-out poses; default their 1-based index.
    """
    p, sg = fit.params, fit.sigma
    nf, nt = fit.noise_force, fit.noise_torque
    s: dict = {
        "source": source,
        "model": fit.model,
        "mass_kg": p.mass,
        "com_mm": np.asarray(p.com) * 1e3,
        "force_bias_N": np.asarray(p.force_bias),
        "torque_bias_Nm": np.asarray(p.torque_bias),
        "sigma": {
            "mass_kg": sg["mass"],
            "com_mm": np.asarray(sg["com"]) * 1e3,
            "force_bias_N": np.asarray(sg["force_bias"]),
            "torque_bias_Nm": np.asarray(sg["torque_bias"]),
        },
        "rms_force_N": fit.rms_force,
        "rms_torque_Nm": fit.rms_torque,
        "max_force_N": fit.max_force,
        "max_torque_Nm": fit.max_torque,
        "condition": fit.condition,
        "max_condition": fit.max_condition,
        "rank": fit.rank,
        "n_params": fit.n_params,
        "n_rows": fit.n_rows,
        "n_poses": fit.n_poses,
        "n_directions": fit.n_directions,
        "chi2_reduced": fit.chi2_reduced,
        "dof": fit.dof,
        "noise_force_N": nf,
        "noise_torque_Nm": nt,
        "sigma_force_N": fit.sigma_force,
        "sigma_torque_Nm": fit.sigma_torque,
        "sensor_mount": list(sensor_mount),
        "gravity_direction_base": np.asarray(p.gravity_base) / np.linalg.norm(p.gravity_base),
    }
    if fit.tilt is not None:
        s["tilt_deg"] = float(np.degrees(fit.tilt))
        s["sigma"]["tilt_deg"] = float(np.degrees(sg["tilt"]))
    if fit.drift is not None:
        d = fit.drift
        s["drift"] = {
            "force_mN_per_min": np.asarray(d["force"]) * 60e3,
            "torque_mNm_per_min": np.asarray(d["torque"]) * 60e3,
            "sigma_force_mN_per_min": np.asarray(d["sigma_force"]) * 60e3,
            "sigma_torque_mNm_per_min": np.asarray(d["sigma_torque"]) * 60e3,
            "t_ref_s": d["t_ref"],
        }
    warnings = []
    if fit.holdout is not None:
        h = fit.holdout
        s["holdout"] = {
            "poses": [_label(pose_labels[i]) for i in h.poses] if pose_labels is not None
            else (h.poses + 1).tolist(),
            "n_rows": int(len(h.rows)),
            "rms_force_N": h.rms_force,
            "rms_torque_Nm": h.rms_torque,
            "max_force_N": h.max_force,
            "max_torque_Nm": h.max_torque,
        }
        if h.rms_force > 3 * fit.rms_force or h.rms_torque > 3 * fit.rms_torque:
            warnings.append(
                f"held-out residuals (RMS {h.rms_force * 1e3:.1f} mN, {h.rms_torque * 1e3:.2f} "
                f"mN·m) are over 3x the fit's: the model does not predict new poses well"
            )
    suspects = suspect_rows(fit)
    for i, what, size in suspects[:3]:
        loc = where(i) if where is not None else f"row {i + 1}"
        warnings.append(
            f"{loc}: {what} residual is {size:.1f}x the typical one: a disturbed or unsettled "
            "sample? check it, or remove the row and fit again"
        )
    if len(suspects) > 3:
        warnings.append(f"{len(suspects)} residuals in all stand out")
    if fit.condition > CONDITION_WARN:
        warnings.append(
            f"condition number {fit.condition:.3g} > {CONDITION_WARN:g}: some parameters are "
            "weakly determined; add poses that spread the gravity directions in the sensor frame "
            "wider (plan_gravity_poses plans such a set)"
        )
    if fit.n_poses < 6:
        warnings.append(f"only {fit.n_poses} poses: 12-24 are recommended")
    if p.mass * G0 > SENSOR_FORCE_RANGE:
        warnings.append(
            f"the tool weighs {p.mass * G0:.0f} N, beyond the Mini40's "
            f"±{SENSOR_FORCE_RANGE:.0f} N lateral range: are the forces in mN without a unit "
            "suffix (fx_mN)?"
        )
    ratio = max(fit.rms_force / nf, fit.rms_torque / nt)
    if fit.chi2_reduced <= 4 and fit.condition <= CONDITION_WARN and not warnings:
        verdict, reason = "good", (
            f"residuals within {max(ratio, 0):.1f}x the expected noise and well-conditioned poses"
        )
    elif fit.chi2_reduced <= 25:
        verdict, reason = "usable", "see the warnings" if warnings else (
            f"residuals {ratio:.1f}x the expected noise"
        )
    else:
        verdict, reason = "poor", (
            f"residuals {ratio:.1f}x the expected noise: check that every pose settled, the "
            "motor was off, the cable did not pull, and the sensor mount and units are right"
        )
    s["verdict"], s["verdict_reason"] = verdict, reason
    s["warnings"] = warnings
    return s


def _label(text: str):
    """A pose label for JSON: an int when it is one."""
    try:
        return int(text)
    except ValueError:
        return text


def suspect_rows(fit: GravityFit, threshold: float = 4.0) -> list[tuple[int, str, float]]:
    """Fitted rows whose force or torque residual is far beyond the others.

    Returns ``(row index, "force" | "torque", size)`` for residual norms above
    ``threshold``·√3·s, largest first, with s a robust per-component scale (1.4826 × the median
    absolute residual, so that the suspect row does not inflate it). A disturbed sample (a
    bump, a pose that had not settled) shows up here before it shows in the parameters.
    """
    out = []
    for lo, name in ((0, "force"), (3, "torque")):
        res = fit.residuals[:, lo : lo + 3]
        s = 1.4826 * float(np.median(np.abs(res)))
        if not s > 0:
            continue
        r = np.sqrt(np.sum(res**2, axis=1)) / (np.sqrt(3) * s)
        out += [(int(fit.fit_rows[i]), name, float(r[i])) for i in np.flatnonzero(r > threshold)]
    return sorted(out, key=lambda x: -x[2])


def profile_section(summary: dict) -> dict:
    """The ``[gravity]`` profile section (named units) from :func:`fit_summary`."""
    def lst(v):
        return [float(x) for x in np.asarray(v).reshape(-1)]

    sg = summary["sigma"]
    sec = {
        "model": summary["model"],
        "mass_kg": float(summary["mass_kg"]),
        "com_mm": lst(summary["com_mm"]),
        "force_bias_N": lst(summary["force_bias_N"]),
        "torque_bias_Nm": lst(summary["torque_bias_Nm"]),
        "sensor_mount": lst(summary["sensor_mount"]),
        "rms_force_N": float(summary["rms_force_N"]),
        "rms_torque_Nm": float(summary["rms_torque_Nm"]),
        "condition": float(summary["condition"]),
        "n_rows": int(summary["n_rows"]),
        "source": summary["source"],
    }
    if "tilt_deg" in summary:
        sec["tilt_deg"] = float(summary["tilt_deg"])
        sec["gravity_direction_base"] = lst(summary["gravity_direction_base"])
    if "drift" in summary:
        d = summary["drift"]
        sec["force_drift_mN_per_min"] = lst(d["force_mN_per_min"])
        sec["torque_drift_mNm_per_min"] = lst(d["torque_mNm_per_min"])
        sec["bias_time_s"] = float(d["t_ref_s"])
    sec["sigma"] = {
        "mass_kg": float(sg["mass_kg"]),
        "com_mm": lst(sg["com_mm"]),
        "force_bias_N": lst(sg["force_bias_N"]),
        "torque_bias_Nm": lst(sg["torque_bias_Nm"]),
        **({"tilt_deg": float(sg["tilt_deg"])} if "tilt_deg" in sg else {}),
    }
    return sec
