"""The tilt model: the gravity direction in the base is free (a tilted base or table).

The unknown ``G = m·g_B`` (3 values, N) replaces m; torque becomes bilinear in (c, G), so the
model is solved by Gauss–Newton from the linear force-block solution, rows weighted by the
observed noise of force and torque. Needs rotations about two axes of the base.

Holds :func:`fit_tilt`, its residuals and Jacobian, and the tilt angle with its 1σ.
Units: kg, m, N, N·m, s, rad, m/s².
"""

from __future__ import annotations

import numpy as np

from dentical.calibration.gravity.identifiability import check_physical, refuse_few_visits, refuse_weak
from dentical.calibration.gravity.linear import RANK_RTOL, normal_equations, numerical_rank, scaled_eig
from dentical.calibration.gravity.poses import visit_means
from dentical.calibration.gravity.results import ModelSolution
from dentical.errors import GeometryError
from dentical.kinematics.payload import G0, GravityParams, gravity_in_sensor
from dentical.kinematics.rotations import skew

#: Gauss–Newton iterations of the tilt model, and its stopping step in units of each
#: parameter's 1σ (it typically stops after 3–10 steps from the linear start)
MAX_ITER = 50
STEP_TOL = 1e-4


def _tilt_residual_jacobian(R, W, t, x):
    """Residuals (N, 6) and Jacobian (N, 6, p) of the tilt model at x = [G, c, f0, τ0, (ḟ, τ̇)]."""
    n = len(R)
    G, c = x[0:3], x[3:6]
    f0, t0 = x[6:9], x[9:12]
    gS = np.einsum("nji,j->ni", R, G)  # weight in S (N)
    f = gS + f0
    tau = np.cross(c, gS) + t0
    if t is not None:
        f = f + t[:, None] * x[12:15]
        tau = tau + t[:, None] * x[15:18]
    J = np.zeros((n, 6, len(x)))
    Rt = np.swapaxes(R, 1, 2)
    J[:, :3, 0:3] = Rt  # ∂f/∂G = Rᵀ
    J[:, 3:, 0:3] = skew(c) @ Rt  # ∂(c × RᵀG)/∂G = [c]×·Rᵀ
    J[:, 3:, 3:6] = -skew(gS)  # ∂(c × w)/∂c = −[w]×
    J[:, :3, 6:9] = J[:, 3:, 9:12] = np.eye(3)
    if t is not None:
        J[:, :3, 12:15] = J[:, 3:, 15:18] = t[:, None, None] * np.eye(3)
    return W - np.concatenate([f, tau], axis=1), J


def _tilt_angle_sigma(G: np.ndarray, cov_G: np.ndarray) -> tuple[float, float]:
    """Angle between G and the base −z (rad) and its first-order 1σ from Cov(G) (3, 3)."""
    down = np.array([0.0, 0.0, -1.0])
    gnorm = float(np.linalg.norm(G))
    u = G / gnorm
    e = down - (u @ down) * u  # towards −z, perpendicular to u; |e| = sin(tilt)
    s = float(np.linalg.norm(e))
    tilt = float(np.arctan2(s, u @ down))
    if s > 1e-9:
        grad = -e / (s * gnorm)  # ∂tilt/∂G
        return tilt, float(np.sqrt(max(grad @ cov_G @ grad, 0.0)))
    # exactly level: the angle grows along any horizontal direction; take the worst one
    P = np.eye(3) - np.outer(u, u)
    return tilt, float(np.sqrt(max(np.linalg.eigvalsh(P @ cov_G @ P)[-1], 0.0)) / gnorm)


