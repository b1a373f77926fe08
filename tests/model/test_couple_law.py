"""Tests of the couple control law (paper Fig. 5, eqs. 10-21) and its settings.

References: the paper-coordinate couples of :meth:`LegDynamics.couples` (eqs. 8-9, a
second formulation of the joint-space inverse dynamics the law uses), static gravity
torques worked out by hand from the YAML, the torque balance through the geometry's
moment arms, the PAM fit evaluated forward (round trip), a law-of-cosines contraction
written here, a Taylor preview done by hand and pressure ramps built to be exactly linear.
"""

import dataclasses
import math
import os

import numpy as np
import pytest
import yaml
from conftest import flat
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from airgait_common import conventions as cv
from airgait_common.errors import ConfigError, InputError
from airgait_control.model.couple_law import (
    CONTRACTION_SOURCES,
    ControlOutput,
    CoupleControlLaw,
    LawSettings,
)
from airgait_control.model.muscle_fit import PamFit
from airgait_control.model.params import load_model

CONFIG_DIR = os.path.join(os.path.dirname(os.path.realpath(__file__)), '..', '..', 'config')
MODEL_YAML = os.path.join(CONFIG_DIR, 'airgait_model.yaml')
RF, HAM = cv.RECTUS_FEMORIS, cv.HAMSTRING
MONO = (cv.HIP_FLEXOR, cv.HIP_EXTENSOR, cv.KNEE_EXTENSOR, cv.KNEE_FLEXOR)
G_GAINS = dict(
    kp_hip_nm_per_rad=40.0,
    kp_knee_nm_per_rad=20.0,
    kd_hip_nms_per_rad=2.0,
    kd_knee_nms_per_rad=1.0,
)

prop = settings(
    max_examples=80,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


@pytest.fixture(scope='module')
def model():
    return load_model(MODEL_YAML)


@pytest.fixture(scope='module')
def cfg():
    with open(MODEL_YAML, encoding='utf-8') as fh:
        return yaml.safe_load(fh)


def make_law(model, fit=None, **changes):
    return CoupleControlLaw(
        model.dynamics, model.geometry, fit or model.fit, LawSettings(**changes)
    )


def random_states(model, rng, n, *, spread=0.1):
    """Reference rows (q, qd, qdd) inside the joint range and measured rows near them."""
    jr = model.geometry.joint_range
    ref = np.column_stack(
        [
            rng.uniform(*jr.hip, n),
            rng.uniform(*jr.knee, n),
            rng.uniform(-3.0, 3.0, (n, 2)),
            rng.uniform(-20.0, 20.0, (n, 2)),
        ]
    )
    meas = np.column_stack(
        [
            ref[:, 0:2] + rng.uniform(-spread, spread, (n, 2)),
            ref[:, 2:4] + rng.uniform(-0.5, 0.5, (n, 2)),
        ]
    )
    meas[:, 0] = np.clip(meas[:, 0], *jr.hip)
    meas[:, 1] = np.clip(meas[:, 1], *jr.knee)
    return ref, meas


def arm_torques(model, out, pose):
    """Joint torques of the output forces through the moment arms at ``pose``."""
    arm_h, arm_k = model.geometry.moment_arms(*pose)
    return (
        math.fsum(f * a for f, a in zip(out.forces, arm_h, strict=True)),
        math.fsum(f * a for f, a in zip(out.forces, arm_k, strict=True)),
    )


def close(a, b, tol=1e-9):
    return abs(a - b) <= tol * max(1.0, abs(b))


ref_state = st.tuples(
    st.floats(-0.349, 0.785),
    st.floats(0.0, 1.57),
    st.floats(-3.0, 3.0),
    st.floats(-3.0, 3.0),
    st.floats(-20.0, 20.0),
    st.floats(-20.0, 20.0),
)
meas_state = st.tuples(
    st.floats(-0.349, 0.785), st.floats(0.0, 1.57), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)
)


# ------------------------------------------------------------------ the pure model


@prop
@given(ref=ref_state, meas_a=meas_state, meas_b=meas_state)
def test_zero_gains_reproduce_the_pure_model(model, ref, meas_a, meas_b):
    law = make_law(model)
    out = law.step(*flat(*ref, *meas_a))
    # Couples of eqs. (8)-(9) in paper coordinates, at the reference.
    th = cv.paper_angles(ref[0], ref[1])
    thd = cv.paper_rates(ref[2], ref[3])
    thdd = cv.paper_rates(ref[4], ref[5])
    c1, c2 = model.dynamics.couples(*th, *thd, *thdd)
    assert close(out.c1, c1) and close(out.c2, c2)
    tau = model.dynamics.inverse_dynamics(*ref)
    assert close(out.tau_hip, tau[0]) and close(out.tau_knee, tau[1])
    assert close(out.tau_hip, c1) and close(out.tau_knee, -c2)
    # Nothing depends on the measured state.
    assert law.step(*flat(*ref, *meas_b)) == out
    # The forces make that torque through the arms at the reference pose.
    assert not out.singular
    th_arm, tk_arm = arm_torques(model, out, ref[0:2])
    assert close(th_arm, tau[0]) and close(tk_arm, tau[1])
    assert all(f >= law.settings.base_force_n for f in out.forces)


