"""Simulated ATI Mini40 on the flange: the raw wrench it reports (docs/simulation.md#forcetorque-sensor).

Per sample, in the sensor frame S about its origin (docs/conventions.md#twists-and-wrenches):

``raw = contact + gravity_wrench(R_BS, payload) + drift(t) + noise [+ spike]``

* ``contact``: the wrench applied *to the tool* by the hand or the tooth, moved to the sensor
  origin (:func:`contact_at_sensor`, :class:`ContactMapper`);
* ``gravity_wrench``: the payload model shared with the fit and the compensation
  (:mod:`dentical.kinematics.payload`, docs/gravity.md#frames-and-model); the payload's
  ``force_bias``/``torque_bias`` are the biases at t = 0 (tens of mN, a few mN·m);
* ``drift``: linear in time (default 3, −2, 4 mN/min and 0.05, −0.03, 0.02 mN·m/min, the values
  of the static-recording generator) plus an optional random walk;
* ``noise``: white, Gaussian, per component, default 2 mN and 0.07 mN·m (inside the rig's
  measured 1–2.5 mN and 0.05–0.08 mN·m, docs/devices.md#ati-mini40-sensor);
* saturation at the SI-40-2 sensing ranges (±40, ±40, ±120 N; ±2 N·m) and optional quantisation.

Not modelled here (left to the backend or to the calibration generator): the calibration-matrix
gain error, hysteresis and the arm's orientation error (``dentical/calibration/synth_gravity.py``
adds them to static recordings), the UDP record loss and the conversion to counts.

Fault hooks: :meth:`SimForceSensor.dropout` (samples return None for a while) and
:meth:`SimForceSensor.spike` (one sample carries an added value).

Randomness comes only from the ``numpy.random.Generator`` passed in, drawn in blocks (one
numpy call per :data:`BLOCK` samples instead of one per sample): the same seed and the same calls
give bit-identical samples. Units: N, N·m, m, s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from dentical.errors import InputError
from dentical.kinematics.payload import GravityParams, gravity_wrench
from dentical.kinematics.rotations import flat_rotation
from dentical.sim._checks import check, check_vec, generator

__all__ = [
    "HANDPIECE",
    "ContactMapper",
    "SensorParams",
    "SimForceSensor",
    "contact_at_sensor",
]

#: the handpiece (139 g) on its adapter (31 g) below the sensor, centre of mass 46 mm out along
#: the sensor axis, biases of tens of mN and a few mN·m (docs/simulation.md#forcetorque-sensor)
HANDPIECE = GravityParams(
    mass=0.170,
    com=(0.0018, -0.0024, 0.0460),
    force_bias=(0.042, -0.027, 0.065),
    torque_bias=(0.0019, -0.0012, 0.0006),
)
#: Mini40 SI-40-2 sensing ranges: Fx, Fy, Fz (N), Tx, Ty, Tz (N·m) (docs/devices.md#ati-mini40-sensor)
MINI40_RANGE = (40.0, 40.0, 120.0, 2.0, 2.0, 2.0)
#: samples of random numbers drawn per numpy call
BLOCK = 4096

_PER_MIN = 1.0 / 60.0



@dataclass(frozen=True)
class SensorParams:
    """Parameters of the simulated Mini40 (SI).

    Attributes
    ----------
    payload : GravityParams
        Mass, centre of mass and biases at t = 0 of what hangs below the sensor; default
        :data:`HANDPIECE`.
    noise_force, noise_torque : float
        1σ white noise per component and sample (N, N·m); defaults 0.002 N and 0.07e-3 N·m.
    drift_force, drift_torque : tuple of 3 float
        Linear bias drift (N/s, N·m/s); defaults (3, −2, 4) mN/min and (0.05, −0.03, 0.02)
        mN·m/min.
    walk_force, walk_torque : float
        Random-walk intensity of the bias (N/√s, N·m/√s); the bias wanders by
        ``walk·√t`` (1σ) after t seconds. Default 0 (off).
    quantum_force, quantum_torque : float
        Resolution (N, N·m per count); 0 (default) leaves the values unquantised.
    full_scale : tuple of 6 float
        Saturation per component (N, N·m); default the SI-40-2 ranges.
    """

    payload: GravityParams = HANDPIECE
    noise_force: float = 0.002
    noise_torque: float = 0.07e-3
    drift_force: tuple[float, float, float] = (0.003 * _PER_MIN, -0.002 * _PER_MIN, 0.004 * _PER_MIN)
    drift_torque: tuple[float, float, float] = (0.05e-3 * _PER_MIN, -0.03e-3 * _PER_MIN,
                                                0.02e-3 * _PER_MIN)
    walk_force: float = 0.0
    walk_torque: float = 0.0
    quantum_force: float = 0.0
    quantum_torque: float = 0.0
    full_scale: tuple[float, ...] = field(default=MINI40_RANGE)

    def __post_init__(self) -> None:
        if not isinstance(self.payload, GravityParams):
            raise InputError(f"payload must be a GravityParams, got {type(self.payload).__name__}")
        check("payload.mass", self.payload.mass, 0.0, 5.0, "kg")
        check("noise_force", self.noise_force, 0.0, 1.0, "N")
        check("noise_torque", self.noise_torque, 0.0, 0.05, "N*m")
        check_vec("drift_force", self.drift_force, 3, -1e-2, 1e-2, "N/s")
        check_vec("drift_torque", self.drift_torque, 3, -1e-3, 1e-3, "N*m/s")
        check("walk_force", self.walk_force, 0.0, 0.1, "N/sqrt(s)")
        check("walk_torque", self.walk_torque, 0.0, 0.01, "N*m/sqrt(s)")
        check("quantum_force", self.quantum_force, 0.0, 1.0, "N")
        check("quantum_torque", self.quantum_torque, 0.0, 0.1, "N*m")
        check_vec("full_scale", self.full_scale, 6, 1e-3, 1e4, "N or N*m")


# --- contact wrench at the sensor -------------------------------------------------------------


def contact_at_sensor(f_tip_tool, T_sensor_tool, torque_tip_tool=None) -> np.ndarray:
    """A force (and moment) applied at the tool tip, as the wrench about the sensor origin in S.

    The inverse of :func:`dentical.control.wrench.wrench_sensor_to_tool`: with ``T_sensor_tool``
    = (R_ST, p_ST), ``f_S = R_ST·f_T`` and ``τ_S = R_ST·τ_T + p_ST × f_S``.

    Parameters
    ----------
    f_tip_tool : array_like, shape (..., 3)
        Force applied to the tool at its tip, in tool (TRF) axes (N).
    T_sensor_tool : array_like, shape (4, 4) or (..., 4, 4)
        Tool frame in the sensor frame (m).
    torque_tip_tool : array_like, shape (..., 3), optional
        Moment applied to the tool about its tip, in tool axes (N·m); zero if omitted.

    Returns
    -------
    ndarray, shape (..., 6)
        ``[f_S, τ_S]`` (N, N·m).
    """
    f = np.asarray(f_tip_tool, dtype=float)
    T = np.asarray(T_sensor_tool, dtype=float)
    R, p = T[..., :3, :3], T[..., :3, 3]
    f_S = np.einsum("...ij,...j->...i", R, f)
    tau_S = np.cross(p, f_S)
    if torque_tip_tool is not None:
        tau_S = tau_S + np.einsum("...ij,...j->...i", R, np.asarray(torque_tip_tool, dtype=float))
    return np.concatenate(np.broadcast_arrays(f_S, tau_S), axis=-1)


class ContactMapper:
    """Per-tick :func:`contact_at_sensor` with the tool's pose in S fixed; plain floats.

    Parameters
    ----------
    T_sensor_tool : array_like, shape (4, 4)
        Tool frame in the sensor frame (m).

    Notes
    -----
    Results are 6-tuples ``(fx, fy, fz, tx, ty, tz)`` in S about the sensor origin (N, N·m).
    """

    __slots__ = ("_R", "_p")

    def __init__(self, T_sensor_tool) -> None:
        T = np.asarray(T_sensor_tool, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InputError(f"T_sensor_tool: expected a finite 4x4 transform, got shape {T.shape}")
        self._R = tuple(T[:3, :3].reshape(9).tolist())
        self._p = tuple(T[:3, 3].tolist())

    def tool(self, f_tool: Sequence[float], torque_tool: Sequence[float] | None = None):
        """From a force (N) and moment (N·m) at the tip in tool axes."""
        a, b, c, d, e, f, g, h, i = self._R
        fx, fy, fz = f_tool
        Fx = a * fx + b * fy + c * fz
        Fy = d * fx + e * fy + f * fz
        Fz = g * fx + h * fy + i * fz
        px, py, pz = self._p
        # τ_S = p × f_S (+ R·τ_T)
        Tx = py * Fz - pz * Fy
        Ty = pz * Fx - px * Fz
        Tz = px * Fy - py * Fx
        if torque_tool is not None:
            mx, my, mz = torque_tool
            Tx += a * mx + b * my + c * mz
            Ty += d * mx + e * my + f * mz
            Tz += g * mx + h * my + i * mz
        return (Fx, Fy, Fz, Tx, Ty, Tz)

    def base(self, R_BT, f_base: Sequence[float], torque_base: Sequence[float] | None = None):
        """From a force (N) and moment (N·m) at the tip in base axes, with the tool at ``R_BT``.

        ``R_BT`` (3×3 or 9 floats row-major) orients the tool in the base; the force is first
        rotated into tool axes, ``f_T = R_BTᵀ·f_B``.
        """
        r = R_BT.ravel().tolist() if isinstance(R_BT, np.ndarray) else (
            [*R_BT[0], *R_BT[1], *R_BT[2]] if len(R_BT) == 3 else R_BT)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        x, y, z = f_base
        f_T = (r00 * x + r10 * y + r20 * z, r01 * x + r11 * y + r21 * z, r02 * x + r12 * y + r22 * z)
        if torque_base is None:
            return self.tool(f_T)
        x, y, z = torque_base
        t_T = (r00 * x + r10 * y + r20 * z, r01 * x + r11 * y + r21 * z, r02 * x + r12 * y + r22 * z)
        return self.tool(f_T, t_T)


# --- the sensor ------------------------------------------------------------------------------


class SimForceSensor:
    """The raw wrench of the Mini40 in S: contact + payload + drifting bias + noise.

    Parameters
    ----------
    params : SensorParams, optional
        Defaults if omitted.
    rng : numpy.random.Generator, optional
        Source of the noise and the random walk; ``default_rng(0)`` if omitted.

    Notes
    -----
    :meth:`sample` takes absolute times (s) from t = 0, at which the bias equals the payload's
    ``force_bias``/``torque_bias``. Times should not decrease (the random walk integrates
    over the time since the previous sample).
    """

    def __init__(self, params: SensorParams | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.params = p = params if params is not None else SensorParams()
        self._rng = generator(rng)
        pl = p.payload
        m = float(pl.mass)
        self._w = tuple(m * float(g) for g in pl.gravity_base)  # weight in the base (N)
        self._c = tuple(float(x) for x in pl.com)
        self._bias0 = tuple(float(x) for x in (*pl.force_bias, *pl.torque_bias))
        self._rate = tuple(float(x) for x in (*p.drift_force, *p.drift_torque))
        self._sigma = (p.noise_force,) * 3 + (p.noise_torque,) * 3
        self._walk_sigma = (p.walk_force,) * 3 + (p.walk_torque,) * 3
        self._walking = p.walk_force > 0.0 or p.walk_torque > 0.0
        self._noisy = p.noise_force > 0.0 or p.noise_torque > 0.0
        self._quantum = (p.quantum_force,) * 3 + (p.quantum_torque,) * 3
        self._quantised = p.quantum_force > 0.0 or p.quantum_torque > 0.0
        self._fs = tuple(float(x) for x in p.full_scale)
        self._walk = [0.0] * 6
        self._t_prev: float | None = None
        self._block: list[list[float]] = []
        self._k = BLOCK
        self._dropout_s: float | None = None  # requested, starts at the next sample
        self._dropout_until = -math.inf
        self._spike: tuple[int, float] | None = None

    def _normals(self) -> list[float]:
        """12 standard normals (6 for the noise, 6 for the walk) from the current block."""
        if self._k >= BLOCK:
            self._block = self._rng.standard_normal((BLOCK, 12)).tolist()
            self._k = 0
        row = self._block[self._k]
        self._k += 1
        return row

    # --- fault hooks --------------------------------------------------------------------------

    def dropout(self, duration: float) -> None:
        """Deliver nothing for ``duration`` seconds, from the next call of :meth:`sample` on."""
        self._dropout_s = check("duration", duration, 0.0, 3600.0, "s")

    def spike(self, magnitude: float, axis: int = 2) -> None:
        """Add ``magnitude`` (N for axes 0–2, N·m for 3–5) to one component of the next sample."""
        if axis not in range(6):
            raise InputError(f"axis must be 0..5 (fx, fy, fz, tx, ty, tz), got {axis!r}")
        m = float(magnitude)
        if not math.isfinite(m):
            raise InputError(f"magnitude {magnitude!r} is not finite")
        self._spike = (axis, m)

    # --- model --------------------------------------------------------------------------------

    def bias(self, t: float) -> tuple[float, ...]:
        """Bias at time ``t`` (s) without noise: payload bias + linear drift + the walk so far."""
        w = self._walk
        return tuple(b + r * t + w[k] for k, (b, r) in enumerate(zip(self._bias0, self._rate)))

    def gravity(self, R_BS) -> tuple[float, ...]:
        """The payload's weight as seen in S (no bias), 6-tuple (N, N·m); plain floats."""
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = flat_rotation(R_BS)
        wx, wy, wz = self._w
        gx = r00 * wx + r10 * wy + r20 * wz  # R_BSᵀ·(m·g_B)
        gy = r01 * wx + r11 * wy + r21 * wz
        gz = r02 * wx + r12 * wy + r22 * wz
        cx, cy, cz = self._c
        return (gx, gy, gz, cy * gz - cz * gy, cz * gx - cx * gz, cx * gy - cy * gx)

    def sample(self, t: float, R_BS, contact: Sequence[float] | None = None):
        """One raw sample.

        Parameters
        ----------
        t : float
            Time of the sample (s, from 0).
        R_BS : array_like, shape (3, 3), or 9 floats row-major
            Sensor orientation in the base frame.
        contact : sequence of 6 float, optional
            Wrench applied to the tool, about the sensor origin in S (N, N·m); zero if omitted.

        Returns
        -------
        tuple of 6 float or None
            ``(fx, fy, fz, tx, ty, tz)`` in S (N, N·m); None during a dropout.
        """
        t = float(t)
        dt = 0.0 if self._t_prev is None else t - self._t_prev
        self._t_prev = t
        n = self._normals() if (self._noisy or self._walking) else None
        if self._walking and dt > 0.0:
            sq = math.sqrt(dt)
            w, ws = self._walk, self._walk_sigma
            for k in range(6):
                w[k] += ws[k] * sq * n[6 + k]
        if self._dropout_s is not None:
            self._dropout_until = t + self._dropout_s
            self._dropout_s = None
        if t < self._dropout_until:
            return None
        g = self.gravity(R_BS)
        b0, rate, w = self._bias0, self._rate, self._walk
        c = contact if contact is not None else (0.0,) * 6
        if n is not None:
            s = self._sigma
            v = [g[k] + c[k] + b0[k] + rate[k] * t + w[k] + s[k] * n[k] for k in range(6)]
        else:
            v = [g[k] + c[k] + b0[k] + rate[k] * t + w[k] for k in range(6)]
        if self._spike is not None:
            axis, spike = self._spike
            self._spike = None
            v[axis] += spike
        if self._quantised:
            v = [round(x / dq) * dq if dq > 0.0 else x for x, dq in zip(v, self._quantum)]
        fs = self._fs
        return tuple([f if x > f else -f if x < -f else x for x, f in zip(v, fs)])

    def expected(self, t: float, R_BS, contact: Sequence[float] | None = None) -> np.ndarray:
        """The noise-free reading through the shared payload model (numpy), shape (6,).

        ``gravity_wrench(R_BS, payload) + contact + drift(t) + walk``: what :meth:`sample`
        returns without noise, spike, quantisation or saturation; for tests and metrics.
        """
        w = gravity_wrench(np.asarray(R_BS, dtype=float).reshape(3, 3), self.params.payload)
        w = w + np.asarray(self._rate) * float(t) + np.asarray(self._walk)
        if contact is not None:
            w = w + np.asarray(contact, dtype=float)
        return w

