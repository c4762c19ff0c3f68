"""Gravity and bias identification for the wrist F/T sensor (REFERENCE.md §6).

With the sensor frame S oriented ``R_BS`` in the base frame, ``g_S = R_BSᵀ·g_B`` and

* ``f = m·g_S + f0``
* ``τ = c × (m·g_S) + τ0 = −[g_S]×·(m·c) + τ0``

which is linear in θ = [m, m·c, f0, τ0] (10 unknowns). The force rows involve only (m, f0)
and the torque rows only (m·c, τ0), so the problem splits into two independent blocks, each
with its own noise level σ̂ (force and torque are in different units and noise classes).

Models
------
``standard``
    The 10-parameter linear least squares above (kth-ros-pkg ``force_torque_tools`` method).
``tilt``
    Gravity direction free: the unknown ``G = m·g_B`` (3 values) replaces m and absorbs a
    tilted base or table. Torque becomes bilinear in (c, G), so it is solved by Gauss–Newton
    from the linear force-block solution. Needs rotations about two axes.
Optional ``drift``: linear bias drift ``f0 + ḟ0·(t − t̄)``, ``τ0 + τ̇0·(t − t̄)`` (6 more
unknowns); the biases then refer to the mean time t̄ of the recording.

Refusals (``GeometryError``) name the cause and what to add; see docs/gravity.md.
All quantities SI: kg, m, N, N·m, s, rad.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dentical.control.wrench import G0, G_BASE, GravityParams, gravity_in_sensor
from dentical.errors import GeometryError, InputError

#: refuse above this column-scaled condition number. A well-spread set of 12–24 poses gives
#: 1.0–1.6; tilting the tool only within 30° of hanging gives 8–11, within 10° 23–33, within
#: 5° ≈ 50. Past 30 some parameter combination is 20–30× worse determined than with a good
#: plan (docs/gravity.md).
CONDITION_MAX = 30.0
#: above this condition number the fit is accepted with a warning
CONDITION_WARN = 10.0
#: gravity directions closer than this (deg) count as one direction
DISTINCT_DEG = 5.0
#: numerical rank tolerance on column-scaled singular values (relative to the largest)
RANK_RTOL = 1e-7
#: default noise per averaged sample used for the reduced χ² and for planning: the residual
#: floor this rig reaches (REFERENCE.md §6), dominated by model errors, not by sensor noise
NOISE_FORCE = 0.025  # N
NOISE_TORQUE = 1.0e-3  # N·m

PARAM_NAMES = (
    "mass", "com_x", "com_y", "com_z",
    "force_bias_x", "force_bias_y", "force_bias_z",
    "torque_bias_x", "torque_bias_y", "torque_bias_z",
)


@dataclass(frozen=True)
class HoldoutResult:
    """Residuals on poses kept out of the fit.

    Attributes
    ----------
    poses : ndarray of int
        Indices (0-based, order of first appearance) of the held-out poses.
    rows : ndarray of int
        Row indices of those poses.
    residuals : ndarray, shape (n, 6)
        Measured minus predicted (N, N·m).
    rms_force, rms_torque, max_force, max_torque : float
        RMS over components and largest force norm / torque norm (N, N·m).
    """

    poses: np.ndarray
    rows: np.ndarray
    residuals: np.ndarray
    rms_force: float
    rms_torque: float
    max_force: float
    max_torque: float


@dataclass(frozen=True)
class GravityFit:
    """Result of :func:`fit_gravity` (SI throughout).

    Attributes
    ----------
    model : str
        ``"standard"`` or ``"tilt"``.
    params : GravityParams
        Mass (kg), centre of mass in S (m), biases (N, N·m), gravity in the base (m/s²).
    sigma : dict of str to float or ndarray
        1σ of ``mass``, ``com`` (3,), ``force_bias`` (3,), ``torque_bias`` (3,), and for the
        tilt model ``tilt`` (rad).
    residuals : ndarray, shape (N, 6)
        Measured minus predicted on the fitted rows.
    rms_force, rms_torque : float
        RMS over all force (torque) components of the fitted rows (N, N·m).
    max_force, max_torque : float
        Largest residual force (torque) norm (N, N·m).
    sigma_force, sigma_torque : float
        σ̂ per component estimated from the residuals (N, N·m).
    chi2_reduced : float
        Σ(r/σ_nominal)²/dof with the nominal noise given to the fit.
    dof : int
    rank, n_params : int
    condition : float
        Column-scaled condition number of the (weighted) design matrix.
    n_rows, n_poses, n_directions : int
        Rows fitted, distinct poses among them, distinct gravity directions (≥ 5° apart),
        counted up to 3 (all the identifiability rule needs; counting more costs time).
    fit_rows : ndarray of int
        Indices of the rows used for the fit (all of them without hold-out).
    pose_of_row : ndarray of int, shape (N_all,)
        Pose index of every input row.
    tilt : float or None
        Angle between the fitted gravity and the base −z (rad), tilt model only.
    drift : dict or None
        ``force`` (3,) N/s and ``torque`` (3,) N·m/s with ``sigma_force``/``sigma_torque`` and
        ``t_ref`` (s), the time the biases refer to.
    holdout : HoldoutResult or None
    covariance : ndarray, shape (p, p)
        Of the internal parameter vector (see ``param_names``).
    param_names : tuple of str
    noise_force, noise_torque, max_condition : float
        The nominal noise (N, N·m) and refusal threshold the fit used.
    """

    model: str
    params: GravityParams
    sigma: dict
    residuals: np.ndarray
    rms_force: float
    rms_torque: float
    max_force: float
    max_torque: float
    sigma_force: float
    sigma_torque: float
    chi2_reduced: float
    dof: int
    rank: int
    n_params: int
    condition: float
    n_rows: int
    n_poses: int
    n_directions: int
    fit_rows: np.ndarray
    pose_of_row: np.ndarray
    tilt: float | None = None
    drift: dict | None = None
    holdout: HoldoutResult | None = None
    covariance: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    param_names: tuple = ()
    noise_force: float = NOISE_FORCE
    noise_torque: float = NOISE_TORQUE
    max_condition: float = CONDITION_MAX


# --- geometry of the pose set -----------------------------------------------------------------


_HASH_WEIGHTS = (1.0, 3.141592653589793, 2.718281828459045, 1.4142135623730951, 1.7320508075688772,
                 2.23606797749979, 0.5772156649015329, 1.618033988749895, 0.6931471805599453)


def group_poses(R_BS: np.ndarray, decimals: int = 7) -> np.ndarray:
    """Pose index of every row: rows with the same sensor orientation are one pose.

    Parameters
    ----------
    R_BS : ndarray, shape (N, 3, 3)

    Returns
    -------
    ndarray of int, shape (N,)
        Poses numbered 0, 1, ... in order of first appearance.
    """
    key9 = np.round(np.asarray(R_BS, float).reshape(len(R_BS), 9), decimals)
    # one float per row: equal rows give bit-equal keys (element-wise ops, fixed order), and
    # distinct rounded rows collide only by accident of measure zero; far faster than
    # np.unique(axis=0) on 100 000 rows
    key = np.zeros(len(key9))
    for j, wj in enumerate(_HASH_WEIGHTS):
        key = key + key9[:, j] * wj
    order = np.argsort(key, kind="stable")
    ks = key[order]
    new = np.empty(len(ks), dtype=bool)
    new[:1] = True
    new[1:] = ks[1:] != ks[:-1]
    group_sorted = np.cumsum(new) - 1  # group id in sorted-key order
    inverse = np.empty(len(ks), dtype=int)
    inverse[order] = group_sorted
    first = order[new]  # stable sort: the first row of each group
    renum = np.empty(len(first), dtype=int)
    renum[np.argsort(first)] = np.arange(len(first))
    return renum[inverse]


def distinct_directions(
    g_S: np.ndarray, min_angle: float = np.radians(DISTINCT_DEG), max_count: int = 3
) -> np.ndarray:
    """Representative unit gravity directions at least ``min_angle`` (rad) apart, shape (k, 3).

    Greedy: the first remaining direction becomes a representative and every direction within
    ``min_angle`` of it is removed; stops after ``max_count`` (only "fewer than 3" matters).
    """
    u = np.asarray(g_S, float)
    u = u / np.sqrt(np.einsum("ij,ij->i", u, u))[:, None]
    reps: list[np.ndarray] = []
    cos_min = np.cos(min_angle)
    while len(u) and len(reps) < max_count:
        reps.append(u[0])
        u = u[u @ u[0] < cos_min]
    return np.asarray(reps).reshape(-1, 3)


def _structural_rank(dirs: np.ndarray) -> int:
    """Rank of the 10-parameter design built from exact copies of ``dirs`` (unit vectors)."""
    Hf = _design_force(G0 * dirs).reshape(-1, 4)
    Ht = _design_torque(G0 * dirs).reshape(-1, 6)
    return int(np.linalg.matrix_rank(Hf, tol=1e-9 * G0) + np.linalg.matrix_rank(Ht, tol=1e-9 * G0))


def check_directions(g_S: np.ndarray, context: str = "") -> int:
    """Refuse pose sets with fewer than 3 distinct gravity directions in S; return the count.

    Raises
    ------
    GeometryError
        Naming the resulting rank and what cannot be told apart.
    """
    dirs = distinct_directions(g_S)
    k = len(dirs)
    pre = f"{context}: " if context else ""
    # along the sensor z axis (the tool axis on this rig) the usual cause is a hanging tool
    along_z = k <= 2 and bool(np.all(np.abs(dirs[:, 2]) > np.cos(np.radians(10.0))))
    if k == 1:
        why = (
            "the tool hangs straight down (or stands straight up) in every pose, so the centre "
            "of mass along its axis is invisible, and "
            if along_z else "for example every pose spins about one vertical axis: "
        )
        raise GeometryError(
            f"{pre}every pose has the same gravity direction in the sensor frame ({why}rank "
            f"{_structural_rank(dirs)}/10): the mass cannot be told from the force bias nor the "
            "centre of mass from the torque bias; add poses that tilt the tool 30-90 deg in at "
            "least 3 directions"
        )
    if k == 2:
        axis = dirs[1] - dirs[0]
        axis = np.round(axis / np.linalg.norm(axis), 2) + 0.0  # + 0.0: no "-0.00"
        why = " (the tool only hangs down or stands up along its axis)" if along_z else ""
        raise GeometryError(
            f"{pre}only 2 distinct gravity directions in the sensor frame{why}: rank "
            f"{_structural_rank(dirs)}/10, the centre of mass along "
            f"({axis[0]:+.2f}, {axis[1]:+.2f}, {axis[2]:+.2f}) (sensor frame) cannot be told "
            "from the torque bias; add at least one more orientation, e.g. the tool horizontal"
        )
    return k


# --- design matrices --------------------------------------------------------------------------


def _design_force(g: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
    """Force rows ``[g_S, I, (t·I)]``, shape (N, 3, 4 or 7)."""
    N = len(g)
    p = 4 if t is None else 7
    H = np.zeros((N, 3, p))
    H[:, :, 0] = g
    H[:, [0, 1, 2], [1, 2, 3]] = 1.0
    if t is not None:
        H[:, [0, 1, 2], [4, 5, 6]] = t[:, None]
    return H


def _design_torque(g: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
    """Torque rows ``[−[g_S]×, I, (t·I)]`` for unknowns (m·c, τ0, τ̇0), shape (N, 3, 6 or 9)."""
    N = len(g)
    p = 6 if t is None else 9
    H = np.zeros((N, 3, p))
    gx, gy, gz = g[:, 0], g[:, 1], g[:, 2]
    # −[g]×
    H[:, 0, 1], H[:, 0, 2] = gz, -gy
    H[:, 1, 0], H[:, 1, 2] = -gz, gx
    H[:, 2, 0], H[:, 2, 1] = gy, -gx
    H[:, [0, 1, 2], [3, 4, 5]] = 1.0
    if t is not None:
        H[:, [0, 1, 2], [6, 7, 8]] = t[:, None]
    return H


def _scaled_eig(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigen-decomposition of the column-scaled normal matrix ``D⁻¹AD⁻¹``: (λ asc, V, d)."""
    d = np.sqrt(np.diag(A))
    d = np.where(d > 0, d, 1.0)
    lam, V = np.linalg.eigh(A / np.outer(d, d))
    return lam, V, d


