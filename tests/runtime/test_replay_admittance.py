"""Replay of drag logs: the live loop's commands reproduced, closed forms, the bias, the sample."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dentical.control.filters import DEADBAND_OFF
from dentical.io.csvio import read_table, write_csv
from dentical.io.profile import load_profile
from dentical.kinematics.api import tool_transform_from_settrf
from dentical.kinematics.forward import T_base_flange
from dentical.kinematics.jacobian import fk_and_jacobian
from dentical.kinematics.payload import GravityParams, gravity_wrench
from dentical.runtime.replay_admittance import read_drag_log, replay_admittance, replay_config
from dentical.runtime.sample_drag import SAMPLE_PROFILE, sample_drag_log
from dentical.runtime.session import simulate
from dentical.sim.sensor import contact_at_sensor

DATA = Path(__file__).resolve().parents[2] / "data" / "sample_drag"
SETTRF = (79.9, 0.1, 77.9, 3.0, -4.0, 0.0)  # the conftest profile's [axis]
Q0_DEG = (0.0, 10.0, 10.0, 0.0, 70.0, 0.0)
TWIST_MAX = 0.05  # the drag twist clamp (m/s)


def replay(log_path, profile_path, **options):
    log = read_drag_log(log_path)
    return replay_admittance(log, replay_config(load_profile(profile_path), **options))


def live_columns(tab, names):
    return np.column_stack([np.array(tab.extra[c], dtype=float) for c in names])


@pytest.mark.parametrize("options", [{}, {"mass": 2.0, "damping": 40.0, "deadband": 0.25}])
def test_replaying_a_run_log_gives_the_commands_the_live_loop_sent(config, profile_path, tmp_path,
                                                                   options):
    """The proof that replay runs the live code: a `run --sim` log's own commands come back."""
    path = tmp_path / "run.csv"
    simulate(config("drag", 1.5, seed=2, **options), log_path=str(path))
    tab = read_table(path)
    qd_live = live_columns(tab, [f"qd{i}_deg_s" for i in range(1, 7)])
    tip_live = live_columns(tab, ["fx_tip_N", "fy_tip_N", "fz_tip_N",
                                  "tx_tip_Nm", "ty_tip_Nm", "tz_tip_Nm"])
    res = replay(path, profile_path, **options)
    assert len(res.t) == len(tab) == 1500 and res.stop is None
    assert np.abs(qd_live).max() > 5.0  # the hand moved the arm
    # the log prints qd to 1e-4 deg/s, and the joints and raw wrench replayed to 1e-5
    assert np.abs(np.degrees(res.qdot) - qd_live).max() < 2e-4
    assert np.abs(res.wrench - tip_live).max() < 2e-5
    # not a coincidence: another damping commands something else from the same forces
    other = replay(path, profile_path, **{**options, "damping": 1.5 * res.config.admittance.B[0]})
    assert np.abs(np.degrees(other.qdot) - qd_live).max() > 0.5


def _gravity(profile_path) -> GravityParams:
    return GravityParams.from_section(load_profile(profile_path).gravity)


def constant_force_log(path, payload: GravityParams, force_N: float, *, rate: float = 10.0,
                       duration: float = 6.0, push: tuple[float, float] = (0.5, 4.0)):
    """A still arm at Q0 and a push of ``force_N`` along tool x at the tip over ``push`` (s)."""
    from dentical.kinematics.robot import meca500_r3

    t = np.arange(round(duration * rate) + 1) / rate
    q = np.radians(Q0_DEG)
    R_BS = T_base_flange(meca500_r3(), q)[:3, :3]  # sensor mount: identity
    raw = np.tile(gravity_wrench(R_BS, payload), (len(t), 1))
    pushing = (t >= push[0] - 1e-9) & (t < push[1] - 1e-9)
    raw[pushing] += contact_at_sensor(np.array([force_N, 0.0, 0.0]),
                                      tool_transform_from_settrf(SETTRF))
    rows = np.column_stack([t, np.tile(np.degrees(q), (len(t), 1)), raw])
    write_csv(path, ["t", *(f"j{i}" for i in range(1, 7)), "fx", "fy", "fz", "tx", "ty", "tz"],
              rows, "%.15g")
    return t, pushing


def mass_damper(t, push, force, band, M, B, dt):
    """v(t) of M·v̇ + B·v = f for f = force − band over the push, 0 outside; as the loop
    reports it, at the end of each tick (t + dt)."""
    tau, end = M / B, t + dt
    v_on = (force - band) / B * (1.0 - np.exp(-(end - push[0]) / tau))
    v_end = (force - band) / B * (1.0 - math.exp(-(push[1] - push[0]) / tau))
    v_off = v_end * np.exp(-(end - push[1]) / tau)
    return np.where(t < push[0] - 1e-9, 0.0, np.where(t < push[1] - 1e-9, v_on, v_off))


