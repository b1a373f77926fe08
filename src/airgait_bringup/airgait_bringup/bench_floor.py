"""The rclpy floor of `airgait bench`: the graph's traffic without the graph, in the same run.

:class:`FloorBench` measures the two processes of :mod:`airgait_bringup.floor` exactly as
:class:`~airgait_bringup.bench_live.LiveBench` measures the graph (same bench reader,
same DDS timestamps, same CPU accounting), at each rate, executor and trigger the graph
is measured at; :func:`floor_ratios` sets a graph run against the floor run of its
configuration: every process's CPU per message of the control traffic, the whole graph's
CPU and the sample -> command latency, each as a ratio to the floor.
"""

import dataclasses
import os
import sys

from airgait_bringup.bench_live import LiveBench, by_joint_rate, config_fields, failed_run
from airgait_common.param_spec import node_parameters

# The control traffic each process publishes or takes (what the floor reproduces); a
# graph process's other messages (sim/true_joint_states, /diagnostics) count as its cost.
TRAFFIC = {
    'sim_plant': ('joint_states', 'pressure_command'),
    'gait_reference': ('gait_reference',),
    'couple_controller': (
        'joint_states',
        'gait_reference',
        'pressure_command',
        'controller_state',
    ),
    'floor_source': ('joint_states', 'gait_reference', 'pressure_command'),
    'floor_answer': ('joint_states', 'gait_reference', 'pressure_command', 'controller_state'),
}
# The floor process each graph process is compared with.
FLOOR_OF = {
    'sim_plant': 'floor_source',
    'gait_reference': 'floor_source',
    'couple_controller': 'floor_answer',
}


class FloorSpec:
    """One floor process, started as ``python -m airgait_bringup.floor`` (NodeGraph spec)."""

    def __init__(self, name, options):
        self.name = name
        self.options = dict(options)

    def command(self):
        """The argv that starts this process."""
        argv = [sys.executable, '-m', 'airgait_bringup.floor']
        for key, value in self.options.items():
            argv += [f'--{key.replace("_", "-")}', str(value)]
        return argv


class FloorBench(LiveBench):
    """The floor pair on a private domain: the source runs throughout, the answer per run.

    Rates, executor and SCHED_FIFO priorities are those of the shipped configuration of
    the graph process each stands for (sim_plant, couple_controller).
    """

    logs = os.path.join('logs', 'floor')

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)  # LiveBench's arguments
        # The floor runs the sources of the package the bench imported.
        package_root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        path = self.env.get('PYTHONPATH', '')
        self.env['PYTHONPATH'] = package_root + (os.pathsep + path if path else '')

    def base_specs(self):
        """floor_source at sim_plant's joint_states rate and gait_reference's rate."""
        plant = node_parameters(self.config, 'sim_plant')
        ref = node_parameters(self.config, 'gait_reference')
        return [
            FloorSpec(
                'floor_source',
                {
                    'role': 'source',
                    'joint_rate_hz': self.joint_states_hz or plant['publish_rate_hz'],
                    'reference_rate_hz': ref['rate_hz'],
                    'executor': plant['executor'],
                    'realtime_priority': plant['realtime_priority'],
                },
            )
        ]

    def controller_spec(self, rate_hz, executor, trigger, mode):
        """floor_answer at this rate, executor and trigger (the mode has no floor)."""
        ctrl = node_parameters(self.config, 'couple_controller')
        return FloorSpec(
            'floor_answer',
            {
                'role': 'answer',
                'rate_hz': float(rate_hz),
                'trigger': trigger,
                'executor': executor,
                'realtime_priority': ctrl['realtime_priority'],
            },
        )


def floor_key(config):
    """``(rate_hz, executor, trigger, joint_states_hz)``: what a floor run stands for."""
    rate, executor, trigger, _, joint_hz = config_fields(config)
    return rate, executor, trigger, joint_hz


def floor_configs(live_configs):
    """The distinct floor keys (:func:`floor_key`) of the graph's configurations."""
    return list(dict.fromkeys(floor_key(c) for c in live_configs))


def live_floor(out_dir, plan, log=print):
    """The floor at every configuration of ``plan``; a failed one is recorded with its error."""
    runs = []
    for joint_hz, mine in by_joint_rate(floor_configs(plan.live_configs), lambda k: k[3]):
        runs += _live_floor_at(out_dir, plan, mine, joint_hz, log)
    return runs


