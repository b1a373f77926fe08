"""`airgait experiment --speed-sweep / --speed-change`: every controller across gait speeds.

Speed sweep
    Each controller at the gait cycles of :data:`SWEEP_PERIODS_S` (5 s to 0.9 s) on the
    offline harness; ``speed_sweep.png`` plots the hip and knee RMSE and time shift
    against the cycle, ``speed_sweep.csv`` holds the rows.

Speed change
    Each controller walks one cycle at 5 s after the start ramp, then the reference moves
    to the 1 s cycle over 10 s (``gait_reference``'s smooth period transition), holds it
    for five cycles, and moves back to 5 s over 10 s.  Reported per controller: the peak
    tracking error after the ramp, how often the bridge's watchdog vented, and whether its
    emergency stop latched (soft limits, in the harness's safety layer);
    ``speed_change_<controller>.png`` plots the reference, the measured angles and the
    six pressures through it.

Both run in the same loop as ``airgait experiment`` (harness with the bridge's rules and
the live graph's timing, default mismatch, muscle hysteresis).
"""

import csv
import json
import math
import os

import numpy as np

#: Gait cycles of the speed sweep (s).
SWEEP_PERIODS_S = (5.0, 3.0, 2.0, 1.5, 1.2, 1.0, 0.9)
#: The speed change: start and fastest cycle (s), transition time (s), cycles held at each.
CHANGE_SLOW_S, CHANGE_FAST_S, CHANGE_TRANSITION_S = 5.0, 1.0, 10.0
CHANGE_FAST_CYCLES = 5
#: Target of the predictive controller through the speed change: peak error (deg).
TARGET_CHANGE_PEAK_DEG = 5.0


def run_speed_change(config_dir, controller, *, seed=1, sim_overrides=None, loop=None):
    """Walk the speed change with one controller; return (summary dict, trace arrays).

    ``loop``: the keys ``timing``, ``timing_seed``, ``ideal`` of a sweep condition
    (:func:`airgait_bringup.experiment.loop_options`; default the shipped loop).

    The trace dict holds ``t_s``, ``period_s``, ``ref_rad`` (n, 2), ``meas_rad`` (n, 2) and
    ``pressure_pa`` (n, 6) of every control step.
    """
    from airgait_bringup.experiment import loop_options, make_law
    from airgait_control.model.gait import GaitGenerator
    from airgait_sim.harness import run_closed_loop

    law, plant, params = make_law(config_dir, controller, seed, sim_overrides=sim_overrides)
    ramp = CHANGE_SLOW_S
    t_down = ramp + CHANGE_SLOW_S
    t_up = t_down + CHANGE_TRANSITION_S + CHANGE_FAST_CYCLES * CHANGE_FAST_S
    duration = t_up + CHANGE_TRANSITION_S + CHANGE_SLOW_S
    gait = GaitGenerator(
        period_s=CHANGE_SLOW_S,
        ramp_time_s=ramp,
        smoothing_time_s=CHANGE_TRANSITION_S,
        start_pose=tuple(plant.state.q),
    )
    periods = []
    state = {'down': False, 'up': False}

    def on_step(k, t, gen, _law):
        if not state['down'] and t >= t_down:
            gen.set_period(CHANGE_FAST_S)
            state['down'] = True
        if not state['up'] and t >= t_up:
            gen.set_period(CHANGE_SLOW_S)
            state['up'] = True
        periods.append(gen.period_s)

    trace = run_closed_loop(
        law,
        plant,
        duration,
        period_s=CHANGE_SLOW_S,
        ramp_time_s=ramp,
        control_rate_hz=params['rate_hz'],
        gait=gait,
        on_step=on_step,
        **loop_options({'config_dir': config_dir, **(loop or {})}),
    )
    t = trace.t
    ref = trace.data[:, 1:3]
    meas = trace.data[:, 3:5]
    keep = t >= t[0] + ramp
    err = np.degrees(np.abs(ref[keep] - meas[keep]))
    loop_events = trace.loop
    summary = {
        'controller': controller,
        'peak_error_deg': {'hip': float(err[:, 0].max()), 'knee': float(err[:, 1].max())},
        'watchdog_vents': loop_events.get('watchdog_trips'),
        'estop': loop_events.get('estop'),
        'fallback_steps': getattr(law, 'fallbacks', None),
        'transition_s': CHANGE_TRANSITION_S,
        'fast_period_s': CHANGE_FAST_S,
        'slow_period_s': CHANGE_SLOW_S,
    }
    data = {
        't_s': t - t[0],
        'period_s': np.array(periods),
        'ref_rad': ref,
        'meas_rad': meas,
        'pressure_pa': trace.data[:, 9:15],
    }
    return summary, data


