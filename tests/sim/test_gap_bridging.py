"""How well the controller's gap bridges predict the simulated leg (the stated bounds)."""

import math

import numpy as np
import pytest
from conftest import CONFIG_DIR

from airgait_control.model.gaps import predict_angles
from airgait_sim.harness import build, run_closed_loop

PERIOD_S = 2.0
RAMP_S = 2.0


@pytest.fixture(scope='module')
def walk():
    law, plant, params = build(CONFIG_DIR, seed=1)
    trace = run_closed_loop(
        law,
        plant,
        RAMP_S + 3 * PERIOD_S,
        period_s=PERIOD_S,
        ramp_time_s=RAMP_S,
        control_rate_hz=params['rate_hz'],
        timing=None,
    )
    return trace


@pytest.mark.parametrize('gap_s', [0.02, 0.05])
def test_joint_prediction_bound_on_the_2s_walk(walk, gap_s):
    """joint_prediction_s: what a gap of ``gap_s`` costs, over every instant of the walk.

    The prediction (the leg keeps its tracking error) is checked against the plant's
    measured angles ``gap_s`` later, and against simply holding the last sample.  The
    harness runs lockstep (no live timing, whose delayed samples are the gaps themselves)
    with the shipped safety rules.
    """
    t = walk.t
    k = int(round(gap_s / (t[1] - t[0])))
    steady = t[:-k] > RAMP_S + PERIOD_S
    worst_pred, worst_hold = 0.0, 0.0
    for name in ('hip', 'knee'):
        ref = walk.column(f'ref_{name}_rad')
        meas = walk.column(f'meas_{name}_rad')
        pred = np.array(
            [
                predict_angles((meas[i], 0.0), (ref[i], 0.0), (ref[i + k], 0.0))[0]
                for i in range(len(t) - k)
            ]
        )
        worst_pred = max(worst_pred, np.abs(pred - meas[k:])[steady].max())
        worst_hold = max(worst_hold, np.abs(meas[:-k] - meas[k:])[steady].max())
    print(
        f'\n{gap_s * 1e3:.0f} ms gap: prediction error {math.degrees(worst_pred):.2f} deg, '
        f'holding the sample {math.degrees(worst_hold):.2f} deg'
    )
    # The bound stated in couple_controller's docs (README, model/gaps.py).
    # Measured 1.54 / 3.53 deg with the shipped safety rules (slew limit) in the loop.
    assert math.degrees(worst_pred) < {0.02: 2.0, 0.05: 4.0}[gap_s]
    assert worst_pred < 0.5 * worst_hold
