"""The gravity fit: :func:`fit_gravity` identifies the payload and the sensor bias.

It ties the pieces together: groups rows into poses and visits (:mod:`.poses`), keeps
hold-out poses aside, refuses pose sets that cannot identify the parameters
(:mod:`.identifiability`), solves the chosen model (:mod:`.standard` or :mod:`.tilt`) and
scores the fit and the hold-out (:mod:`.uncertainty`), returning a :class:`GravityFit`
(:mod:`.results`).

All quantities SI: kg, m, N, N·m, s, rad.
"""

from __future__ import annotations

import math

import numpy as np

from dentical.calibration.gravity.identifiability import (
    CONDITION_MAX,
    check_directions,
    check_pose_orientations,
)
from dentical.calibration.gravity.poses import group_poses, holdout_poses, pose_visits
from dentical.calibration.gravity.results import GravityFit, HoldoutResult
from dentical.calibration.gravity.standard import fit_standard
from dentical.calibration.gravity.tilt import fit_tilt
from dentical.calibration.gravity.uncertainty import (
    NOISE_FORCE,
    NOISE_TORQUE,
    check_noise,
    predict_wrench,
)
from dentical.errors import InputError
from dentical.kinematics.payload import G_BASE, gravity_in_sensor


def fit_gravity(
    R_BS: np.ndarray,
    wrench: np.ndarray,
    *,
    model: str = "standard",
    t: np.ndarray | None = None,
    drift: bool = False,
    holdout: int = 0,
    pose_of_row: np.ndarray | None = None,
    noise_force: float = NOISE_FORCE,
    noise_torque: float = NOISE_TORQUE,
    max_condition: float = CONDITION_MAX,
    gravity_base: np.ndarray = G_BASE,
) -> GravityFit:
    """Identify mass, centre of mass and sensor bias from static samples.

    Parameters
    ----------
    R_BS : array_like, shape (N, 3, 3)
        Sensor orientation in the base frame per row.
    wrench : array_like, shape (N, 6)
        Averaged static wrench per row in S (N, N·m).
    model : {"standard", "tilt"}
    t : array_like, shape (N,), optional
        Sample time (s); needed with ``drift``.
    drift : bool
        Fit a linear bias drift in time.
    holdout : int
        Keep this many poses (all their rows) out of the fit, evenly spread through the
        recording, and report residuals on them.
    pose_of_row : array_like of int, shape (N,), optional
        Pose index per row (0, 1, ... in order of first appearance); by default rows with
        equal orientation form one pose (:func:`group_poses`). Rows of one pose must share
        one orientation (within ``DISTINCT_DEG`` of their mean gravity direction).
    noise_force, noise_torque : float
        Nominal noise per row component (N, N·m) for the reduced χ².
    max_condition : float
        Refuse above this column-scaled condition number.
    gravity_base : array_like, shape (3,)
        Nominal gravity in the base (m/s²); the tilt model frees its direction.

    Returns
    -------
    GravityFit

    Raises
    ------
    GeometryError
        Too few gravity directions, rank deficiency or ill-conditioning (naming the cause),
        a non-positive mass or an implausible centre of mass, rows given as one pose that
        do not share one orientation, or too few visits for the 1σ.
    InputError
        Inconsistent arguments, a noise level that is not a usable positive number, or a
        ``max_condition`` that is not a finite number of at least 1.
    """
    R_BS = np.asarray(R_BS, dtype=float)
    W = np.asarray(wrench, dtype=float)
    if R_BS.ndim != 3 or R_BS.shape[1:] != (3, 3) or W.shape != (len(R_BS), 6):
        raise InputError(f"expected (N,3,3) orientations and (N,6) wrenches, got {R_BS.shape}, {W.shape}")
    if model not in ("standard", "tilt"):
        raise InputError(f"model must be 'standard' or 'tilt', got {model!r}")
    if drift and t is None:
        raise InputError("the drift model needs a time column t (s)")
    check_noise(noise_force, noise_torque)
    if not 1 <= max_condition < math.inf:
        raise InputError(f"max_condition = {max_condition:g}: the refusal threshold must be a "
                         f"finite condition number, at least 1 (default {CONDITION_MAX:g})")
    poses = group_poses(R_BS) if pose_of_row is None else np.asarray(pose_of_row, int)
    if poses.shape != (len(R_BS),):
        raise InputError(f"pose_of_row: expected {len(R_BS)} pose indices, got {poses.shape}")
    ho_poses = holdout_poses(holdout, int(poses.max()) + 1 if len(poses) else 0)
    fit_mask = ~np.isin(poses, ho_poses)
    rows, held = np.flatnonzero(fit_mask), np.flatnonzero(~fit_mask)
    # every row in the fit (no hold-out): views, not copies of a million-row recording

    def fitted(a):
        return a if not len(held) else a[rows]

    context = f"after holding out {holdout} poses" if holdout else ""

    g_B = np.asarray(gravity_base, float)
    g = gravity_in_sensor(R_BS, g_B)
    if pose_of_row is not None:
        check_pose_orientations(g, poses)
    n_dirs = check_directions(fitted(g), context)
    tt, t_ref = None, 0.0
    if drift:
        tt_all = np.asarray(t, float)
        t_ref = float(np.mean(tt_all[rows]))
        tt = tt_all - t_ref
    t_fit = None if tt is None else fitted(tt)
    visit = pose_visits(fitted(poses))
    if model == "standard":
        sol = fit_standard(fitted(g), fitted(W), t_fit, g_B, context, max_condition, visit)
    else:
        sol = fit_tilt(fitted(R_BS), fitted(W), t_fit, g_B, context, max_condition,
                       noise_force, noise_torque, visit)
    drift_rates = None if sol.drift is None else {**sol.drift, "t_ref": t_ref}

    r, n = sol.residuals, len(rows)
    rss_f, rss_t = float(np.sum(r[:, :3] ** 2)), float(np.sum(r[:, 3:] ** 2))
    n_params = len(sol.names)
    dof = 6 * n - n_params
    chi2 = (rss_f / noise_force**2 + rss_t / noise_torque**2) / max(dof, 1)

    ho = None
    if holdout:
        rh = W[held] - predict_wrench(sol.params, R_BS[held], None if tt is None else tt[held],
                                      drift_rates)
        ho = HoldoutResult(
            poses=ho_poses, rows=held, residuals=rh,
            rms_force=float(np.sqrt(np.mean(rh[:, :3] ** 2))),
            rms_torque=float(np.sqrt(np.mean(rh[:, 3:] ** 2))),
            max_force=_max_norm(rh[:, :3]),
            max_torque=_max_norm(rh[:, 3:]),
        )
    return GravityFit(
        model=model,
        params=sol.params,
        sigma=sol.sigma,
        residuals=r,
        rms_force=float(np.sqrt(rss_f / (3 * n))),
        rms_torque=float(np.sqrt(rss_t / (3 * n))),
        max_force=_max_norm(r[:, :3]),
        max_torque=_max_norm(r[:, 3:]),
        sigma_force=sol.sigma_force,
        sigma_torque=sol.sigma_torque,
        chi2_reduced=float(chi2),
        dof=int(dof),
        rank=sol.rank,
        n_params=n_params,
        condition=sol.condition,
        n_rows=n,
        n_poses=int(np.count_nonzero(np.bincount(fitted(poses)))),
        n_directions=n_dirs,
        fit_rows=rows,
        pose_of_row=poses,
        tilt=sol.tilt,
        drift=drift_rates,
        holdout=ho,
        covariance=sol.covariance,
        param_names=sol.names,
        noise_force=noise_force,
        noise_torque=noise_torque,
        max_condition=max_condition,
    )


def _max_norm(v: np.ndarray) -> float:
    """Largest row norm of an (N, 3) array."""
    return float(np.sqrt(np.max(np.einsum("ij,ij->i", v, v))))
