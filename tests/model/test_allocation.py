"""Tests of the couples-to-forces allocation (paper eqs. 15-16 and the bi-articular rule).

References: the torque balance ``tau_j = sum_i r_ij F_i`` summed here with the moment arms
of the shipped geometry, eq. (16) worked by hand on symmetric arms, the sharing rule of
the module docstring re-derived step by step in this file, and scipy's linear-programming
solver (``linprog``) as a second formulation of "forces >= R that make the torques".
"""

import math
import os

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from airgait_common import conventions as cv
from airgait_control.model.allocation import MIN_ARM_M, allocate, allocate_batch, joint_torques
from airgait_control.model.params import load_model

CONFIG_DIR = os.path.join(os.path.dirname(os.path.realpath(__file__)), '..', '..', 'config')
MONO = (cv.HIP_FLEXOR, cv.HIP_EXTENSOR, cv.KNEE_EXTENSOR, cv.KNEE_FLEXOR)
BI = (cv.RECTUS_FEMORIS, cv.HAMSTRING)
RF, HAM = cv.RECTUS_FEMORIS, cv.HAMSTRING
HF, HE, KE, KF = MONO

prop = settings(
    max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow]
)


@pytest.fixture(scope='module')
def geo():
    return load_model(os.path.join(CONFIG_DIR, 'airgait_model.yaml')).geometry


def torque_sum(forces, arms, muscles=range(6)):
    """Joint torque of the given muscles, summed here (not with allocation.joint_torques)."""
    return math.fsum(forces[i] * arms[i] for i in muscles)


def assert_close(actual, expected, tol=1e-9):
    assert abs(actual - expected) <= tol * max(1.0, abs(expected)), (actual, expected)


with open(os.path.join(CONFIG_DIR, 'airgait_model.yaml'), encoding='utf-8') as _fh:
    LIMITS = yaml.safe_load(_fh)['joint_limits']


def poses():
    """Hypothesis strategy: a pose inside the shipped joint limits."""
    return st.tuples(
        st.floats(LIMITS['hip_min_rad'], LIMITS['hip_max_rad']),
        st.floats(LIMITS['knee_min_rad'], LIMITS['knee_max_rad']),
    )


torques = st.floats(-150.0, 150.0, allow_nan=False)
base_forces = st.floats(0.0, 300.0)
shares = st.floats(0.0, 1.0)


def test_poses_are_drawn_from_the_geometry_range(geo):
    jr = geo.joint_range
    assert (jr.hip_min_rad, jr.hip_max_rad) == (LIMITS['hip_min_rad'], LIMITS['hip_max_rad'])
    assert (jr.knee_min_rad, jr.knee_max_rad) == (LIMITS['knee_min_rad'], LIMITS['knee_max_rad'])


# ------------------------------------------------------------------ torque balance


@prop
@given(pose=poses(), tau_h=torques, tau_k=torques, r=base_forces, share=shares)
def test_forces_reproduce_the_torques_through_the_geometry(geo, pose, tau_h, tau_k, r, share):
    _, _, arm_h, arm_k = geo.evaluate(*pose)
    out = allocate(tau_h, tau_k, arm_h, arm_k, r, share, True)
    assert not out.singular  # shipped arms are 3-6 cm over the whole range
    assert len(out.forces) == 6
    assert all(math.isfinite(f) for f in out.forces)
    assert all(f >= r for f in out.forces), out.forces
    assert_close(torque_sum(out.forces, arm_h), tau_h)
    assert_close(torque_sum(out.forces, arm_k), tau_k)
    # The module's own helper agrees with the sum written here.
    th, tk = joint_torques(out.forces, arm_h, arm_k)
    assert_close(th, tau_h)
    assert_close(tk, tau_k)


