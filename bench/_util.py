"""Timing helpers for ``make bench``: every figure is a median over repeats, beside its floor.

A figure alone says as much about the machine as about dentical. Each one is therefore timed
together with a *floor*: the bare library call (or bare process) that does the same job with
nothing of dentical around it, measured in the same run, interleaved with the figure so that a
busy machine slows both alike. The ratio figure / floor is what the goals are written in, and it
means the same on any machine.
"""

from __future__ import annotations

import atexit
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

VENV_BIN = Path(sys.executable).parent
PYTHON = sys.executable


def _once(fn: Callable[[], object], number: int) -> float:
    t0 = time.perf_counter()
    for _ in range(number):
        fn()
    return (time.perf_counter() - t0) / number


def median_seconds(fn: Callable[[], object], repeat: int = 7, number: int = 1, warmup: int = 1) -> float:
    """Median wall time of one call of ``fn`` (s), over ``repeat`` batches of ``number`` calls."""
    for _ in range(warmup):
        fn()
    return statistics.median(_once(fn, number) for _ in range(repeat))


def median_pair(fn: Callable[[], object], floor: Callable[[], object], repeat: int = 7,
                number: int = 1, floor_number: int | None = None,
                warmup: int = 1) -> tuple[float, float]:
    """Medians (s per call) of ``fn`` and of its ``floor``, timed alternately."""
    for _ in range(warmup):
        fn()
        floor()
    a, b = [], []
    for _ in range(repeat):
        a.append(_once(fn, number))
        b.append(_once(floor, floor_number or number))
    return statistics.median(a), statistics.median(b)


def command(args: list[str]) -> list[str]:
    """``args`` with its program taken from the virtualenv when it is installed there."""
    exe = str(VENV_BIN / args[0]) if (VENV_BIN / args[0]).exists() else args[0]
    return [exe, *args[1:]]


def python_floor(code: str) -> list[str]:
    """A bare ``python -c CODE`` process, the floor of a whole-command figure."""
    return [PYTHON, "-c", code]


_ENV: dict[str, str] | None = None


def command_env() -> dict[str, str]:
    """The environment of timed commands: as a user's, with byte-code caches.

    A shell with ``PYTHONDONTWRITEBYTECODE`` set would make every dentical process compile
    its modules again (tens of ms) while the floor's libraries come compiled; byte code goes to
    a temporary ``PYTHONPYCACHEPREFIX`` instead, removed at exit, never into the source tree.
    """
    global _ENV
    if _ENV is None:
        prefix = tempfile.mkdtemp(prefix="dentical-bench-pycache-")
        atexit.register(shutil.rmtree, prefix, ignore_errors=True)
        _ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        _ENV["PYTHONPYCACHEPREFIX"] = prefix
    return _ENV


def _run(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, capture_output=True, check=True, env=command_env())
    return time.perf_counter() - t0


def median_command_pair(args: list[str], floor_args: list[str],
                        repeat: int = 7) -> tuple[float, float]:
    """Median wall times (s) of running a command and its floor command, alternately.

    The first run of each warms the file cache (and the byte-code cache) and is not counted.
    """
    cmd, floor_cmd = command(args), command(floor_args)
    _run(cmd)
    _run(floor_cmd)
    a, b = [], []
    for _ in range(repeat):
        a.append(_run(cmd))
        b.append(_run(floor_cmd))
    return statistics.median(a), statistics.median(b)


def peak_rss(args: list[str]) -> float:
    """Peak resident memory (bytes) of one run of a command, measured by a small wrapper
    process whose only child it is."""
    wrapper = ("import resource, subprocess, sys; "
               "subprocess.run(sys.argv[1:], capture_output=True, check=True); "
               "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    out = subprocess.run([PYTHON, "-c", wrapper, *command(args)], capture_output=True,
                         check=True, env=command_env(), text=True)
    return float(out.stdout.strip()) * 1024.0  # ru_maxrss is in KiB on Linux


def row(figure: str, seconds: float, floor_seconds: float, goal_ratio: float, scale: float,
        unit: str, floor: str) -> dict:
    """A result row: the figure and its floor in ``unit`` (seconds × scale), their ratio, the goal.

    ``floor`` names what the floor is, for the JSON output and the notes.
    """
    ratio = seconds / floor_seconds if floor_seconds > 0 else float("inf")
    return {
        "figure": figure,
        "median": seconds * scale,
        "floor": floor_seconds * scale,
        "unit": unit,
        "ratio": ratio,
        "goal_ratio": goal_ratio,
        "floor_is": floor,
        "ok": ratio <= goal_ratio,
    }


def failed_row(figure: str, goal_ratio: float, unit: str, floor: str) -> dict:
    """The row of a figure whose command failed."""
    inf = float("inf")
    return {"figure": figure + " (command failed)", "median": inf, "floor": inf, "unit": unit,
            "ratio": inf, "goal_ratio": goal_ratio, "floor_is": floor, "ok": False}
