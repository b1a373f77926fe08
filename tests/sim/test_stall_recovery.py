"""The couple law after a command loss (harness, shipped rules and timing, 2 s cycle).

The controller falls silent 100-200 ms mid-walk (a stall of its process); the bridge holds,
then ramps the muscles towards safe; the law commands again on the next sample.  With the
feedback gain held fixed, the silence below ends in an e-stop on the hip's soft limit; the
shipped saturation gain (``model/saturation_gain.py``) brings the walk back.
"""

import numpy as np
import pytest
from conftest import CONFIG_DIR

from airgait_bringup.demo import cycle_rmse_deg
from airgait_sim.harness import build, run_closed_loop

PERIOD_S = 2.0
RAMP_S = 2.0
CYCLES = 7
# 1.75 cycles after the ramp, 150 ms: with the gain fixed, an e-stop (hip at -20 deg,
# seed 1); 2 cycles after the ramp, 200 ms: a knee orbit growing to 16-20 deg per cycle.
STALLS = {'150 ms at 7.5 s': (7.5, 0.15), '200 ms at 8.0 s': (8.0, 0.2)}


def walk(stall, seed, on_step=None, **law_overrides):
    at_s, length_s = stall
    law, plant, params = build(CONFIG_DIR, seed=seed, law_overrides=law_overrides)
    trace = run_closed_loop(
        law,
        plant,
        RAMP_S + CYCLES * PERIOD_S,
        period_s=PERIOD_S,
        ramp_time_s=RAMP_S,
        control_rate_hz=params['rate_hz'],
        timing_seed=0,
        stalls=[(at_s, at_s + length_s)],
        on_step=on_step,
    )
    d = trace.data
    keep = d[:, 0] - d[0, 0] >= RAMP_S
    return trace, cycle_rmse_deg(d[keep, 0], d[keep, 1:3], d[keep, 3:5], PERIOD_S)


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
