"""``dentical spindle check`` against the fake CiA 402 drive on the virtual CAN bus.

JSON and table, the confirmed spin and its mean current, a refused spin that moves nothing, a
missing node (exit 3 within 5 s), bad options and a missing extra (exit 2, one line)
(docs/hardware-spindle.md#the-check-command).
"""

from __future__ import annotations

import json
import sys
import time
import uuid

import pytest

from dentical.backends.fakes.cia402 import FakeCia402Drive
from dentical.sim.spindle import SpindleParams

NODE = 3
QUIET = SpindleParams(max_rpm=10000.0, noise=0.0, spike_rate=0.0, inrush=0.0, i0=0.05)


@pytest.fixture
def drive():
    channel = f"dentical-cli-{uuid.uuid4().hex[:8]}"
    with FakeCia402Drive(channel, NODE, spindle=QUIET, rated_current=1.5) as d:
        yield d


def can(d) -> list[str]:
    return ["--can", f"virtual:{d.channel}", "--node", str(d.node_id)]


def test_check_json(run, drive):
    r = run("spindle", "check", *can(drive), "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["interface"] == "virtual" and doc["node"] == NODE
    idn = doc["identity"]
    assert idn["device_name"] == "dentical fake CiA 402 drive"
    assert idn["device_type"] == "0x00020192" and idn["vendor_id"] == "0x00000DE7"
    assert {"product_code", "revision", "serial", "hardware_version",
            "software_version"} <= set(idn)
    assert doc["state"] == "SWITCH ON DISABLED" and doc["statusword"] == "0x0240"
    assert doc["mode"] == "PROFILED VELOCITY" and doc["mode_code"] == 3
    assert doc["velocity_rpm"] == 0.0 and doc["rated_current_A"] == 1.5
    assert doc["fault"] is None and doc["spin"] is None
    assert "OPERATION ENABLED" not in drive.state and 0x0F not in drive.controlwords


def test_check_table_and_a_fault(run, drive):
    drive.fault(0x2310)
    r = run("spindle", "check", *can(drive))
    assert r.exit_code == 0, r.output
    assert "CiA 402 drive" in r.stdout and "dentical fake CiA 402 drive" in r.stdout
    assert "fault" in r.stdout and "0x2310" in r.stdout
    assert "warning: the drive is in fault" in r.stderr


def test_spin_reports_the_mean_current(run, drive):
    drive.set_load(0.015)  # N·m: 0.375 A over 0.05 A idle
    r = run("spindle", "check", *can(drive), "--spin", "300", "--seconds", "0.3", "--yes",
            "--json")
    assert r.exit_code == 0, r.output
    spin = json.loads(r.stdout)["spin"]
    assert spin["settled"] and spin["fault"] is None and spin["samples"] > 20
    assert abs(spin["mean_rpm"] - 300.0) < 5.0
    assert abs(spin["mean_current_A"] - 0.425) < 2e-3  # 1 ‰ of 1.5 A is the resolution
    assert drive.state == "SWITCH ON DISABLED" and drive.target == 0  # closed: disabled


def test_spin_asks_first_and_a_no_moves_nothing(run, drive):
    r = run("spindle", "check", *can(drive), "--spin", "300", input="n\n")
    assert r.exit_code != 0
    assert "turn the file at 300 rpm" in r.stderr
    assert 0x0F not in drive.controlwords and drive.target == 0


def test_spin_refused_on_a_faulted_drive(run, drive):
    drive.fault(0x3210)
    r = run("spindle", "check", *can(drive), "--spin", "300", "--yes")
    assert r.exit_code == 3
    assert "not spinning a faulted drive" in r.stderr
    assert 0x0F not in drive.controlwords


def test_reset_fault_clears_a_fault_and_leaves_the_drive_disabled(run, drive):
    drive.fault(0x8130)  # what a crashed session leaves: the heartbeat missed
    r = run("spindle", "check", *can(drive), "--reset-fault", "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["fault"] is None and "0x8130 (communication)" in doc["fault_cleared"]
    assert doc["state"] == "SWITCH ON DISABLED" and drive.state == "SWITCH ON DISABLED"
    assert 0x0F not in drive.controlwords  # never enabled


def test_reset_fault_on_a_lasting_cause_is_one_line(run, drive):
    drive.fault(0x2310, persists=True)
    r = run("spindle", "check", *can(drive), "--reset-fault")
    assert r.exit_code == 3
    text = r.stderr.strip()
    assert "stuck in fault" in text and "drive fault 0x2310" in text and "\n" not in text


def test_a_bus_failing_after_the_set_up_is_one_line_exit_3(run, drive, monkeypatch):
    import can as python_can

    from dentical.backends import spindle_canopen

    real_identity = spindle_canopen.CanopenSpindle.identity

    def identity(self):
        def down(*a, **k):
            raise python_can.CanOperationError("Failed to transmit: [Errno 100] Network is down")

        self.network.bus.send = down  # dentical's adapter fails after connecting
        return real_identity(self)

    monkeypatch.setattr(spindle_canopen.CanopenSpindle, "identity", identity)
    r = run("spindle", "check", *can(drive))
    assert r.exit_code == 3, r.output
    text = r.stderr.strip()
    assert "the bus failed" in text and "Network is down" in text and "\n" not in text


def test_a_drive_that_cannot_watch_needs_the_watchdog_off(run):
    channel = f"dentical-cli-{uuid.uuid4().hex[:8]}"
    with FakeCia402Drive(channel, NODE, spindle=QUIET, watchdog=False) as d:
        r = run("spindle", "check", *can(d))
        assert r.exit_code == 3
        text = r.stderr.strip()
        assert "refuses its watchdog on dentical" in text and "\n" not in text
        assert "--spindle-watchdog 0" in text
        r = run("spindle", "check", *can(d), "--spindle-watchdog", "0", "--json")
        assert r.exit_code == 0, r.output


def test_a_missing_node_fails_in_one_line_within_5_s(run):
    t0 = time.monotonic()
    r = run("spindle", "check", "--can", f"virtual:nobody-{uuid.uuid4().hex[:6]}", "--node", "7")
    assert time.monotonic() - t0 < 5.0
    assert r.exit_code == 3
    text = r.stderr.strip()
    assert text.startswith("dentical: error: CAN virtual:nobody-") and "\n" not in text
    assert "node 7: no answer" in text and "Traceback" not in r.output


@pytest.mark.parametrize(("args", "fragment"), [
    (["--can", "virtual:x", "--node", "200"], "--node 200"),
    (["--can", ":x", "--node", "1"], "expected INTERFACE:CHANNEL"),
    (["--can", "virtual:x", "--node", "1", "--spin", "5000", "--yes"], "--spin 5000"),
    (["--can", "virtual:x", "--node", "1", "--seconds", "0"], "--seconds 0"),
])
def test_bad_options(run, one_line_error, args, fragment):
    one_line_error(run("spindle", "check", *args), fragment)


def test_without_the_extra_one_line_exit_2(run, one_line_error, monkeypatch):
    # what an installation without the 'devices' extra looks like to Python
    monkeypatch.setitem(sys.modules, "canopen", None)
    monkeypatch.delitem(sys.modules, "dentical.backends.spindle_canopen", raising=False)
    one_line_error(run("spindle", "check", "--can", "virtual:x", "--node", "1"),
                   'pip install "dentical[devices]"')
