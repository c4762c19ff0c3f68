"""The operator's hand (dentical.sim.hand): spring-damper toward a moving target.

docs/simulation.md#operators-hand.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dentical.errors import InputError
from dentical.sim.hand import HandParams, SimHand

ORIGIN = (0.19, 0.0, 0.31)


def test_force_law(rng):
    p = HandParams(stiffness=400.0, damping=15.0, max_force=200.0)
    h = SimHand(p, np.random.default_rng(1), origin=ORIGIN)
    for _ in range(50):
        t = float(rng.uniform(0, 30))
        pt, vt = (np.array(x) for x in h.target(t))
        x = pt + rng.normal(scale=0.01, size=3)
        v = vt + rng.normal(scale=0.05, size=3)
        f, tau = h.wrench_base(t, x, v)
        np.testing.assert_allclose(f, 400.0 * (pt - x) + 15.0 * (vt - v), rtol=1e-12, atol=1e-12)
        assert tau == (0.0, 0.0, 0.0)


def test_zero_force_at_the_target():
    h = SimHand(rng=np.random.default_rng(2), origin=ORIGIN)
    for t in (0.0, 0.5, 3.0, 17.3):
        pt, vt = h.target(t)
        assert h.wrench_base(t, pt, vt) == ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def test_saturation_keeps_the_direction():
    h = SimHand(HandParams(max_force=10.0), origin=ORIGIN)
    pt, _ = h.target(0.0)
    x = np.array(pt) - [0.2, -0.1, 0.05]  # 20 cm away: 300 N/m would ask for ~70 N
    f = np.array(h.wrench_base(0.0, x, (0.0, 0.0, 0.0))[0])
    assert np.linalg.norm(f) == pytest.approx(10.0, rel=1e-12)
    u = (np.array(pt) - x) / np.linalg.norm(np.array(pt) - x)
    np.testing.assert_allclose(f / 10.0, u, atol=1e-12)


def test_default_target_is_a_slow_figure_around_the_start():
    p = HandParams()
    h = SimHand(p, np.random.default_rng(3), origin=ORIGIN)
    # starts at the origin, at rest
    pt0, vt0 = h.target(0.0)
    np.testing.assert_allclose(pt0, ORIGIN, atol=1e-15)
    np.testing.assert_allclose(vt0, 0.0, atol=1e-15)
    t = np.linspace(0, 60, 6001)
    P = np.array([h.target(x)[0] for x in t]) - ORIGIN
    V = np.array([h.target(x)[1] for x in t])
    assert np.all(np.abs(P) <= np.array(p.amplitude) + 1e-15)
    assert np.all(np.abs(P).max(axis=0) > 0.95 * np.array(p.amplitude))
    # 10–30 mm at 0.1–0.3 Hz (docs/simulation.md#operators-hand's dragging is slow)
    assert all(0.010 <= a <= 0.030 for a in p.amplitude[:2]) and all(0.1 <= f <= 0.3 for f in p.frequency)
    # the velocity is the derivative of the position (fade-in included; the smooth step's
    # acceleration jumps where the fade-in ends, which a central difference does not resolve)
    ok = np.abs(t - p.fade_in) > 0.015
    ok[[0, -1]] = False
    np.testing.assert_allclose(np.gradient(P, t, axis=0)[ok], V[ok], atol=2e-5)


def test_phases_come_from_the_generator():
    a = SimHand(rng=np.random.default_rng(5)).phases
    assert a == SimHand(rng=np.random.default_rng(5)).phases
    assert a != SimHand(rng=np.random.default_rng(6)).phases
    assert SimHand().phases == (0.0, 0.0, 0.0)


def test_a_custom_trajectory_and_letting_go():
    def step_target(t):
        return ((0.0, 0.0, 0.01 if t > 1.0 else 0.0), (0.0, 0.0, 0.0))

    h = SimHand(HandParams(stiffness=200.0, damping=5.0), trajectory=step_target)
    assert h.wrench_base(0.5, (0, 0, 0), (0, 0, 0))[0] == (0.0, 0.0, 0.0)
    assert h.wrench_base(1.5, (0, 0, 0), (0, 0, 0.001))[0] == pytest.approx((0.0, 0.0, 2.0 - 0.005))
    h.held = False
    assert h.wrench_base(1.5, (0, 0, 0), (0, 0, 0)) == ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def test_rotational_spring_turns_the_tool_back_and_saturates():
    R0 = Rotation.from_euler("XYZ", [0, 90, 0], degrees=True).as_matrix()
    h = SimHand(HandParams(rot_stiffness=0.2, max_torque=0.05), orientation=R0)
    dR = Rotation.from_rotvec([0.0, 0.05, 0.1]).as_matrix()  # the tool turned away, base axes
    _, tau = h.wrench_base(0.0, (0, 0, 0), (0, 0, 0), dR @ R0)
    np.testing.assert_allclose(tau, -0.2 * np.array([0.0, 0.05, 0.1]), atol=1e-12)
    _, tau = h.wrench_base(0.0, (0, 0, 0), (0, 0, 0), Rotation.from_rotvec([2.0, 0, 0]).as_matrix() @ R0)
    np.testing.assert_allclose(tau, [-0.05, 0.0, 0.0], atol=1e-12)
    # the first orientation seen is the target when none is given
    h2 = SimHand(HandParams(rot_stiffness=0.2))
    assert h2.wrench_base(0.0, (0, 0, 0), (0, 0, 0), R0)[1] == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)
    _, tau = h2.wrench_base(0.1, (0, 0, 0), (0, 0, 0), Rotation.from_rotvec([0, 0, 0.1]).as_matrix() @ R0)
    np.testing.assert_allclose(tau, [0.0, 0.0, -0.02], atol=1e-12)


def test_parameters_are_validated():
    for kw, name in [({"stiffness": -1.0}, "stiffness"), ({"damping": math.nan}, "damping"),
                     ({"max_force": 0.0}, "max_force"), ({"amplitude": (0.01, 0.01)}, "amplitude"),
                     ({"frequency": (0.1, 0.2, -0.3)}, "frequency"), ({"fade_in": -1.0}, "fade_in")]:
        with pytest.raises(InputError, match=name):
            HandParams(**kw)
    with pytest.raises(InputError, match="origin"):
        SimHand(origin=(math.inf, 0.0, 0.0))
