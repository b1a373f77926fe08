"""Tests of the PAM force fit f(p, k), its sensitivity table and its closed-form inverse."""

import math

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from airgait_common.errors import ConfigError, InputError
from airgait_control.model import characterization_csv as cc
from airgait_control.model import fit_degree as fd
from airgait_control.model import muscle_fit as mf

P_MAX = 6.0e5
K_MAX = 0.25

# A poly23 surface with known SI coefficients a1..a9 of eq. (1); every term contributes
# 10-2000 N at the corner of the domain so that each coefficient is well determined.
POLY23_SI = (5.0, 3.0e-3, -200.0, -1.0e-9, -4.0e-3, 300.0, 2.0e-9, 2.0e-3, -500.0)
PAPER_TERMS = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (2, 1), (1, 2), (0, 3))


def poly23_reference(p, k):
    """Eq. (1) written out term by term (independent of the module's term ordering)."""
    a1, a2, a3, a4, a5, a6, a7, a8, a9 = POLY23_SI
    return (
        a1
        + a2 * p
        + a3 * k
        + a4 * p**2
        + a5 * p * k
        + a6 * k**2
        + a7 * p**2 * k
        + a8 * p * k**2
        + a9 * k**3
    )


def tondu_force(p, k, r0=0.01, alpha0_deg=23.0):
    """Tondu-Lopez static model F = pi r0^2 P [a (1 - eps k)^2 - b] with eps = 1.2."""
    alpha0 = math.radians(alpha0_deg)
    a = 3.0 / math.tan(alpha0) ** 2
    b = 1.0 / math.sin(alpha0) ** 2
    return math.pi * r0**2 * p * (a * (1.0 - 1.2 * k) ** 2 - b)


def grid(n_p=25, n_k=21, p_max=P_MAX, k_max=K_MAX):
    p, k = np.meshgrid(np.linspace(0.0, p_max, n_p), np.linspace(0.0, k_max, n_k))
    return p.ravel(), k.ravel()


def realistic_fit():
    """poly23 fitted to a non-polynomial, monotone surface (Tondu with soft saturation)."""
    p, k = grid()
    f = tondu_force(p, k) * np.exp(-p / 2.0e6) + 30.0 * k
    return fd.fit_surface(p, k, f, 2, 3, source='synthetic Tondu-Lopez')


def linear_fit():
    """poly13 fitted to the Tondu surface, which it represents exactly (A = 0).

    (poly12 cannot: x*y^2 has total degree 3.)
    """
    p, k = grid()
    return fd.fit_surface(p, k, tondu_force(p, k), 1, 3)


def poly24_fit():
    """A fit with degree 4 in contraction: pressure() takes the Horner-loop path."""
    p, k = grid()
    f = tondu_force(p, k) * np.exp(-p / 2.0e6) + 200.0 * k**4
    return fd.fit_surface(p, k, f, 2, 4)


def negative_b_fit():
    """f = 1e-9 p^2 - 1e-4 p + 50 k on p in [1e5, 6e5]: B < 0 but df/dp > 0 (root q/A)."""
    return mf.PamFit(
        deg_x=2,
        deg_y=1,
        coefficients=(0.0, -1.0e-4, 50.0, 1.0e-9, 0.0),
        pressure_range_pa=(1.0e5, P_MAX),
        contraction_range=(0.0, K_MAX),
        rmse_n=0.0,
    )


def a_crossing_fit():
    """poly23 with A(k) = a4 + a7 k = 2e-9 (k - 0.1), changing sign inside the range."""
    return mf.PamFit(
        deg_x=2,
        deg_y=3,
        coefficients=(10.0, 2.0e-3, -100.0, -2.0e-10, 0.0, 0.0, 2.0e-9, 0.0, 0.0),
        pressure_range_pa=(0.0, P_MAX),
        contraction_range=(0.0, K_MAX),
        rmse_n=0.0,
    )


def non_monotone_fit():
    """f = 3e-3 p - 4e-9 p^2: df/dp < 0 above 3.75e5 Pa."""
    return mf.PamFit(
        deg_x=2,
        deg_y=1,
        coefficients=(0.0, 3.0e-3, 0.0, -4.0e-9, 0.0),
        pressure_range_pa=(0.0, P_MAX),
        contraction_range=(0.0, K_MAX),
        rmse_n=0.0,
    )


FITS = {
    'realistic': realistic_fit(),
    'linear': linear_fit(),
    'poly24': poly24_fit(),
    'negative_b': negative_b_fit(),
    'non_monotone': non_monotone_fit(),
}
INVERTIBLE = ('realistic', 'linear', 'poly24', 'negative_b')

any_float = st.floats(allow_nan=True, allow_infinity=True)
slow = settings(deadline=None, max_examples=300, suppress_health_check=[HealthCheck.too_slow])


# ---- term sets ----------------------------------------------------------------------


def test_poly23_terms_are_the_papers_eq1_order():
    assert mf.term_exponents(2, 3) == PAPER_TERMS
    assert mf.term_names(2, 3) == ('1', 'x', 'y', 'x^2', 'x*y', 'y^2', 'x^2*y', 'x*y^2', 'y^3')


