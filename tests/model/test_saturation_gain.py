"""The feedback gain scheduled on slew saturation, against hand-computed values."""

import math
import os

import pytest
from conftest import CONFIG_DIR

from airgait_common.errors import ConfigError, InputError
from airgait_control.model.couple_law import CoupleControlLaw, LawSettings
from airgait_control.model.inputs import Measured, Reference
from airgait_control.model.params import load_model
from airgait_control.model.saturation_gain import MAX_STEP_EXCESS, SaturationGain, slew_excess

DT = 0.005
STEP_PA = 25_000.0  # 5 MPa/s over 5 ms
BASE = (1.0e5,) * 6


def asked(excess_steps, muscle=2):
    """A command whose worst muscle asks ``excess_steps`` steps' worth beyond the limit."""
    out = list(BASE)
    out[muscle] = BASE[muscle] - (1.0 + excess_steps) * STEP_PA
    return out


def test_slew_excess_by_hand():
    # Muscle 2 asks 3 steps' worth beyond the limit; the feed-forward alone would ask 1.5
    # beyond it: the feedback's own share is the other 1.5.
    feedforward = list(BASE)
    feedforward[2] = BASE[2] - 2.5 * STEP_PA
    assert slew_excess(asked(3.0), feedforward, BASE, STEP_PA) == pytest.approx((3.0, 1.5))
    # The feed-forward asking more than the command: nothing is the feedback's.
    feedforward[2] = BASE[2] - 6.0 * STEP_PA
    assert slew_excess(asked(3.0), feedforward, BASE, STEP_PA) == pytest.approx((3.0, 0.0))
    # A feed-forward within the limit: the feedback's share is the whole excess.
    assert slew_excess(asked(3.0), BASE, BASE, STEP_PA) == pytest.approx((3.0, 3.0))
    within = list(BASE)
    within[0] += STEP_PA  # exactly one step: passed whole by the limiter
    assert slew_excess(within, BASE, BASE, STEP_PA) == (0.0, 0.0)
    assert slew_excess(asked(1000.0), BASE, BASE, STEP_PA) == (MAX_STEP_EXCESS,) * 2
    assert slew_excess(asked(3.0), BASE, None, STEP_PA) == (0.0, 0.0)  # nothing sent yet
    assert slew_excess(asked(3.0), BASE, BASE, 0.0) == (0.0, 0.0)  # no limit


def test_off_keeps_full_gain():
    gain = SaturationGain(min_gain=1.0)
    assert not gain.active
    for _ in range(100):
        assert gain.update(4.0, 4.0, DT) == 1.0
    assert gain.saturation == 0.0


def test_saturation_filter_and_gain_fall():
    gain = SaturationGain(min_gain=0.3, threshold=0.0, sensitivity=1.0, filter_s=0.1)
    a = DT / (0.1 + DT)
    g = gain.update(3.0, 2.0, DT)
    assert gain.saturation == pytest.approx(a * 2.0, rel=1e-12)  # the feedback's share
    assert gain.total_saturation == pytest.approx(a * 3.0, rel=1e-12)
    assert g == pytest.approx(1.0 / (1.0 + a * 2.0), rel=1e-12)  # falls at once
    # A second step at the same excess: the filter moves on, the gain falls with it.
    s2 = a * 2.0 + a * (2.0 - a * 2.0)
    assert gain.update(3.0, 2.0, DT) == pytest.approx(1.0 / (1.0 + s2))


def test_the_gaits_own_saturation_leaves_the_gain():
    # The feed-forward asks it all: the gain stays at 1 however hard the limit is hit.
    gain = SaturationGain(min_gain=0.3, threshold=0.0, sensitivity=1.0)
    for _ in range(100):
        assert gain.update(MAX_STEP_EXCESS, 0.0, DT) == 1.0
    assert gain.total_saturation > 4.0


def shipped_like(max_hold_s):
    """The shipped settings of couple_controller.yaml, with ``max_hold_s`` (s)."""
    return SaturationGain(
        min_gain=0.3,
        threshold=1.0,
        sensitivity=2.0,
        filter_s=0.1,
        recovery_s=0.5,
        max_hold_s=max_hold_s,
    )


def test_threshold_floor_cap_and_recovery():
    gain = shipped_like(max_hold_s=10.0)
    # One enormous jump counts as MAX_STEP_EXCESS steps' worth.
    gain.update(1000.0, 1000.0, DT)
    assert gain.saturation == pytest.approx(DT / (0.1 + DT) * MAX_STEP_EXCESS)
    assert gain.gain == 1.0  # 0.24 < threshold 1
    for _ in range(400):  # 2 s at the cap: saturation 5, 1 / (1 + 2 * 4) < 0.3
        gain.update(MAX_STEP_EXCESS, MAX_STEP_EXCESS, DT)
    assert gain.saturation == pytest.approx(MAX_STEP_EXCESS, rel=1e-6)
    assert gain.gain == pytest.approx(0.3)
    # The limit no longer hit: the saturation decays with filter_s, the gain rises back
    # with recovery_s towards its target (1 once the saturation is under the threshold).
    s, g = gain.saturation, gain.gain
    a, b = DT / (0.1 + DT), DT / (0.5 + DT)
    for _ in range(300):
        s += a * (0.0 - s)
        target = max(0.3, 1.0 / (1.0 + 2.0 * max(s - 1.0, 0.0)))
        g = target if target < g else g + b * (target - g)
        assert gain.update(0.0, 0.0, DT) == pytest.approx(g, rel=1e-12)
    assert gain.gain > 0.95
    gain.reset()
    assert (gain.gain, gain.saturation, gain.total_saturation) == (1.0, 0.0, 0.0)


