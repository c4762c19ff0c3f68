"""The payload model (kinematics.payload) against computations that do not use it.

``gravity_wrench`` is what the fit identifies and what the controller subtracts, so a sign or a
transpose error there would be invisible to tests that only compare the two. Here it is checked
against a rigid body of point masses summed with hand-written cross products, and against the
derivative of the payload's potential energy.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dentical.errors import InputError
from dentical.io.profile import GravitySection
from dentical.kinematics.payload import (
    G0,
    G_BASE,
    GravityParams,
    T_flange_sensor,
    T_flange_sensor_from_section,
    gravity_in_sensor,
    gravity_wrench,
)

SECTION = {"mass_kg": 0.17, "com_mm": [1.8, -2.4, 46.0], "force_bias_N": [0.04, -0.03, 0.06],
           "torque_bias_Nm": [0.002, -0.001, 0.0006]}


def _cross(a, b):
    """a × b, written out."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _point_masses(seed: int):
    """A rigid body of 2–6 point masses (kg) at positions in S (m)."""
    rng = np.random.default_rng(seed)
    k = int(rng.integers(2, 7))
    return rng.uniform(0.005, 0.1, k), rng.uniform(-0.08, 0.08, (k, 3))


def _lumped(masses, points, force_bias=(0.0, 0.0, 0.0), torque_bias=(0.0, 0.0, 0.0),
            gravity_base=G_BASE) -> GravityParams:
    M = float(np.sum(masses))
    com = tuple(float(x) for x in (masses[:, None] * points).sum(axis=0) / M)
    return GravityParams(M, com, force_bias, torque_bias, tuple(gravity_base))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), tilted=st.booleans())
def test_wrench_of_point_masses(seed, tilted):
    """Weight of each point mass, summed with explicit cross products about the sensor origin."""
    masses, points = _point_masses(seed)
    rng = np.random.default_rng(seed + 1)
    R = Rotation.random(random_state=seed).as_matrix()
    g_B = np.array(G_BASE)
    if tilted:
        g_B = Rotation.from_rotvec(rng.normal(0, 0.05, 3)).as_matrix() @ g_B
    f0, t0 = tuple(rng.normal(0, 0.05, 3)), tuple(rng.normal(0, 0.005, 3))
    # gravity in S: component j is the projection of g_B on the j-th sensor axis (column j of R)
    g_S = [sum(R[i][j] * g_B[i] for i in range(3)) for j in range(3)]
    force, torque = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    for m, r in zip(masses, points):
        w = [m * g for g in g_S]
        force = [a + b for a, b in zip(force, w)]
        torque = [a + b for a, b in zip(torque, _cross(r, w))]
    expected = [*(f + b for f, b in zip(force, f0)), *(t + b for t, b in zip(torque, t0))]
    got = gravity_wrench(R, _lumped(masses, points, f0, t0, g_B))
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13)


@pytest.mark.parametrize("seed", range(5))
def test_wrench_is_minus_the_gradient_of_potential_energy(seed):
    """f·δp + τ·δθ = −δV for a small displacement δp and rotation δθ of the body, both in S."""
    masses, points = _point_masses(seed)
    p = _lumped(masses, points)
    R = Rotation.random(random_state=100 + seed).as_matrix()
    g_B = np.array(G_BASE)

    def potential(dp, dtheta):
        # the body moved by dp along, and turned by dtheta about, the sensor's own axes
        R_turned = R @ Rotation.from_rotvec(dtheta).as_matrix()
        return -sum(m * float(g_B @ (R @ dp + R_turned @ r)) for m, r in zip(masses, points))

    h, zero = 1e-6, np.zeros(3)
    grad_p = [(potential(h * e, zero) - potential(-h * e, zero)) / (2 * h) for e in np.eye(3)]
    grad_t = [(potential(zero, h * e) - potential(zero, -h * e)) / (2 * h) for e in np.eye(3)]
    w = gravity_wrench(R, p)
    np.testing.assert_allclose(w[:3], -np.array(grad_p), atol=1e-8)
    np.testing.assert_allclose(w[3:], -np.array(grad_t), atol=1e-9)


def test_gravity_in_sensor_is_the_transposed_rotation():
    R = Rotation.from_euler("XYZ", [30, -50, 70], degrees=True).as_matrix()
    g_B = (0.3, -0.2, -9.7)
    np.testing.assert_allclose(gravity_in_sensor(R, g_B), R.T @ np.array(g_B), atol=1e-14)
    # hanging tool: the sensor z axis down along −z of the base sees gravity along +z
    R_hang = Rotation.from_euler("x", 180, degrees=True).as_matrix()
    np.testing.assert_allclose(gravity_in_sensor(R_hang), [0, 0, G0], atol=1e-14)
    np.testing.assert_allclose(gravity_in_sensor(R, (0.0, 0.0, 0.0)), 0.0)


