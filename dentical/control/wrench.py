"""Runtime wrench compensation: remove the payload's weight and the sensor bias, move to the tip.

The payload model (:mod:`dentical.kinematics.payload`, docs/gravity.md#frames-and-model) says
what the sensor reads with no contact; :mod:`dentical.calibration.gravity` identifies its
parameters. With the sensor frame S oriented ``R_BS`` in the base frame and gravity ``g_B``
(m/s²):

* ``g_S = R_BSᵀ·g_B``
* gravity + bias seen by the sensor: ``f = m·g_S + f0``, ``τ = c × (m·g_S) + τ0``
* contact wrench in S: the measurement minus that
* at the tool tip T (pose ``T_sensor_tool`` of T in S: rotation ``R_ST``, lever ``p_ST``):
  ``f_T = R_STᵀ·f_S``, ``τ_T = R_STᵀ·(τ_S − p_ST × f_S)``

Compensate first, then transform: the weight acts at the centre of mass, not at the tip.

Two flavours of every function:

* batch, numpy, vectorised over leading axes (analysis, logs);
* :class:`WrenchCompensator`, plain-float arithmetic for the control tick, where a numpy call
  (≈ 1 µs each) would cost more than the whole computation.

The payload model's names (``GravityParams``, ``gravity_wrench``, ``T_flange_sensor``, ...) are
re-exported here for the runtime's callers.

Units: N, N·m, m, kg, m/s².
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dentical.kinematics.payload import GravityParams, gravity_wrench
from dentical.kinematics.rotations import flat_rotation, invert_transform

__all__ = [
    "T_sensor_tool",
    "WrenchCompensator",
    "compensate_wrench",
    "wrench_sensor_to_tool",
]


# --- batch (numpy) -----------------------------------------------------------------------------


def compensate_wrench(R_BS: np.ndarray, wrench_S: np.ndarray, params: GravityParams) -> np.ndarray:
    """Contact wrench in S: the measurement minus weight and bias.

    Parameters
    ----------
    R_BS : array_like, shape (..., 3, 3)
        Sensor orientation in the base frame.
    wrench_S : array_like, shape (..., 6)
        Measured ``[f, τ]`` in S (N, N·m).
    params : GravityParams

    Returns
    -------
    ndarray, shape (..., 6)
        ``wrench_S − gravity_wrench(R_BS, params)`` (N, N·m).
    """
    return np.asarray(wrench_S, dtype=float) - gravity_wrench(R_BS, params)


def wrench_sensor_to_tool(wrench_S: np.ndarray, T_sensor_tool: np.ndarray) -> np.ndarray:
    """Express a wrench measured in S about the tool-tip origin, in tool axes.

    ``f_T = R_STᵀ·f_S`` and ``τ_T = R_STᵀ·(τ_S − p_ST × f_S)``, where ``T_sensor_tool``
    (rotation ``R_ST``, translation ``p_ST``) is the tool frame in the sensor frame (the
    lever-arm term moves the moment point to the tip).

    Parameters
    ----------
    wrench_S : array_like, shape (..., 6)
        ``[f, τ]`` in S about the sensor origin (N, N·m).
    T_sensor_tool : array_like, shape (4, 4) or (..., 4, 4)
        Tool frame in the sensor frame (m).

    Returns
    -------
    ndarray, shape (..., 6)
    """
    w = np.asarray(wrench_S, dtype=float)
    T = np.asarray(T_sensor_tool, dtype=float)
    R, p = T[..., :3, :3], T[..., :3, 3]
    f, tau = w[..., :3], w[..., 3:]
    f_T = np.einsum("...ji,...j->...i", R, f)
    tau_T = np.einsum("...ji,...j->...i", R, tau - np.cross(p, f))
    return np.concatenate([f_T, tau_T], axis=-1)


def T_sensor_tool(T_flange_sensor: np.ndarray, T_flange_tool: np.ndarray) -> np.ndarray:
    """Tool frame in the sensor frame, ``T_flange_sensor⁻¹·T_flange_tool``.

    Parameters
    ----------
    T_flange_sensor, T_flange_tool : array_like, shape (4, 4)
        The sensor frame and the tool frame in the flange frame (m).

    Returns
    -------
    ndarray, shape (4, 4)
        The tool frame in the sensor frame (m).
    """
    return invert_transform(np.asarray(T_flange_sensor, float)) @ np.asarray(T_flange_tool, float)


# --- per tick (plain floats) -------------------------------------------------------------------


class WrenchCompensator:
    """Per-tick compensation with everything constant precomputed; plain Python floats.

    Parameters
    ----------
    params : GravityParams
    T_sensor_tool : array_like, shape (4, 4), optional
        Tool frame in the sensor frame (m); identity if omitted.

    Notes
    -----
    ``R_BS`` may be a (3, 3) ndarray, nested sequences, or a flat row-major sequence of 9
    floats (the fastest). Results are 6-tuples ``(fx, fy, fz, tx, ty, tz)``.
    """

    __slots__ = ("_w", "_c", "_f0", "_t0", "_R", "_p")

    def __init__(self, params: GravityParams, T_sensor_tool: np.ndarray | None = None):
        m = float(params.mass)
        self._w = tuple(m * float(g) for g in params.gravity_base)  # weight in the base (N)
        self._c = tuple(float(x) for x in params.com)
        self._f0 = tuple(float(x) for x in params.force_bias)
        self._t0 = tuple(float(x) for x in params.torque_bias)
        T = np.eye(4) if T_sensor_tool is None else np.asarray(T_sensor_tool, dtype=float)
        self._R = tuple(float(x) for x in T[:3, :3].reshape(9))
        self._p = tuple(float(x) for x in T[:3, 3])

    def sensor_wrench(self, R_BS, wrench_S: Sequence[float]) -> tuple[float, ...]:
        """Contact wrench in S about the sensor origin (N, N·m)."""
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = flat_rotation(R_BS)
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
