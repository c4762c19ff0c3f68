"""Robot model files: DH TOML and URDF loaders against closed forms, the built-in model and
Pinocchio's own URDF parser."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dentical.errors import InputError
from dentical.kinematics.forward import T_base_flange, T_base_tool
from dentical.kinematics.model_files import (
    load_robot_model,
    robot_from_dh_toml,
    robot_from_urdf,
    urdf_from_robot,
)
from dentical.kinematics.robot import meca500_r3
from dentical.kinematics.rotations import matrix_from_rotvec, matrix_from_urdf_rpy, transform_from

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
    # docs/kinematics.md#test-vectors through the URDF: q = 0 → FRF at (190, 0, 308) mm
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


def _oracle_urdf(rng: np.random.Generator, n: int):
    """A random chain (fixed joints at the root, in between, at the end and on the side,
    revolute and continuous joints about random, axis-aligned and negative axes) and its FK
    composed independently: ``Π [R(rpy), xyz]·Rot(axis, q)`` with scipy's rotations."""
    steps = []  # ("fixed", T) or ("joint", T, unit axis)
    lines = ['<robot name="oracle">', '<link name="l0"/>']
    k = 0

    def origin():
        xyz, rpy = rng.uniform(-0.2, 0.2, 3), rng.uniform(-math.pi, math.pi, 3)
        rpy[1] = rng.choice([rpy[1] / 2, math.pi / 2, -math.pi / 2])  # DH-like 90° twists too
        text = (f'<origin xyz="{" ".join(repr(float(v)) for v in xyz)}" '
                f'rpy="{" ".join(repr(float(v)) for v in rpy)}"/>')
        return text, transform_from(matrix_from_urdf_rpy(rpy), xyz)

    def add(jtype, extra="", side=False):
        nonlocal k
        text, T = origin()
        k += 1
        parent = f"l{k - 1}"
        lines.append(f'<link name="l{k}"/><joint name="{jtype[0]}{k}" type="{jtype}">'
                     f'<parent link="{parent}"/><child link="l{k}"/>{text}{extra}</joint>')
        return T

    def side_branch():
        text, _ = origin()
        lines.append(f'<link name="s{k}"/><joint name="side{k}" type="fixed"><parent link="l{k}"/>'
                     f'<child link="s{k}"/>{text}</joint>')

    if rng.random() < 0.5:
        steps.append(("fixed", add("fixed")))
    for i in range(n):
        axis = rng.choice([rng.normal(size=3), np.eye(3)[rng.integers(3)] * rng.choice([-1, 1]),
                           np.array([0.0, 1e-13, -2.0])])
        ax = f'<axis xyz="{" ".join(repr(float(v)) for v in axis)}"/>'
        if rng.random() < 0.5:
            T = add("revolute", ax + '<limit lower="-3" upper="3" velocity="1" effort="1"/>')
        else:
            T = add("continuous", ax)
        steps.append(("joint", T, axis / np.linalg.norm(axis)))
        if i < n - 1 and rng.random() < 0.3:  # after the last joint it would be a second flange
            side_branch()
        if rng.random() < 0.3:
            steps.append(("fixed", add("fixed")))
    steps.append(("fixed", add("fixed")))
    lines.append("</robot>")

    def fk(q):
        T, i = np.eye(4), 0
        for step in steps:
            T = T @ step[1]
            if step[0] == "joint":
                T = T @ transform_from(matrix_from_rotvec(q[i] * step[2]), np.zeros(3))
                i += 1
        return T

    return "\n".join(lines), fk


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 7))
def test_random_urdf_matches_an_independent_fk(tmp_path_factory, seed, n):
    rng = np.random.default_rng(seed)
    text, fk = _oracle_urdf(rng, n)
    robot = robot_from_urdf(write(tmp_path_factory.mktemp("o"), "o.urdf", text))
    assert robot.n == n
    for q in rng.uniform(-3, 3, size=(5, n)):
        np.testing.assert_allclose(T_base_flange(robot, q), fk(q), atol=1e-14)


