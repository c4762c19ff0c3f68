"""The CANopen spindle backend against the fake CiA 402 drive on python-can's virtual bus.

The real python-canopen client (BaseNode402, SDO, PDOs, EMCY, NMT) talks to the fake's
LocalNode: the enable sequence, velocity commands and the actual velocity, the current from
‰ of the rated current, faults, stop, fault reset, a lost link, a missing node, and the cost of
``read``/``command_rpm`` (docs/devices.md#spindle-drive-cia-402-over-canopen,
docs/hardware-spindle.md).
"""

from __future__ import annotations

import statistics
import time
import uuid

import pytest

from dentical.backends.base import SpindleBackend, SpindleState
from dentical.backends.fakes.cia402 import FakeCia402Drive, next_state
from dentical.backends.spindle_canopen import (
    CanAddress,
    CanopenSpindle,
    parse_can,
    parse_spindle_spec,
    state_name,
)
from dentical.errors import DeviceError, InputError
from dentical.sim.spindle import SpindleParams

NODE = 5
#: a quiet motor: no noise, spikes nor inrush, so that currents are exact
QUIET = SpindleParams(max_rpm=10000.0, noise=0.0, spike_rate=0.0, inrush=0.0, i0=0.05,
                      tau=0.01)
RATED = 2.0  # A


def wait_for(predicate, timeout: float = 1.0):
    """Poll ``predicate()`` until it is truthy (returns it) or fail after ``timeout`` s."""
    t_end = time.monotonic() + timeout
    while True:
        v = predicate()
        if v:
            return v
        if time.monotonic() > t_end:
            raise AssertionError(f"not within {timeout} s")
        time.sleep(0.002)


@pytest.fixture
def channel():
    """A virtual-bus channel of this test's own."""
    return f"dentical-test-{uuid.uuid4().hex[:8]}"


@pytest.fixture
def drive(channel):
    with FakeCia402Drive(channel, NODE, spindle=QUIET, rated_current=RATED) as d:
        yield d


@pytest.fixture
def connect(channel, drive):
    """``connect(**kw)`` → a CanopenSpindle on the fake's bus, closed afterwards."""
    made = []

    def make(**kw):
        sp = CanopenSpindle.connect(CanAddress("virtual", channel, NODE), **kw)
        made.append(sp)
        return sp

    yield make
    for sp in made:
        sp.close()


def test_enable_sequence_reaches_operation_enabled(connect, drive):
    sp = connect()
    assert isinstance(sp, SpindleBackend)
    assert drive.state == "SWITCH ON DISABLED" and drive.mode == 3  # profile velocity
    sp.enable()
    assert drive.state == "OPERATION ENABLED"
    cws = drive.controlwords
    i6 = cws.index(0x06)
    assert cws[i6:i6 + 3] == [0x06, 0x07, 0x0F]  # shutdown, switch on, enable operation
    assert state_name(sp.status()["statusword"]) == "OPERATION ENABLED"
    s = sp.read()
    assert isinstance(s, SpindleState) and s.fault is None


def test_velocity_reaches_0x60ff_and_the_actual_follows(connect, drive):
    sp = connect(enable=True, gear_ratio=2.0)  # the motor turns twice per file revolution
    sp.command_rpm(300.0)
    wait_for(lambda: drive.target == 600)  # 0x60FF in motor rpm
    s = wait_for(lambda: (r := sp.read()) and abs(r.rpm - 300.0) <= 0.5 and r)
    assert s.fault is None
    sp.command_rpm(-150.0)  # reversal: a sign change of 0x60FF
    wait_for(lambda: drive.target == -300)
    wait_for(lambda: abs(sp.read().rpm + 150.0) <= 0.5)
    sp.command_rpm(1e6)  # clamped to ±max_rpm at the file
    wait_for(lambda: drive.target == 2000)
    with pytest.raises(InputError, match="not finite"):
        sp.command_rpm(float("nan"))


def test_csv_mode(connect, drive):
    sp = connect(mode="csv", enable=True)
    assert drive.mode == 9 and sp.status()["mode"] == "CYCLIC SYNCHRONOUS VELOCITY"
    sp.command_rpm(200.0)
    wait_for(lambda: abs(sp.read().rpm - 200.0) <= 0.5)


