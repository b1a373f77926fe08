"""Each interlock of airgait_common.safety on its own (plain pytest, no ROS)."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from airgait_common.safety import (
    N_CHANNELS,
    CommandGuard,
    SampleTime,
    SensorInterlock,
    at_adc_rail,
    within_soft_limits,
)

MAX = 600000.0
OK = (100000.0, 200000.0, 300000.0, 400000.0, 500000.0, 50000.0)


def guard(**kw):
    args = {'max_pressure_pa': MAX, 'safe_pressure_pa': 0.0, 'watchdog_timeout_s': 0.05}
    args.update(kw)
    return CommandGuard(**args)


# -- construction -------------------------------------------------------------------------


def test_positional_api_used_by_sim_plant_still_works():
    g = CommandGuard(MAX, 1000.0, 0.05)
    assert g.max_pa == (MAX,) * 6 and g.safe_pa == 1000.0 and g.timeout_s == 0.05
    assert g.update(0.0) == (1000.0,) * 6


@pytest.mark.parametrize(
    ('kw', 'word'),
    [
        ({'max_pressure_pa': (MAX,) * 5}, 'max_pressure_pa'),
        ({'max_pressure_pa': float('nan')}, 'max_pressure_pa'),
        ({'max_pressure_pa': -1.0}, 'max_pressure_pa'),
        ({'safe_pressure_pa': MAX + 1.0}, 'safe_pressure_pa'),
        ({'safe_pressure_pa': -1.0}, 'safe_pressure_pa'),
        ({'watchdog_timeout_s': 0.0}, 'watchdog_timeout_s'),
        ({'watchdog_timeout_s': float('inf')}, 'watchdog_timeout_s'),
        ({'max_slew_pa_per_s': -5.0}, 'max_slew_pa_per_s'),
        ({'max_step_dt_s': 0.0}, 'max_step_dt_s'),
        ({'min_pressure_pa': -1.0}, 'min_pressure_pa'),
    ],
)
def test_bad_construction_names_the_argument(kw, word):
    with pytest.raises(ValueError, match=word):
        guard(**kw)


# -- drop and keep the last safe set-point --------------------------------------------------


@pytest.mark.parametrize(
    ('bad', 'why'),
    [
        ((1.0,) * 5, '5 values'),
        ((1.0,) * 7, '7 values'),
        ((), '0 values'),
        ((1.0, 2.0, float('nan'), 4.0, 5.0, 6.0), 'non-finite'),
        ((1.0, 2.0, 3.0, float('inf'), 5.0, 6.0), 'non-finite'),
        ((1.0, 2.0, 3.0, 4.0, 5.0, -float('inf')), 'non-finite'),
        (None, 'not a sequence'),
        (42.0, 'not a sequence'),
        ('abcdef', 'not a sequence'),
        (('1e5',) * 6, 'not a sequence'),
        ((True,) * 6, 'not a sequence'),
        ((1.0, 2.0, 3.0, 4.0, 5.0, None), 'not a sequence'),
    ],
)
def test_bad_command_is_dropped_counted_and_last_safe_setpoint_kept(bad, why):
    g = guard()
    assert g.accept(OK, 0.0) is None
    assert g.update(0.001) == OK
    problem = g.accept(bad, 0.002)
    assert problem is not None and why in problem
    assert g.dropped == 1 and g.accepted == 1 and g.last_problem == problem
    # The last safe command stays in force (the watchdog still counts from it).
    assert g.update(0.003) == OK
    assert g.update(0.0 + 0.05) == OK
    assert g.update(0.0 + 0.0501) == (0.0,) * 6


def test_numpy_arrays_are_accepted():
    import numpy as np

    g = guard()
    assert g.accept(np.array(OK), 0.0) is None
    assert g.update(0.0) == OK


# -- clamp ----------------------------------------------------------------------------------


def test_clamp_to_zero_and_max_per_muscle_and_count():
    g = guard(max_pressure_pa=(1e5, 2e5, 3e5, 4e5, 5e5, 6e5))
    cmd = (-5.0, 2.5e5, 1e9, 4e5, -1e9, 6e5)
    assert g.accept(cmd, 0.0) is None
    assert g.update(0.0) == (0.0, 2e5, 3e5, 4e5, 0.0, 6e5)
    assert g.clamped == 1
    assert g.last_clamped == (True, True, True, False, True, False)
    assert g.accept(OK[:3] + (1e5, 1e5, 1e5), 0.001) is None
    assert g.clamped == 1 and g.last_clamped == (False, False, False, False, False, False)


def test_values_at_the_bounds_are_not_clamped():
    g = guard()
    assert g.accept((0.0, MAX, 0.0, MAX, 0.0, MAX), 0.0) is None
    assert g.clamped == 0


# -- slew -------------------------------------------------------------------------------------


def test_slew_limits_rise_exactly_and_vent_is_immediate():
    g = guard(max_slew_pa_per_s=1.0e6, watchdog_timeout_s=0.5)
    g.update(0.0)
    assert g.accept((MAX,) * 6, 0.0) is None
    # 1 MPa/s: 1000 Pa per ms.
    assert g.update(0.001) == pytest.approx((1000.0,) * 6)
    assert g.update(0.011) == pytest.approx((11000.0,) * 6)
    t = 0.011
    while t < 0.8:
        t += 0.001
        g.accept((MAX,) * 6, t)
        out = g.update(t)
    assert out == (MAX,) * 6
    # Fall is rate limited as well (a command, not a vent).
    g.accept((0.0,) * 6, t)
    assert g.update(t + 0.001) == pytest.approx((MAX - 1000.0,) * 6)
    # E-stop vents in one step whatever the slew limit.
    g.accept((MAX,) * 6, t + 0.002)
    g.update(t + 0.002)
    g.latch_estop('test')
    assert g.update(t + 0.003) == (0.0,) * 6


def test_a_command_taken_before_the_first_update_ramps_from_vented():
    # The commander already publishing when the bridge starts its I/O: the first update
    # has no time to credit, so nothing moves yet, and the ramp starts from the vent.
    g = guard(max_slew_pa_per_s=1.0e6, watchdog_timeout_s=0.5)
    assert g.accept((MAX,) * 6, 0.0) is None
    assert g.update(0.0) == (0.0,) * 6
    assert g.slew_limited and not g.vented
    assert g.update(0.001) == pytest.approx((1000.0,) * 6)
    # Without a slew limit the command is the set-point at once.
    g = guard(watchdog_timeout_s=0.5)
    g.accept(OK, 0.0)
    assert g.update(0.0) == OK


def test_slew_credit_is_capped_after_a_stalled_loop():
    g = guard(max_slew_pa_per_s=1.0e6, watchdog_timeout_s=1.0, max_step_dt_s=0.002)
    g.update(0.0)
    g.accept((MAX,) * 6, 0.0)
    # The loop stalled 300 ms: still at most 2 ms worth of ramp.
    assert g.update(0.3) == pytest.approx((2000.0,) * 6)


# -- watchdog ------------------------------------------------------------------------------


def test_watchdog_vents_after_timeout_and_counts_one_trip():
    g = guard(watchdog_timeout_s=0.05)
    assert g.update(0.0) == (0.0,) * 6 and g.vented  # no command yet
    g.accept(OK, 1.0)
    assert g.update(1.0) == OK and not g.vented
    assert g.update(1.0499) == OK  # just inside the timeout: still on
    assert g.update(1.0501) == (0.0,) * 6 and g.vented
    assert g.update(1.2) == (0.0,) * 6
    assert g.watchdog_trips == 1
    g.accept(OK, 1.3)  # commands resume
    assert g.update(1.3) == OK and g.watchdog_trips == 1


# -- command loss: hold, then a bounded ramp to safe ------------------------------------------

RAMP = 2.0e6  # Pa/s


def test_loss_holds_for_the_watchdog_time_then_ramps_down_by_time():
    g = guard(loss_ramp_pa_per_s=RAMP)
    g.accept(OK, 1.0)
    assert g.update(1.0) == OK
    assert g.update(1.0499) == OK and not g.ramping  # held to the watchdog time
    # 30 ms after the expiry at 1.05 s: every muscle 60 kPa lower (never below safe).
    expect = tuple(max(0.0, p - RAMP * 0.03) for p in OK)
    assert g.update(1.08) == pytest.approx(expect) and g.ramping and not g.vented
    assert g.watchdog_trips == 1
    # However late the next update comes, the ramp is where the clock says it is, and
    # the highest set-point (500 kPa) is safe 0.25 s after the expiry.
    assert g.update(1.05 + 0.2499)[4] == pytest.approx(500000.0 - RAMP * 0.2499)
    assert g.update(1.05 + 0.25) == (0.0,) * 6 and g.vented and not g.ramping
    assert g.update(2.0) == (0.0,) * 6 and g.watchdog_trips == 1


def test_commands_resuming_mid_ramp_take_over_from_the_ramp_slew_limited():
    g = guard(loss_ramp_pa_per_s=RAMP, max_slew_pa_per_s=5.0e6)
    g.update(0.0)
    t = 0.0
    for _ in range(120):  # commands every 1 ms: up to OK at 5 MPa/s (500 kPa in 100 ms)
        t += 0.001
        g.accept(OK, t)
        g.update(t)
    assert g.setpoints == pytest.approx(OK)
    g.update(t + 0.1)  # 50 ms into the ramp: -100 kPa
    ramped = g.setpoints
    assert ramped[2] == pytest.approx(200000.0)
    g.accept(OK, t + 0.1)
    out = g.update(t + 0.102)  # slew: at most +10 kPa in 2 ms
    assert out[2] == pytest.approx(210000.0) and not g.ramping and not g.vented
    assert g.watchdog_trips == 1
    g.update(t + 0.2)  # a fresh loss counts again
    g.update(t + 0.3)
    assert g.watchdog_trips == 2


def test_estop_during_the_ramp_vents_at_once():
    g = guard(loss_ramp_pa_per_s=RAMP)
    g.accept(OK, 0.0)
    g.update(0.0)
    assert g.update(0.06) != (0.0,) * 6
    g.latch_estop('test')
    assert g.update(0.061) == (0.0,) * 6 and not g.ramping


def test_without_a_ramp_loss_vents_at_once():
    g = guard(loss_ramp_pa_per_s=0.0)
    g.accept(OK, 0.0)
    assert g.update(0.0501) == (0.0,) * 6 and not g.ramping


@pytest.mark.parametrize('bad', [-1.0, float('nan'), float('inf')])
def test_bad_loss_ramp_is_refused(bad):
    with pytest.raises(ValueError, match='loss_ramp_pa_per_s'):
        guard(loss_ramp_pa_per_s=bad)


def test_watchdog_vents_to_the_safe_pressure():
    g = guard(safe_pressure_pa=20000.0)
    g.accept(OK, 0.0)
    assert g.update(0.2) == (20000.0,) * 6


def test_dropped_commands_do_not_feed_the_watchdog():
    g = guard()
    g.accept(OK, 0.0)
    for k in range(1, 100):
        g.accept((float('nan'),) * 6, k * 0.001)
    assert g.update(0.0999) == (0.0,) * 6


def test_disarm_needs_a_new_command():
    g = guard()
    g.accept(OK, 0.0)
    g.update(0.0)
    g.disarm()
    assert g.update(0.001) == (0.0,) * 6
    g.accept(OK, 0.002)
    assert g.update(0.002) == OK


# -- e-stop --------------------------------------------------------------------------------


def test_estop_latches_drops_everything_and_keeps_first_reason():
    g = guard()
    g.accept(OK, 0.0)
    g.update(0.0)
    g.latch_estop('hip angle 70.0 deg outside soft limits')
    g.latch_estop('second reason')
    assert g.estop_reason == 'hip angle 70.0 deg outside soft limits'
    for k in range(1, 50):
        assert 'emergency stop' in g.accept(OK, k * 0.001)
        assert g.update(k * 0.001) == (0.0,) * 6
    assert g.dropped == 49
    g.reset_estop()
    assert g.estop_reason is None
    # Nothing moves after a reset until a new command arrives.
    assert g.update(0.06) == (0.0,) * 6
    g.accept(OK, 0.061)
    assert g.update(0.061) == OK


def test_reject_counts_an_outside_reason():
    g = guard()
    assert g.reject('not active') == 'not active'
    assert g.dropped == 1 and g.last_problem == 'not active'


# -- the stamp rules: a command must come from a fresh sample ------------------------------


def at(t_s, stamp_s=None):
    """A sample taken at ``t_s`` on the guard's clock (stamped ``stamp_s``, default the same)."""
    return SampleTime(t_s, t_s if stamp_s is None else stamp_s)