def test_urdf_export_round_trip_with_partial_limits(tmp_path):
    """A DH table with limits but no speed limit: the URDF says velocity="0" (URDF needs one),
    which reads back as no limit; unbounded joints become continuous."""
    toml = PLANAR_2R_TOML.replace("vmax_deg_s = 90.0\n", "").replace(
        "d_m = 0.0\n", "d_m = 0.0\noffset_deg = 30.0\nvmax_deg_s = 45.0\n")
    ref = robot_from_dh_toml(write(tmp_path, "r.toml", toml))
    text = urdf_from_robot(ref)
    assert 'velocity="0"' in text and 'type="continuous"' in text
    path = write(tmp_path, "r.urdf", text)
    robot = robot_from_urdf(path)
    for f in ("lower", "upper", "vmax"):
        np.testing.assert_array_equal(getattr(robot, f), getattr(ref, f), err_msg=f)
    q = ref.random_configurations(50, np.random.default_rng(1))
    np.testing.assert_allclose(T_base_flange(robot, q), T_base_flange(ref, q), atol=1e-15)
    pin.buildModelFromUrdf(str(path))  # a valid URDF for Pinocchio (urdfdom) itself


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
        ('<joint name="p" type="floating"><parent link="a"/><child link="b"/></joint>',
         "joint 'p' is floating"),
        ('<joint name="p" type="planar"><parent link="a"/><child link="b"/></joint>',
         "joint 'p' is planar"),
        ('<joint name="p" type="ball"><parent link="a"/><child link="b"/></joint>',
         "joint 'p' is ball"),
        ('<joint name="p"><parent link="a"/><child link="b"/></joint>', "joint 'p' is untyped"),
        ('<joint name="j1" type="continuous"><child link="b"/></joint>', "needs <parent link"),
        ('<joint name="j1" type="continuous"><parent link="a"/><child link="b"/></joint>'
         '<joint name="j2" type="continuous"><parent link="b"/><child link="a"/></joint>',
         "loops back to link"),
        ('<joint name="j1" type="continuous"><parent link="a"/><child link="b"/></joint>'
         '<joint name="j2" type="continuous"><parent link="c"/><child link="d"/></joint>'
         '<joint name="j3" type="continuous"><parent link="d"/><child link="c"/></joint>',
         "loops back to link"),
        ('<joint name="j1" type="continuous"><parent link="a"/><child link="b"/></joint>'
         '<joint name="j2" type="continuous"><parent link="b"/><child link="c"/></joint>'
         '<joint name="j3" type="continuous"><parent link="a"/><child link="c"/></joint>',
         "link 'c' is the child of two joints"),
        ('<joint name="j1" type="continuous"><parent link="a"/><child link="b"/></joint>'
         '<joint name="j2" type="continuous"><parent link="c"/><child link="d"/></joint>',
         "expected one root link, found 2"),
        ('<joint name="j1" type="revolute"><parent link="a"/><child link="b"/>'
         '<limit lower="1" upper="-1"/></joint>', "limit lower \\(1.0\\) must be below upper"),
        ('<joint name="j1" type="revolute"><parent link="a"/><child link="b"/>'
         '<limit lower="x" upper="1"/></joint>', "<limit> values must be numbers"),
        ('<joint name="j1" type="revolute"><parent link="a"/><child link="b"/>'
         '<limit lower="-inf" upper="1"/></joint>', "lower='-inf' is not finite"),
        ('<joint name="j1" type="revolute"><parent link="a"/><child link="b"/>'
         '<limit lower="-1" upper="1" velocity="-2"/></joint>', "velocity must not be negative"),
        ('<joint name="j1" type="continuous"><parent link="a"/><child link="b"/></joint>'
         '<joint name="j2" type="continuous"><parent link="b"/><child link="c"/>'
         '<origin rpy="0 0 1e400"/></joint>', "origin rpy: expected 3 finite numbers"),
        # refused by Pinocchio's parser itself: its message, on one line
        ('<joint name="j1" type="continuous"><parent link="a"/><child link="b"/></joint>'
         '<joint name="j1" type="continuous"><parent link="b"/><child link="c"/></joint>',
         "Pinocchio cannot read this URDF: joint 'j1' is not unique"),
    ],
)
def test_urdf_errors(tmp_path, capfd, body, match):
    p = write(tmp_path, "bad.urdf", _urdf(body))
    with pytest.raises(InputError, match=match) as exc:
        robot_from_urdf(p)
    assert str(exc.value).startswith(f"{p}: ") and "\n" not in str(exc.value)
    # Pinocchio's parser prints its complaints from C++: none of it may reach the terminal
    assert capfd.readouterr() == ("", "")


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


@pytest.mark.parametrize(
    "text, match",
    [("<robot", "not valid XML"), ("", "not valid XML"), ("<foo/>", "root element is <foo>")],
)
def test_urdf_not_xml(tmp_path, capfd, text, match):
    with pytest.raises(InputError, match=match):
        robot_from_urdf(write(tmp_path, "bad.urdf", text))
    assert capfd.readouterr() == ("", "")


def test_urdf_unreadable(tmp_path):
    with pytest.raises(InputError, match="cannot read"):
        robot_from_urdf(tmp_path)  # a directory


