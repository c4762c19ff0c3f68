"""The controller chain both the live loop and the replay build: the tare, the limits, the box."""

from __future__ import annotations

import numpy as np
import pytest

from dentical.runtime.config import BOX_HALF
from dentical.runtime.pipeline import DRAG_TWIST_MAX, DRILL_TWIST_MAX, Tare, build_chain


def test_the_tare_is_the_mean_of_its_samples_and_says_when_it_is_complete(rng):
    w = rng.normal(size=(5, 6))
    tare = Tare(0.005, 1000.0)
    assert tare.ticks == 5
    done = [tare.add(tuple(row)) for row in w]
    assert done == [False] * 4 + [True]
    np.testing.assert_allclose(tare.offset, w.mean(axis=0), rtol=1e-14, atol=1e-15)
    assert Tare(0.0, 1000.0).ticks == 1  # at least one sample


@pytest.mark.parametrize("mode, twist_max", [("drag", DRAG_TWIST_MAX), ("drill", DRILL_TWIST_MAX)])
def test_the_chain_has_the_modes_limits_and_a_box_around_the_start_tip(config, meca500, mode,
                                                                      twist_max):
    cfg = config(mode, 1.0)
    q0 = np.array(cfg.q0)
    chain = build_chain(cfg, meca500, q0)
    T0, _ = chain.kin.fk_jacobian(q0, "tool")
    lo, hi = chain.box
    np.testing.assert_allclose(lo, T0[:3, 3] - BOX_HALF, atol=1e-15)
    np.testing.assert_allclose(hi, T0[:3, 3] + BOX_HALF, atol=1e-15)
    assert chain.limits.workspace == chain.box == chain.mapper.params.box
    assert chain.supervisor.limits is chain.limits
    assert chain.mapper.params.twist_max == twist_max
    assert chain.filt.deadband.on == cfg.deadband
    assert chain.tare.ticks == round(cfg.tare_time * cfg.rate)
    assert (chain.drill is not None) == (chain.rotation is not None) == (mode == "drill")
    # the sensor's axes from the tool's: R_BS = R_BT·R_tool_sensor (mount: identity here)
    np.testing.assert_allclose(T0[:3, :3] @ chain.R_tool_sensor,
                               chain.kin.fk_jacobian(q0, "flange")[0][:3, :3], atol=1e-12)
