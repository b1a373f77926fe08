"""One subject in the orthosis: its configuration and the torques it puts on the leg.

A subject (``config/subjects.yaml``, one entry per virtual subject) has

* ``body``: ``mass_kg``, ``height_m`` -> segments by Winter's table (:mod:`.anthropometry`),
  optionally off the table by ``segment_deviation`` (an individual is not the mean);
* ``passive``: :class:`airgait_control.model.passive.PassiveJoints` (Riener & Edrich);
* ``spasticity`` (optional, ``enabled``): :mod:`.reflex`;
* ``effort`` (optional, ``enabled``): :mod:`.effort`;
* ``treadmill`` (optional, ``enabled``): :mod:`.treadmill`, with the body-weight support.

The plant's body is the subject's segments lumped with the orthosis links of the model
YAML (:meth:`Subject.leg_params`); every other contribution is an external joint torque
(:meth:`Subject.torques`), held within a plant step and advanced after it
(:meth:`Subject.advance`); the gait phase and period come from the reference
(:meth:`Subject.set_gait`), as a person on the treadmill keeps the trainer's rhythm.
"""

import copy
import math
from dataclasses import dataclass

from airgait_common.errors import ConfigError, get_mapping
from airgait_control.model.dynamics import LegParams, Segment
from airgait_control.model.passive import PassiveJoints
from airgait_control.model.subject import (
    DEFAULT_STANCE_DEPTH_M,
    reference_contact,
    unsupported_load_n,
)

from .anthropometry import BodySize, SegmentDeviation, shank_segment, thigh_segment
from .effort import EffortParams, VoluntaryEffort
from .reflex import ReflexParams, StretchReflex
from .treadmill import Treadmill, TreadmillParams

#: Foot-belt friction coefficient and slip-speed scale the controller assumes.
DEFAULT_FRICTION = 0.5
DEFAULT_SLIP_M_S = 0.25


def _enabled(cfg, where):
    value = cfg.get('enabled', True)
    if value not in (True, False):
        raise ConfigError(f'{where}.enabled: expected true or false, got {value!r}')
    return value


@dataclass(frozen=True)
class SubjectConfig:
    """A validated subject (see the module docstring)."""

    name: str
    body: BodySize
    deviation: SegmentDeviation
    passive: PassiveJoints
    spasticity: ReflexParams = None
    effort: EffortParams = None
    treadmill: dict = None

    def segments(self):
        """The subject's true ``(thigh, shank)`` (shank with foot)."""
        return self.deviation.apply(thigh_segment(self.body), shank_segment(self.body))


def subject_from_dict(cfg, name='subject'):
    """Parse one subject mapping; raise ConfigError naming the key path."""
    where = name
    if not hasattr(cfg, 'get'):
        raise ConfigError(f'{where}: expected a mapping, got {type(cfg).__name__}')
    allowed = {
        'body',
        'segment_deviation',
        'passive',
        'spasticity',
        'effort',
        'treadmill',
        'description',
    }
    unknown = sorted(str(k) for k in cfg if k not in allowed)
    if unknown:
        raise ConfigError(
            f'{where}.{unknown[0]}: unknown key (expected one of {", ".join(sorted(allowed))})'
        )
    body_cfg = get_mapping(cfg, 'body', where)
    try:
        body = BodySize(body_cfg.get('mass_kg'), body_cfg.get('height_m'))
    except ConfigError as exc:
        raise ConfigError(f'{where}.{exc}') from exc
    deviation = SegmentDeviation.from_dict(
        cfg.get('segment_deviation', {}), f'{where}.segment_deviation'
    )
    passive = PassiveJoints.from_dict(cfg.get('passive', {}), f'{where}.passive')
    spas = cfg.get('spasticity')
    spasticity = (
        ReflexParams.from_dict(spas, f'{where}.spasticity')
        if spas and _enabled(spas, f'{where}.spasticity')
        else None
    )
    eff = cfg.get('effort')
    effort = (
        EffortParams.from_dict(eff, f'{where}.effort')
        if eff and _enabled(eff, f'{where}.effort')
        else None
    )
    tread = cfg.get('treadmill')
    treadmill = dict(tread) if tread and _enabled(tread, f'{where}.treadmill') else None
    config = SubjectConfig(name, body, deviation, passive, spasticity, effort, treadmill)
    if treadmill is not None:
        thigh, shank = config.segments()
        _treadmill_params(config, thigh.length_m, shank.length_m)  # validate now
    return config


