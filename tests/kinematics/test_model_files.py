"""Robot model files: DH TOML and URDF loaders against closed forms, the built-in model and
Pinocchio's own URDF parser."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from dentical.errors import InputError
from dentical.kinematics.forward import T_base_flange, T_base_tool
from dentical.kinematics.model_files import (
    matrix_from_urdf_rpy,
    robot_from_dh_toml,
    robot_from_urdf,
    rotation_z_onto,
    urdf_from_robot,
    urdf_rpy_from_matrix,
)
from dentical.kinematics.robot import load_robot_model, meca500_r3

DATA = Path(__file__).resolve().parents[2] / "dentical" / "data"
L1, L2 = 0.3, 0.2  # planar 2R link lengths (m)

angles = st.floats(-math.pi, math.pi, allow_nan=False)


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


PLANAR_2R_TOML = """
name = "planar 2R"
convention = "modified"
[[joint]]
alpha_deg = 0.0
a_mm = 0.0
d_mm = 0.0
min_deg = -170.0
max_deg = 170.0
vmax_deg_s = 90.0
[[joint]]
alpha_rad = 0.0
a_m = 0.3
d_m = 0.0
"""

# rotating about the URDF y axis (and -y for joint 2): the arm moves in the x-z plane
PLANAR_2R_URDF = """<?xml version="1.0"?>
<robot name="planar2r">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="tip"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" velocity="2" effort="1"/>
  </joint>
  <joint name="j2" type="continuous">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>
  </joint>
  <joint name="tipj" type="fixed">
    <parent link="l2"/><child link="tip"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
