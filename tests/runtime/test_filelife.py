"""What a run does to the file: the meter, the current-based fatigue estimate, the logged run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dentical.errors import InputError
from dentical.io.csvio import read_table
from dentical.io.logbook import Logbook
from dentical.runtime.filelife import CurrentFatigue, CurrentFatigueParams, fatigue_from_current
from dentical.runtime.session import simulate, simulate_logged


@pytest.fixture(autouse=True)
def _no_real_home(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("DENTICAL_LOGBOOK", str(tmp_path / "env.sqlite"))


# --- the current-based estimate (the real rig's) ---------------------------------------------


def test_engaged_revolutions_over_the_cycles_to_failure():
    """10 s at 300 rpm cutting at 0.3 A: (10 − blanking)·5 rev at N_f = 600 (5 mm, 45°)."""
    p = CurrentFatigueParams()
    assert p.cycles_to_failure == pytest.approx(600.0)  # the file model's N_ref at r_ref, θ_ref
    dt = 1e-3
    t = np.arange(10001) * dt
    est = fatigue_from_current(t, np.full(t.size, 0.300), 300.0)
    engaged = (10.0 - p.blanking) * 300.0 / 60.0
    assert est.engaged_revolutions == pytest.approx(engaged, abs=300.0 / 60.0 * dt)
    assert est.damage == pytest.approx(engaged / 600.0, rel=1e-3)
    assert est.peak_torque == pytest.approx(p.k_t * (0.300 - p.i0))
    # the curvature law: half the radius, a quarter of the cycles, four times the damage
    tight = fatigue_from_current(t, np.full(t.size, 0.300), 300.0,
                                 CurrentFatigueParams(radius=2.5e-3))
    assert tight.damage == pytest.approx(4.0 * est.damage)


def test_idle_spikes_and_inrush_count_for_nothing(rng):
    """The rig's trace out of the canal: idle noise, one-sample 10 A artefacts, start inrush."""
    n = 20000  # 20 s at 1 kHz
    t = np.arange(n) * 1e-3
    i = 0.037 + 0.035 * rng.standard_normal(n)
    i[:15] = 1.8  # the start's inrush (15 ms)
    i[rng.choice(np.arange(100, n), 6, replace=False)] = 10.0  # artefacts
    rpm = np.full(n, 300.0)
    rpm[10000:10050] = -300.0  # a reversal: a start too
    i[10000:10015] = 1.8
    est = fatigue_from_current(t, i, rpm)
    assert est.damage == 0.0 and est.peak_torque == 0.0
    # the same with the file cutting from 5 s on
    i[5000:] += 0.25
    est = fatigue_from_current(t, i, rpm)
    assert est.engaged_revolutions == pytest.approx((15.0 - 0.05) * 5.0, rel=0.01)


@pytest.mark.parametrize("t, i, words", [
    ([0.0, 0.1, 0.1], [0.1, 0.1, 0.1], "sample 3"),
    ([0.0, 0.1], [0.1], "expected as many"),
])
def test_bad_traces_are_refused(t, i, words):
    with pytest.raises(InputError, match=words):
        fatigue_from_current(t, i, 300.0)


def test_bad_estimate_parameters_are_refused():
    with pytest.raises(InputError, match="engaged"):
        CurrentFatigueParams(engaged=0.01)
    with pytest.raises(InputError, match="radius"):
        CurrentFatigueParams(radius=-1.0)


def test_a_lost_sample_holds_the_previous_current():
    est = CurrentFatigue()
    for k in range(200):
        est.update(1e-3, 300.0, 300.0, math.nan if k % 7 == 0 else 0.3)
    assert est.engaged_revolutions == pytest.approx(0.150 * 5.0, abs=0.01)


# --- the simulated run, metered and logged ---------------------------------------------------


def test_a_crash_in_the_tick_callback_keeps_what_the_run_recorded(config, tmp_path):
    """The tick hook raises 1.5 s into a drill: the row says crashed, with the revolutions."""
    log = tmp_path / "run.csv"

    def boom(tick):
        if tick.t >= 1.5:
            raise RuntimeError("display died")

    with Logbook(tmp_path / "book.sqlite") as book:
        with pytest.raises(RuntimeError, match="display died"):
            simulate_logged(config("drill", 10.0), book, "F-1", log_path=str(log), on_tick=boom)
        (run,) = book.runs("F-1")
    assert run.status == "crashed" and run.stop_reason == "crashed: RuntimeError"
    assert run.run_seconds == pytest.approx(1.5, abs=0.01)
    # the revolutions recorded are the log's ∫|rpm|dt up to the crash
    t = read_table(log)
    revs = np.trapezoid(np.abs(np.asarray(t.extra["rpm"], float)), t.columns["t"]) / 60.0
    assert revs > 5.0  # the spindle turned at 300 rpm after the 0.2 s tare
    assert run.revolutions == pytest.approx(revs, abs=0.01)


