"""The gravity fit: recovery within 1σ, cross-checks, refusals, tilt, hold-out, drift, mount."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dentical.calibration import gravity as G
from dentical.calibration.gravity.poses import pose_visits
from dentical.calibration.gravity.tilt import _tilt_angle_sigma
from dentical.calibration.synth_gravity import synth_static
from dentical.errors import GeometryError, InputError
from dentical.kinematics.forward import T_base_flange
from dentical.kinematics.payload import G_BASE, GravityParams, gravity_wrench
from dentical.kinematics.robot import meca500_r3

IDEAL = {"gain_error": 0.0, "orientation_error": 0.0, "visit_force": 0.0, "visit_torque": 0.0}


def _theta(p: GravityParams) -> np.ndarray:
    return np.concatenate([[p.mass], p.com, p.force_bias, p.torque_bias])


def _sig(f) -> np.ndarray:
    s = f.sigma
    return np.concatenate([[s["mass"]], s["com"], s["force_bias"], s["torque_bias"]])


def test_noise_free_recovery_is_exact(random_R, true_params):
    f = G.fit_gravity(random_R, gravity_wrench(random_R, true_params))
    np.testing.assert_allclose(_theta(f.params), _theta(true_params), rtol=0, atol=1e-12)
    assert f.rank == 10 and f.condition < 3


def test_z_scores_over_seeds_have_unit_spread(plan16, true_params):
    """Reported 1σ is honest: (estimate − truth)/σ over 150 seeds has std ≈ 1 per parameter."""
    R = T_base_flange(meca500_r3(), np.radians(np.round(np.degrees(plan16.q), 4)))[:, :3, :3]
    z = []
    for seed in range(150):
        ds = synth_static(plan16.q, seed=seed, **IDEAL)
        f = G.fit_gravity(R, ds.wrench)
        z.append((_theta(f.params) - _theta(true_params)) / _sig(f))
    z = np.asarray(z)
    std = z.std(axis=0)
    assert np.all((std > 0.75) & (std < 1.3)), std
    assert np.all(np.abs(z.mean(axis=0)) < 0.3), z.mean(axis=0)
    # and the chi-square of white noise at the nominal level is ≈ 1
    ds = synth_static(plan16.q, seed=999, **IDEAL)
    f = G.fit_gravity(R, ds.wrench, noise_force=0.002, noise_torque=7e-5)
    assert 0.5 < f.chi2_reduced < 1.6


def test_matches_explicit_least_squares(random_R, rng, noisy_wrench):
    """The closed-form normal equations agree with lstsq on the stacked blocks.

    The blocks are those of docs/gravity.md#frames-and-model.
    """
    W = noisy_wrench(random_R, rng)
    f = G.fit_gravity(random_R, W)
    g = np.einsum("nji,j->ni", random_R, np.array(G_BASE))
    rows, y = [], []
    for gi, wi in zip(g, W):
        S = np.array([[0, -gi[2], gi[1]], [gi[2], 0, -gi[0]], [-gi[1], gi[0], 0]])
        top = np.hstack([gi[:, None], np.zeros((3, 3)), np.eye(3), np.zeros((3, 3))])
        bot = np.hstack([np.zeros((3, 1)), -S, np.zeros((3, 3)), np.eye(3)])
        rows += [top, bot]
        y.append(wi)
    H = np.vstack(rows)
    theta = np.linalg.lstsq(H, np.concatenate(y), rcond=None)[0]
    m = theta[0]
    np.testing.assert_allclose(f.params.mass, m, rtol=1e-10)
    np.testing.assert_allclose(f.params.com, theta[1:4] / m, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(f.params.force_bias, theta[4:7], atol=1e-10)
    np.testing.assert_allclose(f.params.torque_bias, theta[7:10], atol=1e-12)
    r = np.concatenate(y) - H @ theta
    np.testing.assert_allclose(f.rms_force, np.sqrt(np.mean(r.reshape(-1, 6)[:, :3] ** 2)), rtol=1e-9)
    # 1σ = sqrt(diag(σ̂²(HᵀH)⁻¹)), σ̂ estimated per block (force rows, torque rows)
    fr = np.tile([True] * 3 + [False] * 3, len(g))
    Hf, Ht = H[fr][:, [0, 4, 5, 6]], H[~fr][:, [1, 2, 3, 7, 8, 9]]
    s2f = np.sum(r[fr] ** 2) / (fr.sum() - 4)
    s2t = np.sum(r[~fr] ** 2) / ((~fr).sum() - 6)
    Cf, Ct = s2f * np.linalg.inv(Hf.T @ Hf), s2t * np.linalg.inv(Ht.T @ Ht)
    np.testing.assert_allclose(f.sigma["mass"], np.sqrt(Cf[0, 0]), rtol=1e-9)
    np.testing.assert_allclose(f.sigma["force_bias"], np.sqrt(np.diag(Cf)[1:]), rtol=1e-9)
    np.testing.assert_allclose(f.sigma["torque_bias"], np.sqrt(np.diag(Ct)[3:]), rtol=1e-9)
    # c = (m·c)/m to first order: Var(c_i) = Var(mc_i)/m² + (mc_i)²/m⁴·Var(m)
    mc = theta[1:4]
    np.testing.assert_allclose(
        f.sigma["com"], np.sqrt(np.diag(Ct)[:3] / m**2 + mc**2 / m**4 * Cf[0, 0]), rtol=1e-9
    )


# --- rank-deficient families (docs/gravity.md#identifiability-and-the-refusals) -----------------


def test_spin_about_vertical_is_rank_6(rng, noisy_wrench):
    base = Rotation.from_euler("XYZ", [30, -20, 10], degrees=True)
    R = (Rotation.from_euler("z", np.linspace(0, 300, 12)[:, None], degrees=True) * base).as_matrix()
    with pytest.raises(GeometryError, match=r"rank 6/10.*mass cannot be told from the force bias"):
        G.fit_gravity(R, noisy_wrench(R, rng))


def test_two_orientations_is_rank_9(rng, R_with_gravity, noisy_wrench):
    R = np.array([R_with_gravity([1, 0, 0.3], s) for s in (0, 0.5, 1)]
                 + [R_with_gravity([0, 1, -0.2], s) for s in (0, 1, 2)])
    with pytest.raises(GeometryError, match=r"only 2 distinct gravity directions.*rank 9/10"):
        G.fit_gravity(R, noisy_wrench(R, rng))


def test_fewer_than_three_directions_with_jitter(rng, R_with_gravity, noisy_wrench):
    """Two clusters with 1° of jitter are still only two directions."""
    d = [[1, 0, 0], [0, 0, 1]]
    R = np.array([R_with_gravity(np.array(d[i % 2]) + rng.normal(0, 0.01, 3), rng.uniform(0, 6))
                  for i in range(10)])
    with pytest.raises(GeometryError, match="only 2 distinct"):
        G.fit_gravity(R, noisy_wrench(R, rng))


def test_hanging_straight_down_hides_com_along_axis(rng, R_with_gravity, noisy_wrench):
    # hanging (g_S = +z) and standing (g_S = −z): the centre of mass along z is invisible
    R = np.array([R_with_gravity([0, 0, s], sp) for s in (1, -1) for sp in (0, 1, 2, 3)])
    with pytest.raises(GeometryError, match=r"hangs down.*rank 9/10.*\(\+0\.00, \+0\.00, [+-]1\.00\)"):
        G.fit_gravity(R, noisy_wrench(R, rng))
    R = np.array([R_with_gravity([0, 0, 1], sp) for sp in np.linspace(0, 6, 8)])
    with pytest.raises(GeometryError, match=r"hangs straight down.*along its axis is invisible"):
        G.fit_gravity(R, noisy_wrench(R, rng))


def test_narrow_cone_is_refused_by_condition(rng, R_with_gravity, noisy_wrench):
    # a ring 5.5° around the hanging direction: 3+ directions, but badly conditioned
    ang = np.radians(5.5)
    ds = [[0, 0, 1]] + [[np.sin(ang) * np.cos(t), np.sin(ang) * np.sin(t), np.cos(ang)]
                        for t in np.linspace(0, 2 * np.pi, 8, endpoint=False)]
    R = np.array([R_with_gravity(d, 0.3 * i) for i, d in enumerate(ds)])
    with pytest.raises(GeometryError, match=r"condition number .* > 30: the tool is within 5 deg "
                       r"of hanging straight down"):
        G.fit_gravity(R, noisy_wrench(R, rng))
    # the same set passes a looser threshold, with a large condition number reported
    f = G.fit_gravity(R, noisy_wrench(R, rng), max_condition=1e3)
    assert f.condition > 30


def test_non_positive_mass_is_refused(random_R, rng, noisy_wrench):
    W = -noisy_wrench(random_R, rng)  # a sign error on the whole wrench
    with pytest.raises(GeometryError, match="mass .* is not positive"):
        G.fit_gravity(random_R, W)


def test_structural_ranks():
    one = G.distinct_directions(np.array([[0, 0, 1.0]]))
    two = np.array([[1.0, 0, 0], [0, 0, 1.0]])
    assert G.structural_rank(one) == 6
    assert G.structural_rank(two) == 9


# --- tilt model -------------------------------------------------------------------------------


def test_tilt_model_recovers_known_tilt(random_R, rng, true_params, noisy_wrench):
    tilt = Rotation.from_euler("XYZ", [0.4, -0.3, 0], degrees=True).as_matrix()
    gB = tilt @ np.array(G_BASE)
    truth = dataclasses.replace(true_params, gravity_base=tuple(gB))
    W = noisy_wrench(random_R, rng, truth)
    f = G.fit_gravity(random_R, W, model="tilt")
    expected = np.degrees(np.arccos(-gB[2] / np.linalg.norm(gB)))  # 0.5°
    assert abs(np.degrees(f.tilt) - expected) < 4 * np.degrees(f.sigma["tilt"]) + 1e-3
    assert abs(np.degrees(f.tilt) - expected) < 0.02
    np.testing.assert_allclose(np.asarray(f.params.gravity_base) / 9.80665, gB / 9.80665, atol=5e-4)
    assert abs(f.params.mass - true_params.mass) < 4 * f.sigma["mass"]
    # the standard model cannot absorb the tilt: its force residual is much larger
    s = G.fit_gravity(random_R, W)
    assert s.rms_force > 3 * f.rms_force


def test_tilt_model_on_level_data_finds_no_tilt(random_R, rng, noisy_wrench):
    f = G.fit_gravity(random_R, noisy_wrench(random_R, rng), model="tilt")
    assert np.degrees(f.tilt) < 4 * np.degrees(f.sigma["tilt"]) + 0.01


def test_tilt_model_needs_two_rotation_axes(rng, noisy_wrench):
    # rotations about the base x axis only: many gravity directions, tilt along x unidentifiable
    base = Rotation.from_euler("XYZ", [10, 20, 30], degrees=True)
    R = (Rotation.from_euler("x", np.linspace(0, 330, 12)[:, None], degrees=True) * base).as_matrix()
    G.fit_gravity(R, noisy_wrench(R, rng))  # the standard model is fine
    with pytest.raises(GeometryError, match="rotates about one axis"):
        G.fit_gravity(R, noisy_wrench(R, rng), model="tilt")


# --- hold-out, drift, several rows per pose ---------------------------------------------------


def test_holdout_keeps_whole_poses_out(random_R, rng, noisy_wrench):
    R = np.repeat(random_R, 3, axis=0)  # three rows per pose
    W = noisy_wrench(R, rng)
    f = G.fit_gravity(R, W, holdout=4)
    assert f.n_poses == 12 and f.n_rows == 36
    h = f.holdout
    assert len(h.poses) == 4 and len(h.rows) == 12
    assert set(f.pose_of_row[h.rows]) == set(h.poses)
    assert not set(h.rows) & set(f.fit_rows)
    # residuals on held-out rows are the measurement minus the fitted model's prediction
    pred = gravity_wrench(R[h.rows], f.params)
    np.testing.assert_allclose(h.residuals, W[h.rows] - pred, atol=1e-12)
    assert h.rms_force < 3 * 0.002 and h.rms_torque < 3 * 7e-5
    with pytest.raises(InputError, match="holding out 16 poses"):
        G.fit_gravity(R, W, holdout=16)


def test_holdout_that_breaks_identifiability_says_so(rng, R_with_gravity, noisy_wrench):
    R = np.array([R_with_gravity(d) for d in ([1, 0, 0], [0, 1, 0], [0, 0, 1])])
    with pytest.raises(GeometryError, match="after holding out 1 poses: only 2 distinct"):
        G.fit_gravity(R, noisy_wrench(R, rng), holdout=1)


def test_drift_recovered(plan16, true_params):
    ds = synth_static(plan16.q, seed=3, passes=3, drift=True, **IDEAL)
    R = T_base_flange(meca500_r3(), ds.q)[:, :3, :3]
    f = G.fit_gravity(R, ds.wrench, t=ds.t, drift=True)
    d = f.drift
    assert np.all(np.abs(d["force"] - ds.drift_force) < 4 * d["sigma_force"])
    assert np.all(np.abs(d["torque"] - ds.drift_torque) < 4 * d["sigma_torque"])
    # the biases refer to the mean time of the recording
    f0 = np.asarray(true_params.force_bias) + ds.drift_force * d["t_ref"]
    assert np.all(np.abs(np.asarray(f.params.force_bias) - f0) < 4 * f.sigma["force_bias"])
    with pytest.raises(InputError, match="time column"):
        G.fit_gravity(R, ds.wrench, drift=True)


def test_group_poses_orders_by_first_appearance(random_R):
    R = random_R[[3, 3, 1, 3, 0, 1]]
    np.testing.assert_array_equal(G.group_poses(R), [0, 0, 1, 0, 2, 1])


# --- sensor mount -----------------------------------------------------------------------------


def test_sensor_mount_rotation(plan16, rng, true_params):
    """With the sensor rotated on the flange, the fit in S needs the sensor mount."""
    from dentical.io.units import pose_si_from_mecademic
    from dentical.kinematics.rotations import transform_from_pose

    T_flange_sensor = transform_from_pose(pose_si_from_mecademic([0, 0, 12, 0, 0, 30]))
    ds = synth_static(plan16.q, seed=4, T_flange_sensor=T_flange_sensor, **IDEAL)
    R_BF = T_base_flange(meca500_r3(), ds.q)[:, :3, :3]
    good = G.fit_gravity(R_BF @ T_flange_sensor[:3, :3], ds.wrench)
    np.testing.assert_allclose(good.params.com, true_params.com, atol=4 * good.sigma["com"].max())
    assert abs(good.params.mass - true_params.mass) < 4 * good.sigma["mass"]
    # ignoring the 30° mount: the residuals grow far beyond the noise
    bad = G.fit_gravity(R_BF, ds.wrench)
    assert bad.rms_force > 10 * good.rms_force


def test_tilt_model_sigma_is_honest_over_seeds(plan16, true_params):
    """The Gauss–Newton covariance of the tilt model: z-scores over 80 seeds have std ≈ 1."""
    tilt = Rotation.from_euler("XYZ", [0.8, -0.6, 0], degrees=True).as_matrix()
    gB = tuple(tilt @ np.array(G_BASE))
    truth = dataclasses.replace(true_params, gravity_base=gB)
    R = T_base_flange(meca500_r3(), plan16.q)[:, :3, :3]
    rng = np.random.default_rng(11)
    z = []
    for _ in range(80):
        W = gravity_wrench(R, truth)
        W[:, :3] += rng.normal(0, 0.002, (16, 3))
        W[:, 3:] += rng.normal(0, 7e-5, (16, 3))
        f = G.fit_gravity(R, W, model="tilt")
        z.append(np.concatenate([
            (_theta(f.params) - _theta(truth)) / _sig(f),
            [(np.degrees(f.tilt) - 1.0) / np.degrees(f.sigma["tilt"])],
        ]))
    std = np.asarray(z).std(axis=0)
    assert np.all((std > 0.7) & (std < 1.35)), std


def test_torques_in_wrong_units_are_refused(random_R, rng, noisy_wrench):
    """Torques in N·mm read as N·m put the centre of mass ~46 m out: refused, naming units."""
    W = noisy_wrench(random_R, rng)
    W[:, 3:] *= 1e3
    with pytest.raises(GeometryError, match=r"centre of mass 4\d{4} mm .* torque units"):
        G.fit_gravity(random_R, W)
    with pytest.raises(GeometryError, match="not plausible"):
        G.fit_gravity(random_R, W, model="tilt")


def test_explicit_pose_index_groups_jittered_rows(random_R, rng, noisy_wrench):
    """Rows whose orientations jitter are one pose when pose_of_row says so (hold-out too)."""
    R = np.repeat(random_R, 2, axis=0)
    jitter = Rotation.from_rotvec(rng.normal(0, 1e-5, (len(R), 3))).as_matrix()
    R = R @ jitter
    W = noisy_wrench(R, rng)
    assert G.fit_gravity(R, W).n_poses == 32  # every row its own orientation
    idx, labels = G.poses_from_labels([f"p{i // 2}" for i in range(32)])
    assert labels[:2] == ["p0", "p1"] and idx[:4].tolist() == [0, 0, 1, 1]
    f = G.fit_gravity(R, W, pose_of_row=idx, holdout=4)
    assert f.n_poses == 12 and len(f.holdout.rows) == 8
    assert np.all(idx[f.holdout.rows][::2] == idx[f.holdout.rows][1::2])
    with pytest.raises(InputError, match="pose_of_row"):
        G.fit_gravity(R, W, pose_of_row=idx[:-1])


def test_tilt_sigma_when_exactly_level():
    """The tilt's 1σ is finite and sensible at zero tilt, where the angle has no gradient."""
    cov = np.diag([4e-6, 1e-6, 9e-6])  # N²
    G_level = np.array([0.0, 0.0, -1.667])
    tilt, s = _tilt_angle_sigma(G_level, cov)
    assert tilt == 0.0 and s == pytest.approx(2e-3 / 1.667)
    # slightly tilted towards +x: the 1σ is that of the x component over |G|
    tilt, s = _tilt_angle_sigma(np.array([1e-3, 0.0, -1.667]), cov)
    assert tilt == pytest.approx(1e-3 / 1.667, rel=1e-6) and s == pytest.approx(2e-3 / 1.667, rel=1e-5)


