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
All quantities SI: kg, m, N, N·m, s, rad. The named-unit report, warnings and verdict are in
:mod:`dentical.calibration.gravity_report`; pose planning in ``gravity_plan``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dentical.control.wrench import G0, G_BASE, GravityParams, gravity_in_sensor, gravity_wrench
from dentical.errors import GeometryError, InputError
from dentical.kinematics.rotations import skew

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

#: refuse a fitted centre of mass farther than this from the sensor origin (m): a tool on a
#: wrist F/T sensor has it within a few hundred mm; 1000x that is a torque-unit error
COM_MAX = 1.0
#: lateral force range of the ATI Mini40 SI-40-2 (N): a heavier fitted tool means a unit error
SENSOR_FORCE_RANGE = 40.0
#: Gauss–Newton iterations of the tilt model, and its stopping step in units of each
#: parameter's 1σ (it typically stops after 3–10 steps from the linear start)
MAX_ITER = 50
STEP_TOL = 1e-4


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


def poses_from_labels(labels) -> tuple[np.ndarray, list[str]]:
    """Pose index of every row from a ``pose`` column, and the label of each pose.

    Rows with the same label form one pose, numbered 0, 1, ... in order of first appearance:
    revisits and rows whose recorded angles jitter between samples stay together.
    """
    index: dict[str, int] = {}
    out = np.array([index.setdefault(str(v).strip(), len(index)) for v in labels], dtype=int)
    return out, list(index)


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
    Hf = design_force(G0 * dirs).reshape(-1, 4)
    Ht = design_torque(G0 * dirs).reshape(-1, 6)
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


