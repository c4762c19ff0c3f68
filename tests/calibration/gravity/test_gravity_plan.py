"""gravity-plan: feasibility, conditioning, predicted 1σ against Monte Carlo, ordering."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dentical.calibration import gravity as G
from dentical.calibration.gravity_plan import (
    DEFAULT_BOX,
    ELBOW_MIN_DEG,
    SHOULDER_MIN_M,
    WRIST_MIN_DEG,
    _move_time,
    plan_gravity_poses,
)
from dentical.errors import GeometryError, InputError
from dentical.kinematics.forward import T_base_flange, T_base_tool
from dentical.kinematics.jacobian import singularity_report
from dentical.kinematics.payload import G_BASE, gravity_wrench
from dentical.kinematics.robot import meca500_r3


@pytest.fixture(scope="module")
def plan12():
    return plan_gravity_poses(12, seed=1)


def test_plan_is_feasible(plan12):
    robot = meca500_r3()
    margin = np.radians(10)
    assert plan12.q.shape == (12, 6)
    assert np.all(robot.within_limits(plan12.q, margin=margin - 1e-12))
    tips = T_base_flange(robot, plan12.q)[:, :3, 3]  # no TRF: the tip is the flange
    lo, hi = np.asarray(DEFAULT_BOX[0]), np.asarray(DEFAULT_BOX[1])
    assert np.all((tips >= lo) & (tips <= hi))
    np.testing.assert_allclose(tips, plan12.tip, atol=1e-12)
    for q in plan12.q:  # independent singularity measure from the kinematics package
        rep = singularity_report(robot, q)
        assert rep.wrist_deg >= WRIST_MIN_DEG - 1e-9
        assert rep.elbow_deg >= ELBOW_MIN_DEG - 1e-9
        assert rep.shoulder_mm >= SHOULDER_MIN_M * 1e3 - 1e-6


def test_plan_is_well_conditioned(plan12, true_params):
    p = plan12.predicted
    assert p["rank"] == 10 and p["condition"] < 2.0
    # separation: no two gravity directions closer than 20°
    cos = plan12.g_sensor @ plan12.g_sensor.T
    np.fill_diagonal(cos, -1)
    assert np.degrees(np.arccos(cos.max())) >= 20 - 1e-9
    # the fit on those poses agrees about the condition number
    R = T_base_flange(meca500_r3(), plan12.q)[:, :3, :3]
    f = G.fit_gravity(R, gravity_wrench(R, true_params))
    assert abs(f.condition - p["condition"]) < 1e-9


def test_predicted_sigma_matches_monte_carlo(plan12, true_params):
    nf, nt = 0.02, 8e-4
    plan = plan_gravity_poses(12, seed=1, noise_force=nf, noise_torque=nt, mass=true_params.mass,
                              com=true_params.com)
    R = T_base_flange(meca500_r3(), plan.q)[:, :3, :3]
    rng = np.random.default_rng(5)
    est = []
    for _ in range(400):
        w = gravity_wrench(R, true_params)
        w[:, :3] += rng.normal(0, nf, (12, 3))
        w[:, 3:] += rng.normal(0, nt, (12, 3))
        f = G.fit_gravity(R, w)
        est.append(np.concatenate([[f.params.mass], f.params.com, f.params.force_bias,
                                   f.params.torque_bias]))
    mc = np.std(est, axis=0)
    p = plan.predicted
    pred = np.concatenate([[p["mass"]], p["com"], p["force_bias"], p["torque_bias"]])
    np.testing.assert_allclose(mc, pred, rtol=0.15)


def test_order_beats_random_orders(plan12):
    robot = meca500_r3()
    nodes = np.vstack([np.zeros(6), plan12.q])

    def total(order):
        seq = nodes[[0, *[i + 1 for i in order]]]
        return float(np.sum(_move_time(seq[:-1], seq[1:], robot.vmax)))

    mine = total(range(12))
    assert abs(mine - plan12.move_time) < 1e-9
    rng = np.random.default_rng(0)
    others = [total(rng.permutation(12)) for _ in range(200)]
    assert mine <= min(others)


def test_small_plan_is_optimal_among_all_orders():
    plan = plan_gravity_poses(5, seed=3)
    assert plan.path_outside == 0  # so the optimised cost is the plain move time
    robot = meca500_r3()
    nodes = np.vstack([np.zeros(6), plan.q])

    def total(order):
        seq = nodes[[0, *[i + 1 for i in order]]]
        return float(np.sum(_move_time(seq[:-1], seq[1:], robot.vmax)))

    best = min(total(p) for p in itertools.permutations(range(5)))
    assert total(range(5)) <= best + 1e-9  # NN + 2-opt finds the optimum on 5 poses


def test_reproducible_and_seed_dependent():
    a = plan_gravity_poses(8, seed=3, n_samples=4000)
    b = plan_gravity_poses(8, seed=3, n_samples=4000)
    c = plan_gravity_poses(8, seed=4, n_samples=4000)
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.allclose(a.q, c.q)


def test_tool_frame_box_and_tilt_limit():
    from dentical.kinematics.rotations import transform_from_pose

    T_flange_tool = transform_from_pose([0.0, 0.0, 0.10, 0.0, 0.0, 0.0])
    box = ((0.12, -0.15, 0.12), (0.30, 0.15, 0.35))
    plan = plan_gravity_poses(10, T_flange_tool=T_flange_tool, box=box, seed=0,
                              max_tool_up=np.radians(100))
    tips = T_base_tool(meca500_r3(), plan.q, T_flange_tool)[:, :3, 3]
    assert np.all((tips >= box[0]) & (tips <= box[1]))
    tool_z = T_base_tool(meca500_r3(), plan.q, T_flange_tool)[:, :3, 2]
    assert np.all(np.degrees(np.arccos(-tool_z[:, 2])) <= 100 + 1e-9)


def test_impossible_requests_are_refused():
    with pytest.raises(GeometryError, match="enlarge the box"):
        plan_gravity_poses(12, box=((0.30, 0.30, 0.60), (0.31, 0.31, 0.61)), n_samples=2000)
    with pytest.raises(InputError, match="at least 4"):
        plan_gravity_poses(3)
    with pytest.raises(InputError, match="xmin<xmax"):
        plan_gravity_poses(6, box=((0.3, 0, 0), (0.1, 1, 1)))


def test_gravity_in_plan_is_unit_and_consistent(plan12):
    R = T_base_flange(meca500_r3(), plan12.q)[:, :3, :3]
    g = np.einsum("nji,j->ni", R, np.asarray(G_BASE)) / 9.80665
    np.testing.assert_allclose(plan12.g_sensor, g, atol=1e-12)
