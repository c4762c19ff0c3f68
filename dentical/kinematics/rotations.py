"""Rotations and rigid transforms, vectorised over leading axes.

Conventions (REFERENCE.md §2): Mecademic Euler angles are *mobile* (intrinsic) XYZ,
``R = Rx(α)·Ry(β)·Rz(γ)``, as scipy's ``Rotation.from_euler('XYZ', ...)`` (upper case).
A pose is ``[x, y, z, α, β, γ]`` in m and rad; matrices are row-major, ``T[..., :3, :3] = R``.
"""

from __future__ import annotations

import numpy as np

#: below this |cos β| the Euler decomposition is at gimbal lock and α is set to 0
GIMBAL_EPS = 1e-14


def matrix_from_euler_xyz(e: np.ndarray) -> np.ndarray:
    """Rotation matrix ``Rx(α)·Ry(β)·Rz(γ)`` from mobile-XYZ Euler angles.

    Parameters
    ----------
    e : array_like, shape (..., 3)
        ``[α, β, γ]`` in rad.

    Returns
    -------
    R : ndarray, shape (..., 3, 3)
    """
    e = np.asarray(e, dtype=float)
    ca, cb, cg = np.cos(e[..., 0]), np.cos(e[..., 1]), np.cos(e[..., 2])
    sa, sb, sg = np.sin(e[..., 0]), np.sin(e[..., 1]), np.sin(e[..., 2])
    R = np.empty(e.shape[:-1] + (3, 3))
    R[..., 0, 0] = cb * cg
    R[..., 0, 1] = -cb * sg
    R[..., 0, 2] = sb
    R[..., 1, 0] = ca * sg + sa * sb * cg
    R[..., 1, 1] = ca * cg - sa * sb * sg
    R[..., 1, 2] = -sa * cb
    R[..., 2, 0] = sa * sg - ca * sb * cg
    R[..., 2, 1] = sa * cg + ca * sb * sg
    R[..., 2, 2] = ca * cb
    return R


def euler_xyz_from_matrix(R: np.ndarray) -> np.ndarray:
    """Mobile-XYZ Euler angles of a rotation matrix, β in [−π/2, π/2].

    At gimbal lock (β = ±90°) only α ± γ is defined; α is then set to 0 and γ carries
    the whole rotation about the (coincident) x and z axes.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)

    Returns
    -------
    e : ndarray, shape (..., 3)
        ``[α, β, γ]`` in rad, α and γ in (−π, π].
    """
    R = np.asarray(R, dtype=float)
    r02 = R[..., 0, 2]
    cb = np.hypot(R[..., 0, 0], R[..., 0, 1])
    beta = np.arctan2(r02, cb)
    regular = cb > GIMBAL_EPS
    alpha = np.where(regular, np.arctan2(-R[..., 1, 2], R[..., 2, 2]), 0.0)
    # γ from row 1 of Rx(α)ᵀ·R = Ry(β)·Rz(γ), which is [sγ, cγ, 0] for every β: near gimbal
    # lock this lets γ absorb the error of the ill-conditioned α, so the angles still
    # rebuild R to round-off
    ca, sa = np.cos(alpha), np.sin(alpha)
    gamma = np.arctan2(
        ca * R[..., 1, 0] + sa * R[..., 2, 0],
        ca * R[..., 1, 1] + sa * R[..., 2, 1],
    )
    # report the ±180° boundary as +180°, as the half-open range (−π, π] promises
    alpha = np.where(alpha <= -np.pi + 1e-12, np.pi, alpha)
    gamma = np.where(gamma <= -np.pi + 1e-12, np.pi, gamma)
    return np.stack([alpha, beta, gamma], axis=-1)


def transform_from_pose(pose: np.ndarray) -> np.ndarray:
    """4×4 transform from a pose ``[x, y, z, α, β, γ]`` (m, rad; mobile XYZ).

    Parameters
    ----------
    pose : array_like, shape (..., 6)

    Returns
    -------
    T : ndarray, shape (..., 4, 4)
    """
    pose = np.asarray(pose, dtype=float)
    T = np.zeros(pose.shape[:-1] + (4, 4))
    T[..., :3, :3] = matrix_from_euler_xyz(pose[..., 3:])
    T[..., :3, 3] = pose[..., :3]
    T[..., 3, 3] = 1.0
    return T


def pose_from_transform(T: np.ndarray) -> np.ndarray:
    """Pose ``[x, y, z, α, β, γ]`` (m, rad; mobile XYZ) of a 4×4 transform, shape (..., 6)."""
    T = np.asarray(T, dtype=float)
    return np.concatenate([T[..., :3, 3], euler_xyz_from_matrix(T[..., :3, :3])], axis=-1)


def invert_transform(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms, shape (..., 4, 4)."""
    T = np.asarray(T, dtype=float)
    Ti = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    Ti[..., :3, :3] = Rt
    Ti[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    Ti[..., 3, 3] = 1.0
    return Ti


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix ``[v]×`` with ``[v]× @ w == v × w``; shape (..., 3) → (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Angle of rotation matrices (rad, in [0, π]), robust near 0 and π."""
    R = np.asarray(R, dtype=float)
    tr = np.trace(R, axis1=-2, axis2=-1)
    w = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    return np.arctan2(np.linalg.norm(w, axis=-1), tr - 1.0)


def euler_rate_matrix(e: np.ndarray) -> np.ndarray:
    """E(α, β) with ω = E·[α̇, β̇, γ̇] for mobile-XYZ angles (thesis eq 3.13), shape (..., 3, 3).

    Singular at β = ±90° (cos β = 0).
    """
    e = np.asarray(e, dtype=float)
    ca, sa = np.cos(e[..., 0]), np.sin(e[..., 0])
    cb, sb = np.cos(e[..., 1]), np.sin(e[..., 1])
    E = np.zeros(e.shape[:-1] + (3, 3))
    E[..., 0, 0] = 1.0
    E[..., 0, 2] = sb
    E[..., 1, 1] = ca
    E[..., 1, 2] = -sa * cb
    E[..., 2, 1] = sa
    E[..., 2, 2] = ca * cb
    return E


def euler_rate_matrix_inverse(e: np.ndarray) -> np.ndarray:
    """E⁻¹(α, β): ``[α̇, β̇, γ̇] = E⁻¹·ω``, shape (..., 3, 3). Infinite at β = ±90°."""
    e = np.asarray(e, dtype=float)
    ca, sa = np.cos(e[..., 0]), np.sin(e[..., 0])
    cb, sb = np.cos(e[..., 1]), np.sin(e[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_cb = 1.0 / cb
    Ei = np.zeros(e.shape[:-1] + (3, 3))
    Ei[..., 0, 0] = 1.0
    Ei[..., 0, 1] = sa * sb * inv_cb
    Ei[..., 0, 2] = -ca * sb * inv_cb
    Ei[..., 1, 1] = ca
    Ei[..., 1, 2] = sa
    Ei[..., 2, 1] = -sa * inv_cb
    Ei[..., 2, 2] = ca * inv_cb
    return Ei
