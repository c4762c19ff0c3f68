"""Serial-arm models: :class:`SerialRobot` and the built-in Meca500 R3 modified-DH table.

DH tables in TOML and URDFs are loaded into a :class:`SerialRobot` by
:mod:`dentical.kinematics.model_files` (which imports this module, never the reverse).

Every model is reduced to one representation, :class:`SerialRobot`: per joint a fixed
transform followed by a rotation about the joint's local z axis. For modified (Craig) DH,
``T_{i-1,i} = RotX(α_{i-1})·TransX(a_{i-1})·TransZ(d_i)·RotZ(θ_i)`` with ``θ_i = q_i + offset_i``
(TransZ and RotZ commute). All numbers are SI (m, rad, rad/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dentical.io.units import DEG, MM

#: Meca500 R3 modified DH rows: α_{i-1} [deg], a_{i-1} [mm], d_i [mm], offset_i [deg]
#: (docs/kinematics.md#the-dh-table; the thesis table omits the offsets of joints 2 and 6).
MECA500_DH_MM_DEG = (
    (0.0, 0.0, 135.0, 0.0),
    (-90.0, 0.0, 0.0, -90.0),
    (0.0, 135.0, 0.0, 0.0),
    (-90.0, 38.0, 120.0, 0.0),
    (90.0, 0.0, 0.0, 0.0),
    (-90.0, 0.0, 70.0, 180.0),
)
#: Meca500 R3 joint limits [deg]
MECA500_LIMITS_DEG = (
    (-175.0, 175.0),
    (-70.0, 90.0),
    (-135.0, 70.0),
    (-170.0, 170.0),
    (-115.0, 115.0),
    (-180.0, 180.0),
)
#: Meca500 R3 MoveJointsVel speed limits [deg/s]
MECA500_VMAX_DEG_S = (150.0, 150.0, 180.0, 300.0, 300.0, 500.0)


def dh_fixed_transform(alpha: float, a: float, d: float) -> np.ndarray:
    """Fixed part ``RotX(α)·TransX(a)·TransZ(d)`` of a modified-DH link (m, rad), shape (4, 4)."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [1.0, 0.0, 0.0, a],
            [0.0, ca, -sa, -sa * d],
            [0.0, sa, ca, ca * d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


@dataclass(frozen=True)
class SerialRobot:
    """A serial arm of revolute joints, each rotating about its own local z axis.

    Attributes
    ----------
    name : str
    fixed : ndarray, shape (n, 4, 4)
        ``T_{i-1,i}`` at θ_i = 0, before the joint's rotation (m).
    offsets : ndarray, shape (n,)
        θ_i = q_i + offsets_i (rad), so that q equals the robot's own joint readings.
    lower, upper : ndarray, shape (n,)
        Joint limits (rad).
    vmax : ndarray, shape (n,)
        Joint speed limits (rad/s).
    T_last_flange : ndarray, shape (4, 4)
        Fixed transform from the last joint frame to the flange (identity for DH).
    dh : ndarray, shape (n, 4) or None
        ``[α_{i-1}, a_{i-1}, d_i, offset_i]`` (rad, m, m, rad) when built from a DH table.
    """

    name: str
    fixed: np.ndarray
    offsets: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    vmax: np.ndarray
    T_last_flange: np.ndarray = field(default_factory=lambda: np.eye(4))
    dh: np.ndarray | None = None
    source: str = "built-in"

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.offsets)

    @classmethod
    def from_dh(
        cls,
        name: str,
        rows,
        lower=None,
        upper=None,
        vmax=None,
        source: str = "built-in",
    ) -> SerialRobot:
        """Build from modified-DH rows ``[α_{i-1}, a_{i-1}, d_i, offset_i]`` in rad and m."""
        dh = np.asarray(rows, dtype=float).reshape(-1, 4)
        n = len(dh)
        fixed = np.stack([dh_fixed_transform(al, a, d) for al, a, d, _ in dh])
        inf = np.full(n, np.inf)
        return cls(
            name=name,
            fixed=fixed,
            offsets=dh[:, 3].copy(),
            lower=-inf if lower is None else np.asarray(lower, float),
            upper=inf if upper is None else np.asarray(upper, float),
            vmax=inf if vmax is None else np.asarray(vmax, float),
            dh=dh,
            source=source,
        )

    def limit_violations(self, q: np.ndarray) -> list[tuple[int, float, float, float]]:
        """Joints of one configuration outside the limits: ``(joint 1-based, q, lo, hi)`` in rad."""
        q = np.asarray(q, dtype=float).reshape(-1)
        return [
            (i + 1, float(q[i]), float(self.lower[i]), float(self.upper[i]))
            for i in range(self.n)
            if not (self.lower[i] <= q[i] <= self.upper[i])
        ]

    def within_limits(self, q: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Boolean mask, shape (...), True where every joint is inside its limits less ``margin`` rad."""
        q = np.asarray(q, dtype=float)
        return np.all((q >= self.lower + margin) & (q <= self.upper - margin), axis=-1)

    def random_configurations(self, n: int, rng: np.random.Generator, margin: float = 0.0):
        """(n, dof) uniform samples within the joint limits (±π where a joint is unbounded)."""
        lo = np.where(np.isfinite(self.lower), self.lower + margin, -np.pi)
        hi = np.where(np.isfinite(self.upper), self.upper - margin, np.pi)
        return rng.uniform(lo, hi, size=(n, self.n))


def meca500_r3() -> SerialRobot:
    """The Mecademic Meca500 R3 with its corrected DH table, limits and speed limits."""
    rows = np.array(MECA500_DH_MM_DEG) * np.array([DEG, MM, MM, DEG])
    lim = np.array(MECA500_LIMITS_DEG) * DEG
    return SerialRobot.from_dh(
        "Meca500 R3",
        rows,
        lower=lim[:, 0],
        upper=lim[:, 1],
        vmax=np.array(MECA500_VMAX_DEG_S) * DEG,
    )
