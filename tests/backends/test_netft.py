"""The Net F/T backend against the fake box: real RDT over UDP and real HTTP, on loopback.

Counts per unit, the wrench's mean and noise, both biases, sequence gaps, stalls, status errors
and refusals (docs/devices.md#net-ft-rdt-over-udp, docs/hardware-netft.md).
"""

from __future__ import annotations

import math
import socket
import threading
import time

import numpy as np
import pytest

from dentical.backends.base import ForceSensorBackend, WrenchSample
from dentical.backends.fakes.netft import FakeNetFT
from dentical.backends.netft import NetFTSensor, parse_address
from dentical.errors import DeviceError, InputError

WRENCH = (1.25, -2.5, 3.75, 0.0125, -0.025, 0.0375)  # N, N·m


@pytest.fixture
def make_fake():
    """``make_fake(**kw)`` → a started FakeNetFT on free loopback ports, closed afterwards."""
    fakes = []

    def make(wrench=WRENCH, **kw):
        fake = FakeNetFT(wrench, **kw).start()
        fakes.append(fake)
        return fake

    yield make
    for f in fakes:
        f.close()


@pytest.fixture
def connect():
    """``connect(fake, **kw)`` → a started NetFTSensor on ``fake``, closed afterwards."""
    sensors = []

    def make(fake, **kw):
        s = NetFTSensor.connect(fake.host, fake.rdt_port, fake.http_port, **kw)
        sensors.append(s)
        return s

    yield make
    for s in sensors:
        s.close()


def wait_for(cond, timeout=2.0):
    """Poll ``cond()`` until true (every 1 ms); fail after ``timeout`` s."""
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, "condition not reached"
        time.sleep(0.001)


def wait_new(sensor, after: int, timeout=2.0) -> WrenchSample:
    """The first sample whose sequence differs from ``after``."""
    wait_for(lambda: (s := sensor.read()) is not None and s.sequence != after, timeout)
    return sensor.read()


def test_it_is_a_force_sensor_backend(make_fake, connect):
    s = connect(make_fake())
    assert isinstance(s, ForceSensorBackend)
    sample = s.read()
    assert isinstance(sample, WrenchSample) and sample.ok and sample.sequence > 0
    assert len(sample.wrench) == 6 and all(isinstance(v, float) for v in sample.wrench)


@pytest.mark.parametrize("cpf, cpt, fu, tu", [
    (1e6, 1e6, "N", "N-m"),            # the common configuration
    (250_000, 4_000, "N", "N-mm"),     # another calibration, torque in N·mm
    (800_000, 50_000, "lbf", "lbf-in"),
])
def test_counts_per_unit_come_from_the_xml(make_fake, connect, cpf, cpt, fu, tu):
    fake = make_fake(counts_per_force=cpf, counts_per_torque=cpt, force_unit=fu, torque_unit=tu)
    s = connect(fake)
    cal = s.calibration
    assert (cal.counts_per_force, cal.counts_per_torque) == (cpf, cpt)
    assert (cal.force_unit, cal.torque_unit) == (fu, tu)
    w = np.array(s.read().wrench)
    # exact up to one count's quantisation, in SI
    from dentical.backends.netft import FORCE_UNITS, TORQUE_UNITS
    q = np.array([FORCE_UNITS[fu] / cpf] * 3 + [TORQUE_UNITS[tu] / cpt] * 3)
    assert np.all(np.abs(w - WRENCH) <= 0.51 * q + 1e-12), (w, q)


def test_mean_and_std_match_the_fake_noise(make_fake, connect):
    sigma = np.array([0.002, 0.002, 0.003, 1e-4, 1e-4, 2e-4])  # N, N·m
    s = connect(make_fake(noise=sigma, seed=3, rate_hz=4000.0))
    rec = s.collect(2000)
    assert rec.wrench.shape == (2000, 6) and rec.ok.all() and rec.lost == 0
    assert np.all(np.diff(rec.sequence) == 1)  # every record, in order
    np.testing.assert_array_less(np.abs(rec.wrench.mean(0) - WRENCH), 5 * sigma / math.sqrt(2000))
    np.testing.assert_allclose(rec.wrench.std(0), sigma, rtol=0.1)
    assert 2000 < rec.rate_hz < 4400


