"""Tool-centre point (TCP) from N touches of one fixed point (docs/calibration.md).

With the tip held on one point in N flange poses ``(R_i, p_i)`` (flange in base), every pose
satisfies ``R_i·t + p_i = c``: ``t`` is the tip in the flange frame, ``c`` the touched point in
the base frame. All poses are stacked, ``[R_i | −I]·[t; c] = −p_i``, and solved by least
squares. Eliminating ``c = R̄·t + p̄`` (bars are means over poses) leaves the 3×3 system

    Σ (R_i − R̄)ᵀ(R_i − R̄) · t = −Σ (R_i − R̄)ᵀ(p_i − p̄),   Σ (R_i − R̄)ᵀ(R_i − R̄) = N(I − R̄ᵀR̄)

which is what :func:`solve_tcp` solves (centred sums keep it accurate and O(N)). Its 1σ
covariance is ``σ̂²·(N(I − R̄ᵀR̄))⁻¹`` with ``σ̂² = ‖r‖²/(3N − 6)``, exact for independent,
isotropic touch errors of the tip on the point.

Outliers (a slipped tip) are flagged from the residual distances against a robust scale; with
``robust=True`` they are rejected by least-median-of-squares RANSAC over 3-pose sets followed
by iterated least-squares refinement on the inliers (see docs/calibration.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from dentical.errors import Advice, GeometryError
from dentical.kinematics.rotations import angle_between_rotations

#: fewest poses accepted (2 poses leave the tip along their relative rotation axis unknown)
MIN_POSES = 3
#: below this many poses a warning says the figures are shaky
FEW_POSES = 6
#: smallest largest-rotation-between-poses accepted without ``force`` (IGSIO's 15°)
MIN_SPREAD = math.radians(15.0)
#: an eigenvalue of (I − R̄ᵀR̄) below this means the direction cannot be observed (≈ 0.1° of
#: rotation off a common axis; with 0.03 mm touches and 12 poses its 1σ would be ~9 mm)
RANK_EPS = 1e-6
#: predicted 1σ (m) above which the result is called poor and a warning is printed
POOR_SIGMA = 0.1e-3
#: predicted 1σ (m) up to which the result is called good
GOOD_SIGMA = 0.05e-3
#: condition figure (ratio of largest to smallest principal 1σ) above which advice is given
POOR_CONDITION = 5.0
#: √(χ²₃ quantile 0.999): a pose farther than this many σ from the pivot is an outlier
OUTLIER_K = math.sqrt(16.2662)
#: median of a χ distribution with 3 degrees of freedom: d_i/σ for isotropic Gaussian errors
MEDIAN_CHI3 = math.sqrt(2.365974)
#: residuals below this (m) are never outliers: it is the Meca500's repeatability
OUTLIER_FLOOR = 5e-6
#: RANSAC hypotheses (3-pose sets) drawn; all sets are tried when there are fewer
RANSAC_SETS = 200
#: a 3-pose RANSAC set whose smallest eigenvalue of I − R̄ᵀR̄ is below this (rotations within a
#: few degrees of one axis) cannot give a hypothesis and is skipped
RANSAC_MIN_EIG = 1e-3
#: poses compared pairwise for the largest rotation; larger sets use a subset
SPREAD_PAIRS_MAX = 1000
#: a flange position farther than this (m) from the base is not a robot pose (wrong units)
MAX_POSITION = 10.0
#: a tip closer to the flange origin than this, or farther (m), is implausible for a handpiece:
#: positions given in metres under mm headers, or recorded with a TRF still set
TIP_PLAUSIBLE = (5e-3, 1.0)


@dataclass(frozen=True)
class TcpResult:
    """A solved TCP with its quality figures. SI throughout (m, rad, m²).

    Attributes
    ----------
    tcp : ndarray, shape (3,)
        Tip in the flange frame (m).
    pivot : ndarray, shape (3,)
        Touched point in the base frame (m).
    residual_vectors : ndarray, shape (N, 3)
        ``R_i·t + p_i − c`` for every input pose, used or not (m).
    residuals : ndarray, shape (N,)
        Their lengths: per-pose distance of the tip from the pivot (m).
    rms, mean, max : float
        Of ``residuals`` over the poses used (m).
    sigma : float
        σ̂ = √(‖r‖²/(3n − 6)) over the n poses used: per-coordinate touch noise (m).
    cov : ndarray, shape (6, 6)
        1σ covariance of ``[t; c]`` (m²).
    principal_sigma : ndarray, shape (3,)
        1σ of the tip along its principal directions, largest first (m).
    principal_directions : ndarray, shape (3, 3)
        Column k is the flange-frame direction of ``principal_sigma[k]``.
    condition : float
        √(λ_max/λ_min) of ``I − R̄ᵀR̄``: how much worse the worst tip direction is than the best
        (1 is ideal; large means the rotations were mostly about one axis).
    max_rotation : float
        Largest rotation angle between two poses used (rad).
    outliers : ndarray of int
        0-based data rows flagged as outliers (kept) or, with ``robust``, rejected.
    used : ndarray of bool, shape (N,)
        Poses the solution is computed from.
    robust : bool
        Whether outliers were rejected.
    warnings : tuple of str
        One-line warnings for the user.
    """

    tcp: np.ndarray
    pivot: np.ndarray
    residual_vectors: np.ndarray
    residuals: np.ndarray
    rms: float
    mean: float
    max: float
    sigma: float
    cov: np.ndarray
    principal_sigma: np.ndarray
    principal_directions: np.ndarray
    condition: float
    max_rotation: float
    outliers: np.ndarray
    used: np.ndarray
    robust: bool = False
    warnings: tuple[str, ...] = field(default_factory=tuple)

    @property
    def n_poses(self) -> int:
        """Number of input poses."""
        return int(len(self.residuals))

    @property
    def n_used(self) -> int:
        """Number of poses the solution uses."""
        return int(np.count_nonzero(self.used))

    @property
    def cov_tcp(self) -> np.ndarray:
        """1σ covariance of the tip in the flange frame, shape (3, 3), m²."""
        return self.cov[:3, :3]

    @property
    def sigma_tcp(self) -> np.ndarray:
        """1σ of the tip per flange axis x, y, z (m), shape (3,)."""
        return np.sqrt(np.clip(np.diag(self.cov_tcp), 0.0, None))

    @property
    def settrf(self) -> np.ndarray:
        """``SetTrf`` values ``[x, y, z, 0, 0, 0]`` (m, rad) that put the TRF at the tip."""
        return np.concatenate([self.tcp, np.zeros(3)])

    def verdict(self) -> str:
        """A short human verdict, e.g. ``"good: 1σ 0.012 mm"``."""
        s = float(self.principal_sigma[0])
        grade = "good" if s <= GOOD_SIGMA else ("fair" if s <= POOR_SIGMA else "poor")
        advice = []
        if tip_plausibility_warning(self.tcp):  # a precise answer to the wrong question
            grade = "poor"
            advice.append(f"tip {np.linalg.norm(self.tcp) * 1e3:.3g} mm from the flange, check units")
        text = f"{grade}: 1σ {s * 1e3:.3f} mm"
        if grade != "good":
            if self.condition > POOR_CONDITION:
                u = self.principal_directions[:, 0]
                advice.append(
                    f"rotations mostly about flange axis {format_direction(u)}, add tilted poses"
                )
            elif self.n_used < FEW_POSES:
                advice.append(f"only {self.n_used} poses, add more")
            else:
                advice.append(f"touch noise σ̂ {self.sigma * 1e3:.3f} mm, check the tip does not slip")
        if grade == "good" and self.n_used < FEW_POSES:
            advice.append(f"only {self.n_used} poses, 12 give a surer figure")
        if self.max_rotation < MIN_SPREAD:
            advice.append(f"spread only {math.degrees(self.max_rotation):.1f}°")
        if len(self.outliers):
            if self.robust:
                advice.append(f"{len(self.outliers)} outlier(s) rejected")
            else:
                advice.append(f"{len(self.outliers)} outlier(s) flagged, a robust solve rejects them")
        return text + ("; " + "; ".join(advice) if advice else "")


def format_direction(u: np.ndarray) -> str:
    """``"(x, y, z)"`` of a unit axis, signed so that its largest component is positive."""
    u = np.asarray(u, dtype=float)
    k = int(np.argmax(np.abs(u)))
    if u[k] < 0:  # a direction and its opposite are the same axis; show the positive one
        u = -u
    return "(" + ", ".join(f"{v + 0.0:.3f}" for v in u) + ")"


def tip_plausibility_warning(tip: np.ndarray) -> str | None:
    """A warning when a tip (m, flange frame) is implausibly near or far from the flange."""
    dist = float(np.linalg.norm(tip))
    lo, hi = TIP_PLAUSIBLE
    if lo <= dist <= hi:
        return None
    return (
        f"the tip is {dist * 1e3:.3g} mm from the flange origin, which no handpiece gives: "
        f"check the units (mm; a CSV in metres needs the columns x_m,y_m,z_m) and that the "
        f"poses were recorded after SetTrf(0,0,0,0,0,0)"
    )


def _check_positions(p: np.ndarray, where: list[str] | None) -> None:
    """Refuse flange positions no robot reaches (typically a unit mistake); p is (N, 3), m."""
    far = np.flatnonzero(np.abs(p).max(axis=1) > MAX_POSITION)
    if len(far):
        i = int(far[0])
        at = where[i] if where else f"row {i}"
        raise GeometryError(
            f"{at}: flange position {np.abs(p[i]).max() * 1e3:.3g} mm from the base is not a "
            f"robot pose (over {MAX_POSITION:g} m); check the units of x, y, z"
        )


def split_transforms(T_base_flange: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(R, p)`` of flange transforms, shapes (N, 3, 3) and (N, 3)."""
    T = np.asarray(T_base_flange, dtype=float)
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise ValueError(f"expected (N, 4, 4) transforms, got shape {T.shape}")
    return T[:, :3, :3], T[:, :3, 3]


