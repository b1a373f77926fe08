"""The closed loop on the simulated leg tracks the paper's 2 s gait (offline harness)."""

import pytest
from conftest import CONFIG_DIR

from airgait_sim.harness import build, run_closed_loop

# Bounds a working couple controller meets on the shipped config with the default model
# mismatch, and a broken one cannot (checked below).  The paper reports ~0.2 s shift.
RMSE_MAX_DEG = 4.0
SHIFT_MAX_MS = 40.0


def _walk(period_s=2.0, cycles=4, seed=7, law=None, **overrides):
    built_law, plant, params = build(CONFIG_DIR, seed=seed, law_overrides=overrides)
    trace = run_closed_loop(
        law or built_law,
        plant,
        (cycles + 2) * period_s,
        period_s=period_s,
        control_rate_hz=params['rate_hz'],
    )
    return trace.metrics(), trace


def _tracks(metrics):
    return all(
        metrics[j]['rmse_deg'] <= RMSE_MAX_DEG
        and metrics[j]['time_shift_ms'] is not None
        and abs(metrics[j]['time_shift_ms']) <= SHIFT_MAX_MS
        for j in ('hip', 'knee')
    )


def test_shipped_controller_tracks_2s_gait():
    metrics, trace = _walk()
    assert _tracks(metrics), metrics
    # The steady part is really walking: the measured hip range covers the reference's.
    hip = trace.column('meas_hip_rad')[trace.t > 4.0]
    assert hip.max() - hip.min() > 0.5  # rad, reference range ~0.62 rad
    assert metrics['peak_pressure_pa'] <= 600000.0


def test_pure_paper_model_lags_like_the_paper():
    """No feedback, no lag compensation: the couple model alone, with a real time shift."""
    metrics, _ = _walk(
        kp_hip_nm_per_rad=0.0,
        kp_knee_nm_per_rad=0.0,
        kd_hip_nms_per_rad=0.0,
        kd_knee_nms_per_rad=0.0,
        regulator_tau_s=0.0,
        regulator_dead_time_s=0.0,
    )
    # It still walks (RMSE well below the ~10 deg of standing still) but lags by the
    # regulators' ~0.1 s, the order of the paper's 0.2 s.
    assert metrics['hip']['rmse_deg'] < 10.0
    assert 60.0 < metrics['hip']['time_shift_ms'] < 300.0
    assert not _tracks(metrics)


class _Reversed:
    """A broken controller: right pressures, wrong muscles (order reversed)."""

    def __init__(self, law):
        self.law = law

    def reset(self):
        self.law.reset()

    def command(self, dt, *args):
        out = self.law.command(dt, *args)
        return out._replace(pressures=tuple(reversed(out.pressures)))


class _Vented(_Reversed):
    """A broken controller that never pressurises anything."""

    def command(self, dt, *args):
        out = self.law.command(dt, *args)
        return out._replace(pressures=(0.0,) * 6)


@pytest.mark.parametrize('broken', [_Reversed, _Vented])
def test_bounds_fail_a_broken_controller(broken):
    law, _, _ = build(CONFIG_DIR, seed=7)
    metrics, _ = _walk(law=broken(law), cycles=2)
    assert not _tracks(metrics), metrics


def test_harness_is_deterministic_for_a_seed():
    a, ta = _walk(cycles=1, seed=3)
    b, tb = _walk(cycles=1, seed=3)
    assert (ta.data == tb.data).all()
    c, tc = _walk(cycles=1, seed=4)
    assert not (ta.data == tc.data).all()


def test_clamp_column_counts_pressures_at_a_limit_and_clipping_apart():
    """A narrowed fit clips the contraction often; the clamp count must not include it."""
    import dataclasses

    import numpy as np

    from airgait_control.model.couple_law import CoupleControlLaw

    law, plant, params = build(CONFIG_DIR, seed=3)
    narrow = dataclasses.replace(law.fit, contraction_range=(0.05, 0.15))
    law = CoupleControlLaw(law.dynamics, law.geometry, narrow, law.settings)
    trace = run_closed_loop(law, plant, 3.0, period_s=2.0, control_rate_hz=params['rate_hz'])
    p = np.column_stack([trace.column(f'p{i}_pa') for i in range(6)])
    lo, hi = law.settings.min_pressure_pa, law.settings.max_pressure_pa
    at_limit = np.sum((p <= lo) | (p >= hi), axis=1)
    # A clamped pressure sits at a limit of the range; a clipped contraction need not.
    assert np.all(trace.column('n_clamped') <= at_limit)
    assert np.mean(trace.column('n_contraction_clipped') > 0) > 0.5
    metrics = trace.metrics(settle_cycles=0.0)
    assert metrics['clipped_step_share'] > 0.5
    assert metrics['clamped_step_share'] < metrics['clipped_step_share']