def test_current_in_amperes_from_permille_of_rated(connect, drive):
    sp = connect(enable=True)
    sp.command_rpm(300.0)
    drive.set_load(0.02)  # N·m: 0.5 A over the 0.05 A idle with k_t = 0.04 N·m/A
    wait_for(lambda: abs(sp.read().current - 0.55) < 1e-9)
    st = sp.status()
    assert st["rated_current_A"] == RATED and abs(st["current_A"] - 0.55) < 1e-9
    assert st["torque_permille"] == 250  # 0.02 N·m of the rated 0.08 N·m
    drive.set_load(-0.02)  # the magnitude, whatever the direction of the load
    wait_for(lambda: abs(sp.read().current - 0.55) < 1e-9)


def test_a_drive_fault_shows_in_read_and_stop_leaves_it_safe(connect, drive):
    sp = connect(enable=True)
    sp.command_rpm(300.0)
    wait_for(lambda: sp.read().rpm > 290)
    drive.fault(0x2310)  # over current: statusword fault bit and an EMCY
    fault = wait_for(lambda: sp.read().fault)
    assert f"node {NODE}" in fault and "drive fault" in fault
    wait_for(lambda: "0x2310" in (sp.read().fault or ""))
    sp.stop()
    wait_for(lambda: drive.target == 0)
    assert drive.state == "FAULT"  # stop neither resets nor re-enables
    sp.command_rpm(300.0)  # a faulted drive does not turn, whatever it is told
    wait_for(lambda: abs(sp.read().rpm) < 1.0)
    with pytest.raises(DeviceError, match="in fault"):
        sp.enable()


def test_fault_reset_leaves_the_drive_disabled(connect, drive):
    sp = connect(enable=True)
    drive.fault(0x4210)
    wait_for(lambda: sp.read().fault)
    assert sp.fault_reset() is True
    assert drive.state == "SWITCH ON DISABLED" and drive.fault_code == 0
    wait_for(lambda: sp.read().fault is None)
    assert sp.fault_reset() is False  # nothing to reset
    sp.enable()
    sp.command_rpm(100.0)
    wait_for(lambda: abs(sp.read().rpm - 100.0) <= 0.5)


def test_a_persistent_fault_is_named(connect, drive):
    sp = connect()
    sp.state_timeout = 0.0  # one attempt of BaseNode402's (0.8 s) is enough here
    drive.fault(0x4310, persists=True)  # the cause is still there
    wait_for(lambda: sp.read().fault)
    t0 = time.monotonic()
    with pytest.raises(DeviceError, match=r"stuck in fault \(statusword 0x"):
        sp.fault_reset()
    assert time.monotonic() - t0 < 5.0
    drive.clear()
    assert sp.fault_reset() is True


def test_stop_disables_operation(connect, drive):
    sp = connect(enable=True)
    sp.command_rpm(400.0)
    wait_for(lambda: sp.read().rpm > 390)
    sp.stop()
    wait_for(lambda: drive.state == "SWITCHED ON" and drive.target == 0)
    wait_for(lambda: abs(sp.read().rpm) < 1.0)
    assert sp.read().fault is None  # stopped on purpose is not a fault
    sp.enable()
    assert drive.state == "OPERATION ENABLED"


def test_a_drive_leaving_operation_enabled_is_a_fault(connect, drive):
    sp = connect(enable=True)
    drive.node.sdo[0x6040].raw = 0x00  # as if another master, or the drive, disabled it
    fault = wait_for(lambda: sp.read().fault)
    assert "left operation enabled" in fault


def test_lost_link_shows_in_read(connect, drive):
    sp = connect(enable=True)
    assert sp.read().fault is None
    drive.silence()
    fault = wait_for(lambda: sp.read().fault, timeout=2 * sp.stale_after + 0.5)
    assert "no data from the drive" in fault and f"node {NODE}" in fault
    with pytest.raises(DeviceError, match="no answer"):
        sp.status()
    sp.close()  # on a silent drive: only closes the bus


def test_close_disables_and_leaves_preoperational(connect, drive):
    sp = connect(enable=True)
    sp.command_rpm(200.0)
    sp.close()
    wait_for(lambda: drive.state == "SWITCH ON DISABLED" and drive.target == 0)
    wait_for(lambda: drive.node.nmt.state == "PRE-OPERATIONAL")
    sp.close()  # twice is harmless


