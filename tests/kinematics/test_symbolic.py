"""Symbolic derivation: exactness, agreement with numpy, the shipped module and the cache."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from dentical.errors import InputError
from dentical.io.units import DEG, MM
from dentical.kinematics import symbolic as S
from dentical.kinematics.jacobian import fk_and_jacobian
from dentical.kinematics.robot import SerialRobot, meca500_r3

ROBOT = meca500_r3()


@pytest.fixture(scope="module")
def fresh():
    """One fresh Meca500 derivation (≈ 14 s) shared by this module's tests."""
    return S.derive_symbolic(ROBOT)


@pytest.fixture(scope="module")
def shipped():
    return S.load_symbolic(ROBOT)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    return tmp_path / "dentical"


def small_robot() -> SerialRobot:
    """A 2R arm with a non-right twist angle and offsets, quick to derive."""
    rows = [(0, 0, 100, 10), (30, 50, 20, -90)]
    return SerialRobot.from_dh("2R test", np.array(rows) * [DEG, MM, MM, DEG], source="test")


def numeric(M, q_syms, q):
    f = sp.lambdify(q_syms, M, "numpy")
    return np.array(f(*q), dtype=float)


def test_shipped_module_is_a_fresh_derivation(fresh):
    assert S.SHIPPED["meca500_r3"].read_text(encoding="utf-8") == S.generate_source(fresh)
    assert fresh.seconds < 30  # the brief's goal is < 15 s; leave room for a slow machine


def test_expressions_are_exact_and_in_robot_q(fresh):
    for _, _, _, e in fresh.entries():
        assert not e.atoms(sp.Float), e  # exact: no 0.99999 or 6e-17 leftovers
        assert e.free_symbols <= set(fresh.q)
    # offsets folded in: cos(q2 − π/2) is sin(q2), and π never appears explicitly
    assert all(not e.has(sp.pi) for _, _, _, e in fresh.entries())


def test_zero_pose_test_vector(shipped):
    T0 = np.array(shipped.T.subs({s: 0 for s in shipped.q}), dtype=float)
    np.testing.assert_allclose(T0[:3, 3], [190, 0, 308])
    np.testing.assert_allclose(T0[:3, :3], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=0)


def test_symbolic_matches_numpy(shipped):
    rng = np.random.default_rng(11)
    for q in ROBOT.random_configurations(5, rng):
        T, J0 = fk_and_jacobian(ROBOT, q, frame="base")
        _, J6 = fk_and_jacobian(ROBOT, q, frame="flange")
        Ts = numeric(shipped.T, shipped.q, q)
        np.testing.assert_allclose(Ts[:3, 3] * MM, T[:3, 3], atol=1e-15)
        np.testing.assert_allclose(Ts[:3, :3], T[:3, :3], atol=1e-15)
        for Ms, Mn in ((shipped.Jg0, J0), (shipped.Jg6, J6)):
            Mv = numeric(Ms, shipped.q, q)
            np.testing.assert_allclose(Mv[:3] * MM, Mn[:3], atol=1e-15)
            np.testing.assert_allclose(Mv[3:], Mn[3:], atol=1e-15)


def test_jg6_is_rt_jg0(shipped):
    """Thesis eq 3.11 corrected: Jg6 = diag(Rᵀ, Rᵀ)·Jg0 (checked at random q, not by construction)."""
    rng = np.random.default_rng(12)
    for q in rng.uniform(-3, 3, size=(5, 6)):
        R = numeric(shipped.T, shipped.q, q)[:3, :3]
        J0, J6 = numeric(shipped.Jg0, shipped.q, q), numeric(shipped.Jg6, shipped.q, q)
        np.testing.assert_allclose(J6, np.block([[R.T, np.zeros((3, 3))], [np.zeros((3, 3)), R.T]]) @ J0,
                                   atol=1e-12)


def _raw_frames(q):
    """Joint frames by plain numpy products of the DH link matrices (an independent route)."""
    frames, T = [], np.eye(4)
    for i, (al, a, d, off) in enumerate(np.asarray(ROBOT.dh)):
        ca, sa, ct, st = math.cos(al), math.sin(al), math.cos(q[i] + off), math.sin(q[i] + off)
        T = T @ np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d],
                          [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]])
        frames.append(T)
    return frames


