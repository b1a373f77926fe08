"""A person in the simulated orthosis (airgait_sim.subject) and its hook into the plant.

References: Winter's table values written out here (and in config/airgait_model.yaml),
the reflex's definition, the effort curves' published features, energy conservation
of a conservative contact, virtual work, and a static equilibrium found here with the
gravity torque of the segment centres of mass.
"""

import copy
import dataclasses
import math
import os

import numpy as np
import pytest
from conftest import CONFIG_DIR
from scipy.optimize import fsolve

from airgait_common.errors import ConfigError
from airgait_control.model.params import read_yaml
from airgait_control.model.passive import PassiveJoints, riener_edrich_moments
from airgait_control.model.subject import ankle_point
from airgait_sim.plant.leg import LegPlant
from airgait_sim.subject import load_subjects, subject_from_dict
from airgait_sim.subject.anthropometry import (
    BodySize,
    shank_segment,
    thigh_segment,
)
from airgait_sim.subject.effort import EffortParams, VoluntaryEffort, normal_gait_moments
from airgait_sim.subject.reflex import ReflexParams, StretchReflex
from airgait_sim.subject.treadmill import Treadmill, TreadmillParams

DEG = math.pi / 180.0
G = 9.81


def test_winter_segments_of_the_shipped_model():
    # config/airgait_model.yaml, written by hand from Winter Table 4.1 for 70 kg, 1.75 m.
    body = BodySize(70.0, 1.75)
    th = thigh_segment(body)
    assert (th.length_m, th.mass_kg, th.com_m) == pytest.approx((0.429, 7.00, 0.186), abs=1e-3)
    assert th.inertia_com_kgm2 == pytest.approx(0.134, abs=1e-3)
    leg = shank_segment(body, with_foot=False)
    assert (leg.mass_kg, leg.com_m, leg.inertia_com_kgm2) == pytest.approx(
        (3.26, 0.186, 0.055), abs=6e-3
    )  # the YAML rounds 3.255 kg
    # The "leg and foot" row (4.27 kg, COM 0.261 m, I 0.137: the model YAML's note).
    lf = shank_segment(body)
    assert (lf.mass_kg, lf.com_m, lf.inertia_com_kgm2) == pytest.approx(
        (4.27, 0.261, 0.137), abs=2e-3
    )
    # Table consistency: leg + foot masses make the leg-and-foot row.
    assert 0.0465 + 0.0145 == pytest.approx(0.061)


@pytest.mark.parametrize(
    'mass, height',
    [(30.0, 1.7), (140.0, 1.9), (70.0, 1.3), (70.0, 2.2), (125.0, 1.6), (41.0, 1.9)],
)
def test_outside_the_table_range(mass, height):
    with pytest.raises(ConfigError, match='anthropometric table'):
        BodySize(mass, height)


def test_reflex_threshold_gain_delay_and_direction():
    p = ReflexParams(threshold_rad_s=1.0, gain_nm_s_per_rad=3.0, delay_s=0.04)
    r = StretchReflex(p, 0.001)
    # Knee flexing at 2 rad/s stretches the knee extensors: an extension torque of
    # 3 * (2 - 1) = 3 N·m, exactly 40 steps later.
    for step in range(60):
        r.advance(0.0, 2.0)
        hip, knee = r.torques
        assert hip == 0.0
        assert knee == (pytest.approx(-3.0) if step >= 40 else 0.0)
    r.reset()
    for _ in range(50):
        r.advance(-0.5, -0.9)  # below the threshold: silent
    assert r.torques == (0.0, 0.0)
    for _ in range(50):
        r.advance(-3.0, 0.0)  # hip extending fast: hip flexors brake it
    assert r.torques == pytest.approx((6.0, 0.0))
    only = StretchReflex(ReflexParams(1.0, 3.0, 0.0, ('knee_flexors',)), 0.001)
    only.advance(-3.0, 2.0)
    assert only.torques == (0.0, 0.0)
    with pytest.raises(ConfigError, match='whole number'):
        StretchReflex(ReflexParams(1.0, 3.0, 0.0405), 0.001)


