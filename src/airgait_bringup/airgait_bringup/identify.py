"""`airgait identify BAG`: the subject-plus-orthosis model from a recorded walk.

Reads ``joint_states`` (hip and knee angles) and ``pressure_command`` (any namespace) and,
for the belt speed, the period of ``gait_reference``; takes the orthosis geometry, PAM
fit and link lengths (and the treadmill's belt height, if it has a ``subject.stance``
section) from ``--model``; identifies by least squares
(:mod:`airgait_control.model.identification`) the base inertial parameters, the passive
stiffness scales and dampings, the joint friction and the belt contact, and writes a model
YAML that ``couple_controller`` loads (``model_config``), with the estimates and their
standard errors in an ``identification:`` section.

The regulators' time constant is taken from ``--regulator-tau-s`` (default:
``couple_controller.yaml``) and the dead time searched from ``--regulator-dead-time-s``
up by 10 ms (the graph's latency adds to it), or both are searched on a grid with
``--estimate-regulators``.

Any problem with the input (missing topics, too short, saturated, a model outside the
anthropometric range) ends with one line and exit status 2, and nothing is written.
"""

import os
import time

import numpy as np

#: Exit status for input the tool refuses.
EXIT_BAD_INPUT = 2
#: Extra dead time searched above the regulators' own (graph latency, bridge period), s.
DEAD_SEARCH_S = 0.01


def _stamp(msg):
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


class BagInputError(ValueError):
    """The bag does not hold what identification needs."""


def load_walk(path):
    """``(t, q (N, 2), commands (N, 6), period_s or None)`` from a bag."""
    from airgait_bringup.bag import find_topic, read_topics

    if not os.path.exists(path):
        raise BagInputError(f'{path}: no such bag')
    try:
        data = read_topics(path)
    except Exception as exc:  # noqa: BLE001 - rosbags raises many kinds on a bad bag
        raise BagInputError(f'{path}: cannot read the bag ({exc})') from exc
    joint, cmd = find_topic(data, 'joint_states'), find_topic(data, 'pressure_command')
    missing = [n for n, t in (('joint_states', joint), ('pressure_command', cmd)) if t is None]
    if missing:
        raise BagInputError(
            f'{path}: the bag has no {" or ".join(missing)} (recorded: '
            f'{", ".join(sorted(data)) or "nothing"})'
        )
    rows = []
    for _, msg in data[joint]:
        names = list(msg.name)
        if 'hip' in names and 'knee' in names:
            rows.append(
                (_stamp(msg), msg.position[names.index('hip')], msg.position[names.index('knee')])
            )
    if not rows:
        raise BagInputError(f'{path}: joint_states has no samples with hip and knee')
    js = np.asarray(rows, dtype=float)
    js = js[np.argsort(js[:, 0], kind='stable')]
    js = js[np.concatenate(([True], np.diff(js[:, 0]) > 0.0))]
    cm = np.array([(_stamp(m), *m.pressure_pa) for _, m in data[cmd]], dtype=float)
    cm = cm[np.argsort(cm[:, 0], kind='stable')]
    # The regulators hold the last command stamped at or before each sample.
    idx = np.searchsorted(cm[:, 0], js[:, 0], side='right') - 1
    ok = idx >= 0
    if not ok.any():
        raise BagInputError(f'{path}: pressure_command and joint_states do not overlap')
    period = None
    ref = find_topic(data, 'gait_reference')
    if ref is not None:
        periods = [m.period_s for _, m in data[ref]]
        period = float(np.median(periods)) if periods else None
    return js[ok, 0], js[ok, 1:3], cm[idx[ok], 1:7], period


