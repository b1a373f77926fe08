"""`airgait experiment`: the paper's comparison as a sweep anyone can rerun.

Controllers {co-contraction baseline, couple control, couple control with the
bi-articular pair off, couple control with planned feed-forward (``mode: plan``, the
couple law where no shipped plan fits)} × gait cycles {5 s, 2 s, 1 s} (the paper's 0.28,
0.70 and 1.40 m/s) on the offline harness (:mod:`airgait_sim.harness`: the shipped controller
config, the simulated leg with its default model mismatch, one seed for every
condition, so all conditions meet the same plant and the same sensor noise).  Each
condition walks a start ramp of one cycle, one settling cycle, then ``--cycles``
evaluated cycles.

The results folder gets ``table.csv``, ``results.json`` (rows, the tracking targets
and whether they are met, the settings) and per condition a PNG of reference vs measured
excursion like the paper's Fig. 6.  ``--live CONTROLLER`` runs one condition on the live
ROS graph instead (``--record`` also writes every topic to an MCAP rosbag2 that
``airgait report`` reads back, and checks it against the publishers' counters:
:mod:`airgait_bringup.bag_check`).
"""

import csv
import json
import math
import os
import sys

from airgait_common.config_files import config_dir as shipped_config_dir

#: Controller conditions: the couple_controller parameters that select each.
CONTROLLERS = {
    'cocontraction': {'mode': 'cocontraction'},
    'couple': {'mode': 'couple', 'use_biarticular': True},
    'couple_mono': {'mode': 'couple', 'use_biarticular': False},
    'couple_plan': {'mode': 'plan', 'use_biarticular': True},
    'mpc': {'mode': 'mpc', 'use_biarticular': True},
}
LABELS = {
    'cocontraction': 'Co-contraction position control (baseline)',
    'couple': 'Couple control',
    'couple_mono': 'Couple control, bi-articular pair off',
    'couple_plan': 'Couple control, planned (mode plan)',
    'mpc': 'Predictive couple control (mode mpc)',
}
#: Gait cycles of the paper (s) and the treadmill speed each stands for (m/s).
SPEEDS_M_S = {5.0: 0.28, 2.0: 0.70, 1.0: 1.40}
PERIODS_S = tuple(SPEEDS_M_S)

#: The paper's time shift at the 2 s cycle (s), and the tracking targets.
PAPER_SHIFT_2S_MS = 200.0
TARGET_RMSE_1S_DEG = 3.0
TARGET_SHIFT_1S_MS = 30.0
TARGET_SHIFT_RATIO_1S = 5.0
TARGET_SHIFT_2S_MS = PAPER_SHIFT_2S_MS / 5.0
#: Targets of the predictive couple controller at every cycle and amplitude it ran.
TARGET_MPC_RMSE_DEG = {'hip': 1.5, 'knee': 2.0}
TARGET_MPC_SHIFT_MS = 15.0
# Floor of the couple time shift in the ratio (ms): below the metric's resolution.
_SHIFT_FLOOR_MS = 1.0

ROW_FIELDS = (
    'controller',
    'period_s',
    'speed_m_s',
    'hip_rmse_deg',
    'hip_time_shift_ms',
    'hip_peak_excursion_error_pct',
    'knee_rmse_deg',
    'knee_time_shift_ms',
    'knee_peak_excursion_error_pct',
    'peak_pressure_kpa',
    'rms_pressure_kpa',
    'clamped_step_pct',
    'slew_limited_pct',
    'watchdog_trips',
    'stalls',
    'estop',
    'clipped_step_pct',
    'cycles',
    'seed',
    'source',
    'amplitude_scale',
    'fallback_steps',
)