def fit_tilt(R, W, t, g_B, context, max_condition, noise_force, noise_torque,
             visit=None) -> ModelSolution:
    """Gravity direction free: Gauss–Newton on x = [G, c, f0, τ0, (ḟ0, τ̇0)] (G = m·g_B, N).

    Rows are weighted by the observed noise of force and torque, re-estimated each step.
    ``visit`` as for :func:`fit_standard`.
    """
    n = len(R)
    # start: the linear standard fit (well defined once the directions check passed)
    g = gravity_in_sensor(R, g_B)
    Af, bf, At, bt = normal_equations(g, W, t)
    th_f = np.linalg.lstsq(Af, bf, rcond=None)[0]
    th_t = np.linalg.lstsq(At, bt, rcond=None)[0]
    m0 = th_f[0] if th_f[0] > 0 else 0.1
    x = np.concatenate([m0 * g_B, th_t[:3] / m0, th_f[1:4], th_t[3:6]])
    names = (
        "gravity_x", "gravity_y", "gravity_z", "com_x", "com_y", "com_z",
        "force_bias_x", "force_bias_y", "force_bias_z",
        "torque_bias_x", "torque_bias_y", "torque_bias_z",
    )
    if t is not None:
        x = np.concatenate([x, th_f[4:7], th_t[6:9]])
        names += ("force_drift_x", "force_drift_y", "force_drift_z",
                  "torque_drift_x", "torque_drift_y", "torque_drift_z")
    p = len(x)
    p_force = 6 if t is None else 9  # unknowns that the force rows see: G, f0, (ḟ0)

    def normal(J, s_f, s_t):
        w = np.array([1 / s_f] * 3 + [1 / s_t] * 3)
        Jw = (J * w[None, :, None]).reshape(6 * n, p)
        return Jw, w

    s_f, s_t = noise_force, noise_torque
    converged = False
    for _ in range(MAX_ITER):
        r, J = _tilt_residual_jacobian(R, W, t, x)
        Jw, w = normal(J, s_f, s_t)
        A = Jw.T @ Jw
        lam, V, d = scaled_eig(A)
        if lam[0] <= lam[-1] * RANK_RTOL**2:
            break  # rank deficient: the checks below say why
        As_inv = np.linalg.inv(A / np.outer(d, d))
        dx = As_inv @ ((Jw.T @ (r * w).reshape(-1)) / d) / d
        sd = np.sqrt(np.diag(As_inv)) / d  # current 1σ of x
        x = x + dx
        r, _ = _tilt_residual_jacobian(R, W, t, x)
        # weights follow the observed noise, floored so that noise-free data stays well posed
        s_f = max(float(np.sqrt(np.sum(r[:, :3] ** 2) / max(3 * n - p_force, 1))),
                  1e-3 * noise_force)
        s_t = max(float(np.sqrt(np.sum(r[:, 3:] ** 2) / max(3 * n - (p - p_force), 1))),
                  1e-3 * noise_torque)
        # the reweighting makes the convergence linear: stop once the step is negligible
        # against the parameters' own uncertainty (or at round-off)
        if np.all((np.abs(dx) <= STEP_TOL * sd) | (np.abs(dx) <= 1e-12 * (1 + np.abs(x)))):
            converged = True
            break
    r, J = _tilt_residual_jacobian(R, W, t, x)
    # rank and condition from the nominal noise, so that they describe the pose set, not
    # the luck of one recording; the covariance from the observed noise
    Jn, _ = normal(J, noise_force, noise_torque)
    lam, V, _ = scaled_eig(Jn.T @ Jn)
    rank = numerical_rank(lam)
    cond = float(np.sqrt(lam[-1] / lam[0])) if lam[0] > 0 else float("inf")
    pre = f"{context}: " if context else ""
    if rank < p:
        # is it the one-axis case? the force block alone tells
        Jf = J[:, :3, :].reshape(3 * n, p)[:, [0, 1, 2, 6, 7, 8]]
        if numerical_rank(scaled_eig(Jf.T @ Jf)[0]) < 6:
            raise GeometryError(
                f"{pre}tilt model: rank {rank}/{p}, every pose rotates about one axis in the "
                "base, so the gravity direction cannot be told from the force bias; add "
                "rotations about a second axis (or fit the standard model)"
            )
    G = x[:3]
    gnorm = float(np.linalg.norm(G))
    m, u = gnorm / G0, G / gnorm
    if rank < p:
        refuse_weak(lam, V, names, cond, max_condition, gravity_in_sensor(R, u), context, rank)
    # before the condition number, which a unit error in c inflates: gravity fitted pointing
    # upwards is a negative mass in disguise
    check_physical(m if u[2] < 0 else -m, x[3:6], context)
    if cond > max_condition:
        refuse_weak(lam, V, names, cond, max_condition, gravity_in_sensor(R, u), context, rank)
    if not converged:
        raise GeometryError(
            f"{pre}tilt model: Gauss-Newton did not converge in {MAX_ITER} iterations: the "
            "wrenches do not fit one rigid tool under gravity; check the units and the sensor "
            "mount, or fit the standard model"
        )
    # covariance from the observed noise, of the visit means when visits have several rows
    # (r and J are linear in R and t, so their visit means are those of the mean visit)
    Jc, rc = (J, r) if visit is None else (visit_means(visit, J), visit_means(visit, r))
    nc = len(rc)
    s_fc = max(float(np.sqrt(np.sum(rc[:, :3] ** 2) / max(3 * nc - p_force, 1))),
               1e-3 * noise_force)
    s_tc = max(float(np.sqrt(np.sum(rc[:, 3:] ** 2) / max(3 * nc - (p - p_force), 1))),
               1e-3 * noise_torque)
    w = np.array([1 / s_fc] * 3 + [1 / s_tc] * 3)
    Jw = (Jc * w[None, :, None]).reshape(6 * nc, p)
    A = Jw.T @ Jw
    if visit is not None and numerical_rank(scaled_eig(A)[0]) < p:
        refuse_few_visits(nc, context)
    cov = np.linalg.inv(A)
    tilt, sigma_tilt = _tilt_angle_sigma(G, cov[:3, :3])
    sd = np.sqrt(np.diag(cov))
    params = GravityParams(
        mass=m, com=tuple(x[3:6]), force_bias=tuple(x[6:9]), torque_bias=tuple(x[9:12]),
        gravity_base=tuple(G0 * u),
    )
    drift = None
    if t is not None:
        drift = {"force": x[12:15], "torque": x[15:18],
                 "sigma_force": sd[12:15], "sigma_torque": sd[15:18]}
    return ModelSolution(
        params=params, covariance=cov, names=names, rank=rank, condition=cond,
        sigma={"mass": float(np.sqrt(u @ cov[:3, :3] @ u)) / G0,  # ∂m/∂G = û/g
               "com": sd[3:6], "force_bias": sd[6:9], "torque_bias": sd[9:12],
               "tilt": sigma_tilt},
        sigma_force=s_f, sigma_torque=s_t, residuals=r, tilt=tilt, drift=drift,
    )
