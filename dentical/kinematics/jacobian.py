"""Geometric and analytic Jacobians in numpy, vectorised, with singularity measures.

All Jacobians are (..., 6, n) with rows ``[v; ω]``: linear velocity (m/s per rad/s) of the
frame's origin, then angular velocity. docs/kinematics.md#jacobians:

* ``base``  (thesis Jg0): v and ω both in the base frame. Pinocchio LOCAL_WORLD_ALIGNED.
* ``flange`` (thesis Jg6): ``diag(Rᵀ, Rᵀ)·Jg0`` at the flange origin, both in the FRF.
  Pinocchio LOCAL. (The thesis's eq 3.11 lacks the transposes.)
* ``tool``: like ``flange`` but at the TRF origin, in TRF axes; used by the admittance loop.
* ``analytic``: ``diag(I, E⁻¹)·J_base`` for mobile-XYZ Euler rates; singular at β = ±90°.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dentical.kinematics.forward import _as_q, _combine, joint_frames, joint_frames_soa
from dentical.kinematics.robot import SerialRobot
from dentical.kinematics.rotations import (
    angle_between_vectors,
    euler_rate_matrix_inverse,
    euler_xyz_from_matrix,
)

FRAMES = ("base", "flange", "tool", "analytic")


def fk_and_jacobian(
    robot: SerialRobot,
    q: np.ndarray,
    T_flange_tool: np.ndarray | None = None,
    frame: str = "base",
) -> tuple[np.ndarray, np.ndarray]:
    """Pose of the flange (or tool) and its Jacobian in one pass.

    Parameters
    ----------
    robot : SerialRobot
    q : array_like, shape (..., n)
        Joint angles (rad).
    T_flange_tool : array_like, shape (4, 4), optional
        Tool frame in the flange frame (m). Without it the end frame is the flange.
    frame : {"base", "flange", "tool", "analytic"}
        ``"flange"`` and ``"tool"`` both express the Jacobian in the end frame's own axes
        at its origin; they differ only in which end frame ``T_flange_tool`` selects.

    Returns
    -------
    T : ndarray, shape (..., 4, 4)
        End frame in the base frame (m).
    J : ndarray, shape (..., 6, n)
        Linear rows in m/rad, angular rows in rad/rad.
    """
    if frame not in FRAMES:
        raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")
    q = _as_q(robot, q)
    batch = q.shape[:-1]
    n = robot.n
    T_end = robot.T_last_flange
    if T_flange_tool is not None:
        T_end = T_end @ np.asarray(T_flange_tool, dtype=float)
    theta = (q + robot.offsets).reshape(-1, n).T  # (n, N): batch axis last for speed
    N = theta.shape[1]
    T = np.empty((N, 4, 4))
    J = np.empty((N, 6, n))
    # blocks small enough for the temporaries to stay in cache: about 2x faster at large N
    for start in range(0, N, CHUNK):
        stop = min(start + CHUNK, N)
        _fk_and_jacobian_soa(robot, theta[:, start:stop], T_end, frame, T[start:stop], J[start:stop])
    return T.reshape(batch + (4, 4)), J.reshape(batch + (6, n))


#: configurations per block in :func:`fk_and_jacobian`
CHUNK = 4096


def _fk_and_jacobian_soa(robot, theta, T_end, frame, T_out, J_out) -> None:
    """One block of :func:`fk_and_jacobian`: ``theta`` (n, N) → fills T_out (N,4,4), J_out (N,6,n)."""
    n = robot.n
    Rs, ps = joint_frames_soa(robot, theta)
    cols = Rs[-1]
    Re = np.stack([_combine(cols, T_end[:3, k]) for k in range(3)], axis=1)  # (3, 3, N)
    dp = _combine(cols, T_end[:3, 3])
    pe = ps[-1] + dp if dp is not None else ps[-1]
    J = np.empty((6, n, theta.shape[1]))
    for i in range(n):
        z = Rs[i][2]
        r = pe - ps[i]
        J[0, i] = z[1] * r[2] - z[2] * r[1]
        J[1, i] = z[2] * r[0] - z[0] * r[2]
        J[2, i] = z[0] * r[1] - z[1] * r[0]
        J[3:, i] = z
    if frame in ("flange", "tool"):
        # rows k of Rᵀ·v are the dot products of column k of R with v
        J = np.concatenate(
            [np.einsum("jkN,jiN->kiN", Re, J[:3]), np.einsum("jkN,jiN->kiN", Re, J[3:])]
        )
    elif frame == "analytic":
        Ei = euler_rate_matrix_inverse(euler_xyz_from_matrix(np.moveaxis(Re, -1, 0)))
        J[3:] = np.einsum("Nkj,jiN->kiN", Ei, J[3:])
    T_out[:, :3, :3] = np.moveaxis(Re, -1, 0)
    T_out[:, :3, 3] = pe.T
    T_out[:, 3, :3] = 0.0
    T_out[:, 3, 3] = 1.0
    J_out[...] = np.moveaxis(J, -1, 0)


def jacobian(
    robot: SerialRobot,
    q: np.ndarray,
    frame: str = "base",
    T_flange_tool: np.ndarray | None = None,
) -> np.ndarray:
    """Jacobian only; see :func:`fk_and_jacobian`. Shape (..., 6, n)."""
    return fk_and_jacobian(robot, q, T_flange_tool, frame)[1]


# --- singularities ---------------------------------------------------------------------------

#: characteristic length (m) that makes linear and angular rows comparable for σ_min
CHARACTERISTIC_LENGTH = 0.1


def singular_values(J: np.ndarray, length: float = CHARACTERISTIC_LENGTH) -> np.ndarray:
    """Singular values of ``diag(I/length, I)·J`` (dimensionless), descending, (..., 6).

    Dividing the linear rows by a characteristic length makes σ independent of the choice
    of mm or m. For a geometric Jacobian, σ_min does not depend on the frame it is written in.
    """
    Js = np.array(J, dtype=float, copy=True)
    Js[..., :3, :] /= length
    return np.linalg.svd(Js, compute_uv=False)


def manipulability(J: np.ndarray, length: float = CHARACTERISTIC_LENGTH) -> np.ndarray:
    """Yoshikawa manipulability √det(J·Jᵀ) of the length-scaled Jacobian, shape (...)."""
    return np.prod(singular_values(J, length), axis=-1)


@dataclass(frozen=True)
class SingularityReport:
    """Distances of one configuration to the Meca500's three singularity families.

    Attributes
    ----------
    wrist_deg : float
        Angle between joint axes 4 and 6 (|θ5|, 0 at the wrist singularity).
    elbow_deg : float
        Angle of the arm from fully stretched (0 at the elbow singularity).
    shoulder_mm : float
        Distance of the wrist centre from the joint-1 axis (0 at the shoulder singularity).
    sigma_min : float
        Smallest singular value of the length-scaled Jacobian.
    manipulability : float
    """

    wrist_deg: float
    elbow_deg: float
    shoulder_mm: float
    sigma_min: float
    manipulability: float

    def near(self, wrist_deg: float = 5.0, elbow_deg: float = 5.0, shoulder_mm: float = 10.0):
        """Names of the singularities within the given distances."""
        names = []
        if self.wrist_deg < wrist_deg:
            names.append("wrist")
        if self.elbow_deg < elbow_deg:
            names.append("elbow")
        if self.shoulder_mm < shoulder_mm:
            names.append("shoulder")
        return names


def singularity_distances(Rs: np.ndarray, ps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distances to the wrist, elbow and shoulder singularities of a 6R spherical-wrist arm.

    Parameters
    ----------
    Rs, ps : ndarray, shapes (..., 6, 3, 3) and (..., 6, 3)
        Joint frames from :func:`~dentical.kinematics.forward.joint_frames`.

    Returns
    -------
    wrist : ndarray, shape (...)
        Angle between joint axes 4 and 6 (rad; |θ5|, 0 at the wrist singularity).
    elbow : ndarray, shape (...)
        Angle of the arm from fully stretched or folded (rad): J2, J3 and the wrist centre
        collinear.
    shoulder : ndarray, shape (...)
        Distance of the wrist centre (origin of joint frame 4) from the joint-1 axis (m).
    """
    z = Rs[..., :, :, 2]
    wc = ps[..., 3, :]
    # a line folding back on itself is the same singularity, hence min(θ, π − θ)
    wrist = angle_between_vectors(z[..., 3, :], z[..., 5, :])
    wrist = np.minimum(wrist, np.pi - wrist)
    elbow = angle_between_vectors(ps[..., 2, :] - ps[..., 1, :], wc - ps[..., 2, :])
    elbow = np.minimum(elbow, np.pi - elbow)
    shoulder = np.linalg.norm(np.cross(z[..., 0, :], wc - ps[..., 0, :]), axis=-1)
    return wrist, elbow, shoulder


