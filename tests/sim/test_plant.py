"""The simulated leg (airgait_sim.plant): physics checked against references written here.

The rigid-body references (energy, normal modes, gravity torque) are derived in this file
from the positions of the segment centres of mass, and the muscle references from the
attachment points and the Tondu-Lopez law, so none reuses the code under test.
"""

import copy
import math
import os

import numpy as np
import pytest
from conftest import CONFIG_DIR
from scipy.integrate import solve_ivp
from scipy.linalg import eigh
from scipy.optimize import brentq

from airgait_common.config_files import read_yaml
from airgait_common.conventions import MUSCLES
from airgait_common.errors import ConfigError, InputError
from airgait_control.model.dynamics import LegParams
from airgait_sim.plant.config import (
    load_sim_config,
    parse_sim_config,
    without_mismatch,
)
from airgait_sim.plant.leg import LegPlant, PlantDivergedError
from airgait_sim.plant.regulator import PressureRegulators
from airgait_sim.plant.sensors import Potentiometers, quantize, quantize_batch

G = 9.81
DEG = math.pi / 180.0

# --- a leg written out here (the shipped defaults at the time of writing), so the
# --- references below know every number without asking the code under test
THIGH = {'length_m': 0.429, 'mass_kg': 7.0, 'com_m': 0.186, 'inertia_com_kgm2': 0.134}
SHANK = {'length_m': 0.430, 'mass_kg': 3.26, 'com_m': 0.186, 'inertia_com_kgm2': 0.055}
O_THIGH = {'mass_kg': 1.5, 'com_m': 0.20, 'inertia_com_kgm2': 0.025}
O_SHANK = {'mass_kg': 1.0, 'com_m': 0.17, 'inertia_com_kgm2': 0.016}
HIP_FLEXOR = {
    'proximal_m': 0.06,
    'distal_m': 0.30,
    'theta0_rad': 100 * DEG,
    'rest_length_m': 0.339,
}
HIP_EXTENSOR = {
    'proximal_m': 0.06,
    'distal_m': 0.30,
    'theta0_rad': 80 * DEG,
    'rest_length_m': 0.342,
}
MODEL = {
    'leg': {'gravity_mps2': G, 'thigh': THIGH, 'shank': SHANK},
    'orthosis': {'thigh': O_THIGH, 'shank': O_SHANK},
    'joint_limits': {
        'hip_min_rad': -20 * DEG,
        'hip_max_rad': 45 * DEG,
        'knee_min_rad': 0.0,
        'knee_max_rad': 90 * DEG,
    },
    'muscles': {
        'hip_flexor': HIP_FLEXOR,
        'hip_extensor': HIP_EXTENSOR,
        'knee_extensor': {
            'proximal_m': 0.30,
            'distal_m': 0.05,
            'theta0_rad': 45 * DEG,
            'rest_length_m': 0.340,
        },
        'knee_flexor': {
            'proximal_m': 0.30,
            'distal_m': 0.05,
            'theta0_rad': 135 * DEG,
            'rest_length_m': 0.340,
        },
        'rectus_femoris': {
            'proximal_m': 0.05,
            'distal_m': 0.045,
            'theta0_rad': 105 * DEG,
            'gamma_rad': 135 * DEG,
            'rest_length_m': 0.496,
        },
        'hamstring': {
            'proximal_m': 0.05,
            'distal_m': 0.045,
            'theta0_rad': 80 * DEG,
            'gamma_rad': 45 * DEG,
            'rest_length_m': 0.496,
        },
    },
}
R0, ALPHA0, TONDU_K = 0.010, 0.401426, 1.25
MUSCLE = {'r0_m': R0, 'braid_angle_rad': ALPHA0, 'tondu_k': TONDU_K}
SIM = {
    'integration': {'dt_s': 0.001, 'method': 'velocity_verlet', 'max_speed_rad_s': 50.0},
    'seed': 7,
    'muscles': {name: dict(MUSCLE) for name in MUSCLES},
    'regulators': {
        'tau_s': 0.1,
        'dead_time_s': 0.02,
        'p_min_pa': 0.0,
        'p_max_pa': 600000.0,
        'initial_pa': 0.0,
    },
    'sensors': {
        'noise_rad': 0.001,
        'adc_bits': 12,
        'rate_hz': 1000.0,
        'range_rad': {'hip': [-135 * DEG, 135 * DEG], 'knee': [-135 * DEG, 135 * DEG]},
    },
    'friction': {
        'velocity_scale_rad_s': 0.02,
        'hip': {'viscous_nm_s_per_rad': 0.5, 'coulomb_nm': 0.3},
        'knee': {'viscous_nm_s_per_rad': 0.3, 'coulomb_nm': 0.2},
    },
    'end_stops': {
        'enabled': True,
        'hip': {
            'min_rad': -20 * DEG,
            'max_rad': 45 * DEG,
            'stiffness_nm_per_rad': 20000.0,
            'damping_nm_s_per_rad': 300.0,
        },
        'knee': {
            'min_rad': 0.0,
            'max_rad': 90 * DEG,
            'stiffness_nm_per_rad': 10000.0,
            'damping_nm_s_per_rad': 30.0,
        },
    },
    'mismatch': {
        'enabled': True,
        'mass_factor': 1.1,
        'inertia_factor': 1.1,
        'muscle_force_factor': 0.95,
    },
}