def test_effort_follows_the_normal_gait_features():
    # Winter's curves: hip extensor peak early in stance, hip flexor peak at push-off,
    # knee extensor peak in loading response, knee flexor at terminal swing.
    s = np.linspace(0.0, 1.0, 1001)
    hip = np.array([normal_gait_moments(x)[0] for x in s])
    knee = np.array([normal_gait_moments(x)[1] for x in s])
    assert 0.04 < s[np.argmin(hip)] < 0.12 and hip.min() == pytest.approx(-0.8, abs=0.1)
    assert 0.48 < s[np.argmax(hip)] < 0.58 and hip.max() == pytest.approx(0.7, abs=0.1)
    assert 0.10 < s[np.argmin(knee)] < 0.17 and knee.min() == pytest.approx(-0.6, abs=0.1)
    assert 0.88 < s[np.argmax(knee)] < 0.97
    assert normal_gait_moments(0.0) == pytest.approx(normal_gait_moments(1.0))
    eff = VoluntaryEffort(EffortParams(fraction=-0.2, ramp_s=1.0), 70.0)
    eff.update(0.0, 0.08)
    assert eff.torques == (0.0, 0.0)  # ramp starts
    eff.update(1.0, 0.08)
    mh, mk = normal_gait_moments(0.08)
    assert eff.torques == pytest.approx((-0.2 * 70.0 * mh, -0.2 * 70.0 * mk))


def _treadmill(**kw):
    params = dict(
        hip_height_m=0.84,
        support_fraction=0.5,
        stiffness_n_per_m=30000.0,
        damping_n_s_per_m=0.0,
        friction_coefficient=0.0,
        slip_velocity_m_s=0.25,
        stride_length_m=0.6,
    )
    params.update(kw)
    return Treadmill(TreadmillParams(**params), 70.0, 0.43, 0.43)


def test_treadmill_force_balance():
    tm = _treadmill(friction_coefficient=0.5, damping_n_s_per_m=300.0)
    tm.set_period(2.0)
    assert tm.belt_speed_m_s == pytest.approx(-0.3)
    q, qd = (0.1, 0.15), (-0.3, 0.1)
    ft, n, jac = tm.force(*q, *qd)
    x, y, _ = ankle_point(*q, 0.43, 0.43)
    vy = jac[1][0] * qd[0] + jac[1][1] * qd[1]
    assert n == pytest.approx(30000.0 * (-0.84 - y) + 300.0 * max(-vy, 0.0))
    vx = jac[0][0] * qd[0] + jac[0][1] * qd[1]
    assert math.copysign(1.0, ft) == -math.copysign(1.0, vx + 0.3)  # opposes the slip
    assert abs(ft) <= 0.5 * n
    # Virtual work δW = τ·δq = F·δp.
    tau = tm.torques(*q, *qd)
    h = 1e-7
    for j in range(2):
        dq = list(q)
        dq[j] += h
        xp, yp, _ = ankle_point(*dq, 0.43, 0.43)
        assert tau[j] == pytest.approx(ft * (xp - x) / h + n * (yp - y) / h, rel=1e-5)
    assert tm.torques(0.4, 1.0, 0.0, 0.0) == (0.0, 0.0)  # swing


def _conservative_plant(subject_raw):
    sim = read_yaml(os.path.join(CONFIG_DIR, 'sim_plant_model.yaml'))
    sim = copy.deepcopy(sim)
    sim['friction'] = {
        'velocity_scale_rad_s': 0.02,
        'hip': {'viscous_nm_s_per_rad': 0.0, 'coulomb_nm': 0.0},
        'knee': {'viscous_nm_s_per_rad': 0.0, 'coulomb_nm': 0.0},
    }
    sim['end_stops']['enabled'] = False
    sim['sensors']['noise_rad'] = 0.0
    sim['integration']['method'] = 'rk4'
    model = read_yaml(os.path.join(CONFIG_DIR, 'airgait_model.yaml'))
    model['pam_fit'] = {'file': os.path.join(CONFIG_DIR, 'pam_fit.yaml')}
    config = subject_from_dict(subject_raw, 'test')
    return LegPlant.from_config(model, sim, subject=config)


