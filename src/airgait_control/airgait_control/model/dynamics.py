"""Rigid two-link leg dynamics: the Newton-Euler couples of eqs. (8)-(9), corrected.

The leg (human segment plus orthosis link, lumped by the parallel-axis theorem) is a
planar double pendulum hanging from a fixed hip: link 1 = thigh, link 2 = shank
(+ foot, see ``config/airgait_model.yaml``), revolute hip and knee, gravity along -y.

Two coordinate sets are used (mapping in :mod:`.conventions`):

* paper coordinates (eqs. 8-9): θ1 = thigh angle from the forward horizontal, θ2 = knee
  angle relative to the thigh in the same rotational sense, couples ``C1, C2``;
* joint coordinates (everything else): anatomical ``q_hip, q_knee`` (flexion positive,
  zero upright) and torques ``tau_hip, tau_knee``.

In joint coordinates the model is ``tau = M(q) qdd + h(q, qd)`` with ``h`` the
Coriolis/centrifugal plus gravity terms.  The scalar methods are the controller's hot
path (plain :mod:`math`, constants folded in ``__init__``); every one has a numpy
``*_batch`` twin over N states.
"""

import math
from dataclasses import dataclass

import numpy as np

from airgait_common.errors import ConfigError, InputError, get_mapping, get_number

_HALF_PI = 0.5 * math.pi

#: Upper bound on ``leg.gravity_mps2``: catches cm/s² or similar unit slips.
_MAX_GRAVITY_MPS2 = 20.0

_HUMAN_KEYS = frozenset({'length_m', 'mass_kg', 'com_m', 'inertia_com_kgm2'})
_ORTHOSIS_KEYS = frozenset({'mass_kg', 'com_m', 'inertia_com_kgm2'})


def _reject_unknown(cfg, allowed, where):
    """Raise a ConfigError for keys of ``cfg`` not in ``allowed`` (typos would be ignored)."""
    unknown = sorted(str(k) for k in cfg if k not in allowed)
    if unknown:
        raise ConfigError(
            f'{where}.{unknown[0]}: unknown key (expected one of {", ".join(sorted(allowed))})'
        )


