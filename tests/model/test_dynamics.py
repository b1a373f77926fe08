"""Tests of the two-link leg dynamics (eqs. 8-9) against independent references.

References: Lagrange's equations derived here with sympy (in paper and in joint
coordinates), hand-computed static torques, the single-pendulum limit, energy
conservation of a numerically integrated free swing, and the parallel-axis theorem.
"""

import copy
import math
import os

import numpy as np
import pytest
import sympy as sp
import yaml
from scipy.integrate import solve_ivp

from airgait_common import conventions as cv
from airgait_common.errors import ConfigError, InputError
from airgait_control.model.dynamics import LegDynamics, LegParams, Segment

MODEL_YAML = os.path.join(
    os.path.dirname(os.path.realpath(__file__)), '..', '..', 'config', 'airgait_model.yaml'
)


@pytest.fixture(scope='module')
def cfg():
    with open(MODEL_YAML) as f:
        return yaml.safe_load(f)


@pytest.fixture(scope='module')
def dyn(cfg):
    return LegDynamics.from_dict(cfg)


def random_params(rng):
    """A random but physical two-link leg (effective segments)."""
    l1, l2 = rng.uniform(0.3, 0.5, 2)
    m1, m2 = rng.uniform(2.0, 12.0), rng.uniform(1.0, 6.0)
    d1, d2 = rng.uniform(0.2, 0.8) * l1, rng.uniform(0.2, 0.8) * l2
    i1 = m1 * (rng.uniform(0.2, 0.4) * l1) ** 2
    i2 = m2 * (rng.uniform(0.2, 0.4) * l2) ** 2
    return LegParams(Segment(l1, m1, d1, i1), Segment(l2, m2, d2, i2), rng.uniform(9.0, 10.0))


# ---------------------------------------------------------------- sympy references
def _lagrange(positions, angles_abs, coords, masses, inertias, g):
    """Euler-Lagrange left-hand sides Q_i for point masses + rigid rotations (sympy)."""
    t = sp.Symbol('t')
    T = 0
    V = 0
    for (x, y), phi, m, inertia in zip(positions, angles_abs, masses, inertias, strict=True):
        T += (
            sp.Rational(1, 2) * m * (sp.diff(x, t) ** 2 + sp.diff(y, t) ** 2)
            + sp.Rational(1, 2) * inertia * sp.diff(phi, t) ** 2
        )
        V += m * g * y
    L = T - V
    return [sp.simplify(sp.diff(sp.diff(L, sp.diff(q, t)), t) - sp.diff(L, q)) for q in coords]


@pytest.fixture(scope='module')
def sympy_models():
    """Lambdified Lagrange equations in paper (θ) and joint (q) coordinates."""
    t = sp.Symbol('t')
    m1, m2, d1, d2, i1, i2, l1, g = sp.symbols('m1 m2 d1 d2 I1 I2 l1 g', positive=True)
    consts = (m1, m2, d1, d2, i1, i2, l1, g)
    out = {}

    # Paper coordinates: θ1 from the forward horizontal, θ2 relative, y up.
    th1, th2 = sp.Function('th1')(t), sp.Function('th2')(t)
    p1 = (d1 * sp.cos(th1), d1 * sp.sin(th1))
    p2 = (l1 * sp.cos(th1) + d2 * sp.cos(th1 + th2), l1 * sp.sin(th1) + d2 * sp.sin(th1 + th2))
    eqs = _lagrange((p1, p2), (th1, th1 + th2), (th1, th2), (m1, m2), (i1, i2), g)
    out['paper'] = _lambdify(eqs, (th1, th2), consts, t)

    # Joint coordinates, derived directly from the anatomy: thigh hanging down at q = 0,
    # hip flexion swings it forward (+x), knee flexion folds the shank backward.
    qh, qk = sp.Function('qh')(t), sp.Function('qk')(t)
    u1 = (sp.sin(qh), -sp.cos(qh))
    u2 = (sp.sin(qh - qk), -sp.cos(qh - qk))
    p1 = (d1 * u1[0], d1 * u1[1])
    p2 = (l1 * u1[0] + d2 * u2[0], l1 * u1[1] + d2 * u2[1])
    eqs = _lagrange((p1, p2), (qh, qh - qk), (qh, qk), (m1, m2), (i1, i2), g)
    out['joint'] = _lambdify(eqs, (qh, qk), consts, t)
    return out


