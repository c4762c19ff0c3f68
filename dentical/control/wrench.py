"""Runtime wrench compensation: remove the tool's weight and the sensor bias, move to the tip.

The model is REFERENCE.md §6, identified by ``dentical gravity-fit``. With the sensor frame S
oriented ``R_BS`` in the base frame and gravity ``g_B`` (m/s²):

* ``g_S = R_BSᵀ·g_B``
* gravity + bias seen by the sensor: ``f = m·g_S + f0``, ``τ = c × (m·g_S) + τ0``
* contact wrench in S: the measurement minus that
* at the tool tip T (pose ``T_ST`` of T in S, lever ``p_ST``):
  ``f_T = R_STᵀ·f_S``, ``τ_T = R_STᵀ·(τ_S − p_ST × f_S)``

Compensate first, then transform: the weight acts at the centre of mass, not at the tip.

Two flavours of every function:

* batch, numpy, vectorised over leading axes (analysis, logs);
* :class:`WrenchCompensator`, plain-float arithmetic for the control tick, where a numpy call
  (≈ 1 µs each) would cost more than the whole computation.

Units: N, N·m, m, kg, m/s².
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dentical.errors import InputError

#: standard gravity (m/s²)
G0 = 9.80665
#: gravity in the base frame for a level base (m/s²)
G_BASE = (0.0, 0.0, -G0)


@dataclass(frozen=True)
class GravityParams:
    """Identified tool weight and sensor bias, all in the sensor frame S (SI).

    Attributes
    ----------
    mass : float
        Tool mass below the sensor (kg).
    com : tuple of 3 float
        Centre of mass in S (m).
    force_bias : tuple of 3 float
        Sensor force offset f0 (N).
    torque_bias : tuple of 3 float
        Sensor torque offset τ0 (N·m).
    gravity_base : tuple of 3 float
        Gravity in the base frame (m/s²); ``(0, 0, -g)`` unless the tilt model found a tilt.
    """

    mass: float
    com: tuple[float, float, float]
    force_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gravity_base: tuple[float, float, float] = G_BASE

    @classmethod
    def from_profile(cls, section: Mapping[str, Any], source: str = "profile") -> GravityParams:
        """Build from the profile's ``[gravity]`` section (keys in named units).

        Raises
        ------
        dentical.errors.InputError
            A key is missing, is not numeric, has the wrong length, or the mass is not
            positive.
        """
        mass = _profile_numbers(section, "mass_kg", None, source)[0]
        if not mass > 0:
            raise InputError(f"{source}: [gravity].mass_kg = {mass:g} is not positive "
                             "(run dentical gravity-fit again)")
        gravity = G_BASE
        if "gravity_direction_base" in section:
            d = _profile_numbers(section, "gravity_direction_base", 3, source)
            n = math.sqrt(sum(x * x for x in d))
            if not n > 0:
                raise InputError(f"{source}: [gravity].gravity_direction_base is a zero vector")
            gravity = tuple(G0 * x / n for x in d)  # type: ignore[assignment]
        return cls(
            mass=mass,
            com=tuple(1e-3 * x for x in _profile_numbers(section, "com_mm", 3, source)),  # type: ignore[arg-type]
            force_bias=tuple(_profile_numbers(section, "force_bias_N", 3, source)),  # type: ignore[arg-type]
            torque_bias=tuple(_profile_numbers(section, "torque_bias_Nm", 3, source)),  # type: ignore[arg-type]
            gravity_base=gravity,  # type: ignore[arg-type]
        )


def _profile_numbers(section: Mapping[str, Any], key: str, n: int | None, source: str) -> list[float]:
    """``[gravity].key`` as finite floats: a list of ``n``, or one number when ``n`` is None."""
    if key not in section:
        raise InputError(f"{source}: [gravity] has no {key} (run dentical gravity-fit)")
    v = section[key]
    vals = [v] if n is None else v
    what = "a number" if n is None else f"a list of {n} numbers"
    if n is not None and (not isinstance(v, (list, tuple)) or len(v) != n):
        raise InputError(f"{source}: [gravity].{key} must be {what}")
    try:
        out = [float(x) for x in vals]
    except (TypeError, ValueError):
        raise InputError(f"{source}: [gravity].{key} must be {what}") from None
    if not all(math.isfinite(x) for x in out) or any(isinstance(x, bool) for x in vals):
        raise InputError(f"{source}: [gravity].{key} must be {what}")
    return out


def T_flange_sensor(mount: Sequence[float]) -> np.ndarray:
    """The sensor frame in the flange frame (4×4, m) from ``x,y,z,α,β,γ`` (mm, deg, mobile XYZ)."""
    from dentical.io.units import pose_si_from_mecademic
    from dentical.kinematics.rotations import transform_from_pose

    return transform_from_pose(pose_si_from_mecademic([float(x) for x in mount]))


def T_flange_sensor_from_profile(section: Mapping[str, Any], source: str = "profile") -> np.ndarray:
    """The sensor frame in the flange frame (4×4, m) from ``[gravity].sensor_mount`` (mm, deg).

    Identity when the key is absent (the default mount of the design document).
    """
    if "sensor_mount" not in section:
        return np.eye(4)
    return T_flange_sensor(_profile_numbers(section, "sensor_mount", 6, source))


# --- batch (numpy) -----------------------------------------------------------------------------


def gravity_in_sensor(R_BS: np.ndarray, gravity_base: Sequence[float] = G_BASE) -> np.ndarray:
    """Gravity vector in the sensor frame, ``R_BSᵀ·g_B``.

    Parameters
    ----------
    R_BS : array_like, shape (..., 3, 3)
        Sensor orientation in the base frame.
    gravity_base : array_like, shape (3,)
        m/s².

    Returns
    -------
    ndarray, shape (..., 3)
        m/s².
    """
    R_BS = np.asarray(R_BS, dtype=float)
    gx, gy, gz = (float(v) for v in gravity_base)
    # row j of R_BS times g_B[j]: skipping zero terms makes the level case one multiply
    out = None
    for j, gj in enumerate((gx, gy, gz)):
        if gj != 0.0:
            term = R_BS[..., j, :] * gj
            out = term if out is None else out + term
    return np.zeros(R_BS.shape[:-1]) if out is None else out


def gravity_wrench(R_BS: np.ndarray, params: GravityParams) -> np.ndarray:
    """Wrench the sensor reads with no contact: weight plus bias, shape (..., 6), N and N·m."""
    w = params.mass * gravity_in_sensor(R_BS, params.gravity_base)
    f = w + np.asarray(params.force_bias)
    tau = np.cross(np.asarray(params.com), w) + np.asarray(params.torque_bias)
    return np.concatenate([f, tau], axis=-1)


def compensate_wrench(R_BS: np.ndarray, wrench_S: np.ndarray, params: GravityParams) -> np.ndarray:
    """Contact wrench in S: the measurement minus weight and bias, shape (..., 6)."""
    return np.asarray(wrench_S, dtype=float) - gravity_wrench(R_BS, params)


def wrench_sensor_to_tool(wrench_S: np.ndarray, T_S_T: np.ndarray) -> np.ndarray:
    """Express a wrench measured in S about the tool-tip origin, in tool axes.

    ``f_T = R_STᵀ·f_S`` and ``τ_T = R_STᵀ·(τ_S − p_ST × f_S)``, where ``T_S_T`` is the tool
    frame in the sensor frame (the lever-arm term moves the moment point to the tip).

    Parameters
    ----------
    wrench_S : array_like, shape (..., 6)
        ``[f, τ]`` in S about the sensor origin (N, N·m).
    T_S_T : array_like, shape (4, 4) or (..., 4, 4)
        Tool frame in the sensor frame (m).

    Returns
    -------
    ndarray, shape (..., 6)
    """
    w = np.asarray(wrench_S, dtype=float)
    T = np.asarray(T_S_T, dtype=float)
    R, p = T[..., :3, :3], T[..., :3, 3]
    f, tau = w[..., :3], w[..., 3:]
    f_T = np.einsum("...ji,...j->...i", R, f)
    tau_T = np.einsum("...ji,...j->...i", R, tau - np.cross(p, f))
    return np.concatenate([f_T, tau_T], axis=-1)


def T_sensor_tool(T_flange_sensor: np.ndarray, T_flange_tool: np.ndarray) -> np.ndarray:
    """Tool frame in the sensor frame, ``T_FS⁻¹·T_FT``, shape (4, 4)."""
    from dentical.kinematics.rotations import invert_transform

    return invert_transform(np.asarray(T_flange_sensor, float)) @ np.asarray(T_flange_tool, float)


# --- per tick (plain floats) -------------------------------------------------------------------


class WrenchCompensator:
    """Per-tick compensation with everything constant precomputed; plain Python floats.

    Parameters
    ----------
    params : GravityParams
    T_S_T : array_like, shape (4, 4), optional
        Tool frame in the sensor frame (m); identity if omitted.

    Notes
    -----
    ``R_BS`` may be a (3, 3) ndarray, nested sequences, or a flat row-major sequence of 9
    floats (the fastest). Results are 6-tuples ``(fx, fy, fz, tx, ty, tz)``.
    """

    __slots__ = ("_w", "_c", "_f0", "_t0", "_R", "_p")

    def __init__(self, params: GravityParams, T_S_T: np.ndarray | None = None):
        m = float(params.mass)
        self._w = tuple(m * float(g) for g in params.gravity_base)  # weight in the base (N)
        self._c = tuple(float(x) for x in params.com)
        self._f0 = tuple(float(x) for x in params.force_bias)
        self._t0 = tuple(float(x) for x in params.torque_bias)
        T = np.eye(4) if T_S_T is None else np.asarray(T_S_T, dtype=float)
        self._R = tuple(float(x) for x in T[:3, :3].reshape(9))
        self._p = tuple(float(x) for x in T[:3, 3])

    @staticmethod
    def _flat(R_BS) -> Sequence[float]:
        if isinstance(R_BS, np.ndarray):
            return R_BS.ravel().tolist()
        if len(R_BS) == 3:
            return [*R_BS[0], *R_BS[1], *R_BS[2]]
        return R_BS

    def sensor_wrench(self, R_BS, wrench_S: Sequence[float]) -> tuple[float, ...]:
        """Contact wrench in S about the sensor origin (N, N·m)."""
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = self._flat(R_BS)
        wx, wy, wz = self._w
        # weight in S: R_BSᵀ·(m·g_B)
        gx = r00 * wx + r10 * wy + r20 * wz
        gy = r01 * wx + r11 * wy + r21 * wz
        gz = r02 * wx + r12 * wy + r22 * wz
        cx, cy, cz = self._c
        f0, t0 = self._f0, self._t0
        fx, fy, fz, tx, ty, tz = wrench_S
        return (
            fx - gx - f0[0],
            fy - gy - f0[1],
            fz - gz - f0[2],
            tx - (cy * gz - cz * gy) - t0[0],
            ty - (cz * gx - cx * gz) - t0[1],
            tz - (cx * gy - cy * gx) - t0[2],
        )

    def tool_wrench(self, R_BS, wrench_S: Sequence[float]) -> tuple[float, ...]:
        """Contact wrench at the tool tip in tool axes (N, N·m): compensate, then move."""
        fx, fy, fz, tx, ty, tz = self.sensor_wrench(R_BS, wrench_S)
        px, py, pz = self._p
        # moment about the tip: τ − p × f
        mx = tx - (py * fz - pz * fy)
        my = ty - (pz * fx - px * fz)
        mz = tz - (px * fy - py * fx)
        a, b, c, d, e, f, g, h, i = self._R
        return (
            a * fx + d * fy + g * fz,
            b * fx + e * fy + h * fz,
            c * fx + f * fy + i * fz,
            a * mx + d * my + g * mz,
            b * mx + e * my + h * mz,
            c * mx + f * my + i * mz,
        )
