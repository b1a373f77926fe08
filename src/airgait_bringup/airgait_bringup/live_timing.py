"""`airgait timing`: measure the live graph's timing and write it for the harness.

The shipped controller (``couple_controller.yaml``) runs against gait_reference and
sim_plant on a private domain for ``--seconds``; a bench node receives every
``pressure_command`` with its DDS times.  From them:

* **delay**: the command's DDS receipt minus its header stamp, which is the stamp of the
  joint_states sample it was computed from (sample -> command at the plant);
* **jitter**: how much later than one period each command followed the previous one
  (intervals up to :data:`STALL_FACTOR` periods);
* **stalls**: longer gaps, with their durations (no command reached the plant).

The result is a :class:`airgait_sim.timing.TimingProfile` YAML that ``airgait
experiment --timing`` and the harness read; ``config/live_timing.yaml`` is one measured
on the reference machine (its ``measured`` block says where and when).
"""

import datetime
import os
import platform

import numpy as np
import yaml

# A gap longer than this many control periods is a stall, not jitter.
STALL_FACTOR = 3.0


def profile_from_commands(commands, rate_hz: float, seconds: float, source: str = ''):
    """A TimingProfile from ``(header stamp, DDS source, DDS receipt)`` ns per command."""
    from airgait_sim.timing import TimingProfile

    c = np.asarray(commands, dtype=np.int64).reshape(-1, 3)
    if len(c) < 10:
        raise RuntimeError(f'only {len(c)} commands received: nothing to measure')
    period_s = 1.0 / rate_hz
    delays = (c[:, 2] - c[:, 0]) * 1e-9
    intervals = np.diff(np.sort(c[:, 2])) * 1e-9
    stalled = intervals > STALL_FACTOR * period_s
    jitter = np.clip(intervals[~stalled] - period_s, 0.0, None)
    stalls = intervals[stalled] - period_s
    return TimingProfile.from_samples(delays, jitter, stalls, seconds, source=source)


def measure(seconds: float, out_dir: str, log=print):
    """Run the shipped controller live for ``seconds``; (profile, raw run figures)."""
    from airgait_bringup.bench_live import LiveBench
    from airgait_common.param_spec import node_parameters

    with LiveBench(out_dir, log) as bench:
        p = node_parameters(bench.config, 'couple_controller')
        rate = p['rate_hz']
        log(
            f'  shipped couple_controller ({rate:g} Hz, {p["executor"]}, trigger '
            f'{p["trigger"]}) for {seconds:g} s on ROS_DOMAIN_ID {bench.domain_id}'
        )
        run = bench.run(rate, p['executor'], p['trigger'], seconds, 2.0, keep_commands=True)
    commands = run.pop('raw_commands')
    return profile_from_commands(
        commands, rate, run['seconds'], source=f'live graph, {platform.node()}'
    ), run


def write_profile(path: str, profile, run: dict) -> None:
    """Write ``profile`` with a ``measured`` block (machine, date, load, commands)."""
    measured = {
        'date': datetime.datetime.now(datetime.UTC).isoformat(timespec='seconds'),
        'machine': f'{platform.node()} ({os.cpu_count()} cores)',
        'seconds': round(float(run['seconds']), 1),
        'commands': int(run['commands']),
        'loadavg_1min': round(float(run['loadavg_1min']), 2),
        'other_load_cores': round(float(run['other_load_cores']), 2),
    }
    header = (
        "# The live graph's timing as the offline harness draws it (airgait_sim.timing):\n"
        '# quantiles of the sample-to-command delay and the period jitter (s), the\n'
        '# stall rate (1/s) and stall durations (s).  Written by `airgait timing`.\n'
    )
    doc = profile.to_mapping(measured)
    for key in ('delay_s', 'jitter_s', 'stall_s'):
        doc[key] = [round(v, 6) for v in doc[key]]
    doc['stall_rate_per_s'] = round(doc['stall_rate_per_s'], 5)
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write(header)
        yaml.safe_dump(doc, fh, sort_keys=False, default_flow_style=None, width=99)


def main(args) -> int:
    """``airgait timing``: measure and write the profile; print its summary."""
    from airgait_bringup.results import results_folder

    out_dir = results_folder(args.results, 'timing')
    profile, run = measure(args.seconds, out_dir)
    path = args.out or os.path.join(out_dir, 'live_timing.yaml')
    write_profile(path, profile, run)
    print(profile.summary())
    print(f'wrote {path}')
    return 0


def add_arguments(parser) -> None:
    """The ``airgait timing`` options."""
    parser.add_argument('--seconds', type=float, default=60.0, help='live run length, s')
    parser.add_argument(
        '--out',
        help='where to write the profile (default: the results '
        'folder; config/live_timing.yaml to ship it)',
    )
    parser.add_argument('--results', default='results', help='folder for the results')