def test_a_fresh_command_is_taken_and_its_age_limit_is_inclusive():
    g = guard(max_command_age_s=0.1)
    assert g.accept(OK, 1.0, at(1.0 - 0.1)) is None  # exactly at the limit: taken
    assert g.update(1.0) == OK and g.stale == 0


@pytest.mark.parametrize(
    ('sample', 'words'),
    [
        (at(1.0 - 0.1001), 'stale command: its sample is 100 ms old (limit 100 ms)'),
        (at(0.0), 'stale command: its sample is 1000 ms old'),  # an unstamped message
        (at(1.0 + 0.0015), 'stamped 1.5 ms in the future'),
        (at(float('nan')), 'not a finite time'),
        (at(0.99, float('inf')), 'not a finite time'),
    ],
)
def test_a_command_from_a_stale_future_or_nonsense_sample_is_refused(sample, words):
    g = guard(max_command_age_s=0.1)
    problem = g.accept(OK, 1.0, sample)
    assert problem is not None and words in problem
    assert (g.stale, g.dropped, g.accepted) == (1, 1, 0)
    assert g.update(1.0) == (0.0,) * 6 and g.vented  # nothing taken: still vented


def test_order_is_by_stamp_so_conversion_jitter_cannot_reorder():
    g = guard()
    assert g.accept(OK, 1.000, at(0.999, 50.0)) is None
    # The controller bridging a joint_states gap repeats the last sample's stamp; its
    # conversion to the guard's clock came out 3 ms earlier (a late clock reading).
    assert g.accept(OK, 1.005, at(0.996, 50.0)) is None
    problem = g.accept((MAX,) * 6, 1.010, at(0.990, 49.991))
    assert 'out of order' in problem and 'stamped 9.0 ms before' in problem
    assert g.stale == 1 and g.update(1.010) == OK


