r"""Muscle lengths, contractions and moment arms of the six orthosis muscles (eqs. 2-7).

Every muscle is a straight line between two attachment points; its length follows from
the law of cosines in the triangles of the paper's Figs. 3-4, its contraction is
``k = (l_m - L) / l_m`` (eqs. 3, 7, ``l_m`` the rest length) and its moment arm about a
joint it crosses is ``r = -∂L/∂q`` (m), so that a tension ``F`` (N) makes the joint
torque ``τ = r F`` (N·m): ``r > 0`` means pulling the muscle flexes that joint.

Mono-articular muscles (eqs. 2-3)
---------------------------------
Joint ``C``; attachment ``A`` on the proximal segment at ``AC`` (``proximal_m``),
``B`` on the distal segment at ``BC`` (``distal_m``); ``α = ∠ACB``::

    AB = sqrt(AC² + BC² - 2 AC BC cos α),   α = θ0 - s q

with ``q`` the joint angle (``q_hip`` or ``q_knee``), ``θ0`` (``theta0_rad``) the angle
at ``q = 0`` and ``s = +1`` for a flexor (``hip_flexor``, ``knee_flexor``: flexion
closes the angle and shortens the muscle), ``s = -1`` for an extensor.  The paper writes
``α = θ1 ± θ0``; with ``θ0`` measured at the zero pose and anatomical angles the form
above is the same triangle.  For the knee pair the angle is measured from the hip-knee
line (the thigh axis), so it depends on ``q_knee`` only.  Then
``r = s AC BC sin α / AB``: the flexor/extensor sign holds while ``0 < α < π``, which
the configuration check enforces over the joint range.

Bi-articular muscles (eqs. 4-7)
-------------------------------
``C`` hip, ``D`` knee, ``CD = l1`` (thigh length); ``A`` on the shank at ``AD``
(``distal_m``) from the knee, ``B`` on the pelvis frame at ``CB`` (``proximal_m``) from
the hip.  All angles are measured on the muscle's side of the thigh line (front for the
rectus femoris, back for the hamstring), which mirrors the hamstring onto the rectus::

    α2 = π - γ - s_k q_knee          (∠CDA; eq. 4 with θ2 = -q_knee for the rectus)
    AC = sqrt(AD² + CD² - 2 AD CD cos α2)
    α1 = θ0 - s_h q_hip              (∠BCD)
    β  = ∠DCA, signed: > 0 when A is on the muscle's side of the thigh line
    α3 = α1 - β                      (∠BCA)
    AB = sqrt(AC² + CB² - 2 AC CB cos α3)

with ``s_h, s_k = +1`` when the muscle flexes that joint (rectus femoris: ``s_h = +1,
s_k = -1``; hamstring: ``s_h = -1, s_k = +1``).  Eq. (6) gives
``β = acos((CD² + AC² - DA²) / (2 CD AC))``, which is ``|β|``: once ``A`` crosses the
thigh line (``sin α2 < 0``, e.g. a rectus attachment just in front of the knee on deep
flexion) the true ``∠BCA`` is ``α1 + |β|`` and eq. (6) gives the wrong length.  In the
thigh frame (``u`` along CD, ``n`` towards the muscle side) ``A = (l1 - AD cos α2) u +
AD sin α2 n``, so the signed angle is::

    cos β = (l1 - AD cos α2) / AC,    sin β = AD sin α2 / AC

(the cosine is eq. 6's argument), which is right over the whole range.  Its derivative
is ``dβ/dα2 = AD (l1 cos α2 - AD) / AC²``, and with ``dAC/dα2 = l1 AD sin α2 / AC``::

    ∂AB/∂α1 = AC CB sin α3 / AB
    ∂AB/∂α2 = (dAC/dα2 (AC - CB cos α3) - AC CB sin α3 dβ/dα2) / AB
    r_hip = s_h ∂AB/∂α1,   r_knee = s_k ∂AB/∂α2

Hot path
--------
:meth:`LegGeometry.evaluate` needs the sines and cosines of the two joint angles only
(four ``math`` calls); every ``α`` comes from the angle-addition formulas and ``β`` from
its sine and cosine above, so there is no ``atan2``/``acos``.  The batch twin
:meth:`LegGeometry.evaluate_batch` evaluates the angles explicitly (``arctan2`` for
``β``), a second formulation that the tests compare with the first.
"""

