"""The rows of a static recording as poses and visits, and their sensor orientations.

A row is one averaged static sample. Rows with the same sensor orientation (or the same
``pose`` label) are one *pose*; a run of consecutive rows at one pose is one *visit*, whose
rows share its disturbance. Hold-out keeps whole poses out of the fit.

Holds :func:`sensor_orientations` (``R_BS`` per row of a CSV table), :func:`group_poses`,
:func:`poses_from_labels`, :func:`pose_visits`, :func:`visit_means` and
:func:`holdout_poses`.
"""

from __future__ import annotations

import numpy as np

from dentical.errors import InputError


def sensor_orientations(table, T_flange_sensor: np.ndarray | None = None, robot=None,
                        notes: list[str] | None = None) -> np.ndarray:
    """``R_BS`` of every row of a :class:`dentical.io.csvio.Table`, shape (N, 3, 3).

    Pose columns are taken as the flange pose (TRF and WRF at zero), otherwise joints go
    through the robot's FK; ``T_flange_sensor`` (4, 4) places S in the flange. ``notes``
    collects what :func:`dentical.kinematics.poses.T_base_flange_from_table` says of a table
    with both.
    """
    from dentical.kinematics.poses import T_base_flange_from_table

    R_BF = T_base_flange_from_table(table, robot, notes)[:, :3, :3]
    if T_flange_sensor is None:
        return R_BF
    return R_BF @ np.asarray(T_flange_sensor, float)[:3, :3]


_HASH_WEIGHTS = (1.0, 3.141592653589793, 2.718281828459045, 1.4142135623730951, 1.7320508075688772,
                 2.23606797749979, 0.5772156649015329, 1.618033988749895, 0.6931471805599453)


def group_poses(R_BS: np.ndarray, decimals: int = 7) -> np.ndarray:
    """Pose index of every row: rows with the same sensor orientation are one pose.

    Parameters
    ----------
    R_BS : ndarray, shape (N, 3, 3)

    Returns
    -------
    ndarray of int, shape (N,)
        Poses numbered 0, 1, ... in order of first appearance.
    """
    # rounded to 10^-decimals as integers-valued floats (rint of a product: no division)
    key9 = np.rint(np.asarray(R_BS, float).reshape(len(R_BS), 9) * 10.0**decimals)
    # one float per row: equal rows give bit-equal keys (element-wise ops, fixed order), and
    # distinct rounded rows collide only by accident of measure zero; far faster than
    # np.unique(axis=0) on 100 000 rows
    key = np.zeros(len(key9))
    for j, wj in enumerate(_HASH_WEIGHTS):
        key = key + key9[:, j] * wj
    order = np.argsort(key, kind="stable")
    ks = key[order]
    new = np.empty(len(ks), dtype=bool)
    new[:1] = True
    new[1:] = ks[1:] != ks[:-1]
    group_sorted = np.cumsum(new) - 1  # group id in sorted-key order
    inverse = np.empty(len(ks), dtype=int)
    inverse[order] = group_sorted
    first = order[new]  # stable sort: the first row of each group
    renum = np.empty(len(first), dtype=int)
    renum[np.argsort(first)] = np.arange(len(first))
    return renum[inverse]


def poses_from_labels(labels) -> tuple[np.ndarray, list[str]]:
    """Pose index of every row from a ``pose`` column, and the label of each pose.

    Rows with the same label form one pose, numbered 0, 1, ... in order of first appearance:
    revisits and rows whose recorded angles jitter between samples stay together.
    """
    index: dict[str, int] = {}
    out = np.array([index.setdefault(str(v).strip(), len(index)) for v in labels], dtype=int)
    return out, list(index)


def pose_visits(poses: np.ndarray) -> np.ndarray | None:
    """Visit index (0, 1, ...) of every row: a run of consecutive rows at one pose.

    None when every visit is one row. Rows of one visit share its disturbance (settling,
    cable drag, hysteresis), so they are not independent samples: the 1σ then come from
    the visit means, or they would shrink as 1/√(rows per visit) however little the
    extra rows tell.
    """
    if len(poses) == 0:
        return None
    visit = np.cumsum(np.r_[True, poses[1:] != poses[:-1]]) - 1
    return None if visit[-1] + 1 == len(poses) else visit


def visit_means(visit: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Mean over each visit of the rows of ``a``, shape (n, ...) → (V, ...)."""
    flat = a.reshape(len(a), -1)
    counts = np.bincount(visit)
    out = np.column_stack([np.bincount(visit, weights=flat[:, j]) for j in range(flat.shape[1])])
    return (out / counts[:, None]).reshape((len(counts),) + a.shape[1:])


def holdout_poses(holdout: int, n_poses: int) -> np.ndarray:
    """``holdout`` pose indices spread evenly over ``n_poses`` (empty for 0)."""
    if not holdout:
        return np.zeros(0, dtype=int)
    if holdout < 0 or holdout >= n_poses:
        raise InputError(
            f"holding out {holdout} poses: must be between 1 and {n_poses - 1} (there are "
            f"{n_poses} poses)", remedy="holdout"
        )
    # the middle of each of `holdout` equal slices: distinct, because n_poses/holdout > 1
    return ((np.arange(holdout) + 0.5) * n_poses / holdout).astype(int)