def main(args, out_dir, controllers, sim_overrides, settings):
    """The speed sweep and/or the speed change for ``controllers``; write and print."""
    from airgait_bringup import plots
    from airgait_bringup.experiment import (
        ROW_FIELDS,
        check_targets,
        format_checks,
        format_table,
        run_sweep,
    )
    from airgait_common.config_files import config_dir as shipped_config_dir

    config = shipped_config_dir()
    result = {'settings': settings}
    if args.speed_sweep:
        periods = tuple(args.periods or SWEEP_PERIODS_S)
        rows = run_sweep(
            controllers,
            periods,
            cycles=args.cycles,
            seed=args.seed,
            out_dir=None,
            jobs=args.jobs,
            plot=False,
            progress=not args.quiet,
            sim_overrides=sim_overrides,
            timing=args.timing,
            timing_seed=args.timing_seed,
            ideal=args.ideal_loop,
        )
        with open(
            os.path.join(out_dir, 'speed_sweep.csv'), 'w', newline='', encoding='utf-8'
        ) as f:
            writer = csv.DictWriter(f, fieldnames=ROW_FIELDS, extrasaction='ignore')
            writer.writeheader()
            for r in rows:
                writer.writerow({k: ('' if r.get(k) is None else r[k]) for k in ROW_FIELDS})
        plots.plot_speed_sweep(
            os.path.join(out_dir, 'speed_sweep.png'),
            rows,
            'RMSE and time shift against gait cycle, simulated leg ('
            + ('ideal loop' if args.ideal_loop else "harness, bridge's rules, live timing")
            + ')',
        )
        checks = check_targets(rows)
        result['speed_sweep'] = {'rows': rows, 'targets': checks}
        print(format_table(rows))
        print(format_checks(checks))
    if args.speed_change:
        summaries = []
        for controller in controllers:
            summary, data = run_speed_change(
                config,
                controller,
                seed=args.seed,
                sim_overrides=sim_overrides,
                loop={
                    'timing': args.timing,
                    'timing_seed': args.timing_seed,
                    'ideal': args.ideal_loop,
                },
            )
            summaries.append(summary)
            plots.plot_speed_change(
                os.path.join(out_dir, f'speed_change_{controller}.png'),
                data,
                f'{controller}: {CHANGE_SLOW_S:g} s -> {CHANGE_FAST_S:g} s -> '
                f'{CHANGE_SLOW_S:g} s gait cycle over {CHANGE_TRANSITION_S:g} s each way',
            )
            pk = summary['peak_error_deg']
            met = (
                ''
                if controller != 'mpc'
                else (
                    '  [met ]'
                    if max(pk.values()) <= TARGET_CHANGE_PEAK_DEG
                    and not summary['watchdog_vents']
                    and not summary['estop']
                    else '  [MISS]'
                )
            )
            print(
                f'speed change, {controller:<14} peak error hip {pk["hip"]:6.2f} deg, '
                f'knee {pk["knee"]:6.2f} deg; watchdog vents {summary["watchdog_vents"]}, '
                f'e-stop {summary["estop"] or "no"}{met}'
            )
        result['speed_change'] = summaries
    with open(os.path.join(out_dir, 'speed.json'), 'w', encoding='utf-8') as f:
        json.dump(
            result,
            f,
            indent=2,
            default=lambda v: (
                None if v is None or (isinstance(v, float) and math.isnan(v)) else str(v)
            ),
        )
    print(f'wrote {out_dir}')
    return 0
