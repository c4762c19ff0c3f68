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

URDF, parsed by Pinocchio's own parser (urdfdom): a chain of ``revolute``/``continuous``
joints, with any ``fixed`` joints folded into the neighbouring transforms; the last link of the
chain is the flange. Side branches made only of fixed joints (sensors, markers) are ignored.
Joint axes may point anywhere: each joint's frame is rotated so that its axis becomes the local
z axis. Pinocchio is imported only when a URDF is loaded (it takes a while to import).

:func:`load_robot_model` picks the loader from the file's extension.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from dentical.errors import InputError
from dentical.io.csvio import MAX_JOINTS
from dentical.io.units import DEG, MM
from dentical.kinematics.robot import SerialRobot, meca500_r3
from dentical.kinematics.rotations import matrix_from_z_axis, transform_from, urdf_rpy_from_matrix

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


def load_robot_model(path: str | Path | None) -> SerialRobot:
    """Load a robot model file: a DH table in TOML or a URDF; None gives the Meca500 R3.

    Raises
    ------
    InputError
        If the file is missing, has another extension, or does not load.
    """
    if path is None:
        return meca500_r3()
    p = Path(path)
    if not p.exists():
        raise InputError(f"{path}: no such robot model file")
    if p.is_dir():
        raise InputError(f"{path}: is a directory, expected a robot model file")
    suffix = p.suffix.lower()
    if suffix == ".toml":
        robot = robot_from_dh_toml(p)
    elif suffix in (".urdf", ".xml"):
        robot = robot_from_urdf(p)
    else:
        raise InputError(f"{path}: robot model must be a DH table (.toml) or a URDF (.urdf)")
    if robot.n > MAX_JOINTS:
        # the joint columns of recordings stop at j{MAX_JOINTS}: one limit for models and files
        raise InputError(f"{path}: {robot.n} joints; dentical handles serial arms of up to "
                         f"{MAX_JOINTS} joints")
    return robot


# --- URDF ------------------------------------------------------------------------------------

_URDF_JOINT_TYPES = ("revolute", "continuous", "fixed")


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


def _check_urdf_xml(path: Path, root: ET.Element) -> dict[str, set[str]]:
    """dentical's checks of the URDF text, made before Pinocchio parses it.

    They refuse, with one-line messages naming the file and the joint, what Pinocchio's parser
    accepts but a :class:`SerialRobot` cannot be (prismatic, floating and planar joints; mimic
    joints, which it would make independent; a zero axis, which it would normalise to NaN; a
    link with two parent joints, which garbles its model), and what it refuses only with a
    bare ``ValueError`` after printing to stderr (unknown joint types, malformed or non-finite
    numbers, a revolute joint without ``<limit>``, loops, several root links).

    Returns
    -------
    dict
        ``parents`` and ``children``: the links that are a joint's parent or child.
    """
    if root.tag != "robot":
        raise InputError(f"{path}: root element is <{root.tag}>, expected <robot>")
    parent_of: dict[str, str] = {}  # child link -> parent link
    parents: dict[str, None] = {}  # insertion-ordered set
    joints = root.findall("joint")
    for j in joints:
        name = j.get("name", "?")
        jtype = j.get("type", "")
        if jtype not in _URDF_JOINT_TYPES:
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
        if c in parent_of:
            raise InputError(f"{path}: link {c!r} is the child of two joints")
        parent_of[c] = p
        parents[p] = None
        org = j.find("origin")
        for key in ("xyz", "rpy"):
            _floats(path, f"joint {name!r} origin {key}", None if org is None else org.get(key),
                    (0.0, 0.0, 0.0))
        if jtype == "fixed":
            continue
        ax = j.find("axis")
        axis = _floats(path, f"joint {name!r} axis", None if ax is None else ax.get("xyz"),
                       (1.0, 0.0, 0.0))  # the URDF default axis is x
        if np.linalg.norm(axis) < 1e-12:
            raise InputError(f"{path}: joint {name!r}: axis is zero")
        lim = j.find("limit")
        if lim is None:
            if jtype == "revolute":
                raise InputError(f"{path}: joint {name!r}: a revolute joint needs <limit>")
            continue
        try:
            values = {k: float(lim.get(k)) for k in ("lower", "upper", "velocity", "effort")
                      if lim.get(k) is not None}
        except ValueError:
            raise InputError(f"{path}: joint {name!r}: <limit> values must be numbers") from None
        bad = [k for k, v in values.items() if not math.isfinite(v)]
        if bad:
            raise InputError(f"{path}: joint {name!r}: <limit> {bad[0]}={lim.get(bad[0])!r} is not "
                             "finite (a joint without position limits is type=\"continuous\"; "
                             "velocity 0 means no speed limit)")
        if values.get("velocity", 0.0) < 0:
            raise InputError(f"{path}: joint {name!r}: <limit> velocity must not be negative "
                             "(0 means no limit)")
    if not joints:
        raise InputError(f"{path}: no joints")
    for start in parent_of:
        seen, link = set(), start
        while link in parent_of:
            if link in seen:
                raise InputError(f"{path}: the chain loops back to link {link!r}")
            seen.add(link)
            link = parent_of[link]
    roots = [lk for lk in parents if lk not in parent_of]
    if len(roots) != 1:
        raise InputError(f"{path}: expected one root link, found {len(roots)} ({', '.join(roots)})")
    return {"parents": set(parents), "children": set(parent_of)}


