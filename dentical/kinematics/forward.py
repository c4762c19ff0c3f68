"""Forward kinematics in numpy, vectorised over any number of configurations.

Frame names follow docs/conventions.md#frames: base (BRF), flange (FRF), tool (TRF). ``T_a_b`` maps
coordinates in frame b to frame a. Lengths in m, angles in rad.
"""

from __future__ import annotations

import numpy as np

from dentical.kinematics.robot import SerialRobot
from dentical.kinematics.rotations import transform_from_pose


def _as_q(robot: SerialRobot, q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape[-1] != robot.n:
        raise ValueError(f"expected {robot.n} joint values, got shape {q.shape}")
    return q


def _mul_const(x: np.ndarray, k: float):
    """x·k, skipping the multiplication for k = ±1 (DH tables are full of them)."""
    if k == 1.0:
        return x
    if k == -1.0:
        return -x
    return x * k


def _combine(cols: tuple[np.ndarray, np.ndarray, np.ndarray], w: np.ndarray):
    """Σ_j cols[j]·w[j], skipping zero weights; None if every weight is zero."""
    out = None
    for col, k in zip(cols, w):
        if k == 0.0:
            continue
        term = _mul_const(col, float(k))
        out = term if out is None else out + term
    return out


def joint_frames_soa(robot: SerialRobot, theta: np.ndarray):
    """Joint frames with the batch axis last, for speed: ``theta`` (n, N) → lists of arrays.

    Returns ``Rs`` and ``ps``: per joint i a tuple of the three columns of ``R_base_i``
    (each (3, N)) and the origin (3, N). Multiplications by the constant 0 and ±1 entries of
    the fixed transforms are skipped, which is what makes this fast for DH tables.
    """
    N = theta.shape[1]
    c, s = np.cos(theta), np.sin(theta)
    eye = np.eye(3)
    cols = tuple(np.repeat(eye[:, j : j + 1], N, axis=1) for j in range(3))
    p = np.zeros((3, N))
    Rs, ps = [], []
    for i in range(robot.n):
        F = robot.fixed[i]
        dp = _combine(cols, F[:3, 3])
        p = p + dp if dp is not None else p
        A = [_combine(cols, F[:3, k]) for k in range(3)]
        A = [a if a is not None else np.zeros((3, N)) for a in A]
        ci, si = c[i], s[i]
        # right-multiplying by RotZ(θ) mixes only the first two columns
        cols = (ci * A[0] + si * A[1], ci * A[1] - si * A[0], A[2])
        Rs.append(cols)
        ps.append(p)
    return Rs, ps


def joint_frames(robot: SerialRobot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orientation and origin of every joint frame i = 1..n in the base frame.

    Parameters
    ----------
    robot : SerialRobot
    q : array_like, shape (..., n)
        Joint angles (rad), as the robot reports them.

    Returns
    -------
    R : ndarray, shape (..., n, 3, 3)
        ``R_base_i``; column 2 is joint i's axis.
    p : ndarray, shape (..., n, 3)
        Origin of frame i (m); a point on joint i's axis.
    """
    q = _as_q(robot, q)
    batch = q.shape[:-1]
    theta = (q + robot.offsets).reshape(-1, robot.n).T
    Rs, ps = joint_frames_soa(robot, theta)
    R = np.stack([np.stack(cols, axis=1) for cols in Rs])  # (n, 3, 3, N)
    P = np.stack(ps)  # (n, 3, N)
    R = np.moveaxis(R, -1, 0).reshape(batch + (robot.n, 3, 3))
    P = np.moveaxis(P, -1, 0).reshape(batch + (robot.n, 3))
    return R, P


def _compose(R: np.ndarray, p: np.ndarray, T: np.ndarray) -> np.ndarray:
    """[R p; 0 1] @ T for a fixed or batched 4×4 ``T``, shape (..., 4, 4)."""
    out = np.zeros(R.shape[:-2] + (4, 4))
    out[..., :3, :3] = R @ T[..., :3, :3]
    out[..., :3, 3] = np.einsum("...ij,...j->...i", R, T[..., :3, 3]) + p
    out[..., 3, 3] = 1.0
    return out


#: configurations per block in batch FK: big enough to amortise numpy's per-call cost, small
#: enough that the per-joint (3, N) temporaries stay in cache and memory stays flat
FK_BLOCK = 16_384


def T_base_flange(robot: SerialRobot, q: np.ndarray) -> np.ndarray:
    """Flange frame (FRF) in the base frame, shape (..., 4, 4), metres.

    Only the last joint frame is kept (no stack of every frame), in blocks of
    :data:`FK_BLOCK` configurations, so a million configurations take about 50 bytes of
    temporaries each beyond the result.
    """
    q = _as_q(robot, q)
    batch = q.shape[:-1]
    qf = q.reshape(-1, robot.n)
    out = np.zeros((len(qf), 4, 4))
    out[:, 3, 3] = 1.0
    T_lf = robot.T_last_flange
    identity_tail = np.array_equal(T_lf, np.eye(4))
    for s in range(0, len(qf), FK_BLOCK):
        theta = (qf[s : s + FK_BLOCK] + robot.offsets).T
        Rs, ps = joint_frames_soa(robot, theta)
        cols, p = Rs[-1], ps[-1]  # columns of R_base_last, each (3, N), and its origin (3, N)
        block = out[s : s + FK_BLOCK]
        if identity_tail:
            for j in range(3):
                block[:, :3, j] = cols[j].T
            block[:, :3, 3] = p.T
        else:
            R = np.stack(cols, axis=-1).transpose(1, 0, 2)  # (N, 3, 3)
            block[:] = _compose(R, p.T, T_lf)
    return out.reshape(batch + (4, 4))


def T_flange_tool_from_trf(trf: np.ndarray | None) -> np.ndarray:
    """Tool frame in the flange frame from ``SetTrf`` values in SI (m, rad); None → identity."""
    if trf is None:
        return np.eye(4)
    return transform_from_pose(np.asarray(trf, dtype=float))


def T_base_tool(robot: SerialRobot, q: np.ndarray, T_flange_tool: np.ndarray | None = None):
    """Tool frame (TRF) in the base frame, ``T_base_flange·T_flange_tool``, shape (..., 4, 4).

    ``T_flange_tool`` (4, 4, m) may place any frame fixed to the flange (the F/T sensor, say);
    None gives the flange itself.
    """
    T = T_base_flange(robot, q)
    if T_flange_tool is None:
        return T
    return _compose(T[..., :3, :3], T[..., :3, 3], np.asarray(T_flange_tool, dtype=float))
