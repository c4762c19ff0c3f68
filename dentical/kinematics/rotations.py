"""Rotations and rigid transforms, vectorised over leading axes: the one home for them in dentical.

Conventions (docs/conventions.md#euler-angles):

* Mecademic Euler angles are *mobile* (intrinsic) XYZ, ``R = Rx(α)·Ry(β)·Rz(γ)``, as scipy's
  ``Rotation.from_euler('XYZ', ...)`` (upper case).
* URDF ``rpy`` is *fixed-axis* roll-pitch-yaw, ``R = Rz(yaw)·Ry(pitch)·Rx(roll)``, as scipy's
  ``Rotation.from_euler('xyz', ...)`` (lower case) and Pinocchio's ``rpy.rpyToMatrix``.
* A pose is ``[x, y, z, α, β, γ]`` in m and rad; a transform ``T_a_b`` (4, 4) maps coordinates
  in frame b to frame a, ``T[..., :3, :3] = R_a_b``; matrices are row-major.
* A rotation vector (axis-angle) is ``θ·k`` with unit axis k and angle θ in rad.

Names follow pytransform3d (``matrix_from_*``, ``*_from_matrix``). scipy is imported inside the
functions that use it: importing it costs about 0.2 s, which the CLI and the control loop should
not pay for the helpers that do not need it.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "flat_rotation",
    "GIMBAL_EPS",
    "angle_between_rotations",
    "angle_between_vectors",
    "direction_from_euler_xy",
    "euler_rate_matrix",
    "euler_rate_matrix_inverse",
    "euler_xy_from_direction",
    "euler_xyz_from_matrix",
    "invert_transform",
    "matrix_from_euler_xyz",
    "matrix_from_rotvec",
    "matrix_from_urdf_rpy",
    "matrix_from_z_axis",
    "pose_from_transform",
    "rotation_angle",
    "rotvec_from_matrix",
    "skew",
    "transform_from",
    "transform_from_pose",
    "urdf_rpy_from_matrix",
]

#: below this |cos β| the Euler decomposition is at gimbal lock and α is set to 0
GIMBAL_EPS = 1e-14


# --- Mecademic mobile-XYZ Euler angles --------------------------------------------------------


def matrix_from_euler_xyz(e: np.ndarray) -> np.ndarray:
    """Rotation matrix ``Rx(α)·Ry(β)·Rz(γ)`` from mobile-XYZ Euler angles.

    Equal to scipy's ``Rotation.from_euler('XYZ', e).as_matrix()`` (to 1e-15), but written
    out because it is 8–10× faster on batches of 100 or more rotations (2× on one),
    which the FK, the gravity planner and the synthetic data generators call in bulk.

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

    At gimbal lock (|cos β| < :data:`GIMBAL_EPS`) only α ± γ is defined; α is then set to 0
    and γ carries the whole rotation about the (coincident) x and z axes.

    Why not scipy's ``as_euler('XYZ')``: close to (not at) gimbal lock α is ill-conditioned,
    and here γ is computed from ``Rx(α)ᵀ·R`` so that it absorbs α's error: the three angles
    rebuild R to ~1e-14 for every β (measured over 2.4·10⁵ rotations with π/2 − |β| from 0 to
    1e-3: at most 1.6e-14, where |cos β| is just below :data:`GIMBAL_EPS` and α is set to 0;
    1e-15 elsewhere). scipy 1.17 treats |β| within about 1e-7 rad of 90° as gimbal lock,
    warns, and its angles then rebuild R only to ~2e-7. This version is also 4–7×
    faster on batches of 100 or more.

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


def direction_from_euler_xy(e: np.ndarray) -> np.ndarray:
    """Unit z axis of ``Rx(α)·Ry(β)``: ``[sin β, −sin α·cos β, cos α·cos β]``.

    The direction a tool's +z points at in the flange frame for ``SetTrf`` angles α, β (γ, a
    spin about that axis, does not move it).

    Parameters
    ----------
    e : array_like, shape (..., 2)
        ``[α, β]`` in rad.

    Returns
    -------
    d : ndarray, shape (..., 3)
        Unit vectors.
    """
    e = np.asarray(e, dtype=float)
    ca, sa = np.cos(e[..., 0]), np.sin(e[..., 0])
    cb, sb = np.cos(e[..., 1]), np.sin(e[..., 1])
    return np.stack([sb, -sa * cb, ca * cb], axis=-1)


