"""Robot model files: modified-DH tables in TOML and serial-chain URDFs → :class:`SerialRobot`.

DH TOML format (lengths in mm or m, angles in deg or rad; the key suffix says which)::

    name = "planar 2R"
    convention = "modified"      # Craig's modified DH; nothing else is accepted
    [[joint]]                    # one table per joint, base to flange
    alpha_deg = 0.0              # α_{i-1}  (or alpha_rad)
    a_mm = 0.0                   # a_{i-1}  (or a_m)
    d_mm = 0.0                   # d_i      (or d_m)
    offset_deg = 0.0             # θ_i = q_i + offset_i (or offset_rad); default 0
    min_deg = -180.0             # optional limits (or min_rad / max_rad)
    max_deg = 180.0
    vmax_deg_s = 150.0           # optional speed limit (or vmax_rad_s)

URDF: a chain of ``revolute``/``continuous`` joints, with any ``fixed`` joints folded into
the neighbouring transforms; the last link of the chain is the flange. Side branches made
only of fixed joints (sensors, markers) are ignored. Joint axes may point
anywhere: each joint's frame is rotated so that its axis becomes the local z axis.
"""

from __future__ import annotations

import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from dentical.errors import InputError
from dentical.io.units import DEG, MM
from dentical.kinematics.robot import SerialRobot

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

# key stem -> {suffix: factor to SI}
_DH_KEYS = {
    "alpha": {"deg": DEG, "rad": 1.0},
    "a": {"mm": MM, "m": 1.0},
    "d": {"mm": MM, "m": 1.0},
    "offset": {"deg": DEG, "rad": 1.0},
    "min": {"deg": DEG, "rad": 1.0},
    "max": {"deg": DEG, "rad": 1.0},
    "vmax": {"deg_s": DEG, "rad_s": 1.0},
}
_REQUIRED = ("alpha", "a", "d")


