"""Synthetic touch poses: reproducible files, reachable joints, exact touches."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from dentical.calibration.synth_tcp import (
    LIMIT_MARGIN,
    inverse_kinematics,
    sample_sets,
    tip_for_length,
    touch_poses,
)
from dentical.calibration.tcp import solve_tcp
from dentical.cli import cli
from dentical.kinematics.forward import T_base_flange
from dentical.kinematics.jacobian import singularity_report

DATA = Path(__file__).resolve().parents[2] / "data" / "sample_poses"


@pytest.fixture(scope="module")
def sets():
    return sample_sets()


def test_regenerates_sample_data_byte_for_byte(tmp_path):
    r = CliRunner().invoke(cli, ["synth", "tcp", str(tmp_path), "--json"])
    assert r.exit_code == 0, r.output
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(p.name for p in DATA.iterdir())
    for n in names:
        assert (tmp_path / n).read_bytes() == (DATA / n).read_bytes(), n


def test_sets_are_reachable_and_touch_the_pivot(meca500, sets):
    for name, s in sets.items():
        assert np.all(meca500.within_limits(s.q, LIMIT_MARGIN - 1e-9)), name
        for q in s.q:
            rep = singularity_report(meca500, q)
            assert rep.wrist_deg > 10 and rep.elbow_deg > 10 and rep.shoulder_mm > 30
        T = T_base_flange(meca500, s.q)
        touched = T[:, :3, :3] @ s.tip + T[:, :3, 3]
        assert np.allclose(touched, s.pivot + s.touch_error, atol=1e-10), name
        good = np.setdiff1d(np.arange(len(s.q)), s.bad)
        assert np.all(np.linalg.norm(s.touch_error[good], axis=1) < 0.2e-3)
        if len(s.bad):
            assert np.all(np.linalg.norm(s.touch_error[s.bad], axis=1) > 0.9e-3)


def test_spread_and_outlier_fraction(sets):
    assert len(sets["4pose"].q) == 4 and len(sets["long_12"].q) == 12
    assert len(sets["outliers_12"].bad) == 4  # a third
    for s in sets.values():
        assert math.degrees(solve_tcp(s.T_base_flange, robust=True).max_rotation) > 30


def test_noise_free_recovery_from_poses_and_joints(tmp_path, meca500):
    rng = np.random.default_rng(1)
    s = touch_poses(tip_for_length(25.0), 10, rng, sigma=0.0)
    res = solve_tcp(s.T_base_flange)
    assert np.allclose(res.tcp, s.tip, atol=1e-10) and np.allclose(res.pivot, s.pivot, atol=1e-10)
    # through a joints CSV at 1e-9 deg
    f = tmp_path / "j.csv"
    f.write_text("j1,j2,j3,j4,j5,j6\n" + "".join(
        ",".join(f"{v:.9f}" for v in np.degrees(q)) + "\n" for q in s.q))
    from dentical.io.csvio import read_table
    from dentical.kinematics.poses import T_base_flange_from_table

    res = solve_tcp(T_base_flange_from_table(read_table(f), meca500))
    assert np.allclose(res.tcp, s.tip, atol=1e-9)


def test_ik_converges_to_target(meca500):
    rng = np.random.default_rng(2)
    q_true = meca500.random_configurations(20, rng, margin=0.5)
    T = T_base_flange(meca500, q_true)
    q, ok = inverse_kinematics(meca500, T, q_true + rng.normal(0, 0.05, q_true.shape))
    assert np.all(ok)
    assert np.allclose(T_base_flange(meca500, q), T, atol=1e-11)


def test_synth_bad_options(tmp_path):
    r = CliRunner().invoke(cli, ["synth", "tcp", str(tmp_path), "--sigma-mm", "-1"])
    assert r.exit_code == 2 and "--sigma-mm" in r.stderr
