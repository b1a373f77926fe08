"""Every controller mode keeps its commands within the bridge's slew limit."""

import math
import os

import numpy as np
import pytest
from conftest import CONFIG_DIR, flat

from airgait_common.errors import ConfigError, InputError
from airgait_control.model.cocontraction import CoContractionLaw, CoContractionSettings
from airgait_control.model.couple_law import CoupleControlLaw, LawSettings
from airgait_control.model.gait import GaitGenerator
from airgait_control.model.params import load_model
from airgait_control.model.slew import SlewLimiter

MODEL = load_model(os.path.join(CONFIG_DIR, 'airgait_model.yaml'))
DT = 0.005
SLEW = 4.9e6


def test_limiter_ramps_and_flags():
    lim = SlewLimiter(1.0e6)
    assert lim.limit([0.0] * 6, DT) == (0.0,) * 6  # nothing sent yet: no ramp base
    out = lim.limit([1.0e5, 0.0, -1.0e5, 4.0e3, 0.0, 0.0], DT)
    assert out == (5.0e3, 0.0, -5.0e3, 4.0e3, 0.0, 0.0)
    assert lim.last_limited == (True, False, True, False, False, False)
    assert lim.replace([0.0, 2.0e4, 0.0, 0.0, 0.0, 0.0])[1] == 5.0e3  # same base as limit
    lim.reset()
    assert lim.limit([3.0e5] * 6, DT) == (3.0e5,) * 6  # after a reset: from scratch


def test_limiter_off_and_bad_input():
    lim = SlewLimiter(0.0)
    lim.limit([0.0] * 6, DT)
    assert lim.limit([6.0e5] * 6, DT) == (6.0e5,) * 6
    with pytest.raises(ConfigError, match='max_slew_pa_per_s'):
        SlewLimiter(-1.0)
    with pytest.raises(InputError, match='dt'):
        lim.limit([0.0] * 6, 0.0)


def _walk(law, period_s=1.0, steps=400):
    gait = GaitGenerator(period_s=period_s, ramp_time_s=0.2)
    sent = []
    rng = np.random.default_rng(3)
    for _ in range(steps):
        r = gait.step(DT)
        noise = rng.normal(0.0, 0.03, 2)  # a noisy measurement excites the feedback
        out = law.command(
            DT,
            *flat(
                r.hip,
                r.knee,
                r.hip_vel,
                r.knee_vel,
                r.hip_acc,
                r.knee_acc,
                r.hip + noise[0],
                r.knee + noise[1],
                r.hip_vel,
                r.knee_vel,
            ),
        )
        sent.append(out.pressures)
        assert all(math.isfinite(p) for p in out.pressures)
    return np.array(sent), out


@pytest.mark.parametrize(
    'make',
    [
        lambda s: CoupleControlLaw(
            MODEL.dynamics,
            MODEL.geometry,
            MODEL.fit,
            LawSettings(
                base_force_n=300.0,
                kp_hip_nm_per_rad=40.0,
                kd_hip_nms_per_rad=2.0,
                regulator_tau_s=0.1,
                max_slew_pa_per_s=s,
            ),
        ),
        lambda s: CoContractionLaw(
            MODEL.geometry,
            MODEL.fit,
            CoContractionSettings(cocontraction_kp_hip_pa_per_rad=1.0e6, max_slew_pa_per_s=s),
        ),
    ],
    ids=['couple', 'cocontraction'],
)
def test_modes_never_ask_faster_than_the_bridge_passes(make):
    free, _ = _walk(make(0.0))
    assert np.abs(np.diff(free, axis=0)).max() > 1.5 * SLEW * DT  # the law alone would
    limited, last = _walk(make(SLEW))
    assert np.abs(np.diff(limited, axis=0)).max() <= SLEW * DT * (1 + 1e-12)
    assert len(last.slew_limited) == 6


def test_plan_mode_is_limited_against_the_last_command_sent():
    from airgait_control.model.planned_law import PlannedCoupleLaw, load_plans, model_fingerprint

    couple = CoupleControlLaw(
        MODEL.dynamics,
        MODEL.geometry,
        MODEL.fit,
        LawSettings(
            base_force_n=300.0,
            regulator_tau_s=0.1,
            regulator_dead_time_s=0.02,
            max_slew_pa_per_s=SLEW,
        ),
    )
    plans = load_plans(os.path.join(CONFIG_DIR, 'plans'), [])
    if not plans:
        pytest.fail('no shipped plan fits the shipped model: run `airgait plan`')
    law = PlannedCoupleLaw(couple, plans, model_fingerprint(MODEL.raw), DT, rejected=[])
    period = law.plan_periods_s[0]
    gait = GaitGenerator(period_s=period, ramp_time_s=period)
    sent, played = [], 0
    for _ in range(int(3 * period / DT)):
        r = gait.step(DT)
        law.set_phase(r.phase, r.period_s)
        out = law.command(
            DT,
            *flat(
                r.hip,
                r.knee,
                r.hip_vel,
                r.knee_vel,
                r.hip_acc,
                r.knee_acc,
                r.hip,
                r.knee,
                r.hip_vel,
                r.knee_vel,
            ),
        )
        played += law.active_period_s is not None
        sent.append(out.pressures)
    assert played > 0  # the plan did play (after the ramp)
    assert np.abs(np.diff(np.array(sent), axis=0)).max() <= SLEW * DT * (1 + 1e-12)