def _normal_equations(g: np.ndarray, W: np.ndarray, t: np.ndarray | None):
    """Normal matrices and right-hand sides of both blocks from sums, without building H.

    Force unknowns ``[m, f0, (ḟ0)]``, torque unknowns ``[m·c, τ0, (τ̇0)]``. O(N) with small
    constants: this is what fits 100 000 rows in a few milliseconds.
    """
    N = len(g)
    f, tau = W[:, :3], W[:, 3:]
    sg = g.sum(axis=0)
    gg = g.T @ g  # Σ g gᵀ
    g2 = float(np.trace(gg))
    eye = np.eye(3)
    pf, pt = (4, 6) if t is None else (7, 9)
    Af, At = np.zeros((pf, pf)), np.zeros((pt, pt))
    bf, bt = np.zeros(pf), np.zeros(pt)
    Af[0, 0] = g2
    Af[0, 1:4] = Af[1:4, 0] = sg
    Af[1:4, 1:4] = N * eye
    bf[0] = float(np.sum(g * f))
    bf[1:4] = f.sum(axis=0)
    # torque rows −[g]×: (−[g]×)ᵀ(−[g]×) = |g|²I − ggᵀ, (−[g]×)ᵀ = [g]×, [g]×τ = g × τ
    At[0:3, 0:3] = g2 * eye - gg
    At[0:3, 3:6] = _skew3(sg)
    At[3:6, 0:3] = At[0:3, 3:6].T
    At[3:6, 3:6] = N * eye
    bt[0:3] = np.cross(g, tau).sum(axis=0)
    bt[3:6] = tau.sum(axis=0)
    if t is not None:
        st, st2 = float(t.sum()), float(t @ t)
        sgt = t @ g
        Af[0, 4:7] = Af[4:7, 0] = sgt
        Af[1:4, 4:7] = Af[4:7, 1:4] = st * eye
        Af[4:7, 4:7] = st2 * eye
        bf[4:7] = t @ f
        At[0:3, 6:9] = _skew3(sgt)
        At[6:9, 0:3] = At[0:3, 6:9].T
        At[3:6, 6:9] = At[6:9, 3:6] = st * eye
        At[6:9, 6:9] = st2 * eye
        bt[6:9] = t @ tau
    return Af, bf, At, bt


