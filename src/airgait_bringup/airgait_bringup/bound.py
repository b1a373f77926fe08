"""`airgait bound`: the best tracking any controller could reach on the simulated leg.

Runs :func:`airgait_sim.tracking_bound.optimal_schedule` (optimal periodic open-loop pressure
schedules with perfect knowledge of the plant) for one gait cycle and prints it next to
the couple controller on the same plant and seed.  A bound below a target says the
target is the controller's to meet; a bound above it says the pneumatics cannot.

The results folder gets ``bound.json`` (all figures and the schedule), ``schedule.csv``
(the six command pressures over one cycle, Pa) and ``bound.png`` (reference vs the
optimal schedule's excursion, like Fig. 6).
"""

import dataclasses
import json
import os

import numpy as np

from airgait_bringup.results import ToolError, results_folder
from airgait_common.config_files import config_dir as shipped_config_dir


def controller_run(config, controller, period_s, *, seed=1, mismatch=True, sim_overrides=None):
    """One ``airgait experiment`` controller on its loop (the bridge's rules, live timing).

    Returns ``(commands_pa, phase0, metrics)``: its commands over the third cycle (n, 6),
    the gait phase at that cycle's first step (the start of
    :func:`~airgait_sim.tracking_bound.cycle_problem`) and the run's metrics.
    """
    from airgait_bringup.experiment import loop_options, make_law
    from airgait_sim.tracking_bound import third_cycle

    law, plant, params = make_law(
        config, controller, seed=seed, mismatch=mismatch, sim_overrides=sim_overrides
    )
    trace, rows, snap = third_cycle(
        law, plant, params, period_s, **loop_options({'config_dir': config})
    )
    return rows[:, 9:15], snap['phase0'], trace.metrics(settle_cycles=1)


def format_rows(bound, controller='couple'):
    """The comparison table of a :class:`airgait_sim.tracking_bound.ScheduleBound`."""
    lines = [
        f'{"":44s} {"hip RMSE":>9s} {"hip shift":>10s} {"knee RMSE":>10s} {"knee shift":>11s}'
    ]
    for label, m in (
        (f'{controller} controller, closed loop', bound.controller_metrics),
        ('its commands of one cycle, replayed open loop', bound.start_metrics),
        ('optimal open-loop schedule (the bound)', bound.metrics),
        (
            'the same schedule, mismatch ' + ('off' if bound.mismatch else 'on'),
            bound.other_plant_metrics,
        ),
    ):
        cells = []
        for joint in ('hip', 'knee'):
            shift = m[joint]['time_shift_ms']
            cells.append(f'{m[joint]["rmse_deg"]:8.2f}°')
            cells.append('       n/a' if shift is None else f'{shift:8.1f} ms')
        lines.append(f'{label:44s} {cells[0]:>9s} {cells[1]:>10s} {cells[2]:>10s} {cells[3]:>11s}')
    return '\n'.join(lines)