def test_wrench_follows_a_function_of_time(make_fake, connect):
    s = connect(make_fake(lambda t: (0.0, 0.0, 10.0 * t, 0.0, 0.0, 0.0)))
    a = s.read()
    b = wait_new(s, a.sequence)
    time.sleep(0.05)
    c = s.read()
    assert c.wrench[2] - b.wrench[2] == pytest.approx(10.0 * (c.t - b.t), abs=0.01)


def test_software_bias_zeroes_a_constant_wrench(make_fake, connect):
    fake = make_fake(noise=0.001, rate_hz=4000.0)
    s = connect(fake)
    offset = s.bias(200)
    np.testing.assert_allclose(offset, WRENCH, atol=0.001)
    np.testing.assert_allclose(s.read().wrench, 0.0, atol=0.006)
    np.testing.assert_allclose(s.collect(500).wrench.mean(0), 0.0, atol=3e-4)
    assert 0x0042 not in fake.commands  # the box is left as it is
    s.clear_bias()
    np.testing.assert_allclose(s.read().wrench, WRENCH, atol=0.006)


def test_a_second_bias_replaces_the_first_and_a_failed_one_keeps_it(make_fake, connect):
    fake = make_fake(noise=0.001, rate_hz=4000.0)
    s = connect(fake, timeout=0.3)
    first = s.bias(200)
    np.testing.assert_allclose(s.bias(200), first, atol=5e-4)  # the raw mean, not the residual
    fake.stall()
    with pytest.raises(DeviceError):
        s.bias(200, timeout=0.2)
    fake.resume()
    np.testing.assert_allclose(s.collect(200).wrench.mean(0), 0.0, atol=5e-4)


def test_device_bias_sends_0x0042_and_zeroes_a_constant_wrench(make_fake, connect):
    fake = make_fake()
    s = connect(fake)
    s.device_bias()
    assert 0x0042 in fake.commands
    np.testing.assert_allclose(s.read().wrench, 0.0, atol=1e-6)


@pytest.mark.parametrize("k", [1, 7])
def test_sequence_gaps_are_counted_exactly(make_fake, connect, k):
    fake = make_fake()
    s = connect(fake)
    assert s.lost == 0
    before = s.read().sequence
    fake.drop(k)
    wait_for(lambda: s.read().sequence > before + k + 5)
    assert s.lost == k
    timer = threading.Timer(0.05, fake.drop, (3,))  # in the middle of the next collect
    timer.start()
    rec = s.collect(200)
    timer.join()
    assert rec.lost == 3 and s.lost == k + 3
    assert np.sum(np.diff(rec.sequence) - 1) == 3  # the gap is visible in the sequences too


def test_a_stall_shows_as_a_sample_that_ages(make_fake, connect):
    fake = make_fake()
    s = connect(fake, stall_after=0.005)
    assert not s.stalled()
    fake.stall()
    time.sleep(0.01)
    first = s.read()
    ages = []
    for _ in range(3):
        time.sleep(0.02)
        ages.append(s.age())
        assert s.read() == first  # the same sample: its t stands still
    assert ages[0] > 0.005 and ages[1] > ages[0] + 0.015 and ages[2] > ages[1] + 0.015
    assert s.stalled()
    fake.resume()  # pynetft reconnects by itself (after ≤ 0.25 s back-off, then 0.5 s...)
    wait_for(lambda: not s.stalled(), timeout=3.0)
    with pytest.raises(DeviceError, match="stalled: no record"):
        fake.stall()
        s.collect(10, timeout=0.1)


