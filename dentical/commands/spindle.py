"""``dentical spindle``: the CiA 402 spindle drive over CANopen (``spindle check``)."""

from __future__ import annotations

import click

from dentical.backends import needs_extra
from dentical.commands._common import (
    console,
    deliver,
    finite_option,
    fmt,
    json_option,
    make_table,
    output_option,
    spindle_watchdog_option,
    warn,
)

#: what to install when canopen or python-can is missing
EXTRA_HINT = needs_extra("the spindle backend", "canopen and python-can")
#: the spin's mean current is taken once the speed is within this fraction of the command
SETTLED = 0.9


def _backend():
    """The CANopen backend module, or a one-line error naming the extra (exit 2)."""
    import importlib

    from dentical.errors import DenticalError

    try:
        return importlib.import_module("dentical.backends.spindle_canopen")
    except ImportError as exc:
        if (exc.name or "").split(".")[0] in ("canopen", "can"):
            raise DenticalError(EXTRA_HINT) from None
        raise


def _hex(v: int | None, digits: int = 8) -> str | None:
    return None if v is None else f"0x{v:0{digits}X}"


def spin(drive, rpm: float, seconds: float, rate: float = 500.0) -> dict:
    """Enable, hold ``rpm`` for ``seconds`` reading at ``rate``, stop; the mean once settled.

    Returns
    -------
    dict
        ``rpm`` (commanded), ``seconds``, ``mean_rpm``, ``mean_current_A`` (over the samples
        after the speed first came within 90 % of the command, or over the second half if it
        never did), ``peak_current_A`` (whole spin), ``samples``, ``settled``, ``fault``.
    """
    import time

    drive.enable()
    t0 = time.monotonic()
    rows: list[tuple[float, float, float]] = []
    fault = None
    try:
        next_t = t0
        while (now := time.monotonic()) - t0 < seconds:
            drive.command_rpm(rpm)  # every tick, as the control loop does
            s = drive.read()
            if s.fault:
                fault = s.fault
                break
            rows.append((now - t0, s.rpm, s.current))
            next_t += 1.0 / rate
            time.sleep(max(0.0, next_t - time.monotonic()))
    finally:
        drive.stop()
    k = next((i for i, r in enumerate(rows) if abs(r[1]) >= SETTLED * abs(rpm)), None)
    settled = k is not None
    use = rows[k:] if settled else [r for r in rows if r[0] >= seconds / 2]
    mean = (lambda i: sum(r[i] for r in use) / len(use)) if use else (lambda i: None)
    # wait (briefly) for the file to stop before the drive is let go
    t_end = time.monotonic() + 1.0
    while abs(drive.read().rpm) > 1.0 and time.monotonic() < t_end:
        time.sleep(0.01)
    return {"rpm": rpm, "seconds": seconds, "mean_rpm": mean(1), "mean_current_A": mean(2),
            "peak_current_A": max((r[2] for r in rows), default=None), "samples": len(use),
            "settled": settled, "fault": fault}


@click.group("spindle")
def spindle() -> None:
    """The handpiece's CiA 402 drive over CANopen (docs/hardware-spindle.md)."""


@spindle.command("check")
@click.option("--can", "can_address", required=True, metavar="INTERFACE:CHANNEL",
              help="python-can interface and channel: socketcan:can0, pcan:PCAN_USBBUS1, "
                   "virtual:NAME (a bare CHANNEL means socketcan).")
@click.option("--node", type=int, required=True, metavar="ID", help="CANopen node ID (1-127).")
@click.option("--bitrate", type=click.IntRange(10_000, 1_000_000), default=None, metavar="BPS",
              help="For interfaces that set it themselves (pcan, kvaser...); socketcan takes the "
                   "bitrate of 'ip link'.")
@click.option("--gear-ratio", type=float, default=1.0, show_default=True,
              help="Motor revolutions per file revolution (speeds are reported at the file).")
@click.option("--spin", "spin_rpm", type=float, default=None, metavar="RPM",
              help="Also enable the drive and turn the file at RPM (negative reverses).")
@click.option("--seconds", type=float, default=1.0, show_default=True, metavar="S",
              help="How long --spin turns (s).")
@click.option("--reset-fault", is_flag=True,
              help="Clear a drive fault (controlword 0x80) once its cause is fixed; the drive "
                   "is left disabled, not turning.")