def test_a_lasting_saturation_releases_the_gain():
    # The gait's own demand: saturated for longer than max_hold_s.  The gain goes back to
    # 1 (over recovery_s) and stays there while the saturation lasts; once it has ended,
    # a new saturation lowers the gain again.
    gain = shipped_like(max_hold_s=1.0)
    over_s = 0.0
    lowest_before_release = 1.0
    for _ in range(400):  # 2 s at the cap
        gain.update(MAX_STEP_EXCESS, MAX_STEP_EXCESS, DT)
        if gain.total_saturation > 1.0:
            over_s += DT
        if not gain.released:
            lowest_before_release = min(lowest_before_release, gain.gain)
            assert over_s <= 1.0 + 1e-9
    assert lowest_before_release == pytest.approx(0.3)
    assert gain.released
    # Released at over_s > 1 s; 2 s in, the gain has risen for about 1 s with 0.5 s.
    assert 0.85 < gain.gain < 1.0
    for _ in range(100):
        gain.update(MAX_STEP_EXCESS, MAX_STEP_EXCESS, DT)
    assert gain.released and gain.gain > 0.95
    for _ in range(200):  # the limit no longer hit: saturation decays under the threshold
        gain.update(0.0, 0.0, DT)
    assert not gain.released and gain.total_saturation < 1.0
    for _ in range(100):
        gain.update(MAX_STEP_EXCESS, MAX_STEP_EXCESS, DT)
    assert gain.gain == pytest.approx(0.3)


@pytest.mark.parametrize(
    'kwargs, match',
    [
        ({'min_gain': 0.0}, 'min_gain'),
        ({'min_gain': 1.5}, 'min_gain'),
        ({'min_gain': math.nan}, 'min_gain'),
        ({'threshold': -1.0}, 'threshold'),
        ({'sensitivity': math.inf}, 'sensitivity'),
        ({'filter_s': 0.0}, 'filter_s'),
        ({'recovery_s': -0.1}, 'recovery_s'),
        ({'max_hold_s': 0.0}, 'max_hold_s'),
    ],
)
def test_bad_settings(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        SaturationGain(**kwargs)


def test_bad_update_input():
    gain = SaturationGain(min_gain=0.5)
    for dt in (0.0, -DT, math.nan):
        with pytest.raises(InputError, match='dt'):
            gain.update(1.0, 1.0, dt)
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(InputError, match='excess'):
            gain.update(bad, 0.0, DT)
        with pytest.raises(InputError, match='excess'):
            gain.update(0.0, bad, DT)
    assert (gain.gain, gain.saturation) == (1.0, 0.0)  # refused input changed nothing


MODEL = load_model(os.path.join(CONFIG_DIR, 'airgait_model.yaml'))
REF = Reference(0.2, 0.3, 0.5, -0.4, 1.0, 2.0)
MEAS = Measured(0.18, 0.33, 0.45, -0.2)


def law(**settings):
    base = {
        'kp_hip_nm_per_rad': 40.0,
        'kp_knee_nm_per_rad': 20.0,
        'kd_hip_nms_per_rad': 2.0,
        'kd_knee_nms_per_rad': 1.0,
        'max_slew_pa_per_s': 5.0e6,
    }
    base.update(settings)
    return CoupleControlLaw(MODEL.dynamics, MODEL.geometry, MODEL.fit, LawSettings(**base))


def test_step_scales_the_feedback_torque():
    couple = law()
    full = couple.step(REF, MEAS)
    half = couple.step(REF, MEAS, feedback_gain=0.5)
    still = couple.step(REF, Measured(REF[0], REF[1], REF[2], REF[3]))  # no error
    # PD: 40 (0.02) + 2 (0.05) = 0.9 N m at the hip, 20 (-0.03) + 1 (-0.2) = -0.8 at the knee.
    assert full.tau_hip - still.tau_hip == pytest.approx(0.9, rel=1e-9)
    assert full.tau_knee - still.tau_knee == pytest.approx(-0.8, rel=1e-9)
    assert half.tau_hip - still.tau_hip == pytest.approx(0.45, rel=1e-9)
    assert half.tau_knee - still.tau_knee == pytest.approx(-0.4, rel=1e-9)
    assert half.feedback_gain == 0.5


def test_command_schedules_only_when_asked():
    couple = law(saturation_min_gain=0.3, saturation_threshold=0.0)
    couple.command(DT, REF, MEAS)  # the first command: nothing to limit against
    far = Measured(REF[0] - 0.3, REF[1] + 0.4, 0.0, 0.0)  # asks for a jump
    couple.command(DT, REF, far, schedule_gain=False)
    assert couple.saturation_gain.gain == 1.0 and couple.saturation_gain.total_saturation == 0.0
    out = couple.command(DT, REF, far)
    assert out.feedback_gain == 1.0  # this step's factor; the next one is lower
    assert any(out.slew_limited)
    assert couple.saturation_gain.saturation > 0.0 and couple.saturation_gain.gain < 1.0
    before = couple.saturation_gain.gain
    assert couple.command(DT, REF, far).feedback_gain == before
    couple.reset()
    assert couple.saturation_gain.gain == 1.0