def test_drift_without_a_time_spread_is_refused(plan16):
    """A constant t column: the drift is the bias; the refusal says what the drift needs."""
    ds = synth_static(plan16.q, seed=3, **IDEAL)
    R = T_base_flange(meca500_r3(), ds.q)[:, :3, :3]
    with pytest.raises(GeometryError, match=r"rank 10/16: .*drift.* needs times that spread"):
        G.fit_gravity(R, ds.wrench, t=np.full(len(R), 5.0), drift=True)


def test_tilt_model_converges_on_small_drifting_sets():
    """Re-weighting makes Gauss–Newton converge linearly; it still stops on 6-pose sets."""
    from dentical.calibration.gravity_plan import plan_gravity_poses

    plan = plan_gravity_poses(6, seed=6, n_samples=4000)
    R = T_base_flange(meca500_r3(), np.radians(np.round(np.degrees(plan.q), 4)))[:, :3, :3]
    for seed in range(8):
        ds = synth_static(plan.q, seed=seed, drift=True)
        f = G.fit_gravity(R, ds.wrench, model="tilt", t=ds.t, drift=True)
        s = G.fit_gravity(R, ds.wrench, t=ds.t, drift=True)
        # level data: the tilt model agrees with the standard one within its 1σ
        assert abs(f.params.mass - s.params.mass) < 2 * f.sigma["mass"]


