"""Engaging late into the start ramp, as the live controller does (harness, shipped rules)."""

import numpy as np
import pytest
from conftest import CONFIG_DIR

from airgait_bringup.demo import cycle_rmse_deg
from airgait_sim.harness import build, run_closed_loop

PERIOD_S = 2.0
RAMP_S = 2.0
# The live controller commands 0.5-1.5 s after gait_reference starts its ramp; 1.6 s in,
# the couple law engaging with a step falls into the orbit that ends on the soft limit.
ENGAGE_AFTER_S = 1.6


def walk(engage='shipped', **law_overrides):
    law, plant, params = build(CONFIG_DIR, seed=0, law_overrides=law_overrides)
    trace = run_closed_loop(
        law,
        plant,
        RAMP_S + 5 * PERIOD_S,
        period_s=PERIOD_S,
        ramp_time_s=RAMP_S,
        control_rate_hz=params['rate_hz'],
        timing_seed=0,
        engage=engage,
        engage_after_s=ENGAGE_AFTER_S,
    )
    d = trace.data
    keep = d[:, 0] - d[0, 0] >= RAMP_S
    cycles = cycle_rmse_deg(d[keep, 0], d[keep, 1:3], d[keep, 3:5], PERIOD_S)
    return trace, cycles, params['rate_hz']


@pytest.fixture(scope='module')
def shipped():
    return walk()


def test_nothing_is_commanded_before_engaging(shipped):
    trace, _, rate_hz = shipped
    d = trace.data
    before = d[d[:, 0] - d[0, 0] < ENGAGE_AFTER_S - 1e-9]
    assert len(before) == round(ENGAGE_AFTER_S * rate_hz)
    assert np.all(before[:, 7:9] == 0.0)  # no couple computed
    assert trace.loop['control_steps_skipped'] >= len(before)


def test_the_blend_engages_without_the_orbit(shipped):
    trace, cycles, _ = shipped
    assert trace.loop['estop'] is None, trace.loop
    # From the second cycle after the ramp the walk is the one engaged at the start
    # (harness, engaged at t = 0: 1.0-1.1 / 1.1-1.2 deg; engaged 1.6 s in, measured
    # 1.19-1.20 / 1.14-1.15 deg at worst over cycles 2-5 on two seeds).
    assert max(cycles['hip'][1:]) < 1.5 and max(cycles['knee'][1:]) < 1.5, cycles


def test_a_step_engagement_falls_into_the_orbit():
    # Why the blend exists: the same walk engaging with a step (the paper's law), with the
    # feedback gain fixed.  (The shipped saturation gain alone gets it back too, but
    # slowly: hip 4.9, 3.5, 2.5 deg over the first three cycles, then 1.2-1.4 deg; after
    # the blend's first cycle, 1.2 deg at worst.)
    trace, cycles, _ = walk(None, saturation_min_gain=1.0)
    assert trace.loop['estop'] is not None or np.median(cycles['knee']) > 5.0, (trace.loop, cycles)


def test_a_step_engagement_with_the_saturation_gain_comes_back():
    trace, cycles, _ = walk(None)
    assert trace.loop['estop'] is None, trace.loop
    assert max(cycles['hip'][3:]) < 2.0 and max(cycles['knee'][3:]) < 2.0, cycles
