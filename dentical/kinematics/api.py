"""Kinematics results at the edges (mm and degrees), shared by the CLI and scripts."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dentical.errors import InputError
from dentical.io.units import (
    DEG,
    MAX_ABS_ANGLE_DEG,
    MM,
    pose_mecademic_from_si,
    pose_si_from_mecademic,
)
from dentical.kinematics.forward import T_base_tool, T_flange_tool_from_trf
from dentical.kinematics.jacobian import (
    fk_and_jacobian,
    singular_values,
    singularity_report,
)
from dentical.kinematics.robot import SerialRobot
from dentical.kinematics.rotations import pose_from_transform

#: |cos β| below which the analytic (Euler-rate) Jacobian is refused
ANALYTIC_COS_BETA_MIN = 1e-6
#: |β| (deg) beyond which it is computed with a warning: E⁻¹ grows as 1/cos β
ANALYTIC_WARN_BETA_DEG = 85.0
#: joint angles beyond this (deg, ≈ 280 turns) are refused as input mistakes (usually a unit
#: slip) rather than computed; it sits far above every Meca500 limit, leaving room for J6's
#: multi-turn range on firmware 9 (docs/kinematics.md#joint-limits-and-speeds)
MAX_ABS_JOINT_DEG = MAX_ABS_ANGLE_DEG


def check_joint_magnitudes(q: np.ndarray, where: str = "") -> None:
    """Refuse implausible joint angles (q in rad, shape (..., n)) with a one-line InputError."""
    q = np.asarray(q, dtype=float)
    bad = np.argwhere(~(np.abs(q) <= MAX_ABS_JOINT_DEG * DEG))
    if len(bad):
        idx = tuple(bad[0])
        prefix = f"{where}: " if where else ("" if q.ndim == 1 else f"row {idx[0] + 1}: ")
        raise InputError(
            f"{prefix}j{idx[-1] + 1} = {q[idx] / DEG:.6g} deg is not a plausible joint angle "
            f"(|q| ≤ {MAX_ABS_JOINT_DEG:g} deg; joints are in degrees, or suffixed _rad)"
        )


def tool_transform_from_settrf(trf_mm_deg) -> np.ndarray | None:
    """``SetTrf(x, y, z, α, β, γ)`` values (mm, deg) → T_flange_tool (4, 4, m); None stays None."""
    if trf_mm_deg is None:
        return None
    return T_flange_tool_from_trf(pose_si_from_mecademic(trf_mm_deg))


def settrf_line(values_mm_deg) -> str:
    """``SetTrf(x,y,z,α,β,γ)`` with µm and millidegree resolution, ready to paste.

    Parameters
    ----------
    values_mm_deg : sequence of 6 float
        x, y, z in mm and α, β, γ in deg (mobile XYZ).
    """
    parts = []
    for i, v in enumerate(values_mm_deg):
        s = f"{round(float(v), 3) + 0.0:.3f}"
        parts.append("0" if i >= 3 and s == "0.000" else s)
    return "SetTrf(" + ",".join(parts) + ")"


def limit_warnings(robot: SerialRobot, q: np.ndarray, where: str = "") -> list[str]:
    """Human warnings for joints outside the robot's limits (q in rad)."""
    prefix = f"{where}: " if where else ""
    return [
        f"{prefix}j{j} = {v / DEG:.3f} deg is outside the {robot.name} limits "
        f"[{lo / DEG:.0f}, {hi / DEG:.0f}] deg (computed anyway)"
        for j, v, lo, hi in robot.limit_violations(q)
    ]


@dataclass
class FKResult:
    """Pose of the flange or tool in the base frame, in Mecademic units.

    Attributes
    ----------
    pose : ndarray, shape (..., 6)
        ``[x, y, z, α, β, γ]`` in mm and deg.
    matrix : ndarray, shape (..., 4, 4)
        Homogeneous transform with the translation in mm.
    frame : str
        ``"flange"`` or ``"tool"``.
    warnings : list of str
    """

    pose: np.ndarray
    matrix: np.ndarray
    frame: str
    warnings: list[str] = field(default_factory=list)


def forward_kinematics(robot: SerialRobot, q_deg, trf_mm_deg=None) -> FKResult:
    """FK for one (6,) or many (N, 6) joint sets given in degrees; the tool if ``trf`` is given."""
    q = np.asarray(q_deg, dtype=float) * DEG
    if q.shape[-1] != robot.n:
        raise InputError(f"expected {robot.n} joint values, got {q.shape[-1]}")
    check_joint_magnitudes(q)
    T = T_base_tool(robot, q, tool_transform_from_settrf(trf_mm_deg))
    warnings: list[str] = []
    if q.ndim == 1:
        warnings = limit_warnings(robot, q)
    Tm = T.copy()
    Tm[..., :3, 3] /= MM
    return FKResult(
        pose=pose_mecademic_from_si(pose_from_transform(T)),
        matrix=Tm,
        frame="tool" if trf_mm_deg is not None else "flange",
        warnings=warnings,
    )