def test_a_constant_push_moves_the_tool_as_the_mass_damper_does(profile_path, tmp_path, meca500):
    """At 10 Hz the 20 Hz low-pass settles within a sample (to 4e-6), so the chain is the
    mass-damper driven by the push less the deadband's relaxed band (its drop-out, 0.2 N)."""
    M, B, F, push = 50.0, 100.0, 2.0, (0.5, 4.0)
    path = tmp_path / "push.csv"
    t, pushing = constant_force_log(path, _gravity(profile_path), F, push=push)
    res = replay(path, profile_path, mass=M, damping=B)
    expected = mass_damper(t, push, F, DEADBAND_OFF[0], M, B, 0.1)
    np.testing.assert_allclose(res.twist[:, 0], expected, rtol=1e-5, atol=1e-12)
    assert np.abs(res.twist[:, 1:]).max() < 1e-9
    np.testing.assert_allclose(res.wrench[pushing, 0], F, atol=1e-9)  # compensated, tared
    # the joint velocities realise that twist (numpy's Jacobian, independent of Pinocchio's)
    _, J = fk_and_jacobian(meca500, np.radians(Q0_DEG), tool_transform_from_settrf(SETTRF),
                           frame="tool")
    np.testing.assert_allclose(res.qdot @ J.T, res.twist, atol=1e-9)
    # the tare: two rows (0.2 s), the second already controls; the deadband holds the tool
    # until the push and again once it ends, never during it
    assert res.tare_rows == 2 and not res.qdot[0].any()
    assert res.deadband[(t > 0.05) & ~pushing].all() and not res.deadband[pushing].any()
    assert not res.clamped.any() and res.stop is None
    assert res.document()["max_speed_mm_s"] == pytest.approx(expected.max() * 1e3, rel=1e-6)


def test_the_twist_clamp_acts_where_the_law_asks_for_more_than_50_mm_s(profile_path, tmp_path,
                                                                        meca500):
    M, B, F, push = 5.0, 20.0, 2.0, (0.5, 4.0)  # (F − 0.2 N)/B = 90 mm/s
    path = tmp_path / "push.csv"
    t, _ = constant_force_log(path, _gravity(profile_path), F, push=push)
    res = replay(path, profile_path, mass=M, damping=B)
    law = mass_damper(t, push, F, DEADBAND_OFF[0], M, B, 0.1)
    np.testing.assert_allclose(res.twist[:, 0], law, rtol=1e-5, atol=1e-12)  # the law's twist
    over = law > TWIST_MAX
    assert over.sum() > 30 and np.array_equal(res.clamped, over)
    _, J = fk_and_jacobian(meca500, np.radians(Q0_DEG), tool_transform_from_settrf(SETTRF),
                           frame="tool")
    tip = res.qdot @ J.T  # what the joints deliver: the clamped twist
    np.testing.assert_allclose(tip[:, 0], np.minimum(law, TWIST_MAX), rtol=1e-5, atol=1e-12)


def test_a_push_over_the_hard_limit_is_where_the_supervisor_would_stop(profile_path, tmp_path):
    path = tmp_path / "push.csv"
    t, pushing = constant_force_log(path, _gravity(profile_path), 6.0, push=(1.0, 2.0))
    res = replay(path, profile_path)
    assert res.stop is not None and res.stop.reason == "force"
    assert res.stop.t == pytest.approx(1.0) and res.stop.row == 10 and "6.00 N" in res.stop.detail
    doc = res.document()
    assert doc["stop_reason"] == "force" and doc["stop_t_s"] == pytest.approx(1.0)
    assert doc["max_force_N"] == pytest.approx(6.0, abs=1e-9)
    assert np.abs(res.qdot[t > 1.5]).max() > 0.0  # the replay goes on past the stop


def test_without_gravity_the_bias_is_taken_on_the_first_tenth_of_a_second(profile_path, tmp_path):
    """The payload's weight at the still start pose is a bias: removed, the push alone drives."""
    axis_only = tmp_path / "axis.toml"
    axis_only.write_text("[axis]\nsettrf = [79.9, 0.1, 77.9, 3.0, -4.0, 0.0]\n", encoding="utf-8")
    path = tmp_path / "push.csv"
    t, pushing = constant_force_log(path, _gravity(profile_path), 2.0, rate=100.0)
    res = replay(path, axis_only)
    assert res.tare_rows == 10 and res.config.gravity.mass == 0.0
    assert any("no [gravity]" in n and "0.1 s" in n for n in res.config.notes)
    np.testing.assert_allclose(res.wrench[pushing, :3], [[2.0, 0.0, 0.0]] * pushing.sum(),
                               atol=1e-9)
    # settled at the end of the push (τ = 50 ms): v = (F − 0.2 N)/B
    assert res.twist[pushing][-1, 0] == pytest.approx(1.8 / 100.0, rel=1e-9)
    with_gravity = replay(path, profile_path)
    assert not with_gravity.config.notes and with_gravity.tare_rows == 20


def test_the_bundled_sample_regenerates_byte_for_byte():
    assert sample_drag_log() == (DATA / "drag_log.csv").read_text(encoding="utf-8")
    assert SAMPLE_PROFILE == (DATA / "dentibot.toml").read_text(encoding="utf-8")


def test_the_bundled_sample_replays_as_its_readme_says():
    doc = replay(DATA / "drag_log.csv", DATA / "dentibot.toml").document()
    assert doc["n_rows"] == 3000 and doc["rate_hz"] == 500.0 and doc["tare_s"] == 0.2
    assert doc["max_force_N"] == pytest.approx(4.055, abs=1e-3)
    assert doc["max_speed_mm_s"] == pytest.approx(36.70, abs=1e-2)
    assert (doc["deadband_rows"], doc["clamped_rows"], doc["stop_reason"]) == (41, 0, None)
    clamped = replay(DATA / "drag_log.csv", DATA / "dentibot.toml", mass=1.5,
                     damping=30.0).document()
    assert clamped["max_speed_mm_s"] == pytest.approx(122.3, abs=0.1)
    assert clamped["clamped_rows"] == 1744
