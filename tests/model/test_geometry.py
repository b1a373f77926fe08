"""Tests of the muscle contraction / moment-arm geometry (eqs. 2-7).

References: an independent 2-D vector-kinematics model written here (attachment points
as coordinates on rigid segments, rotated, distances taken), central finite differences
and complex-step derivatives, virtual work, the anatomical sign rules, and the shipped
configuration's contraction window.
"""

import copy
import math
import os
import warnings

import numpy as np
import pytest
import yaml

from airgait_common import conventions as cv
from airgait_common.errors import ConfigError, InputError
from airgait_control.model.geometry import JointRange, LegGeometry, MuscleGeometry

MODEL_YAML = os.path.join(
    os.path.dirname(os.path.realpath(__file__)), '..', '..', 'config', 'airgait_model.yaml'
)
DEG = math.pi / 180.0


@pytest.fixture(scope='module')
def cfg():
    with open(MODEL_YAML) as f:
        return yaml.safe_load(f)


@pytest.fixture(scope='module')
def geo(cfg):
    return LegGeometry.from_dict(cfg)


def range_samples(rng, n, jr=None):
    jr = jr or JointRange()
    return rng.uniform(*jr.hip, n), rng.uniform(*jr.knee, n)


# ---------------------------------------------------------------- vector-kinematics model
# World frame: x forward, y up, hip at the origin, pelvis fixed.  Points on the thigh and
# shank are given in the standing pose; hip flexion rotates the thigh counter-clockwise
# (forward) about the hip, knee flexion rotates the shank clockwise (backward) relative to
# the thigh about the knee.  This is the anatomy of conventions.py, written from scratch.
def rot(p, a):
    c, s = np.cos(a), np.sin(a)
    return np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])


class VectorLeg:
    """Attachment points as coordinates on rigid segments; lengths as distances."""

    def __init__(self, l1, points):
        self.l1 = l1
        self.points = points  # name -> (segment, point, segment, point), standing pose

    def world(self, seg, p, qh, qk):
        p = np.asarray(p, dtype=complex if np.iscomplexobj((qh, qk)) else float)
        if seg == 'pelvis':
            return p
        if seg == 'thigh':
            return rot(p, qh)
        knee = rot(np.array([0.0, -self.l1]), qh)
        return knee + rot(p - np.array([0.0, -self.l1]), qh - qk)

    def length(self, name, qh, qk):
        s1, p1, s2, p2 = self.points[name]
        d = self.world(s1, p1, qh, qk) - self.world(s2, p2, qh, qk)
        return np.sqrt(d[0] * d[0] + d[1] * d[1])  # no abs(): complex-step safe

    def to_muscle(self, name, rest_length_m):
        """The law-of-cosines parameters of one muscle, measured on the standing pose."""
        s1, p1, s2, p2 = self.points[name]
        p1, p2 = np.asarray(p1, float), np.asarray(p2, float)
        knee = np.array([0.0, -self.l1])

        def angle(u, v):
            return math.acos(float(np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v))))

        if name in ('hip_flexor', 'hip_extensor'):  # A pelvis, B thigh, C hip
            ac, bc = np.linalg.norm(p1), np.linalg.norm(p2)
            return MuscleGeometry(name, ac, bc, angle(p1, p2), rest_length_m)
        if name in ('knee_extensor', 'knee_flexor'):  # A thigh, B shank, C knee
            ca, cb = p1 - knee, p2 - knee
            return MuscleGeometry(
                name, np.linalg.norm(ca), np.linalg.norm(cb), angle(ca, cb), rest_length_m
            )
        # bi-articular: B pelvis, A shank; C hip, D knee.
        b, a = p1, p2 - knee
        theta0 = angle(b, knee)
        side = 1.0 if name == 'rectus_femoris' else -1.0
        # ∠CDA measured from DC (straight up) towards the muscle's side, signed.
        alpha2 = math.atan2(side * a[0], a[1])
        return MuscleGeometry(
            name,
            float(np.linalg.norm(b)),
            float(np.linalg.norm(a)),
            theta0,
            rest_length_m,
            gamma_rad=math.pi - alpha2,
            thigh_length_m=self.l1,
        )