@prop
@given(pose=poses(), tau_h=torques, tau_k=torques, r=base_forces, share=shares)
def test_mono_only_mode_leaves_the_biarticular_pair_out(geo, pose, tau_h, tau_k, r, share):
    _, _, arm_h, arm_k = geo.evaluate(*pose)
    out = allocate(tau_h, tau_k, arm_h, arm_k, r, share, use_biarticular=False)
    assert not out.singular
    assert out.forces[RF] == 0.0 and out.forces[HAM] == 0.0
    assert all(math.isfinite(f) for f in out.forces)
    assert all(out.forces[i] >= r for i in MONO)
    # The two mono pairs alone make the torques.
    assert_close(torque_sum(out.forces, arm_h, MONO), tau_h)
    assert_close(torque_sum(out.forces, arm_k, MONO), tau_k)
    # Each pair: exactly one muscle above R (the agonist), or none for zero residual.
    for pair in ((HF, HE), (KE, KF)):
        assert min(out.forces[i] for i in pair) == r


# ------------------------------------------------------------------ eq. (16) by hand


def symmetric_arms(r_hip, r_knee):
    """Arms +r (flexor) and -r (extensor), bi-articular pair not attached."""
    arm_h = [0.0] * 6
    arm_k = [0.0] * 6
    arm_h[HF], arm_h[HE] = r_hip, -r_hip
    arm_k[KF], arm_k[KE] = r_knee, -r_knee
    return arm_h, arm_k


@pytest.mark.parametrize('use_bi', [False, True])
@pytest.mark.parametrize(
    'c1, c2', [(10.0, -6.0), (-10.0, 6.0), (7.5, 0.0), (0.0, -3.0), (-12.0, -4.0)]
)
def test_eq16_with_symmetric_arms(c1, c2, use_bi):
    r = 120.0
    r_hip, r_knee = 0.05, 0.04
    arm_h, arm_k = symmetric_arms(r_hip, r_knee)
    tau_h, tau_k = cv.joint_torques(c1, c2)  # tau_knee = -C2
    out = allocate(tau_h, tau_k, arm_h, arm_k, r, 0.5, use_bi)
    f = out.forces
    # Symmetric arms: the base forces cancel, so F_ag = |C| / r + R and F_ant = R.
    hip_ag, hip_ant = (HF, HE) if tau_h >= 0 else (HE, HF)
    knee_ag, knee_ant = (KF, KE) if tau_k >= 0 else (KE, KF)
    assert f[hip_ag] == pytest.approx(abs(c1) / r_hip + r, rel=1e-12)
    assert f[hip_ant] == r
    assert f[knee_ag] == pytest.approx(abs(c2) / r_knee + r, rel=1e-12)
    assert f[knee_ant] == r
    # The bi-articular muscles have no arms here: at R when used, else 0.
    assert f[RF] == f[HAM] == (r if use_bi else 0.0)
    assert not out.singular


def test_eq16_numbers():
    # C1 = 10 N m on a 5 cm arm with R = 100 N: F_ag = 200 + 100 N (eq. 16 worked out).
    arm_h, arm_k = symmetric_arms(0.05, 0.05)
    f = allocate(10.0, 0.0, arm_h, arm_k, 100.0, 0.5, False).forces
    assert f[HF] == pytest.approx(300.0, rel=1e-12)
    assert f[HE] == 100.0 and f[KF] == 100.0 and f[KE] == 100.0


# ------------------------------------------------------------------ bi-articular sharing


def reference_allocation(tau_h, tau_k, arm_h, arm_k, r, share):
    """The documented sharing rule, re-derived step by step (bi-articular mode)."""
    f = [r] * 6
    res_h = tau_h - r * sum(arm_h)
    res_k = tau_k - r * sum(arm_k)
    if res_h > 0 > res_k:  # rectus femoris: hip flexor + knee extensor
        x = share * min(res_h / arm_h[RF], res_k / arm_k[RF])
        f[RF] += x
    elif res_h < 0 < res_k:  # hamstring: hip extensor + knee flexor
        x = share * min(res_h / arm_h[HAM], res_k / arm_k[HAM])
        f[HAM] += x
    res_h -= (f[RF] - r) * arm_h[RF] + (f[HAM] - r) * arm_h[HAM]
    res_k -= (f[RF] - r) * arm_k[RF] + (f[HAM] - r) * arm_k[HAM]
    if res_h > 0:
        f[HF] += res_h / arm_h[HF]
    else:
        f[HE] += res_h / arm_h[HE]
    if res_k > 0:
        f[KF] += res_k / arm_k[KF]
    else:
        f[KE] += res_k / arm_k[KE]
    return f


