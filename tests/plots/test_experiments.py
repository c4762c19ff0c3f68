"""Figures of the experiments: each draws a valid PNG from a summary, empty cells included."""

from __future__ import annotations

import pytest

from dentical.plots.experiments import plot_admittance, plot_alignment, plot_repetitive
from dentical.runtime import experiments as ex

PNG = b"\x89PNG\r\n\x1a\n"


def _drill(seed, reverse, fractured):
    return {"seed": seed, "reverse": reverse, "stop_reason": "fracture" if fractured else "completed",
            "time_to_length_s": None if fractured else 30.0 + seed, "completeness": 0.9,
            "alignment_error_deg": 0.4 + 0.1 * seed, "canal_tilt_deg": 3.0 + seed,
            "canal_offset_mm": 1.5, "reversals": 2 * reverse, "file_fractured": fractured,
            "fracture": "torsional" if fractured else None, "max_torque_Ncm": 1.5 + fractured,
            "max_force_N": 1.0, "sim_seconds": 40.0}


def test_admittance_heat_map(tmp_path):
    cells = [{"mass_kg": m, "damping_Ns_m": b, "tracking_rms_mm": m + b / 100,
              "max_force_N": b / 50, "path_length_mm": 1.0,
              "stop_reason": "force" if (m, b) == (5.0, 50.0) else "completed"}
             for m in (2.0, 5.0) for b in (50.0, 100.0, 200.0)]
    doc = ex.admittance_summary(cells, [2.0, 5.0], [50.0, 100.0, 200.0])
    doc.update(trials_per_cell=1, duration_s=10.0, rate_hz=500.0)
    plot_admittance(doc, tmp_path / "a.png")
    assert (tmp_path / "a.png").read_bytes().startswith(PNG)


@pytest.mark.parametrize("fractured", [False, True])
def test_alignment_and_repetitive_figures(tmp_path, fractured):
    runs = [_drill(s, True, fractured and s == 1) for s in range(3)]
    doc = ex.alignment_summary(runs)
    plot_alignment(doc, tmp_path / "al.png")
    rep = ex.repetitive_summary(runs + [_drill(s, False, True) for s in range(3)])
    plot_repetitive(rep, tmp_path / "rep.png")
    for name in ("al.png", "rep.png"):
        data = (tmp_path / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 20_000
