"""Per-cycle RMSE of a recording (``airgait_bringup.demo.cycle_rmse_deg``)."""

import math

import numpy as np
import pytest

from airgait_bringup.demo import cycle_rmse_deg


def test_each_cycle_gets_its_own_rmse():
    # 200 Hz, three 2 s cycles; the error is a sine of a different amplitude in each cycle
    # (RMSE of a full sine period: amplitude / sqrt 2), the knee's twice the hip's.
    period, rate = 2.0, 200.0
    t = 10.0 + np.arange(int(3 * period * rate)) / rate
    amplitude_deg = np.array([1.0, 5.0, 2.0])[((t - t[0]) // period).astype(int)]
    err = np.radians(amplitude_deg * np.sin(2.0 * math.pi * (t - t[0]) / period))
    reference = np.zeros((len(t), 2))
    measured = np.column_stack([err, 2.0 * err])
    out = cycle_rmse_deg(t, reference, measured, period)
    want = [a / math.sqrt(2.0) for a in (1.0, 5.0, 2.0)]
    assert out['hip'] == pytest.approx(want, rel=1e-9)
    assert out['knee'] == pytest.approx([2.0 * w for w in want], rel=1e-9)


def test_an_incomplete_last_cycle_is_left_out():
    t = np.arange(0.0, 5.0, 0.005)  # 2.5 cycles of 2 s
    zeros = np.zeros((len(t), 2))
    out = cycle_rmse_deg(t, zeros, zeros + np.radians(1.0), 2.0)
    assert out['hip'] == pytest.approx([1.0, 1.0]) and out['knee'] == pytest.approx([1.0, 1.0])
