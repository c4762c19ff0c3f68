"""Plan static poses for the gravity fit: reachable, safe, well-conditioned, quick to visit.

Peer tools leave pose choice to the user. Here:

1. sample joint configurations uniformly inside the joint limits less a margin;
2. keep those whose tool tip is inside a box (base frame), whose tool points no higher than a
   chosen limit, and that are away from the wrist, elbow and shoulder singularities;
3. choose K of them greedily for D-optimality of the 10-parameter gravity model (the
   information only depends on each pose's gravity direction in the sensor frame), keeping
   the directions at least ``min_separation`` apart, then improve by single exchanges;
4. order them from the start configuration to minimise the time of point-to-point joint
   moves at the joints' speed limits (nearest neighbour + 2-opt), penalising moves whose
   joint-interpolated path takes the tip out of the box.

All inputs and outputs SI (rad, m, N, N·m); the CLI converts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dentical.calibration.gravity import (
    NOISE_FORCE,
    NOISE_TORQUE,
    design_force,
    design_torque,
    predicted_uncertainty,
)
from dentical.errors import GeometryError, InputError
from dentical.kinematics.forward import T_base_tool, joint_frames
from dentical.kinematics.jacobian import singularity_distances
from dentical.kinematics.payload import G_BASE
from dentical.kinematics.robot import SerialRobot, meca500_r3
from dentical.kinematics.rotations import angle_between_vectors

#: default tip box (m) in the base frame: in front of the Meca500, above its base plate
DEFAULT_BOX = ((0.10, -0.20, 0.10), (0.32, 0.20, 0.42))
#: default distance kept from the singularities
WRIST_MIN_DEG = 15.0
ELBOW_MIN_DEG = 15.0
SHOULDER_MIN_M = 0.05
#: expected tool (the handpiece with adapter) for predicted 1σ of the centre of mass
EXPECTED_MASS = 0.17
EXPECTED_COM = (0.0, 0.0, 0.045)


@dataclass(frozen=True)
class GravityPlan:
    """K joint configurations in visiting order, with their predicted fit quality.

    Attributes
    ----------
    q : ndarray, shape (K, 6)
        Joint angles (rad), in the order to visit them.
    g_sensor : ndarray, shape (K, 3)
        Unit gravity direction in the sensor frame at each pose.
    tip : ndarray, shape (K, 3)
        Tool-tip position in the base (m).
    tool_tilt : ndarray, shape (K,)
        Angle of the tool z axis from straight down (rad): 0 hanging, π/2 horizontal.
    wrist, elbow : ndarray, shape (K,)
        Distances from the wrist and elbow singularities (rad).
    shoulder : ndarray, shape (K,)
        Wrist-centre distance from the joint-1 axis (m).
    predicted : dict
        :func:`dentical.calibration.gravity.predicted_uncertainty` for this plan.
    move_time : float
        Sum of point-to-point move times at the joint speed limits, from ``start`` (s).
    path_outside : int
        Moves whose joint-interpolated path takes the tip out of the box.
    n_candidates : int
        Feasible candidates the choice was made from.
    """

    q: np.ndarray
    g_sensor: np.ndarray
    tip: np.ndarray
    tool_tilt: np.ndarray
    wrist: np.ndarray
    elbow: np.ndarray
    shoulder: np.ndarray
    predicted: dict
    move_time: float
    path_outside: int
    n_candidates: int


def pose_features(
    robot: SerialRobot,
    q: np.ndarray,
    T_flange_sensor: np.ndarray | None = None,
    T_flange_tool: np.ndarray | None = None,
) -> dict:
    """Sensor gravity direction, tool tip, tool tilt and singularity distances, vectorised.

    Parameters
    ----------
    robot : SerialRobot
    q : ndarray, shape (N, 6)
        Joint angles (rad).
    T_flange_sensor, T_flange_tool : ndarray, shape (4, 4), optional
        Sensor and tool frames in the flange frame (m); identity by default.

    Returns
    -------
    dict of ndarray
        ``g_sensor`` (N, 3) unit, ``tip`` (N, 3) m, ``tool_tilt`` (N,) rad, ``wrist`` and
        ``elbow`` (N,) rad, ``shoulder`` (N,) m.
    """
    R, p = joint_frames(robot, q)
    # the sensor, like the tool, is a frame fixed to the flange
    R_base_sensor = T_base_tool(robot, q, T_flange_sensor)[..., :3, :3]
    T_base_tool_q = T_base_tool(robot, q, T_flange_tool)
    g = np.einsum("nji,j->ni", R_base_sensor, np.asarray(G_BASE) / np.linalg.norm(G_BASE))
    wrist, elbow, shoulder = singularity_distances(R, p)
    return {
        "g_sensor": g,
        "tip": T_base_tool_q[..., :3, 3],
        "tool_tilt": angle_between_vectors(T_base_tool_q[..., :3, 2], np.array([0.0, 0.0, -1.0])),
        "wrist": wrist,
        "elbow": elbow,
        "shoulder": shoulder,
    }


def _blocks(g: np.ndarray, noise_force: float, noise_torque: float):
    """Per-row information matrices of the force (N, 4, 4) and torque (N, 6, 6) blocks.

    ``g`` (N, 3) is gravity in S (m/s²); the information is ``Hᵀ·H/σ²`` of each row's design.
    """
    Hf, Ht = design_force(g), design_torque(g)
    If = np.einsum("nij,nik->njk", Hf, Hf) / noise_force**2
    It = np.einsum("nij,nik->njk", Ht, Ht) / noise_torque**2
    return If, It


def _logdet(A: np.ndarray) -> np.ndarray:
    sign, ld = np.linalg.slogdet(A)
    return np.where(sign > 0, ld, -np.inf)


def _select(g: np.ndarray, k: int, min_sep: float, noise_force: float, noise_torque: float):
    """Greedy D-optimal choice of k rows of g with angular separation, then exchanges."""
    gm = g * np.linalg.norm(G_BASE)
    If, It = _blocks(gm, noise_force, noise_torque)
    # a tiny ridge lets the first picks have a finite log-determinant
    rf = 1e-9 * np.trace(If.mean(axis=0)) * np.eye(4)
    rt = 1e-9 * np.trace(It.mean(axis=0)) * np.eye(6)
    cos_sep = np.cos(min_sep)

    def score(Af, At, idx):
        return _logdet(Af + If[idx]) + _logdet(At + It[idx])

    chosen: list[int] = []
    Af, At = rf.copy(), rt.copy()
    all_idx = np.arange(len(g))
    for _ in range(k):
        ok = np.ones(len(g), dtype=bool)
        if chosen:
            ok = np.max(g @ g[chosen].T, axis=1) < cos_sep
        cand = all_idx[ok]
        if len(cand) == 0:  # the separation cannot be kept: relax it for this pick
            cand = np.setdiff1d(all_idx, chosen)
        s = score(Af, At, cand)
        best = int(cand[int(np.argmax(s))])
        chosen.append(best)
        Af, At = Af + If[best], At + It[best]
    # exchange passes: replace one pose by a better one while the criterion improves
    for _ in range(3):
        improved = False
        for pos in range(k):
            i = chosen[pos]
            Bf, Bt = Af - If[i], At - It[i]
            others = [c for j, c in enumerate(chosen) if j != pos]
            ok = np.max(g @ g[others].T, axis=1) < cos_sep if others else np.ones(len(g), bool)
            ok[chosen] = False
            cand = all_idx[ok]
            if len(cand) == 0:
                continue
            s = score(Bf, Bt, cand)
            j = int(np.argmax(s))
            current = _logdet(Af[None])[0] + _logdet(At[None])[0]
            if s[j] > current + 1e-9:
                new = int(cand[j])
                chosen[pos] = new
                Af, At = Bf + If[new], Bt + It[new]
                improved = True
        if not improved:
            break
    return chosen


def _move_time(qa: np.ndarray, qb: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    """Point-to-point joint move time (s): the slowest joint at its speed limit.

    A joint without a speed limit (a model file without one) counts at 1 rad/s, so that the
    ordering still shortens its moves.
    """
    v = np.where(np.isfinite(vmax) & (vmax > 0), vmax, 1.0)
    return np.max(np.abs(qb - qa) / v, axis=-1)


def _order(q: np.ndarray, start: np.ndarray, cost: np.ndarray) -> list[int]:
    """Open path through all poses from ``start`` (index 0 of ``cost``): NN then 2-opt.

    ``cost`` (k+1, k+1) must be symmetric. Returns the visiting order as indices into ``q``.
    """
    k = len(q)
    todo = set(range(1, k + 1))
    path = [0]
    while todo:
        nxt = min(todo, key=lambda j: cost[path[-1], j])
        path.append(nxt)
        todo.remove(nxt)
    # 2-opt: reversing path[i..j] only changes the edges into path[i] and out of path[j]
    # (none out of the last pose), so each candidate costs O(1)
    improved = True
    while improved:
        improved = False
        for i in range(1, k):
            for j in range(i + 1, k + 1):
                a, b, c = path[i - 1], path[i], path[j]
                delta = cost[a, c] - cost[a, b]
                if j < k:
                    d = path[j + 1]
                    delta += cost[b, d] - cost[c, d]
                if delta < -1e-12:
                    path[i : j + 1] = path[i : j + 1][::-1]
                    improved = True
    return [p - 1 for p in path[1:]]


def plan_gravity_poses(
    k: int = 12,
    *,
    robot: SerialRobot | None = None,
    T_flange_sensor: np.ndarray | None = None,
    T_flange_tool: np.ndarray | None = None,
    box: tuple = DEFAULT_BOX,
    margin: float = np.radians(10.0),
    max_tool_up: float = np.radians(180.0),
    noise_force: float = NOISE_FORCE,
    noise_torque: float = NOISE_TORQUE,
    mass: float = EXPECTED_MASS,
    com: tuple = EXPECTED_COM,
    seed: int = 0,
    n_samples: int = 20000,
    min_separation: float = np.radians(20.0),
    start: np.ndarray | None = None,
) -> GravityPlan:
    """Propose ``k`` joint configurations for recording static gravity samples.

    Parameters
    ----------
    k : int
        Number of poses (≥ 4; 12–24 recommended).
    robot : SerialRobot, optional
        Default the Meca500 R3.
    T_flange_sensor, T_flange_tool : ndarray, shape (4, 4), optional
        Sensor and tool frames in the flange (m); identity by default.
    box : ((xmin, ymin, zmin), (xmax, ymax, zmax))
        Where the tool tip must stay, base frame (m).
    margin : float
        Kept from every joint limit (rad).
    max_tool_up : float
        Largest angle of the tool z axis from straight down (rad); π allows pointing up.
    noise_force, noise_torque : float
        Noise per averaged sample (N, N·m) for the predicted 1σ.
    mass, com : float, (3,)
        Expected tool mass (kg) and centre of mass in S (m), for the predicted 1σ of com.
    seed : int
        The plan is reproducible for a given seed.
    n_samples : int
        Random joint configurations drawn before filtering.
    min_separation : float
        Smallest angle between chosen gravity directions (rad), relaxed if it cannot be kept.
    start : ndarray, shape (6,), optional
        Configuration the robot starts from (default all zeros).

    Raises
    ------
    InputError
        Bad arguments.
    GeometryError
        Too few feasible configurations (box too small, margin too large).
    """
    robot = robot or meca500_r3()
    if robot.n != 6:
        raise InputError(f"{robot.name}: planning gravity poses needs a 6-joint arm with a "
                         "spherical wrist")
    if k < 4:
        raise InputError(f"{k} poses asked for: need at least 4 (12-24 recommended)")
    lo, hi = np.asarray(box[0], float), np.asarray(box[1], float)
    if lo.shape != (3,) or hi.shape != (3,) or np.any(lo >= hi):
        raise InputError("box: need xmin<xmax, ymin<ymax, zmin<zmax")
    span = robot.upper - robot.lower
    narrow = np.flatnonzero(np.isfinite(span) & (span <= 2 * margin))
    if len(narrow):
        j = int(narrow[0])
        raise InputError(
            f"margin {np.degrees(margin):.1f} deg leaves no range for joint {j + 1} "
            f"({np.degrees(robot.lower[j]):.0f}..{np.degrees(robot.upper[j]):.0f} deg); "
            "reduce the margin"
        )
    rng = np.random.default_rng(seed)
    Q = robot.random_configurations(n_samples, rng, margin=margin)
    feat = pose_features(robot, Q, T_flange_sensor, T_flange_tool)
    ok = (
        np.all((feat["tip"] >= lo) & (feat["tip"] <= hi), axis=1)
        & (feat["wrist"] >= np.radians(WRIST_MIN_DEG))
        & (feat["elbow"] >= np.radians(ELBOW_MIN_DEG))
        & (feat["shoulder"] >= SHOULDER_MIN_M)
        & (feat["tool_tilt"] <= max_tool_up + 1e-12)
    )
    n_ok = int(ok.sum())
    if n_ok < 3 * k:
        up = (f", the tool at most {np.degrees(max_tool_up):.0f} deg from hanging"
              if max_tool_up < np.pi else "")
        raise GeometryError(
            f"only {n_ok} of {n_samples} random configurations keep the tip in the box "
            f"{np.round(lo * 1e3).tolist()}..{np.round(hi * 1e3).tolist()} mm{up}, away from "
            f"singularities and {np.degrees(margin):.0f} deg from the joint limits (need "
            f"{3 * k}); enlarge the box, reduce the margin"
            + (" or raise the tool-up limit" if up else "")
        )
    Qc = Q[ok]
    fc = {key: v[ok] for key, v in feat.items()}
    chosen = _select(fc["g_sensor"], k, min_separation, noise_force, noise_torque)
    q = Qc[chosen]
    start = np.zeros(robot.n) if start is None else np.asarray(start, float)

    # move cost between every pair (start = index 0), with a penalty for leaving the box
    nodes = np.vstack([start, q])
    n = len(nodes)
    steps = np.linspace(0.0, 1.0, 9)[1:-1]
    A, B = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    qa, qb = nodes[A.ravel()], nodes[B.ravel()]
    mid = qa[:, None, :] + steps[None, :, None] * (qb - qa)[:, None, :]
    tip_mid = pose_features(robot, mid.reshape(-1, robot.n), T_flange_sensor, T_flange_tool)["tip"]
    inside = np.all((tip_mid >= lo) & (tip_mid <= hi), axis=1).reshape(len(qa), len(steps))
    leaves = ~np.all(inside, axis=1).reshape(n, n)
    t_move = _move_time(qa, qb, robot.vmax).reshape(n, n)
    penalty = 1e3
    cost = t_move + penalty * leaves
    order = _order(q, start, cost)
    q = q[order]
    fsel = {key: v[chosen][order] for key, v in fc.items()}
    path = [0] + [i + 1 for i in order]
    legs = list(zip(path[:-1], path[1:]))
    move_time = float(sum(t_move[a, b] for a, b in legs))
    # the start is where the robot happens to be: only count the legs between planned poses
    path_outside = int(sum(leaves[a, b] for a, b in legs[1:]))
    pred = predicted_uncertainty(
        fsel["g_sensor"] * np.linalg.norm(G_BASE), mass, np.asarray(com), noise_force, noise_torque
    )
    return GravityPlan(
        q=q,
        g_sensor=fsel["g_sensor"],
        tip=fsel["tip"],
        tool_tilt=fsel["tool_tilt"],
        wrist=fsel["wrist"],
        elbow=fsel["elbow"],
        shoulder=fsel["shoulder"],
        predicted=pred,
        move_time=move_time,
        path_outside=path_outside,
        n_candidates=n_ok,
    )