</robot>
"""


def test_shipped_meca500_toml_equals_builtin():
    a, b = robot_from_dh_toml(DATA / "meca500_r3.toml"), meca500_r3()
    assert a.name == b.name
    for f in ("fixed", "offsets", "lower", "upper", "vmax", "dh", "T_last_flange"):
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-15, err_msg=f)


@settings(max_examples=40, deadline=None)
@given(angles, angles)
def test_planar_2r_toml_closed_form(tmp_path_factory, q1, q2):
    robot = robot_from_dh_toml(write(tmp_path_factory.mktemp("m"), "2r.toml", PLANAR_2R_TOML))
    tool = np.eye(4)
    tool[0, 3] = L2  # the second link's length is the tool: modified DH ends at joint 2
    T = T_base_tool(robot, np.array([q1, q2]), tool)
    expect = [L1 * math.cos(q1) + L2 * math.cos(q1 + q2), L1 * math.sin(q1) + L2 * math.sin(q1 + q2), 0]
    np.testing.assert_allclose(T[:3, 3], expect, atol=1e-15)
    c, s = math.cos(q1 + q2), math.sin(q1 + q2)
    np.testing.assert_allclose(T[:3, :3], [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-15)


def test_planar_2r_toml_limits_and_units(tmp_path):
    robot = robot_from_dh_toml(write(tmp_path, "2r.toml", PLANAR_2R_TOML))
    np.testing.assert_allclose(robot.lower, [math.radians(-170), -np.inf])
    np.testing.assert_allclose(robot.vmax, [math.radians(90), np.inf])
    np.testing.assert_allclose(robot.dh[1], [0, 0.3, 0, 0])
    assert robot.name == "planar 2R"


@settings(max_examples=40, deadline=None)
@given(angles, angles)
def test_planar_2r_urdf_closed_form(tmp_path_factory, q1, q2):
    robot = robot_from_urdf(write(tmp_path_factory.mktemp("u"), "2r.urdf", PLANAR_2R_URDF))
    T = T_base_flange(robot, np.array([q1, q2]))
    # about +y then -y: x = L1 cos q1 + L2 cos(q1 − q2), z = −(L1 sin q1 + L2 sin(q1 − q2))
    a = q1 - q2
    np.testing.assert_allclose(
        T[:3, 3], [L1 * math.cos(q1) + L2 * math.cos(a), 0, -(L1 * math.sin(q1) + L2 * math.sin(a))],
        atol=1e-15,
    )
    Ry = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    np.testing.assert_allclose(T[:3, :3], Ry, atol=1e-15)


def test_planar_2r_urdf_limits(tmp_path):
    robot = robot_from_urdf(write(tmp_path, "2r.urdf", PLANAR_2R_URDF))
    assert robot.n == 2 and robot.name == "planar2r"
    np.testing.assert_allclose([robot.lower[0], robot.upper[0], robot.vmax[0]], [-3, 3, 2])
    assert np.isinf(robot.lower[1]) and np.isinf(robot.upper[1])  # continuous


def test_meca500_urdf_from_dh_matches_builtin(tmp_path):
    ref = meca500_r3()
    path = write(tmp_path, "meca500.urdf", urdf_from_robot(ref))
    robot = load_robot_model(path)
    q = ref.random_configurations(500, np.random.default_rng(3))
    np.testing.assert_allclose(T_base_flange(robot, q), T_base_flange(ref, q), atol=1e-15)
    np.testing.assert_allclose(robot.lower, ref.lower)
    np.testing.assert_allclose(robot.vmax, ref.vmax)
    # REFERENCE.md test vector through the URDF: q = 0 → FRF at (190, 0, 308) mm
    np.testing.assert_allclose(T_base_flange(robot, np.zeros(6))[:3, 3], [0.190, 0, 0.308], atol=1e-15)


def _random_urdf(rng: np.random.Generator, n: int) -> str:
    """A serial chain with random origins, rpy, axes and a fixed joint in the middle."""
    lines = ['<robot name="random">', '<link name="l0"/>']
    k = 0
    for i in range(n):
        k += 1
        xyz = " ".join(f"{v:.6f}" for v in rng.uniform(-0.2, 0.2, 3))
        rpy = " ".join(f"{v:.6f}" for v in rng.uniform(-math.pi, math.pi, 3))
        axis = rng.normal(size=3)
        if i == 1:
            axis = np.array([0.0, 0.0, -1.0])  # the half-turn alignment branch
        ax = " ".join(f"{v:.6f}" for v in axis)
        lines += [f'<link name="l{k}"/>', f'<joint name="j{i}" type="revolute">',
                  f'<parent link="l{k - 1}"/><child link="l{k}"/>',
                  f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{ax}"/>',
                  '<limit lower="-3" upper="3" velocity="1" effort="1"/></joint>']
        if i == 1:
            k += 1
            lines += [f'<link name="l{k}"/>', f'<joint name="f{i}" type="fixed">',
                      f'<parent link="l{k - 1}"/><child link="l{k}"/>',
                      '<origin xyz="0.01 0.02 0.03" rpy="0.3 -0.2 0.1"/></joint>']
    k += 1
    lines += [f'<link name="l{k}"/>', '<joint name="flange_joint" type="fixed">',
              f'<parent link="l{k - 1}"/><child link="l{k}"/>',
              '<origin xyz="0 0.05 0.1" rpy="0.5 0.4 -0.3"/></joint>', "</robot>"]
    return "\n".join(lines)


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 6))
def test_random_urdf_matches_pinocchio_parser(tmp_path_factory, seed, n):
    """Independent check: Pinocchio's own URDF parser gives the same last-link placement."""
    rng = np.random.default_rng(seed)
    path = write(tmp_path_factory.mktemp("r"), "r.urdf", _random_urdf(rng, n))
    robot = robot_from_urdf(path)
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    fid = model.getFrameId(f"l{n + 2}")
    for q in rng.uniform(-3, 3, size=(5, n)):
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(T_base_flange(robot, q), data.oMf[fid].homogeneous, atol=1e-13)


@settings(max_examples=50, deadline=None)
@given(st.floats(-3.1, 3.1), st.floats(-1.55, 1.55), st.floats(-3.1, 3.1))
def test_urdf_rpy_round_trip(r, p, y):
    R = matrix_from_urdf_rpy((r, p, y))
    np.testing.assert_allclose(matrix_from_urdf_rpy(urdf_rpy_from_matrix(R)), R, atol=1e-12)
    # fixed-axis RPY = Rz(y)·Ry(p)·Rx(r), checked against Pinocchio's rpy helper
    np.testing.assert_allclose(R, pin.rpy.rpyToMatrix(r, p, y), atol=1e-14)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 1e-3))
@example([0.0, 1e-12, -0.5])  # within 1e-12 of −z: broke a shortest-arc formula
@example([0.0, 0.0, 1.0])
def test_rotation_z_onto(axis):
    R = rotation_z_onto(axis)
    np.testing.assert_allclose(R @ [0, 0, 1], np.asarray(axis) / np.linalg.norm(axis), atol=1e-12)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    if axis == [0.0, 0.0, 1.0]:
        np.testing.assert_array_equal(R, np.eye(3))