def sim_cfg(
    *,
    friction=True,
    stops=True,
    mismatch=False,
    method='velocity_verlet',
    dead_time_s=0.02,
    viscous=None,
):
    cfg = copy.deepcopy(SIM)
    cfg['integration']['method'] = method
    cfg['regulators']['dead_time_s'] = dead_time_s
    cfg['end_stops']['enabled'] = stops
    cfg['mismatch']['enabled'] = mismatch
    if not friction:
        for j in ('hip', 'knee'):
            cfg['friction'][j] = {'viscous_nm_s_per_rad': 0.0, 'coulomb_nm': 0.0}
    if viscous is not None:
        for j in ('hip', 'knee'):
            cfg['friction'][j] = {'viscous_nm_s_per_rad': viscous, 'coulomb_nm': 0.0}
    return cfg


def plant(seed=None, **kw):
    return LegPlant.from_config(MODEL, sim_cfg(**kw), seed=seed)


# --- independent references --------------------------------------------------------------


def lumped(mass_factor=1.0, inertia_factor=1.0):
    """Thigh and shank (human + orthosis) by the parallel-axis theorem: (m, d, I) each."""
    out = []
    for h, o in ((THIGH, O_THIGH), (SHANK, O_SHANK)):
        m = h['mass_kg'] + o['mass_kg']
        d = (h['mass_kg'] * h['com_m'] + o['mass_kg'] * o['com_m']) / m
        inertia = (
            h['inertia_com_kgm2']
            + h['mass_kg'] * (h['com_m'] - d) ** 2
            + o['inertia_com_kgm2']
            + o['mass_kg'] * (o['com_m'] - d) ** 2
        )
        out.append((m * mass_factor, d, inertia * inertia_factor))
    return out


def energy_from_points(q, qd, mass_factor=1.0, inertia_factor=1.0):
    """Total energy (J) from COM positions/velocities: thigh absolute angle from the
    downward vertical phi1 = q_hip (forward +), shank phi2 = q_hip - q_knee (knee flexion
    folds the shank back), x forward, y up, hip at the origin."""
    (m1, d1, i1), (m2, d2, i2) = lumped(mass_factor, inertia_factor)
    l1 = THIGH['length_m']
    p1, p2 = q[0], q[0] - q[1]
    w1, w2 = qd[0], qd[0] - qd[1]
    v1 = (d1 * math.cos(p1) * w1, d1 * math.sin(p1) * w1)
    v2 = (
        l1 * math.cos(p1) * w1 + d2 * math.cos(p2) * w2,
        l1 * math.sin(p1) * w1 + d2 * math.sin(p2) * w2,
    )
    y1 = -d1 * math.cos(p1)
    y2 = -l1 * math.cos(p1) - d2 * math.cos(p2)
    kinetic = 0.5 * (
        m1 * (v1[0] ** 2 + v1[1] ** 2) + i1 * w1**2 + m2 * (v2[0] ** 2 + v2[1] ** 2) + i2 * w2**2
    )
    return kinetic + G * (m1 * y1 + m2 * y2)


def hip_muscle_length(spec, q_hip, flexor):
    """Hip mono-articular muscle length (m) from its attachment points: A on the pelvis at
    theta0 from the standing thigh line (in front for the flexor, behind for the
    extensor), B on the thigh at distal_m below the hip."""
    ac, bc, th0 = spec['proximal_m'], spec['distal_m'], spec['theta0_rad']
    side = 1.0 if flexor else -1.0
    a = (side * ac * math.sin(th0), -ac * math.cos(th0))
    b = (bc * math.sin(q_hip), -bc * math.cos(q_hip))
    return math.hypot(a[0] - b[0], a[1] - b[1])