def test_static_gravity_torques_by_hand(model, cfg):
    # Effective links by the parallel-axis theorem, from the YAML numbers.
    leg, orth, g = cfg['leg'], cfg['orthosis'], cfg['leg']['gravity_mps2']
    m1 = leg['thigh']['mass_kg'] + orth['thigh']['mass_kg']
    c1 = (
        leg['thigh']['mass_kg'] * leg['thigh']['com_m']
        + orth['thigh']['mass_kg'] * orth['thigh']['com_m']
    ) / m1
    m2 = leg['shank']['mass_kg'] + orth['shank']['mass_kg']
    c2 = (
        leg['shank']['mass_kg'] * leg['shank']['com_m']
        + orth['shank']['mass_kg'] * orth['shank']['com_m']
    ) / m2
    l1 = leg['thigh']['length_m']
    law = make_law(model)
    for qh, qk in ((0.0, 0.0), (0.4, 0.0), (0.3, 1.2), (-0.2, 0.5)):
        out = law.step(*flat(qh, qk, 0.0, 0.0, 0.0, 0.0, qh, qk))
        # Thigh and shank forward of the hip/knee pull them back: hold with flexion at the
        # hip and extension at the knee (shank's absolute angle qh - qk).
        hip = g * (m1 * c1 * math.sin(qh) + m2 * (l1 * math.sin(qh) + c2 * math.sin(qh - qk)))
        knee = -g * m2 * c2 * math.sin(qh - qk)
        assert out.tau_hip == pytest.approx(hip, rel=1e-12, abs=1e-12)
        assert out.tau_knee == pytest.approx(knee, rel=1e-12, abs=1e-12)


# ------------------------------------------------------------------ PD correction


@pytest.mark.parametrize('joint', ['hip', 'knee'])
def test_p_gain_adds_kp_times_the_error(model, joint):
    kp = 35.0
    law = make_law(model, **{f'kp_{joint}_nm_per_rad': kp})
    rng = np.random.default_rng(3)
    ref, meas = random_states(model, rng, 40, spread=0.2)
    for r, m in zip(ref, meas, strict=True):
        out = law.step(*flat(*r, *m))
        tau = model.dynamics.inverse_dynamics(*r)
        e = (r[0] - m[0], r[1] - m[1])
        want = (
            tau[0] + (kp * e[0] if joint == 'hip' else 0.0),
            tau[1] + (kp * e[1] if joint == 'knee' else 0.0),
        )
        assert close(out.tau_hip, want[0]) and close(out.tau_knee, want[1])
        # ... and the allocated forces really produce it through the arms (ref pose).
        th_arm, tk_arm = arm_torques(model, out, r[0:2])
        assert close(th_arm, want[0]) and close(tk_arm, want[1])
        # The couples report the model part only.
        assert close(out.c1, tau[0]) and close(out.c2, -tau[1])


def test_d_gain_adds_kd_times_the_rate_error(model):
    law = make_law(model, kd_hip_nms_per_rad=3.0, kd_knee_nms_per_rad=1.5)
    r = (0.2, 0.6, 1.0, -2.0, 5.0, -4.0)
    m = (0.25, 0.5, 0.4, -1.0)
    out = law.step(*flat(*r, *m))
    tau = model.dynamics.inverse_dynamics(*r)
    assert close(out.tau_hip, tau[0] + 3.0 * (1.0 - 0.4))
    assert close(out.tau_knee, tau[1] + 1.5 * (-2.0 + 1.0))