def random_vector_leg(rng):
    """Random attachment coordinates on the anatomically right sides."""
    l1 = rng.uniform(0.38, 0.48)
    u = rng.uniform
    knee = np.array([0.0, -l1])
    pts = {
        # pelvis point in front of / behind the hip, thigh point far down the thigh.
        'hip_flexor': (
            'pelvis',
            (u(0.03, 0.08), u(-0.02, 0.04)),
            'thigh',
            (u(0.0, 0.03), -u(0.2, 0.35)),
        ),
        'hip_extensor': (
            'pelvis',
            (-u(0.03, 0.08), u(-0.02, 0.04)),
            'thigh',
            (-u(0.0, 0.03), -u(0.2, 0.35)),
        ),
        # thigh point far above the knee, shank lever in front of / behind the knee.
        'knee_extensor': (
            'thigh',
            (u(0.0, 0.03), -l1 + u(0.2, 0.35)),
            'shank',
            knee + (u(0.03, 0.06), u(-0.03, 0.04)),
        ),
        'knee_flexor': (
            'thigh',
            (-u(0.0, 0.03), -l1 + u(0.2, 0.35)),
            'shank',
            knee + (-u(0.03, 0.06), u(-0.04, 0.03)),
        ),
        # pelvis lever and shank point (above or below the knee) in front / behind.
        'rectus_femoris': (
            'pelvis',
            (u(0.03, 0.07), u(-0.02, 0.04)),
            'shank',
            knee + (u(0.02, 0.06), u(-0.05, 0.04)),
        ),
        'hamstring': (
            'pelvis',
            (-u(0.03, 0.07), u(-0.02, 0.04)),
            'shank',
            knee + (-u(0.02, 0.06), u(-0.05, 0.04)),
        ),
    }
    return VectorLeg(l1, pts)


def geometry_of(vleg, rest_length_m=0.6):
    muscles = [vleg.to_muscle(n, rest_length_m) for n in cv.MUSCLES]
    return LegGeometry(muscles, on_range_error='ignore')


@pytest.mark.parametrize('seed', range(8))
def test_lengths_match_vector_kinematics(seed):
    rng = np.random.default_rng(seed)
    vleg = random_vector_leg(rng)
    geo = geometry_of(vleg)
    # Well beyond the joint range, so the shank points cross the thigh line.
    qh = rng.uniform(-60 * DEG, 120 * DEG, 300)
    qk = rng.uniform(-30 * DEG, 150 * DEG, 300)
    poses = list(zip(qh, qk, strict=True))
    want = np.array([[vleg.length(n, a, b) for n in cv.MUSCLES] for a, b in poses])
    got = np.array([geo.evaluate(a, b)[0] for a, b in poses])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(geo.evaluate_batch(qh, qk)[0], want, rtol=0, atol=1e-12)


def test_shipped_config_lengths_match_vector_kinematics(cfg, geo):
    """Build points from the shipped parameters by rotation, compare with the code."""
    l1 = cfg['leg']['thigh']['length_m']
    m = cfg['muscles']
    down, up = np.array([0.0, -1.0]), np.array([0.0, 1.0])
    knee = l1 * down
    pts = {}
    # Hip pair: thigh point on the thigh axis, pelvis point θ0 away from it, on the
    # muscle's side (front = counter-clockwise from "down", back = clockwise).
    for name, side in (('hip_flexor', 1), ('hip_extensor', -1)):
        p = m[name]
        pts[name] = (
            'pelvis',
            p['proximal_m'] * rot(down, side * p['theta0_rad']),
            'thigh',
            p['distal_m'] * down,
        )
    # Knee pair: thigh point on the thigh axis above the knee, shank lever θ0 from it
    # (front = clockwise from "up").
    for name, side in (('knee_extensor', 1), ('knee_flexor', -1)):
        p = m[name]
        pts[name] = (
            'thigh',
            knee + p['proximal_m'] * up,
            'shank',
            knee + p['distal_m'] * rot(up, -side * p['theta0_rad']),
        )
    for name, side in (('rectus_femoris', 1), ('hamstring', -1)):
        p = m[name]
        alpha2 = math.pi - p['gamma_rad']
        pts[name] = (
            'pelvis',
            p['proximal_m'] * rot(down, side * p['theta0_rad']),
            'shank',
            knee + p['distal_m'] * rot(up, -side * alpha2),
        )
    vleg = VectorLeg(l1, pts)
    rng = np.random.default_rng(20)
    for a, b in zip(*range_samples(rng, 300), strict=True):
        want = [vleg.length(n, a, b) for n in cv.MUSCLES]
        assert geo.lengths(a, b) == pytest.approx(want, abs=1e-12, rel=0)
    # The shipped levers sit on the anatomical sides (x > 0: in front) standing: the
    # pelvis point of the hip pair, the shank point of the knee pair, both for the bi.
    levers = {
        'hip_flexor': (0,),
        'hip_extensor': (0,),
        'knee_extensor': (1,),
        'knee_flexor': (1,),
        'rectus_femoris': (0, 1),
        'hamstring': (0, 1),
    }
    front = {n: {bool(pts[n][2 * i + 1][0] > 0) for i in idx} for n, idx in levers.items()}
    assert front == {
        'hip_flexor': {True},
        'hip_extensor': {False},
        'knee_extensor': {True},
        'knee_flexor': {False},
        'rectus_femoris': {True},
        'hamstring': {False},
    }


