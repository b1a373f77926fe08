"""The co-contraction baseline law: static model, correction signs, batch twin, validation."""

import math
import os

import numpy as np
import pytest
from conftest import CONFIG_DIR, flat
from hypothesis import given, settings
from hypothesis import strategies as st

from airgait_common.conventions import (
    HAMSTRING,
    HIP_EXTENSOR,
    HIP_FLEXOR,
    KNEE_EXTENSOR,
    KNEE_FLEXOR,
    RECTUS_FEMORIS,
)
from airgait_common.errors import ConfigError, InputError
from airgait_common.param_spec import node_parameters
from airgait_control.model.cocontraction import CoContractionLaw, CoContractionSettings
from airgait_control.model.params import load_model

MODEL = load_model(os.path.join(CONFIG_DIR, 'airgait_model.yaml'))
ZERO_GAINS = dict(
    cocontraction_kp_hip_pa_per_rad=0.0,
    cocontraction_kp_knee_pa_per_rad=0.0,
    cocontraction_ki_hip_pa_per_rad_s=0.0,
    cocontraction_ki_knee_pa_per_rad_s=0.0,
    cocontraction_kd_hip_pa_s_per_rad=0.0,
    cocontraction_kd_knee_pa_s_per_rad=0.0,
)
POSE = (0.2, 0.5)  # rad, inside the joint range


def _law(**changes):
    return CoContractionLaw(MODEL.geometry, MODEL.fit, CoContractionSettings(**changes))


def _step(law, ref=POSE, meas=POSE, qd_ref=(0.0, 0.0), qd=(0.0, 0.0), integral=(0.0, 0.0)):
    return law.step(
        *flat(ref[0], ref[1], qd_ref[0], qd_ref[1], 0.0, 0.0, meas[0], meas[1], qd[0], qd[1]),
        tuple(integral),
    )


def test_static_model_holds_the_cocontraction_force_at_the_reference_contractions():
    """Zero gains: every muscle is set to pull F_cc at its reference contraction."""
    law = _law(cocontraction_force_n=250.0, **ZERO_GAINS)
    out = _step(law, meas=(0.0, 0.0))  # the measured pose does not enter without gains
    k = MODEL.geometry.contractions(*POSE)
    assert out.contractions == pytest.approx(k)
    for i in range(6):
        # Independent of the law: the fit's own force at the commanded pressure.
        assert MODEL.fit.force(out.pressures[i], k[i]) == pytest.approx(250.0, abs=1e-6)
        assert not out.clamped[i]
    assert out.forces == pytest.approx((250.0,) * 6, abs=1e-6)


def test_more_contracted_muscle_needs_more_pressure_for_the_same_force():
    """The static pressure-contraction curve rises with contraction (a PAM weakens)."""
    law = _law(**ZERO_GAINS)
    flexed = _step(law, ref=(0.6, 1.2), meas=(0.6, 1.2))
    straight = _step(law, ref=(-0.2, 0.0), meas=(-0.2, 0.0))
    assert flexed.pressures[HIP_FLEXOR] > straight.pressures[HIP_FLEXOR]
    assert flexed.pressures[HIP_EXTENSOR] < straight.pressures[HIP_EXTENSOR]
    assert flexed.pressures[KNEE_FLEXOR] > straight.pressures[KNEE_FLEXOR]
    assert flexed.pressures[KNEE_EXTENSOR] < straight.pressures[KNEE_EXTENSOR]


@pytest.mark.parametrize('joint', ['hip', 'knee'])
def test_correction_pushes_the_agonist_and_relaxes_the_antagonist(joint):
    kp = 2.0e5
    gains = dict(ZERO_GAINS, **{f'cocontraction_kp_{joint}_pa_per_rad': kp})
    law = _law(**gains)
    base = _step(law).pressures
    e = 0.1  # rad: the leg is 0.1 rad short of the reference (needs more flexion)
    meas = (POSE[0] - e, POSE[1]) if joint == 'hip' else (POSE[0], POSE[1] - e)
    out = _step(law, meas=meas).pressures
    dp = np.subtract(out, base)
    flexor, extensor = (
        (HIP_FLEXOR, HIP_EXTENSOR) if joint == 'hip' else (KNEE_FLEXOR, KNEE_EXTENSOR)
    )
    assert dp[flexor] == pytest.approx(kp * e)
    assert dp[extensor] == pytest.approx(-kp * e)
    # Bi-articular: half, with the muscle's sign for that joint (rectus femoris flexes the
    # hip and extends the knee; the hamstring the opposite).
    rf = 0.5 * kp * e * (1.0 if joint == 'hip' else -1.0)
    assert dp[RECTUS_FEMORIS] == pytest.approx(rf)
    assert dp[HAMSTRING] == pytest.approx(-rf)
    others = {0, 1, 2, 3} - {flexor, extensor}
    assert all(dp[i] == 0.0 for i in others)