def _skew3(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _solve_normal(A: np.ndarray, b: np.ndarray):
    """Solve ``A·θ = b`` through its column-scaled form; returns θ (or None), (λ, V, d), rank."""
    lam, V, d = _scaled_eig(A)
    rank = int(np.sum(lam > lam[-1] * RANK_RTOL**2))
    theta = None
    if rank == len(lam):
        theta = np.linalg.solve(A / np.outer(d, d), b / d) / d
    return theta, (lam, V, d), rank


def _weak_combination(vec: np.ndarray, names: tuple[str, ...]) -> str:
    """The parameters that dominate a weak (null or near-null) direction, as text."""
    order = np.argsort(-np.abs(vec))
    parts = [names[i] for i in order if abs(vec[i]) > 0.3 * abs(vec[order[0]])]
    return " vs ".join(parts[:3])


# --- the fit ----------------------------------------------------------------------------------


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
        Pose index per row; by default rows with equal orientation form one pose.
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
        or a non-positive mass.
    InputError
        Inconsistent arguments.
    """
    R_BS = np.asarray(R_BS, dtype=float)
    W = np.asarray(wrench, dtype=float)
    if R_BS.ndim != 3 or R_BS.shape[1:] != (3, 3) or W.shape != (len(R_BS), 6):
        raise InputError(f"expected (N,3,3) orientations and (N,6) wrenches, got {R_BS.shape}, {W.shape}")
    if model not in ("standard", "tilt"):
        raise InputError(f"model must be 'standard' or 'tilt', got {model!r}")
    if drift and t is None:
        raise InputError("the drift model needs a time column t (s)")
    N_all = len(R_BS)
    poses = group_poses(R_BS) if pose_of_row is None else np.asarray(pose_of_row, int)
    n_poses_all = int(poses.max()) + 1 if N_all else 0

    ho_poses = np.zeros(0, dtype=int)
    if holdout:
        if holdout < 0 or holdout >= n_poses_all:
            raise InputError(
                f"--holdout {holdout}: must be between 1 and {n_poses_all - 1} (there are "
                f"{n_poses_all} poses)"
            )
        ho_poses = np.unique(((np.arange(holdout) + 0.5) * n_poses_all / holdout).astype(int))
    fit_mask = ~np.isin(poses, ho_poses)
    rows = np.flatnonzero(fit_mask)
    context = f"after holding out {holdout} poses" if holdout else ""

    g_B = np.asarray(gravity_base, float)
    g = gravity_in_sensor(R_BS, g_B)
    n_dirs = check_directions(g[rows], context)
    tt = None
    t_ref = 0.0
    if drift:
        tt_all = np.asarray(t, float)
        t_ref = float(np.mean(tt_all[rows]))
        tt = tt_all - t_ref
    if model == "standard":
        res = _fit_standard(
            g[rows], W[rows], None if tt is None else tt[rows], context, max_condition, g_B
        )
    else:
        res = _fit_tilt(
            R_BS[rows], W[rows], None if tt is None else tt[rows], g_B, context, max_condition,
            noise_force, noise_torque,
        )
    params, theta_cov, names, rank, n_params, cond, sig = res

    drift_rates = None
    if drift:
        drift_rates = {
            "force": sig["force_drift"], "torque": sig["torque_drift"],
            "sigma_force": sig["sigma_force_drift"], "sigma_torque": sig["sigma_torque_drift"],
            "t_ref": t_ref,
        }
    if "residuals" in sig:
        r = sig.pop("residuals")
    else:
        r = W[rows] - predict_wrench(params, R_BS[rows], None if tt is None else tt[rows], drift_rates)
    n = len(rows)
    rss_f, rss_t = float(np.sum(r[:, :3] ** 2)), float(np.sum(r[:, 3:] ** 2))
    dof = 6 * n - n_params
    chi2 = (rss_f / noise_force**2 + rss_t / noise_torque**2) / max(dof, 1)

    ho = None
    if holdout:
        hr = np.flatnonzero(~fit_mask)
        rh = W[hr] - predict_wrench(params, R_BS[hr], None if tt is None else tt[hr], drift_rates)
        ho = HoldoutResult(
            poses=ho_poses, rows=hr, residuals=rh,
            rms_force=float(np.sqrt(np.mean(rh[:, :3] ** 2))),
            rms_torque=float(np.sqrt(np.mean(rh[:, 3:] ** 2))),
            max_force=_max_norm(rh[:, :3]),
            max_torque=_max_norm(rh[:, 3:]),
        )
    return GravityFit(
        model=model,
        params=params,
        sigma={k: sig[k] for k in ("mass", "com", "force_bias", "torque_bias", "tilt") if k in sig},
        residuals=r,
        rms_force=float(np.sqrt(rss_f / (3 * n))),
        rms_torque=float(np.sqrt(rss_t / (3 * n))),
        max_force=_max_norm(r[:, :3]),
        max_torque=_max_norm(r[:, 3:]),
        sigma_force=sig["sigma_force"],
        sigma_torque=sig["sigma_torque"],
        chi2_reduced=float(chi2),
        dof=int(dof),
        rank=rank,
        n_params=n_params,
        condition=cond,
        n_rows=n,
        n_poses=int(np.count_nonzero(np.bincount(poses[rows]))),
        n_directions=n_dirs,
        fit_rows=rows,
        pose_of_row=poses,
        tilt=sig.get("tilt_value"),
        drift=drift_rates,
        holdout=ho,
        covariance=theta_cov,
        param_names=names,
        noise_force=noise_force,
        noise_torque=noise_torque,
        max_condition=max_condition,
    )


def _refuse_mass(mass: float, context: str) -> None:
    """Refuse a non-positive fitted mass (a sign, unit or mount error, or no tool)."""
    if not mass > 0:
        raise GeometryError(
            f"{context + ': ' if context else ''}fitted mass {mass * 1e3:.1f} g is not "
            "positive: check the wrench signs and units, the sensor mount (--sensor-mount) and "
            "that the tool was mounted while recording"
        )


def _max_norm(v: np.ndarray) -> float:
    """Largest row norm of an (N, 3) array."""
    return float(np.sqrt(np.max(np.einsum("ij,ij->i", v, v))))


def _refuse_weak(lam, V, names, cond, max_condition, g, context, rank=None):
    """Raise a GeometryError that names the weakest parameter combination and the fix."""
    pre = f"{context}: " if context else ""
    weak = _weak_combination(V[:, 0], names)
    u = g / np.linalg.norm(g, axis=1, keepdims=True)
    advice = "add poses with the tool horizontal and tilted 30-90 deg in several directions"
    # the centre of mass along an axis is invisible while gravity stays along that axis
    com_idx = [i for i, n in enumerate(names) if n.startswith("com")]
    detail = ""
    if com_idx and np.linalg.norm(V[com_idx, 0]) > 0.5:
        axis = V[com_idx, 0] / np.linalg.norm(V[com_idx, 0])
        axis = axis * np.sign(axis[np.argmax(np.abs(axis))])
        spread = np.degrees(np.max(np.arccos(np.clip(np.abs(u @ axis), 0, 1))))
        if spread < 45:
            detail = (
                f"every gravity direction is within {spread:.0f} deg of the sensor axis "
                f"({axis[0]:+.2f}, {axis[1]:+.2f}, {axis[2]:+.2f}) (the tool hangs straight down "
                "or stands straight up), so the centre of mass along it is invisible; "
            )
    if not detail:
        spread = np.degrees(np.max(np.arccos(np.clip(u @ u.T, -1, 1))))
        off_axis = np.degrees(np.max(np.arccos(np.clip(np.abs(u[:, 2]), 0, 1))))
        if off_axis < 20:
            detail = (
                f"the tool is within {off_axis:.0f} deg of hanging straight down (or standing "
                "up) in every pose, so the centre of mass is poorly seen; "
            )
        elif spread < 60:
            detail = f"the gravity directions in the sensor frame span only {spread:.0f} deg; "
    what = (
        f"rank {rank}/{len(names)}" if rank is not None and rank < len(names)
        else f"condition number {cond:.3g} > {max_condition:g}"
    )
    raise GeometryError(f"{pre}{what}: {detail}{weak} cannot be told apart well; {advice}")


def _fit_standard(g, W, t, context, max_condition, g_B=G_BASE):
    n = len(g)
    Af, bf, At, bt = _normal_equations(g, W, t)
    th_f, (lf, Vf, df), rank_f = _solve_normal(Af, bf)
    th_t, (lt, Vt, dt), rank_t = _solve_normal(At, bt)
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
        # report the weaker block's weakest direction, in names of the 10 physical parameters
        if lf[0] / lf[-1] <= lt[0] / lt[-1]:
            V = np.zeros((pf + pt, 1))
            V[:pf, 0] = Vf[:, 0]
        else:
            V = np.zeros((pf + pt, 1))
            V[pf:, 0] = Vt[:, 0]
        names = tuple(names_f + [s.replace("m*", "") for s in names_t])
        _refuse_weak(lam, V, names, cond, max_condition, g, context, rank)
    _refuse_mass(float(th_f[0]), context)
    rf = W[:, :3] - th_f[0] * g - th_f[1:4]
    rt = W[:, 3:] - np.cross(th_t[0:3], g) - th_t[3:6]
    if t is not None:
        rf = rf - np.outer(t, th_f[4:7])
        rt = rt - np.outer(t, th_t[6:9])
    s2f = float(np.sum(rf * rf)) / max(3 * n - pf, 1)
    s2t = float(np.sum(rt * rt)) / max(3 * n - pt, 1)
    cov = np.zeros((pf + pt, pf + pt))
    cov[:pf, :pf] = s2f * np.linalg.inv(Af)
    cov[pf:, pf:] = s2t * np.linalg.inv(At)
    theta = np.concatenate([th_f, th_t])
    m, mc = theta[0], theta[pf : pf + 3]
    c = mc / m
    # c = (m·c)/m: first-order propagation with the full covariance
    Jc = np.zeros((3, pf + pt))
    Jc[:, 0] = -mc / m**2
    Jc[:, pf : pf + 3] = np.eye(3) / m
    cov_c = Jc @ cov @ Jc.T
    params = GravityParams(
        mass=float(m), com=tuple(c), force_bias=tuple(theta[1:4]),
        torque_bias=tuple(theta[pf + 3 : pf + 6]), gravity_base=tuple(float(x) for x in g_B),
    )
    sd = np.sqrt(np.diag(cov))
    sig = {
        "mass": float(sd[0]),
        "com": np.sqrt(np.diag(cov_c)),
        "force_bias": sd[1:4],
        "torque_bias": sd[pf + 3 : pf + 6],
        "sigma_force": float(np.sqrt(s2f)),
        "sigma_torque": float(np.sqrt(s2t)),
    }
    if t is not None:
        sig.update(force_drift=theta[4:7], torque_drift=theta[pf + 6 : pf + 9],
                   sigma_force_drift=sd[4:7], sigma_torque_drift=sd[pf + 6 : pf + 9])
    sig["residuals"] = np.concatenate([rf, rt], axis=1)
    return params, cov, tuple(names_f + names_t), rank, pf + pt, cond, sig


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
    p = len(x)
    J = np.zeros((n, 6, p))
    J[:, :3, 0:3] = np.swapaxes(R, 1, 2)  # ∂f/∂G = Rᵀ
    from dentical.kinematics.rotations import skew

    J[:, 3:, 0:3] = skew(c) @ np.swapaxes(R, 1, 2)  # ∂(c × RᵀG)/∂G = [c]×·Rᵀ
    J[:, 3:, 3:6] = -skew(gS)  # ∂(c × w)/∂c = −[w]×
    J[:, [0, 1, 2], [6, 7, 8]] = 1.0
    J[:, [3, 4, 5], [9, 10, 11]] = 1.0
    if t is not None:
        J[:, [0, 1, 2], [12, 13, 14]] = t[:, None]
        J[:, [3, 4, 5], [15, 16, 17]] = t[:, None]
    return W - np.concatenate([f, tau], axis=1), J


def _fit_tilt(R, W, t, g_B, context, max_condition, noise_force, noise_torque):
    n = len(R)
    # start: the standard fit's parameters (well defined once the directions check passed)
    g = gravity_in_sensor(R, g_B)
    Hf = _design_force(g, t).reshape(3 * n, -1)
    Ht = _design_torque(g, t).reshape(3 * n, -1)
    th_f = np.linalg.lstsq(Hf, W[:, :3].reshape(-1), rcond=None)[0]
    th_t = np.linalg.lstsq(Ht, W[:, 3:].reshape(-1), rcond=None)[0]
    m0 = th_f[0] if th_f[0] > 0 else 0.1
    x = np.concatenate([m0 * g_B, th_t[:3] / m0, th_f[1:4], th_t[3:6]])
    if t is not None:
        x = np.concatenate([x, th_f[4:7], th_t[6:9]])
    names = (
        "gravity_x", "gravity_y", "gravity_z", "com_x", "com_y", "com_z",
        "force_bias_x", "force_bias_y", "force_bias_z",
        "torque_bias_x", "torque_bias_y", "torque_bias_z",
    )
    if t is not None:
        names += ("force_drift_x", "force_drift_y", "force_drift_z",
                  "torque_drift_x", "torque_drift_y", "torque_drift_z")
    p = len(x)
    npf = 6 if t is None else 9
    s_f, s_t = noise_force, noise_torque
    for _ in range(30):
        r, J = _tilt_residual_jacobian(R, W, t, x)
        w = np.array([1 / s_f] * 3 + [1 / s_t] * 3)
        Jw = (J * w[None, :, None]).reshape(6 * n, p)
        rw = (r * w[None, :]).reshape(-1)
        A = Jw.T @ Jw
        lam, V, d = _scaled_eig(A)
        if lam[0] <= lam[-1] * RANK_RTOL**2:
            break
        dx = np.linalg.solve(A / np.outer(d, d), (Jw.T @ rw) / d) / d
        x = x + dx
        r, _ = _tilt_residual_jacobian(R, W, t, x)
        # weights follow the observed noise, floored so that noise-free data stays well posed
        s_f = max(float(np.sqrt(np.sum(r[:, :3] ** 2) / max(3 * n - npf, 1))), 1e-3 * noise_force)
        s_t = max(float(np.sqrt(np.sum(r[:, 3:] ** 2) / max(3 * n - (p - npf), 1))),
                  1e-3 * noise_torque)
        if np.all(np.abs(dx) <= 1e-12 * (1 + np.abs(x))):
            break
    r, J = _tilt_residual_jacobian(R, W, t, x)
    # covariance from the observed noise; rank and condition from the nominal noise, so that
    # they describe the pose set, not the luck of one recording
    w = np.array([1 / s_f] * 3 + [1 / s_t] * 3)
    Jw = (J * w[None, :, None]).reshape(6 * n, p)
    A = Jw.T @ Jw
    w_nom = np.array([1 / noise_force] * 3 + [1 / noise_torque] * 3)
    Jn = (J * w_nom[None, :, None]).reshape(6 * n, p)
    lam, V, d = _scaled_eig(Jn.T @ Jn)
    rank = int(np.sum(lam > lam[-1] * RANK_RTOL**2))
    cond = float(np.sqrt(lam[-1] / lam[0])) if lam[0] > 0 else float("inf")
    if rank < p:
        # is it the one-axis case? the force block alone tells
        Jf = J[:, :3, :].reshape(3 * n, p)[:, [0, 1, 2, 6, 7, 8]]
        lf, _, _ = _scaled_eig(Jf.T @ Jf)
        if lf[0] <= lf[-1] * RANK_RTOL**2:
            pre = f"{context}: " if context else ""
            raise GeometryError(
                f"{pre}tilt model: rank {rank}/{p}, every pose rotates about one axis in the "
                "base, so the gravity direction cannot be told from the force bias; add "
                "rotations about a second axis (or use --model standard)"
            )
    if rank < p or cond > max_condition:
        _refuse_weak(lam, V, names, cond, max_condition, gravity_in_sensor(R, x[:3]), context, rank)
    cov = np.linalg.inv(A)
    G = x[:3]
    gnorm = float(np.linalg.norm(G))
    m = gnorm / G0
    u = G / gnorm
    down = np.array([0.0, 0.0, -1.0])
    tilt = float(np.arctan2(np.linalg.norm(np.cross(u, down)), u @ down))
    # gravity fitted pointing upwards is a negative mass in disguise
    _refuse_mass(m if u @ down > 0 else -m, context)
    # propagate to mass and tilt: ∂m/∂G = û/g; tilt gradient numerically (small, smooth)
    Jm = np.zeros(p)
    Jm[:3] = u / G0
    Jtilt = np.zeros(p)
    for k in range(3):
        h = 1e-7 * gnorm
        Gp = G.copy()
        Gp[k] += h
        up = Gp / np.linalg.norm(Gp)
        Jtilt[k] = (np.arctan2(np.linalg.norm(np.cross(up, down)), up @ down) - tilt) / h
    sd = np.sqrt(np.diag(cov))
    params = GravityParams(
        mass=m, com=tuple(x[3:6]), force_bias=tuple(x[6:9]), torque_bias=tuple(x[9:12]),
        gravity_base=tuple(G0 * u),
    )
    sig = {
        "mass": float(np.sqrt(Jm @ cov @ Jm)),
        "com": sd[3:6],
        "force_bias": sd[6:9],
        "torque_bias": sd[9:12],
        "tilt": float(np.sqrt(max(Jtilt @ cov @ Jtilt, 0.0))),
        "tilt_value": tilt,
        "sigma_force": s_f,
        "sigma_torque": s_t,
    }
    if t is not None:
        sig.update(force_drift=x[12:15], torque_drift=x[15:18],
                   sigma_force_drift=sd[12:15], sigma_torque_drift=sd[15:18])
    return params, cov, names, rank, p, cond, sig


# --- prediction and planning ------------------------------------------------------------------


def predict_wrench(
    params: GravityParams,
    R_BS: np.ndarray,
    t: np.ndarray | None = None,
    drift: dict | None = None,
) -> np.ndarray:
    """Wrench the sensor should read with no contact, shape (N, 6) (N, N·m).

    ``t`` is time relative to ``drift["t_ref"]`` (s) when a drift is given.
    """
    from dentical.control.wrench import gravity_wrench

    w = gravity_wrench(R_BS, params)
    if drift is not None and t is not None:
        w = w + np.concatenate(
            [np.outer(t, drift["force"]), np.outer(t, drift["torque"])], axis=1
        )
    return w


def predicted_uncertainty(
    g_S: np.ndarray,
    mass: float,
    com: np.ndarray,
    noise_force: float = NOISE_FORCE,
    noise_torque: float = NOISE_TORQUE,
) -> dict:
    """Predicted 1σ and column-scaled condition number of a standard fit on these directions.

    Parameters
    ----------
    g_S : array_like, shape (N, 3)
        Gravity in S per planned row (m/s²).
    mass : float
        Expected tool mass (kg), for the centre-of-mass 1σ.
    com : array_like, shape (3,)
        Expected centre of mass in S (m).
    noise_force, noise_torque : float
        Noise per averaged sample and component (N, N·m).

    Returns
    -------
    dict
        ``condition``, ``rank``, ``mass`` (kg), ``com`` (3,) m, ``force_bias`` (3,) N,
        ``torque_bias`` (3,) N·m; infinite σ where the set is rank deficient.
    """
    g = np.asarray(g_S, float)
    n = len(g)
    Af = _design_force(g).reshape(3 * n, 4)
    At = _design_torque(g).reshape(3 * n, 6)
    Af, At = Af.T @ Af, At.T @ At
    lf, _, _ = _scaled_eig(Af)
    lt, _, _ = _scaled_eig(At)
    lam = np.concatenate([lf, lt])
    rank = int(np.sum(lf > lf[-1] * RANK_RTOL**2) + np.sum(lt > lt[-1] * RANK_RTOL**2))
    inf3 = np.full(3, np.inf)
    out = {"condition": float("inf"), "rank": rank, "mass": float("inf"), "com": inf3,
           "force_bias": inf3, "torque_bias": inf3}
    if rank < 10:
        return out
    Cf = noise_force**2 * np.linalg.inv(Af)
    Ct = noise_torque**2 * np.linalg.inv(At)
    mc = mass * np.asarray(com, float)
    # c = (m·c)/m, blocks independent
    cov_c = Ct[:3, :3] / mass**2 + np.outer(mc, mc) / mass**4 * Cf[0, 0]
    out.update(
        condition=float(np.sqrt(lam.max() / lam.min())),
        mass=float(np.sqrt(Cf[0, 0])),
        com=np.sqrt(np.diag(cov_c)),
        force_bias=np.sqrt(np.diag(Cf)[1:4]),
        torque_bias=np.sqrt(np.diag(Ct)[3:6]),
    )
    return out


# --- adapters: tables in, named-unit summaries out ---------------------------------------------


def sensor_orientations(table, T_flange_sensor: np.ndarray | None = None, robot=None) -> np.ndarray:
    """``R_BS`` of every row of a :class:`dentical.io.csvio.Table`, shape (N, 3, 3).

    Pose columns are taken as the flange pose (TRF and WRF at zero), otherwise joints go
    through the robot's FK; ``T_flange_sensor`` (4, 4) places S in the flange.
    """
    from dentical.kinematics.poses import T_base_flange_from_table

    R_BF = T_base_flange_from_table(table, robot)[:, :3, :3]
    if T_flange_sensor is None:
        return R_BF
    return R_BF @ np.asarray(T_flange_sensor, float)[:3, :3]


def fit_summary(fit: GravityFit, sensor_mount=(0.0,) * 6, source: str = "", where=None) -> dict:
    """The fit as plain numbers in named units, with warnings and a verdict.

    Keys follow the ``--json`` contract of ``dentical gravity-fit`` (``mass_kg``, ``com_mm``,
    ``force_bias_N``, ``torque_bias_Nm``, ``sigma``, ``rms_force_N``, ``rms_torque_Nm``,
    ``max_force_N``, ``condition``, ``rank``, ``n_rows``; ``tilt_deg`` for the tilt model;
    ``holdout`` when used) plus diagnostics. ``where(i)`` names input row i in warnings
    (e.g. :meth:`dentical.io.csvio.Table.where`); default "row i+1".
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
            "poses": (h.poses + 1).tolist(),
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
            "weakly determined; gravity-plan proposes better-spread poses"
        )
    if fit.n_poses < 6:
        warnings.append(f"only {fit.n_poses} poses: 12-24 are recommended")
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
