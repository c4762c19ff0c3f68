"""The result types of the gravity fit, SI throughout.

:class:`GravityFit` (with its :class:`HoldoutResult`) is what :func:`fit_gravity` returns;
:class:`ModelSolution` is what each model solver (:mod:`.standard`, :mod:`.tilt`) hands back
to it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dentical.calibration.gravity.identifiability import CONDITION_MAX
from dentical.calibration.gravity.uncertainty import NOISE_FORCE, NOISE_TORQUE
from dentical.kinematics.payload import GravityParams


@dataclass(frozen=True)
class HoldoutResult:
    """Residuals on poses kept out of the fit.

    Attributes
    ----------
    poses : ndarray of int
        Indices (0-based, order of first appearance) of the held-out poses.
    rows : ndarray of int
        Row indices of those poses.
    residuals : ndarray, shape (n, 6)
        Measured minus predicted (N, N·m).
    rms_force, rms_torque, max_force, max_torque : float
        RMS over components and largest force norm / torque norm (N, N·m).
    """

    poses: np.ndarray
    rows: np.ndarray
    residuals: np.ndarray
    rms_force: float
    rms_torque: float
    max_force: float
    max_torque: float


@dataclass(frozen=True)
class GravityFit:
    """Result of :func:`fit_gravity` (SI throughout).

    Attributes
    ----------
    model : str
        ``"standard"`` or ``"tilt"``.
    params : GravityParams
        Mass (kg), centre of mass in S (m), biases (N, N·m), gravity in the base (m/s²).
    sigma : dict of str to float or ndarray
        1σ of ``mass``, ``com`` (3,), ``force_bias`` (3,), ``torque_bias`` (3,), and for the
        tilt model ``tilt`` (rad).
    residuals : ndarray, shape (N, 6)
        Measured minus predicted on the fitted rows.
    rms_force, rms_torque : float
        RMS over all force (torque) components of the fitted rows (N, N·m).
    max_force, max_torque : float
        Largest residual force (torque) norm (N, N·m).
    sigma_force, sigma_torque : float
        σ̂ per component estimated from the residuals (N, N·m).
    chi2_reduced : float
        Σ(r/σ_nominal)²/dof with the nominal noise given to the fit.
    dof : int
    rank, n_params : int
    condition : float
        Column-scaled condition number of the (weighted) design matrix.
    n_rows, n_poses, n_directions : int
        Rows fitted, distinct poses among them, distinct gravity directions (≥ 5° apart),
        counted up to 3 (all the identifiability rule needs; counting more costs time).
    fit_rows : ndarray of int
        Indices of the rows used for the fit (all of them without hold-out).
    pose_of_row : ndarray of int, shape (N_all,)
        Pose index of every input row.
    tilt : float or None
        Angle between the fitted gravity and the base −z (rad), tilt model only.
    drift : dict or None
        ``force`` (3,) N/s and ``torque`` (3,) N·m/s with ``sigma_force``/``sigma_torque`` and
        ``t_ref`` (s), the time the biases refer to.
    holdout : HoldoutResult or None
    covariance : ndarray, shape (p, p)
        Of the internal parameter vector (see ``param_names``).
    param_names : tuple of str
    noise_force, noise_torque, max_condition : float
        The nominal noise (N, N·m) and refusal threshold the fit used.
    """

    model: str
    params: GravityParams
    sigma: dict
    residuals: np.ndarray
    rms_force: float
    rms_torque: float
    max_force: float
    max_torque: float
    sigma_force: float
    sigma_torque: float
    chi2_reduced: float
    dof: int
    rank: int
    n_params: int
    condition: float
    n_rows: int
    n_poses: int
    n_directions: int
    fit_rows: np.ndarray
    pose_of_row: np.ndarray
    tilt: float | None = None
    drift: dict | None = None
    holdout: HoldoutResult | None = None
    covariance: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    param_names: tuple = ()
    noise_force: float = NOISE_FORCE
    noise_torque: float = NOISE_TORQUE
    max_condition: float = CONDITION_MAX


@dataclass(frozen=True)
class ModelSolution:
    """What a model solver hands back to :func:`fit_gravity` (SI)."""

    params: GravityParams
    covariance: np.ndarray  # of the solver's internal parameter vector, shape (p, p)
    names: tuple[str, ...]  # of that vector (p,)
    rank: int
    condition: float
    sigma: dict  # 1σ of mass, com (3,), force_bias (3,), torque_bias (3,) [, tilt]
    sigma_force: float  # σ̂ per component from the residuals (N)
    sigma_torque: float  # (N·m)
    residuals: np.ndarray  # (n, 6) measured minus fitted
    tilt: float | None = None  # rad, tilt model only
    drift: dict | None = None  # force, torque (3,) N/s, N·m/s and their sigma_force/_torque