def test_the_drive_watches_dentical_and_stops_the_motor_when_it_dies(connect, drive):
    sp = connect(enable=True, watchdog=0.1)
    assert drive._get(0x1016, 1) == (127 << 16) | 100 and drive._get(0x6007) == 1
    sp.command_rpm(300.0)
    wait_for(lambda: sp.read() and drive.motor.rpm > 250.0)
    live(sp, 0.3)  # heartbeats every 25 ms: no false alarm while dentical lives
    assert drive.state == "OPERATION ENABLED" and drive.watchdog_fired_at is None
    # what a killed process leaves: the heartbeat stops, and nothing else is said
    sp._beat.stop()
    t_dead = time.perf_counter()
    wait_for(lambda: drive.state == "FAULT", timeout=0.5)
    # 100 ms after the last heartbeat, which went out up to 25 ms before the stop
    assert 0.1 - 0.025 - 0.005 <= drive.watchdog_fired_at - t_dead < 0.1 + 0.05
    assert drive.fault_code == 0x8130
    wait_for(lambda: abs(drive.motor.rpm) < 5.0)  # the fault reaction stopped the motor
    fault = wait_for(lambda: sp.read().fault)
    assert "drive fault 0x8130 (communication)" in fault


def live(sp, seconds: float) -> None:
    """Call read() every 2 ms for ``seconds``, as a running loop does."""
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        sp.read()
        time.sleep(0.002)


def test_a_hung_caller_silences_the_heartbeat_while_the_motor_may_turn(connect, drive):
    sp = connect(enable=True, watchdog=0.1, hang_after=0.1)
    time.sleep(0.3)  # nothing commanded yet: a slow caller is no hazard
    assert drive.state == "OPERATION ENABLED" and drive.watchdog_fired_at is None
    sp.command_rpm(300.0)
    wait_for(lambda: sp.read() and drive.motor.rpm > 250.0)
    live(sp, 0.2)
    assert drive.watchdog_fired_at is None
    t_hang = time.perf_counter()
    time.sleep(0.4)  # the loop hangs: no read(), no command
    assert drive.state == "FAULT" and drive.fault_code == 0x8130
    # silent once 0.1 s passed without a call, faulted 0.1 s after the last beat
    assert 0.1 + 0.1 - 0.025 - 0.01 <= drive.watchdog_fired_at - t_hang < 0.1 + 0.1 + 0.06
    assert "heartbeat fell silent" in sp.read().fault
    wait_for(lambda: abs(drive.motor.rpm) < 5.0)


def test_a_stopped_motor_is_not_watched_for_a_slow_caller(connect, drive):
    sp = connect(enable=True, watchdog=0.1, hang_after=0.1)
    sp.command_rpm(200.0)
    live(sp, 0.1)
    sp.stop()
    time.sleep(0.4)
    assert drive.watchdog_fired_at is None and drive.state == "SWITCHED ON"


def test_a_clean_close_is_no_fault(connect, drive):
    sp = connect(enable=True, watchdog=0.05)
    sp.command_rpm(200.0)
    sp.close()
    assert drive._get(0x1016, 1) == 0  # told to stop watching before the heartbeat stopped
    time.sleep(0.2)
    assert drive.state == "SWITCH ON DISABLED" and drive.watchdog_fired_at is None


def test_a_drive_without_a_watchdog_is_refused_unless_asked(channel):
    with FakeCia402Drive(channel, NODE, spindle=QUIET, watchdog=False):
        with pytest.raises(DeviceError) as err:
            CanopenSpindle.connect(CanAddress("virtual", channel, NODE))
        msg = str(err.value)
        assert "0x6007" in msg and "--spindle-watchdog 0" in msg and "\n" not in msg
        with CanopenSpindle.connect(CanAddress("virtual", channel, NODE), watchdog=0,
                                    enable=True) as sp:
            assert sp.read().fault is None


@pytest.mark.parametrize(("kw", "fragment"), [
    ({"watchdog": 0.001}, "watchdog"), ({"watchdog": -1.0}, "watchdog"),
    ({"master_id": NODE}, "master node ID"), ({"master_id": 128}, "master node ID"),
])
def test_watchdog_settings_are_checked(channel, kw, fragment):
    with pytest.raises(InputError, match=fragment):
        CanopenSpindle.connect(CanAddress("virtual", channel, NODE), **kw)


def _lose_frames(sp, n: int):
    """The next ``n`` RPDO1 transmits fail as socketcan's full queue does (ENOBUFS)."""
    import can

    real, left = sp._rpdo1.transmit, [n]

    def flaky():
        if left[0] > 0:
            left[0] -= 1
            raise can.CanOperationError("Failed to transmit: [Errno 105] No buffer space available")
        return real()

    sp._rpdo1.transmit = flaky