def test_paper_unsigned_beta_fails_when_shank_point_crosses_thigh_line():
    """Eq. (6)'s acos β is |β|: wrong once the shank attachment crosses the thigh line."""
    l1, ad, cb, theta0, gamma = 0.43, 0.04, 0.06, 100 * DEG, 30 * DEG  # A below the knee
    rf = MuscleGeometry('rectus_femoris', cb, ad, theta0, 0.6, gamma_rad=gamma, thigh_length_m=l1)
    pts = {
        'rectus_femoris': (
            'pelvis',
            cb * rot(np.array([0.0, -1.0]), theta0),
            'shank',
            np.array([0.0, -l1]) + ad * rot(np.array([0.0, 1.0]), -(math.pi - gamma)),
        )
    }
    vleg = VectorLeg(l1, pts)

    def paper(qh, qk):
        alpha2 = math.pi - gamma + qk
        ac = math.sqrt(ad**2 + l1**2 - 2 * ad * l1 * math.cos(alpha2))
        beta = math.acos((l1**2 + ac**2 - ad**2) / (2 * l1 * ac))
        alpha3 = theta0 - qh - beta
        return math.sqrt(ac**2 + cb**2 - 2 * ac * cb * math.cos(alpha3))

    for qk in (0.0, 10 * DEG, 25 * DEG):  # A still in front of the thigh line
        assert paper(0.2, qk) == pytest.approx(vleg.length('rectus_femoris', 0.2, qk), abs=1e-12)
    for qk in (45 * DEG, 70 * DEG, 90 * DEG):  # A behind it: α2 > π
        true = vleg.length('rectus_femoris', 0.2, qk)
        assert abs(paper(0.2, qk) - true) > 1e-4
        assert rf.evaluate_batch([0.2], [qk])[0][0] == pytest.approx(true, abs=1e-12)


# ---------------------------------------------------------------- derivatives
@pytest.mark.parametrize('seed', range(4))
def test_moment_arms_match_finite_differences(geo, seed):
    rng = np.random.default_rng(100 + seed)
    g = geo if seed == 0 else geometry_of(random_vector_leg(rng))
    h = 1e-6
    for a, b in zip(*range_samples(rng, 100), strict=True):
        _, _, arm_h, arm_k = g.evaluate(a, b)
        fd_h = -(np.array(g.lengths(a + h, b)) - np.array(g.lengths(a - h, b))) / (2 * h)
        fd_k = -(np.array(g.lengths(a, b + h)) - np.array(g.lengths(a, b - h))) / (2 * h)
        np.testing.assert_allclose(arm_h, fd_h, rtol=0, atol=1e-8)
        np.testing.assert_allclose(arm_k, fd_k, rtol=0, atol=1e-8)


@pytest.mark.parametrize('seed', range(6))
def test_moment_arms_match_complex_step_of_vector_model(seed):
    """Arms r = -∂L/∂q against the complex-step derivative of the vector model."""
    rng = np.random.default_rng(200 + seed)
    vleg = random_vector_leg(rng)
    g = geometry_of(vleg)
    h = 1e-30
    qh = rng.uniform(-60 * DEG, 120 * DEG, 100)
    qk = rng.uniform(-30 * DEG, 150 * DEG, 100)
    for a, b in zip(qh, qk, strict=True):
        _, _, arm_h, arm_k = g.evaluate(a, b)
        cs_h = [-vleg.length(n, a + 1j * h, b).imag / h for n in cv.MUSCLES]
        cs_k = [-vleg.length(n, a, b + 1j * h).imag / h for n in cv.MUSCLES]
        np.testing.assert_allclose(arm_h, cs_h, rtol=0, atol=1e-12)
        np.testing.assert_allclose(arm_k, cs_k, rtol=0, atol=1e-12)


