"""Tooth, canal and file (dentical.sim.canal): contact forces, torque, taper lock, fracture.

docs/simulation.md#tooth-and-canal, docs/simulation.md#file-torque-and-fracture,
docs/control.md#torques-and-fracture.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dentical.errors import InputError
from dentical.sim.canal import CanalParams, FileParams, SimCanal, SimFile
from dentical.sim.spindle import SimSpindle

NCM = 0.01  # N·m
TIP0, AXIS0 = (0.19, 0.0, 0.25), (0.0, 0.0, -1.0)


def perpendicular(a: np.ndarray) -> np.ndarray:
    """A unit vector ⟂ a."""
    h = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(a, h)
    return u / np.linalg.norm(u)


def _canal(params=None, seed=0, file=None) -> SimCanal:
    return SimCanal(params, np.random.default_rng(seed), tip0=TIP0, axis0=AXIS0, file=file)


def _at(c: SimCanal, depth: float, lateral=(0.0, 0.0, 0.0)):
    """Tip on the centreline at ``depth`` (plus a lateral offset), tool along the tangent."""
    p, t = c.point_at(depth)
    return (p + np.asarray(lateral)).tolist(), t.tolist()


def _drive(c: SimCanal, depths, rpm: float, dt: float = 1e-3, speed: float | None = None):
    """Move the tip along the centreline through ``depths``; the outputs of every step."""
    out = []
    for k, s in enumerate(depths):
        p, t = _at(c, s)
        v = speed if speed is not None else (depths[k] - depths[k - 1]) / dt if k else 0.0
        out.append(c.step(dt, p, t, [v * x for x in t], rpm))
    return out


def test_geometry_is_randomised_within_the_ranges():
    p = CanalParams()
    tilts, offs = [], []
    for seed in range(200):
        c = _canal(seed=seed)
        tilts.append(c.tilt)
        # the entrance lies entrance_distance down the starting axis, off it by the offset
        w = c.entrance - np.array(TIP0)
        along = w @ np.array(AXIS0)
        offs.append(np.linalg.norm(w - along * np.array(AXIS0)))
        assert along == pytest.approx(p.entrance_distance, abs=1e-15)
        angle = math.acos(float(np.clip(c.axis @ np.array(AXIS0), -1, 1)))
        assert angle == pytest.approx(c.tilt, abs=1e-7)
        assert abs(c.curve_normal @ c.axis) < 1e-12
    assert p.tilt_range[0] <= min(tilts) and max(tilts) <= p.tilt_range[1]
    assert np.ptp(tilts) > 0.8 * (p.tilt_range[1] - p.tilt_range[0])
    np.testing.assert_allclose(offs, [_canal(seed=s).offset for s in range(200)], atol=1e-15)
    assert 1e-3 <= min(offs) and max(offs) <= 2e-3
    # 3–8° and 1–2 mm are the defaults
    assert p.tilt_range == pytest.approx((math.radians(3), math.radians(8)))


def test_centreline_projection_round_trips(rng):
    c = _canal()
    for s in np.linspace(-3e-3, 15.5e-3, 40):
        p, t = c.point_at(s)
        u = perpendicular(t) * rng.uniform(0, 0.3e-3)
        depth, Q, t2 = c.centreline(p + u)
        assert depth == pytest.approx(s, abs=1e-12)
        np.testing.assert_allclose(Q, p, atol=1e-12)
        np.testing.assert_allclose(t2, t, atol=1e-12)
    # the curve turns the canal by its angle
    t_end = c.point_at(15e-3)[1]
    assert math.acos(float(t_end @ c.axis)) == pytest.approx(CanalParams().curve_angle, abs=1e-12)


def test_lateral_restoring_force_points_to_the_axis_with_the_file_stiffness():
    params = CanalParams(curve_angle=0.0, lock_rate=0.0, torque_noise=0.0, shaft_stiffness=0.0)
    c = _canal(params)
    s = 5e-3
    u = perpendicular(c.axis)
    clear = c.lumen_radius(s) - 0.5 * FileParams().tip_diameter
    forces = []
    for d in (0.3e-3, 0.8e-3):
        p, t = _at(c, s, d * u)
        out = c.step(1e-3, p, t, (0.0, 0.0, 0.0), 0.0)
        f = np.array(out.force_base)
        forces.append(f)
        np.testing.assert_allclose(f, -params.lateral_stiffness * (d - clear) * u, atol=1e-12)
        assert abs(f @ c.axis) < 1e-12  # lateral only
        assert out.depth == pytest.approx(s, abs=1e-12)
        assert out.engaged_length == pytest.approx(s, abs=1e-12)
    # stiffness 0.3 N/mm, inside the file compliance of 0.1–0.5 N/mm
    k = -np.linalg.norm(forces[1] - forces[0]) / 0.5e-3
    assert -k == pytest.approx(300.0, rel=1e-9) and 100 <= -k <= 500
    # within the clearance: nothing
    p, t = _at(c, s, 0.5 * clear * u)
    assert c.step(1e-3, p, t, (0, 0, 0), 0.0).force_base == (0.0, 0.0, 0.0)


def test_the_shaft_at_the_orifice_turns_a_tilted_tool_toward_the_canal(quiet_straight):
    c = _canal(quiet_straight)
    a = c.axis
    u = perpendicular(a)
    eps = math.radians(3.0)
    z = math.cos(eps) * a + math.sin(eps) * u  # tilted about the tip, which is on the axis
    p, _ = _at(c, 8e-3)
    out = c.step(1e-3, p, z.tolist(), (0, 0, 0), 0.0)
    m = np.array(out.moment_base)
    assert m @ np.cross(z, a) > 0.0  # the moment rotates z toward a
    assert out.alignment_error == pytest.approx(eps, abs=1e-9)
    assert np.array(out.force_base) @ u > 0.0  # the orifice pushes the shaft back


def test_the_access_cavity_guides_the_tip_to_the_orifice(quiet_straight):
    c = _canal(quiet_straight)
    u = perpendicular(c.axis)
    p, t = _at(c, -1.0e-3, 1.5e-3 * u)  # on the funnel's wall, 1 mm above the entrance
    out = c.step(1e-3, p, t, (0, 0, 0), 0.0)
    f = np.array(out.force_base)
    assert f @ u < 0.0 and f @ c.axis < 0.0  # toward the axis and up, out of the wall
    assert out.engaged_length == 0.0 and out.torque_about_axis == 0.0
    p, t = _at(c, -3.0e-3, 1.5e-3 * u)  # above the tooth
    assert c.step(1e-3, p, t, (0, 0, 0), 0.0).force_base == (0.0, 0.0, 0.0)
    p, t = _at(c, -2.0e-3, 4e-3 * u)  # pressed into the occlusal surface beside the cavity
    f = np.array(c.step(1e-3, p, t, (0, 0, 0), 0.0).force_base)
    np.testing.assert_allclose(f, -CanalParams().wall_stiffness * 0.5e-3 * c.axis, atol=1e-12)


def test_axial_resistance_and_the_stiff_floor(quiet_straight):
    p = quiet_straight
    c = _canal(p)
    s, v = 10e-3, 1e-3
    pt, t = _at(c, s)
    out = c.step(1e-3, pt, t, (v * np.array(t)).tolist(), 400.0)
    fa = np.array(out.force_base) @ np.array(t)
    assert fa == pytest.approx(-(p.feed_damping * v + p.friction * s * math.tanh(v / p.friction_speed)))
    # 1 N feeds about 1 mm/s (axial drilling forces on the rig: 1.25–3.05 N)
    assert 0.8 < -fa < 1.5
    # without rotation the file does not cut: much stiffer
    out = c.step(1e-3, pt, t, (v * np.array(t)).tolist(), 0.0)
    assert -(np.array(out.force_base) @ np.array(t)) > 5 * -fa
    # beyond the floor a stiff spring
    floor = p.working_length + p.floor_beyond
    pt, t = _at(c, floor + 0.1e-3)
    out = c.step(1e-3, pt, t, (0, 0, 0), 0.0)
    assert np.array(out.force_base) @ np.array(t) == pytest.approx(-p.wall_stiffness * 0.1e-3, rel=1e-9)
    assert out.engaged_length == pytest.approx(floor)
    assert c.completeness == 1.0


@pytest.mark.parametrize("rpm", [300.0, 400.0, 500.0])
def test_torque_is_in_the_operating_range_while_cutting_without_lock(rpm):
    p = CanalParams(lock_rate=0.0)  # noise on, default curved canal
    c = _canal(p, seed=int(rpm))
    dt = 1e-3
    feed = p.feed_ref * rpm / 60.0  # the reference feed per revolution
    depths = np.arange(0.0, 15e-3, feed * dt)
    out = _drive(c, depths, rpm, dt, speed=feed)
    deep = np.array([o.torque_about_axis for o, s in zip(out, depths) if s >= 11e-3])
    assert len(deep) > 1000
    assert np.all(deep < 0.0)  # resists the clockwise rotation
    # the operating range of rotary files, 0.8–2.2 N·cm, is a band of clinical measurements:
    # 99 % of the (fluctuating) samples inside it, none far outside
    lo, hi = np.percentile(-deep, [0.5, 99.5])
    assert 0.8 * NCM <= lo and hi <= 2.2 * NCM
    assert 0.7 * NCM <= np.min(-deep) and np.max(-deep) <= 2.2 * NCM
    assert not any(o.locked for o in out) and c.file.fractured is None
    # the torque grows with the engaged length and with the feed
    shallow = np.mean([-o.torque_about_axis for o, s in zip(out, depths) if 3e-3 < s < 4e-3])
    assert shallow < 0.8 * NCM
    assert shallow < np.mean(-deep)
    dwell = _drive(c, np.full(300, depths[-1]), rpm, dt)
    assert np.mean([-o.torque_about_axis for o in dwell[-100:]]) < 0.8 * np.mean(-deep[-100:])


def _cut_to(c: SimCanal, depth: float, rpm: float = 400.0, dt: float = 1e-3):
    feed = 1e-3
    return _drive(c, np.arange(0.0, depth, feed * dt), rpm, dt, speed=feed)


def test_a_lock_ramps_the_torque_and_breaks_the_file_if_not_reversed():
    c = _canal(CanalParams(lock_rate=0.0), seed=4)
    _cut_to(c, 10e-3)
    c.lock()
    out = _drive(c, np.full(1000, 10e-3), 400.0)
    tau = np.array([-o.torque_about_axis for o in out])
    broke = next(k for k, o in enumerate(out) if o.fractured)
    assert out[broke].fractured == "torsional"
    assert all(o.locked for o in out[:broke])
    assert np.all(np.diff(tau[:broke]) > 0.0)  # the file winds up
    ramp = np.mean(np.diff(tau[:broke])) / 1e-3
    assert 5 * NCM <= ramp <= 20 * NCM  # N·cm/s at 400 rpm
    assert tau[broke] > c.file.fracture_torque >= tau[broke - 1]
    assert 0.4 * NCM <= c.file.fracture_torque <= 4.9 * NCM
    # a broken file loads the tool no more
    assert all(o.force_base == (0.0, 0.0, 0.0) and o.torque_about_axis == 0.0 for o in out[broke + 1:])
    assert all(o.fractured == "torsional" for o in out[broke:])


def test_reversal_releases_the_lock_and_stopping_holds_it():
    c = _canal(CanalParams(lock_rate=0.0), seed=5)
    _cut_to(c, 10e-3)
    c.lock()
    out = _drive(c, np.full(30, 10e-3), 400.0)
    wound = -out[-1].torque_about_axis
    held = _drive(c, np.full(50, 10e-3), 0.0)  # stopped: the twist stays
    assert all(o.locked for o in held) and -held[-1].torque_about_axis == pytest.approx(wound)
    rev = _drive(c, np.full(50, 10e-3), -400.0)
    assert not rev[0].locked and not c.locked
    assert all(0.0 < o.torque_about_axis < 0.5 * NCM for o in rev)  # small, opposing the reversal
    again = _drive(c, np.full(50, 10e-3), 400.0)
    assert not any(o.locked for o in again)
    assert all(0.0 < -o.torque_about_axis < 1.5 * NCM for o in again)
    assert c.file.fractured is None


def test_fatigue_accumulates_only_in_the_curved_part_and_counts_revolutions_not_time():
    p = CanalParams(lock_rate=0.0)
    c = _canal(p, seed=6)
    straight = _drive(c, np.full(2000, 0.8 * p.curve_start), 400.0)
    assert c.file.damage == 0.0 and c.file.revolutions > 0.0
    assert straight[-1].fractured is None
    s = p.curve_start + 2e-3
    theta = 2e-3 / p.curve_radius
    N_f = c.file.cycles_to_failure(p.curve_radius, theta)
    damages = []
    for rpm in (200.0, 600.0):
        f = SimFile(p.file)
        cc = _canal(p, seed=6, file=f)
        n_steps = int(round(10 * 60.0 / rpm / 1e-3))  # 10 revolutions
        _drive(cc, np.full(n_steps, s), rpm)
        damages.append(f.damage)
    np.testing.assert_allclose(damages, 10.0 / N_f, rtol=2e-3)  # the same at either speed
    # Pruett's trends: fewer cycles with a smaller radius or a larger angle
    F = SimFile()
    assert F.cycles_to_failure(3e-3, 0.5) < F.cycles_to_failure(5e-3, 0.5)
    assert F.cycles_to_failure(5e-3, 0.8) < F.cycles_to_failure(5e-3, 0.5)
    assert F.cycles_to_failure(5e-3, 0.0) == math.inf


def test_fatigue_breaks_a_file_over_runs_and_the_damage_persists():
    p = CanalParams(lock_rate=0.0, curve_radius=3e-3, curve_angle=math.radians(45.0))
    f = SimFile(p.file, np.random.default_rng(0))
    s = p.curve_start + p.curve_radius * p.curve_angle  # the whole curve
    N_f = f.cycles_to_failure(p.curve_radius, p.curve_angle)
    for run in range(100):
        c = _canal(p, seed=run, file=f)
        before = f.damage
        out = _drive(c, np.full(2000, s), 600.0, dt=2e-3)  # 4 s, 40 revolutions
        if f.fractured:
            break
        assert f.damage == pytest.approx(before + 40 / N_f, rel=1e-3)
    assert f.fractured == "fatigue" and any(o.fractured == "fatigue" for o in out)
    assert f.damage >= 1.0
    assert run + 1 == math.ceil(N_f / 40)


def test_same_seed_same_outputs_bit_for_bit():
    def run(seed):
        c = _canal(CanalParams(lock_rate=2.0), seed=seed)  # frequent locks
        out = []
        rng = np.random.default_rng(99)  # the same inputs for every seed
        depth = 0.0
        for k in range(6000):
            depth = min(depth + 1e-6, 14e-3)
            p, t = _at(c, depth, rng.normal(scale=0.1e-3, size=3))
            rpm = -400.0 if (k // 500) % 4 == 3 else 400.0
            out.append(c.step(1e-3, p, t, (0.0, 0.0, -1e-3), rpm))
        return out, c.file.damage, c.locks

    a, b, d = run(3), run(3), run(4)
    assert a == b
    assert a[2] > 0  # locks happened
    assert a[0] != d[0]


def _auto_reverse_run(seed: int, reverse: bool, T: float = 30.0, dt: float = 1e-3):
    """Cut and peck in a default canal at 400 rpm; reverse on the rig's 400 mA (or never)."""
    g = np.random.default_rng(seed).spawn(2)
    c = SimCanal(None, g[0], tip0=TIP0, axis0=AXIS0)
    sp = SimSpindle(rng=g[1])
    sp.command(400.0)
    depth, direction, state, t_state, t_start, over = -1e-3, 1, "cut", 0.0, 0.0, 0
    for k in range(int(T / dt)):
        t = k * dt
        if state == "cut":
            if direction > 0 and depth >= c.working_length:
                direction = -1
            elif direction < 0 and depth <= c.working_length - 3e-3:
                direction = 1
            v = 1e-3 if direction > 0 else -3e-3
        else:
            v = 0.0
        p, tan = _at(c, depth)
        out = c.step(dt, p, tan, [v * x for x in tan], sp.rpm)
        if out.fractured:
            return out.fractured
        i = sp.step(dt, out.torque_about_axis)
        depth += v * dt
        if not reverse:
            continue
        if state == "cut" and t - t_start > 0.03:  # blanked after every start
            over = over + 1 if i > 0.4 else 0
            if over >= 2:  # two consecutive samples: not an artefact spike
                state, t_state, over = "rev", t, 0
                sp.command(-400.0)
        elif state == "rev" and t - t_state > 0.2:
            state, t_start = "cut", t
            sp.command(400.0)
    return None