def test_derivative_and_integral_terms_and_the_bound():
    law = _law(
        **dict(
            ZERO_GAINS,
            cocontraction_kd_hip_pa_s_per_rad=1.0e4,
            cocontraction_ki_hip_pa_per_rad_s=3.0e4,
            cocontraction_max_correction_pa=5.0e4,
        )
    )
    base = _step(law).pressures[HIP_FLEXOR]
    # Rate error 1 rad/s and integral 0.5 rad·s: 1e4 + 1.5e4 Pa.
    out = _step(law, qd_ref=(1.0, 0.0), integral=(0.5, 0.0)).pressures[HIP_FLEXOR]
    assert out - base == pytest.approx(2.5e4)
    # Beyond the bound the correction is held at it.
    out = _step(law, qd_ref=(100.0, 0.0)).pressures[HIP_FLEXOR]
    assert out - base == pytest.approx(5.0e4)


def test_integral_integrates_the_error_and_stops_while_saturated():
    law = _law(
        **dict(
            ZERO_GAINS,
            cocontraction_ki_hip_pa_per_rad_s=1.0e5,
            cocontraction_max_correction_pa=1.0e4,
        )
    )
    args = (POSE[0], POSE[1], 0.0, 0.0, 0.0, 0.0, POSE[0] - 0.05, POSE[1], 0.0, 0.0)
    law.command(0.01, *flat(*args))
    assert law.integral[0] == pytest.approx(0.05 * 0.01)
    for _ in range(1000):  # 10 s of a constant error: the correction saturates at 1e4 Pa
        law.command(0.01, *flat(*args))
    # Integration stopped once ki * integral passed the bound (0.1 rad·s), not 0.5 rad·s.
    assert law.integral[0] <= 1.0e4 / 1.0e5 + 0.05 * 0.01 + 1e-12
    law.reset()
    assert law.integral == (0.0, 0.0)


def test_mono_articular_mode_vents_the_biarticular_pair():
    out = _step(_law(use_biarticular=False), meas=(0.1, 0.3))
    assert out.pressures[RECTUS_FEMORIS] == out.pressures[HAMSTRING] == 0.0
    assert out.forces[RECTUS_FEMORIS] == out.forces[HAMSTRING] == 0.0
    assert not out.clamped[RECTUS_FEMORIS] and not out.clamped[HAMSTRING]


def test_pressures_stay_in_range_and_are_flagged():
    law = _law(cocontraction_kp_hip_pa_per_rad=1.0e7, cocontraction_max_correction_pa=1.0e6)
    out = _step(law, meas=(POSE[0] - 0.5, POSE[1]))
    assert max(out.pressures) <= 600000.0 and min(out.pressures) >= 0.0
    assert out.clamped[HIP_FLEXOR] and out.clamped[HIP_EXTENSOR]


def test_bad_input_raises():
    law = _law()
    with pytest.raises(InputError):
        _step(law, meas=(math.nan, 0.0))
    with pytest.raises(InputError):
        law.command(0.0, *flat(*POSE, 0.0, 0.0, 0.0, 0.0, *POSE, 0.0, 0.0))


@pytest.mark.parametrize(
    'field',
    [
        'cocontraction_force_n',
        'cocontraction_kp_hip_pa_per_rad',
        'cocontraction_ki_knee_pa_per_rad_s',
        'cocontraction_max_correction_pa',
    ],
)
def test_settings_name_the_bad_field(field):
    with pytest.raises(ConfigError, match=field):
        CoContractionSettings(**{field: -1.0})
    with pytest.raises(ConfigError, match=field):
        CoContractionSettings(**{field: math.inf})


def test_settings_and_the_shipped_parameters_agree():
    """Every cocontraction_* setting is a couple_controller parameter the node starts with."""
    params = node_parameters(CONFIG_DIR, 'couple_controller')
    fields = [f for f in CoContractionSettings.__dataclass_fields__ if f.startswith('cocon')]
    assert fields and all(f in params for f in fields)
    assert CoContractionSettings.from_mapping(params) == CoContractionSettings(
        **{f: params[f] for f in fields}, use_biarticular=params['use_biarticular']
    )
    # The pressure range and slew limit are not the controller's: they come from safety.yaml.
    assert not {'min_pressure_pa', 'max_pressure_pa', 'max_slew_pa_per_s'} & set(params)


angles = st.tuples(st.floats(-0.3, 0.7), st.floats(0.05, 1.5))
rates = st.tuples(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))


@settings(max_examples=60, deadline=None)
@given(
    ref=angles,
    meas=angles,
    qd_ref=rates,
    qd=rates,
    integral=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)),
    mono=st.booleans(),
)
def test_step_and_step_batch_agree(ref, meas, qd_ref, qd, integral, mono):
    law = _law(use_biarticular=not mono)
    out = _step(law, ref, meas, qd_ref, qd, integral)
    batch = law.step_batch([[*ref, *qd_ref, 0.0, 0.0]], [[*meas, *qd]], [integral])
    assert batch['pressures'][0] == pytest.approx(out.pressures, abs=1e-6)
    assert batch['forces'][0] == pytest.approx(out.forces, abs=1e-6)
    assert batch['contractions'][0] == pytest.approx(out.contractions, abs=1e-12)
    assert tuple(batch['clamped'][0]) == out.clamped
    assert batch['tau'][0] == pytest.approx((out.tau_hip, out.tau_knee), abs=1e-6)
    assert (batch['c1'][0], batch['c2'][0]) == pytest.approx((out.c1, out.c2), abs=1e-6)