def test_a_stamping_clock_stepped_back_starts_the_order_anew():
    g = guard(max_command_age_s=0.1)
    assert g.accept(OK, 1.000, at(0.999, 1000.0)) is None
    # The system clock stepped back by an hour: the stamp is far older than any command
    # may be, but the sample is fresh by its age.  Taken, and the order follows it.
    assert g.accept(OK, 1.005, at(1.004, 1000.005 - 3600.0)) is None
    assert g.accept(OK, 1.010, at(1.009, 1000.0 - 3600.0)) is not None  # now out of order


def test_after_command_loss_only_a_sample_after_the_expiry_commands():
    g = guard(watchdog_timeout_s=0.05, loss_ramp_pa_per_s=2.0e6)
    assert g.accept(OK, 1.0, at(0.999)) is None
    g.update(1.0)
    g.update(1.06)
    assert g.watchdog_trips == 1 and g.ramping
    # Computed 40 ms ago from a sample taken before the expiry at 1.05 s, delivered late:
    # young enough for the age limit, but from before the loss.
    problem = g.accept((MAX,) * 6, 1.07, at(1.03))
    assert 'before the command loss' in problem and '20.0 ms' in problem
    ramp = g.update(1.07)
    assert all(p < q for p, q in zip(ramp, OK, strict=True))  # still falling
    # A command from a sample taken after the expiry takes over.
    assert g.accept(OK, 1.08, at(1.075)) is None
    assert g.update(1.08) != ramp and not g.ramping
    assert g.watchdog_trips == 1