def test_a_worn_file_breaks_sooner_than_a_new_one(drill, tmp_path, monkeypatch):
    """The logbook's damage carries into the simulation: same seed, new file vs nearly spent."""
    with Logbook(tmp_path / "book.sqlite") as book:
        for fid, damage in (("worn", 0.5), ("worn", 0.5 - 1e-9)):
            run_id, _ = book.start_run(fid, mode="drill", seed=0, kind="sim")
            book.finish_run(run_id, _usage(damage), "completed")
        live = []  # what the logbook received while the run went on
        update = book.update_run
        monkeypatch.setattr(book, "update_run", lambda i, u: (live.append(u), update(i, u)))
        log = tmp_path / "worn.csv"
        res, worn = simulate_logged(drill(25.0), book, "worn", log_path=str(log), usage_every=0.1)
        monkeypatch.undo()
        res_new, new = simulate_logged(drill(23.0), book, "new")
        assert worn.damage_start == pytest.approx(1.0 - 1e-9, abs=1e-15)  # the logbook's sum
        assert new.damage_start == 0.0
        # the worn file breaks from fatigue as soon as it turns in the curve (10 mm deep); the
        # new one at the same seed goes on cutting
        assert res.summary.stop_reason == "fracture" and worn.stop_reason == "fracture"
        assert res.summary.metrics["fracture_kind"] == "fatigue"
        assert 10.0 <= res.document()["depth_mm"] < 10.5
        assert new.stop_reason == "completed" and new.run_seconds == pytest.approx(23.0, abs=2e-3)
        assert worn.run_seconds < new.run_seconds
        assert 1e-9 <= worn.damage < 1e-8  # what took it over 1: a few revolutions in the curve
        assert new.damage > 0.0  # the new file turned in the curve too
        assert book.require_file("worn").damage == pytest.approx(1.0, abs=1e-8)
        # the current's estimate assumes a severe curve: above the model's damage in this canal
        assert res_new.damage_from_current > new.damage
    # the meter against the log: ∫|rpm|dt, and the loop's own reversal count and peak torque
    t = read_table(log)
    revs = np.trapezoid(np.abs(np.asarray(t.extra["rpm"], float)), t.columns["t"]) / 60.0
    assert worn.revolutions == pytest.approx(revs, abs=0.02)
    assert worn.reversals == res.summary.metrics["reversals"] >= 1
    assert worn.peak_torque_Ncm == pytest.approx(res.document()["max_torque_Ncm"])
    # the live count (what a crash keeps) agrees with the rotation guard's
    assert len(live) > 200 and live[-1].reversals == worn.reversals
    assert live[-1].revolutions <= worn.revolutions


@pytest.fixture
def drill(profile_path):
    """``drill(duration)``: seed 0 at 250 Hz, four times fewer ticks than 1 kHz, the same canal."""
    from dentical.io.profile import load_profile
    from dentical.runtime.config import run_config

    prof = load_profile(profile_path)
    return lambda duration: run_config(mode="drill", duration=duration, rate=250.0, seed=0,
                                       profile=prof)


def _usage(damage):
    from dentical.io.logbook import RunUsage

    return RunUsage(revolutions=100.0, reversals=1, peak_torque=0.01, damage=damage,
                    run_seconds=30.0)


class _Clock:
    t = 0.0

    def now(self):
        return self.t


class _Spindle:
    def __init__(self):
        self.rpm = 0.0

    def command_rpm(self, rpm):
        self.rpm = rpm

    def read(self):
        from dentical.backends.base import SpindleState

        return SpindleState(self.rpm, 0.3)

    def stop(self):
        self.rpm = 0.0


def test_the_meter_counts_a_reversal_once_and_integrates_the_speed():
    """A reversal interrupted by the drill's creep is one; the next, 0.5 s later, another."""
    from dentical.runtime.filelife import FileMeter

    clock, sp = _Clock(), _Spindle()
    meter = FileMeter(sp, clock, hold_off=0.075)
    # (time, command): cut, reverse, creep forward, reverse again, resume; a second jam
    script = [(0.0, 300.0), (1.0, -300.0), (1.01, 15.0), (1.03, -300.0), (1.08, 300.0),
              (1.58, -300.0), (1.63, 300.0), (2.0, 0.0)]
    for k in range(2001):
        clock.t = k * 1e-3
        for ts, cmd in script:
            if abs(ts - clock.t) < 1e-9:
                meter.command_rpm(cmd)
        meter.read()
    assert meter.reversals == 2
    # |rpm| read each ms (the speed changes between reads: the trapezoid halves each step)
    expected = (300.0 * (2.0 - 0.02) + 15.0 * 0.02) / 60.0
    assert meter.revolutions == pytest.approx(expected, abs=300.0 / 60.0 * 1e-3 * 8)
    u = meter.usage(None, 2.0)  # the real rig: the current's damage and torque
    assert u.damage == meter.current.damage > 0.0 and u.peak_torque == meter.current.peak_torque


def test_the_rig_starts_the_file_with_its_damage(config):
    from dentical.backends.sim import SimRig, SimScenario
    from dentical.kinematics.robot import meca500_r3

    c = config("drill", 1.0)
    sc = SimScenario(mode="drill", seed=0, q0=c.q0, payload=c.gravity,
                     T_flange_sensor=c.T_flange_sensor, T_flange_tool=c.T_flange_tool,
                     duration=1.0, file_damage=0.7)
    assert SimRig(meca500_r3(), sc).canal.file.damage == 0.7
    with pytest.raises(InputError, match="file damage"):
        simulate(c, file_damage=-0.1)
    short = simulate(config("drill", 0.5), file_damage=0.4, meter_file=True)
    assert short.usage.damage == 0.0 and short.file_damage == 0.4


def test_a_logbook_that_fails_mid_run_stops_the_run(config, tmp_path, monkeypatch):
    """A run is not left going unrecorded: the write's error stops it, as any safe stop."""
    with Logbook(tmp_path / "book.sqlite") as book:
        update = book.update_run

        def full_disk(run_id, usage):
            if usage.run_seconds > 1.5:
                raise InputError("logbook: database or disk is full")
            update(run_id, usage)

        monkeypatch.setattr(book, "update_run", full_disk)
        with pytest.raises(InputError, match="disk is full"):
            simulate_logged(config("drill", 10.0), book, "F-1")
        (run,) = book.runs("F-1")
    assert run.status == "crashed" and run.stop_reason == "crashed: InputError"
    assert run.run_seconds == pytest.approx(2.0, abs=0.02)  # the first refused write, at 2 s