def _treadmill_params(config, thigh_m, shank_m):
    height, stride = reference_contact(thigh_m, shank_m, DEFAULT_STANCE_DEPTH_M)
    return TreadmillParams.from_dict(
        config.treadmill, f'{config.name}.treadmill', auto_height=height, auto_stride=stride
    )


def load_subjects(path):
    """Read ``subjects.yaml``: ``{name: SubjectConfig}`` in file order."""
    from airgait_control.model.params import read_yaml

    doc = read_yaml(path)
    subjects = get_mapping(doc, 'subjects', '')
    try:
        return {str(k): subject_from_dict(v, f'subjects.{k}') for k, v in subjects.items()}
    except ConfigError as exc:
        raise ConfigError(f'{path}: {exc}') from exc


class Subject:
    """The torques a subject puts on the orthosis leg.

    Parameters
    ----------
    config : SubjectConfig
    model_cfg : Mapping
        The orthosis model YAML (its ``orthosis`` links and ``leg.gravity_mps2``).
    dt_s : float
        Plant step, s.
    """

    def __init__(self, config, model_cfg, dt_s):
        self.config = config
        thigh, shank = config.segments()
        orth = get_mapping(model_cfg, 'orthosis', '')
        g = float(get_mapping(model_cfg, 'leg', '').get('gravity_mps2', 9.81))
        self.orthosis = tuple(
            Segment.from_dict(
                get_mapping(orth, name, 'orthosis'),
                f'orthosis.{name}',
                length_m=seg.length_m,
                allow_massless=True,
            )
            for name, seg in (('thigh', thigh), ('shank', shank))
        )
        self.segments = (thigh, shank)
        self.gravity_mps2 = g
        self.passive = config.passive
        self.reflex = StretchReflex(config.spasticity, dt_s) if config.spasticity else None
        self.effort = (
            VoluntaryEffort(config.effort, config.body.mass_kg) if config.effort else None
        )
        self.treadmill = None
        if config.treadmill is not None:
            self.treadmill = Treadmill(
                _treadmill_params(config, thigh.length_m, shank.length_m),
                config.body.mass_kg,
                thigh.length_m,
                shank.length_m,
                g,
            )

    def leg_params(self):
        """The plant's body: subject segments lumped with the orthosis links."""
        return LegParams(
            self.segments[0].combined(self.orthosis[0]),
            self.segments[1].combined(self.orthosis[1]),
            self.gravity_mps2,
        )

    def reset(self):
        """The subject at rest (reflex history, effort ramp)."""
        if self.reflex is not None:
            self.reflex.reset()
        if self.effort is not None:
            self.effort.reset()

    def set_gait(self, t_s, phase, period_s):
        """The reference's gait phase (0..1) and period (s) at plant time ``t_s``."""
        if self.effort is not None:
            self.effort.update(t_s, phase)
        if self.treadmill is not None:
            self.treadmill.set_period(period_s)

    def advance(self, qd_hip, qd_knee):
        """After each plant step: feed the reflex the new rates."""
        if self.reflex is not None:
            self.reflex.advance(qd_hip, qd_knee)

    def torques(self, q_hip, q_knee, qd_hip, qd_knee):
        """All the subject's torques on the leg ``(hip, knee)`` at a state, N·m."""
        th, tk = self.passive.torques(q_hip, q_knee, qd_hip, qd_knee)
        if self.reflex is not None:
            rh, rk = self.reflex.torques
            th += rh
            tk += rk
        if self.effort is not None:
            eh, ek = self.effort.torques
            th += eh
            tk += ek
        if self.treadmill is not None:
            ch, ck = self.treadmill.torques(q_hip, q_knee, qd_hip, qd_knee)
            th += ch
            tk += ck
        return th, tk

    def stiffest(self):
        """``(stiffness N/m, damping N·s/m, friction slope N·s/m)`` at the ankle (or 0s)."""
        return self.treadmill.max_slope() if self.treadmill is not None else (0.0, 0.0, 0.0)


