"""Cross-check FK and Jacobians: numpy, Pinocchio and sympy-generated code, and finite differences.

At N random configurations within the joint limits, every method computes the flange and
tool poses and three Jacobians (Jg0 and Jg6 at the flange, and the tool Jacobian at the TRF
origin in TRF axes). Each pair of methods is compared, and every Jacobian against central
finite differences of the numpy FK (plus numpy's analytic Jacobian, at the TRF, against
differences of the Euler angles where |β| ≤ 80°):

* linear columns ``(p(q + h·e_i) − p(q − h·e_i)) / 2h``;
* angular columns ``log(R(q + h·e_i)·R(q − h·e_i)ᵀ) / 2h`` (the rotation vector, in base axes),
  then rotated into the flange or tool axes for Jg6 and the tool Jacobian.

With h = 1e-6 rad the truncation error is ~h²·|p'''| ≈ 1e-13 m/rad and the rounding error
~ε·|p|/h ≈ 1e-10 m/rad, far inside the tolerances.

Tolerances (max |difference| of any entry at any configuration):

* FK between methods: position 1e-9 mm, rotation-matrix entries 1e-12;
* Jacobians between methods: 1e-9 (mm/rad for linear rows, rad/rad for angular rows);
* Jacobians against finite differences: 1e-6 (same units).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from dentical.io.units import MM, pose_mecademic_from_si, pose_si_from_mecademic
from dentical.kinematics.forward import T_base_tool, T_flange_tool_from_trf
from dentical.kinematics.jacobian import fk_and_jacobian
from dentical.kinematics.robot import SerialRobot
from dentical.kinematics.rotations import pose_from_transform, rotvec_from_matrix, skew

#: a representative tool (SetTrf, mm and deg) used when none is given, so the tool rows differ
#: from the flange rows: 120 mm out, off-axis, and tilted about all three axes
TEST_TRF_MM_DEG = (10.0, -5.0, 120.0, 20.0, -30.0, 45.0)

QUANTITIES = (
    ("flange position", "mm"),
    ("flange rotation", "1"),
    ("tool position", "mm"),
    ("tool rotation", "1"),
    ("Jg0 (flange, base axes)", "mm/rad, rad/rad"),
    ("Jg6 (flange, flange axes)", "mm/rad, rad/rad"),
    ("J tool (TRF origin, TRF axes)", "mm/rad, rad/rad"),
    ("J analytic (TRF origin, Euler rates)", "mm/rad, rad/rad"),
)

#: the analytic Jacobian is compared only where |β| ≤ this (deg): it is singular at β = ±90°
ANALYTIC_MAX_BETA_DEG = 80.0


@dataclass(frozen=True)
class Tolerances:
    """Pass thresholds; see the module docstring for units."""

    fk_position_mm: float = 1e-9
    fk_rotation: float = 1e-12
    jacobian_methods: float = 1e-9
    jacobian_fd: float = 1e-6
    fd_step_rad: float = 1e-6


@dataclass
class CheckRow:
    """One comparison: the largest deviation of ``quantity`` between methods ``a`` and ``b``."""

    quantity: str
    a: str
    b: str
    max_deviation: float
    tolerance: float
    unit: str
    ok: bool
    worst_q_deg: list[float] = field(default_factory=list)


@dataclass
class CheckResult:
    """All comparisons, with the settings that produced them."""

    robot: str
    n: int
    seed: int
    trf_mm_deg: list[float]
    methods: list[str]
    rows: list[CheckRow]
    tolerances: Tolerances
    seconds: float
    notes: list[str]

    @property
    def passed(self) -> bool:
        return all(r.ok for r in self.rows)

    def failures(self) -> list[CheckRow]:
        return [r for r in self.rows if not r.ok]

    def to_dict(self) -> dict:
        d = asdict(self)
        d["passed"] = self.passed
        return d


def fd_jacobian_base(fk: Callable[[np.ndarray], np.ndarray], q: np.ndarray, h: float) -> np.ndarray:
    """Central-difference geometric Jacobian (base axes) of ``fk``: (N, n) → (N, 6, n), SI.

    ``fk`` maps (M, n) joint arrays to (M, 4, 4) transforms.
    """
    N, n = q.shape
    J = np.empty((N, 6, n))
    for i in range(n):
        dq = np.zeros(n)
        dq[i] = h
        Tp, Tm = fk(q + dq), fk(q - dq)
        J[:, :3, i] = (Tp[:, :3, 3] - Tm[:, :3, 3]) / (2 * h)
        dR = Tp[:, :3, :3] @ np.swapaxes(Tm[:, :3, :3], -1, -2)
        J[:, 3:, i] = rotvec_from_matrix(dR) / (2 * h)
    return J


def _to_own_axes(J_base: np.ndarray, R: np.ndarray) -> np.ndarray:
    """diag(Rᵀ, Rᵀ)·J for (N, 6, n) and (N, 3, 3)."""
    Rt = np.swapaxes(R, -1, -2)
    return np.concatenate([Rt @ J_base[:, :3], Rt @ J_base[:, 3:]], axis=1)


def _shift_to_tool(J6: np.ndarray, T_flange_tool: np.ndarray) -> np.ndarray:
    """Flange-axes Jacobian at the flange origin → tool Jacobian at the TRF origin, TRF axes."""
    R, r = T_flange_tool[:3, :3], T_flange_tool[:3, 3]
    v = J6[:, :3] - skew(r) @ J6[:, 3:]  # v_tool = v + ω × r
    return np.concatenate([R.T @ v, R.T @ J6[:, 3:]], axis=1)


def _method_results(robot, q, T_flange_tool, methods, notes):
    """Per method: dict of T_flange, T_tool (N, 4, 4) and Jg0, Jg6, J_tool (N, 6, n), SI."""
    out = {}
    if "numpy" in methods:
        Tf, J0 = fk_and_jacobian(robot, q, None, "base")
        _, J6 = fk_and_jacobian(robot, q, None, "flange")
        Tt, Jt = fk_and_jacobian(robot, q, T_flange_tool, "tool")
        out["numpy"] = dict(Tf=Tf, Tt=Tt, J0=J0, J6=J6, Jt=Jt)
    if "pinocchio" in methods:
        from dentical.kinematics.pinocchio_model import PinocchioKinematics

        pk = PinocchioKinematics(robot, T_flange_tool)
        Tf, J0 = pk.batch(q, "flange", "base")
        _, J6 = pk.batch(q, "flange")
        Tt, Jt = pk.batch(q, "tool")
        out["pinocchio"] = dict(Tf=Tf, Tt=Tt, J0=J0, J6=J6, Jt=Jt)
    if "symbolic" in methods:
        from dentical.kinematics.symbolic import generated_module

        Tf, J0, J6 = generated_module(robot).fk_jacobians(q)
        out["symbolic"] = dict(Tf=Tf, Tt=Tf @ T_flange_tool, J0=J0, J6=J6,
                               Jt=_shift_to_tool(J6, T_flange_tool))
    return out


def fd_jacobian_analytic(fk: Callable[[np.ndarray], np.ndarray], q: np.ndarray, h: float):
    """Central differences of ``[x, y, z, α, β, γ]`` (mobile XYZ): (N, n) → (N, 6, n), SI.

    Angle differences are wrapped into (−π, π] so that a step across ±180° is not a jump.
    """
    N, n = q.shape
    J = np.empty((N, 6, n))
    for i in range(n):
        dq = np.zeros(n)
        dq[i] = h
        d = pose_from_transform(fk(q + dq)) - pose_from_transform(fk(q - dq))
        d[:, 3:] = np.remainder(d[:, 3:] + np.pi, 2 * np.pi) - np.pi
        J[:, :, i] = d / (2 * h)
    return J


def _fd_results(robot, q, T_flange_tool, h):
    Tf = T_base_tool(robot, q)
    Tt = T_base_tool(robot, q, T_flange_tool)
    J0 = fd_jacobian_base(lambda x: T_base_tool(robot, x), q, h)
    Jt0 = fd_jacobian_base(lambda x: T_base_tool(robot, x, T_flange_tool), q, h)
    Ja = fd_jacobian_analytic(lambda x: T_base_tool(robot, x, T_flange_tool), q, h)
    return dict(J0=J0, J6=_to_own_axes(J0, Tf[:, :3, :3]), Jt=_to_own_axes(Jt0, Tt[:, :3, :3]),
                Ja=Ja, beta=pose_from_transform(Tt)[:, 4])


def _jac_dev(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Per-configuration max |difference|, linear rows in mm/rad and angular rows in rad/rad."""
    d = np.abs(A - B)
    return np.maximum(d[:, :3].max(axis=(1, 2)) / MM, d[:, 3:].max(axis=(1, 2)))