import math
import warnings
from dataclasses import dataclass

import numpy as np

from airgait_common.conventions import HIP, KNEE, MUSCLES
from airgait_common.errors import ConfigError, InputError, get_mapping, get_number

#: Largest contraction a McKibben muscle reaches (25-30 %); the default range check.
DEFAULT_MAX_CONTRACTION = 0.30

#: Default joint range (rad): hip -20°..+45°, knee 0°..+90° (flexion positive).
DEFAULT_JOINT_LIMITS = {
    'hip_min_rad': math.radians(-20.0),
    'hip_max_rad': math.radians(45.0),
    'knee_min_rad': 0.0,
    'knee_max_rad': math.radians(90.0),
}

#: Per muscle: bi-articular?, joint crossed (mono), s_hip, s_knee (+1 flexor, -1 extensor).
_ROLES = {
    'hip_flexor': (False, HIP, 1, 0),
    'hip_extensor': (False, HIP, -1, 0),
    'knee_extensor': (False, KNEE, 0, -1),
    'knee_flexor': (False, KNEE, 0, 1),
    'rectus_femoris': (True, None, 1, -1),
    'hamstring': (True, None, -1, 1),
}

_MONO_KEYS = frozenset({'proximal_m', 'distal_m', 'theta0_rad', 'rest_length_m'})
_BI_KEYS = _MONO_KEYS | {'gamma_rad'}

#: Tolerance on the contraction bounds, so k = 0 exactly at a range end passes.
_K_TOL = 1e-9

#: Grid points per joint for the configuration range checks.
_CHECK_POINTS = 91


@dataclass(frozen=True)
class JointRange:
    """Joint range over which the geometry is checked and the controller operates.

    Attributes
    ----------
    hip_min_rad, hip_max_rad : float
        Hip flexion limits, rad.
    knee_min_rad, knee_max_rad : float
        Knee flexion limits, rad.
    """

    hip_min_rad: float = DEFAULT_JOINT_LIMITS['hip_min_rad']
    hip_max_rad: float = DEFAULT_JOINT_LIMITS['hip_max_rad']
    knee_min_rad: float = DEFAULT_JOINT_LIMITS['knee_min_rad']
    knee_max_rad: float = DEFAULT_JOINT_LIMITS['knee_max_rad']

    def __post_init__(self):
        for joint in ('hip', 'knee'):
            lo, hi = getattr(self, f'{joint}_min_rad'), getattr(self, f'{joint}_max_rad')
            for key, value in ((f'{joint}_min_rad', lo), (f'{joint}_max_rad', hi)):
                if not (math.isfinite(value) and -math.pi < value < math.pi):
                    raise ConfigError(
                        f'joint_limits.{key}: must be finite and within (-π, π) rad, got {value!r}'
                    )
            if not lo < hi:
                raise ConfigError(
                    f'joint_limits.{joint}_max_rad: must be > {joint}_min_rad ({lo!r}), got {hi!r}'
                )

    @classmethod
    def from_dict(cls, cfg, where=''):
        """Read ``joint_limits`` from the model configuration; absent keys use defaults.

        Parameters
        ----------
        cfg : Mapping
            Model configuration (the ``joint_limits`` section itself is optional).
        where : str
            Key path of ``cfg`` ('' for the file root).

        Returns
        -------
        JointRange
        """
        path = f'{where}.joint_limits' if where else 'joint_limits'
        if not hasattr(cfg, 'get'):
            raise ConfigError(f'{where or "configuration"}: expected a mapping')
        if 'joint_limits' not in cfg:
            return cls()
        sec = get_mapping(cfg, 'joint_limits', where)
        unknown = sorted(str(k) for k in sec if k not in DEFAULT_JOINT_LIMITS)
        if unknown:
            raise ConfigError(
                f'{path}.{unknown[0]}: unknown key (expected one of '
                f'{", ".join(DEFAULT_JOINT_LIMITS)})'
            )
        values = {k: get_number(sec, k, path, default=v) for k, v in DEFAULT_JOINT_LIMITS.items()}
        return cls(**values)

    @property
    def hip(self):
        """``(min, max)`` hip angle, rad."""
        return self.hip_min_rad, self.hip_max_rad

    @property
    def knee(self):
        """``(min, max)`` knee angle, rad."""
        return self.knee_min_rad, self.knee_max_rad

    def contains(self, q_hip, q_knee, tol=0.0):
        """Whether the pose lies in the range (widened by ``tol`` rad)."""
        return (
            self.hip_min_rad - tol <= q_hip <= self.hip_max_rad + tol
            and self.knee_min_rad - tol <= q_knee <= self.knee_max_rad + tol
        )

    def grid(self, n=_CHECK_POINTS):
        """Return an ``n`` x ``n`` grid over the range (ends included).

        Returns
        -------
        tuple of numpy.ndarray
            ``(q_hip, q_knee)``, each of shape (n*n,), rad.
        """
        qh, qk = np.meshgrid(np.linspace(*self.hip, n), np.linspace(*self.knee, n), indexing='ij')
        return qh.ravel(), qk.ravel()


