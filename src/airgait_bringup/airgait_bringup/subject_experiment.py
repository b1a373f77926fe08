"""`airgait experiment --subjects`: the controllers with a person in the orthosis.

For every virtual subject of ``config/subjects.yaml`` (50-110 kg, 1.55-1.95 m, support
30-70 %, with and without spasticity), on the offline harness:

1. ``airgait subject``: the controller's model from body mass and height (Winter);
2. a 62 s walk at the 2 s cycle under couple control with that model, recorded as an
   MCAP bag (``bags/``), and ``airgait identify`` on it (regulators as in
   ``couple_controller.yaml``): ``models/<subject>_identified.yaml``;
3. every controller × gait cycle (5, 2, 1 s) with the identified model:
   co-contraction, couple control with the bi-articular pair off, couple control (stance
   normal force fed forward, the shipped choice), and couple control with feedback only
   in stance (``couple_fb``), and predictive couple control (``mpc``) on the identified
   model.  ``mode: plan`` is not run: its shipped plans are made for the empty
   orthosis's model and refuse another;
4. for the target subject, couple control at 2 s with the true model as well.

``table.txt`` / ``table.csv`` / ``results.json`` hold the rows, the identification errors
against the simulated truth and the targets; ``summary.png`` shows the RMSE per subject,
and one Fig. 6-like PNG per subject for couple control at 2 s.
"""

import json
import os
import shutil

from airgait_bringup.experiment import PERIODS_S, SPEEDS_M_S, format_table

#: Conditions: experiment controller name, couple_controller overrides, model variant.
CONDITIONS = {
    'cocontraction': ('cocontraction', {}, 'identified'),
    'couple_mono': ('couple_mono', {}, 'identified'),
    'couple': ('couple', {}, 'identified'),
    'couple_fb': ('couple', {}, 'identified_fb'),
    'mpc': ('mpc', {}, 'identified'),
}
TARGET_SUBJECT = 's70_bws50'
TARGET_RMSE_DEG = 2.0
TARGET_SHIFT_MS = 30.0
TARGET_TRUE_DIFF_DEG = 0.3
RECORD_S = 62.0
RECORD_PERIOD_S = 2.0


def _prepare(name, config, cfg_dir, out_dir, seed):
    """Table model, recorded walk, identified models, true model; identification errors."""
    import copy

    import yaml

    from airgait_bringup.bag import write_trace_bag
    from airgait_bringup.identify import identify_bag, write_model
    from airgait_bringup.subject import write_subject_model
    from airgait_control.model.identification import base_parameters
    from airgait_control.model.params import read_yaml
    from airgait_sim.harness import build, run_closed_loop
    from airgait_sim.plant.config import load_sim_config
    from airgait_sim.subject.model import true_controller_model

    models = os.path.join(out_dir, 'models')
    os.makedirs(models, exist_ok=True)
    support = config.treadmill['body_weight_support'] if config.treadmill else 0.0
    table = os.path.join(models, f'{name}_table.yaml')
    write_subject_model(
        table, config.body.mass_kg, config.body.height_m, support, feed_forward=False
    )
    # The identification walk: feedback only in stance, so the commands stay off the
    # regulators' limit (the stance feed-forward clamps 40-50 % of the steps).
    law, plant, params = build(cfg_dir, seed=seed, subject=config, model_path=table)
    trace = run_closed_loop(
        law, plant, RECORD_S, period_s=RECORD_PERIOD_S, control_rate_hz=params['rate_hz']
    )
    bag = os.path.join(out_dir, 'bags', name)
    shutil.rmtree(bag, ignore_errors=True)
    os.makedirs(os.path.dirname(bag), exist_ok=True)
    write_trace_bag(bag, trace)
    from airgait_control.model.identification import IdentificationError

    try:
        result, cfg, elapsed = identify_bag(bag, table)
    except IdentificationError as exc:
        # The recording cannot be identified (e.g. saturated): the subject runs with the
        # table model, and the table says so.
        result, elapsed, refused = None, 0.0, str(exc)
        cfg = read_yaml(table)
        cfg['pam_fit'] = {'file': os.path.join(cfg_dir, 'pam_fit.yaml')}
    else:
        refused = None
    paths = {
        'table': table,
        'identified': os.path.join(models, f'{name}_identified.yaml'),
        'identified_fb': os.path.join(models, f'{name}_identified_fb.yaml'),
        'true': os.path.join(models, f'{name}_true.yaml'),
    }
    cfg['subject']['stance']['feed_forward'] = False
    write_model(paths['identified_fb'], cfg, bag)
    ff = copy.deepcopy(cfg)
    ff['subject']['stance']['feed_forward'] = True
    write_model(paths['identified'], ff, bag)
    sim = load_sim_config(os.path.join(cfg_dir, 'sim_plant_model.yaml'))
    viscous = tuple(f.viscous_nm_s_per_rad for f in sim.friction)
    true = true_controller_model(
        config, read_yaml(os.path.join(cfg_dir, 'airgait_model.yaml')), viscous
    )
    true['pam_fit'] = {'file': os.path.relpath(os.path.join(cfg_dir, 'pam_fit.yaml'), models)}
    with open(paths['true'], 'w', encoding='utf-8') as handle:
        yaml.safe_dump(true, handle, sort_keys=False)
    truth = base_parameters(plant.dynamics.params)
    truth.update(
        {
            'hip_stiffness_scale': config.passive.hip_scale,
            'knee_stiffness_scale': config.passive.knee_scale,
            'hip_damping_nm_s_per_rad': config.passive.hip_damping_nm_s_per_rad + viscous[0],
            'knee_damping_nm_s_per_rad': config.passive.knee_damping_nm_s_per_rad + viscous[1],
        }
    )
    errors = (
        None
        if result is None
        else {k: 100.0 * (result.theta[k] / v - 1.0) for k, v in truth.items()}
    )
    return paths, {
        'subject': name,
        'errors_pct': errors,
        'identify_s': elapsed,
        'theta': None if result is None else result.theta,
        'stderr': None if result is None else result.stderr,
        'truth': truth,
        'spastic': config.spasticity is not None,
        'refused': refused,
    }