def _lambdify(eqs, coords, consts, t):
    q = sp.symbols('x0 x1')
    qd = sp.symbols('v0 v1')
    qdd = sp.symbols('a0 a1')
    subs = {}
    for c, a in zip(coords, qdd, strict=True):
        subs[sp.diff(c, t, 2)] = a
    eqs = [e.subs(subs) for e in eqs]
    subs = {sp.diff(c, t): v for c, v in zip(coords, qd, strict=True)}
    eqs = [e.subs(subs) for e in eqs]
    subs = {c: x for c, x in zip(coords, q, strict=True)}
    eqs = [e.subs(subs) for e in eqs]
    return sp.lambdify((*q, *qd, *qdd, *consts), eqs, 'math')


def _consts(params):
    th, sh = params.thigh, params.shank
    return (
        th.mass_kg,
        sh.mass_kg,
        th.com_m,
        sh.com_m,
        th.inertia_com_kgm2,
        sh.inertia_com_kgm2,
        th.length_m,
        params.gravity_mps2,
    )


def _random_states(rng, n):
    q = rng.uniform(-math.pi, math.pi, (n, 2))
    qd = rng.uniform(-8.0, 8.0, (n, 2))
    qdd = rng.uniform(-40.0, 40.0, (n, 2))
    return q, qd, qdd


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_couples_match_sympy_lagrange_paper_coordinates(sympy_models, dyn, seed):
    rng = np.random.default_rng(seed)
    params = dyn.params if seed == 0 else random_params(rng)
    model = LegDynamics(params)
    ref = sympy_models['paper']
    for th, thd, thdd in zip(*_random_states(rng, 250), strict=True):
        got = model.couples(th[0], th[1], thd[0], thd[1], thdd[0], thdd[1])
        want = ref(*th, *thd, *thdd, *_consts(params))
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize('seed', [0, 3, 4])
def test_inverse_dynamics_matches_sympy_lagrange_joint_coordinates(sympy_models, dyn, seed):
    rng = np.random.default_rng(seed)
    params = dyn.params if seed == 0 else random_params(rng)
    model = LegDynamics(params)
    ref = sympy_models['joint']
    q, qd, qdd = _random_states(rng, 250)
    for a, b, c in zip(q, qd, qdd, strict=True):
        got = model.inverse_dynamics(*a, *b, *c)
        want = ref(*a, *b, *c, *_consts(params))
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    want = [ref(*a, *b, *c, *_consts(params)) for a, b, c in zip(q, qd, qdd, strict=True)]
    np.testing.assert_allclose(
        model.inverse_dynamics_batch(q, qd, qdd), want, rtol=1e-9, atol=1e-9
    )