def make_law(
    config_dir,
    controller,
    seed=None,
    overrides=None,
    mismatch=True,
    sim_overrides=None,
    subject=None,
    model_path=None,
):
    """The law, plant and parameters of one controller condition on the harness.

    ``overrides`` are couple_controller parameters on top of the shipped YAML and the
    condition's own (:data:`CONTROLLERS`); ``sim_overrides`` are those of
    :func:`airgait_sim.harness.build`; ``subject`` (a
    :class:`airgait_sim.subject.SubjectConfig`) puts a person in the plant and
    ``model_path`` gives the controller's model YAML (see :func:`airgait_sim.harness.build`).
    Mode mpc runs without its solve budget here, so a loaded machine cannot change the
    rows (``make bench`` measures the solve times).
    """
    from airgait_sim.harness import build

    params = dict(CONTROLLERS[controller])
    params.update(overrides or {})
    if params.get('mode') == 'plan' and model_path is not None:
        raise ValueError(
            'mode plan: the shipped plans are made for the model of '
            'config_dir, not for ' + model_path
        )
    if params.get('mode') in ('mpc', 'plan'):
        params['mpc_budget_s'] = 0.0  # mode plan runs the predictive law between plans
    return build(
        config_dir,
        seed=seed,
        law_overrides=params,
        mismatch=mismatch,
        sim_overrides=sim_overrides,
        subject=subject,
        model_path=model_path,
    )


def metrics_row(
    controller, period_s, metrics, *, cycles, seed, source, amplitude=1.0, fallbacks=None
):
    """One table row (flat dict of :data:`ROW_FIELDS`) from harness or live metrics."""
    row = {
        'controller': controller,
        'period_s': period_s,
        'speed_m_s': SPEEDS_M_S.get(period_s),
        'cycles': cycles,
        'seed': seed,
        'source': source,
        'amplitude_scale': amplitude,
        'fallback_steps': fallbacks,
    }
    for joint in ('hip', 'knee'):
        m = metrics[joint]
        row[f'{joint}_rmse_deg'] = m['rmse_deg']
        row[f'{joint}_time_shift_ms'] = m['time_shift_ms']
        row[f'{joint}_peak_excursion_error_pct'] = m['peak_excursion_error_pct']
    peak, rms, clamped = (
        metrics.get(k) for k in ('peak_pressure_pa', 'rms_pressure_pa', 'clamped_step_share')
    )
    row['peak_pressure_kpa'] = None if peak is None else peak / 1e3
    row['rms_pressure_kpa'] = None if rms is None else rms / 1e3
    row['clamped_step_pct'] = None if clamped is None else 100.0 * clamped
    slew = metrics.get('slew_limited_share')
    row['slew_limited_pct'] = None if slew is None else 100.0 * slew
    for key in ('watchdog_trips', 'stalls', 'estop'):
        row[key] = metrics.get(key)
    clipped = metrics.get('clipped_step_share')
    row['clipped_step_pct'] = None if clipped is None else 100.0 * clipped
    return row


def condition_name(controller, period_s, amplitude=1.0):
    """File-name stem of a condition, e.g. ``couple_2s`` (``couple_2s_a0.6``)."""
    tail = '' if amplitude == 1.0 else f'_a{amplitude:g}'
    return f'{controller}_{period_s:g}s{tail}'