def _urdf_for_pinocchio(path: Path, root: ET.Element, links: dict[str, set[str]]) -> str:
    """The URDF text handed to Pinocchio, with what dentical has always accepted made valid.

    urdfdom, Pinocchio's parser, also refuses links that no joint connects (a second root),
    joints naming undeclared links, a robot without a name and a ``<limit>`` without
    ``velocity`` or ``effort``. Those links are dropped or declared, the name defaults to
    the file's stem, and the missing limits are written as 0 (for velocity: no limit).
    """
    used = links["parents"] | links["children"]
    for lk in root.findall("link"):
        if lk.get("name") not in used:
            root.remove(lk)
    declared = {lk.get("name") for lk in root.findall("link")}
    for name in sorted(used - declared):
        ET.SubElement(root, "link", {"name": name})
    if not root.get("name"):
        root.set("name", path.stem)
    for lim in root.iterfind("joint/limit"):
        lim.attrib.setdefault("effort", "0")
        lim.attrib.setdefault("velocity", "0")
    return ET.tostring(root, encoding="unicode")


def _call_quietly(fn, *args):
    """``fn(*args)`` with file descriptors 1 and 2 sent to a temporary file.

    Pinocchio's URDF parser (urdfdom) prints its errors from C++ straight to stderr, which
    ``contextlib.redirect_stderr`` cannot catch. The redirection is process-wide for the
    duration of the call, so output of other threads in that time is discarded too.
    Returns ``(result, exception, printed text)``; exactly one of result and exception is None.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    with tempfile.TemporaryFile() as tmp:
        saved: list[tuple[int, int]] = []
        try:
            for fd in (1, 2):
                saved.append((fd, os.dup(fd)))
                os.dup2(tmp.fileno(), fd)
        except OSError:
            pass  # a closed descriptor: nothing can reach the terminal through it anyway
        try:
            result, error = fn(*args), None
        except Exception as exc:  # Boost.Python maps C++ exceptions to several types
            result, error = None, exc
        finally:
            for fd, old in saved:
                os.dup2(old, fd)
                os.close(old)
        tmp.seek(0)
        text = tmp.read().decode("utf-8", errors="replace")
    return result, error, text


def _parser_error(text: str, exc: BaseException) -> str:
    """The first ``Error:`` line urdfdom printed, else the exception's message, on one line."""
    for line in text.splitlines():
        if line.strip().startswith("Error:"):
            return " ".join(line.strip()[len("Error:"):].split())
    return " ".join(str(exc).split()) or type(exc).__name__


def _next_joint_frame(path: Path, frames, link: int, below: list[int], moving_below) -> int:
    """The joint frame that continues the chain below link frame ``link``.

    Side branches made only of fixed joints (a camera, a marker) are ignored; two branches
    with moving joints, or several fixed leaves after the last joint, are refused.
    """
    if len(below) == 1:
        return below[0]
    moving = [k for k in below if moving_below(k)]
    names = ", ".join(repr(frames[k].name) for k in (moving or below))
    if len(moving) == 1:
        return moving[0]
    lname = frames[link].name
    if moving:
        raise InputError(f"{path}: link {lname!r} branches into joints {names}; only serial "
                         "chains are supported")
    raise InputError(f"{path}: link {lname!r} has several fixed children ({names}): cannot tell "
                     "which one is the flange; keep only one")