def run_subjects(
    names=None, *, cycles=4, seed=1, out_dir='.', jobs=2, periods=PERIODS_S, progress=True
):
    """Prepare every subject and run every condition; return (rows, identification)."""
    from airgait_bringup.experiment import run_sweep_specs
    from airgait_common.config_files import config_dir
    from airgait_sim.subject import load_subjects

    cfg_dir = config_dir()
    subjects = load_subjects(os.path.join(cfg_dir, 'subjects.yaml'))
    names = list(names or subjects)
    unknown = [n for n in names if n not in subjects]
    if unknown:
        raise ValueError(
            f'unknown subject {unknown[0]!r} (config/subjects.yaml has {", ".join(subjects)})'
        )
    specs, ident, paths = [], [], {}
    for name in names:
        p, info = _prepare(name, subjects[name], cfg_dir, out_dir, seed)
        paths[name] = p
        ident.append(info)
        for cond, (controller, overrides, variant) in CONDITIONS.items():
            for period in periods:
                plot = period == 2.0 and cond in ('couple', 'couple_mono')
                specs.append(
                    {
                        'controller': controller,
                        'period_s': float(period),
                        'cycles': cycles,
                        'seed': seed,
                        'settle_cycles': 1,
                        'config_dir': cfg_dir,
                        'out_dir': out_dir,
                        'plot': plot,
                        'overrides': overrides,
                        'subject': subjects[name],
                        'model_path': p[variant],
                        'label': f'{name}_{cond}_{period:g}s',
                        'plant_label': f'subject {name}',
                        'meta': {'subject': name, 'condition': cond, 'model': variant},
                    }
                )
        if name == TARGET_SUBJECT:
            specs.append(
                {
                    'controller': 'couple',
                    'period_s': 2.0,
                    'cycles': cycles,
                    'seed': seed,
                    'settle_cycles': 1,
                    'config_dir': cfg_dir,
                    'out_dir': None,
                    'subject': subjects[name],
                    'model_path': p['true'],
                    'meta': {'subject': name, 'condition': 'couple', 'model': 'true'},
                }
            )
    rows = run_sweep_specs(specs, jobs=jobs, progress=progress)
    for spec, row in zip(specs, rows, strict=True):
        row.update(spec['meta'])
    return rows, ident


def check_targets(rows):
    """The subject targets: identified-model couple control at 2 s for the target subject."""
    by = {(r['subject'], r['condition'], r['period_s'], r['model']): r for r in rows}
    checks = []
    ident = by.get((TARGET_SUBJECT, 'couple', 2.0, 'identified'))
    true = by.get((TARGET_SUBJECT, 'couple', 2.0, 'true'))
    if ident:
        for joint in ('hip', 'knee'):
            v = ident[f'{joint}_rmse_deg']
            checks.append(
                {
                    'target': f'{TARGET_SUBJECT}, couple, 2 s: RMSE <= 2 deg',
                    'joint': joint,
                    'value': v,
                    'limit': TARGET_RMSE_DEG,
                    'met': bool(v <= TARGET_RMSE_DEG),
                }
            )
            s = ident[f'{joint}_time_shift_ms']
            checks.append(
                {
                    'target': f'{TARGET_SUBJECT}, couple, 2 s: |shift| <= 30 ms',
                    'joint': joint,
                    'value': s,
                    'limit': TARGET_SHIFT_MS,
                    'met': bool(s is not None and abs(s) <= TARGET_SHIFT_MS),
                }
            )
            if true:
                d = abs(v - true[f'{joint}_rmse_deg'])
                checks.append(
                    {
                        'target': f'{TARGET_SUBJECT}, couple, 2 s: |RMSE identified - '
                        'RMSE true model| <= 0.3 deg',
                        'joint': joint,
                        'value': d,
                        'limit': TARGET_TRUE_DIFF_DEG,
                        'met': bool(d <= TARGET_TRUE_DIFF_DEG),
                    }
                )
    return checks


