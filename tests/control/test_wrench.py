"""Runtime wrench compensation (control.wrench) and the move to the tool tip."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dentical.control.wrench import (
    T_sensor_tool,
    WrenchCompensator,
    compensate_wrench,
    wrench_sensor_to_tool,
)
from dentical.kinematics.payload import GravityParams, gravity_wrench
from dentical.kinematics.rotations import invert_transform, skew

floats = st.floats(-1.0, 1.0)
vec3 = st.tuples(floats, floats, floats)
seeds = st.integers(0, 2**31 - 1)


def _T(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    T[:3, 3] = rng.uniform(-0.2, 0.2, 3)
    return T


def adjoint(T: np.ndarray) -> np.ndarray:
    """Twist adjoint of T in (v, ω) order: V_a = Ad(T_ab)·V_b. Independent of wrench.py."""
    R, p = T[:3, :3], T[:3, 3]
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = R
    Ad[:3, 3:] = skew(p) @ R
    Ad[3:, 3:] = R
    return Ad


@settings(max_examples=40, deadline=None)
@given(seed=seeds)
def test_tool_wrench_is_the_adjoint_dual(seed):
    """Power is frame-invariant: the wrench at T is Ad(T_sensor_tool)ᵀ applied to the wrench at S."""
    T = _T(seed)
    rng = np.random.default_rng(seed + 1)
    w_S = rng.normal(size=6)
    w_T = wrench_sensor_to_tool(w_S, T)
    np.testing.assert_allclose(w_T, adjoint(T).T @ w_S, atol=1e-12)
    twist_T = rng.normal(size=6)
    np.testing.assert_allclose(w_S @ (adjoint(T) @ twist_T), w_T @ twist_T, atol=1e-12)
    # round trip through the inverse transform
    np.testing.assert_allclose(wrench_sensor_to_tool(w_T, invert_transform(T)), w_S, atol=1e-12)


def test_force_through_the_tip_has_no_moment_there():
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("XYZ", [10, 20, 30], degrees=True).as_matrix()
    T[:3, 3] = [0.01, -0.02, 0.12]
    f = np.array([0.3, -0.1, 1.0])
    w_S = np.concatenate([f, np.cross(T[:3, 3], f)])  # that force, applied at the tip
    w_T = wrench_sensor_to_tool(w_S, T)
    np.testing.assert_allclose(w_T[3:], 0, atol=1e-15)
    np.testing.assert_allclose(w_T[:3], T[:3, :3].T @ f, atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(seed=seeds, contact=st.tuples(*[floats] * 6))
def test_compensation_removes_exactly_weight_and_bias(payload, seed, contact):
    R = Rotation.random(random_state=seed).as_matrix()
    c = np.asarray(contact)
    measured = gravity_wrench(R, payload) + c
    np.testing.assert_allclose(compensate_wrench(R, measured, payload), c, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(seed=seeds, m=st.floats(0.01, 2.0), com=vec3, f0=vec3, t0=vec3)
def test_per_tick_matches_batch(seed, m, com, f0, t0):
    p = GravityParams(m, tuple(0.1 * np.asarray(com)), f0, tuple(0.01 * np.asarray(t0)))
    R = Rotation.random(random_state=seed).as_matrix()
    T = _T(seed + 2)
    w = np.random.default_rng(seed).normal(size=6)
    comp = WrenchCompensator(p, T)
    batch_S = compensate_wrench(R, w, p)
    batch_T = wrench_sensor_to_tool(batch_S, T)
    for form in (R, R.tolist(), R.ravel().tolist()):
        np.testing.assert_allclose(comp.sensor_wrench(form, w), batch_S, atol=1e-12)
        np.testing.assert_allclose(comp.tool_wrench(form, w), batch_T, atol=1e-12)


def test_batch_over_leading_axes(rng, payload):
    R = Rotation.random(50, random_state=3).as_matrix()
    W = rng.normal(size=(50, 6))
    T = _T(5)
    out = wrench_sensor_to_tool(compensate_wrench(R, W, payload), T)
    for i in (0, 17, 49):
        np.testing.assert_allclose(
            out[i], wrench_sensor_to_tool(compensate_wrench(R[i], W[i], payload), T), atol=1e-14
        )


def test_sensor_tool_composes_with_the_mount():
    """``T_flange_sensor · T_sensor_tool = T_flange_tool``: the tool frame seen from S."""
    T_FS, T_FT = _T(11), _T(12)
    T = T_sensor_tool(T_FS, T_FT)
    np.testing.assert_allclose(T_FS @ T, T_FT, atol=1e-14)
    np.testing.assert_allclose(T[3], [0, 0, 0, 1])


def test_compensator_keyword_and_identity_tool(payload):
    """Without a tool frame the tip is the sensor origin; the keyword names the transform."""
    R = Rotation.random(random_state=4).as_matrix()
    w = tuple(np.random.default_rng(4).normal(size=6))
    a = WrenchCompensator(payload)
    b = WrenchCompensator(payload, T_sensor_tool=np.eye(4))
    np.testing.assert_allclose(a.tool_wrench(R, w), a.sensor_wrench(R, w), atol=1e-15)
    np.testing.assert_allclose(b.tool_wrench(R, w), a.tool_wrench(R, w), atol=1e-15)