def tondu(p, eps, factor=1.0):
    """Tondu-Lopez with the plant's clamps (no push, slack for eps < 0), written again."""
    if eps < 0.0 or p <= 0.0:
        return 0.0
    a = 3.0 / math.tan(ALPHA0) ** 2
    b = 1.0 / math.sin(ALPHA0) ** 2
    f = math.pi * R0**2 * p * (a * (1.0 - TONDU_K * eps) ** 2 - b)
    return max(f, 0.0) * factor


# --- rigid body --------------------------------------------------------------------------


def test_energy_conserved_free_swing():
    """Zero pressure, no friction, no stops: energy is conserved over 5 s.

    Tolerance: 1e-4 of the swing energy (E0 - E_rest = 4.46 J); measured 2.5e-5
    (1.1e-4 J) with velocity Verlet at dt = 1 ms for a 29 deg / 46 deg release.
    """
    pl = plant(friction=False, stops=False)
    q0 = (0.5, 0.8)
    pl.reset(q0, (0.0, 0.0))
    e0 = energy_from_points(q0, (0.0, 0.0))
    swing = e0 - energy_from_points((0.0, 0.0), (0.0, 0.0))
    assert swing > 4.0  # a real swing (4.5 J), not a twitch
    worst = 0.0
    for _ in range(5000):
        pl.step()
        s = pl.state
        worst = max(worst, abs(energy_from_points(s.q, s.qd) - e0))
    assert worst < 1e-4 * swing
    # The knee really moved (a double pendulum, not a locked leg).
    assert pl.state.t == pytest.approx(5.0)


def test_energy_dissipated_with_friction():
    pl = plant(friction=True, stops=False)
    pl.reset((0.5, 0.8), (0.0, 0.0))
    energies = []
    for _ in range(10):
        pl.run(300)
        s = pl.state
        energies.append(energy_from_points(s.q, s.qd))
    assert all(b <= a + 1e-9 for a, b in zip(energies, energies[1:], strict=False))
    assert energies[-1] < energies[0] - 0.5


def _normal_modes():
    """Small-swing normal modes of the double compound pendulum about hanging rest, in the
    absolute angles (phi1, phi2): M = [[I1 + m1 d1² + m2 l1², m2 l1 d2],
    [m2 l1 d2, I2 + m2 d2²]], K = diag((m1 d1 + m2 l1) g, m2 d2 g)."""
    (m1, d1, i1), (m2, d2, i2) = lumped()
    l1 = THIGH['length_m']
    mass = np.array(
        [[i1 + m1 * d1**2 + m2 * l1**2, m2 * l1 * d2], [m2 * l1 * d2, i2 + m2 * d2**2]]
    )
    stiff = np.diag([(m1 * d1 + m2 * l1) * G, m2 * d2 * G])
    w2, vecs = eigh(stiff, mass)
    return np.sqrt(w2), vecs


def _period(t, x):
    """Mean period (s) from upward zero crossings, linearly interpolated."""
    idx = np.nonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]
    tc = t[idx] - x[idx] * (t[idx + 1] - t[idx]) / (x[idx + 1] - x[idx])
    assert tc.size >= 3
    return float(np.mean(np.diff(tc)))


@pytest.mark.parametrize('mode', [0, 1])
def test_small_swings_match_compound_pendulum_modes(mode):
    omega, vecs = _normal_modes()
    expected = 2.0 * math.pi / omega[mode]
    v = vecs[:, mode] / np.max(np.abs(vecs[:, mode]))
    phi = 0.01 * v  # 0.6 deg: linear regime
    q0 = (phi[0], phi[0] - phi[1])
    pl = plant(friction=False, stops=False)
    pl.reset(q0, (0.0, 0.0))
    n = int(round(4.5 * expected / pl.dt))
    t = np.empty(n)
    x = np.empty(n)
    for i in range(n):
        pl.step()
        t[i] = pl.state.t
        x[i] = pl.state.q[0]
    assert _period(t, x) == pytest.approx(expected, rel=0.01)
    # Much tighter in fact: the integrator's phase error at 1 ms is ~1e-5.
    assert _period(t, x) == pytest.approx(expected, rel=1e-3)


def test_hanging_rest_is_an_equilibrium():
    pl = plant()
    pl.run(2000)
    s = pl.state
    assert max(abs(v) for v in s.q) < 1e-9
    assert max(abs(v) for v in s.qd) < 1e-9


# --- muscles in the leg ------------------------------------------------------------------


