"""What the console shows, aggregated from messages (no ROS, no browser)."""

import math

import numpy as np
import pytest

from airgait_bringup.console.live import CONTROLLER_STALE_S, LiveState, RegulatorEstimate
from airgait_bringup.console.nodes.console import dumps
from airgait_common.errors import InputError


class Clock:
    def __init__(self, t=1000.0):
        self.t = t

    def __call__(self):
        return self.t


def _walk(state, clock, t0, t1, period, lag_s, amp=(0.4, 0.6), rate_hz=200.0):
    """Feed sine references and the same sines ``lag_s`` late as the measurement."""
    w = 2.0 * math.pi / period
    for t in np.arange(t0, t1, 1.0 / rate_hz):
        ref = (amp[0] * math.sin(w * t), amp[1] * math.sin(w * t + 1.0))
        meas = (amp[0] * math.sin(w * (t - lag_s)), amp[1] * math.sin(w * (t - lag_s) + 1.0))
        clock.t = t
        state.on_controller_state(t, ref, meas, [1e5] * 6, True, 'couple', 'ok')
        state.on_reference(period, (t / period) % 1.0)


def test_running_metrics_against_the_analytic_values():
    clock = Clock()
    state = LiveState(history_s=20.0, metrics_cycles=3.0, clock=clock)
    period, lag = 2.0, 0.025
    _walk(state, clock, 0.0, 10.0, period, lag)
    m = state.update_metrics()
    assert m['status'] == 'ok' and m['window_s'] == pytest.approx(6.0)
    # sin(wt) - sin(w(t - d)) has RMS sqrt(2) A |sin(w d / 2)|.
    w = 2.0 * math.pi / period
    for joint, amp in (('hip', 0.4), ('knee', 0.6)):
        expected = math.degrees(math.sqrt(2.0) * amp * abs(math.sin(w * lag / 2.0)))
        assert m[joint]['rmse_deg'] == pytest.approx(expected, rel=0.02)
        assert m[joint]['time_shift_ms'] == pytest.approx(lag * 1e3, abs=1.0)


def test_metrics_cover_only_the_last_cycles():
    clock = Clock()
    state = LiveState(history_s=30.0, metrics_cycles=2.0, clock=clock)
    _walk(state, clock, 0.0, 10.0, 1.0, 0.10)  # badly lagging first
    _walk(state, clock, 10.0, 13.0, 1.0, 0.0)  # then perfect for 3 cycles
    m = state.update_metrics()
    assert m['hip']['rmse_deg'] < 1e-9 and m['knee']['rmse_deg'] < 1e-9


def test_metrics_wait_for_enough_cycles():
    clock = Clock()
    state = LiveState(metrics_cycles=3.0, clock=clock)
    assert 'waiting' in state.update_metrics()['status']
    _walk(state, clock, 0.0, 2.0, 2.0, 0.0)
    assert state.update_metrics()['status'].startswith('collecting')


def test_frames_carry_each_sample_once_and_the_history_is_bounded():
    clock = Clock()
    state = LiveState(history_s=2.0, clock=clock)
    _walk(state, clock, 0.0, 1.0, 2.0, 0.0)
    first = state.frame()
    assert len(first['samples']) == 200
    assert state.frame()['samples'] == []
    _walk(state, clock, 1.0, 1.5, 2.0, 0.0)
    assert len(state.frame()['samples']) == 100
    _walk(state, clock, 1.5, 5.0, 2.0, 0.0)
    full = state.frame(full=True)
    ts = [s[0] for s in full['samples']]
    assert ts[-1] - ts[0] <= 2.0 and len(ts) == pytest.approx(400, abs=2)
    assert full['latest_sample_s'] == ts[-1]


def test_bad_and_out_of_order_samples_are_counted_not_kept():
    clock = Clock()
    state = LiveState(clock=clock)
    state.on_controller_state(1.0, (0.0, 0.0), (0.0, 0.0), [0.0] * 6, True, 'couple', 'ok')
    state.on_controller_state(2.0, (math.nan, 0.0), (0.0, 0.0), [0.0] * 6, True, 'c', 'ok')
    state.on_controller_state(0.5, (0.0, 0.0), (0.0, 0.0), [0.0] * 6, True, 'c', 'ok')
    state.on_controller_state(3.0, (0.0,), (0.0, 0.0), [0.0] * 6, True, 'c', 'ok')
    assert state.rejected == 3
    assert len(state.frame(full=True)['samples']) == 1