@dataclass(frozen=True)
class Segment:
    """Inertial description of one rigid link.

    Attributes
    ----------
    length_m : float
        Joint-to-joint length (hip-knee for the thigh, knee-ankle for the shank), m.
    mass_kg : float
        Mass, kg.
    com_m : float
        Distance of the centre of mass from the proximal joint, along the link, m.
    inertia_com_kgm2 : float
        Moment of inertia about the centre of mass, normal to the sagittal plane, kg·m².
    """

    length_m: float
    mass_kg: float
    com_m: float
    inertia_com_kgm2: float

    def validate(self, where='segment', *, allow_massless=False):
        """Check that the segment is physically possible.

        Parameters
        ----------
        where : str
            Key path used in error messages (e.g. ``leg.thigh``).
        allow_massless : bool
            Accept ``mass_kg == 0`` (with zero inertia), e.g. "no orthosis link".

        Raises
        ------
        ConfigError
            Naming the offending key.
        """
        values = (
            ('length_m', self.length_m),
            ('mass_kg', self.mass_kg),
            ('com_m', self.com_m),
            ('inertia_com_kgm2', self.inertia_com_kgm2),
        )
        for key, value in values:
            if not math.isfinite(value):
                raise ConfigError(f'{where}.{key}: must be finite, got {value!r}')
        if self.length_m <= 0.0:
            raise ConfigError(f'{where}.length_m: must be > 0, got {self.length_m!r}')
        if self.mass_kg < 0.0 or (self.mass_kg == 0.0 and not allow_massless):
            raise ConfigError(f'{where}.mass_kg: must be > 0, got {self.mass_kg!r}')
        if not 0.0 <= self.com_m <= self.length_m:
            raise ConfigError(
                f'{where}.com_m: must lie on the link, within [0, '
                f'{self.length_m:g}] m from the proximal joint, got '
                f'{self.com_m!r}'
            )
        if self.inertia_com_kgm2 < 0.0 or (self.inertia_com_kgm2 == 0.0 and self.mass_kg > 0.0):
            raise ConfigError(
                f'{where}.inertia_com_kgm2: must be > 0, got {self.inertia_com_kgm2!r}'
            )
        if self.mass_kg == 0.0 and self.inertia_com_kgm2 > 0.0:
            raise ConfigError(
                f'{where}.inertia_com_kgm2: a massless link has no inertia, '
                f'got {self.inertia_com_kgm2!r}'
            )
        # A radius of gyration longer than the link itself means a unit slip (g·cm², ...):
        # limb segments have k/l ~ 0.3 (Winter), rods 0.29.
        bound = self.mass_kg * self.length_m**2
        if self.inertia_com_kgm2 > bound:
            raise ConfigError(
                f'{where}.inertia_com_kgm2: {self.inertia_com_kgm2:g} kg·m² '
                f'exceeds mass·length² = {bound:g} kg·m² (radius of gyration '
                f'longer than the link; check the unit)'
            )

    @classmethod
    def from_dict(cls, cfg, where, *, length_m=None, allow_massless=False):
        """Read a segment from a mapping.

        Parameters
        ----------
        cfg : Mapping
            Keys ``mass_kg``, ``com_m``, ``inertia_com_kgm2`` and, unless ``length_m``
            is given, ``length_m``.
        where : str
            Key path of ``cfg`` (for error messages), e.g. ``leg.thigh``.
        length_m : float, optional
            Link length to use instead of reading it (an orthosis link spans the same
            joint-to-joint distance as the human segment it is strapped to), m.
        allow_massless : bool
            See :meth:`validate`.

        Returns
        -------
        Segment

        Raises
        ------
        ConfigError
            Naming the missing, unknown or out-of-range key.
        """
        if not hasattr(cfg, 'get'):
            raise ConfigError(f'{where}: expected a mapping, got {type(cfg).__name__}')
        if length_m is None:
            _reject_unknown(cfg, _HUMAN_KEYS, where)
            length_m = get_number(cfg, 'length_m', where, positive=True)
        else:
            if 'length_m' in cfg:
                raise ConfigError(
                    f'{where}.length_m: not allowed here; the link length '
                    f'is that of the human segment ({length_m:g} m)'
                )
            _reject_unknown(cfg, _ORTHOSIS_KEYS, where)
        lower = 0.0 if allow_massless else None
        seg = cls(
            length_m=float(length_m),
            mass_kg=get_number(cfg, 'mass_kg', where, minimum=lower, positive=not allow_massless),
            com_m=get_number(cfg, 'com_m', where, minimum=0.0),
            inertia_com_kgm2=get_number(
                cfg, 'inertia_com_kgm2', where, minimum=lower, positive=not allow_massless
            ),
        )
        seg.validate(where, allow_massless=allow_massless)
        return seg

    def combined(self, other):
        """Lump this link and ``other`` (same length, rigidly joined) into one segment.

        Parallel-axis theorem: mass ``m = ma + mb``, centre of mass
        ``c = (ma ca + mb cb) / m`` and inertia about it
        ``I = Ia + ma (ca - c)² + Ib + mb (cb - c)²``.

        Parameters
        ----------
        other : Segment
            E.g. the orthosis link strapped to this human segment.

        Returns
        -------
        Segment
        """
        if not math.isclose(self.length_m, other.length_m, rel_tol=1e-12, abs_tol=0.0):
            raise ConfigError(
                f'cannot combine links of different lengths '
                f'({self.length_m:g} m and {other.length_m:g} m)'
            )
        mass = self.mass_kg + other.mass_kg
        com = (self.mass_kg * self.com_m + other.mass_kg * other.com_m) / mass
        inertia = (
            self.inertia_com_kgm2
            + self.mass_kg * (self.com_m - com) ** 2
            + other.inertia_com_kgm2
            + other.mass_kg * (other.com_m - com) ** 2
        )
        return Segment(self.length_m, mass, com, inertia)

    def scaled(self, mass_factor=1.0, inertia_factor=1.0):
        """Return a copy with mass and inertia scaled (centre of mass kept), for mismatch.

        Parameters
        ----------
        mass_factor, inertia_factor : float
            Positive multipliers of ``mass_kg`` and ``inertia_com_kgm2``.

        Returns
        -------
        Segment
        """
        for name, factor in (('mass_factor', mass_factor), ('inertia_factor', inertia_factor)):
            if not (math.isfinite(factor) and factor > 0.0):
                raise InputError(f'{name}: must be a finite number > 0, got {factor!r}')
        return Segment(
            self.length_m,
            self.mass_kg * mass_factor,
            self.com_m,
            self.inertia_com_kgm2 * inertia_factor,
        )


