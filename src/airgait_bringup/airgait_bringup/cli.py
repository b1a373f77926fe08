"""The `airgait` command: demo, characterize, and (as they land) experiment, report, bench."""

import argparse
import sys


def _demo(args):
    from airgait_bringup import demo
    return demo.main(args)


def build_parser():
    """The argument parser of every sub-command."""
    parser = argparse.ArgumentParser(
        prog='airgait', description='AIRGAIT couple-control stack: tools around the ROS graph.')
    sub = parser.add_subparsers(dest='command', required=True)

    demo = sub.add_parser('demo', help='walk the simulated leg on the live ROS graph')
    demo.add_argument('--results', default='results', help='folder for the results')
    demo.add_argument('--cycles', type=int, default=4, help='gait cycles evaluated')
    demo.add_argument('--period', type=float, default=None,
                      help='gait period in s (default: config/gait_reference.yaml)')
    demo.set_defaults(func=_demo)
    return parser


def main(argv=None):
    """Parse ``argv`` and run the sub-command; return its exit status."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print('\nairgait: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
