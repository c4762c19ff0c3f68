"""The tooth, its root canal and the endodontic file in it: contact forces, torque and fracture.

Models of docs/simulation.md#tooth-and-canal and docs/simulation.md#file-torque-and-fracture,
with the magnitudes of docs/control.md#torques-and-fracture.

Geometry (base frame, randomised at construction from the generator):

* The canal axis starts at the **entrance** (orifice), ``entrance_distance`` (3 mm) below the
  starting tool tip along the starting tool axis, shifted sideways by 1–2 mm and tilted by 3–8°
  from that axis (uniform magnitudes, uniform directions), so that self-alignment, not a
  memorised pose, finds it.
* Optionally the canal **curves**: straight to ``curve_start`` (depth along the canal), then an
  arc of ``curve_radius`` through ``curve_angle`` in a random plane, then straight again. Depth is
  measured along this centreline; the working length (default 15 mm) and the canal floor
  (``floor_beyond`` = 0.5 mm past it, the apical stop) are depths.
* The **lumen** tapers from ``orifice_radius`` at the entrance to ``apex_radius`` at the working
  length; the file tip (``FileParams.tip_diameter``) moves freely inside the clearance.
* Above the entrance an **access cavity** opens as a funnel (half-angle ``funnel_angle``, height
  ``access_depth``) up to the occlusal surface; beyond the funnel's rim that surface is flat.

Forces on the tool (applied *to* the tool, at its tip, base frame; docs/conventions.md#twists-and-wrenches):

* **Lateral, inside the canal**: the tip is held in the lumen and the file bends, so a deviation
  d of the (unbent) tip from the centreline beyond the clearance gives ``−k_lat·(d − clearance)``
  toward the axis, k_lat = 0.3 N/mm (the file's compliance, 0.1–0.5 N/mm). The file's shaft at
  the orifice does the same with ``shaft_stiffness``, at the point of the tool axis at the
  entrance: it adds a lateral force and a moment about the tip (``moment_base``), which is what
  lets compliant θx/θy axes align the tool with the canal.
* **Walls of the access cavity and the occlusal surface**: stiff (5 N/mm) along their normals;
  a tip pressed onto the funnel is pushed toward the orifice.
* **Axial**: cutting resistance ``−b·v`` while advancing (1000 N·s/m while the file turns
  forward: 1 N feeds 1 mm/s; ten times that without forward rotation), a friction growing with
  the engaged length, a light drag while withdrawing, and a stiff spring (5 N/mm) plus damping
  beyond the canal floor.

Torque on the file, ``τ = τ0 + c·L·f(feed, rpm)`` (docs/simulation.md#file-torque-and-fracture):
τ0 = 0.4 N·cm once 1 mm is engaged, c = 0.05 N·cm per mm of engaged length L, and
``f = ½ + ½·min(h/0.15 mm, 4)`` with h the uncut chip load, which the feed builds up and each
forward revolution removes (``dh/dt = v − n·h``, n in rev/s). In steady cutting h is the feed
per revolution, so f is ½ while dwelling and 1 at a feed of 1 mm/s at 400 rpm; and f does not
jump during the few ms in which a start or a reversal turns the file slowly. Deep in the
default canal τ is 0.9–1.2 N·cm, inside the 0.8–2.2 N·cm operating range; an aggressive feed
(≳ 3 mm/s at 400 rpm) can break the default file by itself. A slow random fluctuation (5 %,
20 ms correlation) stands for the dentine. Turning backwards costs ``reverse_factor`` = 0.3 of
the dwelling torque (the file does not cut).

**Taper lock**: events arrive as a Poisson process while cutting (turning forward with at least
2 mm engaged), at a rate ``lock_rate·(L/10 mm)·f`` (0.1 /s at 10 mm and the reference feed: one
every 5–15 s deep in the canal). While locked the tip does not turn and the file winds up like a
torsion spring, ``τ = τ_lock + k_twist·Δθ`` with Δθ the angle turned since the lock; k_twist is
drawn per event (median 2.4 mN·m/rad, lognormal 30 %), i.e. a ramp of 5–20 N·cm/s at
300–600 rpm. Only turning backwards (negative rpm) releases the lock; stopping holds the torque.

**Fracture**: torsional when |τ| exceeds the file's fracture torque (median 2.0 N·cm, a
mid-size file inside ISO 3630-1's 0.4–4.9 N·cm; lognormal 6 %, drawn per file). Fatigue by
Miner's rule: each revolution with the tip past the start of the curve adds ``1/N_f``, with
``N_f = N_ref·(r/r_ref)²·(θ_ref/θ)``: N_ref = 600 cycles at r_ref = 5 mm and θ_ref = 45°, θ the
part of the curve's angle the file has entered. Cycles to failure fall with a smaller radius and
a larger angle and do not depend on rpm (Pruett et al. 1997); the exponent 2 follows from a
bending strain ∝ 1/r and a Coffin–Manson exponent of about −2, the 1/θ from the length of file
under strain. These numbers are this simulator's choice, not measured on the rig. The damage
belongs to the :class:`SimFile`, which outlives a canal: pass the same file to the next canal.

With these defaults a controller that reverses on the rig's 400 mA (1.45 N·cm with
:mod:`dentical.sim.spindle`'s k_t) within a few tens of ms survives the locks, while one that
never reverses breaks a file at most locks, which come every 5–15 s deep in the canal.

After a fracture the file's stub no longer loads the tool: forces and torque are zero, and the
output keeps naming the mode.

Per-tick cost: plain floats, one projection onto the centreline; random numbers from the
generator passed in, drawn in blocks or once per event (same seed and inputs → bit-identical
outputs). Units: m, m/s, rad, rpm at the API (positive = clockwise seen from the handpiece =
about the tool's +z), N, N·m, s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from dentical.errors import InputError
from dentical.sim._checks import check, check_range, generator

__all__ = [
    "CanalOutput",
    "CanalParams",
    "FileParams",
    "SimCanal",
    "SimFile",
]

_RPM = 2.0 * math.pi / 60.0  # rad/s per rpm
_MM = 1e-3
_NCM = 0.01  # N·m per N·cm
#: random numbers drawn per numpy call for the torque fluctuation
BLOCK = 4096
#: ISO 3630-1's range of fracture torques (N·m), docs/control.md#torques-and-fracture
FRACTURE_RANGE = (0.4 * _NCM, 4.9 * _NCM)


def _vec3(x, name: str) -> tuple[float, float, float]:
    v = x.tolist() if isinstance(x, np.ndarray) else list(x)
    if len(v) != 3:
        raise InputError(f"{name}: expected 3 numbers, got {len(v)}")
    return float(v[0]), float(v[1]), float(v[2])


# --- the file -------------------------------------------------------------------------------


@dataclass(frozen=True)
class FileParams:
    """One endodontic file (SI).

    Attributes
    ----------
    fracture_torque : float
        Median torsional fracture torque (N·m); default 0.020 (2.0 N·cm).
    fracture_spread : float
        Lognormal σ of the fracture torque between files; default 0.06 (draws are kept within
        ±2.5σ and ISO 3630-1's 0.4–4.9 N·cm).
    twist_stiffness : float
        Median torsional stiffness of a locked file (N·m/rad); default 2.4e-3.
    twist_spread : float
        Lognormal σ of the stiffness between lock events; default 0.3.
    fatigue_cycles, fatigue_radius, fatigue_angle : float
        N_ref cycles to failure at curvature radius r_ref (m) and angle θ_ref (rad); defaults 600,
        5 mm, 45°.
    tip_diameter : float
        Diameter at the tip (m); default 0.25 mm (ISO size 25).
    taper : float
        Increase of the diameter per length (m/m); default 0.04 (a ".04" rotary file).
    """

    fracture_torque: float = 2.0 * _NCM
    fracture_spread: float = 0.06
    twist_stiffness: float = 2.4e-3
    twist_spread: float = 0.3
    fatigue_cycles: float = 600.0
    fatigue_radius: float = 5 * _MM
    fatigue_angle: float = math.radians(45.0)
    tip_diameter: float = 0.25 * _MM
    taper: float = 0.04

    def __post_init__(self) -> None:
        check("fracture_torque", self.fracture_torque, *FRACTURE_RANGE, "N*m")
        check("fracture_spread", self.fracture_spread, 0.0, 1.0, "")
        check("twist_stiffness", self.twist_stiffness, 0.0, 1.0, "N*m/rad", open_lo=True)
        check("twist_spread", self.twist_spread, 0.0, 2.0, "")
        check("fatigue_cycles", self.fatigue_cycles, 0.0, 1e9, "cycles", open_lo=True)
        check("fatigue_radius", self.fatigue_radius, 0.0, 1.0, "m", open_lo=True)
        check("fatigue_angle", self.fatigue_angle, 0.0, math.pi, "rad", open_lo=True)
        check("tip_diameter", self.tip_diameter, 0.0, 2 * _MM, "m", open_lo=True)
        check("taper", self.taper, 0.0, 0.2, "")


class SimFile:
    """A file's strength and its history; outlives a canal (fatigue damage persists).

    Parameters
    ----------
    params : FileParams, optional
    rng : numpy.random.Generator, optional
        Draws this file's fracture torque; without it the file has the median.

    Attributes
    ----------
    fracture_torque : float
        This file's torsional fracture torque (N·m).
    damage : float
        Miner's sum so far (fracture at 1).
    revolutions : float
        Revolutions turned in either direction while in a canal.
    fractured : str or None
        ``"torsional"`` or ``"fatigue"`` once broken.
    """

    def __init__(self, params: FileParams | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.params = p = params if params is not None else FileParams()
        z = 0.0 if rng is None else float(rng.standard_normal())
        z = max(-2.5, min(2.5, z))
        lo, hi = FRACTURE_RANGE
        self.fracture_torque = min(hi, max(lo, p.fracture_torque * math.exp(p.fracture_spread * z)))
        self.damage = 0.0
        self.revolutions = 0.0
        self.fractured: str | None = None

    def cycles_to_failure(self, radius: float, angle: float) -> float:
        """N_f at a curvature of ``radius`` (m) through ``angle`` (rad); inf for a straight file."""
        if angle <= 0.0 or not math.isfinite(radius):
            return math.inf
        p = self.params
        return p.fatigue_cycles * (radius / p.fatigue_radius) ** 2 * (p.fatigue_angle / angle)


# --- the canal ------------------------------------------------------------------------------


@dataclass(frozen=True)
class CanalParams:
    """Tooth, canal and contact parameters (SI; angles in rad).

    Attributes
    ----------
    entrance_distance : float
        Entrance below the starting tip along the starting tool axis (m); default 3 mm.
    tilt_range : tuple of 2 float
        Range of the canal's tilt from the starting tool axis (rad); default 3–8°.
    offset_range : tuple of 2 float
        Range of the entrance's sideways offset from the starting tool axis (m); default 1–2 mm.
    working_length : float
        Target depth (m from the entrance, along the centreline); default 15 mm.
    floor_beyond : float
        Canal floor (apical stop) this far past the working length (m); default 0.5 mm.
    orifice_radius, apex_radius : float
        Lumen radius at the entrance and at the working length (m); defaults 0.2 and 0.1 mm.
    access_depth : float
        Height of the access cavity above the entrance (m); default 2.5 mm.
    funnel_angle : float
        Half-angle of the access cavity (rad); default 45°.
    curve_start, curve_radius, curve_angle : float
        Depth where the curve begins (m), its radius (m) and angle (rad); defaults 10 mm, 8 mm,
        20°. ``curve_angle`` = 0 makes a straight canal.
    lateral_stiffness : float
        File compliance at the tip (N/m); default 300 (0.3 N/mm).
    shaft_stiffness : float
        The same at the orifice (N/m); default 300.
    wall_stiffness, wall_damping : float
        Access cavity, occlusal surface and canal floor (N/m, N·s/m); defaults 5000 and 20.
    feed_damping : float
        Axial resistance while advancing with forward rotation (N·s/m); default 1000.
    stall_damping : float
        The same without forward rotation (N·s/m); default 10000.
    withdraw_damping : float
        Axial drag while withdrawing (N·s/m); default 100.
    friction : float
        Axial friction per metre of engaged length (N/m); default 20 (0.3 N at 15 mm).
    friction_speed : float
        Speed over which the friction reaches its full value (m/s); default 0.1 mm/s.
    torque_base : float
        τ0 (N·m); default 0.004 (0.4 N·cm).
    torque_per_length : float
        c (N·m per m of engaged length); default 0.5 (0.05 N·cm/mm).
    feed_ref : float
        Chip load (feed per revolution) at which f = 1 (m/rev); default 0.15 mm.
    feed_cap : float
        Cap on (chip load)/feed_ref in f; default 4.
    torque_noise, torque_noise_time : float
        Relative 1σ and correlation time (s) of the torque fluctuation; defaults 0.05, 0.02 s.
    reverse_factor : float
        Torque turning backwards, relative to the dwelling torque; default 0.3.
    lock_rate, lock_length : float
        Taper-lock rate (1/s) at engaged length ``lock_length`` (m) and f = 1; defaults 0.1 /s,
        10 mm. 0 disables locks.
    lock_min_engaged : float
        No locks with less engaged (m); default 2 mm.
    engage_ramp : float
        τ0 and the feed resistance build up over this first engaged length (m); default 1 mm.
    file : FileParams
        The file a canal makes when it is not given one.
    """

    entrance_distance: float = 3 * _MM
    tilt_range: tuple[float, float] = (math.radians(3.0), math.radians(8.0))
    offset_range: tuple[float, float] = (1 * _MM, 2 * _MM)
    working_length: float = 15 * _MM
    floor_beyond: float = 0.5 * _MM
    orifice_radius: float = 0.2 * _MM
    apex_radius: float = 0.1 * _MM
    access_depth: float = 2.5 * _MM
    funnel_angle: float = math.radians(45.0)
    curve_start: float = 10 * _MM
    curve_radius: float = 8 * _MM
    curve_angle: float = math.radians(20.0)
    lateral_stiffness: float = 300.0
    shaft_stiffness: float = 300.0
    wall_stiffness: float = 5000.0
    wall_damping: float = 20.0
    feed_damping: float = 1000.0
    stall_damping: float = 10000.0
    withdraw_damping: float = 100.0
    friction: float = 20.0
    friction_speed: float = 0.1 * _MM
    torque_base: float = 0.4 * _NCM
    torque_per_length: float = 0.05 * _NCM / _MM
    feed_ref: float = 0.15 * _MM
    feed_cap: float = 4.0
    torque_noise: float = 0.05
    torque_noise_time: float = 0.02
    reverse_factor: float = 0.3
    lock_rate: float = 0.1
    lock_length: float = 10 * _MM
    lock_min_engaged: float = 2 * _MM
    engage_ramp: float = 1 * _MM
    file: FileParams = field(default_factory=FileParams)

    def __post_init__(self) -> None:
        c = check
        c("entrance_distance", self.entrance_distance, -0.05, 0.05, "m")
        check_range("tilt_range", self.tilt_range, 0.0, math.radians(45.0), "rad")
        check_range("offset_range", self.offset_range, 0.0, 0.01, "m")
        c("working_length", self.working_length, 0.0, 0.04, "m", open_lo=True)
        c("floor_beyond", self.floor_beyond, 0.0, 0.005, "m")
        c("orifice_radius", self.orifice_radius, 0.0, 0.003, "m", open_lo=True)
        c("apex_radius", self.apex_radius, 0.0, self.orifice_radius, "m", open_lo=True)
        c("access_depth", self.access_depth, 0.0, 0.01, "m")
        c("funnel_angle", self.funnel_angle, 0.0, math.radians(80.0), "rad", open_lo=True)
        c("curve_angle", self.curve_angle, 0.0, math.radians(90.0), "rad")
        if self.curve_angle > 0.0:
            c("curve_start", self.curve_start, 0.0, self.working_length, "m")
            c("curve_radius", self.curve_radius, 0.5 * _MM, 0.1, "m")
        c("lateral_stiffness", self.lateral_stiffness, 0.0, 1e5, "N/m")
        c("shaft_stiffness", self.shaft_stiffness, 0.0, 1e5, "N/m")
        c("wall_stiffness", self.wall_stiffness, 0.0, 1e7, "N/m", open_lo=True)
        c("wall_damping", self.wall_damping, 0.0, 1e5, "N*s/m")
        c("feed_damping", self.feed_damping, 0.0, 1e6, "N*s/m")
        c("stall_damping", self.stall_damping, 0.0, 1e7, "N*s/m")
        c("withdraw_damping", self.withdraw_damping, 0.0, 1e6, "N*s/m")
        c("friction", self.friction, 0.0, 1e4, "N/m")
        c("friction_speed", self.friction_speed, 0.0, 0.1, "m/s", open_lo=True)
        c("torque_base", self.torque_base, 0.0, 0.1, "N*m")
        c("torque_per_length", self.torque_per_length, 0.0, 10.0, "N*m/m")
        c("feed_ref", self.feed_ref, 0.0, 0.01, "m/rev", open_lo=True)
        c("feed_cap", self.feed_cap, 0.0, 100.0, "", open_lo=True)
        c("torque_noise", self.torque_noise, 0.0, 0.5, "")
        c("torque_noise_time", self.torque_noise_time, 0.0, 10.0, "s", open_lo=True)
        c("reverse_factor", self.reverse_factor, 0.0, 10.0, "")
        c("lock_rate", self.lock_rate, 0.0, 1e3, "1/s")
        c("lock_length", self.lock_length, 0.0, 0.04, "m", open_lo=True)
        c("lock_min_engaged", self.lock_min_engaged, 0.0, 0.04, "m")
        c("engage_ramp", self.engage_ramp, 0.0, 0.01, "m", open_lo=True)
        if not isinstance(self.file, FileParams):
            raise InputError(f"file must be a FileParams, got {type(self.file).__name__}")


class CanalOutput(NamedTuple):
    """One step of :class:`SimCanal` (a named tuple: cheap to make every tick).

    Attributes
    ----------
    force_base : tuple of 3 float
        Force applied to the tool at its tip (N), base frame.
    torque_about_axis : float
        Moment the tooth applies to the file about the tool's +z (N·m): negative while it
        resists clockwise (positive-rpm) rotation. Its magnitude is the file torque.
    depth : float
        Depth of the tip along the centreline from the entrance (m); negative above it.
    engaged_length : float
        Length of file inside the canal (m).
    locked : bool
        A taper lock holds the tip.
    fractured : str or None
        ``"torsional"`` or ``"fatigue"`` once the file has broken.
    alignment_error : float
        Angle between the tool axis and the canal's centreline at the tip's depth (rad).
    moment_base : tuple of 3 float
        Moment about the tip from the shaft's contact at the orifice (N·m), base frame.
    """

    force_base: tuple[float, float, float]
    torque_about_axis: float
    depth: float
    engaged_length: float
    locked: bool
    fractured: str | None
    alignment_error: float
    moment_base: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _unit(v: Sequence[float], name: str) -> tuple[float, float, float]:
    x, y, z = v
    n = math.sqrt(x * x + y * y + z * z)
    if not (n > 1e-12 and math.isfinite(n)):
        raise InputError(f"{name} must be a finite non-zero vector, got {tuple(v)!r}")
    return x / n, y / n, z / n


def _perp_basis(a: tuple[float, float, float]):
    """Two unit vectors completing ``a`` to a right-handed orthonormal basis."""
    ax, ay, az = a
    # cross with the base axis least aligned with a: never degenerate
    h = (1.0, 0.0, 0.0) if abs(ax) < 0.9 else (0.0, 1.0, 0.0)
    e1 = _unit((ay * h[2] - az * h[1], az * h[0] - ax * h[2], ax * h[1] - ay * h[0]), "basis")
    e2 = (ay * e1[2] - az * e1[1], az * e1[0] - ax * e1[2], ax * e1[1] - ay * e1[0])
    return e1, e2


class SimCanal:
    """A randomised tooth and canal with a file in it.

    Parameters
    ----------
    params : CanalParams, optional
        Defaults if omitted.
    rng : numpy.random.Generator, optional
        Draws the geometry, the file (if not given), the lock events and the torque fluctuation;
        ``default_rng(0)`` if omitted.
    tip0 : array_like, shape (3,)
        The tool tip's starting position (m, base frame).
    axis0 : array_like, shape (3,)
        The tool's starting +z axis (base frame; normalised here).
    file : SimFile, optional
        The file, with its fatigue history; a new one from ``params.file`` if omitted.

    Attributes
    ----------
    entrance : ndarray, shape (3,)
        The canal's entrance (m, base frame).
    axis : ndarray, shape (3,)
        The canal's direction at the entrance (unit, base frame), pointing deeper.
    tilt, offset : float
        The drawn tilt from ``axis0`` (rad) and sideways offset of the entrance (m).
    curve_normal : ndarray, shape (3,)
        Direction the canal bends toward (unit, ⟂ ``axis``).
    file : SimFile
    max_depth : float
        Deepest depth reached so far (m).
    """

    def __init__(self, params: CanalParams | None = None, rng: np.random.Generator | None = None,
                 tip0=(0.0, 0.0, 0.0), axis0=(0.0, 0.0, -1.0), file: SimFile | None = None) -> None:
        self.params = p = params if params is not None else CanalParams()
        self._rng = rng = generator(rng)
        tip = _vec3(tip0, "tip0")
        a0 = _unit(_vec3(axis0, "axis0"), "axis0")
        e1, e2 = _perp_basis(a0)
        u = rng.random(5).tolist()
        tilt = p.tilt_range[0] + (p.tilt_range[1] - p.tilt_range[0]) * u[0]
        az = 2.0 * math.pi * u[1]
        off = p.offset_range[0] + (p.offset_range[1] - p.offset_range[0]) * u[2]
        az_off = 2.0 * math.pi * u[3]
        ct, st, ca, sa = math.cos(tilt), math.sin(tilt), math.cos(az), math.sin(az)
        a = _unit([ct * a0[k] + st * (ca * e1[k] + sa * e2[k]) for k in range(3)], "axis")
        co, so = math.cos(az_off), math.sin(az_off)
        E = tuple(tip[k] + p.entrance_distance * a0[k] + off * (co * e1[k] + so * e2[k])
                  for k in range(3))
        b1, b2 = _perp_basis(a)
        cb, sb = math.cos(2.0 * math.pi * u[4]), math.sin(2.0 * math.pi * u[4])
        n = tuple(cb * b1[k] + sb * b2[k] for k in range(3))
        self.tilt, self.offset = tilt, off
        self._E, self._a, self._n = E, a, n
        self.entrance, self.axis, self.curve_normal = np.array(E), np.array(a), np.array(n)
        self.file = file if file is not None else SimFile(p.file, rng)
        # the curve: centre O, end point and end tangent, depth at its end
        self._curved = p.curve_angle > 0.0
        r, th, sc = p.curve_radius, p.curve_angle, p.curve_start
        self._O = tuple(E[k] + sc * a[k] + r * n[k] for k in range(3))
        self._Pend = tuple(self._O[k] + r * (math.sin(th) * a[k] - math.cos(th) * n[k]) for k in range(3))
        self._tend = tuple(math.cos(th) * a[k] + math.sin(th) * n[k] for k in range(3))
        self._send = sc + r * th
        self._floor = p.working_length + p.floor_beyond
        self._tan_funnel = math.tan(p.funnel_angle)
        self._cf, self._sf = math.cos(p.funnel_angle), math.sin(p.funnel_angle)
        self._tip_r = 0.5 * self.file.params.tip_diameter
        # state
        self.max_depth = -math.inf
        self.locked = False
        self._twist = 0.0
        self._k_twist = 0.0
        self._tau_lock = 0.0
        self._hazard = 0.0
        self._budget = float(rng.exponential())
        self._xi = 0.0  # torque fluctuation, unit variance
        self._chip = 0.0  # uncut chip load (m)
        self._normals: list[float] = []
        self._k = BLOCK
        self._tau_cut = 0.0  # last cutting torque (N·m), where a forced lock starts from
        self.locks = 0  # lock events so far

    # --- geometry -----------------------------------------------------------------------------

    @property
    def working_length(self) -> float:
        """Target depth (m)."""
        return self.params.working_length

    @property
    def completeness(self) -> float:
        """Fraction of the working length reached so far, ``max_depth/working_length`` in [0, 1]."""
        return min(1.0, max(0.0, self.max_depth / self.params.working_length))

    def lumen_radius(self, depth: float) -> float:
        """Radius of the lumen at ``depth`` (m), tapering from the orifice to the working length."""
        p = self.params
        u = min(max(depth / p.working_length, 0.0), 1.0)
        return p.orifice_radius + (p.apex_radius - p.orifice_radius) * u

    def centreline(self, p_base) -> tuple[float, tuple[float, float, float], tuple[float, float, float]]:
        """Project a point onto the centreline: (depth (m), closest point, unit tangent), base frame."""
        return self._project(*_vec3(p_base, "p_base"))

    def point_at(self, depth: float) -> tuple[np.ndarray, np.ndarray]:
        """The centreline's point (m) and unit tangent at ``depth`` (m), base frame, shape (3,) each.

        Negative depths extend the canal's initial direction above the entrance.
        """
        p = self.params
        s = float(depth)
        E, a, n = self._E, self._a, self._n
        if not self._curved or s <= p.curve_start:
            return np.array([E[k] + s * a[k] for k in range(3)]), np.array(a)
        if s <= self._send:
            phi = (s - p.curve_start) / p.curve_radius
            sp, cp = math.sin(phi), math.cos(phi)
            O, r = self._O, p.curve_radius
            return (np.array([O[k] + r * (sp * a[k] - cp * n[k]) for k in range(3)]),
                    np.array([cp * a[k] + sp * n[k] for k in range(3)]))
        P, t = self._Pend, self._tend
        return np.array([P[k] + (s - self._send) * t[k] for k in range(3)]), np.array(t)

    def _project(self, x: float, y: float, z: float):
        E, a = self._E, self._a
        wx, wy, wz = x - E[0], y - E[1], z - E[2]
        s = wx * a[0] + wy * a[1] + wz * a[2]
        p = self.params
        if self._curved and s > p.curve_start:
            O, n, r = self._O, self._n, p.curve_radius
            ox, oy, oz = x - O[0], y - O[1], z - O[2]
            ua = ox * a[0] + oy * a[1] + oz * a[2]
            un = ox * n[0] + oy * n[1] + oz * n[2]
            phi = math.atan2(ua, -un)
            if phi <= p.curve_angle:
                sp, cp = math.sin(phi), math.cos(phi)
                Q = tuple(O[k] + r * (sp * a[k] - cp * n[k]) for k in range(3))
                t = tuple(cp * a[k] + sp * n[k] for k in range(3))
                return p.curve_start + r * phi, Q, t
            P, t = self._Pend, self._tend
            u = (x - P[0]) * t[0] + (y - P[1]) * t[1] + (z - P[2]) * t[2]
            return self._send + u, tuple(P[k] + u * t[k] for k in range(3)), t
        return s, (E[0] + s * a[0], E[1] + s * a[1], E[2] + s * a[2]), a

    # --- fault hook -------------------------------------------------------------------------

    def lock(self) -> None:
        """Start a taper lock now (a scenario or test hook), whatever the engaged length."""
        if not self.locked:
            self._start_lock(self._tau_cut)

    def _start_lock(self, tau_mag: float) -> None:
        self.locked = True
        self.locks += 1
        self._twist = 0.0
        self._tau_lock = tau_mag
        fp = self.file.params
        self._k_twist = fp.twist_stiffness * math.exp(fp.twist_spread * float(self._rng.standard_normal()))

    def _normal(self) -> float:
        if self._k >= BLOCK:
            self._normals = self._rng.standard_normal(BLOCK).tolist()
            self._k = 0
        v = self._normals[self._k]
        self._k += 1
        return v

    # --- one step ---------------------------------------------------------------------------

    def step(self, dt: float, p_tip_base, axis_tool_base, v_tip_base, rpm: float) -> CanalOutput:
        """Advance by ``dt`` with the tool where it is.

        Parameters
        ----------
        dt : float
            Step (s), > 0.
        p_tip_base : sequence of 3 float
            Tool tip (the unbent file's tip, from the arm's kinematics), m, base frame.
        axis_tool_base : sequence of 3 float
            The tool's +z axis, base frame (any length > 0).
        v_tip_base : sequence of 3 float
            Tip velocity (m/s), base frame.
        rpm : float
            The spindle's actual speed (rpm; positive = clockwise = cutting).

        Returns
        -------
        CanalOutput
        """
        if not dt > 0.0:
            raise InputError(f"dt = {dt!r} s must be positive")
        p = self.params
        px, py, pz = p_tip_base.tolist() if isinstance(p_tip_base, np.ndarray) else p_tip_base
        zx, zy, zz = axis_tool_base.tolist() if isinstance(axis_tool_base, np.ndarray) else axis_tool_base
        vx, vy, vz = v_tip_base.tolist() if isinstance(v_tip_base, np.ndarray) else v_tip_base
        s, Q, t = self._project(px, py, pz)
        if s > self.max_depth:
            self.max_depth = s
        tx, ty, tz = t
        dx, dy, dz = px - Q[0], py - Q[1], pz - Q[2]
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        zn = math.sqrt(zx * zx + zy * zy + zz * zz)
        cx, cy, cz = zy * tz - zz * ty, zz * tx - zx * tz, zx * ty - zy * tx
        align = math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), zx * tx + zy * ty + zz * tz)
        L = min(s, self._floor) if s > 0.0 else 0.0
        f = self.file
        if f.fractured is not None:
            return CanalOutput((0.0, 0.0, 0.0), 0.0, s, L, False, f.fractured, align)
        v_ax = vx * tx + vy * ty + vz * tz
        w = rpm * _RPM
        fx = fy = fz = 0.0
        moment = (0.0, 0.0, 0.0)
        if s >= 0.0:
            # lateral: the tip is held in the lumen, the file bends beyond the clearance
            clear = self.lumen_radius(s) - self._tip_r
            if d > clear and d > 0.0:
                k = -p.lateral_stiffness * (d - (clear if clear > 0.0 else 0.0)) / d
                fx, fy, fz = k * dx, k * dy, k * dz
            # the shaft at the orifice: the point of the tool axis at the entrance's depth
            if p.shaft_stiffness > 0.0 and zn > 0.0:
                fs, moment = self._shaft(px, py, pz, zx / zn, zy / zn, zz / zn)
                fx, fy, fz = fx + fs[0], fy + fs[1], fz + fs[2]
            # axial resistance (negative = pushing the tool back out)
            e = L / p.engage_ramp if L < p.engage_ramp else 1.0
            if v_ax > 0.0:
                b = p.feed_damping if w > 0.0 else p.stall_damping
                fa = -b * e * v_ax
            else:
                fa = -p.withdraw_damping * e * v_ax
            fa -= p.friction * L * math.tanh(v_ax / p.friction_speed)
            if s > self._floor:
                fa -= p.wall_stiffness * (s - self._floor) + (p.wall_damping * v_ax if v_ax > 0.0 else 0.0)
            fx, fy, fz = fx + fa * tx, fy + fa * ty, fz + fa * tz
        elif s > -p.access_depth:
            fx, fy, fz = self._cavity(s, d, dx, dy, dz, v_ax, tx, ty, tz)
        # --- torque on the file ---
        # uncut chip load h (m): the feed accumulates it, each forward revolution removes it,
        # dh/dt = v⁺ − n·h (n in rev/s), integrated exactly over the step; its steady state is
        # the feed per revolution, and it cannot jump when the spindle starts or reverses
        vf = v_ax if (v_ax > 0.0 and L > 0.0) else 0.0
        n_rev = w / (2.0 * math.pi) if w > 0.0 else 0.0
        if n_rev > 0.0:
            css = vf / n_rev
            self._chip = css + (self._chip - css) * math.exp(-n_rev * dt)
        else:
            self._chip += vf * dt
        if L > 0.0:
            e = L / p.engage_ramp if L < p.engage_ramp else 1.0
            rho = math.exp(-dt / p.torque_noise_time)
            self._xi = rho * self._xi + math.sqrt(1.0 - rho * rho) * self._normal()
            noise = 1.0 + p.torque_noise * self._xi
            if w > 0.0:
                x = self._chip / p.feed_ref
                g = 0.5 + 0.5 * (x if x < p.feed_cap else p.feed_cap)
                tau = (p.torque_base * e + p.torque_per_length * L * g) * noise
            elif w < 0.0:
                g = 0.5
                tau = p.reverse_factor * (p.torque_base * e + p.torque_per_length * L * 0.5) * noise
            else:
                g, tau = 0.5, 0.0
        else:
            g, tau = 0.5, 0.0
        self._tau_cut = tau if w > 0.0 else 0.0
        if self.locked:
            if w < 0.0:  # turning backwards frees the tip
                self.locked = False
                self._twist = 0.0
            else:
                self._twist += w * dt
                tau = self._tau_lock + self._k_twist * self._twist
        elif w > 0.0 and L > p.lock_min_engaged and p.lock_rate > 0.0:
            self._hazard += p.lock_rate * (L / p.lock_length) * g * dt
            if self._hazard >= self._budget:
                self._hazard = 0.0
                self._budget = float(self._rng.exponential())
                self._start_lock(tau)
        # torque applied to the file about +z opposes the rotation; a wound-up lock keeps its sign
        torque = tau if (w < 0.0 and not self.locked) else -tau
        # --- fracture ---
        if abs(torque) > f.fracture_torque:
            f.fractured = "torsional"
        if L > 0.0 and w != 0.0:
            revs = abs(w) * dt / (2.0 * math.pi)
            f.revolutions += revs
            if self._curved and s > p.curve_start:
                theta = min((min(s, self._floor) - p.curve_start) / p.curve_radius, p.curve_angle)
                if theta > 0.0:
                    f.damage += revs / f.cycles_to_failure(p.curve_radius, theta)
                    if f.damage >= 1.0 and f.fractured is None:
                        f.fractured = "fatigue"
        if f.fractured is not None:
            self.locked = False
        return CanalOutput((fx, fy, fz), torque, s, L, self.locked, f.fractured, align, moment)

    def _shaft(self, px, py, pz, ux, uy, uz):
        """Lateral force and moment about the tip from the shaft's contact at the orifice."""
        p = self.params
        E, a = self._E, self._a
        # the point of the tool axis in the entrance plane (⟂ a through E)
        den = ux * a[0] + uy * a[1] + uz * a[2]
        if den < 0.2:  # the tool is far from the canal's direction: no meaningful contact
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        h = ((px - E[0]) * a[0] + (py - E[1]) * a[1] + (pz - E[2]) * a[2]) / den
        qx, qy, qz = px - h * ux, py - h * uy, pz - h * uz
        dx, dy, dz = qx - E[0], qy - E[1], qz - E[2]
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        # the file is wider at the orifice than at its tip, by its taper
        clear = p.orifice_radius - (self._tip_r + 0.5 * self.file.params.taper * h)
        clear = clear if clear > 0.0 else 0.0
        if d <= clear:
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        k = -p.shaft_stiffness * (d - clear) / d
        fx, fy, fz = k * dx, k * dy, k * dz
        rx, ry, rz = qx - px, qy - py, qz - pz  # lever from the tip to the contact
        return (fx, fy, fz), (ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx)

    def _cavity(self, s, d, dx, dy, dz, v_ax, tx, ty, tz):
        """Force from the access cavity's funnel wall or the occlusal surface (above the entrance)."""
        p = self.params
        R = p.orifice_radius + (-s) * self._tan_funnel  # funnel radius at this height
        if d <= R:
            return 0.0, 0.0, 0.0
        # penetrations: normal to the cone, and below the occlusal surface; the nearer surface acts
        pen_cone = (d - R) * self._cf
        pen_top = s + p.access_depth
        k = p.wall_stiffness
        if pen_cone <= pen_top:
            # normal of the cone into the cavity: toward the axis and up
            ln = -k * pen_cone * self._cf / d
            ax = -k * pen_cone * self._sf - (p.wall_damping * v_ax * self._sf if v_ax > 0.0 else 0.0)
            return ln * dx + ax * tx, ln * dy + ax * ty, ln * dz + ax * tz
        ax = -k * pen_top - (p.wall_damping * v_ax if v_ax > 0.0 else 0.0)
        return ax * tx, ax * ty, ax * tz