def test_printed_eq8_typos_are_really_typos(sympy_models, dyn):
    """The printed eq. (8), taken literally, disagrees with Lagrange; corrected, agrees."""
    p = dyn.params
    m1, m2, d1, d2 = p.thigh.mass_kg, p.shank.mass_kg, p.thigh.com_m, p.shank.com_m
    i11, i22, d21, g = (
        p.thigh.inertia_com_kgm2,
        p.shank.inertia_com_kgm2,
        p.thigh.length_m,
        p.gravity_mps2,
    )

    def printed(t1, t2, t1d, t2d, t1dd, t2dd, fix):
        a = (
            i11 * t1dd
            + i22 * t1dd
            + i22 * t2dd
            + t1dd * d1**2 * m1
            + t1dd * d2**2 * m2
            + t2dd * d2**2 * m2
            + t1dd * d21**2 * m2
            + (d2 if fix else d21) * g * m2 * math.cos(t1 + t2)
            + d1 * g * m1 * math.cos(t1)
            + d21 * g * m2 * math.cos(t1)
            - t2d**2 * d2 * d21 * m2 * math.sin(t2)
            + 2 * (t1dd if fix else t1d**2) * d2 * d21 * m2 * math.cos(t2)
            + (t2dd if fix else t2d**2) * d2 * d21 * m2 * math.cos(t2)
            - 2 * t1d * t2d * d2 * d21 * m2 * math.sin(t2)
        )
        return a

    def printed9(t1, t2, t1d, t2d, t1dd, t2dd):
        return i22 * (t1dd + t2dd) + d2 * m2 * (
            d21 * math.sin(t2) * t1d**2
            + g * math.cos(t1 + t2)
            + d2 * (t1dd + t2dd)
            + t1dd * d21 * math.cos(t2)
        )

    rng = np.random.default_rng(7)
    ref = sympy_models['paper']
    literal_err = 0.0
    for th, thd, thdd in zip(*_random_states(rng, 50), strict=True):
        args = (*th, *thd, *thdd)
        want = ref(*args, *_consts(p))
        assert printed(*args, fix=True) == pytest.approx(want[0], rel=1e-9, abs=1e-9)
        assert printed9(*args) == pytest.approx(want[1], rel=1e-9, abs=1e-9)
        assert dyn.couples(*args)[0] == pytest.approx(printed(*args, fix=True), rel=1e-9, abs=1e-9)
        literal_err = max(literal_err, abs(printed(*args, fix=False) - want[0]))
    assert literal_err > 1.0  # N·m: the literal print is far off


# ---------------------------------------------------------------- hand-computed cases
def _effective_by_hand(cfg):
    """Effective m, COM, I_com of thigh and shank from the YAML, by hand."""
    out = {}
    for seg in ('thigh', 'shank'):
        h, o = cfg['leg'][seg], cfg['orthosis'][seg]
        m = h['mass_kg'] + o['mass_kg']
        c = (h['mass_kg'] * h['com_m'] + o['mass_kg'] * o['com_m']) / m
        i = (
            h['inertia_com_kgm2']
            + h['mass_kg'] * (h['com_m'] - c) ** 2
            + o['inertia_com_kgm2']
            + o['mass_kg'] * (o['com_m'] - c) ** 2
        )
        out[seg] = (m, c, i)
    return out


def test_effective_segments_from_config(cfg, dyn):
    eff = _effective_by_hand(cfg)
    for seg in ('thigh', 'shank'):
        s = getattr(dyn.params, seg)
        assert (s.mass_kg, s.com_m, s.inertia_com_kgm2) == pytest.approx(eff[seg], rel=1e-12)
        assert s.length_m == cfg['leg'][seg]['length_m']
    assert dyn.params.gravity_mps2 == cfg['leg']['gravity_mps2']


def test_parallel_axis_combination_by_hand():
    a = Segment(0.4, 2.0, 0.1, 0.01)
    b = Segment(0.4, 1.0, 0.3, 0.005)
    c = a.combined(b)
    assert c.length_m == 0.4
    assert c.mass_kg == pytest.approx(3.0)
    assert c.com_m == pytest.approx(0.5 / 3.0)
    # Inertia about the COM: 0.01 + 2 (1/15)² + 0.005 + 1 (2/15)² = 0.015 + 6/225
    assert c.inertia_com_kgm2 == pytest.approx(0.015 + 6.0 / 225.0, rel=1e-12)
    # Same thing about the proximal joint: Σ (I + m c²) = m c² + I.
    about_joint = 0.01 + 2.0 * 0.1**2 + 0.005 + 1.0 * 0.3**2
    assert c.inertia_com_kgm2 + c.mass_kg * c.com_m**2 == pytest.approx(about_joint)
    # A massless partner changes nothing.
    z = a.combined(Segment(0.4, 0.0, 0.2, 0.0))
    assert (z.mass_kg, z.com_m, z.inertia_com_kgm2) == pytest.approx((2.0, 0.1, 0.01))


