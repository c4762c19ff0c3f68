"""Runtime wrench compensation and the move to the tool tip."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dentical.control.wrench import (
    GravityParams,
    WrenchCompensator,
    compensate_wrench,
    gravity_wrench,
    wrench_sensor_to_tool,
)
from dentical.kinematics.rotations import invert_transform, skew
from tests.gravity.conftest import TRUE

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
    """Power is frame-invariant: the wrench at T is Ad(T_ST)ᵀ applied to the wrench at S."""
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
def test_compensation_removes_exactly_weight_and_bias(seed, contact):
    R = Rotation.random(random_state=seed).as_matrix()
    c = np.asarray(contact)
    measured = gravity_wrench(R, TRUE) + c
    np.testing.assert_allclose(compensate_wrench(R, measured, TRUE), c, atol=1e-12)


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


def test_batch_over_leading_axes(rng):
    R = Rotation.random(50, random_state=3).as_matrix()
    W = rng.normal(size=(50, 6))
    T = _T(5)
    out = wrench_sensor_to_tool(compensate_wrench(R, W, TRUE), T)
    for i in (0, 17, 49):
        np.testing.assert_allclose(
            out[i], wrench_sensor_to_tool(compensate_wrench(R[i], W[i], TRUE), T), atol=1e-14
        )


def test_params_from_profile_section():
    sec = {"mass_kg": 0.17, "com_mm": [1.8, -2.4, 46.0], "force_bias_N": [0.04, -0.03, 0.06],
           "torque_bias_Nm": [0.002, -0.001, 0.0006]}
    p = GravityParams.from_profile(sec)
    assert p.mass == 0.17
    np.testing.assert_allclose(p.com, [0.0018, -0.0024, 0.046])
    assert p.gravity_base == (0.0, 0.0, -9.80665)
    import pytest

    from dentical.errors import InputError

    with pytest.raises(InputError, match="no mass_kg"):
        GravityParams.from_profile({})
    with pytest.raises(InputError, match="com_mm must be a list of 3"):
        GravityParams.from_profile({**sec, "com_mm": [1, 2]})


def test_sensor_mount_from_profile():
    from dentical.control.wrench import T_flange_sensor_from_profile

    T = T_flange_sensor_from_profile({"sensor_mount": [0, 0, 12, 0, 0, 90]})
    np.testing.assert_allclose(T[:3, 3], [0, 0, 0.012])
    np.testing.assert_allclose(T[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(T_flange_sensor_from_profile({}), np.eye(4))


def test_params_from_profile_refuses_nonsense():
    import pytest

    from dentical.control.wrench import T_flange_sensor_from_profile
    from dentical.errors import InputError

    sec = {"mass_kg": 0.17, "com_mm": [1.8, -2.4, 46.0], "force_bias_N": [0.04, -0.03, 0.06],
           "torque_bias_Nm": [0.002, -0.001, 0.0006]}
    for bad, match in (
        ({"mass_kg": -0.1}, "not positive"),
        ({"mass_kg": "heavy"}, "mass_kg must be a number"),
        ({"com_mm": [1, "x", 3]}, "com_mm must be a list of 3"),
        ({"torque_bias_Nm": [0, 0, float("nan")]}, "torque_bias_Nm must be"),
        ({"gravity_direction_base": [0, 0, 0]}, "zero vector"),
    ):
        with pytest.raises(InputError, match=match):
            GravityParams.from_profile({**sec, **bad})
    with pytest.raises(InputError, match="sensor_mount must be a list of 6"):
        T_flange_sensor_from_profile({"sensor_mount": [0, 0, 12]})
    p = GravityParams.from_profile({**sec, "gravity_direction_base": [0.0, 0.01, -1.0]})
    np.testing.assert_allclose(np.linalg.norm(p.gravity_base), 9.80665)