@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_feedback_saturates_at_max_feedback(model, sign):
    law = make_law(model, max_feedback_nm=12.0, **G_GAINS)
    r = (0.2, 0.6, 0.0, 0.0, 0.0, 0.0)
    m = (0.2 - sign * 1.0, 0.6 - sign * 1.0, -sign * 5.0, -sign * 5.0)  # errors of 40+ N m
    out = law.step(*flat(*r, *m))
    tau = model.dynamics.inverse_dynamics(*r)
    assert out.tau_hip == pytest.approx(tau[0] + sign * 12.0, abs=1e-12)
    assert out.tau_knee == pytest.approx(tau[1] + sign * 12.0, abs=1e-12)
    # Below the bound it is linear again.
    m_small = (0.2 - sign * 0.01, 0.6, 0.0, 0.0)
    out = law.step(*flat(*r, *m_small))
    assert out.tau_hip == pytest.approx(tau[0] + sign * 0.4, abs=1e-12)
    # Zero bound: no feedback at all.
    out = make_law(model, max_feedback_nm=0.0, **G_GAINS).step(*flat(*r, *m))
    assert out.tau_hip == tau[0] and out.tau_knee == tau[1]


# ------------------------------------------------------------------ pressures


def test_pressures_round_trip_through_the_fit(model):
    law = make_law(model, **G_GAINS)
    fit = model.fit
    rng = np.random.default_rng(11)
    ref, meas = random_states(model, rng, 200)
    exact = 0
    for r, m in zip(ref, meas, strict=True):
        out = law.step(*flat(*r, *m))
        assert all(math.isfinite(p) for p in out.pressures)
        assert all(0.0 <= p <= 600000.0 for p in out.pressures)
        for p, f, k, flag in zip(
            out.pressures, out.forces, out.contractions, out.clamped, strict=True
        ):
            lo, hi = fit.force(0.0, k), fit.force(600000.0, k)
            # Flag iff the force is outside what the muscle can make at this contraction.
            assert flag == (not lo <= f <= hi)
            if not flag:
                exact += 1
                assert fit.force(p, k) == pytest.approx(f, rel=1e-9)
    assert exact > 1000  # most of the 1200 are exact


def test_small_max_pressure_clamps_and_flags(model):
    p_max = 20000.0
    law = make_law(model, max_pressure_pa=p_max, min_pressure_pa=5000.0)
    fit = model.fit
    out = law.step(*flat(0.3, 0.8, 1.0, -1.0, 5.0, -5.0, 0.3, 0.8))
    assert any(out.clamped)
    for p, f, k, flag in zip(
        out.pressures, out.forces, out.contractions, out.clamped, strict=True
    ):
        assert 5000.0 <= p <= p_max
        high, low = f > fit.force(p_max, k), f < fit.force(5000.0, k)
        assert flag == (high or low)
        if high:
            assert p == p_max
        elif low:
            assert p == 5000.0
        else:
            assert fit.force(p, k) == pytest.approx(f, rel=1e-9)


def test_high_min_pressure_clamps_low_and_flags(model):
    p_min = 250000.0
    law = make_law(model, min_pressure_pa=p_min, **G_GAINS)
    fit = model.fit
    rng = np.random.default_rng(8)
    ref, meas = random_states(model, rng, 20)
    low_seen = 0
    for r, m in zip(ref, meas, strict=True):
        out = law.step(*flat(*r, *m))
        for p, f, k, flag in zip(
            out.pressures, out.forces, out.contractions, out.clamped, strict=True
        ):
            low = f < fit.force(p_min, k)
            high = f > fit.force(600000.0, k)
            assert flag == (low or high)
            if low:
                low_seen += 1
                assert p == p_min
        batch = law.step_batch(np.array([r]), np.array([m]))
        assert list(batch['clamped'][0]) == list(out.clamped)
    assert low_seen > 20  # the antagonists at R need less than 2.5 bar


def test_contraction_outside_the_fit_is_clipped_and_flagged(model):
    # Measured pose beyond the joint range: some contractions leave the fit's [0, 0.28].
    law = make_law(model, contraction_source='measured')
    fit = model.fit
    k_lo, k_hi = fit.contraction_range
    meas = (-0.6, 0.0, 0.0, 0.0)
    out = law.step(*flat(0.0, 0.3, 0.0, 0.0, 0.0, 0.0, *meas))
    outside = [not k_lo <= k <= k_hi for k in out.contractions]
    assert any(outside)
    # A clipped contraction is reported on its own; the pressure counts as clamped only
    # when the force is out of reach at the clipped contraction.
    assert list(out.contraction_clipped) == outside
    exact_but_clipped = 0
    for p, f, k, flag, off in zip(
        out.pressures, out.forces, out.contractions, out.clamped, outside, strict=True
    ):
        kc = min(max(k, k_lo), k_hi)
        reachable = fit.force(0.0, kc) <= f <= fit.force(600000.0, kc)
        assert flag == (not reachable)
        if reachable:
            assert fit.force(p, kc) == pytest.approx(f, rel=1e-9)
            exact_but_clipped += off
    assert exact_but_clipped > 0
    batch = law.step_batch(np.array([[0.0, 0.3, 0.0, 0.0, 0.0, 0.0]]), np.array([meas]))
    assert list(batch['clamped'][0]) == list(out.clamped)
    assert list(batch['contraction_clipped'][0]) == outside
    np.testing.assert_allclose(batch['pressures'][0], out.pressures, rtol=1e-9)