@pytest.mark.parametrize("lost", [1, 3])
def test_a_stop_whose_frames_are_lost_is_sent_again(connect, drive, lost):
    sp = connect(enable=True)
    sp.command_rpm(300.0)
    wait_for(lambda: sp.read() and drive.motor.rpm > 250.0)
    _lose_frames(sp, lost)  # 3: all of stop()'s own tries; read() then repeats it
    sp.stop()
    wait_for(lambda: sp.read() is not None and drive.state == "SWITCHED ON", timeout=0.5)
    wait_for(lambda: sp.read() and abs(drive.motor.rpm) < 5.0)
    assert drive.target == 0


def test_a_drive_faulted_before_connecting_is_refused_with_its_code(channel, drive):
    drive.fault(0x8130)  # what a crashed session leaves
    with pytest.raises(DeviceError) as err:
        CanopenSpindle.connect(CanAddress("virtual", channel, NODE), enable=True)
    msg = str(err.value)
    assert "in fault" in msg and "0x8130 (communication)" in msg and "--reset-fault" in msg
    assert drive.state == "FAULT"  # left for a person to look at


def test_a_lost_enable_frame_is_sent_again(connect, drive):
    sp = connect()
    _lose_frames(sp, 1)
    t0 = time.monotonic()
    sp.enable()
    assert drive.state == "OPERATION ENABLED" and time.monotonic() - t0 < 0.5


def test_a_disable_lost_at_close_leaves_the_drive_watching(connect, drive):
    sp = connect(enable=True, watchdog=0.1)
    sp.command_rpm(300.0)
    wait_for(lambda: sp.read() and drive.motor.rpm > 250.0)
    _lose_frames(sp, 2)  # the disable and its one repeat: close() cannot confirm it
    sp.close()
    assert drive._get(0x1016, 1) != 0  # still watching: the silence now stops the motor
    wait_for(lambda: drive.state == "FAULT" and drive.fault_code == 0x8130, timeout=0.5)
    wait_for(lambda: abs(drive.motor.rpm) < 5.0)


def test_one_lost_disable_at_close_is_sent_again(connect, drive):
    sp = connect(enable=True, watchdog=0.1)
    sp.command_rpm(300.0)
    wait_for(lambda: sp.read() and drive.motor.rpm > 250.0)
    _lose_frames(sp, 1)
    sp.close()
    assert drive.state == "SWITCH ON DISABLED" and drive._get(0x1016, 1) == 0


def test_a_fault_during_enable_is_not_reset_behind_the_users_back(connect, drive):
    import threading

    sp = connect()
    orig = drive._on_write

    fired = []

    def on_write(index, subindex, od, data, **kw):
        orig(index, subindex, od, data, **kw)
        if index == 0x6040 and data[0] == 0x07 and not fired:  # "switch on": the stage faults
            fired.append(threading.Timer(0.001, drive.fault, args=(0x3210,)))
            fired[0].start()

    drive.node._write_callbacks = [on_write]
    with pytest.raises(DeviceError) as err:
        sp.enable()
    msg = str(err.value)
    assert "faulted while being enabled" in msg and "0x3210" in msg and "--reset-fault" in msg
    fired[0].join()
    assert drive.state == "FAULT" and drive.fault_code == 0x3210
    assert 0x80 not in drive.controlwords  # never reset: the fault and its code stay


def test_a_drive_left_turning_is_disabled_on_connect(channel, drive):
    a = CanopenSpindle.connect(CanAddress("virtual", channel, NODE), enable=True, watchdog=0)
    a.command_rpm(300.0)
    wait_for(lambda: drive.motor.rpm > 250.0)
    a.network.disconnect()  # a crashed session without the watchdog: nothing more is said
    with CanopenSpindle.connect(CanAddress("virtual", channel, NODE), watchdog=0.1) as b:
        wait_for(lambda: b.read() and abs(drive.motor.rpm) < 5.0)
        assert drive.state == "SWITCH ON DISABLED" and drive.target == 0


def test_a_bus_failing_during_the_set_up_is_a_device_error(channel, drive, monkeypatch):
    import can
    from can.interfaces.virtual import VirtualBus

    real, sent = VirtualBus.send, [0]

    def send(self, msg, timeout=None):
        if msg.arbitration_id == 0x600 + NODE:
            sent[0] += 1
            if sent[0] > 3:
                raise can.CanOperationError("Failed to transmit: [Errno 100] Network is down")
        return real(self, msg, timeout)

    monkeypatch.setattr(VirtualBus, "send", send)
    with pytest.raises(DeviceError, match="the bus failed during the set-up: .*Network is down"):
        CanopenSpindle.connect(CanAddress("virtual", channel, NODE))