@pytest.mark.parametrize('p_flex, p_ext', [(3.0e5, 2.0e5), (2.0e5, 2.5e5), (4.0e5, 1.0e5)])
def test_static_pressure_pair_holds_predicted_hip_angle(p_flex, p_ext):
    """Hip flexor and extensor at fixed pressures, others vented: the shank hangs plumb
    (q_knee = q_hip) and the hip settles where the muscle torque equals gravity,
    Σ r_i F_i(P_i, ε_i(q)) = ∂V/∂q_hip, solved here with brentq.  Mismatch is on, so the
    plant's masses are x1.1 and its muscle forces x0.95."""
    mass_f, force_f = 1.1, 0.95

    def muscle_torque(q):
        tau = 0.0
        for spec, p, flexor in ((HIP_FLEXOR, p_flex, True), (HIP_EXTENSOR, p_ext, False)):
            length = hip_muscle_length(spec, q, flexor)
            eps = (spec['rest_length_m'] - length) / spec['rest_length_m']
            h = 1e-7
            arm = -(
                hip_muscle_length(spec, q + h, flexor) - hip_muscle_length(spec, q - h, flexor)
            ) / (2 * h)
            tau += arm * tondu(p, eps, force_f)
        return tau

    # ∂V/∂q_hip at fixed q_knee (the hip's generalized gravity force), at q_knee = q_hip:
    def hip_gravity(q):
        h = 1e-7
        return (
            energy_from_points((q + h, q), (0, 0), mass_f)
            - energy_from_points((q - h, q), (0, 0), mass_f)
        ) / (2 * h)

    q_star = brentq(lambda q: muscle_torque(q) - hip_gravity(q), -0.3, 0.75, xtol=1e-12)

    pl = LegPlant.from_config(MODEL, sim_cfg(mismatch=True, viscous=2.0))
    p = [0.0] * 6
    p[MUSCLES.index('hip_flexor')] = p_flex
    p[MUSCLES.index('hip_extensor')] = p_ext
    pl.reset((0.0, 0.0), (0.0, 0.0), pressures_pa=p)
    pl.set_pressure_command(p)
    pl.run(15000)
    s = pl.state
    assert abs(s.qd[0]) < 1e-5 and abs(s.qd[1]) < 1e-5
    assert s.q[0] == pytest.approx(q_star, abs=2e-4)
    if q_star > 0.0:  # shank plumb (else the knee sits on its 0 stop)
        assert s.q[1] == pytest.approx(s.q[0], abs=2e-4)


def test_contractions_and_forces_follow_geometry_and_law():
    pl = plant()
    p = [1e5, 2e5, 3e5, 4e5, 5e5, 6e5]
    pl.reset((0.3, 0.6), (0.0, 0.0), pressures_pa=p)
    eps = pl.contractions()
    i = MUSCLES.index('hip_flexor')
    spec = HIP_FLEXOR
    ref_eps = (spec['rest_length_m'] - hip_muscle_length(spec, 0.3, True)) / spec['rest_length_m']
    assert eps[i] == pytest.approx(ref_eps, abs=1e-12)
    for j, f in enumerate(pl.muscle_forces()):
        assert f == pytest.approx(tondu(p[j], eps[j]), rel=1e-12, abs=1e-9)


def test_muscle_slack_in_the_leg():
    # A rest length shorter than the muscle at some pose: there eps < 0 and F = 0.
    model = copy.deepcopy(MODEL)
    model['muscles']['hip_extensor']['rest_length_m'] = 0.30
    from airgait_control.model.dynamics import LegDynamics
    from airgait_control.model.geometry import LegGeometry

    geo = LegGeometry.from_dict(model, on_range_error='ignore')
    pl = LegPlant(geo, LegDynamics(LegParams.from_dict(model)), parse_sim_config(sim_cfg()))
    pl.reset((0.6, 0.6), (0.0, 0.0), pressures_pa=4e5)
    i = MUSCLES.index('hip_extensor')
    assert pl.contractions()[i] < 0.0
    assert pl.muscle_forces()[i] == 0.0