def test_virtual_work(geo):
    """Σ F_i δL_i = -Σ τ_j δq_j with τ_j = Σ r_ij F_i (muscles pull, do work shortening)."""
    rng = np.random.default_rng(300)
    for a, b in zip(*range_samples(rng, 200), strict=True):
        forces = rng.uniform(0.0, 1500.0, 6)
        dq = rng.normal(size=2) * 1e-5
        _, _, arm_h, arm_k = geo.evaluate(a, b)
        tau = (np.dot(forces, arm_h), np.dot(forces, arm_k))
        dl = np.array(geo.lengths(a + dq[0], b + dq[1])) - np.array(
            geo.lengths(a - dq[0], b - dq[1])
        )
        work_muscles = float(np.dot(forces, dl))
        work_joints = -2.0 * (tau[0] * dq[0] + tau[1] * dq[1])
        assert work_muscles == pytest.approx(work_joints, rel=1e-6, abs=1e-10)


def test_contraction_is_definition(geo):
    rng = np.random.default_rng(301)
    rest = np.array([m.rest_length_m for m in geo.muscles])
    for a, b in zip(*range_samples(rng, 50), strict=True):
        lengths, ks, _, _ = geo.evaluate(a, b)
        np.testing.assert_allclose(ks, (rest - np.array(lengths)) / rest, rtol=0, atol=1e-15)
        assert geo.contractions(a, b) == ks
        assert geo.moment_arms(a, b) == geo.evaluate(a, b)[2:]


# ---------------------------------------------------------------- sign convention
def test_sign_convention(geo):
    """Flexion shortens flexors, lengthens extensors; r > 0 means the muscle flexes."""
    hf, he, ke, kf, rf, ham = range(6)
    rng = np.random.default_rng(400)
    d = 1e-4
    for a, b in zip(*range_samples(rng, 200), strict=True):
        l0 = np.array(geo.lengths(a, b))
        dl_hip = np.array(geo.lengths(a + d, b)) - l0
        dl_knee = np.array(geo.lengths(a, b + d)) - l0
        # Hip flexion shortens hip_flexor and rectus_femoris, lengthens the other two.
        assert dl_hip[hf] < 0 and dl_hip[rf] < 0
        assert dl_hip[he] > 0 and dl_hip[ham] > 0
        # Knee flexion shortens knee_flexor and hamstring, lengthens the other two.
        assert dl_knee[kf] < 0 and dl_knee[ham] < 0
        assert dl_knee[ke] > 0 and dl_knee[rf] > 0
        # Mono-articular muscles do not notice the other joint.
        assert dl_hip[[ke, kf]] == pytest.approx(0.0, abs=1e-15)
        assert dl_knee[[hf, he]] == pytest.approx(0.0, abs=1e-15)
        _, _, arm_h, arm_k = geo.evaluate(a, b)
        assert arm_h[hf] > 0 and arm_h[rf] > 0 and arm_h[he] < 0 and arm_h[ham] < 0
        assert arm_k[kf] > 0 and arm_k[ham] > 0 and arm_k[ke] < 0 and arm_k[rf] < 0
        assert arm_h[ke] == arm_h[kf] == 0.0 and arm_k[hf] == arm_k[he] == 0.0


# ---------------------------------------------------------------- batch and input
def test_batch_matches_scalar(geo):
    rng = np.random.default_rng(500)
    qh = rng.uniform(-60 * DEG, 120 * DEG, 500)
    qk = rng.uniform(-30 * DEG, 150 * DEG, 500)
    batch = geo.evaluate_batch(qh, qk)
    scalar = [geo.evaluate(a, b) for a, b in zip(qh, qk, strict=True)]
    for i in range(4):
        assert batch[i].shape == (500, 6)
        np.testing.assert_allclose(batch[i], [s[i] for s in scalar], rtol=0, atol=1e-14)
    out = geo.evaluate(0.1, 0.2)
    assert all(isinstance(t, tuple) and len(t) == 6 for t in out)
    assert all(isinstance(x, float) for t in out for x in t)


@pytest.mark.parametrize('bad', [float('nan'), float('inf'), -float('inf')])
def test_non_finite_angles_raise(geo, bad):
    with pytest.raises(InputError):
        geo.evaluate(bad, 0.0)
    with pytest.raises(InputError):
        geo.evaluate(0.0, bad)
    with pytest.raises(InputError):
        geo.evaluate_batch([0.0, bad], [0.0, 0.0])


