"""Insertion axis: angles for every direction, covariance propagation, line fit, refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from dentical.calibration.axis import (
    angle_jacobian,
    angles_from_direction,
    axis_from_tips,
    fit_axis_line,
)
from dentical.errors import GeometryError, InputError
from dentical.kinematics.rotations import matrix_from_euler_xyz

TIP = np.array([79.9, 0.1, 77.9]) * 1e-3


def _z_of(alpha, beta, gamma=0.0):
    return matrix_from_euler_xyz(np.array([alpha, beta, gamma]))[:, 2]


unit_vectors = st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(
    lambda v: np.linalg.norm(v) > 1e-3
)


@settings(max_examples=80)
@given(v=unit_vectors, gamma=st.floats(-math.pi, math.pi))
def test_angles_map_tool_z_onto_direction(v, gamma):
    d = np.array(v) / np.linalg.norm(v)
    a, b = angles_from_direction(d)
    assert -math.pi / 2 <= b <= math.pi / 2 and -math.pi < a <= math.pi
    assert np.allclose(_z_of(a, b, gamma), d, atol=1e-12)  # γ spins about the axis only


@pytest.mark.parametrize(
    "d, alpha_deg, beta_deg",
    [
        ((0, 0, 1), 0, 0),
        ((0, 0, -1), 180, 0),  # straight back
        ((0.3, 0, -0.9), 180, None),  # ty = 0 with tz < 0: thesis eq 3.25 gives the wrong sign
        ((1, 0, 0), 0, 90),  # along flange x
        ((-1, 0, 0), 0, -90),
        ((0, 1, 0), -90, 0),
        ((0, -1, 0), 90, 0),
    ],
)
def test_special_directions(d, alpha_deg, beta_deg):
    d = np.array(d, float) / np.linalg.norm(d)
    a, b = angles_from_direction(d)
    assert math.degrees(a) == pytest.approx(alpha_deg, abs=1e-9)
    if beta_deg is not None:
        assert math.degrees(b) == pytest.approx(beta_deg, abs=1e-9)
    assert np.allclose(_z_of(a, b), d, atol=1e-12)


@settings(max_examples=40)
@given(v=unit_vectors, dl=st.floats(2e-3, 20e-3), which=st.sampled_from(["long", "short"]))
@example(v=[0.3, 0.0, -0.9], dl=4e-3, which="long")  # ty = 0 with tz < 0
@example(v=[0.0, 0.0, -1.0], dl=4e-3, which="long")  # straight back
@example(v=[1.0, 0.0, 0.0], dl=4e-3, which="short")  # along flange x
@example(v=[-1.0, 0.0, 0.0], dl=4e-3, which="long")
def test_axis_from_tips_recovers_direction(v, dl, which):
    d = np.array(v) / np.linalg.norm(v)
    short = TIP - dl * d
    res = axis_from_tips(TIP, short, tip=which, gamma=0.1)
    assert np.allclose(res.direction, d, atol=1e-12)
    assert np.allclose(_z_of(res.alpha, res.beta), d, atol=1e-12)
    assert np.allclose(res.tcp, TIP if which == "long" else short)
    assert res.gamma == 0.1 and res.sigma is None
    assert np.allclose(res.settrf, [*res.tcp, res.alpha, res.beta, 0.1])
    assert res.separation == pytest.approx(dl)


def test_identical_or_near_tips_refused():
    with pytest.raises(GeometryError, match="apart"):
        axis_from_tips(TIP, TIP)
    with pytest.raises(GeometryError, match="apart"):
        axis_from_tips(TIP, TIP + [0.0003, 0, 0])
    # far enough apart but too uncertain
    C = np.eye(3) * (0.5e-3) ** 2
    with pytest.raises(GeometryError, match="1σ axis angle"):
        axis_from_tips(TIP, TIP - [0, 0, 2e-3], cov_long=C, cov_short=C)


def test_near_flange_x_warns():
    res = axis_from_tips(TIP, TIP - 5e-3 * np.array([0.995, 0.05, 0.0866]))
    assert any("near ±90°" in w for w in res.warnings)
    res = axis_from_tips(TIP, TIP - 5e-3 * np.array([0.05, 0.0, 1.0]))
    assert not res.warnings


def test_sigma_matches_monte_carlo():
    rng = np.random.default_rng(4)
    d = _z_of(math.radians(3), math.radians(-4))
    short = TIP - 4e-3 * d
    CL = np.diag([0.02, 0.015, 0.025]) ** 2 * 1e-6
    CS = np.diag([0.018, 0.02, 0.02]) ** 2 * 1e-6
    pred = axis_from_tips(TIP, short, cov_long=CL, cov_short=CS)
    dirs, ab = [], []
    for _ in range(4000):
        L = TIP + rng.multivariate_normal(np.zeros(3), CL)
        S = short + rng.multivariate_normal(np.zeros(3), CS)
        r = axis_from_tips(L, S)
        dirs.append(r.direction)
        ab.append((r.alpha, r.beta))
    mc = np.cov(np.array(dirs).T)
    w_pred = np.linalg.eigvalsh(pred.cov_direction)[-2:]
    w_mc = np.linalg.eigvalsh(mc)[-2:]
    assert np.allclose(np.sqrt(w_mc), np.sqrt(w_pred), rtol=0.2)
    assert pred.sigma == pytest.approx(math.sqrt(w_mc[-1]), rel=0.2)
    sa, sb = np.std(np.array(ab), axis=0)
    assert pred.sigma_alpha == pytest.approx(sa, rel=0.2)
    assert pred.sigma_beta == pytest.approx(sb, rel=0.2)
    # docs/calibration.md#precision-against-the-length-difference: about √2·σ_lateral/ΔL per axis
    assert pred.sigma == pytest.approx(math.sqrt(2) * 0.02e-3 / 4e-3, rel=0.35)


def test_angle_jacobian_finite_difference():
    d = _z_of(0.4, -0.3)
    J = angle_jacobian(d)
    h = 1e-7
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        # the angles depend on the direction only, so perturb along the tangent plane
        t = e - (e @ d) * d
        dp = (t + d) / np.linalg.norm(t + d)
        dm = (d - t) / np.linalg.norm(d - t)
        num = (np.array(angles_from_direction(dp)) - np.array(angles_from_direction(dm))) / 2
        assert np.allclose(num, J @ t, atol=1e-12)


def test_line_fit_exact_and_consistent_with_pair():
    d = _z_of(math.radians(-2), math.radians(5))
    lengths = np.array([21.0, 25.0, 31.0]) * 1e-3
    tips = TIP + np.outer(lengths - 25e-3, d)
    res = fit_axis_line(tips, lengths)
    assert np.allclose(res.direction, d, atol=1e-12)
    assert res.scale == pytest.approx(1.0)
    assert np.allclose(res.tcp, tips[2])  # "long" = longest file
    assert np.allclose(fit_axis_line(tips, lengths, tip="short").tcp, tips[0])
    assert res.sigma == pytest.approx(0.0, abs=1e-9)  # residual-based: exact points
    C = np.eye(3) * (0.02e-3) ** 2
    pair = axis_from_tips(tips[1], tips[0], cov_long=C, cov_short=C)
    fit2 = fit_axis_line(tips[:2], lengths[:2], covs=np.array([C, C]))
    assert np.allclose(fit2.direction, pair.direction, atol=1e-12)
    assert fit2.sigma == pytest.approx(pair.sigma, rel=1e-9)
    fit3 = fit_axis_line(tips, lengths, covs=np.array([C, C, C]))
    assert fit3.sigma < pair.sigma  # a third, longer file narrows the angle


def test_line_fit_residual_sigma_matches_monte_carlo():
    rng = np.random.default_rng(9)
    d = _z_of(0.05, -0.07)
    lengths = np.array([17.0, 21.0, 25.0, 31.0]) * 1e-3
    base = TIP + np.outer(lengths - 25e-3, d)
    s = 0.02e-3
    dirs, sig = [], []
    for _ in range(1500):
        r = fit_axis_line(base + rng.normal(0, s, base.shape), lengths)
        dirs.append(r.direction)
        sig.append(r.sigma)
    w_mc = np.linalg.eigvalsh(np.cov(np.array(dirs).T))[-1]
    pred = fit_axis_line(base, lengths, covs=np.array([np.eye(3) * s * s] * 4)).sigma
    assert pred == pytest.approx(math.sqrt(w_mc), rel=0.2)
    assert np.sqrt(np.mean(np.square(sig))) == pytest.approx(pred, rel=0.2)


def test_line_fit_wrong_lengths_warn():
    d = _z_of(0, 0)
    lengths = np.array([21.0, 25.0]) * 1e-3
    tips = TIP + np.outer((lengths - 25e-3) * 2.0, d)  # tips twice as far apart as lengths say
    res = fit_axis_line(tips, lengths)
    assert res.scale == pytest.approx(2.0)
    assert any("per mm of file length" in w for w in res.warnings)


def test_swapped_pair_warns():
    d = _z_of(math.radians(3), math.radians(-4))
    short = TIP - 4e-3 * d
    assert not axis_from_tips(TIP, short).warnings
    res = axis_from_tips(short, TIP)  # long and short swapped: the axis points back out
    assert any("swapped" in w for w in res.warnings)
    assert res.direction @ d == pytest.approx(-1.0)
    lengths = np.array([21.0, 25.0]) * 1e-3
    assert any("swapped" in w for w in fit_axis_line(np.array([TIP, short]), lengths).warnings)


def test_absurd_tips_refused_and_metres_hinted():
    with pytest.raises(InputError, match="not a tool tip"):
        axis_from_tips(np.array([1e308, 0, 0]), np.array([-1e308, 0, 0]))
    with pytest.raises(GeometryError, match="given in metres"):
        axis_from_tips(TIP * 1e-3, (TIP - [0, 0, 4e-3]) * 1e-3)
    with pytest.raises(GeometryError, match="do not lie along"):
        # extremes 1 mm apart, but the least-squares slope over the four tips is zero
        dz = np.array([0.0, 0.0, -4 / 3, 1.0])[:, None] * [0, 0, 1e-3]
        fit_axis_line(TIP + dz, np.array([21, 22, 28, 29]) * 1e-3)


def test_line_fit_with_an_exact_tip():
    """A zero covariance cannot weight a fit; the result must equal the pair's propagation."""
    d = _z_of(math.radians(-2), math.radians(5))
    lengths = np.array([21.0, 25.0]) * 1e-3
    tips = TIP + np.outer(lengths - 25e-3, d)
    C = np.eye(3) * (0.02e-3) ** 2
    Z = np.zeros((3, 3))
    pair = axis_from_tips(tips[1], tips[0], cov_long=Z, cov_short=C)
    fit = fit_axis_line(tips, lengths, covs=np.array([C, Z]))
    assert np.allclose(fit.direction, d, atol=1e-12)
    assert fit.sigma == pytest.approx(pair.sigma, rel=1e-9)
    assert fit_axis_line(tips, lengths, covs=np.array([Z, Z])).sigma == 0.0
