"""``make bench`` output: every figure beside its floor, the ratio and a goal written as a ratio."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench"


def _load(name: str):
    sys.path.insert(0, str(BENCH))
    try:
        spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCH / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    finally:
        sys.path.remove(str(BENCH))


@pytest.fixture(scope="module")
def util():
    return _load("_util")


def test_row_ratio_and_line(util):
    run = _load("run")
    r = util.row("csv read 1M×6", 0.62, 0.55, 1.5, 1.0, "s", "numpy.loadtxt")
    assert r["ratio"] == pytest.approx(0.62 / 0.55) and r["ok"]
    line = run.format_row(r, width=20)
    assert line.split() == ["csv", "read", "1M×6", "0.62", "s", "floor", "0.55", "s", "ratio",
                            "1.13", "goal", "≤", "1.5", "ok"]
    bad = util.failed_row("dentical --help", 2.0, "ms", "bare python")
    assert not bad["ok"] and math.isinf(bad["ratio"]) and "NO" in run.format_row(bad)


def test_pairs_are_medians_of_alternating_runs(util):
    calls = []
    a, b = util.median_pair(lambda: calls.append("f"), lambda: calls.append("floor"), repeat=3)
    assert calls == ["f", "floor"] * 4 and a >= 0 and b >= 0


def test_commands_get_a_byte_code_cache_outside_the_tree(util):
    env = util.command_env()
    assert "PYTHONDONTWRITEBYTECODE" not in env
    assert not Path(env["PYTHONPYCACHEPREFIX"]).resolve().is_relative_to(BENCH.parent)
    t, floor = util.median_command_pair([sys.executable, "-c", "pass"],
                                        util.python_floor("pass"), repeat=1)
    assert t > 0 and floor > 0
