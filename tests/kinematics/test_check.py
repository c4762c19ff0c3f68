"""The cross-check: it passes on correct code and catches a deliberately broken method."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dentical.kinematics import check as C
from dentical.kinematics.model_files import load_robot_model, urdf_from_robot
from dentical.kinematics.robot import meca500_r3

ROBOT = meca500_r3()


@pytest.fixture(scope="module")
def result():
    return C.check_kinematics(ROBOT, n=1000, seed=1)


def test_meca500_passes(result):
    assert result.passed, [r for r in result.rows if not r.ok]
    assert result.methods == ["numpy", "pinocchio", "symbolic"]
    # 3 pairs × 7 quantities + 3 methods × 3 Jacobians against finite differences
    # + numpy's analytic Jacobian against differences of the Euler angles
    assert len(result.rows) == 3 * 7 + 3 * 3 + 1
    assert result.seconds < 20


def test_finite_differences_are_real(result):
    """FD rows must show the expected rounding error (~1e-7 mm/rad), not an exact 0."""
    fd = [r for r in result.rows if r.b == "finite differences"]
    assert all(1e-10 < r.max_deviation < 1e-6 for r in fd), [r.max_deviation for r in fd]
    for r in fd:
        assert len(r.worst_q_deg) == 6 and r.unit == "mm/rad, rad/rad"


def test_deliberate_bug_is_caught(monkeypatch):
    """A numpy Jacobian wrong by 1 µm/rad in one entry fails against Pinocchio, sympy and FD."""
    real = C.fk_and_jacobian

    def broken(robot, q, T=None, frame="base"):
        Tq, J = real(robot, q, T, frame)
        J = J.copy()
        J[..., 1, 2] += 1e-6  # m/rad
        return Tq, J

    monkeypatch.setattr(C, "fk_and_jacobian", broken)
    res = C.check_kinematics(ROBOT, n=50)
    assert not res.passed
    bad = {(r.quantity, r.a, r.b) for r in res.failures()}
    assert ("Jg0 (flange, base axes)", "numpy", "pinocchio") in bad
    assert ("Jg0 (flange, base axes)", "numpy", "finite differences") in bad
    assert all("numpy" in (r.a, r.b) for r in res.failures())  # the others still agree


def test_fk_offset_bug_is_caught(monkeypatch):
    """A 1e-8 mm (10 pm) position error is already beyond the FK tolerance of 1e-9 mm."""
    real = C.fk_and_jacobian

    def broken(robot, q, T=None, frame="base"):
        Tq, J = real(robot, q, T, frame)
        Tq = Tq.copy()
        Tq[..., 2, 3] += 1e-11  # m
        return Tq, J

    monkeypatch.setattr(C, "fk_and_jacobian", broken)
    res = C.check_kinematics(ROBOT, n=20, methods=("numpy", "pinocchio"))
    assert [r.quantity for r in res.failures()] == ["flange position", "tool position"]


def test_wrong_euler_rate_matrix_is_caught(monkeypatch):
    """Using E instead of E⁻¹ (the kind of slip in the thesis's eq 3.15/3.17) must fail."""
    from dentical.kinematics.rotations import euler_rate_matrix, euler_xyz_from_matrix

    real = C.fk_and_jacobian

    def broken(robot, q, T=None, frame="base"):
        if frame != "analytic":
            return real(robot, q, T, frame)
        Tq, J = real(robot, q, T, "base")
        E = euler_rate_matrix(euler_xyz_from_matrix(Tq[..., :3, :3]))
        J = J.copy()
        J[..., 3:, :] = E @ J[..., 3:, :]
        return Tq, J

    monkeypatch.setattr(C, "fk_and_jacobian", broken)
    res = C.check_kinematics(ROBOT, n=50)
    assert [r.quantity for r in res.failures()] == ["J analytic (TRF origin, Euler rates)"]


def test_analytic_skips_gimbal_lock(monkeypatch):
    """At q = 0 the flange has β = 90°: such configurations are left out, with a note."""
    monkeypatch.setattr(type(ROBOT), "random_configurations",
                        lambda self, n, rng, margin=0.0: np.zeros((n, 6)))
    res = C.check_kinematics(ROBOT, np.eye(4), n=7, methods=("numpy", "pinocchio"))
    assert res.passed
    assert not [r for r in res.rows if r.quantity.startswith("J analytic")]
    assert any("not compared at 7 configuration(s)" in n for n in res.notes)


def test_fd_jacobian_planar_closed_form():
    """fd_jacobian_base on a planar 2R arm against its analytic Jacobian."""
    l1, l2 = 0.3, 0.2

    def fk(q):
        a, b = q[:, 0], q[:, 0] + q[:, 1]
        T = np.zeros((len(q), 4, 4))
        T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = np.cos(b), -np.sin(b), np.sin(b), np.cos(b)
        T[:, 2, 2] = T[:, 3, 3] = 1
        T[:, 0, 3] = l1 * np.cos(a) + l2 * np.cos(b)
        T[:, 1, 3] = l1 * np.sin(a) + l2 * np.sin(b)
        return T

    q = np.random.default_rng(0).uniform(-3, 3, size=(20, 2))
    J = C.fd_jacobian_base(fk, q, 1e-6)
    a, b = q[:, 0], q.sum(axis=1)
    np.testing.assert_allclose(J[:, 0, 0], -l1 * np.sin(a) - l2 * np.sin(b), atol=1e-9)
    np.testing.assert_allclose(J[:, 0, 1], -l2 * np.sin(b), atol=1e-9)
    np.testing.assert_allclose(J[:, 1, 1], l2 * np.cos(b), atol=1e-9)
    np.testing.assert_allclose(J[:, 5], 1.0, atol=1e-9)
    np.testing.assert_allclose(J[:, 2:5], 0.0, atol=1e-9)


def test_urdf_model_skips_symbolic(tmp_path):
    p = tmp_path / "m.urdf"
    p.write_text(urdf_from_robot(ROBOT))
    res = C.check_kinematics(load_robot_model(p), n=100, seed=2)
    assert res.passed and res.methods == ["numpy", "pinocchio"]
    assert any("symbolic skipped" in n for n in res.notes)


def test_given_trf_reported(result):
    T = np.eye(4)
    T[2, 3] = 0.1
    res = C.check_kinematics(ROBOT, T, n=10, methods=("numpy", "pinocchio"))
    np.testing.assert_allclose(res.trf_mm_deg, [0, 0, 100, 0, 0, 0], atol=1e-12)
    assert not res.notes
    assert math.isclose(result.trf_mm_deg[2], 120.0)  # the default test tool


def test_general_serial_arm_passes_against_finite_differences():
    """Dense fixed transforms (any axes, a flange offset): the non-DH path of the numpy code
    against Pinocchio and central differences, as a URDF arm would be checked."""
    from dentical.kinematics.robot import SerialRobot
    from dentical.kinematics.rotations import transform_from_pose

    rng = np.random.default_rng(8)
    n = 5
    poses = np.c_[rng.uniform(-0.2, 0.2, (n, 3)), rng.uniform(-np.pi, np.pi, (n, 3))]
    inf = np.full(n, np.inf)
    robot = SerialRobot("random 5R", transform_from_pose(poses), np.zeros(n), -inf, inf, inf,
                        T_last_flange=transform_from_pose([0.03, -0.02, 0.1, 0.4, -0.3, 1.0]),
                        source="test.urdf")
    res = C.check_kinematics(robot, n=200, seed=3, methods=("numpy", "pinocchio"))
    assert res.passed, [r for r in res.failures()]
    fd = [r for r in res.rows if r.b == "finite differences"]
    assert fd and all(r.max_deviation > 1e-11 for r in fd)  # real differences, not a copy