def test_close_on_an_unplugged_adapter_still_closes_the_bus(connect, drive):
    import can

    sp = connect(enable=True, watchdog=0.1)

    def gone(*a, **k):
        raise can.CanOperationError("Failed to transmit: [Errno 19] No such device", 19)

    sp.network.bus.send = gone
    sp.close()  # never raises
    assert sp.network.bus is None and sp._beat is None


def test_a_missing_node_fails_fast_and_clearly(channel):
    t0 = time.monotonic()
    with pytest.raises(DeviceError) as err:
        CanopenSpindle.connect(CanAddress("virtual", channel, 9))
    assert time.monotonic() - t0 < 5.0
    msg = str(err.value)
    assert msg.startswith(f"CAN virtual:{channel} node 9: no answer") and "\n" not in msg
    assert err.value.exit_code == 3


def test_a_bus_that_cannot_open_is_named():
    with pytest.raises(DeviceError, match="CAN nosuch:x: cannot open the bus"):
        CanopenSpindle.connect(CanAddress("nosuch", "x", 1))


def test_identity(connect, drive):
    ident = connect().identity()
    assert ident["device_type"] & 0xFFFF == 402
    assert ident["vendor_id"] == 0xDE7 and ident["device_name"] == "dentical fake CiA 402 drive"
    assert ident["software_version"].startswith("dentical ")


def test_cost_of_read_and_command_rpm(connect, drive):
    """read() must not touch the bus; command_rpm() is one frame. Medians and p99 in µs."""
    sp = connect(enable=True)

    def cost(fn, n):
        ts = []
        for i in range(n):
            t = time.perf_counter()
            fn(i)
            ts.append(time.perf_counter() - t)
        ts.sort()
        return statistics.median(ts) * 1e6, ts[int(0.99 * n)] * 1e6

    r_med, r_p99 = cost(lambda i: sp.read(), 20000)
    # at the loop's pace (500 Hz) so that the fake keeps up, as a drive on a real bus does
    c = []
    for i in range(200):
        t = time.perf_counter()
        sp.command_rpm(300.0 + i % 3)
        c.append(time.perf_counter() - t)
        time.sleep(0.002)
    c.sort()
    c_med, c_p99 = statistics.median(c) * 1e6, c[198] * 1e6
    print(f"\nread(): median {r_med:.2f} µs, p99 {r_p99:.2f} µs; "
          f"command_rpm(): median {c_med:.1f} µs, p99 {c_p99:.1f} µs")
    assert r_med < 20.0  # a cached tuple and a clock read
    assert c_med < 1000.0  # one CAN frame: far below the 2 ms tick


@pytest.mark.parametrize(("text", "expect"), [
    ("can:virtual:test:5", ("virtual", "test", 5)),
    ("can:can0:1", ("socketcan", "can0", 1)),
    ("can:socketcand:host:29536:3", ("socketcand", "host:29536", 3)),
    ("can:pcan:PCAN_USBBUS1:0x10", ("pcan", "PCAN_USBBUS1", 16)),
])
def test_parse_spindle_spec(text, expect):
    a = parse_spindle_spec(text)
    assert (a.interface, a.channel, a.node) == expect


@pytest.mark.parametrize(("text", "fragment"), [
    ("sim", "expected can:INTERFACE:CHANNEL:NODE"),
    ("can:virtual:test:x", "is not a number"),
    ("can:virtual:test:200", "1 to 127"),
])
def test_parse_spindle_spec_refusals(text, fragment):
    with pytest.raises(InputError, match=fragment):
        parse_spindle_spec(text)


def test_parse_can():
    assert parse_can("virtual:x", 3) == CanAddress("virtual", "x", 3)
    assert parse_can("can0", 1).interface == "socketcan"
    with pytest.raises(InputError, match="--node 0"):
        parse_can("virtual:x", 0)


def test_fake_quick_stop_and_state_machine():
    assert next_state("OPERATION ENABLED", 0x02, 0x0F) == "QUICK STOP ACTIVE"
    assert next_state("QUICK STOP ACTIVE", 0x0F, 0x02) == "OPERATION ENABLED"
    assert next_state("FAULT", 0x80, 0x80) == "FAULT"  # no rising edge, no reset
    assert next_state("FAULT", 0x80, 0x00) == "SWITCH ON DISABLED"
    assert next_state("SWITCH ON DISABLED", 0x0F, 0x00) == "SWITCH ON DISABLED"  # 0x06 first