def has_meca500_structure(robot: SerialRobot, tol: float = 1e-9) -> bool:
    """True if the wrist, elbow and shoulder measures of :func:`singularity_distances` apply.

    That needs a 6R arm like the Meca500: joint axes 4, 5 and 6 pass through the origin of
    joint frame 4 (a spherical wrist), and axes 2 and 3 are parallel with the origins of
    frames 2 and 3 and the wrist centre in one plane normal to them (so that the elbow angle
    reaches 0 when the arm is stretched). Tested on a few fixed
    configurations, since these are properties of the geometry, not of q (``tol`` in m).
    """
    if robot.n != 6:
        return False
    q = robot.random_configurations(3, np.random.default_rng(0))
    R, p = joint_frames(robot, q)
    z = R[..., 2]  # (3, 6, 3) joint axes
    wc = p[:, 3]

    def off_axis(i):  # distance of the wrist centre from joint axis i + 1 (m)
        return np.linalg.norm(np.cross(z[:, i], wc - p[:, i]), axis=-1)

    parallel_23 = np.linalg.norm(np.cross(z[:, 1], z[:, 2]), axis=-1)
    along_2 = np.abs(np.sum((p[:, 2] - p[:, 1]) * z[:, 1], axis=-1))
    along_3 = np.abs(np.sum((wc - p[:, 2]) * z[:, 1], axis=-1))
    return bool(np.all(off_axis(4) < tol) and np.all(off_axis(5) < tol)
                and np.all(parallel_23 < 1e-12) and np.all(along_2 < tol)
                and np.all(along_3 < tol))


