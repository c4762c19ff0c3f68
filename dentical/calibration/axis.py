"""Insertion axis from the tips of files of different lengths → ``SetTrf``.

Method, errata and precision: docs/calibration.md#insertion-axis.

The tips of two files (found with the TCP method) differ along the insertion direction:
``t̂ = (tip_long − tip_short)/|tip_long − tip_short|``, pointing deeper. ``R = Rx(α)·Ry(β)``
maps the tool z onto t̂ when ``β = asin(t̂x)`` and ``α = atan2(−t̂y, t̂z)``; γ is free (0 by
default). With N ≥ 2 tips of known lengths, a line ``tip_k = a + L_k·v`` is fitted and its
direction ``v/|v|`` used; its angular uncertainty comes from the tips' covariances (or, with
three or more tips and none given, from the fit's own residuals).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dentical.calibration.tcp import MAX_POSITION, TIP_PLAUSIBLE, tip_plausibility_warning
from dentical.errors import GeometryError, InputError
from dentical.kinematics.rotations import euler_xy_from_direction

#: tips closer than this (m) cannot give a direction
MIN_SEPARATION = 1.0e-3
#: a predicted 1σ axis angle above this (rad) means the tips are effectively identical
MAX_SIGMA = math.radians(10.0)
#: a line fit whose tips move less than this per unit of file length has no direction
MIN_SCALE = 0.01
#: |β| above this (rad) warns: α and the γ = 0 convention become ill-defined near ±90°
BETA_WARN = math.radians(80.0)


@dataclass(frozen=True)
class AxisResult:
    """Insertion axis and the ``SetTrf`` that puts the TRF on it. SI (m, rad).

    Attributes
    ----------
    direction : ndarray, shape (3,)
        Unit insertion direction in the flange frame.
    alpha, beta, gamma : float
        Mobile-XYZ angles (rad) with ``Rx(α)·Ry(β)·Rz(γ)·e_z = direction``.
    tcp : ndarray, shape (3,)
        The working file's tip in the flange frame (m).
    cov_direction : ndarray, shape (3, 3) or None
        1σ covariance of ``direction`` (dimensionless), when the tips' uncertainty is known.
    sigma : float or None
        1σ angle of the axis in its worst direction (rad), when known.
    sigma_alpha, sigma_beta : float or None
        1σ of α and β (rad), when known.
    separation : float
        Distance between the extreme tips (m).
    scale : float or None
        |v| of the line fit: tip displacement per unit of file length (1 when the lengths are
        right); None for a plain long/short difference.
    warnings : tuple of str
    """

    direction: np.ndarray
    alpha: float
    beta: float
    gamma: float
    tcp: np.ndarray
    cov_direction: np.ndarray | None
    sigma: float | None
    sigma_alpha: float | None
    sigma_beta: float | None
    separation: float
    scale: float | None = None
    warnings: tuple[str, ...] = field(default_factory=tuple)

    @property
    def settrf(self) -> np.ndarray:
        """``SetTrf`` values ``[x, y, z, α, β, γ]`` (m, rad)."""
        return np.concatenate([self.tcp, [self.alpha, self.beta, self.gamma]])


def angles_from_direction(d: np.ndarray) -> tuple[float, float]:
    """``(α, β)`` in rad with ``Rx(α)·Ry(β)·e_z = d̂``; β in [−π/2, π/2], α in (−π, π].

    Correct for every direction, including ``t̂y = 0`` with ``t̂z < 0`` (α = 180°, where the
    design document's eq 3.25 fails) and ``t̂ = ±x`` (β = ±90°, α = 0 by convention); see
    :func:`dentical.kinematics.rotations.euler_xy_from_direction`.
    """
    alpha, beta = euler_xy_from_direction(d)
    return float(alpha), float(beta)


def angle_jacobian(d: np.ndarray) -> np.ndarray:
    """∂(α, β)/∂d̂ at a unit direction, shape (2, 3) (rad per unit)."""
    x, y, z = (float(v) for v in d)
    ryz2 = y * y + z * z
    ryz = math.sqrt(ryz2)
    J = np.zeros((2, 3))
    if ryz2 > 0:
        J[0, 1] = -z / ryz2
        J[0, 2] = y / ryz2
        J[1, 0] = 1.0 / ryz  # d asin(x)/dx = 1/√(1 − x²) = 1/√(y² + z²) on the unit sphere
    else:
        J[:] = np.inf
    return J


def _check_tips(P: np.ndarray) -> list[str]:
    """Refuse non-finite or absurd tips (m, shape (N, 3)); warn about implausible ones."""
    if not np.all(np.isfinite(P)) or np.abs(P).max() > MAX_POSITION:
        raise InputError(
            f"a tip over {MAX_POSITION:g} m from the flange is not a tool tip: give tips in mm"
        )
    return list(dict.fromkeys(w for w in map(tip_plausibility_warning, P) if w))


def _units_hint(P: np.ndarray) -> str:
    """Appended to a refusal when the tips (m, (N, 3)) sit on the flange: metres given as mm."""
    near = float(np.linalg.norm(P, axis=1).max())
    if near >= TIP_PLAUSIBLE[0]:
        return ""
    return f"; the tips are within {near * 1e3:.3g} mm of the flange: were they given in metres?"


def _direction_warnings(deeper: np.ndarray, shallower: np.ndarray) -> list[str]:
    """Warn when the axis points back toward the flange: a swapped long/short pair.

    ``deeper``, ``shallower``: tips (m, flange frame) of the longer and the shorter file.

    A longer file's tip sticks out farther from the handpiece, hence from the flange origin:
    the deeper tip is the farther one. If not, tool +z would pull the file out of the canal.
    """
    if np.linalg.norm(deeper) < np.linalg.norm(shallower):
        return [
            f"the longer file's tip is nearer the flange ({np.linalg.norm(deeper) * 1e3:.1f} mm) "
            f"than the shorter one's ({np.linalg.norm(shallower) * 1e3:.1f} mm), so tool +z "
            f"would point out of the canal: check that the long and short tips (or the file lengths) "
            f"are not swapped"
        ]
    return []


def _direction_covariance(diff: np.ndarray, cov_diff: np.ndarray) -> np.ndarray:
    """Covariance of ``diff/|diff|`` from that of ``diff`` (first order)."""
    n = float(np.linalg.norm(diff))
    u = diff / n
    J = (np.eye(3) - np.outer(u, u)) / n
    return J @ cov_diff @ J.T


def _finish(
    direction: np.ndarray,
    tcp: np.ndarray,
    cov_dir: np.ndarray | None,
    gamma: float,
    separation: float,
    scale: float | None,
    warnings: list[str],
) -> AxisResult:
    alpha, beta = angles_from_direction(direction)
    sigma = sa = sb = None
    if cov_dir is not None:
        sigma = float(math.sqrt(max(np.linalg.eigvalsh(cov_dir)[-1], 0.0)))
        if abs(beta) < math.pi / 2 - 1e-9:
            Jab = angle_jacobian(direction)
            C = Jab @ cov_dir @ Jab.T
            sa, sb = float(math.sqrt(max(C[0, 0], 0))), float(math.sqrt(max(C[1, 1], 0)))
        if sigma > MAX_SIGMA:
            raise GeometryError(
                f"the tips are {separation * 1e3:.2f} mm apart but their uncertainty gives a 1σ "
                f"axis angle of {math.degrees(sigma):.1f}°; use files differing more in length "
                f"or record more touches"
            )
    if abs(beta) > BETA_WARN:
        warnings.append(
            f"β = {math.degrees(beta):.1f}° is near ±90°: the axis is almost along flange x, "
            f"so α and the γ = 0 convention are ill-defined; choose γ deliberately"
        )
    return AxisResult(
        direction=direction,
        alpha=alpha,
        beta=beta,
        gamma=float(gamma),
        tcp=np.asarray(tcp, float),
        cov_direction=cov_dir,
        sigma=sigma,
        sigma_alpha=sa,
        sigma_beta=sb,
        separation=separation,
        scale=scale,
        warnings=tuple(warnings),
    )


def axis_from_tips(
    tip_long: np.ndarray,
    tip_short: np.ndarray,
    *,
    cov_long: np.ndarray | None = None,
    cov_short: np.ndarray | None = None,
    gamma: float = 0.0,
    tip: str = "long",
) -> AxisResult:
    """Insertion axis from the tips of a long and a short file (flange frame, m).

    Parameters
    ----------
    tip_long, tip_short : ndarray, shape (3,)
        Tips in the flange frame (m).
    cov_long, cov_short : ndarray, shape (3, 3), optional
        Their 1σ covariances (m²); both are needed for an angle uncertainty (the two TCP
        solves are independent, so they add).
    gamma : float
        γ of the ``SetTrf`` (rad).
    tip : {"long", "short"}
        Which file is the working one: its tip becomes the ``SetTrf`` position.

    Raises
    ------
    InputError
        Tips over ``MAX_POSITION`` from the flange (units), or a bad ``tip``.
    GeometryError
        Identical or nearly identical tips, or a 1σ axis angle over 10°.
    """
    L = np.asarray(tip_long, float).reshape(3)
    S = np.asarray(tip_short, float).reshape(3)
    if tip not in ("long", "short"):
        raise InputError(f"the working tip must be long or short, got {tip!r}")
    P = np.array([L, S])
    warnings = _check_tips(P)
    diff = L - S
    sep = float(np.linalg.norm(diff))
    if sep < MIN_SEPARATION:
        raise GeometryError(
            f"the long and short tips are only {sep * 1e3:.3f} mm apart (need "
            f"{MIN_SEPARATION * 1e3:.0f} mm or more): use files of different lengths, ideally "
            f"10 mm or more apart{_units_hint(P)}"
        )
    cov_dir = None
    if cov_long is not None and cov_short is not None:
        cov_dir = _direction_covariance(diff, np.asarray(cov_long) + np.asarray(cov_short))
    warnings += _direction_warnings(L, S)
    return _finish(diff / sep, L if tip == "long" else S, cov_dir, gamma, sep, None, warnings)


def fit_axis_line(
    tips: np.ndarray,
    lengths: np.ndarray,
    *,
    covs: np.ndarray | None = None,
    gamma: float = 0.0,
    tip: str | float = "long",
) -> AxisResult:
    """Insertion axis by a line through N ≥ 2 tips of files of known lengths.

    Fits ``tip_k = a + L_k·v`` by (generalised) least squares and returns the direction
    ``v/|v|``. Its covariance is ``J·Cov(v)·Jᵀ`` with ``Cov(v)`` from the tips' covariances
    when all are given, or from the residuals (σ̂² = ‖r‖²/(3N − 6)) with three or more tips.
    A singular tip covariance (a tip given as exact) admits no weights: the fit is then
    ordinary least squares and the covariances are propagated through it.

    Parameters
    ----------
    tips : ndarray, shape (N, 3)
        Tips in the flange frame (m).
    lengths : ndarray, shape (N,)
        File lengths (m); only their differences matter.
    covs : ndarray, shape (N, 3, 3), optional
        1σ covariance of each tip (m²).
    gamma : float
        γ of the ``SetTrf`` (rad).
    tip : {"long", "short"} or float
        ``SetTrf`` position: the tip of the longest or of the shortest file, or of the file
        with this length (m).

    Raises
    ------
    InputError
        Fewer than 2 tips, equal lengths, no file of the ``tip`` length, tips over
        ``MAX_POSITION`` from the flange.
    GeometryError
        Extreme tips under 1 mm apart, tips that do not move with the length, or a 1σ axis
        angle over 10°.
    """
    P = np.asarray(tips, float).reshape(-1, 3)
    Lk = np.asarray(lengths, float).reshape(-1)
    N = len(P)
    if N < 2 or len(Lk) != N:
        raise InputError(f"a line fit needs at least 2 tips with one length each, got {N}")
    if isinstance(tip, str):
        if tip not in ("long", "short"):
            raise InputError(f"the working tip must be long, short or a file length, got {tip!r}")
        work = int(np.argmax(Lk) if tip == "long" else np.argmin(Lk))
    else:
        match = np.flatnonzero(np.abs(Lk - float(tip)) < 1e-9)
        if len(match) != 1:
            given = ", ".join(f"{v * 1e3:g}" for v in Lk)
            raise InputError(f"tip {float(tip) * 1e3:g} mm: no single file of that length ({given} mm)")
        work = int(match[0])
    warnings = _check_tips(P)
    span = float(Lk.max() - Lk.min())
    if span <= 0:
        raise InputError("the file lengths are all equal: the axis needs files of different lengths")
    sep = float(np.linalg.norm(P[np.argmax(Lk)] - P[np.argmin(Lk)]))
    if sep < MIN_SEPARATION:
        raise GeometryError(
            f"the tips of the longest and shortest files are only {sep * 1e3:.3f} mm apart "
            f"(need {MIN_SEPARATION * 1e3:.0f} mm or more): check the files and lengths"
            f"{_units_hint(P)}"
        )
    # unknowns [a; v]; rows per tip: [I, L_k·I]
    H = np.zeros((3 * N, 6))
    for k in range(N):
        H[3 * k : 3 * k + 3, :3] = np.eye(3)
        H[3 * k : 3 * k + 3, 3:] = Lk[k] * np.eye(3)
    y = P.reshape(-1)
    HtH_inv = np.linalg.inv(H.T @ H)  # regular: the lengths are not all equal
    C = None if covs is None else np.asarray(covs, float).reshape(N, 3, 3)
    eig = None if C is None else np.linalg.eigvalsh(C)  # (N, 3), ascending
    if eig is not None and np.all(eig[:, 0] > 1e-12 * eig.max()):
        # generalised least squares, weights Cov(tip_k)⁻¹ (block diagonal)
        W = np.zeros((3 * N, 3 * N))
        for k in range(N):
            W[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] = np.linalg.inv(C[k])
        HtWH = H.T @ W @ H
        x = np.linalg.solve(HtWH, H.T @ W @ y)
        cov_x = np.linalg.inv(HtWH)
    else:
        x = HtH_inv @ (H.T @ y)
        cov_x = None
        if C is not None:
            # a singular covariance (a tip known exactly) admits no weights: ordinary least
            # squares, with the tips' covariance propagated through it (sandwich form)
            Sigma = np.zeros((3 * N, 3 * N))
            for k in range(N):
                Sigma[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] = C[k]
            G = HtH_inv @ H.T
            cov_x = G @ Sigma @ G.T
        elif N >= 3:
            r = H @ x - y
            s2 = float(r @ r) / (3 * N - 6)
            cov_x = s2 * HtH_inv
    v = x[3:]
    nv = float(np.linalg.norm(v))
    if nv < MIN_SCALE:
        raise GeometryError(
            f"the tips move only {nv:.3g} mm per mm of file length: they do not lie along the "
            f"lengths given; check the files and lengths"
        )
    scale = nv
    if abs(nv - 1.0) > 0.1:
        warnings.append(
            f"the tips move {nv:.2f} mm per mm of file length (expected 1): check the lengths "
            f"given after each file"
        )
    cov_dir = _direction_covariance(v, cov_x[3:, 3:]) if cov_x is not None else None
    warnings += _direction_warnings(P[np.argmax(Lk)], P[np.argmin(Lk)])
    return _finish(v / nv, P[work], cov_dir, gamma, sep, scale, warnings)