def test_a_status_error_gives_ok_false(make_fake, connect):
    fake = make_fake()
    s = connect(fake)
    assert s.read().ok
    fake.status = 0x80020000  # error summary + transducer saturation
    wait_for(lambda: not s.read().ok)
    fake.status = 0
    wait_for(lambda: s.read().ok, timeout=3.0)  # after pynetft's reconnection


def test_t_is_on_the_callers_clock(make_fake, connect):
    def clock():
        return time.perf_counter() + 1000.0

    s = connect(make_fake(), clock=clock)
    sample = wait_new(s, s.read().sequence)
    assert 0.0 <= clock() - sample.t < 0.05


def test_an_unreadable_calibration_page_is_refused_at_once(make_fake):
    fake = make_fake()
    fake.http_status = 404
    t0 = time.monotonic()
    with pytest.raises(DeviceError, match=r"cannot read the calibration page http://127\.0\.0\.1:\d+/"
                                          r"netftapi2\.xml.*404"):
        NetFTSensor.connect(fake.host, fake.rdt_port, fake.http_port)
    assert time.monotonic() - t0 < 1.0


def free_port(kind=socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_nothing_listening_fails_fast():
    t0 = time.monotonic()
    with pytest.raises(DeviceError, match="Net F/T 127.0.0.1:.*calibration page"):
        NetFTSensor.connect("127.0.0.1", free_port(socket.SOCK_DGRAM), free_port())
    assert time.monotonic() - t0 < 1.0


def test_a_silent_rdt_port_fails_after_the_timeout(make_fake):
    fake = make_fake()
    fake.stall()
    t0 = time.monotonic()
    with pytest.raises(DeviceError, match="no RDT record within 0.3 s"):
        NetFTSensor.connect(fake.host, fake.rdt_port, fake.http_port, timeout=0.3)
    assert time.monotonic() - t0 < 1.0


def test_rate_and_latency(make_fake, connect):
    """The records' rate, and send → read() latency (printed with -s; figures in the report)."""
    fake = make_fake()
    s = connect(fake)
    seen: dict[int, float] = {}
    end = time.perf_counter() + 0.3
    while time.perf_counter() < end:
        sample = s.read()
        if sample.sequence not in seen:
            seen[sample.sequence] = time.perf_counter()
        time.sleep(0.0001)
    sent = fake.send_times()
    lat = np.array([seen[q] - sent[q] for q in seen if q in sent]) * 1e3
    # the stream's rate from its sequence numbers: a poller paused by the machine skips
    # records (read() gives the latest), the stream does not
    first, last = min(seen), max(seen)
    rate = (last - first) / (seen[last] - seen[first])
    print(f"\nNet F/T fake: {rate:.0f} records/s through read(); send → read() latency "
          f"median {np.median(lat):.3f} ms, p99 {np.percentile(lat, 99):.3f} ms")
    assert rate > 800 and np.median(lat) < 1.0 and np.percentile(lat, 99) < 5.0


def test_parse_address():
    assert parse_address("192.168.1.1") == ("192.168.1.1", 49152)
    assert parse_address("box:5000") == ("box", 5000)
    assert parse_address("[::1]:7") == ("::1", 7)
    for bad in ("", ":5", "h:0", "h:x", "h:70000"):
        with pytest.raises(InputError, match="--ft"):
            parse_address(bad)


def test_read_before_start_is_refused():
    with pytest.raises(DeviceError, match="not connected"):
        NetFTSensor("127.0.0.1").read()


@pytest.mark.parametrize("offset", [0.0, 100.0, -3.5])
def test_the_clock_shift_is_measured_once_and_exactly(offset):
    import time

    from dentical.backends.netft import clock_shift

    base = time.perf_counter() - time.monotonic()  # both CLOCK_MONOTONIC on Linux
    assert clock_shift(lambda: time.perf_counter() + offset) == pytest.approx(base + offset,
                                                                               abs=2e-5)