def test_jg0_linear_columns_are_z_cross_r(shipped):
    """The derivation differentiates p; the textbook column is z_i × (p_n − p_i) (in m here)."""
    for q in np.random.default_rng(13).uniform(-3, 3, size=(3, 6)):
        F = _raw_frames(q)
        pe = F[-1][:3, 3]
        expect = np.stack([np.cross(f[:3, 2], pe - f[:3, 3]) for f in F], axis=1)
        got = numeric(shipped.Jg0[:3, :], shipped.q, q) * MM
        np.testing.assert_allclose(got, expect, atol=1e-15)


def test_jg0_angular_columns_are_joint_axes(shipped):
    """Appendix 8's Jg0 rows 4–6 are wrong: they are simply the joint z axes (z1 = base z)."""
    assert list(shipped.Jg0[3:, 0]) == [0, 0, 1]
    z6 = shipped.T[:3, 2]
    assert all(sp.simplify(shipped.Jg0[3 + k, 5] - z6[k]) == 0 for k in range(3))


def test_generated_code_vectorised(shipped):
    mod = S.generated_module(ROBOT)
    q = ROBOT.random_configurations(300, np.random.default_rng(4)).reshape(3, 100, 6)
    T, J0, J6 = mod.fk_jacobians(q)
    assert T.shape == (3, 100, 4, 4) and J0.shape == (3, 100, 6, 6)
    Tn, J0n = fk_and_jacobian(ROBOT, q, frame="base")
    _, J6n = fk_and_jacobian(ROBOT, q, frame="flange")
    np.testing.assert_allclose(T, Tn, atol=1e-15)
    np.testing.assert_allclose(J0, J0n, atol=1e-15)
    np.testing.assert_allclose(J6, J6n, atol=1e-15)
    T1, _, _ = mod.fk_jacobians(np.zeros(6))  # a single configuration too
    assert T1.shape == (4, 4)


def test_format_entries(shipped):
    text = S.format_entries(shipped)
    lines = text.splitlines()
    assert len(lines) == 1 + 12 + 36 + 36
    assert "T06[3,4] = " in text and "Jg6[6,6] = 1" in text
    assert "X - C_2" not in text  # the appendix's garbled entry cannot reappear
    latex = S.format_entries(shipped, latex=True)
    assert latex.count(r"\\") == 84 and r"\begin{align*}" in latex and r"\sin" in latex


def test_small_robot_non_right_angles_and_cache(cache):
    robot = small_robot()
    mod = S.generated_module(robot)
    assert mod.ORIGIN.startswith("derived")
    path = cache / f"kinematics-{S.dh_hash(robot)}.py"
    assert path.exists()
    assert S.generated_module(robot).ORIGIN.startswith("cache")
    q = np.random.default_rng(2).uniform(-3, 3, size=(50, 2))
    T, J0, J6 = mod.fk_jacobians(q)
    Tn, J0n = fk_and_jacobian(robot, q, frame="base")
    _, J6n = fk_and_jacobian(robot, q, frame="flange")
    np.testing.assert_allclose(T, Tn, atol=1e-15)
    np.testing.assert_allclose(J0, J0n, atol=1e-15)
    np.testing.assert_allclose(J6, J6n, atol=1e-15)
    # sqrt(3)/2 from α = 30° stays exact
    sym = S.symbolic_from_module(mod)
    assert any(e.has(sp.sqrt(3)) for _, _, _, e in sym.entries())


def test_corrupt_cache_is_regenerated(cache):
    robot = small_robot()
    path = cache / f"kinematics-{S.dh_hash(robot)}.py"
    path.parent.mkdir(parents=True)
    path.write_text("this is not python")
    mod = S.generated_module(robot)
    assert mod.ORIGIN.startswith("derived")
    assert "def fk_jacobians" in path.read_text()


def test_hash_depends_on_table():
    a = small_robot()
    rows = np.array(a.dh)
    rows[1, 1] += 1e-6  # 1 µm
    b = SerialRobot.from_dh("2R test", rows)
    assert S.dh_hash(a) != S.dh_hash(b)
    assert S.dh_hash(a) == S.dh_hash(small_robot())


def test_urdf_robot_refused():
    r = meca500_r3()
    urdfish = SerialRobot(r.name, r.fixed, r.offsets, r.lower, r.upper, r.vmax, source="x.urdf")
    with pytest.raises(InputError, match="x.urdf: the symbolic derivation needs a DH table"):
        S.generated_module(urdfish)


