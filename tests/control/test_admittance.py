"""Admittance without a spring (control.admittance): exact step, sign, mask, refusals."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dentical.control.admittance import (
    DRAG,
    DRILL,
    Admittance,
    AdmittanceParams,
    discretise,
)
from dentical.errors import InputError

FORCE = (5.0, -2.0, 1.0, 0.05, -0.02, 0.01)


def closed_form(params: AdmittanceParams, f, t):
    """v(t) = f/B·(1 − e^(−t·B/M)) per axis, from rest, under a held force."""
    return np.array([fi / b * (1.0 - math.exp(-t * b / m)) if m > 0 else fi / b
                     for fi, m, b in zip(f, params.M, params.B)])


@pytest.mark.parametrize("dt", [1e-4, 1e-3, 2.5e-3, 0.01, 0.05, 0.12, 0.5, 2.0])
def test_step_response_is_exact_at_the_samples_for_any_dt(dt):
    """Including dt > 2τ (τ = 50 ms), where forward Euler would diverge."""
    adm = Admittance(DRAG)
    for k in range(1, 400):
        v = adm.step(FORCE, dt)
        np.testing.assert_allclose(v, closed_form(DRAG, FORCE, k * dt), rtol=1e-11, atol=1e-16)
        if k * dt > 2.0:
            break


def test_exact_under_jittering_dt(rng):
    adm = Admittance(DRAG)
    dts = rng.uniform(2e-4, 3e-3, size=500)
    for dt in dts:
        v = adm.step(FORCE, float(dt))
    np.testing.assert_allclose(v, closed_form(DRAG, FORCE, float(np.sum(dts))), rtol=1e-11)


def test_steady_state_is_f_over_B_along_the_force():
    """The tool moves with the applied force: a 5 N push at B = 100 N·s/m gives +50 mm/s."""
    adm = Admittance(DRAG)
    for _ in range(3000):
        v = adm.step(FORCE, 1e-3)
    np.testing.assert_allclose(v, np.array(FORCE) / np.array(DRAG.B), rtol=1e-12)
    assert v[0] == pytest.approx(0.050) and v[1] < 0 and v[3] == pytest.approx(0.1)


def test_release_decays_with_tau():
    adm = Admittance(DRAG)
    for _ in range(2000):
        adm.step(FORCE, 1e-3)
    v0 = np.array(adm.velocity)
    for _ in range(50):  # one τ
        v = adm.step((0.0,) * 6, 1e-3)
    np.testing.assert_allclose(v, v0 * math.exp(-1.0), rtol=1e-9)


def test_pure_damper():
    p = AdmittanceParams(M=(0.0,) * 6, B=(15.0,) * 3 + (0.3,) * 3)
    v = Admittance(p).step(FORCE, 1e-3)
    np.testing.assert_allclose(v, np.array(FORCE) / np.array(p.B), rtol=1e-15)


@given(mask=st.tuples(*[st.booleans()] * 6), seed=st.integers(0, 2**31 - 1))
def test_masked_axes_stay_at_zero(mask, seed):
    rng = np.random.default_rng(seed)
    adm = Admittance(dataclasses.replace(DRAG, compliant=mask))
    for f in rng.normal(0, 5, size=(50, 6)):
        v = adm.step(f, 1e-3)
        for held, vi in zip(mask, v):
            if not held:
                assert vi == 0.0
    assert all((vi != 0.0) == c for vi, c in zip(v, mask))  # the compliant ones do move


def test_presets():
    assert DRAG.B == (100.0,) * 3 + (0.5,) * 3
    assert DRAG.tau == pytest.approx((0.05,) * 6)
    assert DRAG.M == pytest.approx((5.0,) * 3 + (0.025,) * 3)
    assert all(DRAG.compliant)
    assert DRILL.compliant == (True, True, False, True, True, False)
    assert 80.0 <= DRILL.B[0] <= 150.0
    # the canal turns the file with moments of a few mN·m
    # (docs/control.md#drilling-and-self-alignment): 1 mN·m must turn the tool by a degree
    # within about a second, unlike dragging
    assert math.degrees(1e-3 / DRILL.B[3]) >= 1.0


@pytest.mark.parametrize("dt", [1e-3, np.array([1e-3, 0.02, 0.7])])
def test_batch_coefficients_match_the_tick(dt):
    p = dataclasses.replace(DRAG, compliant=(True, False, True, True, True, False))
    a, g = discretise(p, dt)
    for i, d in enumerate(np.atleast_1d(dt)):
        adm = Admittance(p)
        v1 = np.array(adm.step((1.0,) * 6, float(d)))  # from rest: v = g·f
        np.testing.assert_allclose(np.atleast_2d(g)[i], v1, rtol=1e-15)
        v2 = np.array(adm.step((0.0,) * 6, float(d)))  # then v = a·v
        np.testing.assert_allclose(np.atleast_2d(a)[i] * v1, v2, rtol=1e-15)


def test_reset():
    adm = Admittance(DRAG)
    adm.step(FORCE, 1e-3)
    adm.reset()
    assert adm.velocity == (0.0,) * 6


@pytest.mark.parametrize("change, match", [
    ({"B": (100.0,) * 4 + (0.0, 0.5)}, "B on axis θy = 0.0 N·m·s/rad must be a finite number > 0"),
    ({"B": (100.0, -1.0) + (0.5,) * 4}, "B on axis y"),
    ({"M": (5.0, 5.0, float("nan")) + (0.025,) * 3}, "M on axis z = nan kg"),
    ({"M": (5.0,) * 3 + (-0.1, 0.025, 0.025)}, "M on axis θx = -0.1 kg·m²"),
    ({"B": (100.0,) * 3 + (float("inf"),) * 3}, "B on axis θx"),
    ({"M": (5.0,) * 5}, "M must be 6 numbers"),
    ({"compliant": (True,) * 5}, "compliant must be 6 flags"),
])
def test_invalid_params_are_refused(change, match):
    with pytest.raises(InputError, match=match):
        dataclasses.replace(DRAG, **change)


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan"), float("inf")])
def test_bad_dt_is_refused(dt):
    with pytest.raises(InputError, match="dt"):
        Admittance(DRAG).step(FORCE, dt)
    with pytest.raises(InputError, match="dt"):
        discretise(DRAG, dt)
