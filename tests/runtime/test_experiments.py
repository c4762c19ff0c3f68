"""The chapter-6 experiments: summaries against hand computations, and --jobs independence."""

from __future__ import annotations

import math
import statistics

import pytest

from dentical.errors import InputError
from dentical.runtime import experiments as ex


@pytest.mark.parametrize("values", [[1.0, 2.0, 4.0], [3.5], [2.0, None, float("nan"), 6.0]])
def test_stats_matches_statistics(values):
    s = ex.stats(values)
    finite = [v for v in values if v is not None and math.isfinite(v)]
    assert s == {"mean": statistics.fmean(finite), "median": statistics.median(finite),
                 "max": max(finite), "n": len(finite)}


def test_stats_of_nothing_is_none():
    assert ex.stats([None, float("nan")]) == {"mean": None, "median": None, "max": None, "n": 0}


def _drag(m, b, rms, force, stop="completed"):
    return {"mass_kg": m, "damping_Ns_m": b, "tracking_rms_mm": rms, "max_force_N": force,
            "path_length_mm": 10.0, "stop_reason": stop}


def test_admittance_summary_best_skips_stopped_cells():
    results = [_drag(1.0, 50.0, 1.0, 2.0, "force"), _drag(1.0, 50.0, 1.2, 2.5),
               _drag(2.0, 50.0, 3.0, 1.0), _drag(2.0, 50.0, 5.0, 1.5)]
    doc = ex.admittance_summary(results, [1.0, 2.0], [50.0])
    cell1, cell2 = doc["grid"]
    assert cell1["tracking_rms_mm"] == pytest.approx(1.1) and cell1["max_force_N"] == 2.5
    assert cell1["safety_stops"] == 1 and cell1["stop_reasons"] == ["force"]
    assert cell2["tracking_rms_mm"] == pytest.approx(4.0) and cell2["time_constant_ms"] == 40.0
    # the closer-tracking cell stopped once: the best is the other
    assert doc["best"] == cell2


def _drill(seed, reverse, fractured, reached=True, stop="completed"):
    return {"seed": seed, "reverse": reverse, "stop_reason": "fracture" if fractured else stop,
            "time_to_length_s": 30.0 + seed if reached and not fractured else None,
            "completeness": 0.98 if reached else 0.5, "alignment_error_deg": 0.5 + 0.1 * seed,
            "canal_tilt_deg": 5.0, "canal_offset_mm": 1.5, "reversals": 3 if reverse else 0,
            "file_fractured": fractured, "fracture": "torsional" if fractured else None,
            "max_torque_Ncm": 2.0 if fractured else 1.6, "max_force_N": 1.2, "sim_seconds": 40.0}


def test_repetitive_summary_pairs_the_seeds():
    results = [_drill(0, True, False), _drill(0, False, True),
               _drill(1, True, False, reached=False, stop="rotation"), _drill(1, False, False),
               _drill(2, True, True), _drill(2, False, False)]
    doc = ex.repetitive_summary(results)
    w, wo = doc["with_reverse"], doc["without_reverse"]
    assert (w["trials"], w["fractures"], w["rotation_alarms"], w["reached_length"]) == (3, 1, 1, 1)
    assert (wo["trials"], wo["fractures"], wo["torsional"]) == (3, 1, 1)
    assert doc["files_saved"] == 1  # seed 0
    assert doc["files_lost"] == 1  # seed 2


def test_alignment_summary_counts():
    results = [_drill(0, True, False), _drill(1, True, False), _drill(2, True, True, reached=False)]
    doc = ex.alignment_summary(results)
    assert (doc["trials"], doc["reached_length"], doc["fractures"]) == (3, 2, 1)
    assert doc["time_to_length_s"] == ex.stats([30.0, 31.0])
    assert doc["alignment_error_deg"]["max"] == pytest.approx(0.7)


@pytest.mark.parametrize("trials", [0, -1, True, 2.5, ex.MAX_TRIALS + 1])
def test_bad_trial_counts_are_refused(trials):
    with pytest.raises(InputError, match="--trials"):
        ex.drill_trials(trials)


def test_a_bad_option_is_refused_before_any_run():
    with pytest.raises(InputError, match="--mass"):
        ex.admittance_experiment([0.0], [100.0], trials=1, duration=0.1, jobs=2)


def test_results_do_not_depend_on_jobs():
    kw = dict(masses=[2.0, 5.0], dampings=[100.0], trials=1, duration=0.6)
    one = ex.admittance_experiment(jobs=1, **kw)
    two = ex.admittance_experiment(jobs=2, **kw)
    assert one == two
    assert [g["mass_kg"] for g in one["grid"]] == [2.0, 5.0]
    assert all(g["tracking_rms_mm"] > 0 for g in one["grid"])


def test_reverse_saves_files_on_the_same_canals():
    # seed 7 jams early: the bare motor breaks the file within 20 s, auto-reverse does not
    doc = ex.repetitive_experiment(1, seed=7, duration=14.0, jobs=1)
    assert doc["without_reverse"]["fractures"] == 1
    assert doc["with_reverse"]["fractures"] == 0 and doc["with_reverse"]["reversals"]["max"] >= 1
    assert doc["files_saved"] == 1