def test_a_loss_seen_first_by_a_late_command_counts_one_trip():
    g = guard(watchdog_timeout_s=0.05)
    assert g.accept(OK, 1.0, at(0.999)) is None
    g.update(1.0)
    # No update ran through the loss: the late command sees it first, then a fresh one.
    assert 'before the command loss' in g.accept(OK, 1.07, at(1.03))
    assert g.accept(OK, 1.071, at(1.07)) is None
    assert g.update(1.071) == OK
    assert g.watchdog_trips == 1 and g.stale == 1


def test_before_the_watchdog_expires_a_late_command_is_still_taken():
    g = guard(watchdog_timeout_s=0.05)
    assert g.accept(OK, 1.0, at(0.999)) is None
    assert g.accept(OK, 1.045, at(1.001)) is None  # 44 ms old, the watchdog not yet expired
    assert g.stale == 0


def test_after_an_estop_reset_only_a_sample_from_after_it_commands():
    g = guard()
    assert g.accept(OK, 1.0, at(0.999)) is None
    g.update(1.0)
    g.latch_estop('soft limit')
    g.update(1.2)
    g.reset_estop()  # the reset checked the reading of the update at 1.2 s
    problem = g.accept(OK, 1.205, at(1.19))
    assert 'e-stop reset' in problem
    assert g.accept(OK, 1.206, at(1.201)) is None
    assert g.update(1.206) == OK