def test_small_term_sets_match_matlab_documentation():
    assert mf.term_exponents(1, 1) == ((0, 0), (1, 0), (0, 1))
    # MATLAB poly21: p00 + p10*x + p01*y + p20*x^2 + p11*x*y
    assert mf.term_exponents(2, 1) == ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1))
    # MATLAB poly32: ... + p20*x^2 + p11*x*y + p02*y^2 + p30*x^3 + p21*x^2*y + p12*x*y^2
    assert mf.term_exponents(3, 2) == (
        (0, 0),
        (1, 0),
        (0, 1),
        (2, 0),
        (1, 1),
        (0, 2),
        (3, 0),
        (2, 1),
        (1, 2),
    )


@pytest.mark.parametrize('deg_x', range(6))
@pytest.mark.parametrize('deg_y', range(6))
def test_term_count_formula_and_set(deg_x, deg_y):
    lo, hi = min(deg_x, deg_y), max(deg_x, deg_y)
    expected = {(a, b) for a in range(deg_x + 1) for b in range(deg_y + 1) if a + b <= hi}
    exps = mf.term_exponents(deg_x, deg_y)
    assert set(exps) == expected and len(exps) == len(expected)
    assert mf.n_terms(deg_x, deg_y) == (lo + 1) * (hi + 1) - lo * (lo + 1) // 2
    # ordered by total degree, then descending power of x
    assert list(exps) == sorted(exps, key=lambda ab: (ab[0] + ab[1], -ab[0]))


@pytest.mark.parametrize('bad', [-1, 6, 1.5, True, 'two', None])
def test_term_exponents_rejects_bad_degree(bad):
    with pytest.raises(InputError, match='deg_x'):
        mf.term_exponents(bad, 2)


# ---- fitting ------------------------------------------------------------------------


def test_exact_poly23_is_recovered_in_si():
    p, k = grid()
    fit = fd.fit_surface(p, k, poly23_reference(p, k), 2, 3)
    assert fit.exponents == PAPER_TERMS
    np.testing.assert_allclose(fit.coefficients, POLY23_SI, rtol=1e-9, atol=0.0)
    assert fit.rmse_n < 1e-9
    assert fit.pressure_range_pa == (0.0, P_MAX)
    assert fit.contraction_range == (0.0, K_MAX)
    for pp, kk in [(0.0, 0.0), (1.234e5, 0.0567), (P_MAX, K_MAX), (7.0e5, 0.3)]:
        assert fit.force(pp, kk) == pytest.approx(poly23_reference(pp, kk), rel=1e-10, abs=1e-8)


@pytest.mark.parametrize('deg_x, deg_y', [(1, 1), (1, 4), (2, 2), (2, 4), (3, 3), (2, 5)])
def test_exact_recovery_other_degrees(deg_x, deg_y):
    rng = np.random.default_rng(deg_x * 10 + deg_y)
    exps = mf.term_exponents(deg_x, deg_y)
    # scaled coefficients of order one, converted to SI by the known column scales
    scaled = rng.uniform(0.5, 2.0, len(exps)) * rng.choice([-1.0, 1.0], len(exps))
    si = np.array(
        [c * 1000.0 / (P_MAX**a * K_MAX**b) for c, (a, b) in zip(scaled, exps, strict=True)]
    )
    p, k = grid(31, 29)
    f = sum(c * p**a * k**b for c, (a, b) in zip(si, exps, strict=True))
    fit = fd.fit_surface(p, k, f, deg_x, deg_y)
    np.testing.assert_allclose(fit.coefficients, si, rtol=1e-9, atol=0.0)
    assert fit.rmse_n < 1e-8


def test_noisy_fit_rmse_is_close_to_noise_sigma():
    rng = np.random.default_rng(1)
    p, k = grid(41, 41)
    sigma = 5.0
    fit = fd.fit_surface(p, k, poly23_reference(p, k) + rng.normal(0.0, sigma, p.size), 2, 3)
    expected = sigma * math.sqrt((p.size - 9) / p.size)
    assert 0.93 * expected < fit.rmse_n < 1.07 * expected
    np.testing.assert_allclose(fit.force_batch(p, k), poly23_reference(p, k), atol=3.0)


def test_rmse_matches_an_independent_least_squares():
    rng = np.random.default_rng(2)
    p, k = grid()
    f = tondu_force(p, k) * np.exp(-p / 2.0e6) + rng.normal(0.0, 2.0, p.size)
    fit = fd.fit_surface(p, k, f, 2, 2)
    # numpy's 2-D Vandermonde on normalised variables, keeping the poly22 terms
    vander = np.polynomial.polynomial.polyvander2d(p / P_MAX, k / K_MAX, [2, 2])
    keep = [i * 3 + j for i in range(3) for j in range(3) if i + j <= 2]
    _, res, _, _ = np.linalg.lstsq(vander[:, keep], f, rcond=None)
    assert fit.rmse_n == pytest.approx(math.sqrt(res[0] / p.size), rel=1e-9)


def test_fit_needs_enough_points():
    p = np.linspace(0, P_MAX, 7)
    k = np.linspace(0, K_MAX, 7)
    with pytest.raises(InputError, match='need at least 10 points for poly23, got 7'):
        fd.fit_surface(p, k, p * 1e-3, 2, 3)