@dataclass(frozen=True)
class LegParams:
    """Effective (human + orthosis) thigh and shank, and gravity.

    Attributes
    ----------
    thigh, shank : Segment
        Effective links; ``thigh.length_m`` is the hip-knee distance d21 of eq. (8).
    gravity_mps2 : float
        Gravitational acceleration, m/s².
    """

    thigh: Segment
    shank: Segment
    gravity_mps2: float = 9.81

    def validate(self, where='leg'):
        """Check both links and gravity; raise ConfigError naming the key."""
        self.thigh.validate(f'{where}.thigh')
        self.shank.validate(f'{where}.shank')
        g = self.gravity_mps2
        if not (math.isfinite(g) and 0.0 <= g <= _MAX_GRAVITY_MPS2):
            raise ConfigError(
                f'{where}.gravity_mps2: must be within [0, {_MAX_GRAVITY_MPS2:g}] m/s², got {g!r}'
            )

    @classmethod
    def from_dict(cls, cfg, where=''):
        """Build the effective leg from the ``leg:`` and ``orthosis:`` sections.

        Parameters
        ----------
        cfg : Mapping
            Model configuration holding ``leg`` (``gravity_mps2``, ``thigh``, ``shank``
            with ``length_m, mass_kg, com_m, inertia_com_kgm2``) and ``orthosis``
            (``thigh``, ``shank`` with ``mass_kg, com_m, inertia_com_kgm2``; the orthosis
            links share the human lengths).  An orthosis link may be massless.
        where : str
            Key path of ``cfg`` inside a larger configuration ('' for the file root).

        Returns
        -------
        LegParams
            Human and orthosis links lumped per segment by :meth:`Segment.combined`.

        Raises
        ------
        ConfigError
            Naming the missing, unknown or out-of-range key.
        """
        pre = f'{where}.' if where else ''
        leg = get_mapping(cfg, 'leg', where)
        orth = get_mapping(cfg, 'orthosis', where)
        _reject_unknown(leg, {'gravity_mps2', 'thigh', 'shank'}, f'{pre}leg')
        _reject_unknown(orth, {'thigh', 'shank'}, f'{pre}orthosis')
        g = get_number(leg, 'gravity_mps2', f'{pre}leg', minimum=0.0, maximum=_MAX_GRAVITY_MPS2)
        links = []
        for name in ('thigh', 'shank'):
            human = Segment.from_dict(get_mapping(leg, name, f'{pre}leg'), f'{pre}leg.{name}')
            device = Segment.from_dict(
                get_mapping(orth, name, f'{pre}orthosis'),
                f'{pre}orthosis.{name}',
                length_m=human.length_m,
                allow_massless=True,
            )
            links.append(human.combined(device))
        params = cls(links[0], links[1], g)
        params.validate(f'{pre}leg')
        return params

    def scaled(self, mass_factor=1.0, inertia_factor=1.0):
        """Return a copy with both links' mass and inertia scaled (simulator mismatch).

        Parameters
        ----------
        mass_factor, inertia_factor : float
            Positive multipliers, see :meth:`Segment.scaled`.

        Returns
        -------
        LegParams
        """
        return LegParams(
            self.thigh.scaled(mass_factor, inertia_factor),
            self.shank.scaled(mass_factor, inertia_factor),
            self.gravity_mps2,
        )


def _states(x, name):
    """Return ``x`` as a finite float array of shape (N, 2) or raise InputError."""
    a = np.asarray(x, dtype=float)
    if a.ndim != 2 or a.shape[1] != 2:
        raise InputError(f'{name}: expected shape (N, 2), got {a.shape}')
    if not np.all(np.isfinite(a)):
        raise InputError(f'{name}: non-finite values')
    return a