def test_load_robot_model_dispatch(tmp_path):
    assert load_robot_model(None).name == "Meca500 R3"
    assert load_robot_model(write(tmp_path, "m.xml", PLANAR_2R_URDF)).n == 2
    with pytest.raises(InputError, match="no such robot model file"):
        load_robot_model(tmp_path / "missing.urdf")
    with pytest.raises(InputError, match=r"must be a DH table \(.toml\) or a URDF"):
        load_robot_model(write(tmp_path, "m.json", "{}"))


def test_urdf_that_urdfdom_alone_would_refuse_still_loads(tmp_path):
    """What dentical has always accepted and Pinocchio's parser would refuse: links that no
    joint connects, a joint naming an undeclared link, a robot without a name, <limit>
    without velocity or effort (old dentical exports)."""
    text = (
        '<robot><link name="a"/><link name="b"/><link name="stray"/>'
        '<joint name="j1" type="revolute"><parent link="a"/><child link="b"/>'
        '<limit lower="-1" upper="2"/></joint>'
        '<joint name="j2" type="continuous"><parent link="b"/><child link="undeclared"/>'
        '<origin xyz="0.1 0 0"/><axis xyz="0 0 1"/></joint></robot>'
    )
    robot = robot_from_urdf(write(tmp_path, "lenient.urdf", text))
    assert robot.name == "lenient" and robot.n == 2
    np.testing.assert_array_equal(robot.lower, [-1, -np.inf])
    np.testing.assert_array_equal(robot.upper, [2, np.inf])
    np.testing.assert_array_equal(robot.vmax, [np.inf, np.inf])
    np.testing.assert_allclose(T_base_flange(robot, np.array([0.0, 0.0]))[:3, 3], [0.1, 0, 0])


def test_urdf_velocity_zero_means_unbounded(tmp_path):
    text = PLANAR_2R_URDF.replace('velocity="2"', 'velocity="0"')
    assert np.isinf(robot_from_urdf(write(tmp_path, "v0.urdf", text)).vmax[0])


def test_urdf_fixed_joints_before_the_first_joint(tmp_path):
    text = PLANAR_2R_URDF.replace('<link name="base"/>', '<link name="world"/><link name="base"/>'
                                  '<joint name="mount" type="fixed"><parent link="world"/>'
                                  '<child link="base"/><origin xyz="0 0 0.5" rpy="0 0 1.5707963267948966"/>'
                                  '</joint>')
    robot = robot_from_urdf(write(tmp_path, "m.urdf", text))
    ref = robot_from_urdf(write(tmp_path, "2r.urdf", PLANAR_2R_URDF))
    mount = np.array([[0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0.5], [0, 0, 0, 1.0]])
    q = np.array([0.4, 1.1])
    np.testing.assert_allclose(T_base_flange(robot, q), mount @ T_base_flange(ref, q), atol=1e-15)


def test_importing_model_files_does_not_import_pinocchio_and_robot_not_model_files():
    import ast
    import subprocess
    import sys

    code = ("import sys, dentical.kinematics.model_files; "
            "assert 'pinocchio' not in sys.modules and 'scipy' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)
    tree = ast.parse((DATA.parent / "kinematics" / "robot.py").read_text(encoding="utf-8"))
    imported = [a.module for a in ast.walk(tree) if isinstance(a, ast.ImportFrom)]
    imported += [n.name for a in ast.walk(tree) if isinstance(a, ast.Import) for n in a.names]
    assert not any("model_files" in (m or "") for m in imported), imported


def test_urdf_export_escapes_the_name(tmp_path):
    import dataclasses

    robot = dataclasses.replace(meca500_r3(), name='arm "A" & <B>')
    path = write(tmp_path, "q.urdf", urdf_from_robot(robot))
    assert robot_from_urdf(path).name == 'arm "A" & <B>'


def test_models_and_recordings_share_one_joint_limit(tmp_path):
    """A model with more joints than a recording can name is refused at load, not later."""
    from dentical.io.csvio import MAX_JOINTS, read_table
    from dentical.kinematics.model_files import load_robot_model

    def model(n):
        f = tmp_path / f"arm{n}.toml"
        f.write_text("".join("[[joint]]\nalpha_deg = 0\na_mm = 10\nd_mm = 0\n" for _ in range(n)))
        return f

    assert load_robot_model(model(MAX_JOINTS)).n == MAX_JOINTS
    with pytest.raises(InputError, match=f"{MAX_JOINTS + 1} joints; .* up to {MAX_JOINTS} joints"):
        load_robot_model(model(MAX_JOINTS + 1))
    csv = tmp_path / "q.csv"
    csv.write_text(",".join(f"j{i}" for i in range(1, MAX_JOINTS + 1)) + "\n"
                   + ",".join("0" for _ in range(MAX_JOINTS)) + "\n")
    assert read_table(csv).joints(MAX_JOINTS).shape == (1, MAX_JOINTS)