@pytest.mark.parametrize(
    'case, match',
    [
        ('unequal', 'equal lengths'),
        ('two_d', '1-D'),
        ('nan', 'non-finite value nan at index 3'),
        ('percent', 'fraction'),
        ('bar', 'Pa'),
        ('rank', 'distinct pressures'),
        ('text', 'expected numbers'),
    ],
)
def test_fit_rejects_bad_samples(case, match):
    p, k = grid()
    f = tondu_force(p, k)
    if case == 'unequal':
        f = f[:-1]
    elif case == 'two_d':
        p, k, f = p.reshape(21, 25), k.reshape(21, 25), f.reshape(21, 25)
    elif case == 'nan':
        f = f.copy()
        f[3] = np.nan
    elif case == 'percent':
        k = k * 100.0
    elif case == 'bar':
        p = p / 1e5
    elif case == 'rank':
        p = np.where(p > 3e5, P_MAX, 0.0)  # only two distinct pressures for deg_x = 2
    elif case == 'text':
        f = ['a'] * p.size
    with pytest.raises(InputError, match=match):
        fd.fit_surface(p, k, f, 2, 3)


def test_fit_uses_given_domain_and_source():
    p, k = grid()
    fit = fd.fit_surface(
        p,
        k,
        tondu_force(p, k),
        1,
        2,
        pressure_range_pa=(1e4, 5e5),
        contraction_range=(0.02, 0.2),
        source='bench 3',
    )
    assert fit.pressure_range_pa == (1e4, 5e5)
    assert fit.contraction_range == (0.02, 0.2)
    assert fit.source == 'bench 3'
    with pytest.raises(InputError, match='contraction_range: min must be < max'):
        fd.fit_surface(p, k, tondu_force(p, k), 1, 2, contraction_range=(0.2, 0.1))


def test_pamfit_constructor_validates():
    with pytest.raises(ConfigError, match='PamFit.coefficients: poly23 has 9 terms, got 3'):
        mf.PamFit(
            deg_x=2,
            deg_y=3,
            coefficients=(1.0, 2.0, 3.0),
            pressure_range_pa=(0.0, P_MAX),
            contraction_range=(0.0, K_MAX),
            rmse_n=0.0,
        )
    with pytest.raises(ConfigError, match='PamFit.rmse_n'):
        mf.PamFit(
            deg_x=1,
            deg_y=1,
            coefficients=(1.0, 2.0, 3.0),
            pressure_range_pa=(0.0, P_MAX),
            contraction_range=(0.0, K_MAX),
            rmse_n=math.nan,
        )


# ---- evaluation ---------------------------------------------------------------------


@pytest.mark.parametrize('name', sorted(FITS))
@given(p=st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=20), k=st.floats(-0.5, 0.5))
@slow
def test_force_and_slope_scalar_equal_batch(name, p, k):
    fit = FITS[name]
    p = np.array(p)
    batch = fit.force_batch(p, k)
    dbatch = fit.dforce_dpressure_batch(p, k)
    for i, pp in enumerate(p.tolist()):
        assert fit.force(pp, k) == batch[i]
        assert fit.dforce_dpressure(pp, k) == dbatch[i]


def test_slope_matches_the_analytic_derivative():
    p, k = grid()
    fit = fd.fit_surface(p, k, poly23_reference(p, k), 2, 3)
    a1, a2, a3, a4, a5, a6, a7, a8, a9 = POLY23_SI
    for pp, kk in [(0.0, 0.0), (2.5e5, 0.1), (P_MAX, K_MAX)]:
        exact = a2 + 2 * a4 * pp + a5 * kk + 2 * a7 * pp * kk + a8 * kk**2
        assert fit.dforce_dpressure(pp, kk) == pytest.approx(exact, rel=1e-9)


def test_force_rejects_non_finite_input():
    fit = FITS['realistic']
    with pytest.raises(InputError):
        fit.force(math.nan, 0.1)
    with pytest.raises(InputError):
        fit.force_batch([1.0, math.inf], 0.1)
    with pytest.raises(InputError):
        fit.dforce_dpressure(1e5, math.nan)


# ---- inversion ----------------------------------------------------------------------


@pytest.mark.parametrize('name', INVERTIBLE)
def test_invertible_fits_pass_the_check(name):
    FITS[name].check_invertible()


@pytest.mark.parametrize('name', INVERTIBLE)
@given(u=st.floats(0.0, 1.0), v=st.floats(0.0, 1.0))
@slow
def test_round_trip_pressure_force_pressure(name, u, v):
    fit = FITS[name]
    (p_min, p_max), (k_min, k_max) = fit.pressure_range_pa, fit.contraction_range
    p = p_min + u * (p_max - p_min)
    k = k_min + v * (k_max - k_min)
    p_back, flag = fit.pressure(fit.force(p, k), k)
    assert flag == mf.PRESSURE_EXACT
    assert math.isclose(p_back, p, rel_tol=1e-9, abs_tol=1e-6)


@pytest.mark.parametrize('name', INVERTIBLE)
@given(u=st.floats(0.0, 1.0), v=st.floats(0.0, 1.0))
@slow
def test_pressure_matches_a_bracketing_solver(name, u, v):
    fit = FITS[name]
    (p_min, p_max), (k_min, k_max) = fit.pressure_range_pa, fit.contraction_range
    k = k_min + v * (k_max - k_min)
    f_lo, f_hi = fit.force(p_min, k), fit.force(p_max, k)
    target = f_lo + u * (f_hi - f_lo)
    p, flag = fit.pressure(target, k)
    assert flag == mf.PRESSURE_EXACT
    if f_lo < target < f_hi:
        ref = brentq(lambda x: fit.force(x, k) - target, p_min, p_max, xtol=1e-9, rtol=1e-14)
        assert p == pytest.approx(ref, rel=1e-9, abs=1e-6)