class LegDynamics:
    r"""Inverse and forward dynamics of the two-link leg (eqs. 8-9, corrected).

    With thigh mass ``m1``, COM distance ``d1`` from the hip, inertia ``I11`` about its
    COM, shank ``m2``, ``d2`` (from the knee), ``I22``, hip-knee distance ``d21 = l1``
    and gravity ``g``, Lagrange's equations of the double pendulum in paper coordinates
    are::

        C1 = (I11 + I22 + m1 d1² + m2 (d21² + d2² + 2 d21 d2 cos θ2)) θ̈1
             + (I22 + m2 (d2² + d21 d2 cos θ2)) θ̈2
             - m2 d21 d2 sin θ2 (2 θ̇1 θ̇2 + θ̇2²)
             + (m1 d1 + m2 d21) g cos θ1 + m2 d2 g cos(θ1 + θ2)
        C2 = (I22 + m2 (d2² + d21 d2 cos θ2)) θ̈1 + (I22 + m2 d2²) θ̈2
             + m2 d21 d2 sin θ2 θ̇1² + m2 d2 g cos(θ1 + θ2)

    Term by term against the printed eq. (8):

    ========================================  ==========================================
    printed term                              status / what is implemented
    ========================================  ==========================================
    I11 θ̈1, I22 θ̈1, I22 θ̈2                   correct
    θ̈1 d1² m1, θ̈1 d2² m2, θ̈2 d2² m2          correct
    θ̈1 d21² m2                                correct
    d21 g m2 cos(θ1 + θ2)                     typo: d2 g m2 cos(θ1 + θ2) (shank COM)
    d1 g m1 cos θ1                            correct
    d21 g m2 cos θ1                           correct (shank mass carried at the knee)
    -θ̇2² d2 d21 m2 sin θ2                     correct
    2 θ̇1² d2 d21 m2 cos θ2                    typo: 2 θ̈1 d2 d21 m2 cos θ2 (acceleration)
    θ̇2² d2 d21 m2 cos θ2                      typo: θ̈2 d2 d21 m2 cos θ2 (acceleration)
    -2 θ̇1 θ̇2 d2 d21 m2 sin θ2                 correct
    ========================================  ==========================================

    so the velocity terms are ``-m2 d21 d2 sin θ2 (2 θ̇1 θ̇2 + θ̇2²)``.  The printed
    eq. (9), ``I22 (θ̈1 + θ̈2) + d2 m2 (d21 sin θ2 θ̇1² + g cos(θ1 + θ2)
    + d2 (θ̈1 + θ̈2) + θ̈1 d21 cos θ2)``, is correct term by term and is what
    :meth:`couples` evaluates.

    In joint coordinates (θ1 = q_hip - π/2, θ2 = -q_knee, C1 = τ_hip, C2 = -τ_knee) with
    ``a1 = I11 + I22 + m1 d1² + m2 (d21² + d2²)``, ``a2 = m2 d21 d2``,
    ``a3 = I22 + m2 d2²``, ``G1 = (m1 d1 + m2 d21) g``, ``G2 = m2 d2 g``::

        M = [[a1 + 2 a2 cos q_knee, -(a3 + a2 cos q_knee)],
             [-(a3 + a2 cos q_knee), a3]]
        h_hip  = a2 sin q_knee (q̇_knee² - 2 q̇_hip q̇_knee) + G1 sin q_hip
                 + G2 sin(q_hip - q_knee)
        h_knee = a2 sin q_knee q̇_hip² - G2 sin(q_hip - q_knee)

    Parameters
    ----------
    params : LegParams
        Effective links and gravity.
    """

    def __init__(self, params):
        params.validate()
        self.params = params
        th, sh = params.thigh, params.shank
        m1, d1, i1 = th.mass_kg, th.com_m, th.inertia_com_kgm2
        m2, d2, i2 = sh.mass_kg, sh.com_m, sh.inertia_com_kgm2
        l1, g = th.length_m, params.gravity_mps2
        # Folded constants: the hot path is then a handful of multiplies.
        self._a1 = i1 + i2 + m1 * d1 * d1 + m2 * (l1 * l1 + d2 * d2)
        self._a2 = m2 * l1 * d2
        self._a3 = i2 + m2 * d2 * d2
        self._g1 = (m1 * d1 + m2 * l1) * g
        self._g2 = m2 * d2 * g

    @classmethod
    def from_dict(cls, cfg, where=''):
        """Build from the ``leg:`` and ``orthosis:`` sections, see :meth:`LegParams.from_dict`."""
        return cls(LegParams.from_dict(cfg, where))

    # ------------------------------------------------------------------ paper coordinates
    def couples(self, th1, th2, th1d, th2d, th1dd, th2dd):
        """Joint couples of eqs. (8)-(9), corrected, in paper coordinates.

        Parameters
        ----------
        th1, th2 : float
            Thigh angle from the forward horizontal and knee angle relative to the thigh
            (same rotational sense), rad.
        th1d, th2d : float
            Their rates, rad/s.
        th1dd, th2dd : float
            Their accelerations, rad/s².

        Returns
        -------
        tuple of float
            ``(C1, C2)``, N·m.
        """
        a2 = self._a2
        try:
            c2, s2 = math.cos(th2), math.sin(th2)
            grav2 = self._g2 * math.cos(th1 + th2)
            g1 = self._g1 * math.cos(th1)
        except (ValueError, TypeError):  # math raises on ±inf
            raise InputError(
                f'couples: non-finite or non-numeric angle {th1!r}, {th2!r}'
            ) from None
        m12 = self._a3 + a2 * c2
        c_1 = (
            (self._a1 + 2.0 * a2 * c2) * th1dd
            + m12 * th2dd
            - a2 * s2 * (2.0 * th1d + th2d) * th2d
            + g1
            + grav2
        )
        c_2 = m12 * th1dd + self._a3 * th2dd + a2 * s2 * th1d * th1d + grav2
        if not (math.isfinite(c_1) and math.isfinite(c_2)):
            raise InputError('couples: non-finite input')
        return c_1, c_2

    # ------------------------------------------------------------------ joint coordinates
    def inverse_dynamics(self, q_hip, q_knee, qd_hip, qd_knee, qdd_hip, qdd_knee):
        """Joint torques needed for a motion: ``tau = M(q) qdd + h(q, qd)`` (hot path).

        Parameters
        ----------
        q_hip, q_knee : float
            Joint angles, rad (flexion positive, zero upright).
        qd_hip, qd_knee : float
            Joint rates, rad/s.
        qdd_hip, qdd_knee : float
            Joint accelerations, rad/s².

        Returns
        -------
        tuple of float
            ``(tau_hip, tau_knee)``, N·m, flexion positive.

        Raises
        ------
        InputError
            If an input is not finite.
        """
        a2 = self._a2
        try:
            ck, sk = math.cos(q_knee), math.sin(q_knee)
            grav2 = self._g2 * math.sin(q_hip - q_knee)
            g1 = self._g1 * math.sin(q_hip)
        except (ValueError, TypeError):  # math raises on ±inf
            raise InputError(
                f'inverse_dynamics: non-finite or non-numeric angle {q_hip!r}, {q_knee!r}'
            ) from None
        m12 = -(self._a3 + a2 * ck)
        tau_h = (
            (self._a1 + 2.0 * a2 * ck) * qdd_hip
            + m12 * qdd_knee
            + a2 * sk * (qd_knee - 2.0 * qd_hip) * qd_knee
            + g1
            + grav2
        )
        tau_k = m12 * qdd_hip + self._a3 * qdd_knee + a2 * sk * qd_hip * qd_hip - grav2
        if not (math.isfinite(tau_h) and math.isfinite(tau_k)):
            raise InputError('inverse_dynamics: non-finite input')
        return tau_h, tau_k

    def mass_matrix(self, q_hip, q_knee):
        """Joint-space mass matrix entries.

        Parameters
        ----------
        q_hip, q_knee : float
            Joint angles, rad.

        Returns
        -------
        tuple of float
            ``(m11, m12, m22)``, kg·m²; ``M = [[m11, m12], [m12, m22]]``.
        """
        if not (math.isfinite(q_hip) and math.isfinite(q_knee)):
            raise InputError(f'mass_matrix: non-finite angle {q_hip!r}, {q_knee!r}')
        ck = math.cos(q_knee)
        return self._a1 + 2.0 * self._a2 * ck, -(self._a3 + self._a2 * ck), self._a3

    def bias(self, q_hip, q_knee, qd_hip, qd_knee):
        """Coriolis/centrifugal plus gravity torques ``h(q, qd)``.

        Parameters
        ----------
        q_hip, q_knee : float
            Joint angles, rad.
        qd_hip, qd_knee : float
            Joint rates, rad/s.

        Returns
        -------
        tuple of float
            ``(h1, h2)``, N·m, so that ``tau = M(q) qdd + h``.
        """
        return self.inverse_dynamics(q_hip, q_knee, qd_hip, qd_knee, 0.0, 0.0)

    def gravity(self, q_hip, q_knee):
        """Return the static joint torques that hold the leg still against gravity.

        Parameters
        ----------
        q_hip, q_knee : float
            Joint angles, rad.

        Returns
        -------
        tuple of float
            ``(g_hip, g_knee)``, N·m (= ``h`` at zero rates).
        """
        if not (math.isfinite(q_hip) and math.isfinite(q_knee)):
            raise InputError(f'gravity: non-finite angle {q_hip!r}, {q_knee!r}')
        grav2 = self._g2 * math.sin(q_hip - q_knee)
        return self._g1 * math.sin(q_hip) + grav2, -grav2

    def forward_dynamics(self, q, qd, tau):
        """Joint accelerations produced by joint torques: ``qdd = M⁻¹ (tau - h)``.

        Parameters
        ----------
        q : sequence of 2 float
            ``(q_hip, q_knee)``, rad.
        qd : sequence of 2 float
            ``(qd_hip, qd_knee)``, rad/s.
        tau : sequence of 2 float
            ``(tau_hip, tau_knee)``, N·m.

        Returns
        -------
        tuple of float
            ``(qdd_hip, qdd_knee)``, rad/s².
        """
        q_hip, q_knee = q
        qd_hip, qd_knee = qd
        tau_hip, tau_knee = tau
        a2 = self._a2
        try:
            ck, sk = math.cos(q_knee), math.sin(q_knee)
            grav2 = self._g2 * math.sin(q_hip - q_knee)
            g1 = self._g1 * math.sin(q_hip)
        except (ValueError, TypeError):  # math raises on ±inf
            raise InputError(f'forward_dynamics: non-finite or non-numeric angle {q!r}') from None
        m11 = self._a1 + 2.0 * a2 * ck
        m12 = -(self._a3 + a2 * ck)
        m22 = self._a3
        r1 = tau_hip - (a2 * sk * (qd_knee - 2.0 * qd_hip) * qd_knee + g1 + grav2)
        r2 = tau_knee - (a2 * sk * qd_hip * qd_hip - grav2)
        # det M > 0 for any pose: M is a positive-definite inertia (I11, I22 > 0).
        inv_det = 1.0 / (m11 * m22 - m12 * m12)
        qdd_h = (m22 * r1 - m12 * r2) * inv_det
        qdd_k = (m11 * r2 - m12 * r1) * inv_det
        if not (math.isfinite(qdd_h) and math.isfinite(qdd_k)):
            raise InputError('forward_dynamics: non-finite input')
        return qdd_h, qdd_k

    def kinetic_energy(self, q_hip, q_knee, qd_hip, qd_knee):
        """Kinetic energy ``½ qdᵀ M(q) qd``, J."""
        m11, m12, m22 = self.mass_matrix(q_hip, q_knee)
        return 0.5 * (
            m11 * qd_hip * qd_hip + 2.0 * m12 * qd_hip * qd_knee + m22 * qd_knee * qd_knee
        )

    def potential_energy(self, q_hip, q_knee):
        """Gravitational potential energy, J, zero with both COMs at hip height.

        Its gradient is :meth:`gravity`.
        """
        if not (math.isfinite(q_hip) and math.isfinite(q_knee)):
            raise InputError(f'potential_energy: non-finite angle {q_hip!r}, {q_knee!r}')
        return -(self._g1 * math.cos(q_hip) + self._g2 * math.cos(q_hip - q_knee))

    # ------------------------------------------------------------------ batch twins
    def mass_matrix_batch(self, q):
        """Mass matrices of N poses.

        Parameters
        ----------
        q : array_like, shape (N, 2)
            ``(q_hip, q_knee)`` per row, rad.

        Returns
        -------
        numpy.ndarray, shape (N, 3)
            Columns ``m11, m12, m22``, kg·m².
        """
        q = _states(q, 'q')
        ck = np.cos(q[:, 1])
        out = np.empty((q.shape[0], 3))
        out[:, 0] = self._a1 + 2.0 * self._a2 * ck
        out[:, 1] = -(self._a3 + self._a2 * ck)
        out[:, 2] = self._a3
        return out

    def gravity_batch(self, q):
        """Gravity torques of N poses, shape (N, 2), N·m (see :meth:`gravity`)."""
        q = _states(q, 'q')
        grav2 = self._g2 * np.sin(q[:, 0] - q[:, 1])
        return np.column_stack((self._g1 * np.sin(q[:, 0]) + grav2, -grav2))

    def bias_batch(self, q, qd):
        """Bias torques ``h`` of N states, shape (N, 2), N·m (see :meth:`bias`).

        Parameters
        ----------
        q : array_like, shape (N, 2)
            Joint angles, rad.
        qd : array_like, shape (N, 2)
            Joint rates, rad/s.
        """
        q = _states(q, 'q')
        qd = _states(qd, 'qd')
        if qd.shape != q.shape:
            raise InputError(f'qd: expected shape {q.shape}, got {qd.shape}')
        coef = self._a2 * np.sin(q[:, 1])
        h = self.gravity_batch(q)
        h[:, 0] += coef * (qd[:, 1] - 2.0 * qd[:, 0]) * qd[:, 1]
        h[:, 1] += coef * qd[:, 0] ** 2
        return h

    def inverse_dynamics_batch(self, q, qd, qdd):
        """Joint torques of N states, shape (N, 2), N·m (see :meth:`inverse_dynamics`).

        Parameters
        ----------
        q, qd, qdd : array_like, shape (N, 2)
            Joint angles (rad), rates (rad/s) and accelerations (rad/s²), columns
            ``hip, knee``.
        """
        qdd = _states(qdd, 'qdd')
        m = self.mass_matrix_batch(q)
        if qdd.shape[0] != m.shape[0]:
            raise InputError(f'qdd: expected shape {(m.shape[0], 2)}, got {qdd.shape}')
        tau = self.bias_batch(q, qd)
        tau[:, 0] += m[:, 0] * qdd[:, 0] + m[:, 1] * qdd[:, 1]
        tau[:, 1] += m[:, 1] * qdd[:, 0] + m[:, 2] * qdd[:, 1]
        return tau

    def forward_dynamics_batch(self, q, qd, tau):
        """Joint accelerations of N states, shape (N, 2), rad/s².

        Parameters
        ----------
        q : array_like, shape (N, 2)
            Joint angles, rad.
        qd : array_like, shape (N, 2)
            Joint rates, rad/s.
        tau : array_like, shape (N, 2)
            Joint torques, N·m.
        """
        tau = _states(tau, 'tau')
        m = self.mass_matrix_batch(q)
        if tau.shape[0] != m.shape[0]:
            raise InputError(f'tau: expected shape {(m.shape[0], 2)}, got {tau.shape}')
        r = tau - self.bias_batch(q, qd)
        det = m[:, 0] * m[:, 2] - m[:, 1] ** 2
        return np.column_stack(
            (
                (m[:, 2] * r[:, 0] - m[:, 1] * r[:, 1]) / det,
                (m[:, 0] * r[:, 1] - m[:, 1] * r[:, 0]) / det,
            )
        )

    def kinetic_energy_batch(self, q, qd):
        """Kinetic energies of N states, shape (N,), J."""
        m = self.mass_matrix_batch(q)
        qd = _states(qd, 'qd')
        return 0.5 * (
            m[:, 0] * qd[:, 0] ** 2 + 2.0 * m[:, 1] * qd[:, 0] * qd[:, 1] + m[:, 2] * qd[:, 1] ** 2
        )

    def potential_energy_batch(self, q):
        """Potential energies of N poses, shape (N,), J (see :meth:`potential_energy`)."""
        q = _states(q, 'q')
        return -(self._g1 * np.cos(q[:, 0]) + self._g2 * np.cos(q[:, 0] - q[:, 1]))