def euler_xy_from_direction(d: np.ndarray) -> np.ndarray:
    """``[α, β]`` with ``Rx(α)·Ry(β)·e_z = d/|d|``, inverse of :func:`direction_from_euler_xy`.

    Correct for every direction: ``d_y = 0`` with ``d_z < 0`` gives α = π (not −π), and
    ``d = ±x`` (β = ±90°) gives α = 0 by convention. β is computed as
    ``atan2(d_x, hypot(d_y, d_z))``, which keeps its digits near ±90° where ``asin`` does not.

    Parameters
    ----------
    d : array_like, shape (..., 3)
        Non-zero directions of any length.

    Returns
    -------
    e : ndarray, shape (..., 2)
        α in (−π, π], β in [−π/2, π/2] (rad).
    """
    d = np.asarray(d, dtype=float)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    ryz = np.hypot(d[..., 1], d[..., 2])
    beta = np.arctan2(d[..., 0], ryz)
    alpha = np.where(ryz < 1e-15, 0.0, np.arctan2(-d[..., 1], d[..., 2]))
    alpha = np.where(alpha <= -np.pi + 1e-15, np.pi, alpha)  # atan2(−0.0, −1) = −π
    return np.stack([alpha, beta], axis=-1) + 0.0


# --- URDF roll-pitch-yaw ----------------------------------------------------------------------


def matrix_from_urdf_rpy(rpy) -> np.ndarray:
    """Rotation matrix of a URDF ``rpy``: ``Rz(yaw)·Ry(pitch)·Rx(roll)``.

    scipy's extrinsic ``'xyz'``. Note this is not the Mecademic mobile-XYZ convention.

    Parameters
    ----------
    rpy : array_like, shape (..., 3)
        ``[roll, pitch, yaw]`` in rad.

    Returns
    -------
    R : ndarray, shape (..., 3, 3)
    """
    from scipy.spatial.transform import Rotation

    rpy = np.asarray(rpy, dtype=float)
    R = Rotation.from_euler("xyz", rpy.reshape(-1, 3)).as_matrix()
    return R.reshape(rpy.shape[:-1] + (3, 3))


def urdf_rpy_from_matrix(R: np.ndarray) -> np.ndarray:
    """URDF ``rpy`` of a rotation matrix, inverse of :func:`matrix_from_urdf_rpy`.

    ``Rz(y)·Ry(p)·Rx(r) = (Rx(−r)·Ry(−p)·Rz(−y))ᵀ``, so the angles are those of
    :func:`euler_xyz_from_matrix` of ``Rᵀ``, negated. That keeps its accuracy near pitch = ±90°
    (a DH arm's 90° twists put URDF joint origins there), where scipy's ``as_euler('xyz')``
    rebuilds R only to ~2e-7 and warns.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)

    Returns
    -------
    rpy : ndarray, shape (..., 3)
        ``[roll, pitch, yaw]`` in rad: pitch in [−π/2, π/2], roll and yaw in (−π, π];
        roll = 0 at pitch = ±90°.
    """
    R = np.asarray(R, dtype=float)
    rpy = -euler_xyz_from_matrix(np.swapaxes(R, -1, -2))
    # negation maps the +π boundary to −π: report it as +π again; + 0.0 turns −0 into 0
    return np.where(rpy <= -np.pi + 1e-12, np.pi, rpy) + 0.0


# --- axis-angle --------------------------------------------------------------------------------


def matrix_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues' formula, by scipy).

    Parameters
    ----------
    rotvec : array_like, shape (..., 3)
        ``θ·k``: unit axis k times the angle θ (rad).

    Returns
    -------
    R : ndarray, shape (..., 3, 3)
    """
    from scipy.spatial.transform import Rotation

    rotvec = np.asarray(rotvec, dtype=float)
    R = Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_matrix()
    return R.reshape(rotvec.shape[:-1] + (3, 3))


def rotvec_from_matrix(R: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix: the log map of SO(3), by scipy.

    Accurate for every angle, including rotations within 1e-8 of the identity (finite
    differences) and of a half-turn.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)

    Returns
    -------
    rotvec : ndarray, shape (..., 3)
        ``θ·k`` with θ in [0, π] (rad).
    """
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=float)
    w = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_rotvec()
    return w.reshape(R.shape[:-2] + (3,))