def test_sigma_stays_honest_with_several_rows_per_visit(plan16, true_params):
    """Rows of one visit share its disturbance: 8 rows per visit must not shrink 1σ by √8."""
    R = T_base_flange(meca500_r3(), np.radians(np.round(np.degrees(plan16.q), 4)))[:, :3, :3]
    R = np.repeat(R, 8, axis=0)
    z = []
    for seed in range(100):
        ds = synth_static(plan16.q, seed=seed, rows_per_pose=8, gain_error=0.0,
                          orientation_error=0.0)  # per-visit 15 mN, 0.5 mN·m; noise 2 mN
        f = G.fit_gravity(R, ds.wrench)
        z.append((_theta(f.params) - _theta(true_params)) / _sig(f))
    std = np.asarray(z).std(axis=0)
    assert np.all((std > 0.75) & (std < 1.3)), std
    # a single-row-per-visit recording keeps the row-level estimate (visits are rows)
    assert pose_visits(np.arange(5)) is None
    np.testing.assert_array_equal(pose_visits(np.array([0, 0, 1, 1, 0])), [0, 0, 1, 1, 2])


# --- inputs the fit refuses before solving ------------------------------------------------------


def test_rows_given_as_one_pose_must_share_an_orientation(random_R, rng, noisy_wrench):
    """One pose label for rows of different orientations: refused, naming the rows."""
    W = noisy_wrench(random_R, rng)
    with pytest.raises(GeometryError, match=r"row \d+ is given as the pose of row 1 .* must "
                       "share one orientation; check the pose labels"):
        G.fit_gravity(random_R, W, pose_of_row=np.zeros(len(random_R), int))
    # jitter well below the 5 deg of one direction is one pose
    R = np.repeat(random_R, 2, axis=0)
    R = R @ Rotation.from_rotvec(rng.normal(0, np.radians(0.5), (len(R), 3))).as_matrix()
    f = G.fit_gravity(R, noisy_wrench(R, rng), pose_of_row=np.repeat(np.arange(16), 2))
    assert f.n_poses == 16


