"""Passive joint moments (Riener & Edrich 1999) and the controller's subject model.

References: moments worked out by hand from the published equation (degrees in, N·m
out), the published model's qualitative bi-articular behaviour, and rest angles found
by hand from the same equation.
"""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from airgait_common.errors import ConfigError
from airgait_control.model.dynamics import LegDynamics, LegParams, Segment
from airgait_control.model.passive import (
    PassiveJoints,
    riener_edrich_moments,
    riener_edrich_moments_batch,
)
from airgait_control.model.subject import StanceLoad, SubjectDynamics, ankle_point

DEG = math.pi / 180.0


def test_published_values_by_hand():
    # Hip at 0/0: e^1.4655 - e^1.3403 + 8.072 = 4.3297 - 3.8200 + 8.072.
    m_h, m_k = riener_edrich_moments(0.0, 0.0)
    assert m_h == pytest.approx(8.582, abs=0.005)
    # Knee at 0/0: e^1.8 - e^-3.971 - 4.82 + e^2.22 = 6.0496 - 0.0189 - 4.82 + 9.2073.
    assert m_k == pytest.approx(10.418, abs=0.005)
    # Knee at 60 deg: e^(1.8-2.112) - e^(-3.971+2.97) - 4.82 + e^(2.22-9) = 0.732 - 0.368 - 4.82.
    _, m_k60 = riener_edrich_moments(0.0, 60.0 * DEG)
    assert m_k60 == pytest.approx(-4.455, abs=0.01)


def test_rest_angles_and_signs():
    # Relaxed, knee straight: the hip rests near 28 deg of flexion (hand: -8.07 reached at
    # 28 deg); more flexion is resisted (extension moment), less is pushed up.
    hip_rest = brentq(lambda h: riener_edrich_moments(h, 0.0)[0], 0.0, 1.2) / DEG
    assert 25.0 < hip_rest < 31.0
    # Knee at hip 0: +1.45 N·m at 10 deg, -1.42 at 20 deg by hand: rest near 15 deg.
    knee_rest = brentq(lambda k: riener_edrich_moments(0.0, k)[1], 0.0, 1.0) / DEG
    assert 13.0 < knee_rest < 17.0
    assert riener_edrich_moments(0.0, 40 * DEG)[1] < 0.0  # stretched quadriceps extend
    assert riener_edrich_moments(-15 * DEG, 0.0)[0] > 0.0  # stretched hip flexors flex


def test_biarticular_dependence():
    # Hamstrings slack with the knee flexed: at 60 deg hip flexion the extension moment
    # is smaller with the knee at 60 deg than straight.
    assert (
        riener_edrich_moments(60 * DEG, 60 * DEG)[0]
        > riener_edrich_moments(60 * DEG, 0.0)[0] + 2.0
    )
    # Hamstrings stretched by hip flexion pull the knee into flexion.
    assert riener_edrich_moments(60 * DEG, 30 * DEG)[1] > riener_edrich_moments(0.0, 30 * DEG)[1]


def test_batch_twin_and_scaling():
    rng = np.random.default_rng(3)
    q = rng.uniform([-0.3, 0.0], [0.7, 1.4], size=(50, 2))
    qd = rng.normal(size=(50, 2))
    p = PassiveJoints(1.3, 0.7, 2.0, 0.5)
    batch = p.torques_batch(q, qd)
    for i in range(50):
        m_h, m_k = riener_edrich_moments(*q[i])
        assert batch[i, 0] == pytest.approx(1.3 * m_h - 2.0 * qd[i, 0], rel=1e-12)
        assert batch[i, 1] == pytest.approx(0.7 * m_k - 0.5 * qd[i, 1], rel=1e-12)
    np.testing.assert_allclose(
        riener_edrich_moments_batch(q)[:, 0], [riener_edrich_moments(*x)[0] for x in q], rtol=1e-12
    )


def test_config_errors():
    with pytest.raises(ConfigError, match='passive.hip_scale'):
        PassiveJoints.from_dict({'hip_scale': -1.0})
    with pytest.raises(ConfigError, match='passive.knee_stifness'):
        PassiveJoints.from_dict({'knee_stifness': 1.0})
    with pytest.raises(ConfigError, match='passive.model'):
        PassiveJoints.from_dict({'model': 'hill'})
    assert PassiveJoints.from_dict(PassiveJoints(1.2, 0.9, 1.0, 0.4).to_dict()) == PassiveJoints(
        1.2, 0.9, 1.0, 0.4
    )


def _params():
    return LegParams(Segment(0.43, 8.5, 0.19, 0.16), Segment(0.43, 5.3, 0.26, 0.15))


def test_subject_dynamics_adds_the_external_torques():
    passive = PassiveJoints(1.0, 1.0, 1.0, 0.5)
    stance = StanceLoad(0.84, 340.0, 34000.0, 0.43, 0.43, 0.5, 0.25, 0.6)
    rigid = LegDynamics(_params())
    subj = SubjectDynamics(_params(), passive, stance)
    subj.set_period(2.0)
    state = (0.15, 0.1, -0.4, 0.8, 1.0, -2.0)  # ankle 0.84 m down: in contact
    x, y, jac = ankle_point(0.15, 0.1, 0.43, 0.43)
    assert y < -0.84
    # Expected belt force written out: N = k pen, friction at the foot's slip.
    n = 34000.0 * (-0.84 - y)
    vx = jac[0][0] * -0.4 + jac[0][1] * 0.8
    ft = -0.5 * n * math.tanh((vx + 0.6 / 2.0) / 0.25)
    belt = (jac[0][0] * ft + jac[1][0] * n, jac[0][1] * ft + jac[1][1] * n)
    pas = passive.torques(0.15, 0.1, -0.4, 0.8)
    want = np.subtract(rigid.inverse_dynamics(*state), np.add(pas, belt))
    np.testing.assert_allclose(subj.inverse_dynamics(*state), want, rtol=1e-12)
    batch = subj.inverse_dynamics_batch([state[:2]], [state[2:4]], [state[4:]])
    np.testing.assert_allclose(batch[0], want, rtol=1e-10)
    # Virtual work: the belt torques are Jᵀ F (finite difference of the ankle point).
    h = 1e-7
    xp, yp, _ = ankle_point(0.15 + h, 0.1, 0.43, 0.43)
    assert belt[0] == pytest.approx(ft * (xp - x) / h + n * (yp - y) / h, rel=1e-5)
    # In swing nothing but the passive joints.
    swing = (0.4, 1.0, 0.0, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(
        subj.inverse_dynamics(*swing),
        np.subtract(rigid.inverse_dynamics(*swing), passive.torques(0.4, 1.0, 0.0, 0.0)),
    )
