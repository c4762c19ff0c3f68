"""``dentical run`` on the rig, against the protocol-level fakes: happy path and every fault.

The fakes run in this process; the run itself in a subprocess (its own interpreter, as on the
rig). The spindle's faults, whose virtual CAN bus cannot leave a process, are tested on the
loop itself in tests/runtime/test_devices.py.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from dentical.backends.fakes.rig import FakeRig

PROFILE = "data/sample_drag/dentibot.toml"
ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


@pytest.fixture
def rig():
    with FakeRig() as r:
        yield r


#: stops the fakes' own timing can cause on a loaded two-core machine (the fakes are Python
#: threads standing in for hardware; also a pause of the fake robot's real-time data). A run
#: that ends so, before its fault is injected (a deadline stop: at any time), is tried again on
#: a fresh fake rig, at most twice
TIMING_STOPS = ("sensor", "deadline")


def _run(tmp_path, *args, fault=None, at=0.8, duration="1.5"):
    """``dentical run`` on a fresh fake rig, again when the fakes' timing stopped it.

    ``fault(rig)`` is called ``at`` s after the start. Returns the result, the JSON summary,
    the log's rows and the rig of the last try.
    """
    for _ in range(3):
        with FakeRig() as rig:
            r, doc, rows = _run_once(rig, tmp_path, *args, after=fault and (at, lambda: fault(rig)),
                                     duration=duration)
        if doc is None:
            break
        # a deadline stop is never a test's fault; the others count only before the injection
        timing = doc["stop_reason"] == "deadline" or (
            (doc["stop_reason"] in TIMING_STOPS or "no real-time data" in doc["detail"])
            and (fault is None or doc["sim_seconds"] < at))
        if not timing:
            break
    return r, doc, rows, rig


def _run_once(rig, tmp_path, *args, after=None, duration="1.5"):
    """Run ``dentical run`` on the fake rig in a subprocess; ``after`` = (s, hook) injects."""
    log = tmp_path / "run.csv"
    cmd = [sys.executable, "-m", "dentical", "run", *rig.run_options(), "--profile", PROFILE,
           "--duration", duration, "--yes", "--json", "--log", str(log), *args]
    timer = threading.Timer(after[0], after[1]) if after else None
    if timer:
        timer.start()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=60)
    finally:
        if timer:
            timer.cancel()
    doc = json.loads(r.stdout) if r.stdout.strip() else None
    rows = list(csv.DictReader(log.open())) if log.exists() else []
    return r, doc, rows


def test_a_drag_on_the_rig_runs_and_keeps_time(tmp_path):
    r, doc, rows, rig = _run(tmp_path, "--spindle", "sim")
    assert r.returncode == 0, (r.stderr, doc and doc["detail"])
    assert doc["stop_reason"] == "completed" and doc["rate_hz"] == 500.0
    assert set(doc["devices"]) == {"robot", "ft", "spindle"} and doc["sensor_lost"] == 0
    assert doc["timing"]["median_ms"] < 1.0
    # the whole run logged, tick by tick (a late tick is not made up: fewer under load), and
    # the arm was commanded every tick
    assert 600 <= len(rows) <= 751 and rows[-1]["safety"] == "ok"
    assert len(rig.arm.move_times) >= len(rows) - 5


def _lossy(rig):  # small gaps, each shorter than the staleness limit, 24 records in 0.8 s
    for _ in range(8):
        rig.ft.drop(3)
        time.sleep(0.1)


#: when each fake rig's robot link was dropped (perf_counter s), by id of the rig
_DROPPED_AT: dict[int, float] = {}


def _drop(rig):
    _DROPPED_AT[id(rig)] = time.perf_counter()
    rig.arm.drop()


@pytest.mark.parametrize("fault, reason, words", [
    (_drop, "robot", "robot connection"),
    (lambda rig: rig.arm.inject_error(), "robot", "3005"),
    (lambda rig: rig.arm.estop(), "robot", "E-stop [3070]"),
    (lambda rig: rig.ft.stall(), "sensor", "old"),
    (_lossy, "sensor", "records lost within 1 s"),
], ids=["drop", "error", "estop", "stall", "gap"])
def test_each_fault_ends_in_a_safe_stop_with_an_intact_log(tmp_path, fault, reason, words):
    r, doc, rows, rig = _run(tmp_path, "--spindle", "sim", fault=fault, duration="4")
    assert r.returncode == 3, r.stderr
    assert doc["stop_reason"] == reason and words in doc["detail"], doc["detail"]
    assert doc["sim_seconds"] < 3.5  # stopped, not run out
    # the log is whole: a header, every tick up to the stop, the stop itself logged last
    assert rows and rows[-1]["safety"] == f"stop:{reason}"
    assert all(row["t_s"] for row in rows)
    # and the arm stopped: at rest, and deactivated wherever the link was up to say so
    arm = rig.arm
    assert not arm.joint_speeds_deg.any(), arm.joint_speeds_deg
    if fault is _drop:
        # the robot's velocity timeout stopped it: nothing was commanded after the drop
        # (which acts at the fake's next cycle, a millisecond or two after the hook)
        assert arm.move_times and max(arm.move_times) < _DROPPED_AT.pop(id(rig)) + 0.02
        return
    assert not arm.activated and "DeactivateRobot" in arm.commands
    assert arm.deactivation_speeds_deg[-1] < 0.01  # at rest before the motors went off
    if reason != "robot" or "3005" in words:
        # still activated at the stop: close() cleared the motion before deactivating
        assert "ClearMotion" in arm.commands


def test_nothing_moves_without_confirmation(rig, tmp_path):
    cmd = [sys.executable, "-m", "dentical", "run", *rig.run_options(), "--profile", PROFILE,
           "--spindle", "sim", "--duration", "1"]
    r = subprocess.run(cmd, input="n\n", capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert r.returncode != 0 and "Start?" in r.stderr
    # asked before connecting: the robot was neither activated nor homed (homing moves it)
    assert rig.arm.commands == [] and not rig.arm.activated


@pytest.mark.parametrize("args, words", [
    (["--sim", "--robot", "127.0.0.1"], "--sim runs without hardware"),
    (["--robot", "127.0.0.1"], "both --robot"),
    (["--robot", "127.0.0.1", "--ft", "127.0.0.1", "--mode", "drill"], "--spindle"),
    (["--robot", "127.0.0.1", "--ft", "127.0.0.1", "--inject", "force-spike"], "--sim runs only"),
    (["--robot", "127.0.0.1", "--ft", "127.0.0.1"], "--profile"),
])
def test_rig_options_are_refused_in_one_line(run, one_line_error, args, words):
    one_line_error(run("run", *args), words)


def test_a_profile_without_gravity_is_refused(run, one_line_error, tmp_path):
    p = tmp_path / "axis.toml"
    p.write_text("[axis]\nsettrf = [79.9, 0.1, 77.9, 3.0, -4.0, 0.0]\n")
    one_line_error(run("run", "--robot", "127.0.0.1", "--ft", "127.0.0.1", "--profile", p),
                   "[gravity]")


def test_a_missing_robot_fails_fast(one_line_error, tmp_path):
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # a port nobody listens on
    cmd = [sys.executable, "-m", "dentical", "run", "--robot", f"127.0.0.1:{port}", "--ft",
           "127.0.0.1", "--profile", PROFILE, "--yes"]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert time.perf_counter() - t0 < 5.0
    assert r.returncode == 3 and r.stderr.count("\n") == 1 and "127.0.0.1" in r.stderr, r.stderr


def test_a_rig_run_is_recorded_in_the_file_logbook(tmp_path):
    book = tmp_path / "logbook.sqlite"
    r, doc, _, _ = _run(tmp_path, "--spindle", "sim", "--mode", "drill", "--file-id", "F-7",
                     "--logbook", str(book), duration="2")
    assert r.returncode == 0, (r.stderr, doc and doc["detail"])
    f = doc["file"]
    # 300 rpm for the 1.8 s after the tare and the motor's start: about 9 revolutions
    assert f["id"] == "F-7" and 5.0 < f["revolutions"] < 10.0
    assert f["damage_added"] >= 0.0 and f["damage_start"] == 0.0
    listed = subprocess.run([sys.executable, "-m", "dentical", "files", "--logbook", str(book),
                             "--json"], capture_output=True, text=True, cwd=ROOT, check=True)
    (entry,) = json.loads(listed.stdout)["files"]
    # one use, or more when a try was repeated (an early stop the fakes' timing caused)
    assert entry["id"] == "F-7" and entry["uses"] >= 1
    assert entry["revolutions"] >= f["revolutions"] - 1e-9


def test_a_retired_file_is_refused_before_the_rig_is_touched(rig, tmp_path, one_line_error):
    from dentical.io.logbook import Logbook

    book = tmp_path / "logbook.sqlite"
    with Logbook(book) as lb:
        lb.add_file("F-8")
        lb.retire("F-8", "unwound flutes")
    cmd = [sys.executable, "-m", "dentical", "run", *rig.run_options(), "--profile", PROFILE,
           "--spindle", "sim", "--yes", "--file-id", "F-8", "--logbook", str(book)]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 2 and "retired" in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert rig.arm.commands == []


def test_a_killed_run_leaves_the_arm_to_its_velocity_timeout_and_its_log_on_disk(tmp_path):
    # dentical itself dies mid-drag (SIGKILL: no finally, no close): the Meca500's own
    # watchdog, SetVelTimeout(0.05), must stop the arm, and the log written so far survives
    import os
    import signal

    pushing = threading.Event()  # the hand pushes once the run has tared and runs
    push = lambda t: (3.0, 0.0, 0.0, 0.0, 0.0, 0.0) if pushing.is_set() else (0.0,) * 6  # noqa: E731
    log = tmp_path / "killed.csv"
    with FakeRig(push=push) as rig:
        cmd = [sys.executable, "-m", "dentical", "run", *rig.run_options(), "--spindle", "sim",
               "--profile", PROFILE, "--duration", "30", "--yes", "--json", "--log", str(log)]
        p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        try:
            t_end = time.monotonic() + 20.0
            while len(rig.arm.move_times) < 300 and time.monotonic() < t_end:  # 0.6 s of loop
                assert p.poll() is None, p.communicate()
                time.sleep(0.01)
            pushing.set()
            # moving under the hand: the last commands were not zero
            while np.max(np.abs(rig.arm.joint_speeds_deg)) < 0.5 and time.monotonic() < t_end:
                assert p.poll() is None, p.communicate()
                time.sleep(0.01)
            time.sleep(0.3)
            assert np.max(np.abs(rig.arm.joint_speeds_deg)) > 0.5
            os.kill(p.pid, signal.SIGKILL)
            t_kill = time.monotonic()
        finally:
            p.kill()
            p.communicate()
        while np.max(np.abs(rig.arm.joint_speeds_deg)) > 0.0 and time.monotonic() - t_kill < 1.0:
            time.sleep(0.002)
        stopped_after = time.monotonic() - t_kill
    print(f"\nkilled run: the arm stopped {stopped_after * 1e3:.0f} ms after the kill")
    assert stopped_after < 0.05 + 0.15  # the timeout, then braking at the arm's deceleration
    rows = list(csv.DictReader(log.open()))
    assert len(rows) > 100 and all(r["safety"] == "ok" for r in rows[:-1])
