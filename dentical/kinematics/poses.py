"""Flange poses from recorded tables: Mecademic poses directly, or joints through FK."""

from __future__ import annotations

import numpy as np

from dentical.errors import InputError
from dentical.io.csvio import Table
from dentical.kinematics.forward import T_base_flange
from dentical.kinematics.robot import SerialRobot, meca500_r3
from dentical.kinematics.rotations import angle_between_rotations, transform_from_pose

#: pose and joint columns of one recording that differ by more than this disagree (m, rad)
AGREE_POSITION = 0.1e-3
AGREE_ANGLE = np.radians(0.05)


def T_base_flange_from_table(table: Table, robot: SerialRobot | None = None,
                             notes: list[str] | None = None) -> np.ndarray:
    """Flange transforms of every row, shape (N, 4, 4), metres.

    Pose columns (``x..gamma``) are used as they are: they must have been recorded with the
    TRF and WRF at zero. Otherwise joint columns (``j1..j6``) go through the robot's FK
    (the Meca500 R3 unless ``robot`` is given; ``j1..jn`` for an arm with n joints).

    Parameters
    ----------
    table : Table
    robot : SerialRobot, optional
    notes : list of str, optional
        When a table has both pose and joint columns, a line saying which are used and how
        well the FK of the joints agrees with the poses is appended here.

    Raises
    ------
    InputError
        Joints outside the robot's limits (naming the line), or neither column group.
    """
    robot = robot or meca500_r3()
    has_joints = all(f"j{i}" in table.columns for i in range(1, robot.n + 1))
    if table.has("pose"):
        T = transform_from_pose(table.poses())
        if has_joints and notes is not None:
            notes.append(_agreement(table, T, T_base_flange(robot, table.joints(robot.n)), robot))
        return T
    if has_joints:
        q = table.joints(robot.n)
        outside = np.flatnonzero(~robot.within_limits(q))
        if len(outside):
            i = int(outside[0])
            j, v, lo, hi = robot.limit_violations(q[i])[0]
            raise InputError(
                f"{table.where(i)}: j{j} = {np.degrees(v):.3f} deg is outside the "
                f"{robot.name} limits [{np.degrees(lo):.0f}, {np.degrees(hi):.0f}] deg"
            )
        return T_base_flange(robot, q)
    raise InputError(
        f"{table.source}: needs pose columns x,y,z,alpha,beta,gamma or joints j1..j{robot.n}"
    )


def _agreement(table: Table, T_pose: np.ndarray, T_fk: np.ndarray, robot: SerialRobot) -> str:
    dp = np.linalg.norm(T_pose[:, :3, 3] - T_fk[:, :3, 3], axis=1)
    da = angle_between_rotations(T_pose[:, :3, :3], T_fk[:, :3, :3])
    worst = int(np.argmax(dp / AGREE_POSITION + da / AGREE_ANGLE))
    figures = f"{dp.max() * 1e3:.3g} mm, {np.degrees(da.max()):.3g}°"
    if dp.max() <= AGREE_POSITION and da.max() <= AGREE_ANGLE:
        return (f"{table.source}: pose and joint columns both present: using the pose columns "
                f"(the {robot.name} FK of the joints agrees within {figures})")
    return (f"{table.source}: pose and joint columns disagree by up to {figures} (worst at "
            f"{table.where(worst).split(': ')[-1]}): using the pose columns; were they recorded "
            "with the TRF and WRF at zero? Keep only the columns you trust")