def test_too_few_visits_for_the_uncertainty_are_refused(R_with_gravity, noisy_wrench, rng):
    """Three visits of four rows with a drift: the rows identify it, their visit means cannot."""
    R = np.repeat([R_with_gravity(d) for d in ([1, 0, 0], [0, 1, 0], [0, 0, 1])], 4, axis=0)
    t = np.arange(12) * 10.0
    with pytest.raises(GeometryError, match="only 3 visits .* too few for the uncertainty"):
        G.fit_gravity(R, noisy_wrench(R, rng), t=t, drift=True, max_condition=1e6)


@pytest.mark.parametrize("kw, match", [
    ({"noise_force": 1e308}, "noise_force = 1e[+]308 N is not a usable noise level"),
    ({"noise_force": 1e-308}, "noise_force = 1e-308 N"),
    ({"noise_torque": 0.0}, "noise_torque = 0 N·m"),
    ({"noise_torque": float("nan")}, "noise_torque = nan"),
    ({"max_condition": float("nan")}, "max_condition = nan"),
    ({"max_condition": 0.5}, "at least 1"),
    ({"max_condition": float("inf")}, "must be a finite condition number"),
])
def test_unusable_noise_and_threshold_are_refused(random_R, rng, noisy_wrench, kw, match):
    with pytest.raises(InputError, match=match):
        G.fit_gravity(random_R, noisy_wrench(random_R, rng), **kw)
    if "noise_force" in kw or "noise_torque" in kw:
        with pytest.raises(InputError, match="not a usable noise level"):
            G.predicted_uncertainty(random_R[:, 2, :] * -9.8, 0.17, (0, 0, 0.046), **kw)