# Arms of the shipped kind, written out (m): flexor > 0, extensor < 0.
ARM_H = [0.05, -0.055, 0.0, 0.0, 0.045, -0.045]
ARM_K = [0.0, 0.0, -0.04, 0.04, -0.035, 0.038]


def residual(tau_h, tau_k, r):
    return tau_h - r * sum(ARM_H), tau_k - r * sum(ARM_K)


@pytest.mark.parametrize('share', [0.0, 0.25, 0.5, 1.0])
def test_rectus_femoris_quadrant(share):
    r = 80.0
    tau_h, tau_k = 20.0, -15.0
    res_h, res_k = residual(tau_h, tau_k, r)
    assert res_h > 0 > res_k
    f = allocate(tau_h, tau_k, ARM_H, ARM_K, r, share).forces
    extra = share * min(res_h / ARM_H[RF], res_k / ARM_K[RF])
    assert f[RF] == pytest.approx(r + extra, rel=1e-12)
    assert f[HAM] == r
    # No overshoot: the antagonists of both joints stay at R.
    assert f[HE] == r and f[KF] == r
    assert f[HF] == pytest.approx(r + (res_h - ARM_H[RF] * extra) / ARM_H[HF], rel=1e-12)
    assert f[KE] == pytest.approx(r + (res_k - ARM_K[RF] * extra) / ARM_K[KE], rel=1e-12)


@pytest.mark.parametrize('share', [0.0, 0.25, 0.5, 1.0])
def test_hamstring_quadrant(share):
    r = 80.0
    tau_h, tau_k = -18.0, 12.0
    res_h, res_k = residual(tau_h, tau_k, r)
    assert res_h < 0 < res_k
    f = allocate(tau_h, tau_k, ARM_H, ARM_K, r, share).forces
    extra = share * min(res_h / ARM_H[HAM], res_k / ARM_K[HAM])
    assert extra >= 0.0
    assert f[HAM] == pytest.approx(r + extra, rel=1e-12)
    assert f[RF] == r
    assert f[HF] == r and f[KE] == r
    assert f[HE] == pytest.approx(r + (res_h - ARM_H[HAM] * extra) / ARM_H[HE], rel=1e-12)
    assert f[KF] == pytest.approx(r + (res_k - ARM_K[HAM] * extra) / ARM_K[KF], rel=1e-12)


@pytest.mark.parametrize('tau_h, tau_k', [(20.0, 15.0), (-20.0, -15.0)])
@pytest.mark.parametrize('share', [0.25, 1.0])
def test_other_quadrants_keep_the_biarticular_pair_at_r(tau_h, tau_k, share):
    r = 80.0
    res_h, res_k = residual(tau_h, tau_k, r)
    assert res_h * res_k > 0
    f = allocate(tau_h, tau_k, ARM_H, ARM_K, r, share).forces
    assert f[RF] == r and f[HAM] == r
    # The mono agonists cover the residual alone.
    mono = allocate(tau_h, tau_k, ARM_H, ARM_K, r, 0.0).forces
    assert f == pytest.approx(mono, rel=1e-12)


def test_the_biarticular_extra_is_limited_by_the_smaller_joint():
    # Hip demand small, knee demand large: the hip limits the rectus femoris, and with
    # share = 1 the hip flexor is left at exactly R.
    r = 50.0
    res_h, res_k = 0.9, -30.0
    tau_h = res_h + r * sum(ARM_H)
    tau_k = res_k + r * sum(ARM_K)
    f = allocate(tau_h, tau_k, ARM_H, ARM_K, r, 1.0).forces
    assert f[RF] == pytest.approx(r + 0.9 / 0.045, rel=1e-12)
    assert f[HF] == pytest.approx(r, abs=1e-9)
    assert f[KE] > r