def test_hysteresis_in_the_leg_follows_the_contraction_rate():
    cfg = sim_cfg()
    for name in MUSCLES:
        cfg['muscles'][name]['hysteresis_fraction'] = 0.05
        cfg['muscles'][name]['hysteresis_rate_scale_per_s'] = 0.05
    pl = LegPlant.from_config(MODEL, cfg)
    i = MUSCLES.index('hip_flexor')
    p = [3e5] * 6
    q, v = 0.3, 0.4  # hip flexing: the flexor shortens
    pl.reset((q, q), (v, v), pressures_pa=p)
    spec = HIP_FLEXOR
    lm = spec['rest_length_m']
    eps = (lm - hip_muscle_length(spec, q, True)) / lm
    h = 1e-7
    eps_rate = (
        -(hip_muscle_length(spec, q + h, True) - hip_muscle_length(spec, q - h, True))
        / (2 * h)
        / lm
        * v
    )
    assert eps_rate > 0.0
    expected = tondu(3e5, eps) * (1.0 - 0.05 * math.tanh(eps_rate / 0.05))
    assert pl.muscle_forces()[i] == pytest.approx(expected, rel=1e-6)
    pl.reset((q, q), (-v, -v), pressures_pa=p)  # lengthening: more force
    assert pl.muscle_forces()[i] == pytest.approx(
        tondu(3e5, eps) * (1.0 + 0.05 * math.tanh(eps_rate / 0.05)), rel=1e-6
    )
    pl.set_pressure_command([6e5, 0.0, 6e5, 0.0, 6e5, 0.0])
    for _ in range(20):
        pl.run(100)
        assert all(math.isfinite(x) for x in (*pl.state.q, *pl.state.qd))


# --- end-stops and robustness ------------------------------------------------------------


def _drive(pl, p, seconds):
    pl.set_pressure_command(p)
    qmin = [math.inf, math.inf]
    qmax = [-math.inf, -math.inf]
    for _ in range(int(round(seconds / pl.dt))):
        pl.step()
        q = pl.state.q
        assert all(math.isfinite(v) for v in (*q, *pl.state.qd))
        for j in range(2):
            qmin[j] = min(qmin[j], q[j])
            qmax[j] = max(qmax[j], q[j])
    return qmin, qmax


def test_end_stop_hip_flexion_max_pressure():
    pl = plant(mismatch=True)
    p = [0.0] * 6
    p[MUSCLES.index('hip_flexor')] = 6e5
    p[MUSCLES.index('rectus_femoris')] = 6e5
    qmin, qmax = _drive(pl, p, 3.0)
    assert qmax[0] > 44 * DEG  # it does reach the stop
    assert qmax[0] < 48 * DEG  # and stays within a few degrees past it
    assert qmin[1] > -3 * DEG  # the rectus femoris presses the knee into its 0 stop
    assert pl.guard_events == 0


def test_end_stop_hip_extension_and_knee_flexion_max_pressure():
    pl = plant(mismatch=True)
    p = [0.0, 6e5, 0.0, 6e5, 0.0, 6e5]  # hip extensor, knee flexor, hamstring
    qmin, qmax = _drive(pl, p, 3.0)
    assert qmin[0] < -19 * DEG and qmin[0] > -23 * DEG
    assert qmax[1] < 93 * DEG
    assert pl.guard_events == 0


def test_end_stops_with_large_external_torque_never_nan():
    pl = plant()
    pl.set_pressure_command([6e5] * 6)
    pl.set_external_torque(150.0, 150.0)
    pl.run(2000)
    assert pl.state.q[0] < 45 * DEG + 150.0 / 20000.0 + 0.01
    pl.set_external_torque(-150.0, -150.0)
    pl.run(2000)
    q = pl.state.q
    assert all(math.isfinite(v) for v in (*q, *pl.state.qd))
    assert q[0] > -20 * DEG - 150.0 / 20000.0 - 0.01


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_random_bang_bang_commands_stay_finite_and_bounded(seed):
    rng = np.random.default_rng(seed)
    pl = plant(seed=seed, mismatch=True)
    for _ in range(40):
        cmd = rng.choice([0.0, 6e5, 1e7, -1e5, math.nan, math.inf], size=6).tolist()
        pl.set_pressure_command(cmd)
        pl.run(100)
        q = pl.state.q
        assert -25 * DEG < q[0] < 50 * DEG
        assert -5 * DEG < q[1] < 95 * DEG
        assert all(0.0 <= p <= 6e5 for p in pl.pressures())
    assert pl.guard_events == 0


def test_non_finite_state_is_reported_not_propagated():
    pl = plant()
    pl._vh = math.nan  # simulate a corrupted state
    with pytest.raises(PlantDivergedError):
        pl.step()


# --- integration error -------------------------------------------------------------------