def test_contact_conserves_energy_without_damping_and_friction():
    raw = {
        'body': {'mass_kg': 70.0, 'height_m': 1.75},
        'passive': {'hip_scale': 0.0, 'knee_scale': 0.0},
        'treadmill': {
            'body_weight_support': 0.5,
            'stiffness_n_per_m': 20000.0,
            'damping_n_s_per_m': 0.0,
            'friction_coefficient': 0.0,
            'hip_height_m': 0.83,
        },
    }
    plant = _conservative_plant(raw)
    tm = plant.subject.treadmill
    plant.reset(q0=(0.5, 0.2))  # swung forward, falls back onto the belt
    e0 = sum(plant.energy()) + tm.energy(*plant.state.q)
    touched, worst = False, 0.0
    for _ in range(2000):
        plant.step()
        e = sum(plant.energy()) + tm.energy(*plant.state.q)
        worst = max(worst, abs(e - e0))
        touched |= tm.energy(*plant.state.q) > 0.5
    assert touched
    assert worst < 1e-3 * abs(e0) + 1e-3


def test_hanging_subject_rests_where_gravity_meets_the_passive_joints():
    raw = {
        'body': {'mass_kg': 70.0, 'height_m': 1.75},
        'passive': {'hip_damping_nm_s_per_rad': 3.0, 'knee_damping_nm_s_per_rad': 1.0},
    }
    plant = _conservative_plant(raw)
    plant.reset(q0=(0.0, 0.0))
    plant.run(20000)
    # Reference: gravity of the lumped segments (centres of mass written out here).
    th, sh = plant.subject.leg_params().thigh, plant.subject.leg_params().shank

    def residual(q):
        h, k = q
        g_h = -G * (
            th.mass_kg * th.com_m * math.sin(h)
            + sh.mass_kg * (th.length_m * math.sin(h) + sh.com_m * math.sin(h - k))
        )
        g_k = G * sh.mass_kg * sh.com_m * math.sin(h - k)
        m_h, m_k = riener_edrich_moments(h, k)
        return [g_h + m_h, g_k + m_k]

    rest = fsolve(residual, [0.1, 0.1])
    np.testing.assert_allclose(plant.state.q, rest, atol=2e-4)
    assert plant.state.q[0] > 0.05  # the passive hip holds the leg a little flexed


def test_shipped_subjects_load_and_span_the_range():
    subjects = load_subjects(os.path.join(CONFIG_DIR, 'subjects.yaml'))
    masses = [s.body.mass_kg for s in subjects.values()]
    heights = [s.body.height_m for s in subjects.values()]
    support = [s.treadmill['body_weight_support'] for s in subjects.values()]
    assert min(masses) <= 50 and max(masses) >= 110
    assert min(heights) <= 1.55 and max(heights) >= 1.95
    assert min(support) <= 0.3 and max(support) >= 0.7
    assert any(s.spasticity for s in subjects.values())
    assert any(not s.spasticity for s in subjects.values())


def test_bad_subject_config():
    with pytest.raises(ConfigError, match='s.treadmill.stifness'):
        subject_from_dict(
            {
                'body': {'mass_kg': 70.0, 'height_m': 1.75},
                'treadmill': {'body_weight_support': 0.5, 'stifness': 1.0},
            },
            's',
        )
    with pytest.raises(ConfigError, match='s.body.mass_kg'):
        subject_from_dict({'body': {'mass_kg': 170.0, 'height_m': 1.75}}, 's')
    assert dataclasses.is_dataclass(PassiveJoints())