def test_linear_fit_has_no_quadratic_term_and_round_trips():
    fit = FITS['linear']
    assert fit.deg_x == 1
    for p, k in [(0.0, 0.0), (1.0, 0.1), (3.3e5, 0.2), (P_MAX, K_MAX)]:
        assert fit.pressure(tondu_force(p, k), k)[0] == pytest.approx(p, rel=1e-9, abs=1e-6)


def test_quadratic_coefficient_crossing_zero():
    fit = a_crossing_fit()
    fit.check_invertible()
    for k in (0.0, 0.05, 0.1, 0.1 + 1e-12, 0.15, K_MAX):
        for p in (0.0, 1.0, 2.0e5, P_MAX):
            back, flag = fit.pressure(fit.force(p, k), k)
            assert flag == 0 and back == pytest.approx(p, rel=1e-9, abs=1e-6)


def test_clamping_and_safe_values():
    fit = FITS['realistic']
    p_min, p_max = fit.pressure_range_pa
    assert fit.pressure(-50.0, 0.1) == (p_min, mf.PRESSURE_CLAMPED_LOW)
    assert fit.pressure(1e9, 0.1) == (p_max, mf.PRESSURE_CLAMPED_HIGH)
    assert fit.pressure(1e308, 0.1) == (p_max, mf.PRESSURE_CLAMPED_HIGH)
    for f, k in [
        (math.nan, 0.1),
        (math.inf, 0.1),
        (-math.inf, 0.1),
        (100.0, math.nan),
        (100.0, math.inf),
    ]:
        assert fit.pressure(f, k) == (p_min, mf.PRESSURE_NON_FINITE)
    # force just above what p_max can give at this contraction
    assert fit.pressure(fit.force(p_max, 0.2) * (1 + 1e-9), 0.2) == (
        p_max,
        mf.PRESSURE_CLAMPED_HIGH,
    )


def test_contraction_outside_range_is_clipped_and_flagged():
    fit = FITS['realistic']
    k_min, k_max = fit.contraction_range
    p_hi, flag_hi = fit.pressure(150.0, k_max + 0.1)
    assert flag_hi == mf.CONTRACTION_CLIPPED
    assert (p_hi, 0) == fit.pressure(150.0, k_max)
    p_lo, flag_lo = fit.pressure(1e6, k_min - 0.1)
    assert flag_lo == mf.PRESSURE_CLAMPED_HIGH | mf.CONTRACTION_CLIPPED
    assert flag_lo & mf.PRESSURE_STATUS_MASK == mf.PRESSURE_CLAMPED_HIGH
    assert p_lo == fit.pressure_range_pa[1]


@pytest.mark.parametrize('name', sorted(FITS))
@given(f=any_float, k=any_float)
@slow
def test_pressure_is_always_finite_and_in_range(name, f, k):
    fit = FITS[name]
    p_min, p_max = fit.pressure_range_pa
    p, flag = fit.pressure(f, k)
    assert isinstance(flag, int)
    assert math.isfinite(p) and p_min <= p <= p_max
    if not (math.isfinite(f) and math.isfinite(k)):
        assert (p, flag) == (p_min, mf.PRESSURE_NON_FINITE)
        return
    k_c = min(max(k, fit.contraction_range[0]), fit.contraction_range[1])
    assert bool(flag & mf.CONTRACTION_CLIPPED) == (k_c != k)
    status = flag & mf.PRESSURE_STATUS_MASK
    if status == mf.PRESSURE_CLAMPED_LOW:
        assert p == p_min and f < fit.force(p_min, k_c)
    elif status == mf.PRESSURE_CLAMPED_HIGH:
        assert p == p_max and f > fit.force(p_max, k_c)
    else:
        assert status == mf.PRESSURE_EXACT
        if name in INVERTIBLE:
            scale = max(abs(fit.force(p_min, k_c)), abs(fit.force(p_max, k_c)))
            assert fit.force(p, k_c) == pytest.approx(f, abs=1e-9 * scale)


@pytest.mark.parametrize('name', sorted(FITS))
@given(pairs=st.lists(st.tuples(any_float, any_float), min_size=1, max_size=30))
@slow
def test_pressure_scalar_equals_batch(name, pairs):
    fit = FITS[name]
    f = np.array([a for a, _ in pairs])
    k = np.array([b for _, b in pairs])
    p_batch, flag_batch = fit.pressure_batch(f, k)
    assert p_batch.shape == flag_batch.shape == f.shape
    for i, (fi, ki) in enumerate(pairs):
        p, flag = fit.pressure(fi, ki)
        assert flag == flag_batch[i]
        assert abs(p - p_batch[i]) <= 1e-12 * max(1.0, abs(p))