def run_condition(spec):
    """Walk one condition on the harness; return its row (and write its PNG / trace).

    ``spec``: dict with ``controller``, ``period_s``, ``cycles``, ``seed``,
    ``settle_cycles``, ``config_dir``, ``out_dir`` (None: write nothing), ``plot``,
    ``traces`` and ``overrides``; optional ``amplitude`` (gait amplitude scale),
    ``sim_overrides`` (see :func:`make_law`), ``subject``, ``model_path`` and ``label``
    (the condition's file stem and plot title suffix).
    """
    from airgait_control.model.gait import GaitGenerator
    from airgait_sim.harness import TRACE_COLUMNS, run_closed_loop

    controller, period = spec['controller'], spec['period_s']
    amplitude = float(spec.get('amplitude', 1.0))
    law, plant, params = make_law(
        spec['config_dir'],
        controller,
        spec['seed'],
        spec.get('overrides'),
        sim_overrides=spec.get('sim_overrides'),
        subject=spec.get('subject'),
        model_path=spec.get('model_path'),
    )
    settle = spec.get('settle_cycles', 1)
    duration = period * (1 + settle + spec['cycles'])  # the ramp is one cycle
    gait = GaitGenerator(
        period_s=period,
        ramp_time_s=period,
        amplitude_scale=amplitude,
        start_pose=tuple(plant.state.q),
    )
    trace = run_closed_loop(
        law,
        plant,
        duration,
        period_s=period,
        control_rate_hz=params['rate_hz'],
        gait=gait,
        **loop_options(spec),
    )
    metrics = trace.metrics(settle_cycles=settle)
    row = metrics_row(
        controller,
        period,
        metrics,
        cycles=spec['cycles'],
        seed=spec['seed'],
        source='harness',
        amplitude=amplitude,
        fallbacks=getattr(law, 'fallbacks', None),
    )
    out_dir = spec.get('out_dir')
    if out_dir:
        stem = spec.get('label') or condition_name(controller, period, amplitude)
        t = trace.t
        keep = t >= t[0] + trace.ramp_s + settle * period
        if spec.get('plot', True):
            from airgait_bringup.plots import plot_excursions

            plot_excursions(
                os.path.join(out_dir, f'{stem}.png'),
                t[keep] - t[keep][0],
                trace.data[keep][:, 1:3],
                trace.data[keep][:, 3:5],
                f'{LABELS[controller]}, {period:g} s gait cycle '
                f'({SPEEDS_M_S.get(period, math.nan):.2f} m/s), '
                f'{spec.get("plant_label", "simulated leg")}',
                metrics=metrics,
            )
        if spec.get('traces'):
            import numpy as np

            os.makedirs(os.path.join(out_dir, 'traces'), exist_ok=True)
            np.savetxt(
                os.path.join(out_dir, 'traces', f'{stem}.csv'),
                trace.data,
                delimiter=',',
                header=','.join(TRACE_COLUMNS),
                comments='',
            )
    return row


def loop_options(spec):
    """``run_closed_loop`` keywords of a condition: the loop it runs in.

    By default the bridge's rules (the config folder's ``safety.yaml``) and the live
    graph's timing (``live_timing.yaml``, or ``spec['timing']``, a profile YAML);
    ``spec['ideal']`` runs the lockstep loop without rules, for comparison only.
    """
    from airgait_sim.harness import shipped_safety_layer
    from airgait_sim.timing import load_timing_profile

    if spec.get('ideal'):
        return {'safety': None, 'timing': None}
    folder = spec['config_dir']
    timing = spec.get('timing') or os.path.join(folder, 'live_timing.yaml')
    return {
        'safety': shipped_safety_layer(folder),
        'timing': load_timing_profile(timing),
        'timing_seed': spec.get('timing_seed', 0),
    }


def describe_loop(config_dir, timing=None, ideal=False):
    """One line naming the rules and the timing model a sweep runs under."""
    from airgait_common.safety_config import load_safety_config
    from airgait_sim.timing import load_timing_profile

    if ideal:
        return (
            'offline harness, IDEAL loop: no safety rules, lockstep timing (for '
            'comparison only; no figure of the orthosis comes from it)'
        )
    safety = load_safety_config(os.path.join(config_dir, 'safety.yaml'))
    path = timing or os.path.join(config_dir, 'live_timing.yaml')
    profile = load_timing_profile(path)
    return (
        f"offline harness with the bridge's rules (safety.yaml: 0-"
        f'{safety.max_pressure_pa / 1e3:g} kPa, slew {safety.max_slew_pa_per_s / 1e6:g} '
        f'MPa/s at {safety.update_rate_hz:g} Hz, watchdog '
        f"{safety.watchdog_timeout_s * 1e3:g} ms, soft limits) and the live graph's "
        f'timing ({os.path.basename(path)}: {profile.summary()})'
    )