def test_static_gravity_torques_by_hand(cfg, dyn):
    eff = _effective_by_hand(cfg)
    m1, d1, _ = eff['thigh']
    m2, d2, _ = eff['shank']
    l1, g = cfg['leg']['thigh']['length_m'], cfg['leg']['gravity_mps2']
    # Leg straight, hanging: no torque, at rest or as computed by inverse dynamics.
    assert dyn.gravity(0.0, 0.0) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert dyn.inverse_dynamics(0, 0, 0, 0, 0, 0) == pytest.approx((0.0, 0.0), abs=1e-12)
    # Thigh horizontal forward, knee straight: the whole leg is a horizontal cantilever.
    tau = dyn.gravity(math.pi / 2, 0.0)
    assert tau[0] == pytest.approx((m1 * d1 + m2 * (l1 + d2)) * g, rel=1e-12)
    assert tau[1] == pytest.approx(-m2 * d2 * g, rel=1e-12)  # hold it up: extension torque
    # Thigh horizontal forward, shank hanging vertically: the shank pulls at the knee only.
    tau = dyn.gravity(math.pi / 2, math.pi / 2)
    assert tau[0] == pytest.approx((m1 * d1 + m2 * l1) * g, rel=1e-12)
    assert tau[1] == pytest.approx(0.0, abs=1e-12)
    # Thigh vertical, knee flexed 90°: shank horizontal backward, needs flexion torque.
    tau = dyn.gravity(0.0, math.pi / 2)
    assert tau[1] == pytest.approx(m2 * d2 * g, rel=1e-12)
    assert tau[0] == pytest.approx(-m2 * d2 * g, rel=1e-12)  # shank COM behind the hip
    assert dyn.inverse_dynamics(0.3, 0.7, 0, 0, 0, 0) == pytest.approx(dyn.gravity(0.3, 0.7))


def test_single_pendulum_limit():
    th = Segment(0.45, 5.0, 0.2, 0.08)
    tiny = Segment(0.4, 1e-9, 0.2, 1e-11)
    model = LegDynamics(LegParams(th, tiny, 9.81))
    inertia_hip = 0.08 + 5.0 * 0.2**2
    rng = np.random.default_rng(11)
    for _ in range(100):
        t1, t2, t1d, t2d, t1dd, t2dd = rng.uniform(-3, 3, 6)
        c1, c2 = model.couples(t1, t2, t1d, t2d, t1dd, t2dd)
        assert c1 == pytest.approx(inertia_hip * t1dd + 5.0 * 9.81 * 0.2 * math.cos(t1), abs=1e-6)
        assert c2 == pytest.approx(0.0, abs=1e-6)


# ---------------------------------------------------------------- structure
def test_mass_matrix_symmetric_positive_definite_and_consistent(dyn):
    rng = np.random.default_rng(5)
    for qh, qk in rng.uniform(-math.pi, math.pi, (300, 2)):
        m11, m12, m22 = dyn.mass_matrix(qh, qk)
        m = np.array([[m11, m12], [m12, m22]])
        assert np.all(np.linalg.eigvalsh(m) > 0.0)
        # Columns of M from inverse dynamics: τ(e_j) - τ(0) at zero rates.  Symmetry of
        # these is a property of the physics, not of how mass_matrix is written.
        tau0 = np.array(dyn.inverse_dynamics(qh, qk, 0, 0, 0, 0))
        col0 = np.array(dyn.inverse_dynamics(qh, qk, 0, 0, 1, 0)) - tau0
        col1 = np.array(dyn.inverse_dynamics(qh, qk, 0, 0, 0, 1)) - tau0
        np.testing.assert_allclose(np.column_stack((col0, col1)), m, rtol=1e-10, atol=1e-10)
        assert col0[1] == pytest.approx(col1[0], rel=1e-12)


def test_m_qdd_plus_h_is_inverse_dynamics(dyn):
    rng = np.random.default_rng(6)
    q, qd, qdd = _random_states(rng, 300)
    for a, b, c in zip(q, qd, qdd, strict=True):
        m11, m12, m22 = dyn.mass_matrix(*a)
        h = dyn.bias(*a, *b)
        want = (m11 * c[0] + m12 * c[1] + h[0], m12 * c[0] + m22 * c[1] + h[1])
        assert dyn.inverse_dynamics(*a, *b, *c) == pytest.approx(want, rel=1e-12, abs=1e-9)