def format_identification(ident):
    """Identification errors against the simulated truth, one line per subject."""
    keys = (
        'a1_kgm2',
        'a3_kgm2',
        'beta_kgm',
        'gamma_kgm',
        'hip_stiffness_scale',
        'knee_stiffness_scale',
        'hip_damping_nm_s_per_rad',
        'knee_damping_nm_s_per_rad',
    )
    short = ('a1', 'a3', 'beta', 'gamma', 's_hip', 's_knee', 'b_hip', 'b_knee')
    lines = [f'{"subject":<20} ' + ' '.join(f'{s:>7}' for s in short) + '   (error vs truth, %)']
    for info in ident:
        if info['errors_pct'] is None:
            lines.append(
                f'{info["subject"]:<20} identification refused ({info["refused"]}); '
                'runs with the table model'
            )
            continue
        lines.append(
            f'{info["subject"]:<20} '
            + ' '.join(f'{info["errors_pct"][k]:+7.1f}' for k in keys)
            + ('   spastic (reflex not in the model)' if info['spastic'] else '')
        )
    return '\n'.join(lines)


def format_rows(rows):
    """The condition table, grouped by subject."""
    out = []
    for subject in dict.fromkeys(r['subject'] for r in rows):
        group = [
            dict(r, controller=r['condition'] + ('' if r['model'] != 'true' else ' (true)'))
            for r in rows
            if r['subject'] == subject
        ]
        out.append(f'subject {subject}\n{format_table(group)}')
    return '\n\n'.join(out)


def plot_summary(path, rows, periods):
    """RMSE (hip, knee) per subject and condition at each gait cycle, one panel each."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    subjects = list(dict.fromkeys(r['subject'] for r in rows))
    conds = list(CONDITIONS)
    fig, axes = plt.subplots(
        2, len(periods), figsize=(4.2 * len(periods), 6.5), sharey='row', squeeze=False
    )
    for j, period in enumerate(periods):
        for i, joint in enumerate(('hip', 'knee')):
            ax = axes[i][j]
            width = 0.8 / len(conds)
            for c, cond in enumerate(conds):
                vals = [
                    next(
                        (
                            r[f'{joint}_rmse_deg']
                            for r in rows
                            if r['subject'] == s
                            and r['condition'] == cond
                            and r['period_s'] == period
                            and r['model'] != 'true'
                        ),
                        np.nan,
                    )
                    for s in subjects
                ]
                ax.bar(np.arange(len(subjects)) + c * width, vals, width, label=cond)
            ax.set_xticks(np.arange(len(subjects)) + 0.4 - width / 2)
            ax.set_xticklabels(subjects, rotation=30, ha='right', fontsize=7)
            ax.set_title(f'{joint}, {period:g} s cycle', fontsize=9)
            ax.set_ylabel('RMSE (deg)')
            ax.set_yscale('log')
    axes[0][0].legend(fontsize=7)
    fig.suptitle(
        'Tracking with a subject in the orthosis (offline harness, identified models)', fontsize=10
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(args, out_dir):
    """``airgait experiment --subjects``: run, print and write everything."""
    import csv

    from airgait_bringup.experiment import ROW_FIELDS, format_checks

    periods = tuple(args.periods or PERIODS_S)
    names = None if args.subjects in (True, []) else args.subjects
    rows, ident = run_subjects(
        names,
        cycles=args.cycles,
        seed=args.seed,
        out_dir=out_dir,
        jobs=args.jobs,
        periods=periods,
        progress=not args.quiet,
    )
    checks = check_targets(rows)
    fields = ('subject', 'condition', 'model') + ROW_FIELDS
    with open(os.path.join(out_dir, 'table.csv'), 'w', newline='', encoding='utf-8') as f:
        writer = csv.DictWriter(f, fieldnames=fields, extrasaction='ignore')
        writer.writeheader()
        for r in rows:
            writer.writerow({k: ('' if r.get(k) is None else r[k]) for k in fields})
    text = (
        format_rows(rows)
        + '\n\nidentification (62 s walk at 2 s, regulators given):\n'
        + format_identification(ident)
        + '\n\ntargets:\n'
        + format_checks(checks)
    )
    with open(os.path.join(out_dir, 'table.txt'), 'w', encoding='utf-8') as f:
        f.write(text + '\n')
    with open(os.path.join(out_dir, 'results.json'), 'w', encoding='utf-8') as f:
        json.dump(
            {
                'rows': rows,
                'identification': ident,
                'targets': checks,
                'settings': {
                    'periods_s': list(periods),
                    'cycles': args.cycles,
                    'seed': args.seed,
                    'speeds_m_s': SPEEDS_M_S,
                    'plant': 'offline harness with a subject (config/subjects.yaml)',
                },
            },
            f,
            indent=2,
            default=float,
        )
    if not args.no_plots:
        plot_summary(os.path.join(out_dir, 'summary.png'), rows, periods)
    print(text)
    print(
        f'wrote table.csv, table.txt, results.json{"" if args.no_plots else ", PNGs"} to {out_dir}'
    )
    return 0
