"""Flange poses from recordings: which columns are used when a file has both kinds."""

from __future__ import annotations

import numpy as np
import pytest

from dentical.errors import InputError
from dentical.io.csvio import read_table
from dentical.kinematics.forward import T_base_flange
from dentical.kinematics.poses import T_base_flange_from_table
from dentical.kinematics.rotations import pose_from_transform


@pytest.fixture
def both_columns(tmp_path, meca500, rng):
    """A CSV whose pose columns are the FK of its joint columns; returns (path, q deg, poses)."""
    q = np.degrees(meca500.random_configurations(8, rng, margin=0.2))
    pose = pose_from_transform(T_base_flange(meca500, np.radians(q)))
    pose_mm_deg = np.column_stack([pose[:, :3] * 1e3, np.degrees(pose[:, 3:])])

    def write(poses):
        rows = ["x,y,z,alpha,beta,gamma,j1,j2,j3,j4,j5,j6"]
        rows += [",".join(f"{v:.9f}" for v in [*p, *j]) for p, j in zip(poses, q)]
        f = tmp_path / "both.csv"
        f.write_text("\n".join(rows) + "\n")
        return f

    return write, pose_mm_deg


def test_agreeing_columns_say_the_poses_are_used(both_columns, meca500):
    write, poses = both_columns
    notes: list[str] = []
    T = T_base_flange_from_table(read_table(write(poses)), meca500, notes)
    assert len(T) == 8 and len(notes) == 1
    assert "using the pose columns" in notes[0] and "agrees within" in notes[0]


def test_disagreeing_columns_name_the_worst_line(both_columns, meca500):
    write, poses = both_columns
    poses = poses.copy()
    poses[5, 2] += 0.5  # 0.5 mm on the sixth data row (file line 7)
    notes: list[str] = []
    T = T_base_flange_from_table(read_table(write(poses)), meca500, notes)
    assert "disagree by up to 0.5 mm" in notes[0] and "line 7" in notes[0]
    np.testing.assert_allclose(T[5, 2, 3] * 1e3, poses[5, 2], atol=1e-9)  # the poses win


def test_joints_outside_the_limits_name_their_line(tmp_path, meca500):
    f = tmp_path / "q.csv"
    f.write_text("j1,j2,j3,j4,j5,j6\n0,0,0,0,90,0\n0,0,0,0,120,0\n")
    with pytest.raises(InputError, match=r"line 3: j5 = 120.000 deg is outside"):
        T_base_flange_from_table(read_table(f), meca500)