@prop
@given(pose=poses(), tau_h=torques, tau_k=torques, r=base_forces, share=shares)
def test_sharing_rule_matches_a_rederivation(geo, pose, tau_h, tau_k, r, share):
    _, _, arm_h, arm_k = geo.evaluate(*pose)
    got = allocate(tau_h, tau_k, arm_h, arm_k, r, share).forces
    want = reference_allocation(tau_h, tau_k, arm_h, arm_k, r, share)
    assert got == pytest.approx(want, rel=1e-9, abs=1e-9)


@prop
@given(pose=poses(), tau_h=torques, tau_k=torques, r=base_forces)
def test_share_zero_is_the_mono_allocation_on_the_mono_muscles(geo, pose, tau_h, tau_k, r):
    _, _, arm_h, arm_k = geo.evaluate(*pose)
    got = allocate(tau_h, tau_k, arm_h, arm_k, r, 0.0, True).forces
    assert got[RF] == r and got[HAM] == r
    # The same as mono-only mode asked for the torque the bi-articular base forces leave.
    shifted = allocate(
        tau_h - r * (arm_h[RF] + arm_h[HAM]),
        tau_k - r * (arm_k[RF] + arm_k[HAM]),
        arm_h,
        arm_k,
        r,
        0.7,
        False,
    ).forces
    for i in MONO:
        assert got[i] == pytest.approx(shifted[i], rel=1e-9, abs=1e-9)


# ------------------------------------------------------------------ second formulation (LP)


def lp(arm_h, arm_k, tau, lower, cost=None):
    """min cost·F  s.t.  A F = tau,  F >= lower  (scipy HiGHS)."""
    a = np.array([arm_h, arm_k], dtype=float)
    n = a.shape[1]
    res = linprog(
        np.ones(n) if cost is None else cost,
        A_eq=a,
        b_eq=tau,
        bounds=[(lo, None) for lo in lower],
        method='highs',
    )
    return res


@pytest.fixture(scope='module')
def samples(geo):
    rng = np.random.default_rng(20240501)
    jr = geo.joint_range
    out = []
    for _ in range(150):
        qh, qk = rng.uniform(*jr.hip), rng.uniform(*jr.knee)
        tau = rng.uniform(-120.0, 120.0, 2)
        r = rng.uniform(0.0, 250.0)
        _, _, ah, ak = geo.evaluate(qh, qk)
        out.append((ah, ak, tau, r))
    return out


def test_solution_is_feasible_for_the_lp_constraints(samples):
    for ah, ak, tau, r in samples:
        res = lp(ah, ak, tau, [r] * 6)
        assert res.status == 0  # the constraint set is feasible (the LP finds a point)
        for share in (0.0, 0.5, 1.0):
            f = np.array(allocate(tau[0], tau[1], ah, ak, r, share).forces)
            a = np.array([ah, ak])
            np.testing.assert_allclose(a @ f, tau, rtol=0, atol=1e-9 * max(1, abs(tau).max()))
            assert np.all(f >= r)


def test_mono_only_is_the_minimum_total_force_solution(samples):
    # With the bi-articular pair removed each joint has one agonist and one antagonist:
    # minimizing the total force puts the antagonist at R and the agonist at C/r + R,
    # which is eq. (16).  The LP optimum is unique (no zero residual in random samples).
    for ah, ak, tau, r in samples:
        mono_h = [ah[i] for i in MONO]
        mono_k = [ak[i] for i in MONO]
        res = lp(mono_h, mono_k, tau, [r] * 4)
        assert res.status == 0
        f = allocate(tau[0], tau[1], ah, ak, r, 0.5, False).forces
        np.testing.assert_allclose([f[i] for i in MONO], res.x, rtol=1e-7, atol=1e-6)


