"""`airgait plan`: the planned feed-forward and LQR gains of couple_controller ``mode: plan``.

Makes the plan of one gait period on the controller's model of the leg
(:func:`airgait_sim.plan_optimizer.make_plan`) and writes it as ``.npz``.  couple_controller
loads every plan in ``config/plans/`` (parameter ``plan_dir``) and plays the one whose
period matches the reference; ``make build`` installs the folder.
"""

import json
import os

from airgait_bringup.results import ToolError, results_folder
from airgait_common.config_files import config_dir as shipped_config_dir


def main(args):
    """Entry point of ``airgait plan``."""
    from airgait_common.errors import ConfigError
    from airgait_sim.plan_optimizer import make_plan, plan_file_name

    if args.out:
        out = args.out
    else:
        out = os.path.join(results_folder(args.results, 'plan'), plan_file_name(args.period))
    print(f'airgait plan: {args.period:g} s gait cycle -> {out}')
    start = None
    if args.start:
        from airgait_control.model.planned_law import FeedforwardPlan

        start = FeedforwardPlan.load(args.start)
    try:
        plan = make_plan(
            shipped_config_dir(),
            args.period,
            max_evaluations=args.max_evaluations,
            jobs=args.jobs,
            start=start,
            log=lambda text: print(f'  {text}'),
        )
    except ConfigError as exc:
        raise ToolError(str(exc)) from None
    plan.save(out)
    info = plan.info
    for label, key in (
        ('on the model', 'model_tracking'),
        ('open loop on the mismatched leg', 'open_loop_on_mismatched_leg'),
    ):
        m = info[key]
        print(
            f'  planned schedule {label}: hip {m["hip"]["rmse_deg"]:.2f} deg, '
            f'knee {m["knee"]["rmse_deg"]:.2f} deg'
        )
    print(
        json.dumps(
            {
                'period_s': plan.period_s,
                'steps': plan.n_steps,
                'state_size': plan.state_size,
                'lqr_sweeps': info['lqr_sweeps'],
            }
        )
    )
    if not args.out:
        print('copy it to config/plans/ and run `make build` for couple_controller to use it')
    return 0


def add_arguments(parser):
    """The options of ``airgait plan``."""
    parser.add_argument('--period', type=float, default=1.0, help='gait cycle in s (default 1)')
    parser.add_argument(
        '--max-evaluations',
        type=int,
        default=40,
        help='budget of the schedule search (default 40)',
    )
    parser.add_argument(
        '--jobs',
        type=int,
        default=min(2, os.cpu_count() or 1),
        help='processes for the search (default 2)',
    )
    parser.add_argument(
        '--start', help='an earlier plan (.npz) of this period to start the search from'
    )
    parser.add_argument(
        '--out', help='plan file to write (default: plan_<P>s.npz in a new results folder)'
    )
    parser.add_argument('--results', default='results', help='folder for the results')
