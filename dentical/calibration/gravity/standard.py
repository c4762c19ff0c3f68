"""The standard model: gravity along the nominal base direction, 10 linear unknowns.

θ = [m, m·c, f0, τ0] (and the drift rates ḟ0, τ̇0 with ``drift``) by linear least squares,
the force and torque blocks solved independently from their normal equations, each with its
own noise level σ̂ (the kth-ros-pkg ``force_torque_tools`` method). Holds
:func:`fit_standard`.

Units: kg, m, N, N·m, s, m/s².
"""

from __future__ import annotations

import numpy as np

from dentical.calibration.gravity.identifiability import check_physical, refuse_few_visits, refuse_weak
from dentical.calibration.gravity.linear import normal_equations, numerical_rank, scaled_eig, solve_normal
from dentical.calibration.gravity.poses import visit_means
from dentical.calibration.gravity.results import ModelSolution
from dentical.kinematics.payload import GravityParams


def fit_standard(g, W, t, g_B, context, max_condition, visit=None) -> ModelSolution:
    """The linear model: two independent blocks solved from their normal equations.

    ``g`` (n, 3) gravity in S (m/s²), ``W`` (n, 6) wrenches, ``t`` (n,) time from the
    reference or None, ``visit`` (n,) the visit of each row when some visit has several
    (see :func:`pose_visits`).
    """
    n = len(g)
    Af, bf, At, bt = normal_equations(g, W, t)
    th_f, (lf, Vf, _), rank_f = solve_normal(Af, bf)
    th_t, (lt, Vt, _), rank_t = solve_normal(At, bt)
    names_f = ["mass", "force_bias_x", "force_bias_y", "force_bias_z"]
    names_t = ["m*com_x", "m*com_y", "m*com_z", "torque_bias_x", "torque_bias_y", "torque_bias_z"]
    if t is not None:
        names_f += ["force_drift_x", "force_drift_y", "force_drift_z"]
        names_t += ["torque_drift_x", "torque_drift_y", "torque_drift_z"]
    pf, pt = len(names_f), len(names_t)
    lam = np.concatenate([lf, lt])
    cond = float(np.sqrt(lam.max() / lam.min())) if lam.min() > 0 else float("inf")
    rank = rank_f + rank_t
    if rank < pf + pt or cond > max_condition:
        # report the weaker block's weakest direction, in names of the physical parameters
        V = np.zeros((pf + pt, 1))
        if lf[0] / lf[-1] <= lt[0] / lt[-1]:
            V[:pf, 0] = Vf[:, 0]
        else:
            V[pf:, 0] = Vt[:, 0]
        names = tuple(names_f + [s.replace("m*", "") for s in names_t])
        refuse_weak(lam, V, names, cond, max_condition, g, context, rank)
    m, mc = float(th_f[0]), th_t[0:3]
    check_physical(m, mc / m if m > 0 else np.zeros(3), context)
    rf = W[:, :3] - m * g - th_f[1:4]
    rt = W[:, 3:] - np.cross(mc, g) - th_t[3:6]
    if t is not None:
        rf = rf - np.outer(t, th_f[4:7])
        rt = rt - np.outer(t, th_t[6:9])
    s_f = float(np.sqrt(np.sum(rf * rf) / max(3 * n - pf, 1)))
    s_t = float(np.sqrt(np.sum(rt * rt) / max(3 * n - pt, 1)))
    Af_u, At_u, s2f, s2t = Af, At, s_f**2, s_t**2
    if visit is not None:
        # the uncertainty from the visit means: exact for equal rows per visit (OLS on the
        # rows is then OLS on the means), whose residuals are the means of the row residuals
        gv, rfv, rtv = (visit_means(visit, a) for a in (g, rf, rt))
        tv = None if t is None else visit_means(visit, t)
        Af_u, _, At_u, _ = normal_equations(gv, np.zeros((len(gv), 6)), tv)
        if any(numerical_rank(scaled_eig(A)[0]) < len(A) for A in (Af_u, At_u)):
            refuse_few_visits(len(gv), context)
        s2f = float(np.sum(rfv * rfv)) / max(3 * len(gv) - pf, 1)
        s2t = float(np.sum(rtv * rtv)) / max(3 * len(gv) - pt, 1)
    cov = np.zeros((pf + pt, pf + pt))
    cov[:pf, :pf] = s2f * np.linalg.inv(Af_u)
    cov[pf:, pf:] = s2t * np.linalg.inv(At_u)
    # c = (m·c)/m: first-order propagation with the full covariance
    Jc = np.zeros((3, pf + pt))
    Jc[:, 0] = -mc / m**2
    Jc[:, pf : pf + 3] = np.eye(3) / m
    sd = np.sqrt(np.diag(cov))
    params = GravityParams(
        mass=m, com=tuple(mc / m), force_bias=tuple(th_f[1:4]),
        torque_bias=tuple(th_t[3:6]), gravity_base=tuple(float(x) for x in g_B),
    )
    drift = None
    if t is not None:
        drift = {"force": th_f[4:7], "torque": th_t[6:9],
                 "sigma_force": sd[4:7], "sigma_torque": sd[pf + 6 : pf + 9]}
    return ModelSolution(
        params=params, covariance=cov, names=tuple(names_f + names_t), rank=rank,
        condition=cond,
        sigma={"mass": float(sd[0]), "com": np.sqrt(np.diag(Jc @ cov @ Jc.T)),
               "force_bias": sd[1:4], "torque_bias": sd[pf + 3 : pf + 6]},
        sigma_force=s_f, sigma_torque=s_t,
        residuals=np.concatenate([rf, rt], axis=1), drift=drift,
    )
