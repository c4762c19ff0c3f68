"""The payload below the wrist F/T sensor: what the sensor reads under gravity with no contact.

One model, shared by the offline identification (:mod:`dentical.calibration.gravity`), the
runtime compensation (:mod:`dentical.control.wrench`) and simulated sensors
(docs/gravity.md#frames-and-model).
With the sensor frame S oriented ``R_BS`` in the base frame and gravity ``g_B`` (m/s²):

* ``g_S = R_BSᵀ·g_B``
* ``f = m·g_S + f0``
* ``τ = c × (m·g_S) + τ0``

for a payload of mass m with centre of mass c in S, and sensor biases f0, τ0.

This module holds the parameters (:class:`GravityParams`), the gravity vector in S
(:func:`gravity_in_sensor`), the no-contact wrench (:func:`gravity_wrench`) and where the
sensor sits on the flange (:func:`T_flange_sensor`).

Units: kg, m, N, N·m, m/s² (mounts in mm and deg, as Mecademic writes them).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dentical.errors import InputError
from dentical.io.profile import GravitySection
from dentical.io.units import DEG, MM, PLAUSIBLE_MAX_SI, pose_si_from_mecademic
from dentical.kinematics.rotations import transform_from_pose

__all__ = [
    "G0",
    "G_BASE",
    "GravityParams",
    "T_flange_sensor",
    "T_flange_sensor_from_section",
    "gravity_in_sensor",
    "gravity_wrench",
]

#: standard gravity (m/s²)
G0 = 9.80665
#: gravity in the base frame for a level base (m/s²)
G_BASE = (0.0, 0.0, -G0)


@dataclass(frozen=True)
class GravityParams:
    """Payload weight and sensor bias, all in the sensor frame S (SI).

    Attributes
    ----------
    mass : float
        Payload mass below the sensor (kg).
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
    def from_section(cls, section: GravitySection) -> GravityParams:
        """The payload of a profile's ``[gravity]`` section (validated when it was loaded).

        Parameters
        ----------
        section : dentical.io.profile.GravitySection
        """
        gravity = G_BASE
        if section.gravity_direction_base is not None:
            d = np.asarray(section.gravity_direction_base, dtype=float)
            gravity = tuple(float(x) for x in G0 * d / np.linalg.norm(d))  # type: ignore[assignment]
        return cls(
            mass=float(section.mass),
            com=tuple(float(x) for x in section.com),  # type: ignore[arg-type]
            force_bias=tuple(float(x) for x in section.force_bias),  # type: ignore[arg-type]
            torque_bias=tuple(float(x) for x in section.torque_bias),  # type: ignore[arg-type]
            gravity_base=gravity,  # type: ignore[arg-type]
        )


def T_flange_sensor(mount: Sequence[float], where: str = "sensor mount") -> np.ndarray:
    """The sensor frame in the flange frame from a mount ``x,y,z,α,β,γ``.

    Parameters
    ----------
    mount : sequence of 6 float
        Position (mm) and mobile-XYZ Euler angles (deg) of S in the flange frame.
    where : str
        Names the mount in messages.

    Returns
    -------
    ndarray, shape (4, 4)
        Homogeneous transform (m).

    Raises
    ------
    dentical.errors.InputError
        Not 6 numbers, or a value that is not finite or beyond the plausible range of its
        quantity (:data:`dentical.io.units.PLAUSIBLE_MAX_SI`): a unit slip or a garbled value.
    """
    vals = [float(x) for x in mount]
    if len(vals) != 6:
        raise InputError(f"{where}: expected 6 numbers x,y,z (mm), alpha,beta,gamma (deg), "
                         f"got {len(vals)}")
    limits = (PLAUSIBLE_MAX_SI["length"] / MM,) * 3 + (PLAUSIBLE_MAX_SI["angle"] / DEG,) * 3
    for name, v, lim, unit in zip(("x", "y", "z", "alpha", "beta", "gamma"), vals, limits,
                                  ("mm",) * 3 + ("deg",) * 3):
        if not abs(v) <= lim:
            raise InputError(f"{where}: {name} = {v:g} {unit} is not a plausible mount of the "
                             f"sensor on the flange (limit ±{lim:g} {unit}); check its units")
    return transform_from_pose(pose_si_from_mecademic(vals))


def T_flange_sensor_from_section(section: GravitySection) -> np.ndarray:
    """The sensor frame in the flange frame (4×4, m) from ``[gravity].sensor_mount``.

    Identity when the profile has no mount (the default mount of the design document).
    """
    if section.sensor_mount is None:
        return np.eye(4)
    return transform_from_pose(np.asarray(section.sensor_mount, dtype=float))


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
    """Wrench the sensor reads with no contact: the payload's weight plus the sensor bias.

    Parameters
    ----------
    R_BS : array_like, shape (..., 3, 3)
        Sensor orientation in the base frame.
    params : GravityParams

    Returns
    -------
    ndarray, shape (..., 6)
        ``[f, τ]`` in S about the sensor origin (N, N·m).
    """
    w = params.mass * gravity_in_sensor(R_BS, params.gravity_base)
    f = w + np.asarray(params.force_bias)
    tau = np.cross(np.asarray(params.com), w) + np.asarray(params.torque_bias)
    return np.concatenate([f, tau], axis=-1)