def test_batch_over_leading_axes():
    R = Rotation.random(12, random_state=2).as_matrix().reshape(3, 4, 3, 3)
    p = GravityParams(0.2, (0.01, 0.0, 0.05), (0.1, 0.0, 0.0), (0.0, 0.01, 0.0))
    W = gravity_wrench(R, p)
    assert W.shape == (3, 4, 6)
    np.testing.assert_allclose(W[2, 1], gravity_wrench(R[2, 1], p), atol=1e-15)


def test_sensor_mount_is_position_in_mm_and_mobile_xyz_in_deg():
    mount = (10.0, -20.0, 12.0, 15.0, -30.0, 45.0)
    T = T_flange_sensor(mount)
    np.testing.assert_allclose(T[:3, 3], [0.010, -0.020, 0.012], atol=1e-15)
    R = Rotation.from_euler("XYZ", mount[3:], degrees=True).as_matrix()  # intrinsic = mobile
    np.testing.assert_allclose(T[:3, :3], R, atol=1e-14)
    np.testing.assert_allclose(T[3], [0, 0, 0, 1])


@pytest.mark.parametrize("mount, match", [
    ((1e308, 0, 0, 0, 0, 0), "x = 1e[+]308 mm is not a plausible mount"),
    ((0, 0, 0, 0, float("nan"), 0), "beta = nan deg"),
    ((0, 0, 12), "expected 6 numbers"),
])
def test_implausible_sensor_mounts_are_refused(mount, match):
    with pytest.raises(InputError, match=match):
        T_flange_sensor(mount)
    with pytest.raises(InputError, match=r"p.toml: \[gravity\].sensor_mount: value 3"):
        section({"sensor_mount": [0, 0, 1e12, 0, 0, 0]})


# --- the [gravity] profile section ------------------------------------------------------------


def section(change=None):
    """A ``[gravity]`` section as the profile owner validates it (file units in, SI out)."""
    table = {k: v for k, v in {**SECTION, **(change or {})}.items() if v is not None}
    return GravitySection.from_toml(table, "p.toml: [gravity]")


def test_params_from_profile_section():
    p = GravityParams.from_section(section())
    assert p.mass == 0.17
    np.testing.assert_allclose(p.com, [0.0018, -0.0024, 0.046])
    np.testing.assert_allclose(p.torque_bias, [0.002, -0.001, 0.0006])
    assert p.gravity_base == (0.0, 0.0, -9.80665)
    p = GravityParams.from_section(section({"gravity_direction_base": [0.0, 0.01, -1.0]}))
    np.testing.assert_allclose(np.linalg.norm(p.gravity_base), 9.80665)
    assert p.gravity_base[1] > 0 and p.gravity_base[2] < 0


def test_sensor_mount_from_profile():
    T = T_flange_sensor_from_section(section({"sensor_mount": [0, 0, 12, 0, 0, 90]}))
    np.testing.assert_allclose(T[:3, 3], [0, 0, 0.012])
    np.testing.assert_allclose(T[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(T_flange_sensor_from_section(section()), np.eye(4))
    # the same transform as a mount typed on the command line
    np.testing.assert_allclose(T_flange_sensor_from_section(section({"sensor_mount": [1, 2, 3, 10, 20, 30]})),
                               T_flange_sensor([1, 2, 3, 10, 20, 30]), atol=1e-15)


@pytest.mark.parametrize("change, message", [
    ({"mass_kg": None}, "has no mass_kg (a number (kg))"),
    ({"mass_kg": 0.0}, "mass_kg = 0 is not positive; identify the payload again"),
    ({"mass_kg": -0.1}, "not positive"),
    ({"mass_kg": "heavy"}, "mass_kg must be a number (kg), got the text 'heavy'"),
    ({"com_mm": [1, 2]}, "com_mm must be 3 numbers (mm), got 2"),
    ({"com_mm": [1, "x", 3]}, "com_mm must be 3 numbers (mm), got a list with non-numbers"),
    ({"com_mm": 3}, "com_mm must be 3 numbers (mm), got 3"),
    ({"torque_bias_Nm": [0, 0, float("nan")]}, "torque_bias_Nm must be 3 numbers (N·m), got nan"),
    ({"gravity_direction_base": [0, 0, 0]}, "zero vector"),
    ({"sensor_mount": [0, 0, 12]}, "sensor_mount must be 6 numbers (mm, deg), got 3"),
])
def test_profile_sections_are_refused_in_library_terms(change, message):
    """A refusal names the file and key, says what is wrong, and names no CLI command or flag."""
    with pytest.raises(InputError) as e:
        section(change)
    msg = str(e.value)
    assert msg.startswith("p.toml: [gravity]") and message in msg, msg
    assert "dentical" not in msg and "gravity-fit" not in msg and "--" not in msg, msg
