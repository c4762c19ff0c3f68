"""``dentical experiment``: JSON keys as documented, plots, one-line refusals."""

from __future__ import annotations

import json

import pytest

PNG = b"\x89PNG\r\n\x1a\n"


def test_admittance_json_and_heat_map(run, tmp_path):
    png = tmp_path / "heat.png"
    r = run("experiment", "admittance", "--mass", "2,5", "--damping", "100", "--trials", "1",
            "--duration", "0.5", "--jobs", "1", "--json", "--plot", png)
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert set(doc) >= {"grid", "best"}
    assert [(g["mass_kg"], g["damping_Ns_m"]) for g in doc["grid"]] == [(2.0, 100.0), (5.0, 100.0)]
    for g in doc["grid"]:
        assert set(g) >= {"mass_kg", "damping_Ns_m", "tracking_rms_mm", "max_force_N"}
    assert doc["best"] in doc["grid"]
    assert png.read_bytes().startswith(PNG) and png.stat().st_size > 10_000


def test_repetitive_table_and_output_file(run, tmp_path):
    out = tmp_path / "rep.json"
    r = run("experiment", "repetitive", "--trials", "1", "--seed", "7", "--duration", "3",
            "--jobs", "1", "-o", out)
    assert r.exit_code == 0, r.output
    assert "with reverse" in r.stdout and "without reverse" in r.stdout
    doc = json.loads(out.read_text())
    for arm in ("with_reverse", "without_reverse"):
        assert doc[arm]["trials"] == 1 and "fractures" in doc[arm]
    assert "sample handpiece" in r.stderr  # no --profile: said, not silent


def test_alignment_json_keys(run, profile_path):
    r = run("experiment", "alignment", "--trials", "1", "--duration", "2", "--jobs", "1",
            "--profile", profile_path, "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["trials"] == 1 and set(doc) >= {"reached_length", "fractures"}
    for key in ("alignment_error_deg", "time_to_length_s", "completeness"):
        assert set(doc[key]) >= {"mean", "median", "max"}
    assert 3.0 <= doc["runs"][0]["canal_tilt_deg"] <= 8.0


@pytest.mark.parametrize("args, fragment", [
    (["admittance", "--mass", "0"], "--mass"),
    (["admittance", "--mass", "1,x"], "--mass"),
    (["admittance", "--damping", "-5"], "--damping"),
    (["admittance", "--trials", "0"], "--trials"),
    (["alignment", "--trials", "-3"], "--trials"),
    (["repetitive", "--duration", "-1"], "--duration"),
    (["repetitive", "--rate", "0"], "--rate"),
    (["repetitive", "--jobs", "0"], "--jobs"),
])
def test_bad_options_are_one_line(run, one_line_error, args, fragment):
    one_line_error(run("experiment", *args), fragment)


def test_a_profile_without_axis_is_refused(run, one_line_error, tmp_path):
    p = tmp_path / "empty.toml"
    p.write_text("[meta]\nschema = 1\n")
    one_line_error(run("experiment", "alignment", "--profile", p, "--trials", "1"), "[axis]")