def check_kinematics(
    robot: SerialRobot,
    T_flange_tool: np.ndarray | None = None,
    n: int = 1000,
    seed: int = 0,
    tolerances: Tolerances | None = None,
    methods: tuple[str, ...] = ("numpy", "pinocchio", "symbolic"),
    on_step: Callable[[str], None] | None = None,
) -> CheckResult:
    """Compare every method pairwise and against finite differences at ``n`` configurations.

    Parameters
    ----------
    robot : SerialRobot
    T_flange_tool : array_like, shape (4, 4), optional
        TRF in the FRF (m). Default: :data:`TEST_TRF_MM_DEG`.
    n : int
        Number of configurations, uniform within the joint limits (±π where unbounded).
    seed : int
        Seed of ``numpy.random.default_rng``.
    methods : tuple of str
        Any of ``numpy``, ``pinocchio``, ``symbolic``. ``symbolic`` is skipped (with a note)
        for robots without a DH table.
    on_step : callable, optional
        Called with a short description before each stage (for progress display).

    Returns
    -------
    CheckResult
    """
    t0 = time.perf_counter()
    tol = tolerances or Tolerances()
    step = on_step or (lambda _msg: None)
    notes: list[str] = []
    if T_flange_tool is None:
        trf = list(TEST_TRF_MM_DEG)
        notes.append("no tool given: tool rows use the test TRF " + ",".join(f"{v:g}" for v in trf))
        T_flange_tool = T_flange_tool_from_trf(pose_si_from_mecademic(trf))
    else:
        p = pose_from_transform(np.asarray(T_flange_tool, dtype=float))
        trf = list(pose_mecademic_from_si(p))
    T_flange_tool = np.asarray(T_flange_tool, dtype=float)
    methods = tuple(methods)
    if "symbolic" in methods and robot.dh is None:
        methods = tuple(m for m in methods if m != "symbolic")
        notes.append("symbolic skipped: the robot model is a URDF, not a DH table")
    rng = np.random.default_rng(seed)
    q = robot.random_configurations(n, rng)
    step("computing FK and Jacobians (" + ", ".join(methods) + ")")
    res = _method_results(robot, q, T_flange_tool, methods, notes)
    step("finite differences")
    fd = _fd_results(robot, q, T_flange_tool, tol.fd_step_rad)
    step("comparing")
    rows: list[CheckRow] = []

    def add(qty, unit, a, b, dev, tolerance):
        k = int(np.argmax(dev))
        m = float(dev[k])
        rows.append(CheckRow(qty, a, b, m, tolerance, unit, bool(m <= tolerance),
                             [float(v) for v in np.degrees(q[k])]))

    names = list(res)
    pairs = [(names[i], names[j]) for i in range(len(names)) for j in range(i + 1, len(names))]
    for a, b in pairs:
        A, B = res[a], res[b]
        for key, label in (("Tf", "flange"), ("Tt", "tool")):
            dp = np.abs(A[key][:, :3, 3] - B[key][:, :3, 3]).max(axis=1) / MM
            dr = np.abs(A[key][:, :3, :3] - B[key][:, :3, :3]).max(axis=(1, 2))
            add(f"{label} position", "mm", a, b, dp, tol.fk_position_mm)
            add(f"{label} rotation", "1", a, b, dr, tol.fk_rotation)
        for key, (label, unit) in zip(("J0", "J6", "Jt"), QUANTITIES[4:]):
            add(label, unit, a, b, _jac_dev(A[key], B[key]), tol.jacobian_methods)
    for a in names:
        for key, (label, unit) in zip(("J0", "J6", "Jt"), QUANTITIES[4:]):
            add(label, unit, a, "finite differences", _jac_dev(res[a][key], fd[key]), tol.jacobian_fd)
    if "numpy" in names:
        # the analytic Jacobian (eq 3.15 of the thesis is wrong) against differences of the
        # Euler angles themselves, away from the β = ±90° singularity
        ok = np.abs(np.degrees(fd["beta"])) <= ANALYTIC_MAX_BETA_DEG
        if ok.any():
            _, Ja = fk_and_jacobian(robot, q[ok], T_flange_tool, "analytic")
            dev = np.zeros(n)
            dev[ok] = _jac_dev(Ja, fd["Ja"][ok])
            add(QUANTITIES[7][0], QUANTITIES[7][1], "numpy", "finite differences", dev,
                tol.jacobian_fd)
        skipped = int((~ok).sum())
        if skipped:
            notes.append(f"analytic Jacobian not compared at {skipped} configuration(s) with "
                         f"|β| > {ANALYTIC_MAX_BETA_DEG:g}° (singular at ±90°)")
    return CheckResult(
        robot=robot.name,
        n=n,
        seed=seed,
        trf_mm_deg=[float(v) for v in trf],
        methods=list(names),
        rows=rows,
        tolerances=tol,
        seconds=time.perf_counter() - t0,
        notes=notes,
    )