@spindle_watchdog_option
@click.option("--yes", is_flag=True, help="Spin without asking for confirmation.")
@json_option
@output_option()
def check(can_address, node, bitrate, gear_ratio, spin_rpm, seconds, reset_fault,
          spindle_watchdog, yes, as_json, output):
    """Identity, CiA 402 state, mode, speed and current of the drive at --can/--node.

    Reads the identity (0x1018, 0x1008-0x100A), the state machine's state, the operation mode,
    the actual velocity and current (0x6078 as a share of the rated current 0x6075), and the
    fault, if any. Nothing moves unless --spin is given (and confirmed, or --yes): then the
    drive is enabled, turns at --spin rpm for --seconds, and the mean current is reported.
    --reset-fault clears a drive fault first (after its cause is fixed); the drive stays
    disabled. While connected, the drive watches dentical's heartbeat (--spindle-watchdog).

    \b
    Examples:
      dentical spindle check --can socketcan:can0 --node 1
      dentical spindle check --can socketcan:can0 --node 1 --spin 300 --seconds 2 --json
    """
    from dentical.commands._common import check_outputs

    be = _backend()
    address = be.parse_can(can_address, node)
    finite_option("--gear-ratio", gear_ratio, 1e-3, 1e4)
    finite_option("--seconds", seconds, 0.05, 60.0, "s")
    check_outputs({"-o": output})
    if spin_rpm is not None:
        m = be.DEFAULT_MAX_RPM
        finite_option("--spin", spin_rpm, -m, m, "rpm")
        if not yes:
            click.confirm(f"Enable the drive at {address} and turn the file at {spin_rpm:g} rpm "
                          f"for {seconds:g} s?", abort=True, err=True)
    with be.CanopenSpindle.connect(address, bitrate=bitrate, gear_ratio=gear_ratio,
                                   watchdog=spindle_watchdog) as drive:
        ident = drive.identity()
        status = drive.status()
        cleared = None
        if reset_fault and status["fault"]:
            cleared = status["fault"]
            drive.fault_reset()  # a fault whose cause remains: one line, exit 3
            status = drive.status()
        if status["fault"] and spin_rpm is not None:
            from dentical.errors import DeviceError

            raise DeviceError(f"{status['fault']}: not spinning a faulted drive (fix its cause, "
                              "then check again with --reset-fault)")
        spun = spin(drive, spin_rpm, seconds) if spin_rpm is not None else None
    doc = {
        "interface": address.interface, "channel": address.channel, "node": address.node,
        "identity": {**ident, "device_type": _hex(ident["device_type"]),
                     "vendor_id": _hex(ident["vendor_id"]),
                     "product_code": _hex(ident["product_code"]),
                     "revision": _hex(ident["revision"])},
        **status,
        "statusword": _hex(status["statusword"], 4),
        "error_code": _hex(status["error_code"], 4),
        "gear_ratio": gear_ratio,
        "fault_cleared": cleared,
        "spin": spun,
        "units": {"velocity_rpm": "rpm at the file", "current_A": "A",
                  "rated_current_A": "A", "torque_permille": "‰ of the rated torque (0x6076)"},
    }
    if status["fault"]:
        warn(f"the drive is in fault: {status['fault']}")
    if spun and spun["fault"]:
        warn(f"the spin ended early: {spun['fault']}")
    elif spun and not spun["settled"]:
        warn(f"the speed never came within {SETTLED:.0%} of {spin_rpm:g} rpm: the mean current "
             "is over the spin's second half")

    def render() -> None:
        idn = doc["identity"]
        rows = [
            ("device name", idn["device_name"] or "—"),
            ("vendor / product", f"{idn['vendor_id']} / {idn['product_code']}"),
            ("revision / serial", f"{idn['revision']} / {idn['serial']}"),
            ("hardware / software", f"{idn['hardware_version']} / {idn['software_version']}"),
            ("state", f"{doc['state'].lower()} (statusword {doc['statusword']})"),
            ("mode", f"{(doc['mode'] or '—').lower()} ({doc['mode_code']})"),
            ("velocity [rpm]", fmt(doc["velocity_rpm"], 1)),
            ("current [A]", fmt(doc["current_A"], 3)),
            ("rated current [A]", fmt(doc["rated_current_A"], 3)),
            ("torque [‰ rated]", doc["torque_permille"]),
            ("fault", doc["fault"] or "none"),
        ]
        if cleared:
            rows.append(("fault cleared", cleared))
        if spun:
            rows += [("spin [rpm]", f"{spin_rpm:g} for {seconds:g} s"),
                     ("mean velocity [rpm]", fmt(spun["mean_rpm"], 1)),
                     ("mean current [A]", fmt(spun["mean_current_A"], 3)),
                     ("peak current [A]", fmt(spun["peak_current_A"], 3))]
        console().print(make_table(f"CiA 402 drive, {address}", ["", "value"], rows))

    deliver(output, as_json, doc, render)
