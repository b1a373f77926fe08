"""The `airgait` command: demo, experiment, subject, identify, bench and the other tools."""

import argparse
import importlib
import sys


def _demo(args):
    from airgait_bringup import demo

    return demo.main(args)


def _characterize(args):
    from airgait_bringup import characterize

    return characterize.main(args)


def _experiment(args):
    from airgait_bringup import experiment

    return experiment.main(args)


def _report(args):
    from airgait_bringup import report

    return report.main(args)


def _bound(args):
    from airgait_bringup import bound

    return bound.main(args)


def _plan(args):
    from airgait_bringup import plan

    return plan.main(args)


def _subject(args):
    from airgait_bringup import subject

    return subject.main(args)


def _identify(args):
    from airgait_bringup import identify

    return identify.main(args)


def _bench(args):
    from airgait_bringup import bench

    return bench.main(args)


def _timing(args):
    from airgait_bringup import live_timing

    return live_timing.main(args)


def _stalls(args):
    from airgait_bringup import stalls

    return stalls.main(args)


# Tools whose module has ``add_arguments(parser)`` and ``main(args)``: command, module, help.
MODULE_TOOLS = (
    (
        'stress',
        'stress',
        'the live walk with every core saturated by other processes '
        '(--soak: a long walk, memory and CPU)',
    ),
    (
        'two-hosts',
        'two_hosts',
        'the live graph on two hosts (network namespaces, needs '
        'root): cut the link mid-walk, measured',
    ),
)


def _module_main(module):
    def run(args):
        return importlib.import_module(f'airgait_bringup.{module}').main(args)

    return run


