"""The couple law after a command loss (harness, shipped rules and timing, 2 s cycle).

The controller falls silent 100-200 ms mid-walk (a stall of its process); the bridge holds,
then ramps the muscles towards safe; the law commands again on the next sample.  With the
feedback gain held fixed, the silence below ends in an e-stop on the hip's soft limit; the
shipped saturation gain (``model/saturation_gain.py``) brings the walk back.

The 1 s plan (``mode: plan``) after a 335 ms silence (as measured on the live graph): far
off its orbit, the plan's LQR correction asks for more than the slew limit passes, and the
limit's phase lag turns it into a fast orbit of every muscle on the limit.  From early
swing the walk stayed there for good with the correction at full gain; the plan's
saturation gain (``model/planned_law.py``, ``PLAN_SATURATION_THRESHOLD``) lowers it.

Mode mpc on a host too slow for its QP (every solve past the budget, so every step but the
few it tries again in is the couple law's) after the same 335 ms at the 2 s cycle: with
the couple law at full gain, a 5-7 / 15-20 deg orbit from three of five phases; it runs
with the couple law's saturation gain in its back-off (``model/mpc.py``).
"""

import numpy as np
import pytest
from conftest import CONFIG_DIR, SlowHost

from airgait_bringup.demo import cycle_rmse_deg
from airgait_sim.harness import build, run_closed_loop

PERIOD_S = 2.0
RAMP_S = 2.0
CYCLES = 7
# 1.75 cycles after the ramp, 150 ms: with the gain fixed, an e-stop (hip at -20 deg,
# seed 1); 2 cycles after the ramp, 200 ms: a knee orbit growing to 16-20 deg per cycle.
STALLS = {'150 ms at 7.5 s': (7.5, 0.15), '200 ms at 8.0 s': (8.0, 0.2)}


def walk(stall, seed, on_step=None, period_s=PERIOD_S, cycles=CYCLES, **law_overrides):
    """A walk (ramp of one cycle) with the controller silent ``stall`` = (at_s, length_s)."""
    at_s, length_s = stall
    law, plant, params = build(CONFIG_DIR, seed=seed, law_overrides=law_overrides)
    trace = run_closed_loop(
        law,
        plant,
        period_s * (1 + cycles),
        period_s=period_s,
        ramp_time_s=period_s,
        control_rate_hz=params['rate_hz'],
        timing_seed=0,
        stalls=[(at_s, at_s + length_s)],
        on_step=on_step,
    )
    d = trace.data
    keep = d[:, 0] - d[0, 0] >= period_s
    return trace, cycle_rmse_deg(d[keep, 0], d[keep, 1:3], d[keep, 3:5], period_s)


@pytest.mark.parametrize('seed', [1, 2, 3])
@pytest.mark.parametrize('name', sorted(STALLS))
def test_the_walk_comes_back_after_a_silence(name, seed):
    trace, cycles = walk(STALLS[name], seed)
    assert trace.loop['stalls'] == 1
    assert trace.loop['watchdog_trips'] >= 1, trace.loop  # the bridge saw the loss
    assert trace.loop['estop'] is None, trace.loop
    # Cycles 6-7 of the walk (from 2.25 cycles after the silence) are back at the
    # undisturbed walk's 0.8-1.5 deg: measured 0.9-1.5 deg hip, 1.1-1.4 deg knee over
    # three seeds (the gain fixed: 5-18 deg hip, 16-29 deg knee, or the e-stop).
    assert max(cycles['hip'][5:]) < 2.0 and max(cycles['knee'][5:]) < 2.0, cycles


def test_the_fixed_gain_falls_into_the_orbit():
    # Why the gain is scheduled: the same silences with saturation_min_gain = 1.
    for name in sorted(STALLS):
        trace, cycles = walk(STALLS[name], 1, saturation_min_gain=1.0)
        orbit = trace.loop['estop'] is not None or np.median(cycles['knee'][3:]) > 5.0
        assert orbit, (name, trace.loop, cycles)


def test_the_gain_falls_and_recovers():
    # The factor itself through a silence: 1 before it, down while the commands saturate
    # the limit, and back to 1 once the walk is back.
    gains = []
    at_s, _ = STALLS['150 ms at 7.5 s']

    def record(k, t, gait, law):
        gains.append((t, law.saturation_gain.gain))

    walk(STALLS['150 ms at 7.5 s'], 1, on_step=record)
    t, g = np.array(gains).T
    before = g[(t > RAMP_S + PERIOD_S) & (t < at_s)]
    after = g[(t > at_s) & (t < at_s + 2 * PERIOD_S)]
    assert before.min() > 0.8, before.min()
    assert after.min() < 0.5, after.min()
    assert after.min() >= 0.3 - 1e-12  # saturation_min_gain of the shipped config
    assert g[t > t[-1] - 1.0].min() > 0.95


PLAN = {'mode': 'plan', 'use_biarticular': True, 'mpc_budget_s': 0.0}
PLAN_PERIOD_S = 1.0
PLAN_SILENCE_S = 0.335


def plan_walk(phase, **law_overrides):
    """The 1 s plan, silent from ``phase`` into the fourth cycle after the ramp (index 3)."""
    at_s = PLAN_PERIOD_S * (1 + 3 + phase)
    return walk(
        (at_s, PLAN_SILENCE_S), 1, period_s=PLAN_PERIOD_S, cycles=8, **PLAN, **law_overrides
    )


@pytest.mark.parametrize('phase', (0.2, 0.3))
def test_the_1s_plan_is_back_two_cycles_after_a_silence(phase):
    trace, cycles = plan_walk(phase)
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
    trace, cycles = plan_walk(0.2, saturation_min_gain=1.0)
    assert np.median(cycles['knee'][5:]) > 10.0, cycles


MPC = {'mode': 'mpc', 'use_biarticular': True, 'mpc_budget_s': 0.004}


def slow_mpc_walk(phase, **law_overrides):
    """Mode mpc, every solve 10 ms against its 4 ms budget, silent 335 ms from ``phase``
    into the third cycle after the ramp (index 2)."""

    def slow_host(k, t, gait, law):
        if k == 0:
            law.use_clock(SlowHost(0.010))

    at_s = PERIOD_S * (1 + 2 + phase)
    return walk((at_s, PLAN_SILENCE_S), 1, on_step=slow_host, **MPC, **law_overrides)


@pytest.mark.parametrize('phase', (0.0, 0.6))
def test_mpc_on_a_slow_host_comes_back_after_a_silence(phase):
    trace, cycles = slow_mpc_walk(phase)
    assert trace.loop['stalls'] == 1 and trace.loop['estop'] is None, trace.loop
    # From the third cycle after the silence's: 1.0-1.3 deg hip, 0.7-0.9 deg knee, as the
    # couple law walks (with the couple law at full gain: 4.6-6.6 deg hip, 11-20 deg knee).
    assert max(cycles['hip'][5:]) < 1.5 and max(cycles['knee'][5:]) < 1.5, cycles


def test_mpc_on_a_slow_host_at_full_gain_stays_off_its_orbit():
    # Why the back-off runs the couple law's saturation gain: the same silence with
    # saturation_min_gain 1.
    trace, cycles = slow_mpc_walk(0.6, saturation_min_gain=1.0)
    assert np.median(cycles['knee'][4:]) > 5.0, cycles
