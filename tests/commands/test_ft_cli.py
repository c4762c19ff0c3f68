"""``dentical ft read`` against the fake Net F/T box (real RDT over UDP and HTTP, loopback)."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time

import pytest

from dentical.backends.fakes.netft import FakeNetFT

WRENCH = (0.5, -1.0, -1.7, 0.01, 0.02, -0.005)  # N, N·m
AXES = ("fx", "fy", "fz", "tx", "ty", "tz")
KEYS = {"host", "rdt_port", "http_port", "samples", "rate_hz", "lost", "mean", "std", "units",
        "status_errors", "biased", "offset", "calibration"}


@pytest.fixture
def fake():
    with FakeNetFT(WRENCH, noise=0.002, counts_per_force=1e6, counts_per_torque=2e5,
                   torque_unit="N-mm", rate_hz=2000.0) as f:
        yield f


def ft_read(run, fake, *args):
    return run("ft", "read", "--ft", fake.address, "--ft-http-port", fake.http_port, *args)


def test_json_keys_and_values(run, fake):
    res = ft_read(run, fake, "--samples", 400, "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert set(doc) == KEYS
    assert doc["samples"] == 400 and doc["lost"] == 0 and doc["status_errors"] == 0
    # the rate the box really sent at (a VM that pauses its thread slows it): records in
    # over records out, within 15 %; 2 kHz nominal
    sent = sorted(fake.send_times().values())
    box_rate = (len(sent) - 1) / (sent[-1] - sent[0])
    assert doc["rate_hz"] == pytest.approx(box_rate, rel=0.15) and box_rate < 2200
    assert list(doc["mean"]) == list(AXES) == list(doc["std"])
    assert doc["units"]["fx"] == "N" and doc["units"]["tz"] == "N·m"
    for a, w in zip(AXES, WRENCH):
        assert doc["mean"][a] == pytest.approx(w, abs=5e-4)  # N, N·m: N·mm converted
        assert doc["std"][a] == pytest.approx(0.002, rel=0.2)
    assert doc["calibration"]["counts_per_torque"] == 2e5
    assert doc["calibration"]["torque_unit"] == "N-mm"


def test_table_and_output_file(run, fake, tmp_path):
    out = tmp_path / "ft.json"
    res = ft_read(run, fake, "--samples", 100, "-o", out)
    assert res.exit_code == 0, res.output
    assert "fx [N]" in res.stdout and "tz [N·m]" in res.stdout and "100 records" in res.stdout
    assert json.loads(out.read_text())["samples"] == 100


def test_bias_zeroes_the_mean(run, fake):
    res = ft_read(run, fake, "--samples", 300, "--bias", "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["biased"] and doc["offset"]["fz"] == pytest.approx(-1.7, abs=1e-3)
    assert all(abs(doc["mean"][a]) < 1e-3 for a in AXES)
    assert 0x0042 not in fake.commands


def test_lost_records_are_reported(run, fake):
    def drop_mid_stream():
        # once the command's stream is 50 records in, however long connecting took
        t_end = time.monotonic() + 10.0
        while fake.sent_count < 50 and time.monotonic() < t_end:
            time.sleep(0.001)
        fake.drop(5)

    dropper = threading.Thread(target=drop_mid_stream)
    dropper.start()
    res = ft_read(run, fake, "--samples", 500, "--json")
    dropper.join()
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["lost"] == 5
    assert "5 records lost to sequence gaps" in res.stderr


def _device_error(res, *fragments):
    assert res.exit_code == 3, res.output
    text = res.stderr.strip()
    assert text.startswith("dentical: error: Net F/T ") and "\n" not in text, text
    assert "Traceback" not in res.output
    for f in fragments:
        assert f in text, text
    return text


def test_an_unreachable_box_fails_fast_and_clearly(run):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nothing listens there
    t0 = time.monotonic()
    res = run("ft", "read", "--ft", f"127.0.0.1:{port}", "--ft-http-port", port)
    assert time.monotonic() - t0 < 5.0
    _device_error(res, f"127.0.0.1:{port}", "calibration page", "netftapi2.xml")


def test_a_silent_box_fails_after_the_timeout(run, fake):
    fake.stall()
    t0 = time.monotonic()
    res = ft_read(run, fake, "--timeout", 0.3)
    assert time.monotonic() - t0 < 2.0
    _device_error(res, "no RDT record within 0.3 s")


def test_a_bad_address_is_bad_input(run, one_line_error):
    one_line_error(run("ft", "read", "--ft", "box:99999"), "--ft", "99999")


def test_without_the_extra_it_names_it():
    code = ("import sys; sys.modules['pynetft'] = None; from dentical.cli import main; "
            "sys.argv = ['dentical', 'ft', 'read', '--ft', '127.0.0.1']; main()")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert res.returncode == 2, res.stderr
    assert res.stderr.strip() == ('dentical: error: the Net F/T backend needs pynetft: '
                                  'pip install "dentical[devices]"')


def test_the_command_module_does_not_import_pynetft():
    code = ("import sys, dentical.commands.ft, dentical.backends.netft, dentical.backends.fakes.netft; "
            "print('pynetft' in sys.modules)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert res.stdout.strip() == "False", res.stderr