def _robot_from_pinocchio(path: Path, model, name: str, order: dict[str, int]) -> SerialRobot:
    """Convert a Pinocchio model of a serial chain to a :class:`SerialRobot`.

    Pinocchio folds fixed joints into the joint placements and keeps them, and every link, as
    frames. The frame tree (each frame's ``parentFrame``) is walked from the root link: the
    moving joints must follow each other, side branches of fixed joints are skipped, and the
    link the walk ends on is the flange. Each joint's frame is then rotated so that its axis
    (read from its motion subspace) becomes the local z axis.
    """
    import pinocchio as pin

    frames = model.frames
    kids: dict[int, list[int]] = {}
    for k in range(1, len(frames)):
        kids.setdefault(frames[k].parentFrame, []).append(k)
    JOINT, FIXED, BODY = pin.FrameType.JOINT, pin.FrameType.FIXED_JOINT, pin.FrameType.BODY

    def joints_below(link: int) -> list[int]:  # in the file's order, for the messages
        ks = [k for k in kids.get(link, []) if frames[k].type in (JOINT, FIXED)]
        return sorted(ks, key=lambda k: order.get(frames[k].name, len(order)))

    def moving_below(frame: int) -> bool:  # a moving joint at or below this frame
        todo = [frame]
        while todo:
            k = todo.pop()
            if frames[k].type == JOINT:
                return True
            todo += kids.get(k, [])
        return False

    link = next(k for k in kids.get(0, []) if frames[k].type == BODY)
    chain = []
    while below := joints_below(link):
        j = _next_joint_frame(path, frames, link, below, moving_below)
        if frames[j].type == JOINT:
            chain.append(frames[j].parentJoint)
        link = next(k for k in kids.get(j, []) if frames[k].type == BODY)
    if not chain:
        raise InputError(f"{path}: the chain has no revolute joints")
    if chain != list(range(1, model.njoints)) or frames[link].parentJoint != chain[-1]:
        raise InputError(f"{path}: the moving joints do not form one serial chain")

    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    fixed, lower, upper, vmax = [], [], [], []
    R_prev = np.eye(3)  # alignment of the previous joint frame relative to its link frame
    for i in chain:
        jname = model.names[i]
        jm = model.joints[i]
        S = np.asarray(data.joints[i].S, dtype=float).reshape(6, -1)
        if jm.nv != 1 or jm.nq not in (1, 2) or np.linalg.norm(S[:3, 0]) > 1e-12:
            raise InputError(f"{path}: joint {jname!r} is not a revolute joint")
        R_al = matrix_from_z_axis(S[3:, 0])
        M = model.jointPlacements[i]
        fixed.append(transform_from(R_prev.T @ M.rotation @ R_al, R_prev.T @ M.translation))
        if jm.nq == 1:  # revolute; continuous joints are (cos, sin) pairs in Pinocchio
            lo = float(model.lowerPositionLimit[jm.idx_q])
            hi = float(model.upperPositionLimit[jm.idx_q])
            if not lo < hi:
                raise InputError(f"{path}: joint {jname!r}: limit lower ({lo}) must be below "
                                 f"upper ({hi}) rad")
        else:
            lo, hi = -math.inf, math.inf
        vm = float(model.velocityLimit[jm.idx_v])
        lower.append(lo)
        upper.append(hi)
        vmax.append(vm if vm > 0 else math.inf)  # URDF files often say velocity="0" for "not given"
        R_prev = R_al
    P = frames[link].placement
    n = len(chain)
    return SerialRobot(
        name=name,
        fixed=np.stack(fixed),
        offsets=np.zeros(n),
        lower=np.array(lower),
        upper=np.array(upper),
        vmax=np.array(vmax),
        T_last_flange=transform_from(R_prev.T @ P.rotation, R_prev.T @ P.translation),
        dh=None,
        source=str(path),
    )


def robot_from_urdf(path: str | Path) -> SerialRobot:
    """Load a serial chain of revolute joints from a URDF, parsed by Pinocchio.

    dentical first checks the XML itself (:func:`_check_urdf_xml`), then Pinocchio's parser
    builds the model, quietly, and the model is converted (:func:`_robot_from_pinocchio`):
    fixed joints are folded into the neighbouring transforms, side branches made only of
    fixed joints are ignored, and the last link of the chain is the flange. Each joint's frame
    is its URDF child-link frame rotated so that the joint axis is its local z. URDF has no
    joint offsets: q is the URDF joint value. A ``velocity`` of 0 means no speed limit.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    SerialRobot
        Lengths in m, angles in rad; ``dh`` is None.

    Raises
    ------
    InputError
        One line naming the file (and the joint or link): for malformed XML or numbers,
        non-serial trees, loops, prismatic/floating/planar/mimic joints, a revolute joint
        without ``<limit>``, a zero axis, a chain without revolute joints, or anything else
        Pinocchio's parser refuses.
    """
    path = Path(path)
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InputError(f"{path}: not valid XML ({exc})") from None
    links = _check_urdf_xml(path, root)
    name = root.get("name") or path.stem
    order = {j.get("name"): i for i, j in enumerate(root.findall("joint"))}
    xml = _urdf_for_pinocchio(path, root, links)

    import pinocchio as pin

    model, error, printed = _call_quietly(pin.buildModelFromXML, xml)
    if error is not None:
        raise InputError(f"{path}: Pinocchio cannot read this URDF: {_parser_error(printed, error)}")
    return _robot_from_pinocchio(path, model, name, order)


def urdf_from_robot(robot: SerialRobot) -> str:
    """A URDF text of ``robot`` whose joint values equal the robot's own q.

    The joint offsets are folded into each joint origin (``F_i·RotZ(offset_i)``: the
    rotation commutes with the joint's own RotZ), every axis is ``0 0 1`` and a fixed
    joint carries ``T_last_flange`` to a link named ``flange``. Joints with both limits are
    ``revolute`` (with ``velocity="0"`` when the speed is unlimited, as URDF needs a
    velocity), the others ``continuous``.
    """
    def origin(T: np.ndarray) -> str:
        r, p, y = (float(v) for v in urdf_rpy_from_matrix(T[:3, :3]))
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
        elif bounded:
            lim.append('velocity="0"')  # urdfdom needs one; dentical reads 0 as "no limit"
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