def run_sweep(
    controllers=tuple(CONTROLLERS),
    periods=PERIODS_S,
    *,
    cycles=4,
    seed=1,
    settle_cycles=1,
    config_dir=None,
    out_dir=None,
    jobs=1,
    plot=True,
    traces=False,
    overrides=None,
    progress=True,
    timing=None,
    timing_seed=0,
    ideal=False,
    amplitudes=(1.0,),
    sim_overrides=None,
):
    """Run every controller × period (× amplitude) condition; return the rows in order.

    ``jobs`` > 1 runs conditions in that many worker processes (each condition is
    deterministic for the seeds, so the rows do not depend on ``jobs``).  ``timing``
    (a profile YAML), ``timing_seed`` and ``ideal``: see :func:`loop_options`.
    """
    config = config_dir or shipped_config_dir()
    specs = [
        {
            'controller': c,
            'period_s': float(p),
            'cycles': cycles,
            'seed': seed,
            'settle_cycles': settle_cycles,
            'config_dir': config,
            'out_dir': out_dir,
            'plot': plot,
            'traces': traces,
            'overrides': overrides,
            'timing': timing,
            'timing_seed': timing_seed,
            'ideal': ideal,
            'amplitude': float(a),
            'sim_overrides': sim_overrides,
        }
        for c in controllers
        for p in periods
        for a in amplitudes
    ]
    return run_sweep_specs(specs, jobs=jobs, progress=progress)


def run_sweep_specs(specs, *, jobs=1, progress=True):
    """Run conditions (specs of :func:`run_condition`); return the rows in spec order."""
    # The longest conditions first, so two workers finish together.
    order = sorted(range(len(specs)), key=lambda i: -specs[i]['period_s'])
    bar = _progress(len(specs), progress)
    rows = [None] * len(specs)
    try:
        if jobs > 1 and len(specs) > 1:
            import multiprocessing

            with multiprocessing.get_context('spawn').Pool(min(jobs, len(specs))) as pool:
                results = pool.imap_unordered(_indexed, [(i, specs[i]) for i in order])
                for i, row in results:
                    rows[i] = row
                    bar.update(1)
        else:
            for i in order:
                rows[i] = run_condition(specs[i])
                bar.update(1)
    finally:
        bar.close()
    return rows


def _indexed(item):
    i, spec = item
    return i, run_condition(spec)


def _progress(total, enabled):
    if enabled:
        try:
            from tqdm import tqdm

            return tqdm(total=total, desc='airgait experiment', unit='run', file=sys.stderr)
        except ImportError:
            pass

    class _Quiet:
        def update(self, n):
            pass

        def close(self):
            pass

    return _Quiet()


#: Targets on the loop with the bridge's rules and the live timing: (controller, cycle)
#: -> RMSE limits (deg) per joint and the |time shift| limit (ms).
LOOP_TARGETS = {
    ('couple', 2.0): {'hip': 1.0, 'knee': 1.0, 'shift_ms': 20.0},
    ('couple_plan', 1.0): {'hip': 1.5, 'knee': 2.0, 'shift_ms': 20.0},
}

#: The controllers the tracking targets are checked for (each on its own rows).
TARGET_CONTROLLERS = ('couple', 'couple_plan')