def design_force(g: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
    """Force rows ``[g_S, I, (t·I)]`` for unknowns ``[m, f0, (ḟ0)]``, shape (N, 3, 4 or 7).

    ``g`` (N, 3) is gravity in S (m/s²), ``t`` (N,) the time from the reference (s).
    """
    N = len(g)
    H = np.zeros((N, 3, 4 if t is None else 7))
    H[:, :, 0] = g
    H[:, :, 1:4] = np.eye(3)
    if t is not None:
        H[:, :, 4:7] = t[:, None, None] * np.eye(3)
    return H


def design_torque(g: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
    """Torque rows ``[−[g_S]×, I, (t·I)]`` for unknowns ``[m·c, τ0, (τ̇0)]``, shape (N, 3, 6 or 9)."""
    N = len(g)
    H = np.zeros((N, 3, 6 if t is None else 9))
    H[:, :, 0:3] = -skew(g)  # c × (m·g) = −[g]×·(m·c)
    H[:, :, 3:6] = np.eye(3)
    if t is not None:
        H[:, :, 6:9] = t[:, None, None] * np.eye(3)
    return H


def _scaled_eig(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigen-decomposition of the column-scaled normal matrix ``D⁻¹AD⁻¹``: (λ asc, V, d)."""
    d = np.sqrt(np.diag(A))
    d = np.where(d > 0, d, 1.0)
    lam, V = np.linalg.eigh(A / np.outer(d, d))
    return lam, V, d


def _numerical_rank(lam: np.ndarray) -> int:
    """Rank from ascending eigenvalues of a column-scaled normal matrix (σ ratio > RANK_RTOL)."""
    return int(np.sum(lam > lam[-1] * RANK_RTOL**2))


def _normal_equations(g: np.ndarray, W: np.ndarray, t: np.ndarray | None):
    """Normal matrices and right-hand sides of both blocks from sums, without building H.

    Force unknowns ``[m, f0, (ḟ0)]``, torque unknowns ``[m·c, τ0, (τ̇0)]``. O(N) with small
    constants: this is what fits 100 000 rows in a few tens of milliseconds.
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
    At[0:3, 3:6] = skew(sg)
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
        At[0:3, 6:9] = skew(sgt)
        At[6:9, 0:3] = At[0:3, 6:9].T
        At[3:6, 6:9] = At[6:9, 3:6] = st * eye
        At[6:9, 6:9] = st2 * eye
        bt[6:9] = t @ tau
    return Af, bf, At, bt


def _solve_normal(A: np.ndarray, b: np.ndarray):
    """Solve ``A·θ = b`` through its column-scaled form; returns θ (or None), (λ, V, d), rank."""
    lam, V, d = _scaled_eig(A)
    rank = _numerical_rank(lam)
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


@dataclass(frozen=True)
class _Solution:
    """What a model solver hands back to :func:`fit_gravity` (SI)."""

    params: GravityParams
    covariance: np.ndarray  # of the solver's internal parameter vector, shape (p, p)
    names: tuple[str, ...]  # of that vector (p,)
    rank: int
    condition: float
    sigma: dict  # 1σ of mass, com (3,), force_bias (3,), torque_bias (3,) [, tilt]
    sigma_force: float  # σ̂ per component from the residuals (N)
    sigma_torque: float  # (N·m)
    residuals: np.ndarray  # (n, 6) measured minus fitted
    tilt: float | None = None  # rad, tilt model only
    drift: dict | None = None  # force, torque (3,) N/s, N·m/s and their sigma_force/_torque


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
        equal orientation form one pose (:func:`group_poses`).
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
        a non-positive mass or an implausible centre of mass.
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
    poses = group_poses(R_BS) if pose_of_row is None else np.asarray(pose_of_row, int)
    if poses.shape != (len(R_BS),):
        raise InputError(f"pose_of_row: expected {len(R_BS)} pose indices, got {poses.shape}")
    ho_poses = _holdout_poses(holdout, int(poses.max()) + 1 if len(poses) else 0)
    fit_mask = ~np.isin(poses, ho_poses)
    rows, held = np.flatnonzero(fit_mask), np.flatnonzero(~fit_mask)
    context = f"after holding out {holdout} poses" if holdout else ""

    g_B = np.asarray(gravity_base, float)
    g = gravity_in_sensor(R_BS, g_B)
    n_dirs = check_directions(g[rows], context)
    tt, t_ref = None, 0.0
    if drift:
        tt_all = np.asarray(t, float)
        t_ref = float(np.mean(tt_all[rows]))
        tt = tt_all - t_ref
    t_fit = None if tt is None else tt[rows]
    visit = _visits(poses[rows])
    if model == "standard":
        sol = _fit_standard(g[rows], W[rows], t_fit, g_B, context, max_condition, visit)
    else:
        sol = _fit_tilt(R_BS[rows], W[rows], t_fit, g_B, context, max_condition,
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
        n_poses=int(np.count_nonzero(np.bincount(poses[rows]))),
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


def _visits(poses: np.ndarray) -> np.ndarray | None:
    """Visit index (0, 1, ...) of every row: a run of consecutive rows at one pose.

    None when every visit is one row. Rows of one visit share its disturbance (settling,
    cable drag, hysteresis), so they are not independent samples: the 1σ then come from
    the visit means, or they would shrink as 1/√(rows per visit) however little the
    extra rows tell.
    """
    if len(poses) == 0:
        return None
    visit = np.cumsum(np.r_[True, poses[1:] != poses[:-1]]) - 1
    return None if visit[-1] + 1 == len(poses) else visit


def _visit_means(visit: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Mean over each visit of the rows of ``a``, shape (n, ...) → (V, ...)."""
    flat = a.reshape(len(a), -1)
    counts = np.bincount(visit)
    out = np.column_stack([np.bincount(visit, weights=flat[:, j]) for j in range(flat.shape[1])])
    return (out / counts[:, None]).reshape((len(counts),) + a.shape[1:])


def _holdout_poses(holdout: int, n_poses: int) -> np.ndarray:
    """``holdout`` pose indices spread evenly over ``n_poses`` (empty for 0)."""
    if not holdout:
        return np.zeros(0, dtype=int)
    if holdout < 0 or holdout >= n_poses:
        raise InputError(
            f"--holdout {holdout}: must be between 1 and {n_poses - 1} (there are "
            f"{n_poses} poses)"
        )
    # the middle of each of `holdout` equal slices: distinct, because n_poses/holdout > 1
    return ((np.arange(holdout) + 0.5) * n_poses / holdout).astype(int)


def _check_physical(mass: float, com: np.ndarray, context: str) -> None:
    """Refuse a non-positive mass or a centre of mass no tool on a wrist sensor can have.

    Both are symptoms of a sign, unit or mount error rather than of the tool: a torque
    column in N·mm read as N·m puts the centre of mass 1000× too far out.
    """
    pre = f"{context}: " if context else ""
    if not mass > 0:
        raise GeometryError(
            f"{pre}fitted mass {mass * 1e3:.1f} g is not positive: check the wrench signs and "
            "units, the sensor mount (--sensor-mount) and that the tool was mounted while "
            "recording"
        )
    dist = float(np.linalg.norm(com))
    if not dist <= COM_MAX:
        raise GeometryError(
            f"{pre}fitted centre of mass {dist * 1e3:.0f} mm from the sensor origin is not "
            f"plausible (limit {COM_MAX * 1e3:.0f} mm): check the torque units (N·m unless "
            "the header says e.g. tx_Nmm) and the force units (N unless e.g. fx_mN)"
        )


def _max_norm(v: np.ndarray) -> float:
    """Largest row norm of an (N, 3) array."""
    return float(np.sqrt(np.max(np.einsum("ij,ij->i", v, v))))


def _refuse_weak(lam, V, names, cond, max_condition, g, context, rank=None):
    """Raise a GeometryError that names the weakest parameter combination and the fix.

    ``lam``/``V`` are the ascending eigenvalues and eigenvectors of the column-scaled normal
    matrix (``V[:, 0]`` the weakest combination), ``names`` its parameters, ``g`` (n, 3) the
    gravity directions in S of the fitted rows.
    """
    pre = f"{context}: " if context else ""
    weak = _weak_combination(V[:, 0], names)
    what = (
        f"rank {rank}/{len(names)}" if rank is not None and rank < len(names)
        else f"condition number {cond:.3g} > {max_condition:g}"
    )
    if "drift" in weak:
        raise GeometryError(
            f"{pre}{what}: {weak} cannot be told apart well: the drift needs times that "
            "spread over the recording (the t column), best with the poses visited twice; "
            "fit without --drift otherwise"
        )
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
    raise GeometryError(f"{pre}{what}: {detail}{weak} cannot be told apart well; {advice}")


def _fit_standard(g, W, t, g_B, context, max_condition, visit=None) -> _Solution:
    """The linear model: two independent blocks solved from their normal equations.

    ``g`` (n, 3) gravity in S (m/s²), ``W`` (n, 6) wrenches, ``t`` (n,) time from the
    reference or None, ``visit`` (n,) the visit of each row when some visit has several
    (see :func:`_visits`).
    """
    n = len(g)
    Af, bf, At, bt = _normal_equations(g, W, t)
    th_f, (lf, Vf, _), rank_f = _solve_normal(Af, bf)
    th_t, (lt, Vt, _), rank_t = _solve_normal(At, bt)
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
        _refuse_weak(lam, V, names, cond, max_condition, g, context, rank)
    m, mc = float(th_f[0]), th_t[0:3]
    _check_physical(m, mc / m if m > 0 else np.zeros(3), context)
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
        gv, rfv, rtv = (_visit_means(visit, a) for a in (g, rf, rt))
        tv = None if t is None else _visit_means(visit, t)
        Af_u, _, At_u, _ = _normal_equations(gv, np.zeros((len(gv), 6)), tv)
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
    return _Solution(
        params=params, covariance=cov, names=tuple(names_f + names_t), rank=rank,
        condition=cond,
        sigma={"mass": float(sd[0]), "com": np.sqrt(np.diag(Jc @ cov @ Jc.T)),
               "force_bias": sd[1:4], "torque_bias": sd[pf + 3 : pf + 6]},
        sigma_force=s_f, sigma_torque=s_t,
        residuals=np.concatenate([rf, rt], axis=1), drift=drift,
    )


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


def _fit_tilt(R, W, t, g_B, context, max_condition, noise_force, noise_torque,
              visit=None) -> _Solution:
    """Gravity direction free: Gauss–Newton on x = [G, c, f0, τ0, (ḟ0, τ̇0)] (G = m·g_B, N).

    Rows are weighted by the observed noise of force and torque, re-estimated each step.
    ``visit`` as for :func:`_fit_standard`.
    """
    n = len(R)
    # start: the linear standard fit (well defined once the directions check passed)
    g = gravity_in_sensor(R, g_B)
    Af, bf, At, bt = _normal_equations(g, W, t)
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
        lam, V, d = _scaled_eig(A)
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
    lam, V, _ = _scaled_eig(Jn.T @ Jn)
    rank = _numerical_rank(lam)
    cond = float(np.sqrt(lam[-1] / lam[0])) if lam[0] > 0 else float("inf")
    pre = f"{context}: " if context else ""
    if rank < p:
        # is it the one-axis case? the force block alone tells
        Jf = J[:, :3, :].reshape(3 * n, p)[:, [0, 1, 2, 6, 7, 8]]
        if _numerical_rank(_scaled_eig(Jf.T @ Jf)[0]) < 6:
            raise GeometryError(
                f"{pre}tilt model: rank {rank}/{p}, every pose rotates about one axis in the "
                "base, so the gravity direction cannot be told from the force bias; add "
                "rotations about a second axis (or use --model standard)"
            )
    G = x[:3]
    gnorm = float(np.linalg.norm(G))
    m, u = gnorm / G0, G / gnorm
    if rank < p:
        _refuse_weak(lam, V, names, cond, max_condition, gravity_in_sensor(R, u), context, rank)
    # before the condition number, which a unit error in c inflates: gravity fitted pointing
    # upwards is a negative mass in disguise
    _check_physical(m if u[2] < 0 else -m, x[3:6], context)
    if cond > max_condition:
        _refuse_weak(lam, V, names, cond, max_condition, gravity_in_sensor(R, u), context, rank)
    if not converged:
        raise GeometryError(
            f"{pre}tilt model: Gauss-Newton did not converge in {MAX_ITER} iterations: the "
            "wrenches do not fit one rigid tool under gravity; check the units and the sensor "
            "mount, or use --model standard"
        )
    # covariance from the observed noise, of the visit means when visits have several rows
    # (r and J are linear in R and t, so their visit means are those of the mean visit)
    Jc, rc = (J, r) if visit is None else (_visit_means(visit, J), _visit_means(visit, r))
    nc = len(rc)
    s_fc = max(float(np.sqrt(np.sum(rc[:, :3] ** 2) / max(3 * nc - p_force, 1))),
               1e-3 * noise_force)
    s_tc = max(float(np.sqrt(np.sum(rc[:, 3:] ** 2) / max(3 * nc - (p - p_force), 1))),
               1e-3 * noise_torque)
    w = np.array([1 / s_fc] * 3 + [1 / s_tc] * 3)
    Jw = (Jc * w[None, :, None]).reshape(6 * nc, p)
    cov = np.linalg.inv(Jw.T @ Jw)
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
    return _Solution(
        params=params, covariance=cov, names=names, rank=rank, condition=cond,
        sigma={"mass": float(np.sqrt(u @ cov[:3, :3] @ u)) / G0,  # ∂m/∂G = û/g
               "com": sd[3:6], "force_bias": sd[6:9], "torque_bias": sd[9:12],
               "tilt": sigma_tilt},
        sigma_force=s_f, sigma_torque=s_t, residuals=r, tilt=tilt, drift=drift,
    )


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
    Af, _, At, _ = _normal_equations(g, np.zeros((len(g), 6)), None)
    lf, lt = _scaled_eig(Af)[0], _scaled_eig(At)[0]
    lam = np.concatenate([lf, lt])
    rank = _numerical_rank(lf) + _numerical_rank(lt)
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


# --- adapter: a CSV table in -------------------------------------------------------------------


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
