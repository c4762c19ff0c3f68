"""Synthetic touch poses: reachable Meca500 configurations whose tool tip touches one point.

The sample data in ``data/sample_poses/`` comes from :func:`sample_sets` through
``dentical synth tcp``. A pose set is built in the task space (the tool tilted about the
pivot in several azimuths and spun about its own axis), then each flange pose is turned into
joints by a damped Newton inverse kinematics on the numpy FK, seeded from a nominal
configuration. Poses whose solution is outside the joint limits (less a margin), near a
singularity or not converged are replaced by fresh draws. Touch noise is isotropic Gaussian
on the tip's position, so the joints and the poses written from them agree exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dentical.kinematics.forward import T_base_flange
from dentical.kinematics.jacobian import fk_and_jacobian, singularity_report
from dentical.kinematics.robot import SerialRobot, meca500_r3
from dentical.kinematics.rotations import (
    direction_from_euler_xy,
    matrix_from_rotvec,
    rotvec_from_matrix,
    transform_from,
)

DEG = math.pi / 180.0

#: true insertion axis of the sample handpiece: SetTrf α, β (deg), tilted a few degrees
TRUE_ALPHA_DEG = 3.0
TRUE_BETA_DEG = -4.0
#: tip of the working (long, 25 mm) file in the flange frame (m)
TRUE_TIP_LONG = np.array([79.9, 0.1, 77.9]) * 1e-3
#: file lengths of the sample sets (mm); the tips lie on the axis at these lengths
FILE_LENGTHS_MM = {"short": 21.0, "long": 25.0, "xlong": 31.0}
#: nominal configuration the pose sets are built around and IK is seeded from (deg)
NOMINAL_Q_DEG = (0.0, 30.0, 0.0, 0.0, 60.0, 0.0)
#: joint-limit margin (rad) and singularity distances a sample pose must keep
LIMIT_MARGIN = 10.0 * DEG
MIN_WRIST_DEG = 10.0
MIN_ELBOW_DEG = 10.0
MIN_SHOULDER_MM = 30.0


def axis_direction(alpha: float, beta: float) -> np.ndarray:
    """Unit z axis of ``Rx(α)·Ry(β)`` (rad): the insertion direction in the flange frame.

    :func:`dentical.kinematics.rotations.direction_from_euler_xy` of ``[α, β]``.
    """
    return direction_from_euler_xy(np.array([alpha, beta]))


def inverse_kinematics(
    robot: SerialRobot,
    T_target: np.ndarray,
    q_seed: np.ndarray,
    *,
    iterations: int = 100,
    tol: float = 1e-12,
    damping: float = 1e-6,
    max_step: float = 0.2,
) -> tuple[np.ndarray, np.ndarray]:
    """Damped Newton IK of the flange pose, vectorised over poses.

    Parameters
    ----------
    robot : SerialRobot
    T_target : ndarray, shape (N, 4, 4)
        Flange poses in the base frame (m).
    q_seed : ndarray, shape (N, n) or (n,)
        Starting joints (rad); the solution is the one this seed converges to.
    iterations, tol, damping, max_step
        Newton iterations, pose-error tolerance (m and rad), Levenberg damping, largest joint
        step per iteration (rad).

    Returns
    -------
    q : ndarray, shape (N, n)
        Joints (rad).
    converged : ndarray of bool, shape (N,)
    """
    T_target = np.asarray(T_target, dtype=float)
    N = len(T_target)
    q = np.broadcast_to(np.asarray(q_seed, dtype=float), (N, robot.n)).copy()
    err = np.full(N, np.inf)
    for _ in range(iterations):
        T, J = fk_and_jacobian(robot, q)
        e = np.concatenate(
            [
                T_target[:, :3, 3] - T[:, :3, 3],
                rotvec_from_matrix(T_target[:, :3, :3] @ np.swapaxes(T[:, :3, :3], 1, 2)),
            ],
            axis=1,
        )
        err = np.max(np.abs(e), axis=1)
        if np.all(err < tol):
            break
        JT = np.swapaxes(J, 1, 2)
        H = JT @ J + damping**2 * np.eye(robot.n)
        dq = np.linalg.solve(H, (JT @ e[..., None]))[..., 0]
        scale = np.minimum(1.0, max_step / np.maximum(np.linalg.norm(dq, axis=1), 1e-300))
        q += dq * scale[:, None]
    return q, err < max(tol, 1e-10)


def _acceptable(robot: SerialRobot, q: np.ndarray) -> bool:
    if not robot.within_limits(q, LIMIT_MARGIN):
        return False
    rep = singularity_report(robot, q)
    return (
        rep.wrist_deg > MIN_WRIST_DEG
        and rep.elbow_deg > MIN_ELBOW_DEG
        and rep.shoulder_mm > MIN_SHOULDER_MM
    )


@dataclass(frozen=True)
class TouchSet:
    """One synthetic recording.

    Attributes
    ----------
    q : ndarray, shape (N, 6)
        Joints (rad).
    T_base_flange : ndarray, shape (N, 4, 4)
        FK of ``q`` (m).
    tip : ndarray, shape (3,)
        True tip in the flange frame (m).
    pivot : ndarray, shape (3,)
        True touched point in the base frame (m).
    touch_error : ndarray, shape (N, 3)
        Where each touch really was, minus the pivot (m): noise, and slips for outliers.
    bad : ndarray of int
        Rows made outliers.
    """

    q: np.ndarray
    T_base_flange: np.ndarray
    tip: np.ndarray
    pivot: np.ndarray
    touch_error: np.ndarray
    bad: np.ndarray


def touch_poses(
    tip: np.ndarray,
    n: int,
    rng: np.random.Generator,
    *,
    sigma: float = 0.03e-3,
    tilt_deg: tuple[float, float] = (20.0, 35.0),
    spin_deg: float = 45.0,
    tilts_deg: np.ndarray | None = None,
    azimuths_deg: np.ndarray | None = None,
    spins_deg: np.ndarray | None = None,
    n_bad: int = 0,
    slip_mm: tuple[float, float] = (1.0, 3.0),
    robot: SerialRobot | None = None,
    nominal_q: np.ndarray | None = None,
) -> TouchSet:
    """Reachable joint sets whose tool tip touches one point (the nominal tip position).

    The tool is tilted about the pivot by ``tilt`` toward azimuth ``az`` (about a horizontal
    base axis) and spun by ``spin`` about its own insertion axis. Without explicit lists, the
    azimuths are spread evenly with jitter, tilts drawn in ``tilt_deg`` and spins in
    ±``spin_deg``. Touch ``i`` lands at ``pivot + e_i`` with ``e_i ~ N(0, σ²I)``; ``n_bad``
    random rows also slip by ``slip_mm`` in a random direction.

    Parameters
    ----------
    tip : ndarray, shape (3,)
        Tip in the flange frame (m).
    n : int
        Number of poses.
    rng : numpy.random.Generator
        Source of every random draw (seed it for reproducible data).
    sigma : float
        Touch noise per coordinate (m).
    robot : SerialRobot, optional
        Default Meca500 R3.
    nominal_q : ndarray, shape (6,), optional
        Nominal configuration (rad); default :data:`NOMINAL_Q_DEG`.

    Returns
    -------
    TouchSet
    """
    robot = robot or meca500_r3()
    q0 = np.radians(NOMINAL_Q_DEG) if nominal_q is None else np.asarray(nominal_q, float)
    T0 = T_base_flange(robot, q0)
    R0, p0 = T0[:3, :3], T0[:3, 3]
    pivot = R0 @ tip + p0
    d_flange = axis_direction(TRUE_ALPHA_DEG * DEG, TRUE_BETA_DEG * DEG)
    qs, errs = [], []
    attempts = 0
    i = 0
    while len(qs) < n:
        attempts += 1
        if attempts > 50 * n:
            raise RuntimeError("could not find reachable touch poses; widen the limits")
        if tilts_deg is not None and i < len(tilts_deg):
            tilt, az, spin = tilts_deg[i], azimuths_deg[i], spins_deg[i]
        else:
            tilt = rng.uniform(*tilt_deg)
            az = 360.0 * i / n + rng.uniform(-10.0, 10.0)
            spin = rng.uniform(-spin_deg, spin_deg)
        h = np.array([math.cos(az * DEG), math.sin(az * DEG), 0.0])
        # tilt about a horizontal base axis through the pivot, spin about the tool axis
        tilt_axis = np.cross([0, 0, 1.0], h) if tilt else h  # horizontal, unit
        R = matrix_from_rotvec(tilt * DEG * tilt_axis) @ R0
        R = R @ matrix_from_rotvec(spin * DEG * d_flange / np.linalg.norm(d_flange))
        e = rng.normal(0.0, sigma, 3)
        T = transform_from(R, pivot + e - R @ tip)
        q, ok = inverse_kinematics(robot, T[None], q0)
        if ok[0] and _acceptable(robot, q[0]):
            qs.append(q[0])
            errs.append(e)
            i += 1
        elif tilts_deg is not None and i < len(tilts_deg):
            raise RuntimeError(f"pose {i} (tilt {tilt}°, azimuth {az}°) is not reachable")
    q = np.array(qs)
    err = np.array(errs)
    bad = np.sort(rng.choice(n, size=n_bad, replace=False)) if n_bad else np.array([], int)
    if n_bad:
        # a slipped touch: the tip was elsewhere; re-solve those rows for the slipped point
        u = rng.normal(size=(n_bad, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        slip = u * rng.uniform(*slip_mm, size=(n_bad, 1)) * 1e-3
        Tb = T_base_flange(robot, q[bad])
        Tb[:, :3, 3] += slip
        qb, ok = inverse_kinematics(robot, Tb, q[bad])
        if not np.all(ok):
            raise RuntimeError("could not solve the slipped poses")
        q[bad] = qb
        err[bad] += slip
    return TouchSet(
        q=q, T_base_flange=T_base_flange(robot, q), tip=np.asarray(tip, float), pivot=pivot,
        touch_error=err, bad=bad,
    )


def tip_for_length(length_mm: float) -> np.ndarray:
    """Sample tip (m, flange frame) of a file ``length_mm`` long, on the true axis."""
    d = axis_direction(TRUE_ALPHA_DEG * DEG, TRUE_BETA_DEG * DEG)
    return TRUE_TIP_LONG + (length_mm - FILE_LENGTHS_MM["long"]) * 1e-3 * d


def sample_sets(seed: int = 2026, sigma: float = 0.03e-3) -> dict[str, TouchSet]:
    """The sample recordings of ``data/sample_poses``, reproducible from ``seed``.

    Keys: ``4pose`` (design-document style: nominal + three 30° tilts), ``long_12``,
    ``short_12``, ``xlong_12`` (12 varied poses with the 25, 21 and 31 mm files) and
    ``outliers_12`` (12 poses with the long file, 4 of them slipped by 1–3 mm).
    """
    rng = np.random.default_rng(seed)
    long_tip = tip_for_length(FILE_LENGTHS_MM["long"])
    return {
        "4pose": touch_poses(
            long_tip, 4, rng, sigma=sigma,
            tilts_deg=np.array([0.0, 30.0, 30.0, 30.0]),
            azimuths_deg=np.array([0.0, 0.0, 120.0, 240.0]),
            spins_deg=np.array([0.0, 30.0, -30.0, 0.0]),
        ),
        "long_12": touch_poses(long_tip, 12, rng, sigma=sigma),
        "short_12": touch_poses(tip_for_length(FILE_LENGTHS_MM["short"]), 12, rng, sigma=sigma),
        "xlong_12": touch_poses(tip_for_length(FILE_LENGTHS_MM["xlong"]), 12, rng, sigma=sigma),
        "outliers_12": touch_poses(long_tip, 12, rng, sigma=sigma, n_bad=4),
    }
