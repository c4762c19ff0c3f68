"""The simulated Mini40 (dentical.sim.sensor): payload, bias drift, noise, faults, contact mapping.

docs/simulation.md#forcetorque-sensor; the payload model is dentical.kinematics.payload's.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dentical.control.wrench import wrench_sensor_to_tool
from dentical.errors import InputError
from dentical.kinematics.payload import GravityParams, gravity_wrench
from dentical.sim.sensor import (
    HANDPIECE,
    MINI40_RANGE,
    ContactMapper,
    SensorParams,
    SimForceSensor,
    contact_at_sensor,
)

QUIET = SensorParams(noise_force=0.0, noise_torque=0.0, drift_force=(0.0,) * 3, drift_torque=(0.0,) * 3)


def _T(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    T[:3, 3] = rng.uniform(-0.15, 0.15, 3)
    return T


def test_without_contact_and_noise_the_reading_is_the_payload_model(rng):
    s = SimForceSensor(QUIET, rng)
    tilted = GravityParams(mass=0.2, com=(0.01, 0.0, 0.05), force_bias=(0.1, 0.0, -0.1),
                           gravity_base=(0.3, -0.2, -9.79))
    s2 = SimForceSensor(SensorParams(payload=tilted, noise_force=0.0, noise_torque=0.0,
                                     drift_force=(0.0,) * 3, drift_torque=(0.0,) * 3), rng)
    for k, R in enumerate(Rotation.random(50, random_state=3).as_matrix()):
        np.testing.assert_allclose(s.sample(0.01 * k, R), gravity_wrench(R, HANDPIECE), rtol=0, atol=1e-15)
        np.testing.assert_allclose(s2.sample(0.01 * k, R.reshape(9).tolist()), gravity_wrench(R, tilted),
                                   rtol=0, atol=1e-15)


def test_contact_adds_to_the_payload(rng):
    s = SimForceSensor(QUIET, rng)
    R = Rotation.from_euler("XYZ", [10, -30, 70], degrees=True).as_matrix()
    c = (0.3, -0.2, 1.5, 0.01, -0.02, 0.003)
    np.testing.assert_allclose(s.sample(0.0, R, c), gravity_wrench(R, HANDPIECE) + c, atol=1e-15)


def test_noise_statistics(rng):
    p = SensorParams(drift_force=(0.0,) * 3, drift_torque=(0.0,) * 3)
    s = SimForceSensor(p, rng)
    R = np.eye(3)
    n = 20000
    x = np.array([s.sample(1e-3 * k, R) for k in range(n)]) - gravity_wrench(R, HANDPIECE)
    sigma = np.array([p.noise_force] * 3 + [p.noise_torque] * 3)
    np.testing.assert_allclose(x.std(axis=0), sigma, rtol=0.03)
    assert np.all(np.abs(x.mean(axis=0)) < 4 * sigma / np.sqrt(n))
    corr = np.corrcoef(x.T)
    assert np.max(np.abs(corr - np.eye(6))) < 0.05  # components independent
    lag1 = [np.corrcoef(x[:-1, k], x[1:, k])[0, 1] for k in range(6)]
    assert np.max(np.abs(lag1)) < 0.05  # white
    # the defaults lie in the rig's measured 1–2.5 mN and 0.05–0.08 mN·m
    assert 1e-3 <= p.noise_force <= 2.5e-3 and 0.05e-3 <= p.noise_torque <= 0.08e-3


def test_linear_drift_of_the_bias(rng):
    p = SensorParams(noise_force=0.0, noise_torque=0.0)
    s = SimForceSensor(p, rng)
    R = np.eye(3)
    w0, w1 = np.array(s.sample(0.0, R)), np.array(s.sample(120.0, R))
    # the default drift: 3, −2, 4 mN/min and 0.05, −0.03, 0.02 mN·m/min, over two minutes
    np.testing.assert_allclose(w1 - w0, [0.006, -0.004, 0.008, 0.1e-3, -0.06e-3, 0.04e-3], atol=1e-15)
    np.testing.assert_allclose(s.bias(120.0), np.array(HANDPIECE.force_bias + HANDPIECE.torque_bias)
                               + np.array(p.drift_force + p.drift_torque) * 120.0, atol=1e-15)
    np.testing.assert_allclose(s.expected(120.0, R), w1, atol=1e-15)


def test_random_walk_of_the_bias_grows_with_the_square_root_of_time():
    p = SensorParams(noise_force=0.0, noise_torque=0.0, drift_force=(0.0,) * 3,
                     drift_torque=(0.0,) * 3, walk_force=1e-3, walk_torque=2e-5)
    R = np.eye(3)
    ends = []
    for seed in range(300):
        s = SimForceSensor(p, np.random.default_rng(seed))
        w = None
        for k in range(101):  # 10 s at 10 Hz
            w = s.sample(0.1 * k, R)
        ends.append(np.array(w) - gravity_wrench(R, HANDPIECE))
    sd = np.array(ends).std(axis=0)
    np.testing.assert_allclose(sd, np.array([1e-3] * 3 + [2e-5] * 3) * np.sqrt(10.0), rtol=0.15)


def test_dropout_returns_none_for_a_while_then_resumes(rng):
    s = SimForceSensor(rng=rng)
    R = np.eye(3)
    assert s.sample(0.0, R) is not None
    s.dropout(0.005)
    got = [s.sample(1e-3 * k, R) for k in range(1, 12)]
    assert [g is None for g in got] == [True] * 5 + [False] * 6


def test_spike_affects_exactly_one_sample():
    p = QUIET
    s = SimForceSensor(p, np.random.default_rng(1))
    R = np.eye(3)
    base = np.array(s.sample(0.0, R))
    s.spike(5.0, axis=1)
    w1, w2 = np.array(s.sample(1e-3, R)), np.array(s.sample(2e-3, R))
    np.testing.assert_allclose(w1 - base, [0, 5.0, 0, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(w2, base, atol=1e-15)
    with pytest.raises(InputError, match="axis"):
        s.spike(1.0, axis=6)


def test_saturation_and_quantisation(rng):
    p = SensorParams(noise_force=0.0, noise_torque=0.0, drift_force=(0.0,) * 3,
                     drift_torque=(0.0,) * 3, quantum_force=1e-3, quantum_torque=1e-5)
    s = SimForceSensor(p, rng)
    R = np.eye(3)
    w = np.array(s.sample(0.0, R, (100.0, -50.0, 0.0123456, 3.0, 0.0, 1.23456e-3)))
    assert w[0] == MINI40_RANGE[0] and w[1] == -MINI40_RANGE[1] and w[3] == MINI40_RANGE[3]
    np.testing.assert_allclose(w[2] / 1e-3, np.round(w[2] / 1e-3), atol=1e-9)
    np.testing.assert_allclose(w[5] / 1e-5, np.round(w[5] / 1e-5), atol=1e-9)


def test_same_seed_same_samples_bit_for_bit():
    def run(seed):
        s = SimForceSensor(SensorParams(walk_force=1e-4), np.random.default_rng(seed))
        R = Rotation.random(random_state=5).as_matrix()
        return [s.sample(1e-3 * k, R, (0.1, 0, 0, 0, 0, 0)) for k in range(5000)]

    a, b, c = run(7), run(7), run(8)
    assert a == b
    assert a != c


@pytest.mark.parametrize("seed", range(20))
def test_contact_at_sensor_inverts_wrench_sensor_to_tool(seed):
    T = _T(seed)
    rng = np.random.default_rng(seed + 100)
    f_T, tau_T = rng.normal(size=3), rng.normal(size=3) * 0.01
    w_S = contact_at_sensor(f_T, T, tau_T)
    np.testing.assert_allclose(wrench_sensor_to_tool(w_S, T), np.r_[f_T, tau_T], atol=1e-14)
    # and the other way round
    w = rng.normal(size=6)
    back = contact_at_sensor(wrench_sensor_to_tool(w, T)[:3], T, wrench_sensor_to_tool(w, T)[3:])
    np.testing.assert_allclose(back, w, atol=1e-14)
    # a force through the tip alone: its moment at the sensor is the lever arm's
    np.testing.assert_allclose(contact_at_sensor(f_T, T)[3:], np.cross(T[:3, 3], T[:3, :3] @ f_T), atol=1e-15)


def test_contact_at_sensor_is_vectorised():
    Ts = np.stack([_T(s) for s in range(4)])
    f = np.random.default_rng(0).normal(size=(4, 3))
    w = contact_at_sensor(f, Ts)
    assert w.shape == (4, 6)
    np.testing.assert_allclose(w[2], contact_at_sensor(f[2], Ts[2]), atol=1e-15)


def test_contact_mapper_matches_contact_at_sensor():
    T = _T(3)
    m = ContactMapper(T)
    rng = np.random.default_rng(1)
    f, tau = rng.normal(size=3), rng.normal(size=3) * 0.01
    np.testing.assert_allclose(m.tool(f.tolist(), tau.tolist()), contact_at_sensor(f, T, tau), atol=1e-15)
    np.testing.assert_allclose(m.tool(f.tolist()), contact_at_sensor(f, T), atol=1e-15)
    R_BT = Rotation.random(random_state=2).as_matrix()
    f_B, tau_B = R_BT @ f, R_BT @ tau
    for R in (R_BT, R_BT.tolist(), R_BT.reshape(9).tolist()):
        np.testing.assert_allclose(m.base(R, f_B.tolist(), tau_B.tolist()),
                                   contact_at_sensor(f, T, tau), atol=1e-14)
    with pytest.raises(InputError, match="T_sensor_tool"):
        ContactMapper(np.eye(3))


def test_parameters_are_validated():
    for kw, name in [({"noise_force": -1.0}, "noise_force"), ({"noise_torque": 1.0}, "noise_torque"),
                     ({"drift_force": (0.0, 0.0)}, "drift_force"), ({"walk_force": -1.0}, "walk_force"),
                     ({"full_scale": (1.0,) * 5}, "full_scale"), ({"payload": "heavy"}, "payload")]:
        with pytest.raises(InputError, match=name):
            SensorParams(**kw)
    with pytest.raises(InputError, match="rng"):
        SimForceSensor(rng=np.random.RandomState(0))
    with pytest.raises(InputError, match="duration"):
        SimForceSensor().dropout(-1.0)