@dataclass(frozen=True)
class MuscleGeometry:
    """Attachment geometry and rest length of one muscle.

    Attributes
    ----------
    name : str
        One of :data:`conventions.MUSCLES`; fixes the joints and the flexor/extensor role.
    proximal_m : float
        Mono: ``AC``, joint to the attachment on the proximal segment (pelvis frame for
        the hip pair, thigh for the knee pair).  Bi: ``CB``, hip to the pelvis
        attachment.  m.
    distal_m : float
        Mono: ``BC``, joint to the attachment on the distal segment.  Bi: ``AD``, knee to
        the shank attachment.  m.
    theta0_rad : float
        Mono: ``α = ∠ACB`` at the zero pose.  Bi: ``∠BCD`` between the pelvis attachment
        and the thigh line at ``q_hip = 0``.  rad, in (0, π).
    rest_length_m : float
        Rest (zero-contraction) length ``l_m``, m.
    gamma_rad : float or None
        Bi only: offset γ of the shank attachment, ``∠CDA = π - γ`` with the knee
        straight, rad; ``None`` for a mono-articular muscle.
    thigh_length_m : float or None
        Bi only: hip-knee distance ``CD = l1``, m.
    """

    name: str
    proximal_m: float
    distal_m: float
    theta0_rad: float
    rest_length_m: float
    gamma_rad: float | None = None
    thigh_length_m: float | None = None

    def __post_init__(self):
        where = f'muscles.{self.name}'
        if self.name not in _ROLES:
            raise ConfigError(
                f'muscles.{self.name}: unknown muscle (expected one of {", ".join(MUSCLES)})'
            )
        for key in ('proximal_m', 'distal_m', 'rest_length_m'):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f'{where}.{key}: must be finite and > 0, got {value!r}')
        if not (math.isfinite(self.theta0_rad) and 0.0 < self.theta0_rad < math.pi):
            raise ConfigError(
                f'{where}.theta0_rad: must be within (0, π) rad, got {self.theta0_rad!r}'
            )
        if self.biarticular:
            if self.gamma_rad is None or not (
                math.isfinite(self.gamma_rad) and -math.pi <= self.gamma_rad <= math.pi
            ):
                raise ConfigError(
                    f'{where}.gamma_rad: must be within [-π, π] rad, got {self.gamma_rad!r}'
                )
            l1 = self.thigh_length_m
            if l1 is None or not (math.isfinite(l1) and l1 > 0.0):
                raise ConfigError(
                    f'{where}: needs the thigh length leg.thigh.length_m > 0, got {l1!r}'
                )
            # The triangles close for every pose (not only on the joint range), so the
            # hot path can never divide by zero: AC >= |l1 - AD| > 0 and
            # AB >= |AC - CB| > 0 when CB lies outside [|l1 - AD|, l1 + AD].
            if self.distal_m == l1:
                raise ConfigError(
                    f'{where}.distal_m: must differ from the thigh length '
                    f'{l1:g} m (AC would vanish)'
                )
            if abs(l1 - self.distal_m) <= self.proximal_m <= l1 + self.distal_m:
                raise ConfigError(
                    f'{where}.proximal_m: {self.proximal_m:g} m lets the '
                    f'muscle length AB reach 0; it must lie outside '
                    f'[|l1 - AD|, l1 + AD] = [{abs(l1 - self.distal_m):g}, '
                    f'{l1 + self.distal_m:g}] m'
                )
        else:
            if self.gamma_rad is not None:
                raise ConfigError(f'{where}.gamma_rad: only for bi-articular muscles')
            # AB >= |AC - BC| for every angle: equal arms would let the muscle vanish.
            if self.proximal_m == self.distal_m:
                raise ConfigError(
                    f'{where}.distal_m: must differ from proximal_m '
                    f'({self.proximal_m:g} m) or the length AB reaches 0'
                )

    @classmethod
    def from_dict(cls, name, cfg, where, *, thigh_length_m, shank_length_m=None):
        """Read one muscle's geometry.

        Parameters
        ----------
        name : str
            Muscle name (:data:`conventions.MUSCLES`).
        cfg : Mapping
            Keys ``proximal_m, distal_m, theta0_rad, rest_length_m`` (+ ``gamma_rad`` for
            the bi-articular muscles).
        where : str
            Key path of ``cfg`` (e.g. ``muscles.hip_flexor``).
        thigh_length_m : float
            Hip-knee distance, m: attachments on the thigh must lie on it.
        shank_length_m : float, optional
            Knee-ankle distance, m: if given, shank attachments must lie on it.

        Returns
        -------
        MuscleGeometry

        Raises
        ------
        ConfigError
            Naming the missing, unknown or impossible key.
        """
        if not hasattr(cfg, 'get'):
            raise ConfigError(f'{where}: expected a mapping, got {type(cfg).__name__}')
        if name not in _ROLES:
            raise ConfigError(f'{where}: unknown muscle (expected one of {", ".join(MUSCLES)})')
        bi, joint, _, _ = _ROLES[name]
        allowed = _BI_KEYS if bi else _MONO_KEYS
        unknown = sorted(str(k) for k in cfg if k not in allowed)
        if unknown:
            raise ConfigError(
                f'{where}.{unknown[0]}: unknown key (expected one of {", ".join(sorted(allowed))})'
            )
        vals = {
            k: get_number(cfg, k, where, positive=True)
            for k in ('proximal_m', 'distal_m', 'rest_length_m')
        }
        vals['theta0_rad'] = get_number(cfg, 'theta0_rad', where, minimum=0.0, maximum=math.pi)
        if bi:
            vals['gamma_rad'] = get_number(
                cfg, 'gamma_rad', where, minimum=-math.pi, maximum=math.pi
            )
        # Which attachment sits on the thigh / shank, to check it is on that segment.
        if bi:
            on_thigh, on_shank = None, 'distal_m'
        elif joint == HIP:
            on_thigh, on_shank = 'distal_m', None
        else:
            on_thigh, on_shank = 'proximal_m', 'distal_m'
        if on_thigh and vals[on_thigh] > thigh_length_m:
            raise ConfigError(
                f'{where}.{on_thigh}: {vals[on_thigh]:g} m is beyond the '
                f'thigh (leg.thigh.length_m = {thigh_length_m:g} m)'
            )
        if on_shank and shank_length_m is not None and vals[on_shank] > shank_length_m:
            raise ConfigError(
                f'{where}.{on_shank}: {vals[on_shank]:g} m is beyond the '
                f'shank (leg.shank.length_m = {shank_length_m:g} m)'
            )
        return cls(name=name, thigh_length_m=float(thigh_length_m) if bi else None, **vals)

    @property
    def biarticular(self):
        """Whether the muscle crosses both hip and knee."""
        return _ROLES[self.name][0]

    @property
    def joint(self):
        """Joint index (:data:`conventions.HIP`/``KNEE``) of a mono-articular muscle, else None."""
        return _ROLES[self.name][1]

    @property
    def signs(self):
        """``(s_hip, s_knee)``: +1 if the muscle flexes that joint, -1 extends, 0 not crossed."""
        return _ROLES[self.name][2], _ROLES[self.name][3]

    def evaluate_batch(self, q_hip, q_knee):
        """Length, contraction and moment arms over N poses (explicit-angle formulation).

        Parameters
        ----------
        q_hip, q_knee : array_like, shape (N,)
            Joint angles, rad.

        Returns
        -------
        tuple of numpy.ndarray, each shape (N,)
            ``(length_m, contraction, arm_hip_m, arm_knee_m)``; an arm is 0 about a joint
            the muscle does not cross.
        """
        qh = np.asarray(q_hip, dtype=float)
        qk = np.asarray(q_knee, dtype=float)
        s_h, s_k = self.signs
        shape = np.broadcast(qh, qk).shape

        def full(a):
            return a if a.shape == shape else np.broadcast_to(a, shape).copy()

        # Each trigonometric function is evaluated once per angle (numpy calls on whole
        # arrays are what this costs).
        if not self.biarticular:
            q = qh if self.joint == HIP else qk
            s = s_h if self.joint == HIP else s_k
            ac, bc = self.proximal_m, self.distal_m
            alpha = self.theta0_rad - s * q
            length = full(np.sqrt(ac * ac + bc * bc - 2.0 * ac * bc * np.cos(alpha)))
            arm = full(s * ac * bc * np.sin(alpha) / length)
            zero = np.zeros(shape)
            arm_h, arm_k = (arm, zero) if self.joint == HIP else (zero, arm)
        else:
            l1, ad, cb = self.thigh_length_m, self.distal_m, self.proximal_m
            alpha2 = math.pi - self.gamma_rad - s_k * qk
            cos2 = np.cos(alpha2)
            x = l1 - ad * cos2
            y = ad * np.sin(alpha2)
            ac = np.hypot(x, y)
            beta = np.arctan2(y, x)
            alpha1 = self.theta0_rad - s_h * qh
            alpha3 = alpha1 - beta
            cos3 = np.cos(alpha3)
            sin3 = np.sin(alpha3)
            length = full(np.sqrt(ac * ac + cb * cb - 2.0 * ac * cb * cos3))
            dl_da1 = ac * cb * sin3 / length
            dac = l1 * y / ac
            dbeta = ad * (l1 * cos2 - ad) / (ac * ac)
            dl_da2 = (dac * (ac - cb * cos3) - ac * cb * sin3 * dbeta) / length
            arm_h, arm_k = full(s_h * dl_da1), full(s_k * dl_da2)
        return length, (self.rest_length_m - length) / self.rest_length_m, arm_h, arm_k

    def check_range(
        self, joint_range, max_contraction=DEFAULT_MAX_CONTRACTION, *, on_error='raise'
    ):
        """Check contraction bounds and moment-arm signs over the joint range.

        Evaluated on a grid over ``joint_range`` (ends included).  Problems: the muscle
        gets longer than its rest length (negative contraction, which the PAM fit does
        not cover), contracts beyond ``max_contraction``, or a moment arm changes sign
        (the line of pull crosses the joint, so agonist and antagonist swap roles).

        Parameters
        ----------
        joint_range : JointRange
            Range to check over.
        max_contraction : float
            Largest allowed contraction (fraction).
        on_error : {'raise', 'warn', 'ignore'}
            What to do about a problem.

        Returns
        -------
        dict
            ``length_m``, ``contraction``, ``arm_hip_m``, ``arm_knee_m``: ``(min, max)``
            over the grid.

        Raises
        ------
        ConfigError
            With ``on_error='raise'``, naming the key to change.
        """
        if on_error not in ('raise', 'warn', 'ignore'):
            raise ValueError(f'on_error: expected raise, warn or ignore, got {on_error!r}')
        where = f'muscles.{self.name}'
        if self.biarticular:
            qh, qk = joint_range.grid(_CHECK_POINTS)
        elif self.joint == HIP:
            qh = np.linspace(*joint_range.hip, _CHECK_POINTS * 4)
            qk = np.zeros_like(qh)
        else:
            qk = np.linspace(*joint_range.knee, _CHECK_POINTS * 4)
            qh = np.zeros_like(qk)
        length, k, arm_h, arm_k = self.evaluate_batch(qh, qk)
        summary = {
            'length_m': (float(length.min()), float(length.max())),
            'contraction': (float(k.min()), float(k.max())),
            'arm_hip_m': (float(arm_h.min()), float(arm_h.max())),
            'arm_knee_m': (float(arm_k.min()), float(arm_k.max())),
        }
        problems = []
        i = int(np.argmin(k))
        if k[i] < -_K_TOL:
            problems.append(
                f'{where}.rest_length_m: {self.rest_length_m:g} m is shorter than the '
                f'muscle at q_hip = {qh[i]:.3f}, q_knee = {qk[i]:.3f} rad '
                f'({length[i]:.4f} m), so the contraction goes negative ({k[i]:.3f}); '
                f'use rest_length_m >= {length.max():.4f} m'
            )
        i = int(np.argmax(k))
        if k[i] > max_contraction + _K_TOL:
            problems.append(
                f'{where}: contraction reaches {k[i]:.3f} at q_hip = {qh[i]:.3f}, '
                f'q_knee = {qk[i]:.3f} rad, above max_contraction {max_contraction:g}; '
                f'a rest_length_m near the longest length ({length.max():.4f} m) keeps '
                f'it lowest, else shorten the levers (proximal_m/distal_m) or narrow '
                f'joint_limits'
            )
        s_h, s_k = self.signs
        for joint, s, arm in (('hip', s_h, arm_h), ('knee', s_k, arm_k)):
            if s and not np.all(s * arm > 0.0):
                i = int(np.argmin(s * arm))
                role = 'flexor' if s > 0 else 'extensor'
                problems.append(
                    f'{where}.theta0_rad: the {joint} moment arm changes sign '
                    f'({arm[i]:.4f} m at q_hip = {qh[i]:.3f}, q_knee = {qk[i]:.3f} rad), '
                    f'the muscle stops being a {joint} {role}; move theta0_rad'
                    f'{"/gamma_rad" if self.biarticular else ""} so the line of pull stays '
                    f'on the {role} side over the joint range'
                )
        if problems and on_error == 'raise':
            raise ConfigError('; '.join(problems))
        if problems and on_error == 'warn':
            for msg in problems:
                warnings.warn(msg, stacklevel=2)
        return summary


