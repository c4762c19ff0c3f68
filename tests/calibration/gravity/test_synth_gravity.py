"""The bundled sample data: byte-for-byte regeneration and what a fit makes of it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from dentical.calibration import gravity as G
from dentical.calibration.synth_gravity import TRUE_PARAMS, synth_static
from dentical.cli import cli
from dentical.io.csvio import read_table

DATA = Path(__file__).resolve().parents[3] / "data" / "sample_gravity"
COMMANDS = {
    "static.csv": ["--seed", "1"],
    "static_drift.csv": ["--seed", "2", "--passes", "2", "--drift"],
}


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_regenerates_byte_for_byte(name, tmp_path):
    out = tmp_path / name
    res = CliRunner().invoke(cli, ["synth", "gravity", "-o", str(out), *COMMANDS[name]])
    assert res.exit_code == 0, res.output
    assert out.read_bytes() == (DATA / name).read_bytes()


def test_sample_header_uses_unit_suffixes():
    t = read_table(DATA / "static.csv")
    assert t.units["tz"] == "nmm" and t.units["fx"] == "n"
    raw = np.loadtxt(DATA / "static.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(t.wrenches()[:, 3:], raw[:, 11:14] * 1e-3)


def test_fit_of_sample_is_close_to_truth():
    t = read_table(DATA / "static.csv")
    f = G.fit_gravity(G.sensor_orientations(t), t.wrenches())
    # model errors (1 % calibration matrix) bias mass and com by up to ~1 %
    assert abs(f.params.mass - TRUE_PARAMS.mass) < 0.01 * TRUE_PARAMS.mass
    np.testing.assert_allclose(f.params.com, TRUE_PARAMS.com, atol=0.6e-3)
    np.testing.assert_allclose(f.params.force_bias, TRUE_PARAMS.force_bias, atol=0.02)
    # the residuals are the rig's expected level (docs/gravity.md#expected-residuals-for-this-rig)
    assert 0.010 < f.rms_force < 0.035 and 0.3e-3 < f.rms_torque < 1.6e-3


def test_drift_sample_has_the_drift():
    t = read_table(DATA / "static_drift.csv")
    f = G.fit_gravity(G.sensor_orientations(t), t.wrenches(), t=t.columns["t"], drift=True)
    d = f.drift
    true_rate = np.array([0.003, -0.002, 0.004]) / 60
    assert np.all(np.abs(d["force"] - true_rate) < 4 * d["sigma_force"] + 1e-12)
    assert len(t) == 32 and f.n_poses == 16


def test_generator_is_seeded_and_white_when_ideal(plan16):
    a = synth_static(plan16.q, seed=5)
    b = synth_static(plan16.q, seed=5)
    np.testing.assert_array_equal(a.wrench, b.wrench)
    ideal = synth_static(plan16.q, seed=5, rows_per_pose=50, gain_error=0, orientation_error=0,
                         visit_force=0, visit_torque=0)
    # residual spread about each pose's mean equals the sensor noise
    w = ideal.wrench.reshape(16, 50, 6)
    s = (w - w.mean(axis=1, keepdims=True)).std(axis=1).mean(axis=0)
    np.testing.assert_allclose(s[:3], 0.002, rtol=0.1)
    np.testing.assert_allclose(s[3:], 7e-5, rtol=0.1)
    assert np.all(np.diff(ideal.t) > 0)