def test_refused_commands_do_not_feed_the_watchdog_or_the_order():
    g = guard(watchdog_timeout_s=0.05)
    assert g.accept(OK, 1.0, at(0.999)) is None
    assert g.accept(OK, 1.03, at(1.03 + 0.01)) is not None  # future: refused
    # The refused future stamp did not become the order's reference.
    assert g.accept(OK, 1.035, at(1.034)) is None
    assert g.accept(OK, 1.09, at(0.5)) is not None  # stale: refused
    g.update(1.09)
    assert g.watchdog_trips == 1  # the last taken was at 1.035 s


@pytest.mark.parametrize('bad', [0.0, -0.1, float('nan'), float('inf')])
def test_bad_command_age_limit_is_refused(bad):
    with pytest.raises(ValueError, match='max_command_age_s'):
        guard(max_command_age_s=bad)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.one_of(
                st.lists(
                    st.one_of(
                        st.floats(allow_nan=True, allow_infinity=True),
                        st.integers(-(10**12), 10**12),
                    ),
                    min_size=0,
                    max_size=8,
                ),
                st.none(),
                st.text(max_size=6),
            ),
            st.floats(0.0, 0.2),
        ),
        max_size=40,
    ),
    st.booleans(),
)
def test_whatever_is_offered_setpoints_stay_finite_and_in_bounds(steps, slew):
    g = guard(max_slew_pa_per_s=2.0e6 if slew else None)
    t = 0.0
    for cmd, dt in steps:
        t += dt
        g.accept(cmd, t)
        out = g.update(t)
        assert len(out) == N_CHANNELS
        assert all(math.isfinite(v) and 0.0 <= v <= MAX for v in out)


# -- readings ------------------------------------------------------------------------------


def test_soft_limits():
    limits = (-0.35, 1.05, -0.09, 1.75)
    assert within_soft_limits(0.0, 0.5, limits) is None
    assert within_soft_limits(-0.35, 1.75, limits) is None
    assert 'hip' in within_soft_limits(1.06, 0.5, limits)
    assert 'hip' in within_soft_limits(-0.36, 0.5, limits)
    assert 'knee' in within_soft_limits(0.0, 1.76, limits)
    assert 'knee' in within_soft_limits(0.0, -0.1, limits)
    assert 'non-finite' in within_soft_limits(float('nan'), 0.0, limits)


def test_adc_rails_mean_open_wire():
    assert at_adc_rail((2.5, 2.5), 0.05, 4.95) is None
    assert at_adc_rail((0.051, 4.949), 0.05, 4.95) is None
    assert 'hip' in at_adc_rail((0.05, 2.5), 0.05, 4.95)
    assert 'open wire' in at_adc_rail((0.0, 2.5), 0.05, 4.95)
    assert 'knee' in at_adc_rail((2.5, 5.0), 0.05, 4.95)
    assert 'not finite' in at_adc_rail((2.5, float('nan')), 0.05, 4.95)


def test_sensor_interlock_checks_rails_before_angles():
    s = SensorInterlock((-0.35, 1.05, -0.09, 1.75), 0.05, 4.95)
    assert s.check((2.5, 2.5), (0.0, 0.0)) is None
    assert 'ADC rail' in s.check((0.0, 2.5), (0.0, 0.0))
    assert 'soft limits' in s.check((2.5, 2.5), (1.2, 0.0))


@pytest.mark.parametrize(
    'limits',
    [(0.5, 0.1, 0.0, 1.0), (0.0, 1.0, 1.0, 1.0), (0.0, 1.0, 0.0, float('nan')), (0.0, 1.0, 0.0)],
)
def test_sensor_interlock_refuses_bad_limits(limits):
    with pytest.raises(ValueError, match='soft limits'):
        SensorInterlock(limits, 0.05, 4.95)


def test_sensor_interlock_refuses_bad_rails():
    with pytest.raises(ValueError, match='rails'):
        SensorInterlock((0.0, 1.0, 0.0, 1.0), 4.95, 0.05)
