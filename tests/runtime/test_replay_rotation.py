"""Replaying recorded current traces (runtime.replay_rotation) against known ground truth.

The shipped samples come from dentical.sim.traces: the scenario says where every jam, artefact
and the final burst are, so the replay's reversals, spikes and retract are checked against it,
and against a direct run of the state machine.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dentical.control.rotation import RotationParams, run_trace
from dentical.errors import InputError
from dentical.runtime.config import rotation_params
from dentical.runtime.replay_rotation import read_trace, replay_rotation
from dentical.sim.traces import (
    RATES_HZ,
    SAMPLE_FILES,
    SampledTrace,
    rotation_scenario,
    sample_trace,
    write_samples,
    write_trace,
)

DATA = Path(__file__).resolve().parents[2] / "data" / "sample_traces"
SCENARIO = rotation_scenario()


@pytest.fixture(scope="module", params=RATES_HZ, ids=lambda r: f"{r:g}Hz")
def shipped(request):
    """(rate, replay of the shipped sample at that rate)."""
    rate = request.param
    return rate, replay_rotation(read_trace(DATA / SAMPLE_FILES[rate]))


def test_the_shipped_samples_are_the_generator_s(tmp_path):
    written = write_samples(tmp_path)
    for path in written:
        assert path.read_bytes() == (DATA / path.name).read_bytes(), path.name
    truth = json.loads((DATA / "truth.json").read_text())
    assert truth["reversals"] == len(SCENARIO.jams) == 7
    assert truth["spikes_ignored"] == len(SCENARIO.spikes) == 8


def test_the_shipped_sample_gives_exactly_the_known_reversals(shipped):
    rate, res = shipped
    assert len(res.trace.t) == 15 * rate and res.trace.rate_hz == pytest.approx(rate)
    assert len(res.reversals) == len(SCENARIO.jams) and res.jams == 7
    period = 1.0 / rate
    for e, jam in zip(res.reversals, SCENARIO.jams):
        # detected once the median has been over for the 5 ms debounce (two samples at 100 Hz)
        assert jam.t0 + 0.004 <= e.t <= jam.t0 + 0.007 + 2 * period
        assert abs(e.duration - jam.length) <= 2 * period
        assert 0.4 < e.peak <= jam.peak * 1.02
        if rate == 1000.0:  # the median of 3 on a plateau of 20+ samples: the peak itself
            assert e.peak == pytest.approx(jam.peak, rel=0.03)
    # the artefacts, exactly, and nothing else
    assert res.spikes_ignored == 8
    assert np.allclose(res.trace.t[res.spike], [round(ts * rate) / rate for ts, _ in SCENARIO.spikes])
    # the burst: the third reversal within 2 s retracts, 50 ms later (the reversal first)
    assert res.retracts == 1
    names = res.state_names
    t_retract = res.trace.t[np.argmax(names == "RETRACT")]
    assert t_retract - res.reversals[-1].t == pytest.approx(0.05, abs=period + 1e-9)
    assert set(names[res.trace.t > t_retract]) == {"RETRACT"}
    # the start inrush (1.6–2 A) is blanked, like every direction change's
    assert res.trace.current[0] > 1.5 and not res.jam[res.trace.t < 1.0].any()


def test_the_replay_is_the_live_state_machine(shipped):
    _, res = shipped
    cmds, sm = run_trace(res.trace.current, res.trace.dt)
    assert list(res.state_names) == [c.state for c in cmds]
    assert (sm.reversals, sm.spikes_ignored) == (len(res.reversals), res.spikes_ignored)


def test_100Hz_and_1kHz_recordings_give_the_same_reversals():
    a = replay_rotation(read_trace(DATA / SAMPLE_FILES[1000.0]))
    b = replay_rotation(read_trace(DATA / SAMPLE_FILES[100.0]))
    assert len(a.reversals) == len(b.reversals) == 7
    assert np.allclose([e.t for e in a.reversals], [e.t for e in b.reversals], atol=0.020)
    assert a.spikes_ignored == b.spikes_ignored and a.retracts == b.retracts == 1


def test_a_trace_without_time_needs_a_rate(tmp_path):
    tr = sample_trace(SCENARIO, 1000.0)
    p = tmp_path / "untimed.csv"
    p.write_text("current_A,fz_N\n" + "".join(f"{c:.3f},0.5\n" for c in tr.current))
    with pytest.raises(InputError, match="no time column .* --rate HZ"):
        read_trace(p)
    res = replay_rotation(read_trace(p, rate_hz=1000.0))
    assert res.trace.t[1] == 0.001 and not res.trace.has_time
    timed = replay_rotation(read_trace(DATA / SAMPLE_FILES[1000.0]))
    assert [e.t for e in res.reversals] == pytest.approx([e.t for e in timed.reversals], abs=1e-9)
    with pytest.raises(InputError, match="has a time column"):
        read_trace(DATA / SAMPLE_FILES[1000.0], rate_hz=1000.0)


@pytest.mark.parametrize("header, scale", [("current_mA", 1e3), ("current", 1e3),
                                           ("current_A", 1.0), ("current [mA]", 1e3)])
def test_current_units(tmp_path, header, scale):
    p = tmp_path / "t.csv"
    p.write_text(f"t,{header},label\n0.00,{0.04 * scale:g},a\n0.01,{2.0 * scale:g},b\n")
    tr = read_trace(p)
    assert tr.current == pytest.approx([0.04, 2.0]) and tr.rate_hz == pytest.approx(100.0)


def test_params_change_the_decisions():
    tr = read_trace(DATA / SAMPLE_FILES[1000.0])
    # over every jam's peak: none; reversing off: the jams are still counted
    assert replay_rotation(tr, rotation_params(threshold_mA=4000.0)).reversals == []
    off = replay_rotation(tr, rotation_params(reverse=False))
    assert off.reversals == [] and off.jams >= 7 and off.retracts == 0
    # five reversals allowed in the window: the burst no longer retracts
    assert replay_rotation(tr, rotation_params(max_reversals=5)).retracts == 0


def test_a_burst_in_a_scripted_trace_retracts_and_stays(tmp_path):
    rate = 100.0
    t = np.arange(400) / rate
    i = np.full(len(t), 0.04)
    for t0 in (1.0, 1.5, 2.0):
        i[(t >= t0) & (t < t0 + 0.03)] = 2.0
    i[250] = 10.0  # after the retract: not judged
    p = tmp_path / "burst.csv"
    write_trace(p, SampledTrace(rate_hz=rate, t=t, current=i, fz=0 * t, tz=0 * t))
    res = replay_rotation(read_trace(p))
    assert [round(e.t, 2) for e in res.reversals] == [1.01, 1.51, 2.01]
    assert [round(e.duration, 3) for e in res.reversals] == [0.03] * 3
    assert res.retracts == 1 and res.spikes_ignored == 0
    assert res.state_names[-1] == "RETRACT"


def test_states_csv_reads_back(tmp_path):
    res = replay_rotation(read_trace(DATA / SAMPLE_FILES[100.0]))
    p = tmp_path / "states.csv"
    p.write_text(res.states_csv())
    from dentical.io.csvio import read_table

    back = read_table(p)
    assert back.columns["current"] == pytest.approx(res.trace.current)
    assert back.extra["rotation"] == list(res.state_names)
    assert sum(v == "1" for v in back.extra["reversal"]) == 7
    assert sum(v == "1" for v in back.extra["spike"]) == 8


@pytest.mark.parametrize("text, match", [
    ("t_s,fz_N\n0,1\n0.001,1\n", "no current column"),
    ("t_s,current_mA\n0,40\n0.001,40\n0.001,40\n", r"line 4: time t = 0.001 s does not come "
                                                    r"after the previous sample's 0.001 s"),
    ("t_s,current_mA\n0,40\n0.002,40\n0.001,40\n", "line 4"),
    ("t_s,current_mA\n0,40\n0.001,nan\n", r"line 3, column 2 \(current_mA\): value nan is not finite"),
    ("", "empty file"),
    ("t_s,current_mA\n0,40\n", r"1 data row\(s\), need at least 2"),
    ("t_s,current_kA\n0,40\n0.1,40\n", "unknown unit 'kA'"),
])
def test_bad_traces_are_refused_in_one_line(tmp_path, text, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=match) as exc:
        read_trace(p)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("rate", [0.0, -5.0, float("nan"), 1e9])
def test_bad_rates_are_refused(tmp_path, rate):
    p = tmp_path / "u.csv"
    p.write_text("current_mA\n40\n40\n")
    with pytest.raises(InputError, match="--rate"):
        read_trace(p, rate_hz=rate)


def test_slow_rates_and_gaps_warn(tmp_path):
    p = tmp_path / "slow.csv"
    p.write_text("current_mA\n40\n40\n40\n")
    assert "under 100 Hz" in read_trace(p, rate_hz=20.0).warnings[0]
    p.write_text("t_s,current_mA\n0,40\n0.01,40\n0.02,40\n0.5,40\n0.51,40\n")
    (w,) = read_trace(p).warnings
    assert "line 5: a gap of 480 ms" in w


def test_default_params_are_the_live_defaults():
    assert rotation_params() == RotationParams()


def test_a_run_log_replays_to_the_live_run_s_decisions(config, tmp_path):
    """A `dentical run --log` file: the guard starts where the tare ended, as live, and the
    replay finds the live run's reversals and ignored spikes."""
    from dentical.runtime.session import simulate

    log = tmp_path / "drill.csv"
    doc = simulate(config("drill", duration=4.0, seed=2), log_path=log).document()
    res = replay_rotation(read_trace(log))
    assert res.trace.start_from == "rotation column"
    assert res.trace.t[res.trace.start] == pytest.approx(0.2, abs=0.002)  # the 0.2 s tare
    assert (len(res.reversals), res.spikes_ignored) == (doc["reversals"], doc["spikes_ignored"])
    assert doc["spikes_ignored"] == 2  # (seed 2: two artefacts, no jam in 4 s)
    from dentical.io.csvio import read_table

    live = read_table(log).extra["rotation"]
    k0 = res.trace.start
    assert list(res.state_names[k0:]) == [s for s in live[k0:]]
    # started at the first sample instead, the motor-start inrush reads as a jam
    early = replay_rotation(read_trace(log, motor_start_s=0.0))
    assert early.trace.start == 0 and early.reversals[0].t < 0.25


def test_motor_start_out_of_the_trace_is_refused():
    with pytest.raises(InputError, match="--motor-start 99: expected a time within the trace"):
        read_trace(DATA / SAMPLE_FILES[100.0], motor_start_s=99.0)