def identified_model(result, model, base_cfg):
    """The model YAML mapping with the identified leg, passive joints and stance."""
    import copy

    from airgait_control.model.identification import BASE_INERTIAL

    leg = model.leg
    seg = result.segments(leg.thigh.length_m, leg.thigh.com_m, leg.shank.com_m)
    cfg = copy.deepcopy(dict(base_cfg))
    cfg['leg'] = {
        'gravity_mps2': leg.gravity_mps2,
        'thigh': {k: round(float(v), 6) for k, v in seg['thigh'].items()},
        'shank': {
            'length_m': leg.shank.length_m,
            **{k: round(float(v), 6) for k, v in seg['shank'].items()},
        },
    }
    # The orthosis links are inside the identified segments.
    cfg['orthosis'] = {
        name: {'mass_kg': 0.0, 'com_m': 0.0, 'inertia_com_kgm2': 0.0}
        for name in ('thigh', 'shank')
    }
    th = result.theta
    subject = dict(cfg.get('subject', {}))
    subject['source'] = 'airgait identify (orthosis links lumped into leg:)'
    passive = dict(subject.get('passive', {}), model='riener_edrich_1999')
    passive.update(
        {
            'hip_scale': max(th['hip_stiffness_scale'], 0.0),
            'knee_scale': max(th['knee_stiffness_scale'], 0.0),
            'hip_damping_nm_s_per_rad': max(th['hip_damping_nm_s_per_rad'], 0.0),
            'knee_damping_nm_s_per_rad': max(th['knee_damping_nm_s_per_rad'], 0.0),
        }
    )
    subject['passive'] = {
        k: (round(v, 5) if isinstance(v, float) else v) for k, v in passive.items()
    }
    if 'stance' in subject and 'contact_stiffness_n_per_m' in th:
        k = th['contact_stiffness_n_per_m']
        stance = dict(subject['stance'])
        if k > 0.0:
            stance['contact_stiffness_n_per_m'] = round(k, 1)
            mu = th['friction_x_stiffness_n_per_m'] / k
            stance['friction_coefficient'] = round(min(max(mu, 0.0), 2.0), 4)
        subject['stance'] = stance
    cfg['subject'] = subject
    cfg['identification'] = {
        'parameters': {
            k: {'value': float(v), 'stderr': float(result.stderr[k])} for k, v in th.items()
        },
        'base_inertial': list(BASE_INERTIAL),
        'regulator_tau_s': result.regulator_tau_s,
        'regulator_dead_time_s': result.regulator_dead_time_s,
        'residual_rms_nm': [float(x) for x in result.residual_rms_nm],
        'samples': int(result.samples_used),
        'duration_s': float(result.duration_s),
    }
    return cfg


def identify_bag(
    bag,
    model_path=None,
    *,
    regulator_tau_s=None,
    regulator_dead_time_s=None,
    estimate_regulators=False,
):
    """Identify a recorded walk; return ``(Identification, model mapping, seconds)``.

    Raises
    ------
    BagInputError, IdentificationError, ConfigError
        With the one-line reason.
    """
    from airgait_common.config_files import config_dir
    from airgait_common.param_spec import node_parameters
    from airgait_control.model.identification import identify
    from airgait_control.model.params import load_model, model_from_dict, read_yaml

    cfg_dir = config_dir()
    model_path = model_path or os.path.join(cfg_dir, 'airgait_model.yaml')
    model = load_model(model_path)
    base_cfg = read_yaml(model_path)
    sub = base_cfg.get('subject')
    if isinstance(sub, dict) and isinstance(sub.get('body'), dict):
        from airgait_sim.subject.anthropometry import BodySize

        BodySize(sub['body'].get('mass_kg'), sub['body'].get('height_m'))
    t, q, u, period = load_walk(bag)
    ctrl = node_parameters(cfg_dir, 'couple_controller')
    stance = None
    if isinstance(sub, dict) and isinstance(sub.get('stance'), dict):
        from airgait_control.model.subject import StanceLoad

        stance = StanceLoad.from_dict(
            sub['stance'], model.leg.thigh.length_m, model.leg.shank.length_m, 'subject.stance'
        )
    if stance is not None and stance.stride_length_m > 0.0 and period is None:
        raise BagInputError(
            f'{bag}: no gait_reference: the belt speed (stride / period) is unknown'
        )
    kwargs = {}
    if not estimate_regulators:
        tau = ctrl.get('regulator_tau_s', 0.1) if regulator_tau_s is None else regulator_tau_s
        dead = (
            ctrl.get('regulator_dead_time_s', 0.02)
            if regulator_dead_time_s is None
            else regulator_dead_time_s
        )
        # The graph adds its latency (and the bridge its update period) to the regulators'
        # dead time: the dead time is searched from the given value up by DEAD_SEARCH_S.
        kwargs = {
            'tau_grid_s': (float(tau),),
            'dead_grid_s': tuple(
                float(dead) + 0.001 * i for i in range(int(DEAD_SEARCH_S * 1000) + 1)
            ),
        }
    t0 = time.perf_counter()
    result = identify(
        t,
        q,
        u,
        model.geometry,
        model.fit,
        thigh_length_m=model.leg.thigh.length_m,
        shank_length_m=model.leg.shank.length_m,
        gravity_mps2=model.leg.gravity_mps2,
        max_pressure_pa=float(ctrl.get('max_pressure_pa', 6.0e5)),
        hip_height_m=None if stance is None else stance.hip_height_m,
        belt_speed_m_s=0.0 if stance is None else -stance.stride_length_m / period,
        slip_velocity_m_s=0.25 if stance is None else stance.slip_velocity_m_s,
        **kwargs,
    )
    elapsed = time.perf_counter() - t0
    out_cfg = identified_model(result, model, base_cfg)
    model_from_dict(dict(out_cfg, pam_fit=model.fit.to_dict()))  # it loads, or raise
    fit_ref = base_cfg.get('pam_fit')
    if isinstance(fit_ref, dict) and set(fit_ref) == {'file'}:
        out_cfg['pam_fit'] = {
            'file': os.path.join(os.path.dirname(os.path.abspath(model_path)), fit_ref['file'])
        }
    return result, out_cfg, elapsed