def test_gravity_is_gradient_of_potential_energy(dyn):
    rng = np.random.default_rng(8)
    eps = 1e-6
    for qh, qk in rng.uniform(-math.pi, math.pi, (100, 2)):
        grad = (
            (dyn.potential_energy(qh + eps, qk) - dyn.potential_energy(qh - eps, qk)) / (2 * eps),
            (dyn.potential_energy(qh, qk + eps) - dyn.potential_energy(qh, qk - eps)) / (2 * eps),
        )
        assert dyn.gravity(qh, qk) == pytest.approx(grad, rel=1e-7, abs=1e-7)


def test_potential_energy_by_hand(cfg, dyn):
    eff = _effective_by_hand(cfg)
    m1, d1, _ = eff['thigh']
    m2, d2, _ = eff['shank']
    l1, g = cfg['leg']['thigh']['length_m'], cfg['leg']['gravity_mps2']
    assert dyn.potential_energy(0, 0) == pytest.approx(-(m1 * d1 + m2 * (l1 + d2)) * g)
    assert dyn.potential_energy(math.pi / 2, 0) == pytest.approx(0.0, abs=1e-12)
    assert dyn.potential_energy(math.pi / 2, math.pi / 2) == pytest.approx(-m2 * d2 * g)


def test_joint_vs_paper_coordinates(dyn):
    rng = np.random.default_rng(9)
    q, qd, qdd = _random_states(rng, 300)
    for a, b, c in zip(q, qd, qdd, strict=True):
        th1, th2 = cv.paper_angles(*a)
        th1d, th2d = cv.paper_rates(*b)
        th1dd, th2dd = cv.paper_rates(*c)
        c1, c2 = dyn.couples(th1, th2, th1d, th2d, th1dd, th2dd)
        want = cv.joint_torques(c1, c2)
        assert dyn.inverse_dynamics(*a, *b, *c) == pytest.approx(want, rel=1e-12, abs=1e-9)
    # Straight hanging leg in paper coordinates is θ1 = -π/2, θ2 = 0: no couples.
    assert dyn.couples(-math.pi / 2, 0, 0, 0, 0, 0) == pytest.approx((0, 0), abs=1e-12)


def test_forward_inverse_round_trip(dyn):
    rng = np.random.default_rng(10)
    q, qd, qdd = _random_states(rng, 300)
    for a, b, c in zip(q, qd, qdd, strict=True):
        tau = dyn.inverse_dynamics(*a, *b, *c)
        assert dyn.forward_dynamics(a, b, tau) == pytest.approx(tuple(c), rel=1e-9, abs=1e-9)
    tau = dyn.inverse_dynamics_batch(q, qd, qdd)
    np.testing.assert_allclose(dyn.forward_dynamics_batch(q, qd, tau), qdd, rtol=1e-9, atol=1e-9)


def test_free_swing_conserves_energy(dyn):
    def rhs(_t, x):
        return (x[2], x[3], *dyn.forward_dynamics(x[0:2], x[2:4], (0.0, 0.0)))

    def energy(x):
        return dyn.kinetic_energy(*x) + dyn.potential_energy(x[0], x[1])

    x0 = (0.9, 1.2, 2.0, -3.0)
    sol = solve_ivp(
        rhs,
        (0.0, 3.0),
        x0,
        method='DOP853',
        rtol=1e-10,
        atol=1e-12,
        dense_output=False,
        t_eval=np.linspace(0.0, 3.0, 301),
    )
    assert sol.success
    e = np.array([energy(x) for x in sol.y.T])
    scale = abs(energy(x0)) + dyn.kinetic_energy(*x0)
    assert np.max(np.abs(e - e[0])) < 1e-7 * scale
    # And it is a real swing, not a leg at rest.
    assert np.ptp(sol.y[1]) > 0.5


def test_work_energy_with_torque(dyn):
    """With a constant torque τ the energy grows by ∫ τ·qd dt = τ·Δq."""
    tau = (3.0, -2.0)

    def rhs(_t, x):
        return (x[2], x[3], *dyn.forward_dynamics(x[0:2], x[2:4], tau))

    x0 = np.array((0.2, 0.5, 0.0, 0.0))
    sol = solve_ivp(rhs, (0.0, 1.5), x0, method='DOP853', rtol=1e-10, atol=1e-12)
    x1 = sol.y[:, -1]

    def energy(x):
        return dyn.kinetic_energy(*x) + dyn.potential_energy(x[0], x[1])

    work = tau[0] * (x1[0] - x0[0]) + tau[1] * (x1[1] - x0[1])
    assert energy(x1) - energy(x0) == pytest.approx(work, abs=1e-7)