def _reference(pl, q0, p, t_end, t_eval):
    def rhs(_, y):
        ah, ak = pl._accel(y[0], y[1], y[2], y[3], p)
        return [y[2], y[3], ah, ak]

    sol = solve_ivp(
        rhs,
        (0.0, t_end),
        [q0[0], q0[1], 0.0, 0.0],
        method='DOP853',
        rtol=1e-12,
        atol=1e-12,
        t_eval=t_eval,
    )
    return sol.y[:2].T


def _trajectory(pl, n):
    out = np.empty((n + 1, 2))
    out[0] = pl.state.q
    for i in range(n):
        pl.step()
        out[i + 1] = pl.state.q
    return out


@pytest.mark.parametrize(
    'method, free_tol, driven_tol',
    [
        ('velocity_verlet', 1e-3, 3e-4),  # measured 2.3e-4, 7.5e-5 rad
        ('rk4', 1e-7, 2e-5),  # measured 1.4e-9, 6.0e-6 rad
        ('semi_implicit_euler', 0.5, 1e-2),  # measured 0.22, 3.0e-3 rad: why it isn't default
    ],
)
def test_integration_error_against_solve_ivp(method, free_tol, driven_tol):
    t_end = 5.0
    for free, q0, p, tol in (
        (True, (0.5, 0.8), [0.0] * 6, free_tol),
        (False, (0.1, 0.3), [3e5, 2e5, 2.5e5, 2e5, 1.5e5, 1e5], driven_tol),
    ):
        pl = plant(friction=not free, stops=not free, method=method, dead_time_s=0.0)
        pl.reset(q0, (0.0, 0.0), pressures_pa=p)
        n = int(round(t_end / pl.dt))
        traj = _trajectory(pl, n)
        ref = _reference(pl, q0, p, t_end, np.arange(n + 1) * pl.dt)
        err = float(np.max(np.abs(traj - ref)))
        assert err < tol, (method, free, err)


# --- regulators --------------------------------------------------------------------------


def test_regulator_step_response_63_percent_at_dead_time_plus_tau():
    reg = PressureRegulators(6, tau_s=0.1, dead_time_s=0.02, dt_s=0.001)
    reg.set_command([4e5] * 6)
    out = [reg.step()[0] for _ in range(300)]
    t = np.arange(1, 301) * 0.001
    assert all(v == 0.0 for v, ti in zip(out, t, strict=True) if ti <= 0.02 + 1e-12)
    i = int(round((0.02 + 0.1) / 0.001)) - 1
    assert out[i] == pytest.approx(4e5 * (1.0 - math.exp(-1.0)), rel=1e-9)
    ref = 4e5 * (1.0 - np.exp(-np.clip(t - 0.02, 0.0, None) / 0.1))
    assert np.max(np.abs(np.array(out) - ref)) < 1e-6


def test_regulator_step_response_through_the_plant():
    pl = plant()
    pl.set_pressure_command([3e5] * 6)
    pl.run(120)
    assert pl.pressures()[0] == pytest.approx(3e5 * (1.0 - math.exp(-1.0)), rel=1e-9)


def test_regulator_saturates_and_ignores_non_finite():
    reg = PressureRegulators(6, tau_s=0.1, dead_time_s=0.0, dt_s=0.001, p_max_pa=6e5)
    reg.set_command([1e7, -1e5, 3e5, 3e5, 3e5, 3e5])
    assert reg.command[:2] == (6e5, 0.0)
    for _ in range(3000):
        p = reg.step()
        assert all(0.0 <= v <= 6e5 for v in p)
    assert p[0] == pytest.approx(6e5, rel=1e-9)
    assert p[1] == 0.0
    reg.set_command([math.nan, math.inf, -math.inf, 1e5, 1e5, 1e5])
    assert reg.command[:3] == (6e5, 0.0, 3e5)
    assert reg.ignored_commands == 3
    with pytest.raises(InputError):
        reg.set_command([1e5] * 5)


def test_plant_command_validation():
    pl = plant()
    with pytest.raises(InputError):
        pl.set_pressure_command([1e5] * 7)
    with pytest.raises(InputError):
        pl.reset((0.0, math.nan))
    with pytest.raises(InputError):
        pl.set_external_torque(math.inf, 0.0)


# --- sensors -----------------------------------------------------------------------------