def test_auto_reverse_survives_locks_that_break_files_without_it():
    """docs/simulation.md#file-torque-and-fracture: the with-vs-without-reverse experiment."""
    seeds = range(4)
    without = [_auto_reverse_run(s, reverse=False) for s in seeds]
    with_rev = [_auto_reverse_run(s, reverse=True) for s in seeds]
    assert sum(f == "torsional" for f in without) >= 3
    assert with_rev == [None] * len(seeds)


def test_parameters_are_validated():
    for kw, name in [({"working_length": 0.0}, "working_length"), ({"tilt_range": (0.2, 0.1)}, "tilt_range"),
                     ({"apex_radius": 1e-3}, "apex_radius"), ({"curve_radius": 0.0}, "curve_radius"),
                     ({"lock_rate": -1.0}, "lock_rate"), ({"file": 3}, "file"),
                     ({"lateral_stiffness": math.nan}, "lateral_stiffness")]:
        with pytest.raises(InputError, match=name):
            CanalParams(**kw)
    for kw, name in [({"fracture_torque": 0.1}, "fracture_torque"),
                     ({"fatigue_cycles": 0.0}, "fatigue_cycles")]:
        with pytest.raises(InputError, match=name):
            FileParams(**kw)
    with pytest.raises(InputError, match="axis0"):
        SimCanal(tip0=TIP0, axis0=(0.0, 0.0, 0.0))
    with pytest.raises(InputError, match="dt"):
        _canal().step(0.0, TIP0, AXIS0, (0, 0, 0), 0.0)