def test_batch_matches_scalar(dyn):
    rng = np.random.default_rng(12)
    q, qd, qdd = _random_states(rng, 200)
    tau = rng.uniform(-50, 50, (200, 2))
    rows = list(zip(q, qd, qdd, tau, strict=True))
    np.testing.assert_allclose(
        dyn.inverse_dynamics_batch(q, qd, qdd),
        [dyn.inverse_dynamics(*a, *b, *c) for a, b, c, _ in rows],
        rtol=1e-13,
        atol=1e-12,
    )
    np.testing.assert_allclose(
        dyn.mass_matrix_batch(q), [dyn.mass_matrix(*a) for a in q], rtol=1e-14
    )
    np.testing.assert_allclose(
        dyn.bias_batch(q, qd), [dyn.bias(*a, *b) for a, b, _, _ in rows], rtol=1e-13, atol=1e-12
    )
    np.testing.assert_allclose(
        dyn.gravity_batch(q), [dyn.gravity(*a) for a in q], rtol=1e-13, atol=1e-12
    )
    np.testing.assert_allclose(
        dyn.forward_dynamics_batch(q, qd, tau),
        [dyn.forward_dynamics(a, b, t) for a, b, _, t in rows],
        rtol=1e-12,
        atol=1e-11,
    )
    np.testing.assert_allclose(
        dyn.kinetic_energy_batch(q, qd),
        [dyn.kinetic_energy(*a, *b) for a, b, _, _ in rows],
        rtol=1e-13,
    )
    np.testing.assert_allclose(
        dyn.potential_energy_batch(q),
        [dyn.potential_energy(*a) for a in q],
        rtol=1e-13,
        atol=1e-12,
    )


def test_scaled_params_scale_torques(dyn):
    """Every term is linear in masses and inertias: scaling both by f scales τ by f."""
    f = 1.1
    scaled = LegDynamics(dyn.params.scaled(f, f))
    assert scaled.params.thigh.com_m == dyn.params.thigh.com_m
    assert scaled.params.shank.mass_kg == pytest.approx(f * dyn.params.shank.mass_kg)
    rng = np.random.default_rng(13)
    q, qd, qdd = _random_states(rng, 50)
    for a, b, c in zip(q, qd, qdd, strict=True):
        want = tuple(f * x for x in dyn.inverse_dynamics(*a, *b, *c))
        assert scaled.inverse_dynamics(*a, *b, *c) == pytest.approx(want, rel=1e-12, abs=1e-9)
    # Inertia alone leaves statics unchanged.
    only_i = LegDynamics(dyn.params.scaled(inertia_factor=2.0))
    assert only_i.gravity(0.4, 0.9) == pytest.approx(dyn.gravity(0.4, 0.9))
    with pytest.raises(InputError, match='mass_factor'):
        dyn.params.scaled(mass_factor=0.0)
    with pytest.raises(InputError, match='inertia_factor'):
        dyn.params.scaled(inertia_factor=float('nan'))


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize('bad', [float('nan'), float('inf'), -float('inf')])
def test_non_finite_input_raises_input_error(dyn, bad):
    with pytest.raises(InputError):
        dyn.inverse_dynamics(bad, 0, 0, 0, 0, 0)
    with pytest.raises(InputError):
        dyn.inverse_dynamics(0, 0, 0, bad, 0, 0)
    with pytest.raises(InputError):
        dyn.inverse_dynamics(0, 0, 0, 0, 0, bad)
    with pytest.raises(InputError):
        dyn.forward_dynamics((0, bad), (0, 0), (0, 0))
    with pytest.raises(InputError):
        dyn.forward_dynamics((0, 0), (0, 0), (bad, 0))
    with pytest.raises(InputError):
        dyn.couples(0, bad, 0, 0, 0, 0)
    with pytest.raises(InputError):
        dyn.mass_matrix(0, bad)
    with pytest.raises(InputError):
        dyn.gravity(bad, 0)
    with pytest.raises(InputError):
        dyn.potential_energy(bad, 0)
    with pytest.raises(InputError):
        dyn.inverse_dynamics_batch([[0, bad]], [[0, 0]], [[0, 0]])