def check_targets(rows):
    """The tracking targets against the rows of one run: a list of checks.

    Each check is ``{'target', 'joint', 'value', 'limit', 'met'}``; the targets are
    checked for every controller of :data:`TARGET_CONTROLLERS` that ran (its name is in
    the target, e.g. ``'1 s cycle, couple: RMSE <= 3 deg'``); a target whose conditions
    were not run is left out.
    """
    by = {(r['controller'], r['period_s']): r for r in rows if r['source'] == 'harness'}
    base_1 = by.get(('cocontraction', 1.0))
    checks = []

    def add(target, joint, value, limit, met):
        checks.append(
            {'target': target, 'joint': joint, 'value': value, 'limit': limit, 'met': bool(met)}
        )

    joints = ('hip', 'knee')
    for name in TARGET_CONTROLLERS:
        row_1, row_2 = by.get((name, 1.0)), by.get((name, 2.0))
        if row_1:
            for joint in joints:
                rmse = row_1[f'{joint}_rmse_deg']
                add(
                    f'1 s cycle, {name}: RMSE <= 3 deg',
                    joint,
                    rmse,
                    TARGET_RMSE_1S_DEG,
                    rmse <= TARGET_RMSE_1S_DEG,
                )
            for joint in joints:
                shift = row_1[f'{joint}_time_shift_ms']
                add(
                    f'1 s cycle, {name}: |time shift| <= 30 ms',
                    joint,
                    shift,
                    TARGET_SHIFT_1S_MS,
                    shift is not None and abs(shift) <= TARGET_SHIFT_1S_MS,
                )
        if row_1 and base_1:
            for joint in joints:
                c, b = row_1[f'{joint}_time_shift_ms'], base_1[f'{joint}_time_shift_ms']
                ratio = None if c is None or b is None else abs(b) / max(abs(c), _SHIFT_FLOOR_MS)
                add(
                    f'1 s cycle, {name}: co-contraction |shift| / {name} |shift| >= 5',
                    joint,
                    ratio,
                    TARGET_SHIFT_RATIO_1S,
                    ratio is not None and ratio >= TARGET_SHIFT_RATIO_1S,
                )
        if row_2:
            for joint in joints:
                shift = row_2[f'{joint}_time_shift_ms']
                add(
                    f'2 s cycle, {name}: |time shift| <= 40 ms (paper: 200 ms)',
                    joint,
                    shift,
                    TARGET_SHIFT_2S_MS,
                    shift is not None and abs(shift) <= TARGET_SHIFT_2S_MS,
                )
    for (name, period), limits in LOOP_TARGETS.items():
        row = by.get((name, period))
        if row is None:
            continue
        for joint in joints:
            rmse, shift = row[f'{joint}_rmse_deg'], row[f'{joint}_time_shift_ms']
            add(
                f'{period:g} s cycle, {name}: RMSE <= {limits[joint]:g} deg',
                joint,
                rmse,
                limits[joint],
                rmse is not None and rmse <= limits[joint],
            )
            add(
                f'{period:g} s cycle, {name}: |time shift| <= {limits["shift_ms"]:g} ms',
                joint,
                shift,
                limits['shift_ms'],
                shift is not None and abs(shift) <= limits['shift_ms'],
            )
    for r in rows:
        if r['controller'] != 'mpc' or r['source'] != 'harness':
            continue
        where = f'{r["period_s"]:g} s cycle, amplitude {r.get("amplitude_scale") or 1.0:g}, mpc'
        for joint in joints:
            rmse, lim = r[f'{joint}_rmse_deg'], TARGET_MPC_RMSE_DEG[joint]
            add(f'{where}: RMSE <= {lim:g} deg', joint, rmse, lim, rmse <= lim)
        for joint in joints:
            shift = r[f'{joint}_time_shift_ms']
            add(
                f'{where}: |time shift| <= 15 ms',
                joint,
                shift,
                TARGET_MPC_SHIFT_MS,
                shift is not None and abs(shift) <= TARGET_MPC_SHIFT_MS,
            )
    return checks


def _fmt(value, spec):
    return 'n/a' if value is None else format(value, spec)