def orthosis_model(thigh_m, shank_m, base_model_cfg):
    """The orthosis fitted to a subject's links: ``base_model_cfg`` with these lengths.

    The links are set to the subject's hip-knee and knee-ankle distances and each muscle's
    rest length is chosen as in ``config/airgait_model.yaml``: the longest length over
    the joint range widened by 5° at each end, rounded up to 1 mm (the attachments stay).
    """
    import numpy as np

    from airgait_common.conventions import MUSCLES
    from airgait_control.model.geometry import MuscleGeometry

    cfg = copy.deepcopy(dict(base_model_cfg))
    leg = copy.deepcopy(dict(cfg.get('leg', {})))
    leg['thigh'] = dict(leg.get('thigh', {}), length_m=round(float(thigh_m), 4))
    leg['shank'] = dict(leg.get('shank', {}), length_m=round(float(shank_m), 4))
    cfg['leg'] = leg
    lim = cfg.get('joint_limits', {})
    widen = math.radians(5.0)
    qh = np.linspace(
        lim.get('hip_min_rad', -0.349066) - widen, lim.get('hip_max_rad', 0.785398) + widen, 41
    )
    qk = np.linspace(
        lim.get('knee_min_rad', 0.0) - widen, lim.get('knee_max_rad', 1.570796) + widen, 41
    )
    gh, gk = (a.ravel() for a in np.meshgrid(qh, qk))
    muscles = copy.deepcopy(dict(cfg['muscles']))
    for name in MUSCLES:
        probe = dict(muscles[name], rest_length_m=10.0)
        geo = MuscleGeometry.from_dict(
            name, probe, f'muscles.{name}', thigh_length_m=leg['thigh']['length_m']
        )
        longest = float(np.max(geo.evaluate_batch(gh, gk)[0]))
        muscles[name] = dict(muscles[name], rest_length_m=math.ceil(longest * 1000.0) / 1000.0)
    cfg['muscles'] = muscles
    return cfg


def plant_model(base_model_cfg, subject=None):
    """The plant's model mapping: the orthosis of ``base_model_cfg``, fitted to ``subject``.

    Without a subject, ``base_model_cfg`` itself; with one (a :class:`SubjectConfig`), the
    orthosis with the subject's link lengths (:func:`orthosis_model`).  The offline harness
    and the ``sim_plant`` node both build their plant from it.
    """
    if subject is None:
        return base_model_cfg
    thigh, shank = subject.segments()
    return orthosis_model(thigh.length_m, shank.length_m, base_model_cfg)


def subject_named(path, name):
    """The :class:`SubjectConfig` called ``name`` in the subjects YAML at ``path``.

    Raises
    ------
    ConfigError
        If the file has no such subject (the message lists the ones it has).
    """
    subjects = load_subjects(path)
    if name not in subjects:
        raise ConfigError(
            f'subject {name!r} is not in {path} (it has: {", ".join(subjects) or "none"})'
        )
    return subjects[name]