def matrix_from_z_axis(axis) -> np.ndarray:
    """A rotation R whose z column is the unit ``axis``: ``R @ [0, 0, 1] == axis/|axis|``.

    The identity for +z. Built by Gram–Schmidt from the base x axis (y when the axis is
    close to ±x), which is well conditioned for every direction, including ones within 1e-12
    of −z where the shortest-arc (Rodrigues) formula divides by ~0. The x and y columns are
    otherwise arbitrary (a URDF joint frame aligned this way is undone by the next fixed
    transform).

    Parameters
    ----------
    axis : array_like, shape (3,)
        Any non-zero direction.

    Returns
    -------
    R : ndarray, shape (3, 3)
    """
    z = np.asarray(axis, dtype=float)
    z = z / np.linalg.norm(z)
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = ref - (ref @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


# --- angles -----------------------------------------------------------------------------------


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Angle of rotation matrices, robust near 0 and π.

    ``atan2(|vee(R − Rᵀ)|, trace R − 1)``: unlike ``arccos((trace R − 1)/2)`` it keeps full
    precision for small angles.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)

    Returns
    -------
    angle : ndarray, shape (...)
        In [0, π] (rad).
    """
    R = np.asarray(R, dtype=float)
    tr = np.trace(R, axis1=-2, axis2=-1)
    w = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    return np.arctan2(np.linalg.norm(w, axis=-1), tr - 1.0)


def angle_between_rotations(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Angle of the rotation taking orientation ``R_a`` to ``R_b``: ``rotation_angle(R_aᵀ·R_b)``.

    Parameters
    ----------
    R_a, R_b : array_like, shape (..., 3, 3)
        Broadcast against each other.

    Returns
    -------
    angle : ndarray, shape (...)
        In [0, π] (rad); symmetric in its arguments.
    """
    R_a = np.asarray(R_a, dtype=float)
    return rotation_angle(np.swapaxes(R_a, -1, -2) @ np.asarray(R_b, dtype=float))


def angle_between_vectors(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Angle between vectors, ``atan2(|u × v|, u·v)``: accurate near 0 and π, unlike arccos.

    Parameters
    ----------
    u, v : array_like, shape (..., 3)
        Non-zero vectors of any length; broadcast against each other.

    Returns
    -------
    angle : ndarray, shape (...)
        In [0, π] (rad).
    """
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    return np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), np.sum(u * v, axis=-1))


# --- transforms -------------------------------------------------------------------------------


def transform_from(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Homogeneous transform ``[R p; 0 1]``.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
    p : array_like, shape (..., 3)
        Translation (m); broadcast against R's leading axes.

    Returns
    -------
    T : ndarray, shape (..., 4, 4)
    """
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    batch = np.broadcast_shapes(R.shape[:-2], p.shape[:-1])
    T = np.zeros(batch + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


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
    return transform_from(matrix_from_euler_xyz(pose[..., 3:]), pose[..., :3])


def pose_from_transform(T: np.ndarray) -> np.ndarray:
    """Pose ``[x, y, z, α, β, γ]`` (m, rad; mobile XYZ) of 4×4 transforms.

    Parameters
    ----------
    T : array_like, shape (..., 4, 4)

    Returns
    -------
    pose : ndarray, shape (..., 6)
        Angles as :func:`euler_xyz_from_matrix` gives them.
    """
    T = np.asarray(T, dtype=float)
    return np.concatenate([T[..., :3, 3], euler_xyz_from_matrix(T[..., :3, :3])], axis=-1)


def invert_transform(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms, ``T_b_a`` from ``T_a_b``.

    Parameters
    ----------
    T : array_like, shape (..., 4, 4)

    Returns
    -------
    T_inv : ndarray, shape (..., 4, 4)
        ``[Rᵀ −Rᵀp; 0 1]``.
    """
    T = np.asarray(T, dtype=float)
    Ti = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    Ti[..., :3, :3] = Rt
    Ti[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    Ti[..., 3, 3] = 1.0
    return Ti


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix ``[v]×`` with ``[v]× @ w == v × w``.

    Parameters
    ----------
    v : array_like, shape (..., 3)

    Returns
    -------
    S : ndarray, shape (..., 3, 3)
        Antisymmetric.
    """
    v = np.asarray(v, dtype=float)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


# --- Euler rates ------------------------------------------------------------------------------


def euler_rate_matrix(e: np.ndarray) -> np.ndarray:
    """E(α, β) with ``ω = E·[α̇, β̇, γ̇]`` for mobile-XYZ angles (thesis eq 3.13).

    Singular at β = ±90° (cos β = 0).

    Parameters
    ----------
    e : array_like, shape (..., 3)
        ``[α, β, γ]`` in rad (γ is not used).

    Returns
    -------
    E : ndarray, shape (..., 3, 3)
        Maps angle rates (rad/s) to the angular velocity in the base frame (rad/s).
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
    """E⁻¹(α, β): ``[α̇, β̇, γ̇] = E⁻¹·ω``. Infinite at β = ±90°.

    Parameters
    ----------
    e : array_like, shape (..., 3)
        ``[α, β, γ]`` in rad (γ is not used).

    Returns
    -------
    E_inv : ndarray, shape (..., 3, 3)
        Maps the angular velocity in the base frame (rad/s) to angle rates (rad/s).
    """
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


def flat_rotation(R) -> list[float] | tuple[float, ...]:
    """A rotation as 9 floats, row-major, for per-tick code where numpy's call cost dominates.

    Parameters
    ----------
    R : ndarray, shape (3, 3), nested sequences, or 9 floats
        Returned as is when already flat.
    """
    if isinstance(R, np.ndarray):
        return R.ravel().tolist()
    if len(R) == 3:
        return [*R[0], *R[1], *R[2]]
    return R
