"""The payload model in linear form: design matrices, normal equations and their solution.

``f = m·g_S + f0`` and ``τ = −[g_S]×·(m·c) + τ0`` are linear in θ = [m, m·c, f0, τ0]
(10 unknowns, 16 with a linear bias drift). The force rows involve only (m, f0) and the
torque rows only (m·c, τ0), so the problem splits into two independent blocks.

This module holds what the standard fit, the identifiability checks and the uncertainty
prediction share: the design matrices (:func:`design_force`, :func:`design_torque`), the
normal equations of both blocks built from sums (:func:`normal_equations`), and the
column-scaled eigen-decomposition, numerical rank and solve of a normal matrix.

Units: m/s² for gravity, N and N·m for wrenches, s for time.
"""

from __future__ import annotations

import numpy as np

from dentical.kinematics.rotations import skew

#: numerical rank tolerance on column-scaled singular values (relative to the largest)
RANK_RTOL = 1e-7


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


def scaled_eig(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigen-decomposition of the column-scaled normal matrix ``D⁻¹AD⁻¹``: (λ asc, V, d)."""
    d = np.sqrt(np.diag(A))
    d = np.where(d > 0, d, 1.0)
    lam, V = np.linalg.eigh(A / np.outer(d, d))
    return lam, V, d


def numerical_rank(lam: np.ndarray) -> int:
    """Rank from ascending eigenvalues of a column-scaled normal matrix (σ ratio > RANK_RTOL)."""
    return int(np.sum(lam > lam[-1] * RANK_RTOL**2))


def normal_equations(g: np.ndarray, W: np.ndarray, t: np.ndarray | None):
    """Normal matrices and right-hand sides of both blocks from sums, without building H.

    Force unknowns ``[m, f0, (ḟ0)]``, torque unknowns ``[m·c, τ0, (τ̇0)]``. O(N) with small
    constants: this is what fits 100 000 rows in a few tens of milliseconds.

    Parameters
    ----------
    g : ndarray, shape (N, 3)
        Gravity in S per row (m/s²).
    W : ndarray, shape (N, 6)
        Measured wrench per row (N, N·m); zeros when only the matrices are wanted.
    t : ndarray, shape (N,), or None
        Time from the reference (s) for the drift unknowns.

    Returns
    -------
    Af : ndarray, shape (4, 4) or (7, 7)
    bf : ndarray, shape (4,) or (7,)
    At : ndarray, shape (6, 6) or (9, 9)
    bt : ndarray, shape (6,) or (9,)
        ``HᵀH`` and ``Hᵀy`` of the force and the torque block.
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


def solve_normal(A: np.ndarray, b: np.ndarray):
    """Solve ``A·θ = b`` through its column-scaled form; returns θ (or None), (λ, V, d), rank."""
    lam, V, d = scaled_eig(A)
    rank = numerical_rank(lam)
    theta = None
    if rank == len(lam):
        theta = np.linalg.solve(A / np.outer(d, d), b / d) / d
    return theta, (lam, V, d), rank