def test_parallel_groups():
    q = sp.symbols("q1:7", real=True)
    dh = S.dh_table_mm_deg(ROBOT)
    groups = S._parallel_groups(dh, q)
    assert list(groups) == [q[1] + q[2]]  # only joints 2 and 3 are parallel on the Meca500
    assert math.isclose(dh[3][1], 38.0)


# Legible entries of the thesis's Appendix 8 (C_i = cos q_i, S_i = sin q_i, lengths in mm).
APPENDIX = {
    ("Jg0", 2, 1): "135*C1*S2 - 120*C1*S2*S3 - 70*S1*S4*S5 + 120*C1*C2*C3 + 38*C1*C2*S3"
                   " + 38*C1*C3*S2 + 70*C1*C2*C3*C5 - 70*C1*C5*S2*S3 - 70*C1*C2*C4*S3*S5"
                   " - 70*C1*C3*C4*S2*S5",
    ("Jg0", 3, 2): "120*S2*S3 - 120*C2*C3 - 38*C2*S3 - 38*C3*S2 - 135*S2 + 70*C5*S2*S3"
                   " - 70*C2*C3*C5 + 70*C2*C4*S3*S5 + 70*C3*C4*S2*S5",
    ("Jg6", 1, 2): "70*C4*C6 - 38*C6*S5 - 120*S4*S6 - 70*C5*S4*S6 + 135*S3*S4*S6 + 120*C4*C5*C6"
                   " - 135*C3*C6*S5 - 135*C4*C5*C6*S3",
    ("Jg6", 2, 2): "38*S5*S6 - 120*C6*S4 - 70*C4*S6 + 135*C6*S3*S4 + 135*C3*S5*S6 - 120*C4*C5*S6"
                   " - 70*C5*C6*S4 + 135*C4*C5*S3*S6",
    ("Jg6", 1, 4): "70*S5*S6",
    ("Jg6", 2, 5): "-70*S6",
}


@pytest.mark.parametrize("key", list(APPENDIX))
def test_legible_appendix_entries_agree(shipped, key):
    """Where Appendix 8 is legible (and in the robot's q, offsets included) it agrees with us."""
    name, i, j = key
    loc = {f"C{k + 1}": sp.cos(s) for k, s in enumerate(shipped.q)}
    loc |= {f"S{k + 1}": sp.sin(s) for k, s in enumerate(shipped.q)}
    diff = sp.sympify(APPENDIX[key], locals=loc) - getattr(shipped, name)[i - 1, j - 1]
    f = sp.lambdify(shipped.q, diff, "numpy")
    for q in np.random.default_rng(7).uniform(-3, 3, size=(5, 6)):
        assert abs(f(*q)) < 1e-12


def test_non_round_table_is_kept_exact(cache):
    """A twist given in rad (0.5 rad = 28.6478897565…°) and a length with 12 decimals must not
    be rounded: a 1e-9 deg rounding moves the symbolic arm by ~1e-9 mm, the check's tolerance."""
    rows = [(0.0, 0.0, 0.1, 0.0), (0.5, 0.250123456789123, 0.0333333333333333, 0.3)]
    robot = SerialRobot.from_dh("odd 2R", rows, source="test")
    table = S.dh_table_mm_deg(robot)
    assert table[1][0] == pytest.approx(math.degrees(0.5), abs=1e-13)
    assert table[1][0] != round(table[1][0], 9)
    q = np.random.default_rng(3).uniform(-3, 3, size=(50, 2))
    T, J0, J6 = S.generated_module(robot).fk_jacobians(q)
    Tn, J0n = fk_and_jacobian(robot, q, frame="base")
    _, J6n = fk_and_jacobian(robot, q, frame="flange")
    np.testing.assert_allclose(T, Tn, atol=1e-15)
    np.testing.assert_allclose(J0, J0n, atol=1e-15)
    np.testing.assert_allclose(J6, J6n, atol=1e-15)


def test_conversion_noise_is_snapped():
    """−90° stored in rad comes back as −89.99999999999999: printed as the exact −90."""
    assert S._snap(-89.99999999999999) == -90.0
    assert S._snap(135.00000000000003) == 135.0
    assert S._snap(-0.0) == 0.0 and str(S._snap(-0.0)) == "0.0"
    assert S._snap(28.64788975654116) == 28.64788975654116
