"""A realistic static F/T dataset of the DentiBot handpiece at planned poses (seeded).

What the generator puts in, per averaged sample (one CSV row), all SI:

* the tool: the 139 g handpiece on a 31 g adapter, centre of mass a few mm off the sensor
  axis and 46 mm out along it (``TRUE_PARAMS``);
* sensor bias of tens of mN and a few mN·m, optionally drifting linearly in time;
* sensor noise of the quiet Mini40 on this rig, 2 mN and 0.07 mN·m (docs/devices.md#ati-mini40-sensor);
* model errors, which dominate real residuals:

  - a fixed calibration-matrix (gain and crosstalk) error of 1 % on the sensed load;
  - a per-visit orientation error of 0.05° of the real arm against its nominal kinematics;
  - a per-visit random wrench of 15 mN and 0.5 mN·m (hysteresis, cable drag, settling).

  They bring the fit residuals to the 0.02–0.03 N and ≈ 1 mN·m RMS expected for this rig
  (docs/gravity.md#expected-residuals-for-this-rig). The calibration-matrix error is
  systematic: it biases the mass and centre of mass by up to ~1 % without showing in the
  statistical 1σ, as on a real sensor;
* time stamps: each pose takes ``move_s + settle_s + average_s``.

Joint angles are rounded to 1e-4 deg before anything is computed from them, as written.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dentical.kinematics.forward import T_base_flange
from dentical.kinematics.payload import G_BASE, GravityParams, gravity_wrench
from dentical.kinematics.robot import SerialRobot, meca500_r3
from dentical.kinematics.rotations import matrix_from_euler_xyz

#: the handpiece (139 g) on its adapter (31 g); centre of mass in S (m); biases (N, N·m)
TRUE_PARAMS = GravityParams(
    mass=0.170,
    com=(0.0018, -0.0024, 0.0460),
    force_bias=(0.042, -0.027, 0.065),
    torque_bias=(0.0019, -0.0012, 0.0006),
)
NOISE_FORCE = 0.002  # N per averaged sample and component
NOISE_TORQUE = 0.07e-3  # N·m
GAIN_ERROR = 0.01  # 1σ of each entry of the calibration-matrix error
ORIENTATION_ERROR = np.radians(0.05)  # 1σ per axis, per visit
VISIT_FORCE = 0.015  # N, 1σ per component, per visit
VISIT_TORQUE = 0.5e-3  # N·m
#: default drift when enabled: N/s and N·m/s (3, −2, 4 mN/min; 0.05, −0.03, 0.02 mN·m/min)
DRIFT_FORCE = (0.003 / 60, -0.002 / 60, 0.004 / 60)
DRIFT_TORQUE = (0.05e-3 / 60, -0.03e-3 / 60, 0.02e-3 / 60)


@dataclass(frozen=True)
class StaticDataset:
    """Rows of a synthetic static recording.

    Attributes
    ----------
    pose : ndarray of int, shape (N,)
        Planned pose index (1-based) of every row.
    t : ndarray, shape (N,)
        Time of each averaged sample from the start (s).
    q : ndarray, shape (N, 6)
        Joint angles as recorded (rad).
    wrench : ndarray, shape (N, 6)
        Averaged sensor wrench (N, N·m).
    truth : GravityParams
        Parameters used (biases at t = 0).
    drift_force, drift_torque : ndarray, shape (3,)
        Bias drift (N/s, N·m/s); zero without drift.
    """

    pose: np.ndarray
    t: np.ndarray
    q: np.ndarray
    wrench: np.ndarray
    truth: GravityParams
    drift_force: np.ndarray
    drift_torque: np.ndarray


def synth_static(
    q_plan: np.ndarray,
    *,
    seed: int = 0,
    rows_per_pose: int = 1,
    passes: int = 1,
    drift: bool = False,
    truth: GravityParams = TRUE_PARAMS,
    noise_force: float = NOISE_FORCE,
    noise_torque: float = NOISE_TORQUE,
    gain_error: float = GAIN_ERROR,
    orientation_error: float = ORIENTATION_ERROR,
    visit_force: float = VISIT_FORCE,
    visit_torque: float = VISIT_TORQUE,
    T_flange_sensor: np.ndarray | None = None,
    robot: SerialRobot | None = None,
    move_s: float = 3.0,
    settle_s: float = 6.0,
    average_s: float = 4.0,
) -> StaticDataset:
    """Simulate averaged static samples at the given joint configurations.

    Parameters
    ----------
    q_plan : ndarray, shape (K, 6)
        Joint angles (rad), visited in order; ``passes`` times round.
    seed : int
    rows_per_pose : int
        Consecutive averaged samples per visit.
    drift : bool
        Add the default linear bias drift.
    gain_error, orientation_error, visit_force, visit_torque : float
        Model errors (see the module docstring); all 0 gives pure white noise, which is what
        a statistical test of the reported 1σ needs.
    T_flange_sensor : ndarray, shape (4, 4), optional
        Sensor in the flange (identity by default).

    Returns
    -------
    StaticDataset
    """
    robot = robot or meca500_r3()
    rng = np.random.default_rng(seed)
    q_plan = np.radians(np.round(np.degrees(np.asarray(q_plan, float)), 4))
    K = len(q_plan)
    visits = np.tile(np.arange(K), passes)
    pose = np.repeat(visits, rows_per_pose)
    q = q_plan[pose]
    N = len(pose)
    # time: move, settle, then consecutive averaging windows; t is each window's middle
    visit_start = np.arange(len(visits)) * (move_s + settle_s + rows_per_pose * average_s)
    within = np.tile(np.arange(rows_per_pose), len(visits))
    t = np.repeat(visit_start, rows_per_pose) + move_s + settle_s + (within + 0.5) * average_s

    T_flange_sensor = np.eye(4) if T_flange_sensor is None else np.asarray(T_flange_sensor, float)
    R_BF = T_base_flange(robot, q)[:, :3, :3]
    # the real arm differs from nominal FK: one small rotation per visit
    err = matrix_from_euler_xyz(rng.normal(0.0, orientation_error, (len(visits), 3)))
    R_BS = R_BF @ np.repeat(err, rows_per_pose, axis=0) @ T_flange_sensor[:3, :3]
    load = gravity_wrench(R_BS, GravityParams(truth.mass, truth.com, (0, 0, 0), (0, 0, 0), G_BASE))
    E_f = np.eye(3) + rng.normal(0.0, gain_error, (3, 3))
    E_t = np.eye(3) + rng.normal(0.0, gain_error, (3, 3))
    w = np.empty((N, 6))
    w[:, :3] = load[:, :3] @ E_f.T + np.asarray(truth.force_bias)
    w[:, 3:] = load[:, 3:] @ E_t.T + np.asarray(truth.torque_bias)
    df = np.asarray(DRIFT_FORCE if drift else (0.0, 0.0, 0.0))
    dt = np.asarray(DRIFT_TORQUE if drift else (0.0, 0.0, 0.0))
    w[:, :3] += np.outer(t, df)
    w[:, 3:] += np.outer(t, dt)
    nv = len(visits)
    w[:, :3] += np.repeat(rng.normal(0.0, visit_force, (nv, 3)), rows_per_pose, axis=0)
    w[:, 3:] += np.repeat(rng.normal(0.0, visit_torque, (nv, 3)), rows_per_pose, axis=0)
    w[:, :3] += rng.normal(0.0, noise_force, (N, 3))
    w[:, 3:] += rng.normal(0.0, noise_torque, (N, 3))
    return StaticDataset(pose=pose + 1, t=t, q=q, wrench=w, truth=truth, drift_force=df,
                         drift_torque=dt)


def format_static_csv(ds: StaticDataset) -> str:
    """CSV text: ``pose,t_s,j1..j6`` (deg), ``fx,fy,fz`` (N), ``tx_Nmm,ty_Nmm,tz_Nmm``.

    Torques in N·mm exercise the reader's unit suffixes; the format is fixed so that
    regenerating with the same seed reproduces the file byte for byte.
    """
    from dentical.io.csvio import format_csv

    header = "pose,t_s,j1,j2,j3,j4,j5,j6,fx,fy,fz,tx_Nmm,ty_Nmm,tz_Nmm".split(",")
    cols = np.column_stack([ds.pose, ds.t, np.degrees(ds.q), ds.wrench[:, :3],
                            ds.wrench[:, 3:] * 1e3])
    fmt = ["%d", "%.1f"] + ["%.4f"] * 6 + ["%.5f"] * 3 + ["%.4f"] * 3
    return format_csv(header, cols, fmt).replace("-0.0000,", "0.0000,")