def write_results(out_dir, bound, settings, plot=True):
    """``bound.json``, ``schedule.csv`` and (with ``plot``) ``bound.png`` in ``out_dir``."""
    from airgait_common.conventions import MUSCLES

    doc = dict(bound.to_dict(), settings=settings)
    with open(os.path.join(out_dir, 'bound.json'), 'w', encoding='utf-8') as f:
        json.dump(doc, f, indent=2)
    t = np.arange(bound.knots_pa.shape[0]) * bound.knot_s
    np.savetxt(
        os.path.join(out_dir, 'schedule.csv'),
        np.column_stack([t, bound.knots_pa]),
        delimiter=',',
        header=','.join(('t_s',) + tuple(f'{m}_pa' for m in MUSCLES)),
        comments='',
        fmt='%.6g',
    )
    if plot:
        from airgait_bringup.plots import plot_excursions

        n = bound.replay_measured.shape[0]
        ref = np.tile(bound.reference, (n // bound.reference.shape[0], 1))
        plot_excursions(
            os.path.join(out_dir, 'bound.png'),
            np.arange(n) * bound.control_dt_s,
            ref,
            bound.replay_measured,
            f'Optimal open-loop pressure schedule, {bound.period_s:g} s gait cycle '
            '(perfect knowledge of the simulated leg)',
            metrics=bound.metrics,
        )


def main(args):
    """Entry point of ``airgait bound``."""
    from airgait_common.errors import ConfigError
    from airgait_sim.tracking_bound import optimal_schedule

    out_dir = args.out_dir or results_folder(args.results, 'bound')
    os.makedirs(out_dir, exist_ok=True)
    print(f'airgait bound: results in {out_dir}')
    config = shipped_config_dir()
    sim_overrides = None if args.hysteresis is None else {'hysteresis_fraction': args.hysteresis}
    settings = {
        'period_s': args.period,
        'knot_s': args.knot_ms / 1e3,
        'cycles': args.cycles,
        'max_evaluations': args.max_evaluations,
        'seed': args.seed,
        'mismatch': not args.no_mismatch,
        'config_dir': config,
        'hysteresis_fraction': args.hysteresis,
        'controller': args.controller,
    }
    try:
        start = metrics = None
        if args.controller != 'couple':
            commands, phase0, metrics = controller_run(
                config,
                args.controller,
                args.period,
                seed=args.seed,
                mismatch=not args.no_mismatch,
                sim_overrides=sim_overrides,
            )
            start = (commands, phase0)
        bound = optimal_schedule(
            config,
            args.period,
            seed=args.seed,
            mismatch=not args.no_mismatch,
            knot_s=args.knot_ms / 1e3,
            cycles=args.cycles,
            max_evaluations=args.max_evaluations,
            jobs=args.jobs,
            log=lambda text: print(f'  {text}'),
            start=start,
            sim_overrides=sim_overrides,
        )
    except ConfigError as exc:
        raise ToolError(str(exc)) from None
    if metrics is not None:
        bound = dataclasses.replace(bound, controller_metrics=metrics)
    write_results(out_dir, bound, settings, plot=not args.no_plots)
    hysteresis = 'as sim_plant_model.yaml' if args.hysteresis is None else f'{args.hysteresis:g}'
    print(
        f'gait cycle {bound.period_s:g} s, seed {args.seed}, '
        f'{"default model mismatch" if not args.no_mismatch else "no model mismatch"}, '
        f'muscle hysteresis {hysteresis}:'
    )
    print(format_rows(bound, args.controller))
    print(
        f'optimizer: {bound.evaluations} evaluations, {bound.optimizer_message}; '
        f'{100 * bound.at_bounds_share:.1f} % of the knots at a pressure limit'
    )
    print(f'wrote bound.json, schedule.csv{"" if args.no_plots else ", bound.png"} to {out_dir}')
    return 0


def add_arguments(parser):
    """The options of ``airgait bound``."""
    parser.add_argument(
        '--period',
        type=float,
        default=1.0,
        help='gait cycle in s (default 1, the fastest of airgait experiment)',
    )
    parser.add_argument(
        '--knot-ms',
        type=float,
        default=20.0,
        help='spacing of the schedule knots in ms (default 20)',
    )
    parser.add_argument(
        '--cycles', type=int, default=3, help='cycles simulated per evaluation (default 3)'
    )
    parser.add_argument(
        '--max-evaluations',
        type=int,
        default=60,
        help='optimizer budget of residual evaluations (default 60)',
    )
    parser.add_argument('--seed', type=int, default=1, help='sensor-noise seed (default 1)')
    parser.add_argument(
        '--no-mismatch',
        action='store_true',
        help="the plant with the controller's exact body model",
    )
    parser.add_argument(
        '--jobs',
        type=int,
        default=min(2, os.cpu_count() or 1),
        help='processes for the Jacobian (default 2)',
    )
    parser.add_argument(
        '--hysteresis',
        type=float,
        default=None,
        help="the simulated muscles' hysteresis fraction (default: sim_plant_model.yaml's)",
    )
    parser.add_argument(
        '--controller',
        default='couple',
        choices=('couple', 'couple_mono', 'couple_plan', 'mpc'),
        help='the controller set against the bound, on the loop of airgait '
        'experiment; its commands start the search (default couple: '
        'its lockstep run without rules starts it)',
    )
    parser.add_argument('--no-plots', action='store_true', help='skip bound.png')
    parser.add_argument('--results', default='results', help='folder for the results')
    parser.add_argument('--out-dir', help='exact output folder (default: a new one in --results)')