def test_full_share_is_the_minimum_total_force_solution(samples):
    # With share = 1 the rule is the minimum-total-force allocation whenever a newton in
    # the bi-articular muscle saves more than a newton in the two monos it relieves and
    # any further newton would cost more than it saves; these are conditions on the arms,
    # checked here at every sample before the comparison with the LP optimum.
    for ah, ak, tau, r in samples:
        rf_gain = ah[RF] / ah[HF] + ak[RF] / ak[KE]  # both relieved, > 1
        ham_gain = ah[HAM] / ah[HE] + ak[HAM] / ak[KF]
        assert rf_gain > 1 and ham_gain > 1
        # Past the no-overshoot limit the antagonist of the limiting joint must rise.
        assert 1 + ah[RF] / -ah[HE] > ak[RF] / ak[KE]
        assert 1 + -ak[RF] / ak[KF] > ah[RF] / ah[HF]
        assert 1 + -ah[HAM] / ah[HF] > ak[HAM] / ak[KF]
        assert 1 + ak[HAM] / -ak[KE] > ah[HAM] / ah[HE]
        res = lp(ah, ak, tau, [r] * 6)
        f = allocate(tau[0], tau[1], ah, ak, r, 1.0).forces
        assert math.fsum(f) == pytest.approx(res.fun, rel=1e-9)


# ------------------------------------------------------------------ singular poses


def test_tiny_arm_is_flagged_and_never_infinite():
    arm_h, arm_k = symmetric_arms(0.05, 0.04)
    arm_h[HF] = 0.5 * MIN_ARM_M  # the hip flexor's line of pull passes through the hip
    out = allocate(10.0, 0.0, arm_h, arm_k, 100.0, 0.5, True)
    assert out.singular
    assert all(math.isfinite(f) and f >= 100.0 for f in out.forces)
    assert out.forces[HF] == 100.0  # no extra force through a vanishing arm
    # The other joint is still produced.
    assert_close(torque_sum(out.forces, arm_k), 0.0)
    # Extension is still possible through the extensor.
    out = allocate(-10.0, 0.0, arm_h, arm_k, 100.0, 0.5, True)
    assert not out.singular


@pytest.mark.parametrize('muscle, tau', [(HE, (-5.0, 0.0)), (KE, (0.0, -5.0)), (KF, (0.0, 5.0))])
def test_each_singular_agonist_is_flagged(muscle, tau):
    arm_h, arm_k = symmetric_arms(0.05, 0.04)
    (arm_h if muscle == HE else arm_k)[muscle] = 0.0
    out = allocate(*tau, arm_h, arm_k, 100.0, 0.5, False)
    assert out.singular
    assert all(math.isfinite(f) for f in out.forces)


# ------------------------------------------------------------------ batch twin


@pytest.mark.parametrize('use_bi', [True, False])
@pytest.mark.parametrize('share', [0.0, 0.4, 1.0])
def test_batch_twin_matches_the_scalar_path(geo, use_bi, share):
    rng = np.random.default_rng(7)
    n = 400
    jr = geo.joint_range
    qh, qk = rng.uniform(*jr.hip, n), rng.uniform(*jr.knee, n)
    tau = rng.uniform(-120.0, 120.0, (n, 2))
    _, _, ah, ak = geo.evaluate_batch(qh, qk)
    # A few singular rows (a vanishing arm) so the flag is exercised too.
    ah[:5, HF] = 0.0
    ah[:5, HE] = 0.0
    ak[5:10, KF] = 0.0
    ak[5:10, KE] = 0.0
    # And vanishing bi-articular arms, where the pair must not help (nor divide by 0).
    ah[10:20, RF] = 0.0
    ak[20:30, RF] = 0.0
    ah[30:40, HAM] = 0.0
    ak[40:50, HAM] = 0.0
    forces, singular = allocate_batch(tau, ah, ak, 90.0, share, use_bi)
    assert forces.shape == (n, 6) and singular.shape == (n,)
    assert singular[:10].any()
    for i in range(n):
        out = allocate(tau[i, 0], tau[i, 1], ah[i], ak[i], 90.0, share, use_bi)
        np.testing.assert_allclose(forces[i], out.forces, rtol=1e-12, atol=1e-9)
        assert singular[i] == out.singular