def write_model(path, cfg, source):
    """Write an identified model mapping (``pam_fit.file`` made relative to ``path``)."""
    import yaml

    cfg = dict(cfg)
    fit = cfg.get('pam_fit')
    if isinstance(fit, dict) and set(fit) == {'file'} and os.path.isabs(fit['file']):
        cfg['pam_fit'] = {
            'file': os.path.relpath(fit['file'], os.path.dirname(os.path.abspath(path)))
        }
    with open(path, 'w', encoding='utf-8') as handle:
        handle.write(f'# Written by `airgait identify` from {source}\n')
        yaml.safe_dump(cfg, handle, sort_keys=False)


def run(args):
    """Identify; return the exit status (messages printed)."""
    from airgait_common.errors import ConfigError
    from airgait_control.model.identification import IdentificationError

    try:
        result, out_cfg, elapsed = identify_bag(
            args.bag,
            args.model,
            regulator_tau_s=args.regulator_tau_s,
            regulator_dead_time_s=args.regulator_dead_time_s,
            estimate_regulators=args.estimate_regulators,
        )
    except (BagInputError, IdentificationError, ConfigError) as exc:
        print(f'airgait identify: {exc}')
        return EXIT_BAD_INPUT
    print(
        f'airgait identify: {result.duration_s:.1f} s walk, {result.samples_used} samples, '
        f'identified in {elapsed:.1f} s'
    )
    print(
        f'  regulators: tau {result.regulator_tau_s:g} s, dead time '
        f'{1e3 * result.regulator_dead_time_s:g} ms '
        + (
            '(both searched)'
            if args.estimate_regulators
            else '(tau given, dead time searched from the given value up)'
        )
    )
    for k, v in result.theta.items():
        print(f'  {k:30s} {v:12.5g} ± {result.stderr[k]:.3g}')
    print(
        f'  residual RMS: hip {result.residual_rms_nm[0]:.2f} N·m, knee '
        f'{result.residual_rms_nm[1]:.2f} N·m'
    )
    out = args.out or 'model.yaml'
    write_model(out, out_cfg, os.path.abspath(args.bag))
    print(f'wrote {out}')
    return 0


def main(args):
    """Entry point of ``airgait identify``."""
    return run(args)


def add_arguments(parser):
    """The options of ``airgait identify``."""
    parser.add_argument('bag', help='rosbag2 folder (MCAP or sqlite3) or .mcap file')
    parser.add_argument(
        '--model',
        help='model YAML of the orthosis and subject (default: '
        'config/airgait_model.yaml), e.g. from airgait subject',
    )
    parser.add_argument('--out', help='model YAML to write (default model.yaml)')
    parser.add_argument(
        '--regulator-tau-s',
        type=float,
        help='regulator time constant, s (default couple_controller.yaml)',
    )
    parser.add_argument(
        '--regulator-dead-time-s',
        type=float,
        help='regulator dead time, s (default couple_controller.yaml)',
    )
    parser.add_argument(
        '--estimate-regulators',
        action='store_true',
        help='search the regulator lag on a grid instead',
    )