def test_batch_shape_errors(geo):
    with pytest.raises(InputError, match='shape'):
        geo.evaluate_batch(np.zeros(3), np.zeros(4))
    with pytest.raises(InputError, match='shape'):
        geo.evaluate_batch(np.zeros((3, 2)), np.zeros((3, 2)))


def test_finite_everywhere_even_far_outside_the_range(geo):
    q = np.linspace(-2 * math.pi, 2 * math.pi, 181)
    qh, qk = np.meshgrid(q, q)
    for arr in geo.evaluate_batch(qh.ravel(), qk.ravel()):
        assert np.all(np.isfinite(arr))


# ---------------------------------------------------------------- shipped configuration
def test_shipped_config_contraction_window(cfg, geo, capsys):
    """Every muscle's contraction stays in [0, 0.28] over the joint range; prints the table."""
    jr = geo.joint_range
    assert jr.hip == pytest.approx((-20 * DEG, 45 * DEG), abs=1e-6)
    assert jr.knee == pytest.approx((0.0, 90 * DEG), abs=1e-6)
    qh, qk = np.meshgrid(np.linspace(*jr.hip, 131), np.linspace(*jr.knee, 181))
    lengths, ks, arm_h, arm_k = geo.evaluate_batch(qh.ravel(), qk.ravel())
    with capsys.disabled():
        print('\nmuscle           length (m)     contraction    hip arm (cm)   knee arm (cm)')
        for i, name in enumerate(cv.MUSCLES):
            print(
                f'{name:15s}  {lengths[:, i].min():.3f}-{lengths[:, i].max():.3f}    '
                f'{ks[:, i].min():.3f}-{ks[:, i].max():.3f}    '
                f'{100 * arm_h[:, i].min():+.1f}..{100 * arm_h[:, i].max():+.1f}    '
                f'{100 * arm_k[:, i].min():+.1f}..{100 * arm_k[:, i].max():+.1f}'
            )
    assert ks.min() >= 0.0
    assert ks.max() <= 0.28
    for i, m in enumerate(geo.muscles):
        assert m.rest_length_m >= lengths[:, i].max()
        # Plausible for a McKibben orthosis of this size (3-6 cm arms).
        crossed = [a[:, i] for a, s in zip((arm_h, arm_k), m.signs, strict=True) if s]
        for a, s in zip(crossed, [s for s in m.signs if s], strict=True):
            assert np.all(0.025 <= s * a) and np.all(s * a <= 0.065)
        assert 0.25 <= lengths[:, i].min() and lengths[:, i].max() <= 0.5
    # range_summary reports the same window (on its own grid).
    summ = geo.range_summary()
    for i, name in enumerate(cv.MUSCLES):
        lo, hi = summ[name]['contraction']
        assert lo == pytest.approx(ks[:, i].min(), abs=2e-3)
        assert hi == pytest.approx(ks[:, i].max(), abs=2e-3)


def test_shipped_config_every_value_commented():
    """Each value of the model sections carries its source or ASSUMPTION in a comment."""
    with open(MODEL_YAML) as f:
        lines = f.read().splitlines()
    section = None
    checked = 0
    for line in lines:
        s = line.split('#')[0].rstrip()
        if s and not s[0].isspace():
            section = s.split(':')[0]
        if section not in ('leg', 'orthosis', 'joint_limits', 'muscles'):
            continue
        if s.strip() and not s.endswith(':') and ':' in s:
            assert '#' in line, f'value without a source/ASSUMPTION comment: {line!r}'
            checked += 1
    assert checked == 1 + 8 + 6 + 4 + 4 * 4 + 2 * 5


# ---------------------------------------------------------------- configuration errors
_DELETE = object()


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