def test_a_silent_controller_is_reported_as_not_commanding():
    clock = Clock(10.0)
    state = LiveState(clock=clock)
    state.on_controller_state(10.0, (0.0, 0.0), (0.0, 0.0), [0.0] * 6, True, 'couple', 'ok')
    assert state.frame()['controller']['commanding'] is True
    clock.t += CONTROLLER_STALE_S + 0.2
    c = state.frame()['controller']
    assert c['commanding'] is False and 'no controller_state' in c['status']


def test_the_feedback_gain_is_shown_and_a_non_finite_one_is_unknown():
    state = LiveState(clock=Clock())
    args = ((0.0, 0.0), (0.0, 0.0), [0.0] * 6, True, 'couple', 'ok', [False] * 6)
    state.on_controller_state(1.0, *args, 0.42)
    assert state.frame()['controller']['feedback_gain'] == 0.42
    state.on_controller_state(2.0, *args, math.nan)
    assert state.frame()['controller']['feedback_gain'] is None


def test_bridge_diagnostics_are_filtered_by_name_and_go_stale():
    clock = Clock()
    state = LiveState(bridge_name='/sim_plant:', clock=clock)
    state.on_diagnostics('/other: thing', 0, 'fine', {})
    assert state.frame()['bridge'] is None
    state.on_diagnostics(
        '/sim_plant: simulated leg', 2, 'EMERGENCY STOP latched', {'estop': 'latched'}
    )
    bridge = state.frame()['bridge']
    assert bridge['level'] == 2 and bridge['values']['estop'] == 'latched'
    assert not bridge['stale']
    clock.t += 5.0
    assert state.frame()['bridge']['stale']


def test_regulator_estimate_is_the_dead_time_and_lag_step_response():
    reg = RegulatorEstimate(tau_s=0.1, dead_time_s=0.02)
    reg.command(0.0, [0.0] * 6)
    reg.command(0.001, [4e5] * 6)  # a step sent at 1 ms, held
    for (t,) in zip(np.arange(0.002, 0.5, 0.005), strict=False):
        reg.advance(t)
        expected = 0.0 if t < 0.021 else 4e5 * (1.0 - math.exp(-(t - 0.021) / 0.1))
        assert reg.pressures_pa[0] == pytest.approx(expected, abs=1.0), t
    reg.vent(0.5)
    reg.advance(0.52 + 0.3)
    assert reg.pressures_pa[0] == pytest.approx(
        4e5 * (1.0 - math.exp(-(0.52 - 0.021) / 0.1)) * math.exp(-0.3 / 0.1), rel=1e-6
    )


def test_regulator_estimate_vents_while_the_bridge_latches_its_estop():
    clock = Clock(0.0)
    state = LiveState(regulator=RegulatorEstimate(0.1, 0.0), bridge_name='/b:', clock=clock)
    for t in np.arange(0.0, 1.0, 0.005):
        state.on_controller_state(t, (0.0, 0.0), (0.0, 0.0), [3e5] * 6, True, 'couple', 'ok')
    assert state.frame()['pressure_estimate_pa'][0] == pytest.approx(3e5, rel=1e-3)
    state.on_diagnostics('/b: leg', 2, 'latched', {'estop': 'latched'})
    for t in np.arange(1.0, 2.0, 0.005):
        state.on_controller_state(t, (0.0, 0.0), (0.0, 0.0), [3e5] * 6, True, 'couple', 'ok')
    frame = state.frame()
    assert frame['pressure_command_pa'][0] == 3e5  # what the controller still asks
    assert frame['pressure_estimate_pa'][0] < 3e5 * math.exp(-9.0)  # what the leg gets


@pytest.mark.parametrize(
    ('tau', 'dead'), [(0.0, 0.0), (-1.0, 0.0), (0.1, -0.01), (math.nan, 0.0), (0.1, math.inf)]
)
def test_regulator_estimate_rejects_bad_models(tau, dead):
    with pytest.raises(InputError):
        RegulatorEstimate(tau, dead)


def test_frames_are_valid_json_without_nan():
    import json

    text = dumps({'a': math.nan, 'b': [1.0, math.inf, {'c': -math.inf}], 'd': 'x'})
    assert json.loads(text) == {'a': None, 'b': [1.0, None, {'c': None}], 'd': 'x'}