def format_table(rows):
    """The results as a fixed-width text table."""
    head = (
        f'{"controller":<14} {"cycle":>5} {"amp":>4} | {"hip RMSE":>8} {"shift":>7} '
        f'{"excur.":>7} | {"knee RMSE":>9} {"shift":>7} {"excur.":>7} | {"p peak":>6} '
        f'{"p RMS":>6} {"clamp":>6} {"k clip":>6} {"slew":>5} {"vents":>5} {"e-stop":>6}'
    )
    units = (
        f'{"":<14} {"s":>5} {"":>4} | {"deg":>8} {"ms":>7} {"%":>7} | {"deg":>9} '
        f'{"ms":>7} {"%":>7} | {"kPa":>6} {"kPa":>6} {"%":>6} {"%":>6} {"%":>5} {"":>5} '
        f'{"":>6}'
    )
    lines = [head, units, '-' * len(head)]
    for r in rows:
        lines.append(
            f'{r["controller"]:<14} {r["period_s"]:>5g} '
            f'{_fmt(r.get("amplitude_scale") or 1.0, ".1f"):>4} | '
            f'{_fmt(r["hip_rmse_deg"], ".2f"):>8} {_fmt(r["hip_time_shift_ms"], ".1f"):>7} '
            f'{_fmt(r["hip_peak_excursion_error_pct"], "+.1f"):>7} | '
            f'{_fmt(r["knee_rmse_deg"], ".2f"):>9} {_fmt(r["knee_time_shift_ms"], ".1f"):>7} '
            f'{_fmt(r["knee_peak_excursion_error_pct"], "+.1f"):>7} | '
            f'{_fmt(r["peak_pressure_kpa"], ".0f"):>6} {_fmt(r["rms_pressure_kpa"], ".0f"):>6} '
            f'{_fmt(r["clamped_step_pct"], ".1f"):>6} '
            f'{_fmt(r.get("clipped_step_pct"), ".1f"):>6} '
            f'{_fmt(r.get("slew_limited_pct"), ".0f"):>5} '
            f'{_fmt(r.get("watchdog_trips"), "d"):>5} {"yes" if r.get("estop") else "no":>6}'
        )
    return '\n'.join(lines)


def format_checks(checks):
    """One line per target check."""
    lines = []
    for c in checks:
        value = 'n/a' if c['value'] is None else f'{c["value"]:.2f}'
        lines.append(
            f'  [{"met " if c["met"] else "MISS"}] {c["target"]} ({c["joint"]}: '
            f'{value}, limit {c["limit"]:g})'
        )
    return '\n'.join(lines)


def write_table(out_dir, rows, checks, settings):
    """Write table.csv, table.txt and results.json into ``out_dir``."""
    with open(os.path.join(out_dir, 'table.csv'), 'w', newline='', encoding='utf-8') as f:
        writer = csv.DictWriter(f, fieldnames=ROW_FIELDS, extrasaction='ignore')
        writer.writeheader()
        for r in rows:
            writer.writerow({k: ('' if r.get(k) is None else r[k]) for k in ROW_FIELDS})
    with open(os.path.join(out_dir, 'table.txt'), 'w', encoding='utf-8') as f:
        loop = settings.get('loop')
        f.write(
            (f'loop: {loop}\n' if loop else '')
            + format_table(rows)
            + '\n\n'
            + format_checks(checks)
            + '\n'
        )
    with open(os.path.join(out_dir, 'results.json'), 'w', encoding='utf-8') as f:
        json.dump({'rows': rows, 'targets': checks, 'settings': settings}, f, indent=2)