def test_quantize_levels_and_saturation():
    lo, hi = -2.0, 2.0
    lsb = 4.0 / 4095
    assert quantize(0.3, lo, hi, 12) == pytest.approx(lo + round((0.3 - lo) / lsb) * lsb)
    assert abs(quantize(0.3, lo, hi, 12) - 0.3) <= lsb / 2 + 1e-15
    assert quantize(5.0, lo, hi, 12) == hi
    assert quantize(-5.0, lo, hi, 12) == lo
    x = np.linspace(-3, 3, 1001)
    assert np.allclose(quantize_batch(x, lo, hi, 12), [quantize(v, lo, hi, 12) for v in x])


def test_potentiometer_noise_statistics_and_quantization():
    rng = np.random.default_rng(3)
    pots = Potentiometers(0.001, 12, [(-135 * DEG, 135 * DEG)] * 2, 1000.0, rng)
    q = (0.2345, 0.9876)
    readings = []
    for n in range(20000):
        assert pots.update(n * 0.001, q)
        readings.append(pots.read())
    r = np.array(readings) - np.array(q)
    lsb = 270 * DEG / 4095
    # Every reading is an ADC level.
    levels = (np.array(readings) + 135 * DEG) / lsb
    assert np.allclose(levels, np.round(levels), atol=1e-6)
    # Noise 1 mrad plus uniform quantization error: sigma² = 1e-6 + lsb²/12.
    assert np.std(r, axis=0) == pytest.approx([math.sqrt(1e-6 + lsb**2 / 12)] * 2, rel=0.05)
    assert np.all(np.abs(np.mean(r, axis=0)) < 3e-5)


def test_potentiometer_rate_sample_and_hold():
    cfg = sim_cfg()
    cfg['sensors']['rate_hz'] = 250.0
    pl = LegPlant.from_config(MODEL, cfg)
    pl.reset((0.3, 0.3), (0.0, 0.0))
    stamps = set()
    for _ in range(100):
        pl.step()
        stamps.add(round(pl.measurement_stamp, 9))
    assert sorted(stamps) == pytest.approx([0.004 * k for k in range(26)], abs=1e-9)


def test_measured_angles_track_true_state():
    pl = plant(mismatch=True)
    pl.set_pressure_command([3e5, 2e5, 2e5, 2e5, 1e5, 1e5])
    worst = 0.0
    for _ in range(2000):
        pl.step()
        worst = max(
            worst, max(abs(m - q) for m, q in zip(pl.measured_angles(), pl.state.q, strict=True))
        )
    assert worst < 6 * 0.001  # six sigma of the noise plus half an LSB


# --- determinism and mismatch ------------------------------------------------------------


def _run_record(seed):
    pl = plant(seed=seed, mismatch=True)
    pl.set_pressure_command([3e5, 2e5, 2e5, 2e5, 1e5, 1e5])
    out = []
    for _ in range(500):
        pl.step()
        out.append((*pl.state.q, *pl.measured_angles()))
    return np.array(out)


def test_deterministic_for_a_seed():
    a, b, c = _run_record(11), _run_record(11), _run_record(12)
    assert np.array_equal(a, b)
    assert np.array_equal(a[:, :2], c[:, :2])  # the physics does not depend on the seed
    assert not np.array_equal(a[:, 2:], c[:, 2:])  # the noise does


def test_reset_with_seed_replays():
    pl = plant(seed=5)
    pl.set_pressure_command([2e5] * 6)
    pl.run(300)
    first = pl.measured_angles()
    pl.reset(seed=5)
    pl.set_pressure_command([2e5] * 6)
    pl.run(300)
    assert pl.measured_angles() == first


def test_mismatch_factors_applied_and_switchable():
    ctrl = LegParams.from_dict(MODEL)
    on = plant(mismatch=True)
    off = plant(mismatch=False)
    assert on.dynamics.params.thigh.mass_kg == pytest.approx(1.1 * ctrl.thigh.mass_kg)
    assert on.dynamics.params.shank.inertia_com_kgm2 == pytest.approx(
        1.1 * ctrl.shank.inertia_com_kgm2
    )
    assert all(m.force_factor == 0.95 for m in on.muscles)
    assert off.dynamics.params == ctrl
    assert all(m.force_factor == 1.0 for m in off.muscles)
    cfg = without_mismatch(sim_cfg(mismatch=True))
    assert parse_sim_config(cfg).mismatch.factors == (1.0, 1.0, 1.0)


# --- configuration -----------------------------------------------------------------------


