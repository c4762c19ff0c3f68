"""Fixtures of the plot tests: real logs of short simulated runs, and a way to edit them."""

from __future__ import annotations

import csv

import pytest

from dentical.runtime.sample_drag import SAMPLE_PROFILE

#: the sample handpiece's profile: [axis] and [gravity] as the sample calibration data give them
PROFILE = SAMPLE_PROFILE


@pytest.fixture(scope="session")
def logs(tmp_path_factory):
    """``{"drill", "drag", "force"}`` → paths of run logs: a 2.5 s drill, a 1 s drag and a 2 s
    drag stopped by an injected force spike (the runtime's own writer)."""
    from dentical.io.profile import load_profile
    from dentical.runtime.config import run_config
    from dentical.runtime.session import simulate

    d = tmp_path_factory.mktemp("logs")
    (d / "dentibot.toml").write_text(PROFILE, encoding="utf-8")
    prof = load_profile(d / "dentibot.toml")
    out = {}
    for name, mode, duration, inject in (("drill", "drill", 2.5, None), ("drag", "drag", 1.0, None),
                                         ("force", "drag", 2.0, "force-spike")):
        cfg = run_config(mode=mode, duration=duration, rate=1000.0, seed=3, profile=prof,
                         inject=inject)
        out[name] = d / f"{name}.csv"
        simulate(cfg, log_path=str(out[name]))
    return out


def read_rows(path) -> tuple[list[str], list[list[str]]]:
    """The header and the rows of a CSV, with the csv module alone (an independent reader)."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def write_rows(path, header, rows) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        csv.writer(fh, lineterminator="\n").writerows([header, *rows])


@pytest.fixture
def edited_log(logs, tmp_path):
    """``edited_log(edit, source="drill")`` → a copy of a log whose rows ``edit(header, rows)``
    changed in place (it may return a new header)."""
    def make(edit, source="drill"):
        header, rows = read_rows(logs[source])
        header = edit(header, rows) or header
        path = tmp_path / f"edited_{source}.csv"
        write_rows(path, header, rows)
        return path

    return make
