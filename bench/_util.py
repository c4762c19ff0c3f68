"""Timing helpers for ``make bench``: every figure is a median over repeats."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

VENV_BIN = Path(sys.executable).parent


def median_seconds(fn: Callable[[], object], repeat: int = 7, number: int = 1, warmup: int = 1) -> float:
    """Median wall time of one call of ``fn`` (s), over ``repeat`` batches of ``number`` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return statistics.median(times)


def median_command_seconds(args: list[str], repeat: int = 7) -> float:
    """Median wall time of running a command (s), e.g. ``["dentical", "--help"]``."""
    exe = str(VENV_BIN / args[0]) if (VENV_BIN / args[0]).exists() else args[0]
    cmd = [exe, *args[1:]]
    env = dict(os.environ)
    subprocess.run(cmd, capture_output=True, check=True, env=env)  # warm the file cache
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=True, env=env)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def row(figure: str, seconds: float, goal_seconds: float, scale: float, unit: str) -> dict:
    """A result row: the figure, its median in ``unit`` (seconds × scale) and its goal."""
    return {
        "figure": figure,
        "median": seconds * scale,
        "goal": goal_seconds * scale,
        "unit": unit,
        "ok": seconds <= goal_seconds,
    }