def _run_live(args, out_dir):
    """One condition on the live ROS graph (optionally recorded to a bag)."""
    from airgait_bringup.demo import format_metrics, run_live, summarize, write_results

    controller, period = args.live, args.period or 2.0
    overrides = {
        'couple_controller': dict(CONTROLLERS[controller]),
        'gait_reference': {'period_s': period},
    }
    extra = []
    bag_path = None
    if args.record:
        from airgait_bringup.bag import BagRecorder

        bag_path = os.path.join(out_dir, 'bag')
        extra.append(lambda context: BagRecorder(bag_path, context=context))
    data, period, ramp = run_live(
        out_dir, cycles=args.cycles, overrides=overrides, extra_nodes=extra
    )  # failures: reported by cli.main
    metrics = summarize(data, period, ramp)
    write_results(
        out_dir,
        data,
        metrics,
        f'{LABELS[controller]}, {period:g} s gait cycle, live ROS graph, simulated leg',
    )
    row = metrics_row(controller, period, metrics, cycles=args.cycles, seed=None, source='live')
    result = {
        'rows': [row],
        'settings': {'live': True, 'controller': controller, 'period_s': period, 'ramp_s': ramp},
    }
    print(format_table([row]))
    print(format_metrics(metrics))
    if bag_path:
        from airgait_bringup.bag_check import bag_losses, format_losses
        from airgait_bringup.report import load, summarize_recording

        bag_data, bag_period, info = load(bag_path)
        bag_metrics = summarize_recording(bag_data, bag_period, ramp)
        losses = bag_losses(bag_path)
        result['bag'] = {
            'path': bag_path,
            'topics': info['topics'],
            'losses': losses,
            'row': metrics_row(
                controller, bag_period, bag_metrics, cycles=args.cycles, seed=None, source='bag'
            ),
        }
        print(
            f'recorded {sum(info["topics"].values())} messages on {len(info["topics"])} '
            f'topics to {bag_path}; read back:'
        )
        print(format_metrics(bag_metrics))
        print(format_losses(losses))
    with open(os.path.join(out_dir, 'results.json'), 'w', encoding='utf-8') as f:
        json.dump(result, f, indent=2)
    print(f'wrote {out_dir}')
    return 0


def main(args):
    """Entry point of ``airgait experiment``."""
    from airgait_bringup.demo import results_folder

    if args.live:
        from airgait_bringup.graph import install_sigterm_as_interrupt

        install_sigterm_as_interrupt()
    label = f'experiment-live-{args.live}' if args.live else 'experiment'
    out_dir = args.out_dir or results_folder(args.results, label)
    os.makedirs(out_dir, exist_ok=True)
    print(f'airgait experiment: results in {out_dir}')
    if args.live:
        return _run_live(args, out_dir)
    if args.compare_live is not None:
        from airgait_bringup.compare_live import main as compare_main

        return compare_main(args, out_dir)
    if args.subjects is not None:
        from airgait_bringup.subject_experiment import main as subjects_main

        return subjects_main(args, out_dir)
    controllers = args.controllers or tuple(CONTROLLERS)
    periods = tuple(args.periods or PERIODS_S)
    config = shipped_config_dir()
    loop = describe_loop(config, args.timing, args.ideal_loop)
    amplitudes = tuple(args.amplitudes or (1.0,))
    # The plant's own muscles unless asked: one truth for the plant, sim_plant_model.yaml.
    sim_overrides = {} if args.hysteresis is None else {'hysteresis_fraction': args.hysteresis}
    hysteresis = 'as sim_plant_model.yaml' if args.hysteresis is None else f'{args.hysteresis:g}'
    loop = f'{loop}; muscle hysteresis {hysteresis}'
    settings = {
        'controllers': list(controllers),
        'periods_s': list(periods),
        'amplitudes': list(amplitudes),
        'cycles': args.cycles,
        'settle_cycles': 1,
        'seed': args.seed,
        'timing_seed': args.timing_seed,
        'loop': loop,
        'plant': 'offline harness, sim_plant_model.yaml with its default mismatch, '
        f'muscle hysteresis {hysteresis}',
        'config_dir': config,
    }
    if args.robustness or args.vent:
        from airgait_bringup import robustness

        return robustness.main(args, out_dir, controllers, sim_overrides, settings)
    if args.speed_sweep or args.speed_change:
        from airgait_bringup import speed

        return speed.main(args, out_dir, controllers, sim_overrides, settings)
    rows = run_sweep(
        controllers,
        periods,
        cycles=args.cycles,
        seed=args.seed,
        out_dir=out_dir,
        jobs=args.jobs,
        plot=not args.no_plots,
        traces=args.traces,
        progress=not args.quiet,
        timing=args.timing,
        timing_seed=args.timing_seed,
        ideal=args.ideal_loop,
        amplitudes=amplitudes,
        sim_overrides=sim_overrides,
    )
    checks = check_targets(rows)
    write_table(out_dir, rows, checks, settings)
    print(f'loop: {loop}')
    print(format_table(rows))
    if checks:
        print('targets:')
        print(format_checks(checks))
    print(
        f'wrote table.csv, table.txt, results.json'
        f'{"" if args.no_plots else " and one PNG per condition"} to {out_dir}'
    )
    return 0