def _joint_value(path: Path, i: int, joint: dict, stem: str) -> float | None:
    """The SI value of ``stem`` in joint ``i`` (1-based), from whichever unit key is present."""
    found = [(f"{stem}_{suf}", k) for suf, k in _DH_KEYS[stem].items() if f"{stem}_{suf}" in joint]
    if len(found) > 1:
        keys = " and ".join(k for k, _ in found)
        raise InputError(f"{path}: joint {i}: give only one of {keys}")
    if not found:
        if stem in _REQUIRED:
            alts = " or ".join(f"{stem}_{s}" for s in _DH_KEYS[stem])
            raise InputError(f"{path}: joint {i}: missing {alts}")
        return None
    key, factor = found[0]
    v = joint[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(f"{path}: joint {i}: {key} = {v!r} is not a finite number")
    return float(v) * factor


def robot_from_dh_toml(path: str | Path) -> SerialRobot:
    """Load a modified-DH table from TOML (format in the module docstring).

    Raises
    ------
    InputError
        Naming the file, the joint number (1-based) and the key.
    """
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a UTF-8 text file") from None
    unknown = set(doc) - {"name", "convention", "joint"}
    if unknown:
        raise InputError(f"{path}: unknown top-level key(s) {', '.join(sorted(unknown))}")
    conv = str(doc.get("convention", "modified")).strip().lower()
    if conv not in ("modified", "craig", "mdh"):
        raise InputError(
            f"{path}: convention = {doc.get('convention')!r} is not supported; only modified "
            "(Craig) DH is: convert the table or write a URDF"
        )
    joints = doc.get("joint")
    if not isinstance(joints, list) or not joints:
        raise InputError(f"{path}: no [[joint]] tables")
    valid = {f"{s}_{suf}" for s, d in _DH_KEYS.items() for suf in d}
    rows, lo, hi, vm = [], [], [], []
    for i, j in enumerate(joints, start=1):
        if not isinstance(j, dict):
            raise InputError(f"{path}: joint {i}: must be a [[joint]] table")
        bad = sorted(set(j) - valid)
        if bad:
            raise InputError(
                f"{path}: joint {i}: unknown key {bad[0]!r} (expected e.g. alpha_deg, a_mm, d_mm, "
                "offset_deg, min_deg, max_deg, vmax_deg_s)"
            )
        al, a, d = (_joint_value(path, i, j, s) for s in ("alpha", "a", "d"))
        off = _joint_value(path, i, j, "offset") or 0.0
        mn, mx = _joint_value(path, i, j, "min"), _joint_value(path, i, j, "max")
        vmax = _joint_value(path, i, j, "vmax")
        mn = -math.inf if mn is None else mn
        mx = math.inf if mx is None else mx
        if not mn < mx:
            raise InputError(f"{path}: joint {i}: min ({mn / DEG:g} deg) must be below max "
                             f"({mx / DEG:g} deg)")
        if vmax is not None and vmax <= 0:
            raise InputError(f"{path}: joint {i}: vmax must be positive, got {vmax / DEG:g} deg/s")
        rows.append((al, a, d, off))
        lo.append(mn)
        hi.append(mx)
        vm.append(math.inf if vmax is None else vmax)
    name = str(doc.get("name", path.stem))
    return SerialRobot.from_dh(name, rows, lower=lo, upper=hi, vmax=vm, source=str(path))


# --- URDF ------------------------------------------------------------------------------------


def matrix_from_urdf_rpy(rpy) -> np.ndarray:
    """URDF ``rpy``: fixed-axis roll-pitch-yaw, ``R = Rz(yaw)·Ry(pitch)·Rx(roll)``, (3, 3).

    Note this is not the Mecademic mobile-XYZ convention.
    """
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def urdf_rpy_from_matrix(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`matrix_from_urdf_rpy` (roll = 0 at pitch = ±90°), rad."""
    R = np.asarray(R, dtype=float)
    cp = math.hypot(R[0, 0], R[1, 0])
    pitch = math.atan2(-R[2, 0], cp)
    if cp > 1e-9:
        return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])
    return 0.0, pitch, math.atan2(-R[0, 1], R[1, 1])


def rotation_z_onto(axis) -> np.ndarray:
    """A rotation R with ``R @ [0, 0, 1] == axis/|axis|``, (3, 3); the identity for +z.

    Built by Gram–Schmidt from the base x axis (y when the axis is close to ±x), which is
    well conditioned for every direction, including ones within 1e-12 of −z where the
    shortest-arc (Rodrigues) formula divides by ~0. Which x the joint frame gets does not
    matter: the next fixed transform undoes it.
    """
    z = np.asarray(axis, dtype=float)
    z = z / np.linalg.norm(z)
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = ref - (ref @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _floats(path: Path, where: str, text: str | None, default: tuple[float, ...]) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=float)
    try:
        vals = [float(t) for t in text.split()]
    except ValueError:
        raise InputError(f"{path}: {where}: {text!r} is not a list of numbers") from None
    if len(vals) != len(default) or not all(math.isfinite(v) for v in vals):
        raise InputError(f"{path}: {where}: expected {len(default)} finite numbers, got {text!r}")
    return np.array(vals)


def _homogeneous(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _movable_below(link: str, by_parent: dict, seen: frozenset = frozenset()) -> bool:
    """True if any revolute/continuous joint hangs below ``link``."""
    if link in seen:
        return False
    for j in by_parent.get(link, []):
        if j.get("type") != "fixed" or _movable_below(j.find("child").get("link"), by_parent,
                                                       seen | {link}):
            return True
    return False


def _next_joint(path: Path, link: str, by_parent: dict) -> ET.Element:
    """The joint that continues the chain below ``link``.

    Side branches made only of fixed joints (a camera, a marker) are ignored; two branches
    with moving joints, or several fixed leaves after the last joint, are refused.
    """
    kids = by_parent[link]
    if len(kids) == 1:
        return kids[0]
    moving = [j for j in kids
              if j.get("type") != "fixed" or _movable_below(j.find("child").get("link"), by_parent)]
    names = ", ".join(repr(j.get("name", "?")) for j in (moving or kids))
    if len(moving) == 1:
        return moving[0]
    if moving:
        raise InputError(f"{path}: link {link!r} branches into joints {names}; only serial "
                         "chains are supported")
    raise InputError(f"{path}: link {link!r} has several fixed children ({names}): cannot tell "
                     "which one is the flange; keep only one")


def robot_from_urdf(path: str | Path) -> SerialRobot:
    """Load a serial chain of revolute joints from a URDF.

    Each revolute joint's frame is the URDF child-link frame rotated so that the joint axis
    is its local z; fixed joints are folded into the neighbouring transforms, and the last
    link of the chain is the flange. URDF has no joint offsets: q is the URDF joint value.

    Raises
    ------
    InputError
        For non-serial trees, prismatic/floating/planar joints, or malformed elements,
        naming the file and the joint.
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    except ET.ParseError as exc:
        raise InputError(f"{path}: not valid XML ({exc})") from None
    if root.tag != "robot":
        raise InputError(f"{path}: root element is <{root.tag}>, expected <robot>")
    links = [lk.get("name") for lk in root.findall("link")]
    by_parent: dict[str, list[ET.Element]] = {}
    children = set()
    for j in root.findall("joint"):
        name = j.get("name", "?")
        jtype = j.get("type", "")
        if jtype not in ("revolute", "continuous", "fixed"):
            raise InputError(
                f"{path}: joint {name!r} is {jtype or 'untyped'}; only revolute, continuous and "
                "fixed joints are supported"
            )
        if j.find("mimic") is not None:
            raise InputError(f"{path}: joint {name!r} mimics another joint; mimic joints are not "
                             "supported (each joint must be independent)")
        par, chi = j.find("parent"), j.find("child")
        if par is None or chi is None or not par.get("link") or not chi.get("link"):
            raise InputError(f"{path}: joint {name!r} needs <parent link=...> and <child link=...>")
        p, c = par.get("link"), chi.get("link")
        if c in children:
            raise InputError(f"{path}: link {c!r} is the child of two joints")
        by_parent.setdefault(p, []).append(j)
        children.add(c)
    if not by_parent:
        raise InputError(f"{path}: no joints")
    roots = [lk for lk in (links or list(by_parent)) if lk not in children]
    roots = [r for r in roots if r in by_parent] or roots
    if len(roots) != 1:
        raise InputError(f"{path}: expected one root link, found {len(roots)} ({', '.join(roots)})")

    fixed, lower, upper, vmax = [], [], [], []
    R_prev = np.eye(3)  # alignment of the previous joint frame relative to its link frame
    chain = np.eye(4)  # fixed transforms accumulated since the last revolute joint's link
    link = roots[0]
    seen = {link}
    while link in by_parent:
        j = _next_joint(path, link, by_parent)
        name = j.get("name", "?")
        org = j.find("origin")
        xyz = _floats(path, f"joint {name!r} origin xyz", None if org is None else org.get("xyz"),
                      (0.0, 0.0, 0.0))
        rpy = _floats(path, f"joint {name!r} origin rpy", None if org is None else org.get("rpy"),
                      (0.0, 0.0, 0.0))
        chain = chain @ _homogeneous(matrix_from_urdf_rpy(rpy), xyz)
        if j.get("type") != "fixed":
            ax = j.find("axis")
            axis = _floats(path, f"joint {name!r} axis", None if ax is None else ax.get("xyz"),
                           (1.0, 0.0, 0.0))  # the URDF default axis is x
            if np.linalg.norm(axis) < 1e-12:
                raise InputError(f"{path}: joint {name!r}: axis is zero")
            R_al = rotation_z_onto(axis)
            F = _homogeneous(R_prev.T, np.zeros(3)) @ chain @ _homogeneous(R_al, np.zeros(3))
            fixed.append(F)
            lo, hi, vm = -math.inf, math.inf, math.inf
            lim = j.find("limit")
            if lim is not None:
                try:
                    if j.get("type") == "revolute":
                        lo = float(lim.get("lower", "0"))
                        hi = float(lim.get("upper", "0"))
                    if lim.get("velocity") is not None:
                        vm = float(lim.get("velocity"))
                except ValueError:
                    raise InputError(f"{path}: joint {name!r}: <limit> values must be numbers") from None
                if j.get("type") == "revolute" and not lo < hi:
                    raise InputError(f"{path}: joint {name!r}: limit lower ({lo}) must be below "
                                     f"upper ({hi}) rad")
                if vm <= 0:
                    vm = math.inf  # URDF files often say velocity="0" for "not given"
            elif j.get("type") == "revolute":
                raise InputError(f"{path}: joint {name!r}: a revolute joint needs <limit>")
            lower.append(lo)
            upper.append(hi)
            vmax.append(vm)
            R_prev = R_al
            chain = np.eye(4)
        link = j.find("child").get("link")
        if link in seen:
            raise InputError(f"{path}: the chain loops back to link {link!r}")
        seen.add(link)
    if not fixed:
        raise InputError(f"{path}: the chain has no revolute joints")
    T_last_flange = _homogeneous(R_prev.T, np.zeros(3)) @ chain
    n = len(fixed)
    return SerialRobot(
        name=root.get("name") or path.stem,
        fixed=np.stack(fixed),
        offsets=np.zeros(n),
        lower=np.array(lower),
        upper=np.array(upper),
        vmax=np.array(vmax),
        T_last_flange=T_last_flange,
        dh=None,
        source=str(path),
    )


def urdf_from_robot(robot: SerialRobot) -> str:
    """A URDF text of ``robot`` whose joint values equal the robot's own q.

    The joint offsets are folded into each joint origin (``F_i·RotZ(offset_i)``: the
    rotation commutes with the joint's own RotZ), every axis is ``0 0 1`` and a fixed
    joint carries ``T_last_flange`` to a link named ``flange``.
    """
    def origin(T: np.ndarray) -> str:
        r, p, y = urdf_rpy_from_matrix(T[:3, :3])
        x = [float(v) for v in T[:3, 3]]
        return f'<origin xyz="{x[0]!r} {x[1]!r} {x[2]!r}" rpy="{r!r} {p!r} {y!r}"/>'

    from xml.sax.saxutils import quoteattr

    lines = ['<?xml version="1.0"?>', f"<robot name={quoteattr(robot.name)}>",
             '  <link name="base"/>']
    for i in range(robot.n):
        c, s = math.cos(robot.offsets[i]), math.sin(robot.offsets[i])
        Rz = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
        parent = "base" if i == 0 else f"link{i}"
        bounded = np.isfinite(robot.lower[i]) and np.isfinite(robot.upper[i])
        jtype = "revolute" if bounded else "continuous"
        lim = []
        if bounded:
            lim.append(f'lower="{float(robot.lower[i])!r}" upper="{float(robot.upper[i])!r}"')
        if np.isfinite(robot.vmax[i]):
            lim.append(f'velocity="{float(robot.vmax[i])!r}"')
        lines += [
            f'  <link name="link{i + 1}"/>',
            f'  <joint name="joint{i + 1}" type="{jtype}">',
            f'    <parent link="{parent}"/>',
            f'    <child link="link{i + 1}"/>',
            f"    {origin(robot.fixed[i] @ Rz)}",
            '    <axis xyz="0 0 1"/>',
        ]
        if lim:
            lines.append(f'    <limit effort="0" {" ".join(lim)}/>')
        lines.append("  </joint>")
    lines += [
        '  <link name="flange"/>',
        '  <joint name="flange_joint" type="fixed">',
        f'    <parent link="link{robot.n}"/>',
        '    <child link="flange"/>',
        f"    {origin(robot.T_last_flange)}",
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(lines) + "\n"