@pytest.mark.parametrize('p_min', [0.0, 15000.0])
def test_mono_only_mode_vents_the_biarticular_pair(model, p_min):
    law = make_law(model, use_biarticular=False, min_pressure_pa=p_min, **G_GAINS)
    rng = np.random.default_rng(5)
    ref, meas = random_states(model, rng, 30)
    for r, m in zip(ref, meas, strict=True):
        out = law.step(*flat(*r, *m))
        assert out.pressures[RF] == p_min and out.pressures[HAM] == p_min
        assert not out.clamped[RF] and not out.clamped[HAM]
        assert out.forces[RF] == 0.0 and out.forces[HAM] == 0.0
        arm_h, arm_k = model.geometry.moment_arms(r[0], r[1])
        assert close(math.fsum(out.forces[i] * arm_h[i] for i in MONO), out.tau_hip)
        assert close(math.fsum(out.forces[i] * arm_k[i] for i in MONO), out.tau_knee)


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize('index', range(10))
def test_non_finite_input_raises(model, index, bad):
    law = make_law(model, regulator_tau_s=0.1)
    args = [0.1, 0.3, 0.0, 0.0, 0.0, 0.0, 0.1, 0.3, 0.0, 0.0]
    args[index] = bad
    with pytest.raises(InputError):
        law.step(*flat(*args))
    with pytest.raises(InputError):
        law.command(0.005, *flat(*args))
    ref = np.array([args[:6]])
    meas = np.array([args[6:]])
    with pytest.raises(InputError):
        law.step_batch(ref, meas)


@pytest.mark.parametrize('dt', [0.0, -0.01, math.nan, math.inf])
def test_command_rejects_a_bad_dt(model, dt):
    law = make_law(model, regulator_tau_s=0.1)
    with pytest.raises(InputError, match='dt'):
        law.command(dt, *flat(0.1, 0.3, 0.0, 0.0, 0.0, 0.0, 0.1, 0.3))


def test_batch_rejects_bad_shapes(model):
    law = make_law(model)
    with pytest.raises(InputError, match='reference'):
        law.step_batch(np.zeros((3, 5)), np.zeros((3, 2)))
    with pytest.raises(InputError, match='measured'):
        law.step_batch(np.zeros((3, 6)), np.zeros((2, 2)))
    with pytest.raises(InputError, match='measured'):
        law.step_batch(np.zeros((3, 6)), np.zeros((3, 3)))


# ------------------------------------------------------------------ batch twin