def solve_normal(R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares tip and pivot from all poses, and the normal matrix.

    Parameters
    ----------
    R : ndarray, shape (N, 3, 3)
        Flange orientations in the base frame.
    p : ndarray, shape (N, 3)
        Flange origins in the base frame (m).

    Returns
    -------
    t : ndarray, shape (3,)
        Tip in the flange frame (m).
    c : ndarray, shape (3,)
        Pivot in the base frame (m).
    M : ndarray, shape (3, 3)
        ``Σ (R_i − R̄)ᵀ(R_i − R̄) = N(I − R̄ᵀR̄)``.

    Raises
    ------
    numpy.linalg.LinAlgError
        If M is exactly singular (callers check the geometry first).
    """
    N = len(R)
    Rbar = R.mean(axis=0)
    pbar = p.mean(axis=0)
    A = (R - Rbar).reshape(3 * N, 3)  # rows (pose, row), the centred stacked system
    b = (p - pbar).reshape(3 * N)
    M = A.T @ A
    t = np.linalg.solve(M, -(A.T @ b))
    c = Rbar @ t + pbar
    return t, c, M


def solve_normal_checked(R: np.ndarray, p: np.ndarray):
    """:func:`solve_normal`, with an exactly singular system reported as rank deficiency."""
    try:
        return solve_normal(R, p)
    except np.linalg.LinAlgError:
        N = len(R)
        A = (R - R.mean(axis=0)).reshape(-1, 3)
        _check_geometry(A.T @ A, N)
        raise GeometryError("rank-deficient poses: add poses tilted 30° or more") from None


def solve_subtract_first(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The design document's method (thesis eq 3.22, corrected): subtract pose 1.

    ``(R_1 − R_k)·t = p_k − p_1`` for k = 2..N, by least squares. Kept for comparison only: it
    is noisier than :func:`solve_normal` and its answer depends on which pose comes first.

    Returns
    -------
    t : ndarray, shape (3,)
        Tip in the flange frame (m).
    """
    A = (R[:1] - R[1:]).reshape(-1, 3)
    b = (p[1:] - p[:1]).reshape(-1)
    return np.linalg.lstsq(A, b, rcond=None)[0]


def residual_vectors(R: np.ndarray, p: np.ndarray, t: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``R_i·t + p_i − c``, shape (N, 3) (m)."""
    # one (3N × 3)·(3,) product: several times faster than the batched einsum
    return (np.ascontiguousarray(R).reshape(-1, 3) @ t).reshape(-1, 3) + (p - c)


def max_rotation_between(R: np.ndarray) -> float:
    """Largest rotation angle between two of the orientations ``R`` (rad).

    Exact up to :data:`SPREAD_PAIRS_MAX` poses. Larger sets compare a subset: the poses
    farthest from the mean orientation plus an even sample, so the figure is a lower bound.
    """
    N = len(R)
    if N < 2:
        return 0.0
    if N > SPREAD_PAIRS_MAX:
        Rbar = R.mean(axis=0)
        k = SPREAD_PAIRS_MAX // 2
        far = np.argpartition(R.reshape(N, 9) @ Rbar.reshape(9), k)[:k]
        even = np.linspace(0, N - 1, k).astype(int)
        R = R[np.unique(np.concatenate([far, even]))]
    F = R.reshape(len(R), 9)
    # trace(R_iᵀ R_j) is the dot product of the flattened matrices; the smallest is the widest
    # pair, whose angle is then taken accurately (arccos of the trace loses digits near 0 and π)
    i, j = np.unravel_index(np.argmin(F @ F.T), (len(R), len(R)))
    return float(angle_between_rotations(R[i], R[j]))


def _check_geometry(M: np.ndarray, n: int, where: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Eigen-decomposition of ``I − R̄ᵀR̄ = M/n``, refusing unobservable directions."""
    w, V = np.linalg.eigh(M / n)
    if w[1] < RANK_EPS:  # two unobservable directions: the orientations do not differ at all
        raise GeometryError(
            f"the poses{where} all have (nearly) the same orientation, so the tip cannot be "
            f"found; tilt the tool 30° or more about the tip in three directions"
        )
    if w[0] < RANK_EPS:
        u = V[:, 0]
        raise GeometryError(
            f"rank-deficient poses{where}: the tip along flange direction {format_direction(u)} cannot be "
            f"observed (every rotation is about that axis); add poses tilted 30° or more about "
            f"another axis"
        )
    return w, V


def _stats(R: np.ndarray, p: np.ndarray, used: np.ndarray, t: np.ndarray, c: np.ndarray):
    """Residual vectors (N, 3) and lengths (N,) of every pose, σ̂ and n over the poses used."""
    r = residual_vectors(R, p, t, c)
    d = np.linalg.norm(r, axis=1)
    n = int(np.count_nonzero(used))
    du = d[used]
    dof = 3 * n - 6
    sigma = math.sqrt(float(du @ du) / dof) if dof > 0 else float("nan")
    return r, d, sigma, n


def _covariance(M: np.ndarray, Rbar: np.ndarray, n: int, sigma: float) -> np.ndarray:
    """σ̂²·(AᵀA)⁻¹ for the stacked system, from its 3×3 Schur complement M (see module doc)."""
    Mi = np.linalg.inv(M)
    Mi = 0.5 * (Mi + Mi.T)
    cov = np.empty((6, 6))
    cov[:3, :3] = Mi
    cov[:3, 3:] = Mi @ Rbar.T
    cov[3:, :3] = Rbar @ Mi
    cov[3:, 3:] = np.eye(3) / n + Rbar @ Mi @ Rbar.T
    s2 = sigma * sigma if math.isfinite(sigma) else float("nan")
    return s2 * cov


def _random_triples(N: int, k: int, rng: np.random.Generator) -> np.ndarray:
    if math.comb(N, 3) <= k:
        return np.array(list(combinations(range(N), 3)), dtype=int)
    out = []
    need = k
    while need > 0:
        cand = rng.integers(0, N, size=(2 * need + 8, 3))
        ok = (cand[:, 0] != cand[:, 1]) & (cand[:, 0] != cand[:, 2]) & (cand[:, 1] != cand[:, 2])
        cand = cand[ok][:need]
        out.append(cand)
        need -= len(cand)
    return np.concatenate(out)


def leverages(R: np.ndarray, cov_unit: np.ndarray) -> np.ndarray:
    """Per-pose leverage ``h_i = trace(A_i·C·A_iᵀ)`` with ``A_i = [R_i | −I]``, shape (N,).

    ``cov_unit`` is ``(AᵀA)⁻¹`` of the fit (the covariance for σ = 1). For a pose in the fit
    ``E‖r_i‖² = σ²(3 − h_i)``; for a pose left out of it ``σ²(3 + h_i)``.
    """
    Ctt, Ctc, Ccc = cov_unit[:3, :3], cov_unit[:3, 3:], cov_unit[3:, 3:]
    # trace(R Ctt Rᵀ) = trace(Ctt) for a rotation; the cross term is 2·trace(R_i·Ctc), which is
    # the dot product of the flattened R_i with the flattened Ctcᵀ
    F = np.asarray(R).reshape(-1, 9)
    return np.trace(Ctt) + np.trace(Ccc) - 2.0 * (F @ Ctc.T.reshape(9))


class _MaskedSums:
    """Per-pose products computed once, so each refinement step costs a few mat-vecs.

    For exact rotations ``Σ(R_i − R̄)ᵀ(R_i − R̄) = n(I − R̄ᵀR̄)`` and
    ``Σ(R_i − R̄)ᵀ(p_i − p̄) = ΣR_iᵀp_i − n·R̄ᵀp̄``, so a masked solve needs only sums.
    """

    def __init__(self, R: np.ndarray, p: np.ndarray):
        self.R, self.p = R, p
        self.F = R.reshape(len(R), 9)
        self.Rtp = np.einsum("nji,nj->ni", R, p)  # R_iᵀ·p_i

    def solve(self, used: np.ndarray):
        w = used.astype(float)
        n = float(w.sum())
        Rbar = (w @ self.F).reshape(3, 3) / n
        pbar = (w @ self.p) / n
        M = n * (np.eye(3) - Rbar.T @ Rbar)
        t = np.linalg.solve(M, -((w @ self.Rtp) - n * (Rbar.T @ pbar)))
        return t, Rbar @ t + pbar, M, Rbar, int(n)

    def d2(self, t: np.ndarray, c: np.ndarray) -> np.ndarray:
        return self.d2_of(self.R, self.p, t, c)

    @staticmethod
    def d2_of(R: np.ndarray, p: np.ndarray, t: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Squared distances ``‖R_i·t + p_i − c‖²``, shape (N,)."""
        r = residual_vectors(R, p, t, c)
        return np.einsum("ni,ni->n", r, r)


def _studentised_inliers(S: _MaskedSums, used: np.ndarray, threshold: float | None) -> np.ndarray:
    """Least squares on ``used``, then which poses are within the cut, leverage-corrected."""
    t, c, M, Rbar, n = S.solve(used)
    d2 = S.d2(t, c)
    if threshold is not None:
        return d2 < threshold**2
    if 3 * n - 6 <= 0:
        return used.copy()
    s2 = float(np.sum(d2[used])) / (3 * n - 6)
    h = leverages(S.F, _covariance(M, Rbar, n, 1.0))
    expected = np.where(used, 3.0 - h, 3.0 + h) / 3.0  # E‖r_i‖²/(3σ²)
    cut2 = np.maximum(OUTLIER_K**2 * s2 * np.clip(expected, 1e-3, None), OUTLIER_FLOOR**2)
    return d2 < cut2


def ransac_inliers(
    R: np.ndarray,
    p: np.ndarray,
    *,
    threshold: float | None = None,
    n_sets: int = RANSAC_SETS,
    seed: int = 0,
    max_iter: int = 20,
    score_max: int = 1000,
) -> np.ndarray:
    """Inlier mask by least-median-of-squares RANSAC over 3-pose sets, then refinement.

    1. Solve every 3-pose set (all of them when there are at most ``n_sets``, else ``n_sets``
       random ones, seeded); skip sets whose own geometry is degenerate.
    2. Keep the hypothesis with the smallest median distance of the poses from its pivot
       (scored on at most ``score_max`` poses, a seeded sample). This needs no threshold and
       survives up to half the poses being bad.
    3. Robust scale ``s = (1 + 5/(N − 3))·√median/MEDIAN_CHI3`` (Rousseeuw's small-sample
       factor); inliers are ``d < max(OUTLIER_K·s, OUTLIER_FLOOR)``, or ``d < threshold`` (m).
    4. Refine: least squares on the inliers, σ̂ from them, and every pose reclassified by its
       leverage-corrected (studentised) distance against ``OUTLIER_K``; repeat until the set
       stops changing.

    Returns
    -------
    used : ndarray of bool, shape (N,)
    """
    N = len(R)
    if N <= MIN_POSES:
        return np.ones(N, bool)
    rng = np.random.default_rng(seed)
    tri = _random_triples(N, n_sets, rng)
    Rt, pt = R[tri], p[tri]  # (K, 3, 3, 3), (K, 3, 3)
    Rbar, pbar = Rt.mean(axis=1), pt.mean(axis=1)
    Rc, pc = Rt - Rbar[:, None], pt - pbar[:, None]
    M = np.einsum("kmai,kmaj->kij", Rc, Rc)
    rhs = -np.einsum("kmai,kma->ki", Rc, pc)
    good = np.linalg.eigvalsh(M / 3.0)[:, 0] > RANSAC_MIN_EIG
    if not np.any(good):
        return np.ones(N, bool)
    M, rhs, Rbar, pbar = M[good], rhs[good], Rbar[good], pbar[good]
    t = np.linalg.solve(M, rhs[..., None])[..., 0]  # (K, 3)
    c = np.einsum("kij,kj->ki", Rbar, t) + pbar
    # a sample (with replacement: cheap, and harmless for a median) scores the hypotheses
    S = np.sort(rng.integers(0, N, score_max)) if N > score_max else slice(None)
    RS, pS = R[S], p[S]
    # R_n·t_k + p_n − c_k for every scored pose n and hypothesis k
    r = np.einsum("nij,kj->kni", RS, t) + (pS[None] - c[:, None])
    med = np.median(np.einsum("kni,kni->kn", r, r), axis=1)
    best = int(np.argmin(med))
    d = np.sqrt(_MaskedSums.d2_of(R, p, t[best], c[best]))
    if threshold is None:
        s = (1.0 + 5.0 / (N - 3)) * math.sqrt(med[best]) / MEDIAN_CHI3
        cut = max(OUTLIER_K * s, OUTLIER_FLOOR)
    else:
        cut = threshold
    used = d < cut
    sums = _MaskedSums(R, p)
    for _ in range(max_iter):
        if np.count_nonzero(used) < MIN_POSES:
            break
        try:
            new = _studentised_inliers(sums, used, threshold)
        except np.linalg.LinAlgError:
            break
        if np.array_equal(new, used):
            break
        used = new
    return used


def solve_tcp(
    T_base_flange: np.ndarray,
    *,
    robust: bool = False,
    force: bool = False,
    threshold: float | None = None,
    min_spread: float = MIN_SPREAD,
    seed: int = 0,
    where: list[str] | None = None,
) -> TcpResult:
    """Tip in the flange frame and touched point in the base frame from N touch poses.

    Parameters
    ----------
    T_base_flange : ndarray, shape (N, 4, 4)
        Flange poses in the base frame (m), all with the tip on one point.
    robust : bool
        Reject outliers (LMedS RANSAC + refinement, :func:`ransac_inliers`) instead of only
        flagging them.
    force : bool
        Accept an orientation spread below ``min_spread``.
    threshold : float, optional
        Fixed outlier distance (m) instead of the data-driven ``OUTLIER_K·σ``.
    min_spread : float
        Smallest accepted largest-rotation-between-poses (rad).
    seed : int
        Seed of the RANSAC sampling (results are reproducible).
    where : list of str, optional
        Per-pose locations (``"file: line L"``) used in messages.

    Returns
    -------
    TcpResult

    Raises
    ------
    GeometryError
        Fewer than 3 poses, a flange position over :data:`MAX_POSITION` from the base, a
        direction of the tip that the rotations cannot observe, or a spread below
        ``min_spread`` without ``force``.
    """
    R, p = split_transforms(T_base_flange)
    R, p = np.ascontiguousarray(R), np.ascontiguousarray(p)
    N = len(R)
    if N < MIN_POSES:
        raise GeometryError(
            f"{N} pose(s): a TCP needs at least {MIN_POSES} (better 12) touches of one point "
            f"in orientations tilted 30° or more"
        )
    _check_positions(p, where)
    warnings: list[str] = []
    used = np.ones(N, bool)
    # geometry of the whole set first: a degenerate set must be refused, not "cleaned"
    t, c, M = solve_normal_checked(R, p)
    w, V = _check_geometry(M, N)
    if robust:
        used = ransac_inliers(R, p, threshold=threshold, seed=seed)
        if np.count_nonzero(used) < MIN_POSES:
            raise GeometryError(
                f"only {np.count_nonzero(used)} of {N} poses agree with each other; "
                f"record the touches again (is the tip slipping?)"
            )
    Ru, pu = (R, p) if used.all() else (R[used], p[used])
    n = len(Ru)
    if n < N:
        t, c, M = solve_normal_checked(Ru, pu)
        w, V = _check_geometry(M, n, " after rejecting outliers")
    spread = max_rotation_between(Ru)
    if spread < min_spread:
        msg = (
            f"orientation spread {math.degrees(spread):.1f}° is below "
            f"{math.degrees(min_spread):.0f}°: tilt the tool 30° or more in three directions"
        )
        if not force:
            raise GeometryError(msg + ", or accept the narrow spread deliberately", remedy="force")
        warnings.append(msg)
    r, d, sigma, n = _stats(R, p, used, t, c)
    du = d[used]
    cov = _covariance(M, Ru.mean(axis=0), n, sigma)
    ev, evec = np.linalg.eigh(cov[:3, :3])
    order = np.argsort(ev)[::-1]
    principal_sigma = np.sqrt(np.clip(ev[order], 0.0, None))
    principal_dirs = evec[:, order]
    condition = float(math.sqrt(w[-1] / w[0]))
    if robust:
        outliers = np.flatnonzero(~used)
    else:
        # the same classification --robust would reject by, but the answer keeps every pose
        outliers = np.flatnonzero(~ransac_inliers(R, p, threshold=threshold, seed=seed))
    implausible = tip_plausibility_warning(t)
    if implausible:
        warnings.append(implausible)
    if n < FEW_POSES:
        warnings.append(
            f"only {n} poses: the uncertainty figures rest on {3 * n - 6} degrees of freedom; "
            f"record 12 or more"
        )
    if principal_sigma[0] > POOR_SIGMA:
        warnings.append(
            f"predicted 1σ of the tip is {principal_sigma[0] * 1e3:.3f} mm along flange "
            f"direction {format_direction(principal_dirs[:, 0])} (over {POOR_SIGMA * 1e3:.1f} mm)"
        )
    if len(outliers) and not robust:
        rows = ", ".join(
            (where[i] if where else f"row {i}") + f" ({d[i] * 1e3:.3f} mm)" for i in outliers[:5]
        )
        more = f" and {len(outliers) - 5} more" if len(outliers) > 5 else ""
        warnings.append(Advice(
            f"{len(outliers)} pose(s) look like outliers: {rows}{more}; a robust solve rejects them",
            remedy="robust",
        ))
    if robust and len(outliers) > 0.4 * N:
        warnings.append(
            f"{len(outliers)} of {N} poses rejected: the recording is suspect, check the tip"
        )
    return TcpResult(
        tcp=t,
        pivot=c,
        residual_vectors=r,
        residuals=d,
        rms=float(math.sqrt(np.mean(du * du))),
        mean=float(np.mean(du)),
        max=float(np.max(du)),
        sigma=sigma,
        cov=cov,
        principal_sigma=principal_sigma,
        principal_directions=principal_dirs,
        condition=condition,
        max_rotation=spread,
        outliers=outliers,
        used=used,
        robust=robust,
        warnings=tuple(warnings),
    )