def singularity_report(
    robot: SerialRobot, q: np.ndarray, sigma: np.ndarray | None = None
) -> SingularityReport:
    """Singularity distances for one configuration of a 6R arm with a spherical wrist.

    ``sigma`` are the caller's singular values (:func:`singular_values`) of a geometric
    Jacobian at this configuration, when it has them already; otherwise they are computed for
    the flange.

    The wrist centre is taken as the origin of joint frame 4 (on axes 4, 5 and 6 of the
    Meca500). For arms without that structure (:func:`has_meca500_structure`) the three
    distances are NaN and only ``sigma_min`` and ``manipulability`` are given.
    """
    q = np.asarray(q, dtype=float).reshape(robot.n)
    Rs, ps = joint_frames(robot, q)
    sv = singular_values(fk_and_jacobian(robot, q)[1]) if sigma is None else np.asarray(sigma)
    if not has_meca500_structure(robot):
        nan = float("nan")
        return SingularityReport(nan, nan, nan, float(sv[-1]), float(np.prod(sv)))
    wrist, elbow, shoulder = singularity_distances(Rs, ps)
    return SingularityReport(
        wrist_deg=float(np.degrees(wrist)),
        elbow_deg=float(np.degrees(elbow)),
        shoulder_mm=float(shoulder * 1e3),
        sigma_min=float(sv[-1]),
        manipulability=float(np.prod(sv)),
    )
