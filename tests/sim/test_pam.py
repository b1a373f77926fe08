"""McKibben muscle physics of the plant (airgait_sim.plant.pam), against hand values and
an independent virtual-work derivation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from airgait_common.errors import ConfigError, InputError
from airgait_sim.plant.pam import MusclePhysics, max_contraction, tondu_force

ALPHA_23 = math.radians(23.0)


def test_tondu_hand_computed_value():
    # r0 = 10 mm, alpha0 = 23 deg, k = 1.2, P = 0.4 MPa, eps = 0.1, worked by hand:
    #   tan 23° = 0.4244748, tan² = 0.1801789  ->  a = 3 / 0.1801789 = 16.650121
    #   sin 23° = 0.3907311, sin² = 0.1526708  ->  b = 1 / 0.1526708 =  6.550040
    #   (1 - 1.2 * 0.1)² = 0.88² = 0.7744;  a * 0.7744 - b = 12.893854 - 6.550040 = 6.343814
    #   pi r0² P = pi * 1e-4 m² * 4e5 Pa = 125.66371 N
    #   F = 125.66371 * 6.343814 = 797.187 N
    m = MusclePhysics(r0_m=0.010, braid_angle_rad=ALPHA_23, tondu_k=1.2)
    assert m.a == pytest.approx(16.650121, abs=2e-6)
    assert m.b == pytest.approx(6.550040, abs=2e-6)
    assert m.force(4.0e5, 0.1) == pytest.approx(797.187, abs=0.01)
    assert tondu_force(4.0e5, 0.1, 0.010, ALPHA_23, 1.2) == pytest.approx(797.187, abs=0.01)


def test_zero_contraction_hand_value():
    # eps = 0: F = pi r0² P (a - b) = 125.66371 * (16.650121 - 6.550040) = 1269.22 N
    m = MusclePhysics(r0_m=0.010, braid_angle_rad=ALPHA_23, tondu_k=1.2)
    assert m.force(4.0e5, 0.0) == pytest.approx(1269.22, abs=0.01)


def _braid_force_virtual_work(p, eps, r0, alpha0, l0):
    """Chou-Hannaford from the braid alone: F = -P dV/dL, V from the braid geometry.

    A braid of thread length b with n turns: L = b cos(theta), D = b sin(theta) / (n pi),
    V = pi D² L / 4.  With theta = alpha0 at L = l0 and D = 2 r0 there, b and n follow.
    dV/dL is taken numerically, so nothing of the closed form is reused.
    """
    b = l0 / math.cos(alpha0)
    n = b * math.sin(alpha0) / (2.0 * r0 * math.pi)

    def volume(length):
        s2 = 1.0 - (length / b) ** 2
        diameter = b * math.sqrt(s2) / (n * math.pi)
        return math.pi * diameter**2 * length / 4.0

    length = l0 * (1.0 - eps)
    h = 1e-6 * l0
    return -p * (volume(length + h) - volume(length - h)) / (2.0 * h)


@pytest.mark.parametrize('eps', [0.0, 0.05, 0.12, 0.2])
@pytest.mark.parametrize('alpha_deg', [20.0, 23.0])
def test_k_equal_one_is_chou_hannaford(eps, alpha_deg):
    alpha = math.radians(alpha_deg)
    m = MusclePhysics(r0_m=0.009, braid_angle_rad=alpha, tondu_k=1.0)
    expected = _braid_force_virtual_work(3.0e5, eps, 0.009, alpha, 0.25)
    assert m.force(3.0e5, eps) == pytest.approx(expected, rel=1e-6)


def test_max_contraction_closed_form():
    # Bracket zero: (1 - k eps)² = b / a = tan² / (3 sin²) = 1 / (3 cos²)
    m = MusclePhysics(r0_m=0.010, braid_angle_rad=ALPHA_23, tondu_k=1.25)
    expected = (1.0 - 1.0 / (math.sqrt(3.0) * math.cos(ALPHA_23))) / 1.25
    assert m.max_contraction == pytest.approx(expected, rel=1e-12)
    assert max_contraction(ALPHA_23, 1.25) == pytest.approx(expected, rel=1e-12)
    assert 0.25 <= m.max_contraction <= 0.30  # the published 25-30 % range
    assert m.force(5e5, m.max_contraction - 1e-4) > 0.0
    assert m.force(5e5, m.max_contraction + 1e-4) == 0.0


def test_cannot_push_and_slack_past_rest_length():
    m = MusclePhysics(r0_m=0.010, braid_angle_rad=ALPHA_23, tondu_k=1.25)
    # The bare formula pushes past eps_max and pulls harder for eps < 0 ...
    assert tondu_force(5e5, 0.5, 0.010, ALPHA_23, 1.25) < 0.0
    assert tondu_force(5e5, -0.05, 0.010, ALPHA_23, 1.25) > m.force(5e5, 0.0)
    # ... the muscle does neither: no push, slack when longer than its rest length.
    assert m.force(5e5, 0.5) == 0.0
    assert m.force(5e5, -0.05) == 0.0
    assert m.force(5e5, -1e-9) == 0.0
    assert m.force(0.0, 0.1) == 0.0
    assert m.force(-1e5, 0.1) == 0.0


@settings(max_examples=300, deadline=None)
@given(
    p=st.floats(-1e5, 1e6),
    eps=st.floats(-0.5, 1.5),
    rate=st.floats(-5.0, 5.0),
    h=st.sampled_from([0.0, 0.05]),
)
def test_force_nonnegative_and_batch_twin(p, eps, rate, h):
    m = MusclePhysics(0.010, ALPHA_23, 1.25, hysteresis_fraction=h)
    f = m.force(p, eps, rate)
    assert f >= 0.0 and math.isfinite(f)
    assert m.force_batch(np.array([p]), np.array([eps]), np.array([rate]))[0] == pytest.approx(
        f, rel=1e-12, abs=1e-12
    )


def test_force_monotone_in_pressure_and_contraction():
    m = MusclePhysics(0.010, ALPHA_23, 1.25)
    eps = np.linspace(0.0, m.max_contraction * 0.999, 50)
    for p in (1e5, 3e5, 6e5):
        f = m.force_batch(p, eps)
        assert np.all(np.diff(f) < 0.0)  # more contraction, less force
    assert m.force(6e5, 0.1) == pytest.approx(2.0 * m.force(3e5, 0.1), rel=1e-12)


def test_hysteresis_off_by_default_and_direction_when_on():
    m0 = MusclePhysics(0.010, ALPHA_23, 1.25)
    assert m0.force(4e5, 0.1, 1.0) == m0.force(4e5, 0.1, -1.0) == m0.force(4e5, 0.1)
    m = MusclePhysics(
        0.010, ALPHA_23, 1.25, hysteresis_fraction=0.05, hysteresis_rate_scale_per_s=0.05
    )
    static = m.force(4e5, 0.1)
    assert static == m0.force(4e5, 0.1)
    # Shortening (eps rising) pulls less, lengthening more, by up to 5 %.
    assert m.force(4e5, 0.1, 1.0) == pytest.approx(static * (1 - 0.05 * math.tanh(20.0)))
    assert m.force(4e5, 0.1, -1.0) == pytest.approx(static * (1 + 0.05 * math.tanh(20.0)))


def test_force_factor_scales():
    m = MusclePhysics(0.010, ALPHA_23, 1.25)
    assert m.scaled(0.95).force(4e5, 0.1) == pytest.approx(0.95 * m.force(4e5, 0.1))


def test_non_finite_input_raises():
    m = MusclePhysics(0.010, ALPHA_23, 1.25)
    for args in ((math.nan, 0.1), (4e5, math.inf), (4e5, 0.1, math.nan)):
        with pytest.raises(InputError):
            m.force(*args)
    with pytest.raises(InputError):
        m.force_batch([4e5, math.nan], [0.1, 0.1])


@pytest.mark.parametrize(
    'kwargs',
    [
        {'r0_m': 0.0},
        {'braid_angle_rad': 0.0},
        {'braid_angle_rad': 1.2},
        {'tondu_k': 0.9},
        {'hysteresis_fraction': 1.0},
        {'r0_m': math.nan},
    ],
)
def test_bad_physics_rejected(kwargs):
    base = {'r0_m': 0.010, 'braid_angle_rad': ALPHA_23, 'tondu_k': 1.25}
    base.update(kwargs)
    with pytest.raises(InputError):
        MusclePhysics(**base)


def test_from_dict_names_keys():
    cfg = {'r0_m': 0.010, 'braid_angle_rad': ALPHA_23, 'tondu_k': 1.25}
    assert MusclePhysics.from_dict(cfg, 'muscles.hip_flexor').tondu_k == 1.25
    with pytest.raises(ConfigError, match=r'muscles\.hip_flexor\.tondu_k'):
        MusclePhysics.from_dict({**cfg, 'tondu_k': 'big'}, 'muscles.hip_flexor')
    with pytest.raises(ConfigError, match=r'muscles\.hip_flexor\.r0_m: missing'):
        MusclePhysics.from_dict({'braid_angle_rad': 0.4, 'tondu_k': 1.2}, 'muscles.hip_flexor')
    with pytest.raises(ConfigError, match=r'muscles\.hip_flexor\.radius: unknown'):
        MusclePhysics.from_dict({**cfg, 'radius': 0.01}, 'muscles.hip_flexor')
    with pytest.raises(ConfigError, match=r'braid_angle_rad'):
        # 23 written in degrees by mistake
        MusclePhysics.from_dict({**cfg, 'braid_angle_rad': 23.0}, 'muscles.hip_flexor')


def test_default_muscle_strong_enough_for_gait():
    # Peak joint torques of 20-40 N·m with ~4 cm arms need ~1000 N at <= 0.6 MPa
    # over the working contractions; the default muscle (r0 10 mm, 23°, k 1.25) gives it.
    m = MusclePhysics(0.010, ALPHA_23, 1.25)
    assert m.force(6e5, 0.10) > 1000.0
    assert m.force(6e5, 0.0) * 0.04 > 40.0