def controller_model(
    body,
    support_fraction,
    base_model_cfg,
    *,
    passive=None,
    contact_stiffness_n_per_m=None,
    friction_coefficient=DEFAULT_FRICTION,
    slip_velocity_m_s=DEFAULT_SLIP_M_S,
):
    """The controller's model YAML mapping for a subject of this size (``airgait subject``).

    Segments by Winter's table (no individual deviation: the controller knows mass and
    height only), the orthosis links, geometry and fit of ``base_model_cfg``, the mean
    passive joints (or ``passive``) and the stance load of the support fraction.
    """
    if not (
        isinstance(support_fraction, (int, float))
        and 0.0 <= support_fraction <= 1.0
        and math.isfinite(support_fraction)
    ):
        raise ConfigError(f'body_weight_support: must be within [0, 1], got {support_fraction!r}')
    thigh, shank = thigh_segment(body), shank_segment(body)
    cfg = orthosis_model(thigh.length_m, shank.length_m, base_model_cfg)
    leg = dict(cfg.get('leg', {}))
    for name, seg in (('thigh', thigh), ('shank', shank)):
        leg[name] = {
            'length_m': round(seg.length_m, 4),
            'mass_kg': round(seg.mass_kg, 3),
            'com_m': round(seg.com_m, 4),
            'inertia_com_kgm2': round(seg.inertia_com_kgm2, 5),
        }
    cfg['leg'] = leg
    load = unsupported_load_n(body.mass_kg, support_fraction)
    if contact_stiffness_n_per_m is None:
        contact_stiffness_n_per_m = max(load, 1.0) / DEFAULT_STANCE_DEPTH_M
    height, stride = reference_contact(thigh.length_m, shank.length_m, DEFAULT_STANCE_DEPTH_M)
    cfg['subject'] = {
        'source': f'Winter table for {body.mass_kg:g} kg, {body.height_m:g} m',
        'body': {
            'mass_kg': float(body.mass_kg),
            'height_m': float(body.height_m),
            'body_weight_support': float(support_fraction),
        },
        'passive': (
            passive or PassiveJoints(hip_damping_nm_s_per_rad=1.0, knee_damping_nm_s_per_rad=0.5)
        ).to_dict(),
        'stance': {
            'feed_forward': True,
            'friction_feed_forward': False,
            'hip_height_m': round(height, 4),
            'unsupported_load_n': round(load, 2),
            'contact_stiffness_n_per_m': round(float(contact_stiffness_n_per_m), 1),
            'friction_coefficient': float(friction_coefficient),
            'slip_velocity_m_s': float(slip_velocity_m_s),
            'stride_length_m': round(stride, 4),
        },
    }
    return cfg


def true_controller_model(config, base_model_cfg, viscous_friction_nm_s_per_rad=(0.0, 0.0)):
    """The model YAML mapping a perfect identification of this subject would give.

    The subject's own segments (with its ``segment_deviation``), its passive joints with
    the damping of subject plus orthosis bearings (``viscous_friction_nm_s_per_rad`` of
    the simulated leg: identification cannot tell them apart) and its treadmill.
    """
    import dataclasses

    thigh, shank = config.segments()
    support = config.treadmill['body_weight_support'] if config.treadmill else 0.0
    passive = dataclasses.replace(
        config.passive,
        hip_damping_nm_s_per_rad=config.passive.hip_damping_nm_s_per_rad
        + viscous_friction_nm_s_per_rad[0],
        knee_damping_nm_s_per_rad=config.passive.knee_damping_nm_s_per_rad
        + viscous_friction_nm_s_per_rad[1],
    )
    cfg = controller_model(config.body, support, base_model_cfg, passive=passive)
    for name, seg in (('thigh', thigh), ('shank', shank)):
        cfg['leg'][name] = {
            'length_m': seg.length_m,
            'mass_kg': seg.mass_kg,
            'com_m': seg.com_m,
            'inertia_com_kgm2': seg.inertia_com_kgm2,
        }
    cfg['subject']['source'] = f'the simulated subject {config.name} (true values)'
    if config.treadmill:
        tm = _treadmill_params(config, thigh.length_m, shank.length_m)
        load = unsupported_load_n(config.body.mass_kg, support)
        k = (
            tm.stiffness_n_per_m
            if tm.stiffness_n_per_m != 'auto'
            else max(load, 1.0) / DEFAULT_STANCE_DEPTH_M
        )
        cfg['subject']['stance'].update(
            {
                'hip_height_m': tm.hip_height_m,
                'contact_stiffness_n_per_m': k,
                'friction_coefficient': tm.friction_coefficient,
                'slip_velocity_m_s': tm.slip_velocity_m_s,
                'stride_length_m': tm.stride_length_m,
            }
        )
    else:
        del cfg['subject']['stance']
    return cfg