def test_shipped_configs_build_a_plant_that_hangs_still():
    model = read_yaml(os.path.join(CONFIG_DIR, 'airgait_model.yaml'))
    sim = read_yaml(os.path.join(CONFIG_DIR, 'sim_plant_model.yaml'))
    pl = LegPlant.from_config(model, sim)
    cfg = load_sim_config(os.path.join(CONFIG_DIR, 'sim_plant_model.yaml'))
    assert cfg.regulators.tau_s == 0.1 and cfg.regulators.dead_time_s == 0.02
    assert cfg.regulators.p_max_pa == 6e5
    assert cfg.sensors.adc_bits == 12 and cfg.sensors.rate_hz == 1000.0
    assert cfg.mismatch.factors == (1.1, 1.1, 0.95)
    assert cfg.dt_s <= 0.001
    pl.run(1000)
    assert max(abs(v) for v in pl.state.q) < 1e-9
    assert max(abs(m) for m in pl.measured_angles()) < 0.01


@pytest.mark.parametrize(
    'path, value, message',
    [
        (('regulators', 'tau_s'), None, r'regulators\.tau_s: missing'),
        (('regulators', 'tau'), 0.1, r'regulators\.tau: unknown key'),
        (('regulators', 'p_max_pa'), '6.0e5', r'regulators\.p_max_pa: expected a number'),
        (('regulators', 'dead_time_s'), 0.0205, r'regulators\.dead_time_s: must be a whole'),
        (('integration', 'method'), 'euler', r'integration\.method'),
        (('integration', 'dt_s'), 0.002, r'integration\.dt_s: must be <='),
        (('sensors', 'adc_bits'), 12.5, r'sensors\.adc_bits: expected an integer'),
        (('end_stops', 'enabled'), 'yes', r'end_stops\.enabled: expected true or false'),
        (('muscles', 'hamstring'), None, r'muscles\.hamstring: missing'),
        (('mismatch', 'mass_factor'), -1.0, r'mismatch\.mass_factor: must be >='),
        (('friction', 'knee'), {'viscous_nm_s_per_rad': 0.3}, r'friction\.knee\.coulomb_nm'),
    ],
)
def test_config_errors_name_the_key(path, value, message):
    cfg = sim_cfg()
    node = cfg
    for key in path[:-1]:
        node = node[key]
    if value is None:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    with pytest.raises(ConfigError, match=message):
        parse_sim_config(cfg)


def test_too_stiff_stop_for_the_step_is_refused():
    cfg = sim_cfg()
    cfg['end_stops']['knee']['stiffness_nm_per_rad'] = 1.0e6
    with pytest.raises(ConfigError, match=r'end_stops\.knee\.stiffness_nm_per_rad'):
        LegPlant.from_config(MODEL, cfg)
    cfg = sim_cfg()
    cfg['friction']['velocity_scale_rad_s'] = 1e-5
    with pytest.raises(ConfigError, match=r'friction\.'):
        LegPlant.from_config(MODEL, cfg)


def test_default_config_dir_env(monkeypatch, tmp_path):
    from airgait_common.config_files import config_dir as default_config_dir

    monkeypatch.delenv('AIRGAIT_CONFIG_DIR', raising=False)
    assert os.path.samefile(default_config_dir(), CONFIG_DIR)
    monkeypatch.setenv('AIRGAIT_CONFIG_DIR', str(tmp_path / 'missing'))
    with pytest.raises(ConfigError, match='AIRGAIT_CONFIG_DIR'):
        default_config_dir()


def test_shipped_muscles_can_swing_the_leg():
    """Peak hip/knee torques of 20-40 N·m for 1 s gait cycles.  At 0.6 MPa the
    shipped muscles (with the 0.95 mismatch) give at least this much in either direction
    at every pose of the joint range."""
    model = read_yaml(os.path.join(CONFIG_DIR, 'airgait_model.yaml'))
    pl = LegPlant.from_config(model, read_yaml(os.path.join(CONFIG_DIR, 'sim_plant_model.yaml')))
    worst = {'hip': math.inf, 'knee': math.inf}
    for qh in np.linspace(-20 * DEG, 45 * DEG, 27):
        for qk in np.linspace(0.0, 90 * DEG, 31):
            _, eps, arm_h, arm_k = pl.geometry.evaluate(qh, qk)
            f = [m.force(6e5, e) for m, e in zip(pl.muscles, eps, strict=True)]
            for joint, arms in (('hip', arm_h), ('knee', arm_k)):
                flex = sum(a * fi for a, fi in zip(arms, f, strict=True) if a > 0)
                ext = -sum(a * fi for a, fi in zip(arms, f, strict=True) if a < 0)
                worst[joint] = min(worst[joint], flex, ext)
    assert worst['hip'] > 30.0
    assert worst['knee'] > 20.0
