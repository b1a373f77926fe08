"""The 1 s plan after its controller falls silent (harness, shipped rules and timing).

A stall of the controller's process (335 ms, as measured on the live graph) leaves the
muscles held, then ramped by the bridge, and the leg off the plan's orbit when the plan
commands again.  The plan's LQR correction then asks for more than the slew limit passes,
and the rate limit's phase lag turns it into a fast orbit of every muscle on the limit:
from early swing the walk stayed there for good with the correction at full gain.  The
plan's saturation gain (``model/planned_law.py``, ``PLAN_SATURATION_THRESHOLD``) lowers
the correction while that lasts.
"""

import numpy as np
import pytest
from conftest import CONFIG_DIR

from airgait_bringup.demo import cycle_rmse_deg
from airgait_sim.harness import build, run_closed_loop

PERIOD_S = 1.0
RAMP_S = 1.0
CYCLES = 8
SILENCE_S = 0.335
# The silence starts this far into the fourth cycle after the ramp (cycle index 3).
PHASES = (0.2, 0.3)
PLAN = {'mode': 'plan', 'use_biarticular': True, 'mpc_budget_s': 0.0}


def walk(phase, **law_overrides):
    law, plant, params = build(CONFIG_DIR, seed=1, law_overrides={**PLAN, **law_overrides})
    at_s = RAMP_S + (3 + phase) * PERIOD_S
    trace = run_closed_loop(
        law,
        plant,
        RAMP_S + CYCLES * PERIOD_S,
        period_s=PERIOD_S,
        ramp_time_s=RAMP_S,
        control_rate_hz=params['rate_hz'],
        timing_seed=0,
        stalls=[(at_s, at_s + SILENCE_S)],
    )
    d = trace.data
    keep = d[:, 0] - d[0, 0] >= RAMP_S
    return trace, cycle_rmse_deg(d[keep, 0], d[keep, 1:3], d[keep, 3:5], PERIOD_S)


@pytest.mark.parametrize('phase', PHASES)
def test_the_1s_plan_is_back_two_cycles_after_a_silence(phase):
    trace, cycles = walk(phase)
    assert trace.loop['stalls'] == 1 and trace.loop['watchdog_trips'] >= 1, trace.loop
    assert trace.loop['estop'] is None, trace.loop
    # Steady, before the silence: 0.9 / 1.6 deg.  From the second cycle after the
    # silence's: 0.8-1.0 deg hip, 1.5-2.1 deg knee per cycle (the gain fixed, from phase
    # 0.2: 8-9 deg hip, 26-35 deg knee).
    steady = np.array([cycles['hip'][1:3], cycles['knee'][1:3]]).mean(axis=1)
    assert steady[0] < 1.2 and steady[1] < 2.0, steady
    assert max(cycles['hip'][5:]) < 1.5 and max(cycles['knee'][5:]) < 2.6, cycles


def test_the_plan_with_its_correction_at_full_gain_stays_off_its_orbit():
    # Why the plan's correction is scheduled: the same silence with saturation_min_gain 1.
    trace, cycles = walk(0.2, saturation_min_gain=1.0)
    assert np.median(cycles['knee'][5:]) > 10.0, cycles
