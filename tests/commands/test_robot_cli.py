"""``dentical robot check`` against the fake Meca500 on loopback, through the real mecademicpy."""

from __future__ import annotations

import json
import sys
import time

import pytest

from dentical.backends.fakes.meca500 import FakeMeca500

pytest.importorskip("mecademicpy")

TRF = (79.9, 0.1, 77.9, 2.8, -4.2, 0.0)
Q0 = (10.0, -20.0, 30.0, 5.0, 45.0, -15.0)


@pytest.fixture
def fake():
    with FakeMeca500(q0_deg=Q0, trf=TRF) as f:
        yield f


def test_check_json_agrees_with_dentical_fk(run, fake):
    r = run("robot", "check", "--robot", fake.address, "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["model"] == "Meca500 R3" and doc["serial"] == "M500-0042"
    assert doc["firmware"].startswith("9.3.0")
    assert (doc["activated"], doc["homed"], doc["error"]) == (False, False, None)
    assert doc["joints"] == pytest.approx(Q0, abs=1e-6)
    assert doc["trf"] == pytest.approx(TRF)
    assert doc["fk_error_mm"] < 1e-3 and doc["fk_error_deg"] < 1e-3
    assert doc["warnings"] == [] and r.stderr == ""
    assert not fake.activated  # a check never activates or moves the robot


def test_check_shows_a_trf_that_is_not_the_profiles(run, fake):
    r = run("robot", "check", "--robot", fake.address, "--json", "--trf", "79.9,0.1,60,0,0,0")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["fk_error_mm"] > 10.0 and doc["fk_error_deg"] > 1.0
    assert "differ by" in r.stderr


def test_check_shows_a_wrong_robot_model(run, fake, tmp_path):
    from importlib.resources import files

    text = (files("dentical") / "data" / "meca500_r3.toml").read_text(encoding="utf-8")
    wrong = tmp_path / "wrong.toml"
    wrong.write_text(text.replace("a_mm = 135.0", "a_mm = 140.0", 1), encoding="utf-8")
    assert wrong.read_text() != text
    r = run("robot", "check", "--robot", fake.address, "--json", "--robot-model", wrong)
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["fk_error_mm"] > 1.0


def test_check_table(run, fake):
    r = run("robot", "check", "--robot", fake.address)
    assert r.exit_code == 0, r.output
    for s in ("Meca500 R3", "M500-0042", "not activated", "FK error"):
        assert s in r.stdout


def test_check_against_a_closed_port_fails_fast_and_clearly(run):
    with FakeMeca500() as f:
        address = f.address
    t = time.perf_counter()
    r = run("robot", "check", "--robot", address)
    assert time.perf_counter() - t < 5.0
    assert r.exit_code == 3, r.output
    line = r.stderr.strip()
    assert line.startswith("dentical: error: robot ") and "\n" not in line
    assert address in line and "refused" in line and "Traceback" not in r.output


def test_check_a_busy_robot(run, fake):
    import socket

    holder = socket.create_connection(("127.0.0.1", fake.port))  # another client has the robot
    try:
        time.sleep(0.05)
        r = run("robot", "check", "--robot", fake.address)
    finally:
        holder.close()
    assert r.exit_code == 3 and "busy" in r.stderr


def test_a_bad_address_is_input_error(run, one_line_error):
    one_line_error(run("robot", "check", "--robot", "127.0.0.1:port"), "--robot", "port")


def test_without_mecademicpy_the_extra_is_named(run, one_line_error, monkeypatch):
    monkeypatch.setitem(sys.modules, "mecademicpy", None)
    monkeypatch.setitem(sys.modules, "mecademicpy.robot", None)
    one_line_error(run("robot", "check", "--robot", "127.0.0.1"), 'pip install "dentical[devices]"')