@pytest.mark.parametrize(
    'changes',
    [
        {},
        dict(G_GAINS),
        dict(G_GAINS, regulator_dead_time_s=0.02, max_feedback_nm=5.0),
        dict(G_GAINS, contraction_source='measured', biarticular_share=1.0),
        dict(G_GAINS, use_biarticular=False, min_pressure_pa=10000.0),
        dict(max_pressure_pa=150000.0, base_force_n=250.0, biarticular_share=0.0),
    ],
)
def test_step_batch_matches_step(model, changes):
    law = make_law(model, **changes)
    rng = np.random.default_rng(17)
    ref, meas = random_states(model, rng, 150, spread=0.3)
    batch = law.step_batch(ref, meas)
    for i in range(ref.shape[0]):
        out = law.step(*flat(*ref[i], *meas[i]))
        np.testing.assert_allclose(batch['pressures'][i], out.pressures, rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(batch['forces'][i], out.forces, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(
            batch['contractions'][i], out.contractions, rtol=1e-9, atol=1e-12
        )
        assert list(batch['clamped'][i]) == list(out.clamped)
        assert batch['c1'][i] == pytest.approx(out.c1, rel=1e-9, abs=1e-9)
        assert batch['c2'][i] == pytest.approx(out.c2, rel=1e-9, abs=1e-9)
        np.testing.assert_allclose(
            batch['tau'][i], (out.tau_hip, out.tau_knee), rtol=1e-9, atol=1e-9
        )
        assert bool(batch['singular'][i]) == out.singular


def test_step_batch_without_measured_rates_uses_zero(model):
    law = make_law(model, **G_GAINS)
    rng = np.random.default_rng(2)
    ref, meas = random_states(model, rng, 20)
    batch = law.step_batch(ref, meas[:, 0:2])
    for i in range(20):
        out = law.step(*flat(*ref[i], *meas[i, 0:2]))
        np.testing.assert_allclose(batch['pressures'][i], out.pressures, rtol=1e-9, atol=1e-6)


# ------------------------------------------------------------------ dead-time preview


def test_dead_time_previews_the_reference_by_taylor(model):
    d = 0.03
    ref = (0.2, 0.7, 1.5, -2.0, 8.0, -6.0)
    meas = (0.1, 0.5, 0.0, 0.0)
    ahead = (
        ref[0] + d * ref[2] + 0.5 * d * d * ref[4],
        ref[1] + d * ref[3] + 0.5 * d * d * ref[5],
        ref[2] + d * ref[4],
        ref[3] + d * ref[5],
        ref[4],
        ref[5],
    )
    with_d = make_law(model, regulator_dead_time_s=d).step(*flat(*ref, *meas))
    by_hand = make_law(model).step(*flat(*ahead, *meas))
    for name in ('pressures', 'forces', 'contractions'):
        assert getattr(with_d, name) == pytest.approx(getattr(by_hand, name), rel=1e-12)
    assert with_d.clamped == by_hand.clamped
    for name in ('c1', 'c2', 'tau_hip', 'tau_knee'):
        assert getattr(with_d, name) == pytest.approx(getattr(by_hand, name), rel=1e-12)


def test_loop_latency_adds_to_the_dead_time_in_the_preview(model):
    ref = (0.2, 0.7, 1.5, -2.0, 8.0, -6.0)
    meas = np.array([(0.1, 0.5, 0.3, -0.4)])
    both = make_law(model, regulator_dead_time_s=0.02, loop_latency_s=0.01, **G_GAINS)
    dead = make_law(model, regulator_dead_time_s=0.03, **G_GAINS)
    shorter = make_law(model, regulator_dead_time_s=0.02, **G_GAINS)
    out, want = both.step(*flat(*ref, *meas[0])), dead.step(*flat(*ref, *meas[0]))
    assert out.pressures == pytest.approx(want.pressures, rel=1e-12)
    assert out.tau_hip == pytest.approx(want.tau_hip, rel=1e-12)
    assert out.pressures != pytest.approx(shorter.step(*flat(*ref, *meas[0])).pressures)
    batch = both.step_batch(np.array([ref]), meas)
    assert batch['pressures'][0] == pytest.approx(want.pressures, rel=1e-12)


def test_preview_does_not_bias_the_feedback(model):
    # A leg exactly on its reference needs no correction, dead time or not: the PD error
    # compares the measurement with the reference of the same instant.
    d = 0.02
    law = make_law(model, regulator_dead_time_s=d, **G_GAINS)
    ref = (0.2, 0.7, 1.5, -2.0, 8.0, -6.0)
    out = law.step(*flat(*ref, *ref[0:4]))
    ahead = (
        ref[0] + d * ref[2] + 0.5 * d * d * ref[4],
        ref[1] + d * ref[3] + 0.5 * d * d * ref[5],
        ref[2] + d * ref[4],
        ref[3] + d * ref[5],
        ref[4],
        ref[5],
    )
    tau = model.dynamics.inverse_dynamics(*ahead)
    assert out.tau_hip == pytest.approx(tau[0], rel=1e-12)
    assert out.tau_knee == pytest.approx(tau[1], rel=1e-12)
    # With an error, the feedback is Kp e + Kd ė on the current reference.
    m = (0.15, 0.75, 1.0, -1.0)
    out = law.step(*flat(*ref, *m))
    assert out.tau_hip == pytest.approx(tau[0] + 40.0 * 0.05 + 2.0 * 0.5, rel=1e-12)
    assert out.tau_knee == pytest.approx(tau[1] + 20.0 * -0.05 + 1.0 * -1.0, rel=1e-12)
    batch = law.step_batch(np.array([ref]), np.array([m]))
    np.testing.assert_allclose(batch['tau'][0], (out.tau_hip, out.tau_knee), rtol=1e-12)


# ------------------------------------------------------------------ contraction source


def hip_flexor_contraction(cfg, q_hip):
    """Eqs. (2)-(3) for the hip flexor, from the YAML: alpha = theta0 - q_hip."""
    m = cfg['muscles']['hip_flexor']
    ac, bc = m['proximal_m'], m['distal_m']
    ab = math.sqrt(ac * ac + bc * bc - 2 * ac * bc * math.cos(m['theta0_rad'] - q_hip))
    return (m['rest_length_m'] - ab) / m['rest_length_m']


def knee_extensor_contraction(cfg, q_knee):
    m = cfg['muscles']['knee_extensor']
    ac, bc = m['proximal_m'], m['distal_m']
    ab = math.sqrt(ac * ac + bc * bc - 2 * ac * bc * math.cos(m['theta0_rad'] + q_knee))
    return (m['rest_length_m'] - ab) / m['rest_length_m']


@pytest.mark.parametrize('source', CONTRACTION_SOURCES)
def test_contraction_source_picks_the_pose(model, cfg, source):
    law = make_law(model, contraction_source=source, **G_GAINS)
    ref = (0.5, 1.2, 0.5, -0.5, 2.0, 1.0)
    meas = (0.0, 0.2, 0.0, 0.0)
    out = law.step(*flat(*ref, *meas))
    pose = meas[0:2] if source == 'measured' else ref[0:2]
    other = ref[0:2] if source == 'measured' else meas[0:2]
    assert out.contractions == pytest.approx(model.geometry.contractions(*pose), rel=1e-12)
    assert out.contractions != pytest.approx(model.geometry.contractions(*other), rel=1e-3)
    assert out.contractions[cv.HIP_FLEXOR] == pytest.approx(
        hip_flexor_contraction(cfg, pose[0]), rel=1e-12
    )
    assert out.contractions[cv.KNEE_EXTENSOR] == pytest.approx(
        knee_extensor_contraction(cfg, pose[1]), rel=1e-12
    )
    # The forces balance the torque through the arms of that same pose.
    th, tk = arm_torques(model, out, pose)
    assert close(th, out.tau_hip) and close(tk, out.tau_knee)


# ------------------------------------------------------------------ lag compensation


def test_command_without_lag_compensation_is_step(model):
    law = make_law(model, regulator_tau_s=0.0, **G_GAINS)
    twin = make_law(model, **G_GAINS)
    rng = np.random.default_rng(23)
    ref, meas = random_states(model, rng, 30)
    for r, m in zip(ref, meas, strict=True):
        assert law.command(0.005, *flat(*r, *m)) == twin.step(*flat(*r, *m))


def test_constant_reference_needs_no_lead(model):
    law = make_law(model, regulator_tau_s=0.15, **G_GAINS)
    args = (0.3, 0.9, 0.0, 0.0, 0.0, 0.0, 0.25, 0.85, 0.0, 0.0)
    want = law.step(*flat(*args))
    for _ in range(20):
        out = law.command(0.005, *flat(*args))
        assert out.pressures == want.pressures
        assert out.clamped == want.clamped


def linear_fit():
    """A PAM surface linear in pressure, f = -50 N + 1e-3 N/Pa p - 200 N k (poly11)."""
    return PamFit(
        deg_x=1,
        deg_y=1,
        coefficients=(-50.0, 1e-3, -200.0),
        pressure_range_pa=(0.0, 600000.0),
        contraction_range=(0.0, 0.3),
        rmse_n=0.0,
    )


def ramp_args(t):
    # Fixed pose, zero rates, acceleration linear in time: tau = M(q) qdd + g(q) is linear
    # in t, the pose (contractions, arms) is constant, and with a fit linear in pressure
    # every pressure is then exactly linear in t (while no sign changes; checked below).
    return (0.2, 0.6, 0.0, 0.0, 1.0 + 4.0 * t, -2.0 + 3.0 * t, 0.2, 0.6)


@pytest.mark.parametrize('use_bi', [True, False])
def test_linear_pressure_ramp_gets_the_exact_lead(model, use_bi):
    tau, dt = 0.12, 0.005
    law = make_law(
        model, fit=linear_fit(), regulator_tau_s=tau, lead_filter_s=0.01, use_biarticular=use_bi
    )
    # The step pressures are a straight line in t (the construction works).
    p0 = np.array(law.step(*flat(*ramp_args(0.0))).pressures)
    p1 = np.array(law.step(*flat(*ramp_args(1.0))).pressures)
    slope = p1 - p0  # Pa/s
    for t in (0.25, 0.5, 0.75):
        np.testing.assert_allclose(
            law.step(*flat(*ramp_args(t))).pressures, p0 + slope * t, rtol=1e-11, atol=1e-6
        )
    assert np.count_nonzero(np.abs(slope) > 1000.0) >= 2
    assert not any(law.step(*flat(*ramp_args(1.0))).clamped[i] for i in MONO)
    first = law.command(dt, *flat(*ramp_args(0.0)))
    assert first.pressures == law.step(*flat(*ramp_args(0.0))).pressures  # no derivative yet
    for n in range(1, 201):
        out = law.command(dt, *flat(*ramp_args(n * dt)))
    t = 200 * dt
    want = p0 + slope * t + tau * slope
    if not use_bi:
        want[[RF, HAM]] = 0.0  # vented, no lead
    np.testing.assert_allclose(out.pressures, want, rtol=1e-9, atol=1e-6)
    # Only the lead differs from step().
    base = law.step(*flat(*ramp_args(t)))
    assert out.forces == base.forces and out.contractions == base.contractions


@pytest.mark.parametrize('lead_filter', [0.01, 0.04])
def test_lead_rate_is_a_first_order_low_pass(model, lead_filter):
    # From rest onto a ramp, the filtered rate approaches the slope like 1 - exp(-t / T).
    tau, dt = 0.1, 0.0005
    law = make_law(model, fit=linear_fit(), regulator_tau_s=tau, lead_filter_s=lead_filter)
    p0 = np.array(law.step(*flat(*ramp_args(0.0))).pressures)
    slope = np.array(law.step(*flat(*ramp_args(1.0))).pressures) - p0
    i = int(np.argmax(np.abs(slope)))
    law.command(dt, *flat(*ramp_args(0.0)))
    n = int(round(2.0 * lead_filter / dt))  # two time constants
    for j in range(1, n + 1):
        out = law.command(dt, *flat(*ramp_args(j * dt)))
    lead = out.pressures[i] - (p0[i] + slope[i] * n * dt)
    fraction = lead / (tau * slope[i])
    assert fraction == pytest.approx(1.0 - math.exp(-2.0), abs=0.02)


def test_lead_is_clamped_and_flagged(model):
    law = make_law(
        model, fit=linear_fit(), regulator_tau_s=1.0, lead_filter_s=0.001, max_pressure_pa=400000.0
    )
    law.command(0.005, *flat(*ramp_args(0.0)))
    out = law.command(0.005, *flat(0.2, 0.6, 0.0, 0.0, 60.0, -40.0, 0.2, 0.6))  # a big jump
    step = law.step(*flat(0.2, 0.6, 0.0, 0.0, 60.0, -40.0, 0.2, 0.6))
    for i, (p, s) in enumerate(zip(out.pressures, step.pressures, strict=True)):
        assert 0.0 <= p <= 400000.0
        if p in (0.0, 400000.0) and p != s:
            assert out.clamped[i]
    assert any(out.clamped[i] and not step.clamped[i] for i in range(6))


def test_reset_and_toggling_forget_the_history(model):
    law = make_law(model, fit=linear_fit(), regulator_tau_s=0.1)
    for n in range(50):
        law.command(0.005, *flat(*ramp_args(n * 0.005)))
    far = ramp_args(3.0)
    # reset(): the next command has no derivative.
    law.reset()
    assert law.command(0.005, *flat(*far)).pressures == law.step(*flat(*far)).pressures
    # Switching the compensation off and on again must not differentiate across the gap.
    for n in range(10):
        law.command(0.005, *flat(*ramp_args(n * 0.005)))
    law.set_settings(law.settings.replace(regulator_tau_s=0.0))
    law.command(0.005, *flat(*ramp_args(0.1)))
    law.set_settings(law.settings.replace(regulator_tau_s=0.1))
    assert law.command(0.005, *flat(*far)).pressures == law.step(*flat(*far)).pressures


# ------------------------------------------------------------------ settings

NUMERIC_FIELDS = (
    'base_force_n',
    'kp_hip_nm_per_rad',
    'kp_knee_nm_per_rad',
    'kd_hip_nms_per_rad',
    'kd_knee_nms_per_rad',
    'max_feedback_nm',
    'min_pressure_pa',
    'max_pressure_pa',
    'biarticular_share',
    'regulator_tau_s',
    'regulator_dead_time_s',
    'loop_latency_s',
    'lead_filter_s',
    'max_slew_pa_per_s',
    'saturation_min_gain',
    'saturation_threshold',
    'saturation_sensitivity',
    'saturation_filter_s',
    'saturation_recovery_s',
    'saturation_max_hold_s',
)


def test_numeric_fields_are_all_covered():
    fields = {f.name for f in dataclasses.fields(LawSettings)}
    assert fields == set(NUMERIC_FIELDS) | {'use_biarticular', 'contraction_source'}


@pytest.mark.parametrize('field', NUMERIC_FIELDS)
@pytest.mark.parametrize('value', [-1.0, -1e-12, math.nan, math.inf, -math.inf, '1', None, True])
def test_settings_reject_bad_numbers(field, value):
    with pytest.raises(ConfigError, match=field):
        LawSettings(**{field: value})


@pytest.mark.parametrize(
    'changes, field',
    [
        ({'biarticular_share': 1.01}, 'biarticular_share'),
        ({'contraction_source': 'model'}, 'contraction_source'),
        ({'contraction_source': None}, 'contraction_source'),
        ({'max_pressure_pa': 1e5, 'min_pressure_pa': 1e5}, 'max_pressure_pa'),
        ({'max_pressure_pa': 1e5, 'min_pressure_pa': 2e5}, 'max_pressure_pa'),
        ({'max_pressure_pa': 0.0}, 'max_pressure_pa'),
        ({'lead_filter_s': 0.0}, 'lead_filter_s'),
        ({'regulator_tau_s': 1.5}, 'regulator_tau_s'),
        ({'regulator_dead_time_s': 0.6}, 'regulator_dead_time_s'),
        ({'loop_latency_s': 0.2}, 'loop_latency_s'),
        ({'saturation_min_gain': 0.0}, 'saturation_min_gain'),
        ({'saturation_min_gain': 1.01}, 'saturation_min_gain'),
        ({'saturation_filter_s': 0.0}, 'saturation_filter_s'),
        ({'use_biarticular': 1}, 'use_biarticular'),
        ({'use_biarticular': 'false'}, 'use_biarticular'),
    ],
)
def test_settings_reject_bad_values_naming_the_field(changes, field):
    with pytest.raises(ConfigError, match=field):
        LawSettings(**changes)


def test_settings_accept_edges_and_replace_validates():
    s = LawSettings(
        biarticular_share=1.0,
        base_force_n=0,
        regulator_tau_s=1.0,
        regulator_dead_time_s=0.5,
        contraction_source='measured',
    )
    assert s.biarticular_share == 1.0
    assert s.replace(kp_hip_nm_per_rad=5).kp_hip_nm_per_rad == 5
    with pytest.raises(ConfigError, match='kp_hip_nm_per_rad'):
        s.replace(kp_hip_nm_per_rad=-5)


def test_settings_from_mapping_ignores_other_keys_and_validates():
    s = LawSettings.from_mapping(
        {'rate_hz': 200.0, 'model_config': '', 'base_force_n': 80.0, 'use_biarticular': False}
    )
    assert s == LawSettings(base_force_n=80.0, use_biarticular=False)
    with pytest.raises(ConfigError, match='base_force_n'):
        LawSettings.from_mapping({'base_force_n': -1.0, 'rate_hz': 200.0})


def test_set_settings_checks_type_and_fit_range(model):
    law = make_law(model)
    with pytest.raises(ConfigError, match='settings'):
        law.set_settings({'base_force_n': 10.0})
    with pytest.raises(ConfigError, match='pressure range'):
        law.set_settings(LawSettings(max_pressure_pa=700000.0))
    assert law.settings == LawSettings()  # unchanged after the refusals


def test_law_refuses_a_fit_it_cannot_invert(model):
    cubic = PamFit(
        deg_x=3,
        deg_y=1,
        coefficients=(0.0, 1e-3, 0.0, 0.0, 0.0, 0.0, 0.0),
        pressure_range_pa=(0.0, 600000.0),
        contraction_range=(0.0, 0.3),
        rmse_n=0.0,
    )
    with pytest.raises(ConfigError, match='degree'):
        CoupleControlLaw(model.dynamics, model.geometry, cubic)


def test_output_fields(model):
    out = make_law(model).step(*flat(0.1, 0.2, 0.0, 0.0, 0.0, 0.0, 0.1, 0.2))
    assert isinstance(out, ControlOutput)
    for name in ('pressures', 'forces', 'contractions', 'clamped'):
        assert len(getattr(out, name)) == cv.N_MUSCLES


def test_step_batch_in_chunks_equals_scalar_steps(model):
    """Across chunk boundaries the batch still equals the scalar step, row by row."""
    from airgait_control.model.couple_law import BATCH_CHUNK

    law = make_law(
        model, kp_hip_nm_per_rad=30.0, kd_knee_nms_per_rad=1.0, regulator_dead_time_s=0.02
    )
    rng = np.random.default_rng(5)
    n = 2 * BATCH_CHUNK + 7
    ref, meas = random_states(model, rng, n)
    out = law.step_batch(ref, meas)
    assert out['pressures'].shape == (n, 6) and out['singular'].shape == (n,)
    for i in (0, BATCH_CHUNK - 1, BATCH_CHUNK, 2 * BATCH_CHUNK, n - 1):
        scalar = law.step(*flat(*ref[i], *meas[i]))
        assert np.allclose(out['pressures'][i], scalar.pressures, rtol=1e-9, atol=1e-6)
        assert np.allclose(out['tau'][i], (scalar.tau_hip, scalar.tau_knee), rtol=1e-9, atol=1e-9)
