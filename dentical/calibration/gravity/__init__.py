"""Gravity and bias identification for the wrist F/T sensor (docs/gravity.md).

With the sensor frame S oriented ``R_BS`` in the base frame, ``g_S = R_BSᵀ·g_B`` and

* ``f = m·g_S + f0``
* ``τ = c × (m·g_S) + τ0 = −[g_S]×·(m·c) + τ0``

(the payload model, :mod:`dentical.kinematics.payload`), which is linear in
θ = [m, m·c, f0, τ0] (10 unknowns). The force rows involve only (m, f0) and the torque rows
only (m·c, τ0), so the problem splits into two independent blocks, each with its own noise
level σ̂ (force and torque are in different units and noise classes).

Models
------
``standard``
    The 10-parameter linear least squares above (kth-ros-pkg ``force_torque_tools`` method).
``tilt``
    Gravity direction free: the unknown ``G = m·g_B`` (3 values) replaces m and absorbs a
    tilted base or table. Torque becomes bilinear in (c, G), so it is solved by Gauss–Newton
    from the linear force-block solution. Needs rotations about two axes.
Optional ``drift``: linear bias drift ``f0 + ḟ0·(t − t̄)``, ``τ0 + τ̇0·(t − t̄)`` (6 more
unknowns); the biases then refer to the mean time t̄ of the recording.

Modules
-------
:mod:`.poses`
    Rows as poses and visits, sensor orientations from a CSV table, hold-out poses.
:mod:`.linear`
    Design matrices, normal equations, column-scaled eigen-decomposition and rank.
:mod:`.identifiability`
    Distinct gravity directions, structural rank, refusals, plausibility limits.
:mod:`.standard`, :mod:`.tilt`
    The two model solvers.
:mod:`.uncertainty`
    Nominal noise, predicted 1σ of a planned pose set, predicted wrench.
:mod:`.results`
    :class:`GravityFit`, :class:`HoldoutResult`.
:mod:`.fit`
    :func:`fit_gravity`, the entry point.
:mod:`.report`
    The fit in named units: summary, warnings, verdict, profile section.

Refusals (``GeometryError``) name the cause and what to add; see docs/gravity.md.
All quantities SI: kg, m, N, N·m, s, rad. Pose planning is in
:mod:`dentical.calibration.gravity_plan`.
"""

from __future__ import annotations

from dentical.calibration.gravity.fit import fit_gravity
from dentical.calibration.gravity.identifiability import (
    COM_MAX,
    CONDITION_MAX,
    CONDITION_WARN,
    DISTINCT_DEG,
    SENSOR_FORCE_RANGE,
    check_directions,
    distinct_directions,
    structural_rank,
)
from dentical.calibration.gravity.linear import RANK_RTOL, design_force, design_torque
from dentical.calibration.gravity.poses import group_poses, poses_from_labels, sensor_orientations
from dentical.calibration.gravity.results import GravityFit, HoldoutResult
from dentical.calibration.gravity.tilt import MAX_ITER, STEP_TOL
from dentical.calibration.gravity.uncertainty import (
    NOISE_FORCE,
    NOISE_TORQUE,
    predict_wrench,
    predicted_uncertainty,
)
from dentical.kinematics.payload import GravityParams

__all__ = [
    "COM_MAX",
    "CONDITION_MAX",
    "CONDITION_WARN",
    "DISTINCT_DEG",
    "MAX_ITER",
    "NOISE_FORCE",
    "NOISE_TORQUE",
    "RANK_RTOL",
    "SENSOR_FORCE_RANGE",
    "STEP_TOL",
    "GravityFit",
    "GravityParams",
    "HoldoutResult",
    "check_directions",
    "design_force",
    "design_torque",
    "distinct_directions",
    "fit_gravity",
    "group_poses",
    "poses_from_labels",
    "predict_wrench",
    "predicted_uncertainty",
    "sensor_orientations",
    "structural_rank",
]
