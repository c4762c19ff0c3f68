"""Kinematics results at the edges (mm and degrees), shared by the CLI and scripts."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dentical.errors import InputError
from dentical.io.units import DEG, MM, pose_mecademic_from_si, pose_si_from_mecademic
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


def tool_transform_from_settrf(trf_mm_deg) -> np.ndarray | None:
    """``SetTrf(x, y, z, α, β, γ)`` values (mm, deg) → T_flange_tool (4, 4, m); None stays None."""
    if trf_mm_deg is None:
        return None
    return T_flange_tool_from_trf(pose_si_from_mecademic(trf_mm_deg))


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
    T_ft = tool_transform_from_settrf(trf_mm_deg)
    T, J = fk_and_jacobian(robot, q, T_ft, frame)
    warnings = limit_warnings(robot, q)
    if frame == "analytic":
        beta = np.arcsin(np.clip(T[0, 2], -1.0, 1.0))
        if abs(np.cos(beta)) < ANALYTIC_COS_BETA_MIN:
            raise InputError(
                f"analytic Jacobian undefined at beta = {np.degrees(beta):+.1f} deg "
                "(mobile-XYZ Euler rates are singular at beta = ±90 deg); use --frame base or tool"
            )
    # singular values of a geometric Jacobian do not depend on the frame; use the base one
    J_geo = J if frame != "analytic" else fk_and_jacobian(robot, q, T_ft, "base")[1]
    sigma = singular_values(J_geo)
    report = singularity_report(robot, q)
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
