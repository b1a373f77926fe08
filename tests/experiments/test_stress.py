"""The figures `airgait stress` prints, on inputs with known answers (ROS-free)."""

import numpy as np
import pytest

from airgait_bringup.stress import (
    cpu_shares,
    missing_steps,
    rss_slope_mb_per_10min,
    status_events,
    tracking,
)


def test_rss_slope_leaves_out_the_warm_up():
    t = np.arange(0.0, 1800.0, 5.0)
    rss = 80.0 + 0.5 * t / 600.0  # 0.5 MB per 10 min
    rss[t < 60.0] = 40.0  # imports during the first minute
    assert rss_slope_mb_per_10min(t, rss) == pytest.approx(0.5)
    assert rss_slope_mb_per_10min(t[:5], rss[:5]) is None


def test_cpu_share_per_window():
    t = np.arange(0.0, 181.0, 1.0)
    cpu = 0.25 * t  # a quarter of a core
    shares = cpu_shares(t, cpu, window_s=60.0)
    assert len(shares) == 3 and shares == pytest.approx([25.0] * 3)


def test_missing_steps_from_step_numbers():
    assert missing_steps([5, 6, 7, 9, 12]) == 3
    assert missing_steps([3, 3, 4]) == 0
    assert missing_steps([]) == 0


def test_status_events_count_changes_into_a_kind():
    statuses = [
        'waiting for joint_states',
        'ok',
        'ok',
        'ok (joint_states predicted 12 ms)',
        'joint_states stale (52 ms)',
        'joint_states stale (60 ms)',
        'ok',
        'gait_reference stale (300 ms)',
        'ok',
        'ok (gait_reference carried 20 ms)',
        'ok (gait_reference carried 25 ms)',
    ]
    assert status_events(statuses) == {'stale_events': 2, 'bridged_gaps': 2}


def test_tracking_over_the_steady_walk():
    t = np.arange(0.0, 10.0, 0.005)
    data = np.zeros((t.size, 5))
    data[:, 0] = 100.0 + t
    data[:, 3] = np.where(t < 4.0, 1.0, np.radians(2.0))  # 2 deg once steady
    data[:, 4] = np.radians(1.0) * np.sin(2 * np.pi * t)
    m = tracking(data, period_s=2.0, ramp_s=2.0)
    assert m['hip']['peak_deg'] == pytest.approx(2.0) and m['hip']['rms_deg'] == pytest.approx(2.0)
    assert m['knee']['peak_deg'] == pytest.approx(1.0, abs=1e-3)
    assert m['knee']['rms_deg'] == pytest.approx(1.0 / np.sqrt(2.0), abs=5e-3)