@pytest.mark.parametrize('name', INVERTIBLE)
def test_pressure_batch_on_a_dense_grid(name):
    fit = FITS[name]
    (p_min, p_max), (k_min, k_max) = fit.pressure_range_pa, fit.contraction_range
    p, k = np.meshgrid(np.linspace(p_min, p_max, 101), np.linspace(k_min, k_max, 51))
    back, flag = fit.pressure_batch(fit.force_batch(p, k), k)
    assert np.all(flag == 0)
    np.testing.assert_allclose(back, p, rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize('name', sorted(FITS))
def test_pressure_batch_is_the_scalar_inversion_bit_for_bit(name):
    # The batch twin computes the same IEEE operations as the scalar hot path: every
    # branch (clamped low/high, contraction clipped, non-finite input, the linear and
    # both quadratic roots) gives the very same pressure and flag.
    fit = FITS[name]
    (p_min, p_max), (k_min, k_max) = fit.pressure_range_pa, fit.contraction_range
    rng = np.random.default_rng(7)
    f_span = max(abs(fit.force(p_min, k_min)), abs(fit.force(p_max, k_min)), 1.0)
    f = rng.uniform(-0.5 * f_span, 1.5 * f_span, 4000)
    k = rng.uniform(k_min - 0.1, k_max + 0.1, 4000)
    f[:6] = [math.nan, math.inf, -math.inf, 0.0, 1e300, -1e300]
    k[6:9] = [math.nan, math.inf, -math.inf]
    p_batch, flag_batch = fit.pressure_batch(f, k)
    scalar = [fit.pressure(float(a), float(b)) for a, b in zip(f, k, strict=True)]
    assert [p for p, _ in scalar] == p_batch.tolist()
    assert [fl for _, fl in scalar] == flag_batch.tolist()
    assert {fl & mf.PRESSURE_STATUS_MASK for _, fl in scalar} >= {
        mf.PRESSURE_EXACT,
        mf.PRESSURE_NON_FINITE,
    }


def test_check_invertible_rejects_cubic_in_pressure():
    p, k = grid()
    fit = fd.fit_surface(p, k, tondu_force(p, k), 3, 3)
    with pytest.raises(ConfigError, match='degree_pressure.*needs <= 2'):
        fit.check_invertible()
    with pytest.raises(ConfigError, match='deg_x <= 2'):
        fit.pressure(100.0, 0.1)
    with pytest.raises(ConfigError, match='deg_x <= 2'):
        fit.pressure_batch([100.0], [0.1])


def test_check_invertible_rejects_pressure_independent_fit():
    fit = mf.PamFit(
        deg_x=0,
        deg_y=1,
        coefficients=(1.0, 2.0),
        pressure_range_pa=(0.0, P_MAX),
        contraction_range=(0.0, K_MAX),
        rmse_n=0.0,
    )
    with pytest.raises(ConfigError, match='does not depend on pressure'):
        fit.check_invertible()


def test_check_invertible_rejects_non_monotone_fit():
    with pytest.raises(ConfigError, match=r'not monotone.*p = 600000 Pa'):
        FITS['non_monotone'].check_invertible('muscles.hip.pam_fit')


def test_check_invertible_finds_a_narrow_dip_between_grid_points():
    # poly13 with B(k) = 1e-3 ((k - 0.1234)^2 - 1e-8): df/dp < 0 only for |k - 0.1234| < 1e-4
    k0 = 0.1234
    b2, b1, b0 = 1e-3, -2e-3 * k0, 1e-3 * (k0**2 - 1e-8)
    # terms of poly13: 1, x, y, x*y, y^2, x*y^2, y^3
    fit = mf.PamFit(
        deg_x=1,
        deg_y=3,
        coefficients=(0.0, b0, 0.0, b1, 0.0, b2, 0.0),
        pressure_range_pa=(0.0, P_MAX),
        contraction_range=(0.0, K_MAX),
        rmse_n=0.0,
    )
    grid_k = np.linspace(0.0, K_MAX, 257)
    assert np.all(fit.dforce_dpressure_batch(np.zeros_like(grid_k), grid_k) > 0)
    with pytest.raises(ConfigError, match='not monotone'):
        fit.check_invertible()


# ---- YAML ---------------------------------------------------------------------------


def test_dict_round_trip_through_yaml():
    fit = FITS['realistic']
    d = fit.to_dict()
    assert d['terms'] == ['1', 'x', 'y', 'x^2', 'x*y', 'y^2', 'x^2*y', 'x*y^2', 'y^3']
    assert d['degree_pressure'] == 2 and d['degree_contraction'] == 3
    back = mf.PamFit.from_dict(yaml.safe_load(yaml.safe_dump(d)))
    assert back == fit
    assert back.pressure(321.0, 0.12) == fit.pressure(321.0, 0.12)


def good_dict(**changes):
    d = FITS['realistic'].to_dict()
    d.update(changes)
    return d


@pytest.mark.parametrize(
    'changes, match',
    [
        ({'coefficients': [1.0] * 8}, r'pam_fit\.coefficients: poly23 has 9 terms, got 8'),
        (
            {'coefficients': [1.0] * 4 + [float('nan')] + [1.0] * 4},
            r'pam_fit\.coefficients\[4\]: must be finite',
        ),
        ({'coefficients': 'abc'}, r'pam_fit\.coefficients: expected a list'),
        ({'degree_pressure': 7}, r'pam_fit\.degree_pressure: degree must be in 0\.\.5'),
        ({'degree_contraction': 2.5}, r'pam_fit\.degree_contraction: expected an integer'),
        ({'pressure_range_pa': [6e5, 0.0]}, r'pam_fit\.pressure_range_pa: min must be < max'),
        ({'pressure_range_pa': [0.0, 6.0]}, r'pam_fit\.pressure_range_pa: .* in Pa'),
        ({'pressure_range_pa': [0.0]}, r'pam_fit\.pressure_range_pa: expected \[min, max\]'),
        (
            {'contraction_range': [0.0, 25.0]},
            r'pam_fit\.contraction_range: contraction is a '
            'fraction',
        ),
        (
            {'contraction_range': [0.0, float('inf')]},
            r'pam_fit\.contraction_range\[1\]: must be finite',
        ),
        ({'rmse_n': -1.0}, r'pam_fit\.rmse_n'),
        ({'source': 3}, r'pam_fit\.source'),
        ({'terms': ['1', 'x', 'y']}, r'pam_fit\.terms: poly23 terms are'),
        ({'rmse': 1.0}, r'pam_fit: unknown key\(s\) rmse'),
    ],
)
def test_from_dict_rejects_bad_values(changes, match):
    with pytest.raises(ConfigError, match=match):
        mf.PamFit.from_dict(good_dict(**changes))


def test_from_dict_names_missing_key_and_custom_path():
    d = good_dict()
    del d['contraction_range']
    with pytest.raises(
        ConfigError,
        match=r'muscles\.knee\.pam_fit\.contraction_range: '
        'missing',
    ):
        mf.PamFit.from_dict(d, where='muscles.knee.pam_fit')
    with pytest.raises(ConfigError, match='expected a mapping'):
        mf.PamFit.from_dict([1, 2, 3])


def test_from_dict_checks_invertibility():
    p, k = grid()
    cubic = fd.fit_surface(p, k, tondu_force(p, k), 3, 2).to_dict()
    with pytest.raises(ConfigError, match=r'pam_fit\.degree_pressure'):
        mf.PamFit.from_dict(cubic)
    assert mf.PamFit.from_dict(cubic, require_invertible=False).deg_x == 3
    with pytest.raises(ConfigError, match='not monotone'):
        mf.PamFit.from_dict(FITS['non_monotone'].to_dict())


def test_from_dict_accepts_paper_style_hand_entry():
    d = {
        'degree_pressure': 1,
        'degree_contraction': 1,
        'coefficients': [0, 3e-3, -100],
        'pressure_range_pa': [0, 600000],
        'contraction_range': [0, 0.25],
        'rmse_n': 88.2,
    }
    fit = mf.PamFit.from_dict(d)
    assert fit.source == '' and fit.coefficients == (0.0, 3e-3, -100.0)
    assert fit.pressure(3e-3 * 2e5 - 100 * 0.1, 0.1)[0] == pytest.approx(2e5, rel=1e-12)


# ---- sensitivity analysis -----------------------------------------------------------

PAPER_TABLE1 = [
    (1, 1, 88.2),
    (2, 1, 36.7),
    (2, 2, 23.2),
    (2, 3, 11.6),
    (2, 4, 7.4),
    (1, 2, 24.3),
    (1, 3, 18.4),
    (1, 4, 17.2),
]


def paper_rows():
    return [fd.SensitivityRow(dx, dy, mf.n_terms(dx, dy), r) for dx, dy, r in PAPER_TABLE1]


def test_sensitivity_table_on_exact_poly23_data():
    p, k = grid()
    rows = fd.sensitivity_table(p, k, poly23_reference(p, k))
    assert [(r.deg_x, r.deg_y) for r in rows] == list(fd.PAPER_TABLE1_PAIRS)
    assert [(dx, dy) for dx, dy, _ in PAPER_TABLE1] == list(fd.PAPER_TABLE1_PAIRS)
    by_pair = {(r.deg_x, r.deg_y): r for r in rows}
    # poly23 and poly24 contain all terms of the data; the others do not
    assert by_pair[(2, 3)].rmse_n < 1e-9 and by_pair[(2, 4)].rmse_n < 1e-9
    assert all(r.rmse_n > 1.0 for r in rows if (r.deg_x, r.deg_y) not in {(2, 3), (2, 4)})
    assert by_pair[(2, 3)].n_terms == 9 and by_pair[(1, 1)].n_terms == 3
    # a nested (larger) term set can never fit worse
    assert by_pair[(2, 2)].rmse_n <= by_pair[(2, 1)].rmse_n <= by_pair[(1, 1)].rmse_n
    # the data are exactly poly23, and poly24 gains nothing over it
    assert choose_from(rows) == (2, 3)


def choose_from(rows, **kw):
    r = fd.choose_degree(rows, **kw)
    return r.deg_x, r.deg_y


def test_sensitivity_table_custom_pairs_and_too_few_points():
    p, k = grid(5, 5)
    rows = fd.sensitivity_table(p, k, tondu_force(p, k), degree_pairs=[(1, 2), (2, 2)])
    assert [(r.deg_x, r.deg_y) for r in rows] == [(1, 2), (2, 2)]
    with pytest.raises(InputError, match='need at least'):
        fd.sensitivity_table(p[:12], k[:12], tondu_force(p, k)[:12])


def test_choose_degree_reproduces_the_papers_choice():
    assert choose_from(paper_rows()) == (2, 3)
    # 11.6 -> 7.4 N is 0.11 of the column's first RMSE (36.7 N): taken with a lower bar
    assert choose_from(paper_rows(), rel_gain=0.1) == (2, 4)
    # in the deg_x = 1 column only 88.2 -> 24.3 is a large gain
    assert choose_from(paper_rows(), max_deg_x=1) == (1, 2)
    # a small step does not hide a later large one: 40 -> 36 (0.1) then 36 -> 10 (0.65)
    rows = [
        fd.SensitivityRow(2, dy, mf.n_terms(2, dy), r)
        for dy, r in [(1, 40.0), (2, 36.0), (3, 10.0), (4, 9.5)]
    ]
    assert choose_from(rows) == (2, 3)
    with pytest.raises(InputError, match='no row'):
        fd.choose_degree(paper_rows(), max_deg_x=0)


def test_format_sensitivity_table_is_aligned():
    text = fd.format_sensitivity_table(paper_rows())
    lines = text.splitlines()
    assert len(lines) == 2 + len(PAPER_TABLE1)
    assert 'RMSE (N)' in lines[0] and 'Degree of x' in lines[0]
    assert len({len(line) for line in lines}) == 1
    for line, (dx, dy, rmse) in zip(lines[2:], PAPER_TABLE1, strict=True):
        assert line.split() == [str(dx), str(dy), str(mf.n_terms(dx, dy)), f'{rmse:g}']


# ---- characterization files ---------------------------------------------------------


def write(tmp_path, text, name='char.csv'):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_csv_write_load_round_trip(tmp_path):
    p, k = grid(4, 4)
    f = tondu_force(p, k) + 0.1
    path = tmp_path / 'out.csv'
    cc.write_characterization_csv(path, p, k, f, comment='bench 2\n\nsynthetic')
    text = path.read_text()
    assert text.startswith('# bench 2\n#\n# synthetic\npressure_pa,contraction,force_n\n')
    data = cc.load_characterization_csv(path)
    np.testing.assert_array_equal(data.pressure_pa, p)
    np.testing.assert_array_equal(data.contraction, k)
    np.testing.assert_array_equal(data.force_n, f)
    assert len(data) == p.size and data.source == str(path)


def test_csv_units_are_converted_and_comments_skipped(tmp_path):
    rows = '\n'.join(f'{100 * i},{2 * i},{10.0 * i},trial{i}' for i in range(12))
    path = write(
        tmp_path,
        f'# kPa and percent\n\n Pressure_kPa , contraction_pct,force_n,'
        f'note\n# a comment between rows\n{rows}\n',
    )
    data = cc.load_characterization_csv(path)
    np.testing.assert_allclose(data.pressure_pa, 1e5 * np.arange(12))
    np.testing.assert_allclose(data.contraction, 0.02 * np.arange(12))
    np.testing.assert_allclose(data.force_n, 10.0 * np.arange(12))
    rows = '\n'.join(f'{0.1 * i},{0.01 * i},{i}' for i in range(10))
    data = cc.load_characterization_csv(
        write(tmp_path, 'pressure_mpa,contraction,force_n\n' + rows, 'mpa.csv')
    )
    np.testing.assert_allclose(data.pressure_pa, 1e5 * np.arange(10))


def csv_text(header='pressure_pa,contraction,force_n', n=12, bad=None):
    lines = [header] + [f'{1e4 * i},{0.02 * i},{5.0 * i}' for i in range(n)]
    if bad is not None:
        lines[bad[0]] = bad[1]  # replace data row bad[0] (1-based after header)
    return '# comment line 1\n' + '\n'.join(lines) + '\n'


@pytest.mark.parametrize(
    'text, match',
    [
        (
            csv_text(header='pressure_pa,contraction'),
            'no force column; expected exactly one of force_n; found columns: pressure_pa, '
            'contraction',
        ),
        (
            csv_text(header='pressure_psi,contraction,force_n'),
            r'no pressure column; expected exactly one of pressure_pa, pressure_kpa, pressure_mpa',
        ),
        (csv_text(header='pressure_pa;contraction;force_n'), 'comma-separated'),
        (csv_text(header='pressure_pa,pressure_kpa,force_n'), 'more than one pressure column'),
        (csv_text(header='pressure_pa,contraction,force_n,force_n'), 'duplicate column'),
        # data row 5 is file line 7 (one comment line, then the header)
        (csv_text(bad=(5, '5e4,0.1,abc')), r"line 7, column 'force_n': 'abc' is not a number"),
        (csv_text(bad=(5, '5e4,nan,50')), r"line 7, column 'contraction': non-finite value"),
        (csv_text(bad=(3, '3e4,,15')), r"line 5, column 'contraction': empty cell"),
        (csv_text(bad=(4, '4e4,0.08')), r'line 6: expected 3 cells'),
        (
            csv_text(bad=(2, '2e4,12,10')),
            r"line 4, column 'contraction': contraction 12.0 is not "
            'a fraction',
        ),
        (csv_text(n=3), 'need at least 10 data rows, got 3'),
        ('# only a comment\n\n', 'no header line'),
    ],
)
def test_csv_errors_say_what_is_wrong(tmp_path, text, match):
    with pytest.raises(cc.CharacterizationError, match=match):
        cc.load_characterization_csv(write(tmp_path, text))


def test_csv_missing_file(tmp_path):
    with pytest.raises(InputError, match='not found'):
        cc.load_characterization_csv(tmp_path / 'nope.csv')
    assert issubclass(cc.CharacterizationError, InputError)


def test_csv_writer_validates(tmp_path):
    with pytest.raises(InputError, match='equal lengths'):
        cc.write_characterization_csv(tmp_path / 'x.csv', [1.0, 2.0], [0.1], [3.0, 4.0])


def test_fit_from_loaded_file(tmp_path):
    p, k = grid()
    path = tmp_path / 'tondu.csv'
    cc.write_characterization_csv(path, p, k, poly23_reference(p, k))
    data = cc.load_characterization_csv(path)
    fit = fd.fit_surface(
        data.pressure_pa, data.contraction, data.force_n, 2, 3, source=data.source
    )
    np.testing.assert_allclose(fit.coefficients, POLY23_SI, rtol=1e-9)


# ------------------------------------------------------------------ gauge pressure, types


def test_negative_gauge_pressures_are_refused():
    p, k = grid()
    with pytest.raises(InputError, match=r'pressure_pa: -300000.0 Pa at index 0 is below 0'):
        fd.fit_surface(p - 3.0e5, k, tondu_force(p, k), 2, 3)
    fit = realistic_fit()
    with pytest.raises(ConfigError, match=r'pressure_range_pa: min = -300000.0 Pa is below 0'):
        mf.PamFit(2, 3, fit.coefficients, (-3.0e5, 3.0e5), (0.0, 0.25), 1.0)
    with pytest.raises(ConfigError, match='gauge'):
        mf.PamFit.from_dict(dict(fit.to_dict(), pressure_range_pa=[-3.0e5, 3.0e5]))


def test_a_negative_pressure_line_in_a_file_is_named(tmp_path):
    path = tmp_path / 'abs.csv'
    rows = ['pressure_kpa,contraction,force_n', '0,0,0', '-1.5,0.1,3']
    path.write_text('\n'.join(rows + ['100,0.1,50'] * 10) + '\n')
    with pytest.raises(
        cc.CharacterizationError,
        match=r'abs\.csv: line 3, column '
        r"'pressure_kpa': pressure -1.5 is "
        'below 0',
    ):
        cc.load_characterization_csv(path)


def test_utf8_bom_before_the_header_is_not_part_of_a_column_name(tmp_path):
    p, k = grid(5, 5)
    path = tmp_path / 'excel.csv'
    cc.write_characterization_csv(path, p, k, tondu_force(p, k))
    path.write_bytes(b'\xef\xbb\xbf' + path.read_bytes())
    data = cc.load_characterization_csv(path)
    np.testing.assert_array_equal(data.pressure_pa, p)


@pytest.mark.parametrize(
    'call',
    [
        lambda: fd.fit_surface(np.full(30, 3.0e5), np.linspace(0, 0.2, 30), np.ones(30), 1, 1),
        lambda: fd.fit_surface(
            np.linspace(0, 3e5, 30), np.full(30, np.float32(0.1)), np.ones(30), 1, 1
        ),
        lambda: fd.fit_surface(
            np.linspace(0, 3e5, 30), np.linspace(0, 25.0, 30), np.ones(30), 1, 1
        ),
        lambda: mf.PamFit(1, 1, (0.0, 1e-3, -1.0), np.array([3e5, 1e5]), (0.0, 0.2), 1.0),
        lambda: mf.PamFit(
            1, 1, (0.0, 1e-3, -1.0), (np.float64(0.0), np.float64(500.0)), (0.0, 0.2), 1.0
        ),
        lambda: mf.PamFit(1, 1, np.array([0.0, np.inf, 1.0]), (0.0, 3e5), (0.0, 0.2), 1.0),
        lambda: mf.PamFit(1, 1, (0.0, 1e-3, -1.0), (0.0, 3e5), (0.0, 0.2), np.float64(-2.0)),
        lambda: mf.PamFit(np.int64(7), 1, (0.0,), (0.0, 3e5), (0.0, 0.2), 1.0),
        lambda: realistic_fit().force(np.float64(np.nan), 0.1),
    ],
)
def test_messages_show_numbers_not_numpy_reprs(call):
    with pytest.raises((InputError, ConfigError)) as info:
        call()
    assert 'np.' not in str(info.value) and 'array(' not in str(info.value)


@pytest.mark.parametrize('force, k', [('100', 0.1), (100.0, '0.1'), (None, 0.1), (b'1', 0.1)])
def test_text_into_the_inversion_is_an_input_error(force, k):
    for fit in (realistic_fit(), poly24_fit()):
        with pytest.raises(InputError, match='must be a number'):
            fit.pressure(force, k)
        with pytest.raises(InputError, match='expected numbers'):
            fit.pressure_batch([force], [k])
    with pytest.raises(InputError):
        realistic_fit().force(force, k)
    with pytest.raises(InputError, match='expected numbers'):
        realistic_fit().force_batch(['1.0e5'], [0.1])


def test_choose_degree_stops_where_the_rmse_levels_off():
    """A plateau (the noise floor) wins over a diminishing-returns bar set by poly21."""
    rows = [
        fd.SensitivityRow(dx, dy, mf.n_terms(dx, dy), r)
        for dx, dy, r in [(1, 1, 150.5), (2, 1, 16.8), (2, 2, 9.46), (2, 3, 4.99), (2, 4, 4.99)]
    ]
    assert choose_from(rows) == (2, 3)
    # Within 5 % of the floor counts as on it; the smallest such degree is kept.
    rows[3] = fd.SensitivityRow(2, 3, 9, 5.2)
    assert choose_from(rows) == (2, 3)
    # Still falling at the column's end: no floor shows, diminishing returns decide
    # (9.46 -> 5.5 N is less than 0.3 of poly21's 16.8 N).
    rows[3] = fd.SensitivityRow(2, 3, 9, 5.5)
    assert choose_from(rows) == (2, 2)