def build_parser():
    """The argument parser of every sub-command."""
    parser = argparse.ArgumentParser(
        prog='airgait', description='AIRGAIT couple-control stack: tools around the ROS graph.'
    )
    sub = parser.add_subparsers(dest='command', required=True)

    demo = sub.add_parser('demo', help='walk the simulated leg on the live ROS graph')
    demo.add_argument('--results', default='results', help='folder for the results')
    demo.add_argument('--cycles', type=int, default=4, help='gait cycles evaluated')
    demo.add_argument(
        '--period',
        type=float,
        default=None,
        help='gait period in s (default: config/gait_reference.yaml)',
    )
    demo.add_argument(
        '--console',
        action='store_true',
        help="also start the operator's web console and keep the graph "
        'running after the evaluated cycles until Ctrl-C',
    )
    demo.add_argument(
        '--console-port',
        type=int,
        default=8080,
        help='TCP port of the console on 127.0.0.1 (default 8080)',
    )
    demo.set_defaults(func=_demo)

    from airgait_bringup.experiment import add_arguments

    experiment = sub.add_parser(
        'experiment', help="the paper's comparison: controllers x gait speeds"
    )
    add_arguments(experiment)
    experiment.set_defaults(func=_experiment)

    report = sub.add_parser('report', help='metrics and plots from a rosbag2 recording')
    report.add_argument('bag', help='rosbag2 folder (MCAP or sqlite3) or .mcap file')
    report.add_argument(
        '--period', type=float, help='gait cycle in s when the bag has no gait_reference'
    )
    report.add_argument(
        '--ramp',
        type=float,
        help='s left out at the start (default: ramp_time_s of config/gait_reference.yaml)',
    )
    report.add_argument(
        '--settle-cycles',
        type=float,
        default=1.0,
        help='further cycles left out as transient (default 1)',
    )
    report.add_argument('--results', default='results', help='folder for the results')
    report.add_argument('--out-dir', help='exact output folder (default: a new one in --results)')
    report.set_defaults(func=_report)

    from airgait_bringup.bound import add_arguments as bound_arguments

    bound = sub.add_parser(
        'bound',
        help='the best tracking any controller could reach on '
        'the simulated leg (optimal pressure schedule)',
    )
    bound_arguments(bound)
    bound.set_defaults(func=_bound)

    from airgait_bringup.plan import add_arguments as plan_arguments

    plan = sub.add_parser(
        'plan', help='planned feed-forward and LQR gains for couple_controller mode: plan'
    )
    plan_arguments(plan)
    plan.set_defaults(func=_plan)

    from airgait_bringup.subject import add_arguments as subject_arguments

    subject = sub.add_parser(
        'subject', help="the controller's model YAML for a subject of a body mass and height"
    )
    subject_arguments(subject)
    subject.set_defaults(func=_subject)

    from airgait_bringup.identify import add_arguments as identify_arguments

    identify = sub.add_parser(
        'identify', help='identify the subject-plus-orthosis model from a recorded walk'
    )
    identify_arguments(identify)
    identify.set_defaults(func=_identify)

    bench = sub.add_parser('bench', help='measure what the control stack costs')
    bench.add_argument('--results', default='results', help='folder for the results')
    bench.add_argument('--quick', action='store_true', help='a ~30 s smoke run')
    bench.add_argument(
        '--no-live',
        action='store_true',
        help='skip the live ROS graph (model and offline figures only)',
    )
    bench.set_defaults(func=_bench)

    from airgait_bringup.live_timing import add_arguments as timing_arguments

    timing = sub.add_parser(
        'timing', help="measure the live graph's timing (delay, jitter, stalls) for the harness"
    )
    timing_arguments(timing)
    timing.set_defaults(func=_timing)

    from airgait_bringup.stalls import build_parser as stalls_arguments

    stalls = sub.add_parser(
        'stalls',
        help='what delays a 200 Hz loop on this machine: scheduling, gc, executor, DDS (measured)',
    )
    stalls_arguments(stalls)
    stalls.set_defaults(func=_stalls)

    for command, module, text in MODULE_TOOLS:
        tool = sub.add_parser(command, help=text)
        importlib.import_module(f'airgait_bringup.{module}').add_arguments(tool)
        tool.set_defaults(func=_module_main(module))

    char = sub.add_parser(
        'characterize', help='fit the PAM force surface to a characterization CSV'
    )
    char.add_argument(
        'csv',
        help='CSV with pressure_pa|pressure_kpa|pressure_mpa, '
        'contraction|contraction_pct, force_n columns',
    )
    char.add_argument(
        '--degree',
        type=int,
        nargs=2,
        metavar=('P', 'K'),
        help='degrees in pressure and contraction (default: by sensitivity)',
    )
    char.add_argument(
        '--yaml', help='where to write the coefficient YAML (default: in the results folder)'
    )
    char.add_argument(
        '--model',
        help='model YAML whose muscle contraction ranges the data '
        'must cover (default: the shipped airgait_model.yaml)',
    )
    char.add_argument(
        '--allow-partial-coverage',
        action='store_true',
        help='write the fit even when a muscle contracts beyond the data '
        '(the controller then clips its contraction)',
    )
    char.add_argument('--results', default='results', help='folder for the results')
    char.add_argument('--out-dir', help='exact output folder (default: a new one in --results)')
    char.set_defaults(func=_characterize)
    return parser


def main(argv=None):
    """Parse ``argv`` and run the sub-command; return its exit status."""
    # Progress must reach a pipe or a CI log as it happens, not when the buffer fills.
    for stream in (sys.stdout, sys.stderr):
        if hasattr(stream, 'reconfigure'):
            stream.reconfigure(line_buffering=True)
    args = build_parser().parse_args(argv)
    from airgait_bringup.domain import DomainBusyError
    from airgait_bringup.results import ToolError
    from airgait_common.errors import ConfigError

    try:
        return args.func(args)
    except KeyboardInterrupt:
        print(f'\nairgait {args.command}: interrupted; every node was stopped')
        return 130
    except (ToolError, ConfigError, FileNotFoundError, DomainBusyError) as exc:
        print(f'airgait {args.command}: failed: {exc}')
        return 1


if __name__ == '__main__':
    sys.exit(main())