def _live_floor_at(out_dir, plan, keys, joint_hz, log):
    runs = []
    with FloorBench(out_dir, log, joint_states_hz=joint_hz) as bench:
        log(f'  rclpy floor on ROS_DOMAIN_ID {bench.domain_id} (LOCALHOST)')
        for rate, executor, trigger, _ in keys:
            log(f'  floor {rate:g} Hz, {executor}, trigger {trigger}: {plan.live_s:g} s')
            try:
                runs.append(
                    bench.run(
                        rate, executor, trigger, plan.live_s, plan.live_warmup_s, mode='floor'
                    )
                )
            except RuntimeError as exc:
                log(f'    failed: {exc}')
                runs.append(failed_run(rate, executor, trigger, 'floor', joint_hz, exc))
    return runs


def interleaved(out_dir, plan, log=print):
    """The floor and the graph, configuration by configuration: ``(floor runs, graph runs)``.

    Each configuration's floor run comes right before its graph runs, each pair on a
    freshly started base, so the load the machine's other work puts on both is that of
    the same minute (measured in two phases, the load average went from 6 to 31 between
    the floor and the graph here).
    """
    from airgait_bringup.bench_live import live_graph

    floors, graphs = [], []
    for key in floor_configs(plan.live_configs):
        mine = tuple(c for c in plan.live_configs if floor_key(c) == key)
        floors += live_floor(out_dir, dataclasses.replace(plan, live_configs=mine[:1]), log)
        graphs += live_graph(out_dir, dataclasses.replace(plan, live_configs=mine), log)
    return floors, graphs


def topic_rates_hz(run):
    """Messages per second on each topic of the control traffic during ``run``."""
    return {
        'joint_states': run['joint_states_hz'],
        'gait_reference': run['reference_hz'],
        'pressure_command': run['rate_hz'],
        'controller_state': run['rate_hz'],
    }


def cpu_us_per_message(run):
    """Per process: CPU time per message of its control traffic, µs."""
    rates = topic_rates_hz(run)
    out = {}
    for name, share in run['cpu_share'].items():
        if name in TRAFFIC:
            per_s = sum(rates[topic] for topic in TRAFFIC[name])
            out[name] = 1e6 * share / per_s if per_s > 0 else float('nan')
    return out


def matching_floor(run, floor_runs):
    """The floor run at ``run``'s rates, executor and trigger (None if there is none)."""
    for floor in floor_runs:
        if (
            'error' not in floor
            and all(floor[k] == run[k] for k in ('rate_nominal_hz', 'executor', 'trigger'))
            and floor.get('joint_states_set_hz') == run.get('joint_states_set_hz')
        ):
            return floor
    return None


def _ratio(a, b):
    return a / b if b > 0 else float('nan')


def floor_ratios(run, floor):
    """A graph run against its floor run: absolute figures and ratios.

    Returns
    -------
    dict
        ``cpu_us_per_msg`` and ``floor_cpu_us_per_msg`` per process, µs;
        ``cpu_per_msg_ratio`` per graph process (to the floor process it stands for);
        ``cpu_cores`` / ``floor_cpu_cores`` (all processes but the bench) and
        ``cpu_ratio``; ``latency_median_ratio`` and ``latency_p99_ratio``.
    """
    graph_us = cpu_us_per_message(run)
    floor_us = cpu_us_per_message(floor)
    cores = sum(v for k, v in run['cpu_share'].items() if k in TRAFFIC)
    floor_cores = sum(v for k, v in floor['cpu_share'].items() if k in TRAFFIC)
    lat, floor_lat = run['latency_ms'], floor['latency_ms']
    return {
        'cpu_us_per_msg': graph_us,
        'floor_cpu_us_per_msg': floor_us,
        'cpu_per_msg_ratio': {
            name: _ratio(us, floor_us.get(FLOOR_OF[name], float('nan')))
            for name, us in graph_us.items()
            if name in FLOOR_OF
        },
        'cpu_cores': cores,
        'floor_cpu_cores': floor_cores,
        'cpu_ratio': _ratio(cores, floor_cores),
        'latency_median_ratio': _ratio(lat['median'], floor_lat['median']),
        'latency_p99_ratio': _ratio(lat['p99'], floor_lat['p99']),
    }