def add_arguments(parser):
    """The options of ``airgait experiment``."""
    parser.add_argument('--results', default='results', help='folder for the results')
    parser.add_argument('--out-dir', help='exact output folder (default: a new one in --results)')
    parser.add_argument(
        '--cycles', type=int, default=4, help='gait cycles evaluated per condition (default 4)'
    )
    parser.add_argument('--seed', type=int, default=1, help='sensor-noise seed (default 1)')
    parser.add_argument(
        '--controllers',
        nargs='+',
        choices=tuple(CONTROLLERS),
        help='controllers to run (default all)',
    )
    parser.add_argument(
        '--periods', nargs='+', type=float, help='gait cycles in s (default 5 2 1)'
    )
    parser.add_argument(
        '--amplitudes', nargs='+', type=float, help='gait amplitude scales (default 1)'
    )
    parser.add_argument(
        '--hysteresis',
        type=float,
        default=None,
        help="the simulated muscles' hysteresis fraction, which no "
        "controller model knows (default: sim_plant_model.yaml's, 0; "
        'the predictive-control figures use 0.05)',
    )
    parser.add_argument(
        '--speed-sweep',
        action='store_true',
        help='RMSE and time shift against gait cycle for each controller '
        '(speed_sweep.png) instead of the table',
    )
    parser.add_argument(
        '--speed-change',
        action='store_true',
        help='walk a 5 s -> 1 s -> 5 s cycle change (10 s each way) with '
        'each controller (speed_change.png)',
    )
    parser.add_argument(
        '--robustness',
        action='store_true',
        help='RMSE at 1 s and 2 s on bodies the model gets wrong (robustness.txt)',
    )
    parser.add_argument(
        '--vent',
        action='store_true',
        help='an 80 ms vent mid-walk at --periods (default 1 2): recovery',
    )
    parser.add_argument(
        '--jobs',
        type=int,
        default=min(2, os.cpu_count() or 1),
        help='worker processes (default 2)',
    )
    parser.add_argument('--no-plots', action='store_true', help='skip the PNGs')
    parser.add_argument(
        '--traces', action='store_true', help="also write each condition's trace CSV"
    )
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.add_argument(
        '--subjects',
        nargs='*',
        metavar='NAME',
        help='with a person in the orthosis: the subjects of '
        'config/subjects.yaml (all if no name is given)',
    )
    parser.add_argument(
        '--live',
        choices=tuple(CONTROLLERS),
        help='run this one controller on the live ROS graph instead',
    )
    parser.add_argument(
        '--period', type=float, help='gait cycle of the --live run in s (default 2)'
    )
    parser.add_argument(
        '--timing',
        help="the live graph's timing profile the harness draws "
        'from (default: config/live_timing.yaml; write '
        'your own with `airgait timing`)',
    )
    parser.add_argument(
        '--timing-seed', type=int, default=0, help='seed of the timing draws (default 0)'
    )
    parser.add_argument(
        '--ideal-loop',
        action='store_true',
        help='no safety rules, lockstep timing: for comparison only',
    )
    parser.add_argument(
        '--compare-live',
        nargs='*',
        metavar='CONTROLLER:CYCLE',
        help='run each condition (default couple:2 couple:1 couple_plan:1) '
        'on the harness and on the live graph --runs times and print '
        'the difference of the median RMSE',
    )
    parser.add_argument(
        '--runs',
        type=int,
        default=5,
        help='with --compare-live: runs per condition and loop (default 5)',
    )
    parser.add_argument(
        '--record',
        action='store_true',
        help='with --live: record every topic to an MCAP rosbag2 (bag/)',
    )
