"""``dentical ft``: the ATI Net F/T force/torque sensor (``ft read``: mean, noise and rate)."""

from __future__ import annotations

import click

from dentical.commands._common import (
    console,
    deliver,
    fmt,
    json_option,
    make_table,
    output_option,
    warn,
)

#: the wrench's axes, in the order of every JSON dict and table (N for f*, N·m for t*)
AXES = ("fx", "fy", "fz", "tx", "ty", "tz")
UNITS = {"fx": "N", "fy": "N", "fz": "N", "tx": "N·m", "ty": "N·m", "tz": "N·m"}


def ft_read_json(rec, sensor, biased: bool) -> dict:
    """The ``ft read --json`` document.

    ``mean`` and ``std`` are dicts ``{"fx": .., ..., "tz": ..}`` in N and N·m (``units`` says
    which); ``std`` is the population standard deviation over ``samples`` records.
    """
    w = rec.wrench
    cal = sensor.calibration
    return {
        "host": sensor.host,
        "rdt_port": sensor.rdt_port,
        "http_port": sensor.http_port,
        "samples": int(len(rec.t)),
        "rate_hz": rec.rate_hz,
        "lost": int(rec.lost),
        "mean": dict(zip(AXES, (float(v) for v in w.mean(axis=0)))),
        "std": dict(zip(AXES, (float(v) for v in w.std(axis=0)))),
        "units": UNITS,
        "status_errors": int((~rec.ok).sum()),
        "biased": biased,
        "offset": dict(zip(AXES, sensor.offset)),
        "calibration": {"product": cal.product, "counts_per_force": cal.counts_per_force,
                        "counts_per_torque": cal.counts_per_torque,
                        "force_unit": cal.force_unit, "torque_unit": cal.torque_unit},
    }


@click.group("ft")
def ft() -> None:
    """The ATI Net F/T box and its Mini40 sensor (RDT over UDP; docs/hardware-netft.md)."""


@ft.command("read")
@click.option("--ft", "address", required=True, metavar="HOST[:RDT_PORT]",
              help="The Net F/T box (RDT port default 49152).")
@click.option("--ft-http-port", type=click.IntRange(1, 65535), default=80, show_default=True,
              metavar="PORT", help="Port of the box's web server (netftapi2.xml: counts per unit).")
@click.option("--samples", "n", type=click.IntRange(2, 10**7), default=1000, show_default=True,
              metavar="N", help="Records to average.")
@click.option("--bias", is_flag=True,
              help="First take a software offset (mean of 200 records) and subtract it; the box's "
                   "own bias is left as it is.")
@click.option("--timeout", type=click.FloatRange(0.1, 60.0), default=3.0, show_default=True,
              metavar="S", help="Longest wait for the box and for any one record (s).")
@json_option
@output_option()
def read(address, ft_http_port, n, bias, timeout, as_json, output):
    """Mean and standard deviation of N records of the wrench (N, N·m), and the rate.

    Reads the counts per unit from http://HOST:PORT/netftapi2.xml, streams N records and
    reports each axis's mean and noise, the records per second and the records lost to
    sequence gaps. Keep the sensor still: the standard deviation is its noise.

    \b
    Examples:
      dentical ft read --ft 192.168.1.1
      dentical ft read --ft 192.168.1.1 --samples 5000 --bias --json
    """
    from dentical.backends.netft import NetFTSensor, parse_address
    from dentical.commands._common import check_outputs

    host, rdt_port = parse_address(address)
    check_outputs({"-o": output})
    with NetFTSensor(host, rdt_port, ft_http_port, timeout=timeout) as sensor:
        if bias:
            sensor.bias(200, timeout=timeout)
        rec = sensor.collect(n, timeout=timeout)
        doc = ft_read_json(rec, sensor, bias)
    if doc["status_errors"]:
        warn(f"{doc['status_errors']} of {doc['samples']} records had a non-zero status word "
             "(saturation or a box fault: see its web page)")
    if doc["lost"]:
        warn(f"{doc['lost']} records lost to sequence gaps (UDP drops: check the cable and switch)")

    def render() -> None:
        mean, std = doc["mean"], doc["std"]
        rows = [(f"{a} [{UNITS[a]}]", fmt(mean[a], 6), fmt(std[a], 6)) for a in AXES]
        title = (f"Net F/T {host}:{rdt_port}: {doc['samples']} records at {fmt(doc['rate_hz'], 1)} Hz, "
                 f"{doc['lost']} lost" + (", software bias" if bias else ""))
        con = console()
        con.print(make_table(title, ["axis", "mean", "std"], rows))
        cal = doc["calibration"]
        con.print(f"{cal['product']}: {cal['counts_per_force']:g} counts/{cal['force_unit']}, "
                  f"{cal['counts_per_torque']:g} counts/{cal['torque_unit']}")

    deliver(output, as_json, doc, render)