def test_batch_shape_errors(dyn):
    with pytest.raises(InputError, match='shape'):
        dyn.inverse_dynamics_batch(np.zeros(2), np.zeros(2), np.zeros(2))
    with pytest.raises(InputError, match='shape'):
        dyn.inverse_dynamics_batch(np.zeros((3, 2)), np.zeros((2, 2)), np.zeros((3, 2)))
    with pytest.raises(InputError, match='shape'):
        dyn.forward_dynamics_batch(np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((4, 2)))


# ---------------------------------------------------------------- configuration
def _with(cfg, path, value):
    out = copy.deepcopy(cfg)
    node = out
    keys = path.split('.')
    for k in keys[:-1]:
        node = node[k]
    if value is _DELETE:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return out


_DELETE = object()


@pytest.mark.parametrize(
    'path, value, match',
    [
        ('leg.thigh.mass_kg', _DELETE, r'leg\.thigh\.mass_kg: missing'),
        ('leg.thigh.mass_kg', -1.0, r'leg\.thigh\.mass_kg'),
        ('leg.shank.mass_kg', 0.0, r'leg\.shank\.mass_kg'),
        ('leg.shank.length_m', 0.0, r'leg\.shank\.length_m'),
        ('leg.thigh.com_m', 0.5, r'leg\.thigh\.com_m'),
        ('leg.thigh.com_m', -0.01, r'leg\.thigh\.com_m'),
        ('leg.shank.inertia_com_kgm2', 0.0, r'leg\.shank\.inertia_com_kgm2'),
        ('leg.shank.inertia_com_kgm2', 55.0, r'leg\.shank\.inertia_com_kgm2.*unit'),
        (
            'leg.thigh.inertia_com_kgm2',
            'heavy',
            r'leg\.thigh\.inertia_com_kgm2: expected a number',
        ),
        ('leg.gravity_mps2', 981.0, r'leg\.gravity_mps2'),
        ('leg.gravity_mps2', _DELETE, r'leg\.gravity_mps2: missing'),
        ('leg.thigh.mass', 7.0, r'leg\.thigh\.mass: unknown key'),
        ('orthosis.thigh.mass_kg', -0.5, r'orthosis\.thigh\.mass_kg'),
        ('orthosis.shank.com_m', 0.5, r'orthosis\.shank\.com_m'),
        ('orthosis.shank.length_m', 0.43, r'orthosis\.shank\.length_m: not allowed'),
        ('orthosis.thigh', _DELETE, r'orthosis\.thigh: missing'),
        ('orthosis', _DELETE, r'orthosis: missing'),
        ('leg.shank', 3.0, r'leg\.shank: expected a mapping'),
    ],
)
def test_bad_config_names_the_key(cfg, path, value, match):
    with pytest.raises(ConfigError, match=match):
        LegParams.from_dict(_with(cfg, path, value))


def test_massless_orthosis_is_allowed(cfg):
    c = _with(cfg, 'orthosis.thigh', {'mass_kg': 0.0, 'com_m': 0.2, 'inertia_com_kgm2': 0.0})
    p = LegParams.from_dict(c)
    h = cfg['leg']['thigh']
    assert (p.thigh.mass_kg, p.thigh.com_m, p.thigh.inertia_com_kgm2) == pytest.approx(
        (h['mass_kg'], h['com_m'], h['inertia_com_kgm2'])
    )
    with pytest.raises(ConfigError, match=r'orthosis\.thigh\.inertia_com_kgm2'):
        LegParams.from_dict(_with(c, 'orthosis.thigh.inertia_com_kgm2', 0.01))


def test_where_prefix_in_messages(cfg):
    wrapped = {'model': _with(cfg, 'leg.thigh.mass_kg', -1.0)}
    with pytest.raises(ConfigError, match=r'model\.leg\.thigh\.mass_kg'):
        LegParams.from_dict(wrapped['model'], 'model')