class LegGeometry:
    """Contraction and moment-arm model of the six muscles (hot path + batch twin).

    Parameters
    ----------
    muscles : sequence of MuscleGeometry
        One per muscle, in :data:`conventions.MUSCLES` order.
    joint_range : JointRange, optional
        Range over which the geometry is checked (default: hip -20°..45°, knee 0°..90°).
    max_contraction : float
        Largest contraction allowed over the range (fraction).
    on_range_error : {'raise', 'warn', 'ignore'}
        What :meth:`MuscleGeometry.check_range` does about a problem.
    """

    def __init__(
        self,
        muscles,
        joint_range=None,
        *,
        max_contraction=DEFAULT_MAX_CONTRACTION,
        on_range_error='raise',
    ):
        muscles = tuple(muscles)
        names = tuple(m.name for m in muscles)
        if names != MUSCLES:
            raise ConfigError(
                f'muscles: expected {", ".join(MUSCLES)} in this order, got {", ".join(names)}'
            )
        if not (math.isfinite(max_contraction) and 0.0 < max_contraction < 1.0):
            raise ConfigError(f'max_contraction: must be within (0, 1), got {max_contraction!r}')
        self._muscles = muscles
        self._joint_range = joint_range if joint_range is not None else JointRange()
        self.max_contraction = float(max_contraction)
        self._ranges = {
            m.name: m.check_range(self._joint_range, self.max_contraction, on_error=on_range_error)
            for m in muscles
        }
        self._consts = tuple(self._fold(m) for m in muscles)

    @staticmethod
    def _fold(m):
        """Fold a muscle's parameters into the constants of the scalar hot path."""
        inv_lm = 1.0 / m.rest_length_m
        s_h, s_k = m.signs
        c0, s0 = math.cos(m.theta0_rad), math.sin(m.theta0_rad)
        if not m.biarticular:
            s = s_h if m.joint == HIP else s_k
            ac, bc = m.proximal_m, m.distal_m
            # cos α = c0 cos q + s s0 sin q,  sin α = s0 cos q - s c0 sin q
            return (
                False,
                m.joint == HIP,
                c0,
                s * s0,
                s0,
                -s * c0,
                ac * ac + bc * bc,
                2.0 * ac * bc,
                s * ac * bc,
                inv_lm,
            )
        l1, ad, cb = m.thigh_length_m, m.distal_m, m.proximal_m
        cg, sg = math.cos(m.gamma_rad), math.sin(m.gamma_rad)
        # α2 = π - γ - s_k q_knee:  cos α2 = -cg cos q + s_k sg sin q,
        #                           sin α2 = sg cos q + s_k cg sin q
        # α1 = θ0 - s_h q_hip:      cos α1 = c0 cos q + s_h s0 sin q,
        #                           sin α1 = s0 cos q - s_h c0 sin q
        return (
            True,
            l1,
            ad,
            cb,
            -cg,
            s_k * sg,
            sg,
            s_k * cg,
            c0,
            s_h * s0,
            s0,
            -s_h * c0,
            l1 * l1 + ad * ad,
            2.0 * l1 * ad,
            cb * cb,
            2.0 * cb,
            float(s_h),
            float(s_k),
            inv_lm,
        )

    @classmethod
    def from_dict(
        cls, cfg, where='', *, max_contraction=DEFAULT_MAX_CONTRACTION, on_range_error='raise'
    ):
        """Build from the ``muscles:``, ``joint_limits:`` and ``leg:`` sections.

        Parameters
        ----------
        cfg : Mapping
            Model configuration: ``muscles.<name>`` for the six muscles, optional
            ``joint_limits``, and ``leg.thigh.length_m`` (+ ``leg.shank.length_m`` if
            present, to check the shank attachments).
        where : str
            Key path of ``cfg`` ('' for the file root).
        max_contraction, on_range_error
            See the class parameters.

        Returns
        -------
        LegGeometry

        Raises
        ------
        ConfigError
            Naming the missing, unknown or impossible key.
        """
        pre = f'{where}.' if where else ''
        leg = get_mapping(cfg, 'leg', where)
        thigh = get_mapping(leg, 'thigh', f'{pre}leg')
        l1 = get_number(thigh, 'length_m', f'{pre}leg.thigh', positive=True)
        l2 = None
        if hasattr(leg.get('shank'), 'get') and 'length_m' in leg['shank']:
            l2 = get_number(leg['shank'], 'length_m', f'{pre}leg.shank', positive=True)
        sec = get_mapping(cfg, 'muscles', where)
        unknown = sorted(str(k) for k in sec if k not in _ROLES)
        if unknown:
            raise ConfigError(
                f'{pre}muscles.{unknown[0]}: unknown muscle (expected {", ".join(MUSCLES)})'
            )
        muscles = [
            MuscleGeometry.from_dict(
                name,
                get_mapping(sec, name, f'{pre}muscles'),
                f'{pre}muscles.{name}',
                thigh_length_m=l1,
                shank_length_m=l2,
            )
            for name in MUSCLES
        ]
        return cls(
            muscles,
            JointRange.from_dict(cfg, where),
            max_contraction=max_contraction,
            on_range_error=on_range_error,
        )

    @property
    def muscles(self):
        """The six :class:`MuscleGeometry`, in :data:`conventions.MUSCLES` order."""
        return self._muscles

    @property
    def joint_range(self):
        """The :class:`JointRange` the geometry was checked over."""
        return self._joint_range

    def range_summary(self):
        """Return per muscle the ``(min, max)`` of length, contraction and arms over the range.

        Returns
        -------
        dict
            ``{name: {'length_m': (lo, hi), 'contraction': ..., 'arm_hip_m': ...,
            'arm_knee_m': ...}}``.
        """
        return {name: dict(v) for name, v in self._ranges.items()}

    def evaluate(self, q_hip, q_knee):
        """Lengths, contractions and moment arms of the six muscles (scalar hot path).

        Parameters
        ----------
        q_hip, q_knee : float
            Joint angles, rad (flexion positive, zero upright).

        Returns
        -------
        tuple of 4 tuples of 6 float
            ``(lengths_m, contractions, arm_hip_m, arm_knee_m)`` in
            :data:`conventions.MUSCLES` order; ``r = -∂L/∂q`` (m), 0 about a joint the
            muscle does not cross.

        Raises
        ------
        InputError
            If an angle is not finite.
        """
        try:
            ch, sh = math.cos(q_hip), math.sin(q_hip)
            ck, sk = math.cos(q_knee), math.sin(q_knee)
        except (ValueError, TypeError):  # math raises on ±inf
            raise InputError(
                f'geometry: non-finite or non-numeric angle {q_hip!r}, {q_knee!r}'
            ) from None
        if ch != ch or ck != ck:  # NaN
            raise InputError(f'geometry: non-finite angle {q_hip!r}, {q_knee!r}')
        lengths, ks, arms_h, arms_k = [], [], [], []
        for c in self._consts:
            if not c[0]:
                _, at_hip, ca, cs, sa, ss, a, b, hb, inv_lm = c
                cq, sq = (ch, sh) if at_hip else (ck, sk)
                length = math.sqrt(a - b * (ca * cq + cs * sq))
                arm = hb * (sa * cq + ss * sq) / length
                lengths.append(length)
                ks.append(1.0 - length * inv_lm)
                if at_hip:
                    arms_h.append(arm)
                    arms_k.append(0.0)
                else:
                    arms_h.append(0.0)
                    arms_k.append(arm)
                continue
            (
                _,
                l1,
                ad,
                cb,
                c2c,
                c2s,
                s2c,
                s2s,
                c1c,
                c1s,
                s1c,
                s1s,
                a2,
                b2,
                cb2,
                two_cb,
                s_h,
                s_k,
                inv_lm,
            ) = c
            cos2 = c2c * ck + c2s * sk
            sin2 = s2c * ck + s2s * sk
            ac = math.sqrt(a2 - b2 * cos2)
            x = l1 - ad * cos2
            y = ad * sin2
            cbeta = x / ac
            sbeta = y / ac  # signed: A's side of the thigh line
            cos1 = c1c * ch + c1s * sh
            sin1 = s1c * ch + s1s * sh
            cos3 = cos1 * cbeta + sin1 * sbeta
            sin3 = sin1 * cbeta - cos1 * sbeta
            length = math.sqrt(ac * ac + cb2 - two_cb * ac * cos3)
            inv_len = 1.0 / length
            t = ac * cb * sin3
            dac = l1 * y / ac
            dbeta = ad * (l1 * cos2 - ad) / (ac * ac)
            lengths.append(length)
            ks.append(1.0 - length * inv_lm)
            arms_h.append(s_h * t * inv_len)
            arms_k.append(s_k * (dac * (ac - cb * cos3) - t * dbeta) * inv_len)
        return tuple(lengths), tuple(ks), tuple(arms_h), tuple(arms_k)

    def lengths(self, q_hip, q_knee):
        """Muscle lengths (m), :data:`conventions.MUSCLES` order, see :meth:`evaluate`."""
        return self.evaluate(q_hip, q_knee)[0]

    def contractions(self, q_hip, q_knee):
        """Contractions (fraction), :data:`conventions.MUSCLES` order, see :meth:`evaluate`."""
        return self.evaluate(q_hip, q_knee)[1]

    def moment_arms(self, q_hip, q_knee):
        """Return ``(arm_hip_m, arm_knee_m)``, two 6-tuples (m), see :meth:`evaluate`."""
        out = self.evaluate(q_hip, q_knee)
        return out[2], out[3]

    def evaluate_batch(self, q_hip, q_knee):
        """Batch twin of :meth:`evaluate` over N poses.

        Parameters
        ----------
        q_hip, q_knee : array_like, shape (N,)
            Joint angles, rad.

        Returns
        -------
        tuple of 4 numpy.ndarray, each shape (N, 6)
            ``(lengths_m, contractions, arm_hip_m, arm_knee_m)``, columns in
            :data:`conventions.MUSCLES` order.

        Raises
        ------
        InputError
            If the inputs are not 1-D of equal length or not finite.
        """
        qh = np.asarray(q_hip, dtype=float)
        qk = np.asarray(q_knee, dtype=float)
        if qh.ndim != 1 or qh.shape != qk.shape:
            raise InputError(
                f'geometry: expected two 1-D arrays of equal length, got '
                f'shapes {qh.shape} and {qk.shape}'
            )
        if not (np.all(np.isfinite(qh)) and np.all(np.isfinite(qk))):
            raise InputError('geometry: non-finite angles')
        out = np.empty((4, qh.size, len(self._muscles)))
        for j, m in enumerate(self._muscles):
            for i, col in enumerate(m.evaluate_batch(qh, qk)):
                out[i, :, j] = col
        return tuple(out)
