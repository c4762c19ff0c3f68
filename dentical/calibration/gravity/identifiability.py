"""What a pose set can and cannot identify, and the refusals that say so.

The mass, centre of mass and biases are identifiable only from at least 3 distinct gravity
directions in the sensor frame; a set can also be full rank but so badly conditioned that some
combination is poorly determined, or give a physically impossible payload (a sign, unit or
mount error). Every refusal is a :class:`dentical.errors.GeometryError` naming the cause and
what to add (docs/gravity.md).

Holds the thresholds (:data:`CONDITION_MAX`, :data:`CONDITION_WARN`, :data:`DISTINCT_DEG`,
:data:`COM_MAX`, :data:`SENSOR_FORCE_RANGE`), :func:`distinct_directions`,
:func:`structural_rank`, :func:`check_directions`, :func:`check_pose_orientations`,
:func:`refuse_weak`, :func:`refuse_few_visits` and :func:`check_physical`.
"""

from __future__ import annotations

import numpy as np

from dentical.calibration.gravity.linear import design_force, design_torque
from dentical.errors import GeometryError
from dentical.kinematics.payload import G0

#: refuse above this column-scaled condition number. A well-spread set of 12–24 poses gives
#: 1.0–1.6; tilting the tool only within 30° of hanging gives 8–11, within 10° 23–33, within
#: 5° ≈ 50. Past 30 some parameter combination is 20–30× worse determined than with a good
#: plan (docs/gravity.md).
CONDITION_MAX = 30.0
#: above this condition number the fit is accepted with a warning
CONDITION_WARN = 10.0
#: gravity directions closer than this (deg) count as one direction
DISTINCT_DEG = 5.0

#: refuse a fitted centre of mass farther than this from the sensor origin (m): a tool on a
#: wrist F/T sensor has it within a few hundred mm; 1000x that is a torque-unit error
COM_MAX = 1.0
#: lateral force range of the ATI Mini40 SI-40-2 (N): a heavier fitted tool means a unit error
SENSOR_FORCE_RANGE = 40.0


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


def structural_rank(dirs: np.ndarray) -> int:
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
            f"{structural_rank(dirs)}/10): the mass cannot be told from the force bias nor the "
            "centre of mass from the torque bias; add poses that tilt the tool 30-90 deg in at "
            "least 3 directions"
        )
    if k == 2:
        axis = dirs[1] - dirs[0]
        axis = np.round(axis / np.linalg.norm(axis), 2) + 0.0  # + 0.0: no "-0.00"
        why = " (the tool only hangs down or stands up along its axis)" if along_z else ""
        raise GeometryError(
            f"{pre}only 2 distinct gravity directions in the sensor frame{why}: rank "
            f"{structural_rank(dirs)}/10, the centre of mass along "
            f"({axis[0]:+.2f}, {axis[1]:+.2f}, {axis[2]:+.2f}) (sensor frame) cannot be told "
            "from the torque bias; add at least one more orientation, e.g. the tool horizontal"
        )
    return k


def check_pose_orientations(g_S: np.ndarray, pose_of_row: np.ndarray, context: str = "") -> None:
    """Refuse rows given as one pose whose gravity directions in S are not one direction.

    Rows of one pose are averaged into one visit for the 1σ and kept together by the hold-out;
    that is only right when they share one orientation (revisits and jitter of a fraction of
    a degree). A row more than :data:`DISTINCT_DEG` from its pose's mean direction means the
    pose indices (labels) are wrong.

    Parameters
    ----------
    g_S : ndarray, shape (N, 3)
        Gravity in S per row (m/s²).
    pose_of_row : ndarray of int, shape (N,)
        Pose index per row (0, 1, ...).

    Raises
    ------
    GeometryError
        Naming the first row of the pose and the row farthest from its mean direction.
    """
    if len(g_S) == 0:
        return
    u = np.asarray(g_S, float)
    u = u / np.sqrt(np.einsum("ij,ij->i", u, u))[:, None]
    n = int(pose_of_row.max()) + 1
    mean = np.column_stack([np.bincount(pose_of_row, weights=u[:, j], minlength=n) for j in range(3)])
    norm = np.sqrt(np.einsum("ij,ij->i", mean, mean))
    mean = mean / np.where(norm > 0, norm, 1.0)[:, None]
    cos = np.einsum("ij,ij->i", u, mean[pose_of_row])
    worst = int(np.argmin(cos))
    if cos[worst] >= np.cos(np.radians(DISTINCT_DEG)):
        return
    first = int(np.flatnonzero(pose_of_row == pose_of_row[worst])[0])
    angle = float(np.degrees(np.arccos(np.clip(cos[worst], -1.0, 1.0))))
    pre = f"{context}: " if context else ""
    raise GeometryError(
        f"{pre}row {worst + 1} is given as the pose of row {first + 1} but sees gravity "
        f"{angle:.0f} deg from that pose's mean direction in the sensor frame: the rows of one "
        "pose must share one orientation; check the pose labels"
    )


def refuse_few_visits(n_visits: int, context: str = "") -> None:
    """Raise when the visit means cannot carry the 1σ (their normal matrix is singular).

    Rows of one visit share its disturbance, so the 1σ come from the visit means; a few
    visits with several rows each can identify the parameters yet leave those means rank
    deficient.
    """
    pre = f"{context}: " if context else ""
    raise GeometryError(
        f"{pre}only {n_visits} visits (runs of consecutive rows at one pose): too few for "
        "the uncertainty, which comes from the visit means; visit more poses, or the same "
        "poses again"
    )


def check_physical(mass: float, com: np.ndarray, context: str) -> None:
    """Refuse a non-positive mass or a centre of mass no tool on a wrist sensor can have.

    Both are symptoms of a sign, unit or mount error rather than of the tool: a torque
    column in N·mm read as N·m puts the centre of mass 1000× too far out.
    """
    pre = f"{context}: " if context else ""
    if not mass > 0:
        raise GeometryError(
            f"{pre}fitted mass {mass * 1e3:.1f} g is not positive: check the wrench signs and "
            "units, the sensor mount (the sensor frame in the flange) and that the tool was "
            "mounted while recording"
        )
    dist = float(np.linalg.norm(com))
    if not dist <= COM_MAX:
        raise GeometryError(
            f"{pre}fitted centre of mass {dist * 1e3:.0f} mm from the sensor origin is not "
            f"plausible (limit {COM_MAX * 1e3:.0f} mm): check the torque units (N·m unless "
            "the header says e.g. tx_Nmm) and the force units (N unless e.g. fx_mN)"
        )


def _weak_combination(vec: np.ndarray, names: tuple[str, ...]) -> str:
    """The parameters that dominate a weak (null or near-null) direction, as text."""
    order = np.argsort(-np.abs(vec))
    parts = [names[i] for i in order if abs(vec[i]) > 0.3 * abs(vec[order[0]])]
    return " vs ".join(parts[:3])


def refuse_weak(lam, V, names, cond, max_condition, g, context, rank=None):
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
            "fit without the drift otherwise"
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