@pytest.mark.parametrize(
    'path, value, match',
    [
        ('muscles.hip_flexor.proximal_m', _DELETE, r'muscles\.hip_flexor\.proximal_m: missing'),
        ('muscles.hip_flexor.distal_m', -0.3, r'muscles\.hip_flexor\.distal_m'),
        ('muscles.knee_flexor.rest_length_m', 0.0, r'muscles\.knee_flexor\.rest_length_m'),
        ('muscles.knee_flexor.theta0_rad', 4.0, r'muscles\.knee_flexor\.theta0_rad'),
        ('muscles.hamstring.gamma_rad', _DELETE, r'muscles\.hamstring\.gamma_rad: missing'),
        ('muscles.hip_flexor.gamma_rad', 0.5, r'muscles\.hip_flexor\.gamma_rad: unknown key'),
        ('muscles.hip_flexor.rest_length', 0.3, r'muscles\.hip_flexor\.rest_length: unknown'),
        ('muscles.vastus', {'proximal_m': 0.1}, r'muscles\.vastus: unknown muscle'),
        ('muscles.rectus_femoris', _DELETE, r'muscles\.rectus_femoris: missing'),
        ('muscles.hip_flexor.distal_m', 0.5, r'muscles\.hip_flexor\.distal_m.*beyond the thigh'),
        ('muscles.knee_flexor.distal_m', 0.5, r'muscles\.knee_flexor\.distal_m.*beyond the shank'),
        ('muscles.hip_extensor.distal_m', 0.06, r'muscles\.hip_extensor\.distal_m.*reaches 0'),
        (
            'muscles.rectus_femoris.proximal_m',
            0.40,
            r'muscles\.rectus_femoris\.proximal_m.*reach 0',
        ),
        # Rest length shorter than the muscle: negative contraction.
        (
            'muscles.hip_flexor.rest_length_m',
            0.30,
            r'muscles\.hip_flexor\.rest_length_m.*negative.*>= 0\.33',
        ),
        ('muscles.hamstring.rest_length_m', 0.45, r'muscles\.hamstring\.rest_length_m'),
        # Rest length far too long: contraction beyond the McKibben limit.
        (
            'muscles.knee_extensor.rest_length_m',
            0.6,
            r'muscles\.knee_extensor: contraction reaches',
        ),
        # The line of pull crosses the joint within the range.
        (
            'muscles.knee_extensor.theta0_rad',
            120 * DEG,
            r'muscles\.knee_extensor\.theta0_rad: the knee moment arm changes sign',
        ),
        (
            'muscles.rectus_femoris.gamma_rad',
            60 * DEG,
            r'muscles\.rectus_femoris\.theta0_rad.*knee moment arm changes sign',
        ),
        ('joint_limits.hip_max_rad', -0.5, r'joint_limits\.hip_max_rad'),
        ('joint_limits.knee_min_rad', 'zero', r'joint_limits\.knee_min_rad'),
        ('joint_limits.ankle_max_rad', 0.3, r'joint_limits\.ankle_max_rad: unknown key'),
        ('leg.thigh.length_m', _DELETE, r'leg\.thigh\.length_m: missing'),
        ('muscles', _DELETE, r'muscles: missing'),
    ],
)
def test_bad_config_names_the_key(cfg, path, value, match):
    with pytest.raises(ConfigError, match=match):
        LegGeometry.from_dict(_with(cfg, path, value))


def test_range_problems_can_warn_or_be_ignored(cfg):
    bad = _with(cfg, 'muscles.hip_flexor.rest_length_m', 0.30)
    with pytest.warns(UserWarning, match='rest_length_m'):
        LegGeometry.from_dict(bad, on_range_error='warn')
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        g = LegGeometry.from_dict(bad, on_range_error='ignore')
    assert min(g.evaluate(45 * DEG, 0.0)[1]) >= 0.0  # shortest pose still contracts
    assert g.evaluate(-20 * DEG, 0.0)[1][cv.HIP_FLEXOR] < 0.0


def test_max_contraction_is_configurable(cfg):
    with pytest.raises(ConfigError, match='contraction reaches'):
        LegGeometry.from_dict(cfg, max_contraction=0.20)
    LegGeometry.from_dict(cfg, max_contraction=0.25)


def test_joint_limits_default_when_absent(cfg):
    g = LegGeometry.from_dict(_with(cfg, 'joint_limits', _DELETE))
    assert g.joint_range == JointRange()
    assert g.joint_range.contains(0.0, 0.0) and not g.joint_range.contains(0.0, -0.1)
    narrow = _with(cfg, 'joint_limits', {'knee_max_rad': 60 * DEG})
    g = LegGeometry.from_dict(narrow)
    assert g.joint_range.knee == pytest.approx((0.0, 60 * DEG))
    assert g.joint_range.hip == pytest.approx((-20 * DEG, 45 * DEG))


def test_muscle_order_enforced(geo):
    with pytest.raises(ConfigError, match='order'):
        LegGeometry(reversed(geo.muscles))