def forward_kinematics_table(robot: SerialRobot, table, trf_mm_deg=None,
                             most_warnings: int = 5) -> FKResult:
    """Batch FK of every row of a joints table (``j1..jn``), validated row by row.

    Parameters
    ----------
    robot : SerialRobot
    table : dentical.io.csvio.Table
        With joint columns (read in SI: rad).
    trf_mm_deg : sequence of 6 float, optional
        The tool frame as SetTrf values (mm, deg); the flange without it.
    most_warnings : int
        Rows outside the joint limits are named up to this many, then counted.

    Returns
    -------
    FKResult
        Poses of shape (N, 6), with warnings naming the file lines outside the limits.

    Raises
    ------
    InputError
        An implausible joint angle, naming its line.
    """
    q = table.joints(robot.n)  # (N, n) rad
    absurd = np.flatnonzero(~np.all(np.abs(q) <= MAX_ABS_JOINT_DEG * DEG, axis=1))
    if len(absurd):
        check_joint_magnitudes(q[absurd[0]], table.where(absurd[0]))  # raises, naming the line
    outside = np.flatnonzero(~robot.within_limits(q))  # vectorised: 100 000 rows stay fast
    warnings = [limit_warnings(robot, q[i], table.where(i))[0] for i in outside[:most_warnings]]
    if len(outside) > most_warnings:
        warnings.append(f"{len(outside)} rows in all have joints outside the limits")
    res = forward_kinematics(robot, q / DEG, trf_mm_deg)
    res.warnings = warnings
    return res


@dataclass
class JacobianResult:
    """A Jacobian at the edges: linear rows in mm/rad, angular rows in rad/rad.

    Attributes
    ----------
    frame : str
    jacobian : ndarray, shape (6, n)
    sigma : ndarray, shape (6,)
        Singular values of the length-scaled SI Jacobian (see ``singular_values``).
    singularities : list of str
        Meca500 singularity families within a few degrees ("wrist", "elbow", "shoulder").
    report : SingularityReport
    warnings : list of str
    """

    frame: str
    jacobian: np.ndarray
    sigma: np.ndarray
    singularities: list[str]
    report: object
    warnings: list[str] = field(default_factory=list)


def jacobian_at(robot: SerialRobot, q_deg, frame: str, trf_mm_deg=None) -> JacobianResult:
    """Jacobian of one configuration (deg) in ``frame``; refuses the analytic one at β = ±90°."""
    q = np.asarray(q_deg, dtype=float).reshape(-1) * DEG
    if q.shape[0] != robot.n:
        raise InputError(f"expected {robot.n} joint values, got {q.shape[0]}")
    check_joint_magnitudes(q)
    T_flange_tool = tool_transform_from_settrf(trf_mm_deg)
    T, J = fk_and_jacobian(robot, q, T_flange_tool, frame)
    warnings = limit_warnings(robot, q)
    if frame == "analytic":
        # cos β = |first row of R without its last entry|, exact near ±90° where asin is not
        cos_beta = float(np.hypot(T[0, 0], T[0, 1]))
        beta_deg = float(np.degrees(np.arctan2(T[0, 2], cos_beta)))
        if cos_beta < ANALYTIC_COS_BETA_MIN:
            raise InputError(
                f"analytic Jacobian undefined at beta = {beta_deg:+.1f} deg "
                "(mobile-XYZ Euler rates are singular at beta = ±90 deg); use the base or tool frame",
                remedy="frame",
            )
        if abs(beta_deg) > ANALYTIC_WARN_BETA_DEG:
            warnings.append(
                f"beta = {beta_deg:+.3f} deg is near ±90 deg: the Euler-rate rows are amplified "
                f"by 1/cos(beta) = {1 / cos_beta:.3g}; prefer the base or tool frame"
            )
    # singular values of a geometric Jacobian do not depend on the frame; use the base one
    J_geo = J if frame != "analytic" else fk_and_jacobian(robot, q, T_flange_tool, "base")[1]
    sigma = singular_values(J_geo)
    report = singularity_report(robot, q, sigma)  # one SVD, at the same point as J
    Jout = J.copy()
    Jout[:3] /= MM
    return JacobianResult(
        frame=frame,
        jacobian=Jout,
        sigma=sigma,
        singularities=report.near(),
        report=report,
        warnings=warnings,
    )
