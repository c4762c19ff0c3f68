"""Predicted uncertainty of a fit before recording, and the wrench a fitted model predicts.

:func:`predicted_uncertainty` gives the 1σ and condition number the standard fit would reach
on a set of gravity directions (what pose planning reports); :func:`predict_wrench` the
no-contact wrench of fitted parameters, with an optional bias drift (hold-out residuals).
:data:`NOISE_FORCE` and :data:`NOISE_TORQUE` are the nominal noise per averaged sample both use.

Units: kg, m, N, N·m, s, m/s².
"""

from __future__ import annotations

import math

import numpy as np

from dentical.calibration.gravity.linear import normal_equations, numerical_rank, scaled_eig
from dentical.errors import InputError
from dentical.kinematics.payload import GravityParams, gravity_wrench

#: default noise per averaged sample used for the reduced χ² and for planning: the residual
#: floor this rig reaches (docs/gravity.md#expected-residuals-for-this-rig), dominated by
#: model errors, not by sensor noise
NOISE_FORCE = 0.025  # N
NOISE_TORQUE = 1.0e-3  # N·m


def check_noise(noise_force: float, noise_torque: float) -> None:
    """Refuse a nominal noise level that is not a positive number of a usable size.

    The noise enters squared and inverted (χ², weights, predicted covariance), so it must be
    positive and its square a finite, non-zero float.

    Raises
    ------
    InputError
        Naming the value, its unit and this rig's typical level.
    """
    for name, v, unit, typical in (("noise_force", noise_force, "N", NOISE_FORCE),
                                   ("noise_torque", noise_torque, "N·m", NOISE_TORQUE)):
        v = float(v)
        sq = v * v
        if not (v > 0 and math.isfinite(sq) and sq > 0 and math.isfinite(1.0 / sq)):
            raise InputError(
                f"{name} = {v:g} {unit} is not a usable noise level: give the expected noise "
                f"per averaged sample, a positive number (this rig's is {typical:g} {unit})"
            )


def predict_wrench(
    params: GravityParams,
    R_BS: np.ndarray,
    t: np.ndarray | None = None,
    drift: dict | None = None,
) -> np.ndarray:
    """Wrench the sensor should read with no contact, shape (N, 6) (N, N·m).

    ``t`` is time relative to ``drift["t_ref"]`` (s) when a drift is given.
    """
    w = gravity_wrench(R_BS, params)
    if drift is not None and t is not None:
        w = w + np.concatenate(
            [np.outer(t, drift["force"]), np.outer(t, drift["torque"])], axis=1
        )
    return w


def predicted_uncertainty(
    g_S: np.ndarray,
    mass: float,
    com: np.ndarray,
    noise_force: float = NOISE_FORCE,
    noise_torque: float = NOISE_TORQUE,
) -> dict:
    """Predicted 1σ and column-scaled condition number of a standard fit on these directions.

    Parameters
    ----------
    g_S : array_like, shape (N, 3)
        Gravity in S per planned row (m/s²).
    mass : float
        Expected tool mass (kg), for the centre-of-mass 1σ.
    com : array_like, shape (3,)
        Expected centre of mass in S (m).
    noise_force, noise_torque : float
        Noise per averaged sample and component (N, N·m).

    Returns
    -------
    dict
        ``condition``, ``rank``, ``mass`` (kg), ``com`` (3,) m, ``force_bias`` (3,) N,
        ``torque_bias`` (3,) N·m; infinite σ where the set is rank deficient.

    Raises
    ------
    InputError
        A noise level that is not a usable positive number (:func:`check_noise`).
    """
    check_noise(noise_force, noise_torque)
    g = np.asarray(g_S, float)
    Af, _, At, _ = normal_equations(g, np.zeros((len(g), 6)), None)
    lf, lt = scaled_eig(Af)[0], scaled_eig(At)[0]
    lam = np.concatenate([lf, lt])
    rank = numerical_rank(lf) + numerical_rank(lt)
    inf3 = np.full(3, np.inf)
    out = {"condition": float("inf"), "rank": rank, "mass": float("inf"), "com": inf3,
           "force_bias": inf3, "torque_bias": inf3}
    if rank < 10:
        return out
    Cf = noise_force**2 * np.linalg.inv(Af)
    Ct = noise_torque**2 * np.linalg.inv(At)
    mc = mass * np.asarray(com, float)
    # c = (m·c)/m, blocks independent
    cov_c = Ct[:3, :3] / mass**2 + np.outer(mc, mc) / mass**4 * Cf[0, 0]
    out.update(
        condition=float(np.sqrt(lam.max() / lam.min())),
        mass=float(np.sqrt(Cf[0, 0])),
        com=np.sqrt(np.diag(cov_c)),
        force_bias=np.sqrt(np.diag(Cf)[1:4]),
        torque_bias=np.sqrt(np.diag(Ct)[3:6]),
    )
    return out
