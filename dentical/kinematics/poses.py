"""Flange poses from recorded tables: Mecademic poses directly, or joints through FK."""

from __future__ import annotations

import numpy as np

from dentical.errors import InputError
from dentical.io.csvio import Table
from dentical.kinematics.forward import T_base_flange
from dentical.kinematics.robot import SerialRobot, meca500_r3
from dentical.kinematics.rotations import transform_from_pose


def T_base_flange_from_table(table: Table, robot: SerialRobot | None = None) -> np.ndarray:
    """Flange transforms of every row, shape (N, 4, 4), metres.

    Pose columns (``x..gamma``) are used as they are: they must have been recorded with the
    TRF and WRF at zero. Otherwise joint columns (``j1..j6``) go through the robot's FK
    (the Meca500 R3 unless ``robot`` is given; ``j1..jn`` for an arm with n joints).
    """
    if table.has("pose"):
        return transform_from_pose(table.poses())
    robot = robot or meca500_r3()
    if all(f"j{i}" in table.columns for i in range(1, robot.n + 1)):
        q = table.joints(robot.n)
        for i in range(len(q)):
            bad = robot.limit_violations(q[i])
            if bad:
                j, v, lo, hi = bad[0]
                raise InputError(
                    f"{table.where(i)}: j{j} = {np.degrees(v):.3f} deg is outside the "
                    f"{robot.name} limits [{np.degrees(lo):.0f}, {np.degrees(hi):.0f}] deg"
                )
        return T_base_flange(robot, q)
    raise InputError(
        f"{table.source}: needs pose columns x,y,z,alpha,beta,gamma or joints j1..j{robot.n}"
    )
