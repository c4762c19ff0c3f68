"""What the plant models share: parameter checks (one line naming the parameter, its unit, the
range) and the check of the random generator they are handed."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dentical.errors import InputError


def check(name: str, value, lo: float, hi: float, unit: str, *, open_lo: bool = False) -> float:
    """``value`` as a float within [lo, hi] (or (lo, hi] with ``open_lo``), else InputError."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    ok = (v > lo if open_lo else v >= lo) and v <= hi  # NaN fails both
    if not ok:
        lo_s = "(" if open_lo else "["
        raise InputError(f"{name} = {v:g} {unit} is outside {lo_s}{lo:g}, {hi:g}] {unit}")
    return v


def check_vec(name: str, value, n: int, lo: float, hi: float, unit: str) -> None:
    """``n`` numbers, each as :func:`check`."""
    if not isinstance(value, Sequence) or len(value) != n:
        raise InputError(f"{name}: expected {n} numbers, got {value!r}")
    for k, v in enumerate(value):
        check(f"{name}[{k}]", v, lo, hi, unit)


def check_range(name: str, value, lo: float, hi: float, unit: str) -> None:
    """``(min, max)`` within [lo, hi] with min ≤ max."""
    if not isinstance(value, Sequence) or len(value) != 2:
        raise InputError(f"{name}: expected (min, max), got {value!r}")
    a = check(f"{name}[0]", value[0], lo, hi, unit)
    check(f"{name}[1]", value[1], a, hi, unit)


def generator(rng, *, default_seed: int | None = 0) -> np.random.Generator | None:
    """``rng`` checked to be a numpy Generator; None gives ``default_rng(default_seed)`` (or None
    when ``default_seed`` is None, for a model that can do without randomness)."""
    if rng is None:
        return None if default_seed is None else np.random.default_rng(default_seed)
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return rng
