"""TCP solver: exact and statistical recovery, refusals, outliers, cross-checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dentical.calibration import tcp as tcpmod
from dentical.calibration.tcp import (
    max_rotation_between,
    solve_normal,
    solve_subtract_first,
    solve_tcp,
)
from dentical.errors import GeometryError


def test_exact_recovery_noise_free(rng, touches, TIP, PIVOT):
    T = touches(rng, 12)
    res = solve_tcp(T)
    assert np.allclose(res.tcp, TIP, atol=1e-12)
    assert np.allclose(res.pivot, PIVOT, atol=1e-12)
    assert res.rms < 1e-12 and len(res.outliers) == 0
    assert np.allclose(res.settrf, [*TIP, 0, 0, 0], atol=1e-12)


@settings(max_examples=25)
@given(
    tip=st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3),
    pivot=st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3),
    seed=st.integers(0, 2**31),
    n=st.integers(4, 40),
)
def test_exact_recovery_property(tip, pivot, seed, n, touches):
    rng = np.random.default_rng(seed)
    T = touches(rng, n, tip=np.array(tip), pivot=np.array(pivot), tilt=0.6)
    try:
        res = solve_tcp(T)
    except GeometryError:
        return  # a random set can be too narrow; refusal is the right answer then
    assert np.allclose(res.tcp, tip, atol=1e-10)
    assert np.allclose(res.pivot, pivot, atol=1e-10)


def test_matches_generic_stacked_lstsq(rng, touches):
    T = touches(rng, 15, sigma=0.05e-3)
    R, p = T[:, :3, :3], T[:, :3, 3]
    A = np.zeros((45, 6))
    for i in range(15):
        A[3 * i : 3 * i + 3, :3] = R[i]
        A[3 * i : 3 * i + 3, 3:] = -np.eye(3)
    x, res_ss, *_ = np.linalg.lstsq(A, -p.reshape(-1), rcond=None)
    res = solve_tcp(T)
    assert np.allclose(res.tcp, x[:3], atol=1e-13)
    assert np.allclose(res.pivot, x[3:], atol=1e-13)
    s2 = float(res_ss[0]) / (45 - 6)
    assert res.sigma == pytest.approx(math.sqrt(s2), rel=1e-9)
    assert np.allclose(res.cov, s2 * np.linalg.inv(A.T @ A), rtol=1e-8, atol=1e-20)
    # the thesis's M: Σ(R_i − R̄)ᵀ(R_i − R̄) = N(I − R̄ᵀR̄)
    _, _, M = solve_normal(R, p)
    Rbar = R.mean(axis=0)
    assert np.allclose(M, 15 * (np.eye(3) - Rbar.T @ Rbar), atol=1e-12)


def test_covariance_matches_monte_carlo(touches, TIP):
    """Predicted 1σ (from σ̂) against the spread of 1500 noisy repeats, within 20 %."""
    rng = np.random.default_rng(7)
    T0 = touches(rng, 12)
    R, p0 = T0[:, :3, :3], T0[:, :3, 3]
    sigma = 0.03e-3
    tips, preds = [], []
    for k in range(1500):
        e = rng.normal(0, sigma, (12, 3))
        T = T0.copy()
        T[:, :3, 3] = p0 + e
        if k < 200:
            res = solve_tcp(T)
            preds.append(res.cov_tcp)
            tips.append(res.tcp)
        else:
            tips.append(solve_normal(R, p0 + e)[0])
    tips = np.array(tips)
    mc = np.cov(tips.T)
    pred = np.mean(preds, axis=0)
    w, V = np.linalg.eigh(pred)
    mc_along = np.sqrt(np.einsum("ik,ij,jk->k", V, mc, V))
    assert np.allclose(mc_along, np.sqrt(w), rtol=0.2)
    assert np.allclose(np.sqrt(np.diag(mc)), np.sqrt(np.diag(pred)), rtol=0.2)
    # and the bias is nil: the mean tip is the true one within its standard error
    assert np.all(np.abs(tips.mean(0) - TIP) < 4 * np.sqrt(np.diag(mc) / len(tips)))


def test_all_pose_beats_subtract_first_and_is_order_free(touches):
    rng = np.random.default_rng(3)
    T0 = touches(rng, 8)
    R, p0 = T0[:, :3, :3], T0[:, :3, 3]
    a, b = [], []
    for _ in range(600):
        p = p0 + rng.normal(0, 0.05e-3, (8, 3))
        a.append(solve_normal(R, p)[0])
        b.append(solve_subtract_first(R, p))
    assert np.trace(np.cov(np.array(a).T)) < 0.9 * np.trace(np.cov(np.array(b).T))
    p = p0 + rng.normal(0, 0.05e-3, (8, 3))
    perm = rng.permutation(8)
    assert np.allclose(solve_normal(R, p)[0], solve_normal(R[perm], p[perm])[0], atol=1e-14)
    assert not np.allclose(
        solve_subtract_first(R, p), solve_subtract_first(R[perm], p[perm]), atol=1e-7
    )


def test_fewer_than_three_poses_refused(rng, touches):
    with pytest.raises(GeometryError, match="at least 3"):
        solve_tcp(touches(rng, 2))


@pytest.mark.parametrize("axis", [(0, 0, 1), (1, 0, 0), (0.3, -0.5, 0.81)])
def test_one_axis_rotations_are_rank_deficient(rng, axis, TIP, PIVOT):
    u = np.array(axis, float) / np.linalg.norm(axis)
    R0 = Rotation.from_euler("X", 180, degrees=True).as_matrix()
    R = R0 @ Rotation.from_rotvec(np.outer(np.linspace(-1.2, 1.2, 9), u)).as_matrix()
    T = np.zeros((9, 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = PIVOT - R @ TIP
    T[:, 3, 3] = 1
    with pytest.raises(GeometryError, match="cannot be observed") as exc:
        solve_tcp(T)
    msg = str(exc.value)
    named = np.array([float(v) for v in msg.split("direction (")[1].split(")")[0].split(",")])
    assert abs(abs(named @ u) - 1.0) < 1e-3  # it names the common rotation axis
    assert "\n" not in msg


def test_one_orientation_refused_as_such(rng, touches):
    # every pose with the same orientation: nothing about the tip is observable, and the
    # message must not pretend there was a rotation axis
    T = np.repeat(touches(rng, 1), 5, axis=0)
    T[:, :3, 3] += rng.normal(0, 1e-3, (5, 3))
    with pytest.raises(GeometryError, match="same orientation"):
        solve_tcp(T)


def test_absurd_positions_refused(rng, touches):
    T = touches(rng, 6)
    T[3, :3, 3] = [1e300, 0.0, 0.0]  # 1e303 mm: overflowed before, now a one-line refusal
    with pytest.raises(GeometryError, match="row 3: flange position .* not a robot pose"):
        solve_tcp(T)


def test_tip_at_the_flange_is_flagged(rng, touches, TIP):
    # positions in metres read as mm: every length is 1000 times too small, the fit is exact
    # (the problem is linear) and only the implausible tip gives it away
    T = touches(rng, 12, sigma=0.03e-3)
    T[:, :3, 3] *= 1e-3
    res = solve_tcp(T)
    assert np.allclose(res.tcp, TIP * 1e-3, atol=1e-7)
    assert any("from the flange origin" in w and "x_m" in w for w in res.warnings)
    assert res.verdict().startswith("poor") and "check units" in res.verdict()
    assert not any("flange origin" in w for w in solve_tcp(touches(rng, 12)).warnings)


def test_good_verdict_on_few_poses_says_so(rng, touches):
    res = solve_tcp(touches(rng, 4, sigma=0.005e-3, tilt=0.8))
    assert res.verdict().startswith("good") and "only 4 poses" in res.verdict()


def test_small_spread_refused_unless_forced(rng, touches, TIP):
    T = touches(rng, 10, tilt=0.04, sigma=1e-6)
    spread = max_rotation_between(T[:, :3, :3])
    assert spread < math.radians(15)
    with pytest.raises(GeometryError, match="accept the narrow spread deliberately") as exc:
        solve_tcp(T)
    assert exc.value.remedy == "force" and "--" not in str(exc.value)  # the CLI names the flag
    res = solve_tcp(T, force=True)
    assert any("spread" in w for w in res.warnings)
    assert np.allclose(res.tcp, TIP, atol=1e-3)


def test_few_poses_and_large_sigma_warn(rng, touches):
    res = solve_tcp(touches(rng, 4, sigma=0.2e-3))
    assert any("only 4 poses" in w for w in res.warnings)
    assert any("over 0.1 mm" in w for w in res.warnings)
    assert res.verdict().startswith("poor")


def test_near_one_axis_set_is_poor_with_advice(TIP, PIVOT):
    rng = np.random.default_rng(5)
    u = np.array([0, 0, 1.0])
    R0 = Rotation.from_euler("X", 180, degrees=True)
    spins = Rotation.from_rotvec(np.outer(np.linspace(-1.5, 1.5, 12), u))
    wobble = Rotation.from_rotvec(rng.normal(0, 0.01, (12, 3)))
    R = (R0 * spins * wobble).as_matrix()
    T = np.zeros((12, 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = PIVOT + rng.normal(0, 0.03e-3, (12, 3)) - R @ TIP
    T[:, 3, 3] = 1
    res = solve_tcp(T)
    assert res.condition > 10
    v = res.verdict()
    assert v.startswith("poor") and "rotations mostly about flange axis" in v
    assert ", 1.000), add tilted poses" in v
    assert abs(res.principal_directions[2, 0]) > 0.99  # worst direction is flange z


def test_max_rotation_between_brute_force(rng):
    R = Rotation.from_rotvec(rng.normal(0, 0.5, (30, 3))).as_matrix()
    brute = max(
        Rotation.from_matrix(R[i].T @ R[j]).magnitude() for i in range(30) for j in range(30)
    )
    assert max_rotation_between(R) == pytest.approx(brute, abs=1e-7)
    big = Rotation.from_rotvec(rng.normal(0, 0.3, (5000, 3))).as_matrix()
    approx = max_rotation_between(big)
    # the exact figure over all 5000² pairs, in chunks: trace(R_iᵀR_j) is a flattened dot
    F = big.reshape(-1, 9)
    tr = min(float((F[i : i + 500] @ F.T).min()) for i in range(0, 5000, 500))
    exact = math.acos((max(tr, -1.0) - 1.0) / 2.0)
    assert 0.95 * exact <= approx <= exact + 1e-9  # a lower bound, and a close one


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_robust_with_a_third_bad(seed, touches, TIP):
    rng = np.random.default_rng(100 + seed)
    bad = rng.choice(12, 4, replace=False)
    T = touches(rng, 12, sigma=0.03e-3, bad=bad)
    clean = np.setdiff1d(np.arange(12), bad)
    ref = solve_tcp(T[clean])
    plain = solve_tcp(T)
    rob = solve_tcp(T, robust=True)
    assert np.linalg.norm(rob.tcp - ref.tcp) < 0.05e-3
    assert np.linalg.norm(rob.tcp - TIP) < 0.3e-3
    assert np.array_equal(np.sort(rob.outliers), np.sort(bad))
    assert rob.n_used == 8
    # default: flag the same rows, keep them in the answer
    assert np.array_equal(np.sort(plain.outliers), np.sort(bad))
    assert plain.n_used == 12 and np.linalg.norm(plain.tcp - TIP) > np.linalg.norm(rob.tcp - TIP)


def test_robust_large_set_a_third_bad(touches, TIP):
    rng = np.random.default_rng(11)
    n = 3000
    bad = rng.choice(n, n // 3, replace=False)
    T = touches(rng, n, sigma=0.03e-3, bad=bad, slip=(0.5e-3, 5e-3))
    rob = solve_tcp(T, robust=True)
    assert np.linalg.norm(rob.tcp - TIP) < 0.01e-3
    assert len(np.setxor1d(rob.outliers, bad)) <= 0.01 * n


def test_robust_rarely_rejects_clean_poses(touches):
    rng = np.random.default_rng(12)
    rejected = 0
    for _ in range(60):
        rejected += len(solve_tcp(touches(rng, 12, sigma=0.03e-3), robust=True).outliers)
    assert rejected / (60 * 12) < 0.02


def test_fixed_threshold(rng, touches):
    T = touches(rng, 12, sigma=0.03e-3, bad=[2, 7], slip=(0.5e-3, 0.6e-3))
    assert set(solve_tcp(T, robust=True, threshold=0.3e-3).outliers) == {2, 7}
    assert len(solve_tcp(T, robust=True, threshold=1e-3).outliers) == 0


def test_covariance_of_pivot_block_consistent(rng, touches):
    res = solve_tcp(touches(rng, 12, sigma=0.03e-3))
    assert np.allclose(res.cov, res.cov.T, atol=1e-22)
    assert np.all(np.linalg.eigvalsh(res.cov) > 0)
    assert np.allclose(res.sigma_tcp, np.sqrt(np.diag(res.cov[:3, :3])))


def test_constants_documented_values():
    # √χ²₃(0.999) and the median of χ₃, checked against scipy
    from scipy.stats import chi, chi2

    assert tcpmod.OUTLIER_K == pytest.approx(math.sqrt(chi2.ppf(0.999, 3)), rel=1e-5)
    assert tcpmod.MEDIAN_CHI3 == pytest.approx(chi.median(3), rel=1e-5)


def test_leverages_are_hat_matrix_block_traces(rng, touches):
    T = touches(rng, 9, sigma=0.03e-3)
    R = T[:, :3, :3]
    A = np.zeros((27, 6))
    for i in range(9):
        A[3 * i : 3 * i + 3, :3] = R[i]
        A[3 * i : 3 * i + 3, 3:] = -np.eye(3)
    C = np.linalg.inv(A.T @ A)
    H = A @ C @ A.T
    blocks = [np.trace(H[3 * i : 3 * i + 3, 3 * i : 3 * i + 3]) for i in range(9)]
    assert np.allclose(tcpmod.leverages(R, C), blocks, atol=1e-12)
    assert sum(blocks) == pytest.approx(6.0)  # trace of the hat matrix = number of unknowns