@pytest.mark.parametrize(
    "text, match",
    [
        ('convention = "standard"\n[[joint]]\nalpha_deg=0\na_mm=0\nd_mm=0\n', "only modified"),
        ("[[joint]]\nalpha_deg=0\nd_mm=0\n", "joint 1: missing a_mm or a_m"),
        ("[[joint]]\nalpha_deg=0\na_mm=0\nd_mm=0\n[[joint]]\nalpha_deg=0\na_mm=0\nd_mm=0\nd_m=0\n",
         "joint 2: give only one of d_mm and d_m"),
        ("[[joint]]\nalpha_deg=0\na_mm=0\nd_mm=0\nlength_mm=3\n", "joint 1: unknown key 'length_mm'"),
        ("[[joint]]\nalpha_deg='x'\na_mm=0\nd_mm=0\n", "joint 1: alpha_deg = 'x' is not a finite"),
        ("[[joint]]\nalpha_deg=0\na_mm=0\nd_mm=0\nmin_deg=10\nmax_deg=-10\n", "joint 1: min"),
        ("name = 'x'\n", "no \\[\\[joint\\]\\] tables"),
        ("[[joint]\n", "not valid TOML"),
    ],
)
def test_dh_toml_errors(tmp_path, text, match):
    p = write(tmp_path, "bad.toml", text)
    with pytest.raises(InputError, match=match) as exc:
        robot_from_dh_toml(p)
    assert str(p) in str(exc.value) and "\n" not in str(exc.value)


def _urdf(body: str) -> str:
    return f'<robot name="x"><link name="a"/><link name="b"/><link name="c"/><link name="d"/>{body}</robot>'


@pytest.mark.parametrize(
    "body, match",
    [
        ('<joint name="p" type="prismatic"><parent link="a"/><child link="b"/></joint>',
         "joint 'p' is prismatic"),
        ('<joint name="j1" type="continuous"><parent link="a"/><child link="b"/></joint>'
         '<joint name="j2" type="continuous"><parent link="a"/><child link="c"/></joint>',
         "link 'a' branches into joints 'j1', 'j2'"),
        ('<joint name="j1" type="continuous"><parent link="a"/><child link="b"/></joint>'
         '<joint name="f1" type="fixed"><parent link="b"/><child link="c"/></joint>'
         '<joint name="f2" type="fixed"><parent link="b"/><child link="d"/></joint>',
         "link 'b' has several fixed children"),
        ('<joint name="j1" type="continuous"><parent link="a"/><child link="b"/>'
         '<origin xyz="0 0"/></joint>', "origin xyz: expected 3"),
        ('<joint name="j1" type="revolute"><parent link="a"/><child link="b"/></joint>',
         "needs <limit>"),
        ('<joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>',
         "no revolute joints"),
        ('<joint name="j1" type="continuous"><parent link="a"/><child link="b"/></joint>'
         '<joint name="j2" type="continuous"><parent link="b"/><child link="c"/>'
         '<mimic joint="j1"/></joint>', "joint 'j2' mimics"),
        ('<joint name="j1" type="continuous"><parent link="a"/><child link="b"/>'
         '<axis xyz="0 0 0"/></joint>', "axis is zero"),
    ],
)
def test_urdf_errors(tmp_path, body, match):
    p = write(tmp_path, "bad.urdf", _urdf(body))
    with pytest.raises(InputError, match=match) as exc:
        robot_from_urdf(p)
    assert str(p) in str(exc.value)


def test_urdf_fixed_side_branch_is_ignored(tmp_path):
    """A camera on link l1 (fixed joints only) does not stop the chain l1 → l2 → tip."""
    text = PLANAR_2R_URDF.replace(
        "</robot>",
        '<link name="cam"/><joint name="camj" type="fixed"><parent link="l1"/>'
        '<child link="cam"/><origin xyz="0 0.1 0"/></joint></robot>',
    )
    robot = robot_from_urdf(write(tmp_path, "cam.urdf", text))
    ref = robot_from_urdf(write(tmp_path, "2r.urdf", PLANAR_2R_URDF))
    q = np.array([0.3, -0.7])
    np.testing.assert_allclose(T_base_flange(robot, q), T_base_flange(ref, q), atol=1e-15)


def test_urdf_not_xml(tmp_path):
    with pytest.raises(InputError, match="not valid XML"):
        robot_from_urdf(write(tmp_path, "bad.urdf", "<robot"))


def test_urdf_export_escapes_the_name(tmp_path):
    import dataclasses

    robot = dataclasses.replace(meca500_r3(), name='arm "A" & <B>')
    path = write(tmp_path, "q.urdf", urdf_from_robot(robot))
    assert robot_from_urdf(path).name == 'arm "A" & <B>'
