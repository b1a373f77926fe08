"""`airgait two-hosts`: the live graph on two hosts, and what cutting the link between them does.

Two Linux network namespaces stand for the two lab hosts, joined by a veth pair: the
control PC (``gait_reference``, ``couple_controller``) at 192.168.77.10 and the orthosis
PC (``sim_plant``) at 192.168.77.20.  Every process uses the shipped Fast DDS profile
``config/fastdds_two_hosts.xml`` (UDPv4 only, the two hosts as unicast initial peers),
exactly as a lab configures its hosts.  Mid-walk the orthosis side of the link is taken
down (``ip link set ... down``) for each of ``--cuts`` seconds and brought back; a
recorder on each host logs what it sees against the one monotonic clock both namespaces
share:

* orthosis PC: every command's arrival at sim_plant, every set-point its command guard
  hands to the simulated regulators, the e-stop;
* control PC: every ``controller_state`` sample (commanding or not, and why).

For each cut it reports when the set-points left their held values after the last command
that arrived (the design: hold ``watchdog_timeout_s``, then ramp down at
``command_loss_ramp_pa_per_s``, docs/safety.md H2), how far the ramp got and whether it
reached the safe pressure, whether an e-stop latched, how long after the link came back
the first command arrived at the plant and the controller commanded again, and how many
commands computed before the cut were delivered after it (reliable QoS resends what the
link lost).  Needs root (network namespaces); nothing here changes the host's own network.
"""

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

CONTROL_NS = 'airgait-control'
PLANT_NS = 'airgait-orthosis'
CONTROL_DEV = 'agt-control'
PLANT_DEV = 'agt-orthosis'
CONTROL_IP = '192.168.77.10'
PLANT_IP = '192.168.77.20'
PREFIX_LEN = 24
PROFILE = 'fastdds_two_hosts.xml'
# s: the walk before the first cut (start ramp and a settling cycle), and between cuts.
SETTLE_S = 4.0
AFTER_CUT_S = 3.0
# s: the ramp's rate is measured over at least this long (set-point times jitter).
RATE_WINDOW_S = 0.02
# SCHED_FIFO priority of the control PC's recorder: couple_controller's (its YAML).
RECORDER_PRIORITY = 30


# -- the figures (no ROS) -------------------------------------------------------------------


def cut_figures(cut, arrivals, setpoints, states, samples, safety):
    """What one link cut did, from the two recordings.

    Parameters
    ----------
    cut : (float, float, float)
        Monotonic times (s) the link went down and came back (both ends' carrier up),
        and the wall-clock time (s since the epoch, the stamps' clock) it went down.
    arrivals : sequence of (float, float)
        ``(monotonic receipt s, stamp s since the epoch)`` of every command that reached
        the plant.
    setpoints : sequence of (float, sequence of 6 float, bool)
        Every set-point the plant's guard produced (monotonic s, Pa, and whether the
        guard was past its watchdog: ramping down or vented).
    states : sequence of (float, bool, str)
        ``(receipt s, commanding, status)`` of every controller_state sample.
    samples : sequence of float
        Monotonic receipt times (s) of the joint_states samples on the control PC.
    safety : dict
        ``watchdog_timeout_s``, ``safe_pa``, ``command_loss_ramp_pa_per_s``, ``max_pa``.

    Returns
    -------
    dict
        Times in ms: ``last_command_before_cut_ms`` (before the link went down),
        ``hold_ms`` (last command to the first set-point past the watchdog),
        ``safe_ms`` (last command to all six at the safe pressure; None if not reached),
        ``ramp_fall_kpa`` (largest fall of a set-point from its value when the watchdog
        expired), ``ramp_rate_pa_per_s`` (that fall over the time since, at its largest
        from ``RATE_WINDOW_S`` on),
        ``first_sample_after_ms``, ``controller_commanding_after_ms`` and
        ``first_command_after_ms`` (after the link came back: the first joint_states
        sample on the control PC, the first commanding step, the first command at the
        plant stamped after the cut; None if none), ``late_commands`` (commands stamped before the
        cut that arrived after it came back), ``stale_states`` (controller_state samples
        not commanding during the cut).
    """
    down, up, down_wall = cut
    before = [a for a in arrivals if a[0] <= down]
    last_s = before[-1][0] if before else None
    after = [a for a in arrivals if a[0] > up]
    fresh = [a for a in after if a[1] >= down_wall]
    sample = next((t for t in samples if t > up), None)
    out = {
        'cut_ms': 1e3 * (up - down),
        'last_command_before_cut_ms': None if last_s is None else 1e3 * (down - last_s),
        'hold_ms': None,
        'safe_ms': None,
        'ramp_fall_kpa': 0.0,
        'ramp_rate_pa_per_s': 0.0,
        'first_sample_after_ms': None if sample is None else 1e3 * (sample - up),
        'first_command_after_ms': 1e3 * (fresh[0][0] - up) if fresh else None,
        'late_commands': sum(1 for a in after if a[1] < down_wall),
        'controller_commanding_after_ms': None,
        'stale_states': sum(1 for t, ok, _ in states if down < t <= up and not ok),
    }
    if last_s is not None:
        # The first command stamped after the cut: a late one is refused (docs/safety.md).
        resumed = fresh[0][0] if fresh else math.inf
        window = [(t, sp, lost) for t, sp, lost in setpoints if last_s <= t <= resumed]
        expired = next((i for i, (_, _, lost) in enumerate(window) if lost), None)
        if expired is not None:
            _, held, _ = window[max(expired - 1, 0)]
            out['hold_ms'] = 1e3 * (window[expired][0] - last_s)
            t_expired = window[expired][0]
            for t, sp, _ in window[expired:]:
                fall = max(h - v for h, v in zip(held, sp, strict=True))
                out['ramp_fall_kpa'] = max(out['ramp_fall_kpa'], fall / 1e3)
                if t - t_expired >= RATE_WINDOW_S and fall > 0.0:
                    out['ramp_rate_pa_per_s'] = max(
                        out['ramp_rate_pa_per_s'], fall / (t - t_expired)
                    )
                if out['safe_ms'] is None and all(v <= safety['safe_pa'] for v in sp):
                    out['safe_ms'] = 1e3 * (t - last_s)
    back = next((t for t, ok, _ in states if t > up and ok), None)
    out['controller_commanding_after_ms'] = None if back is None else 1e3 * (back - up)
    return out


def format_figures(rows, loadavg):
    """The figures of every cut as a printable table."""

    def ms(v):
        return '     -' if v is None else f'{v:6.1f}'

    lines = [
        f'link cuts between two hosts (network namespaces, veth, Fast DDS unicast peers; '
        f'load average {loadavg:.2f})',
        '  cut ms | last cmd before  hold    safe  ramp kPa MPa/s | after carrier up: '
        'joint_states  commanding  cmd at plant | late cmds  e-stop | carrier ms',
    ]
    for r in rows:
        lines.append(
            f'  {r["cut_ms"]:6.0f} | {ms(r["last_command_before_cut_ms"])} ms '
            f'{ms(r["hold_ms"])} {ms(r["safe_ms"])} {r["ramp_fall_kpa"]:8.0f} '
            f'{r["ramp_rate_pa_per_s"] / 1e6:5.2f} | '
            f'{ms(r["first_sample_after_ms"])} ms   '
            f'{ms(r["controller_commanding_after_ms"])} ms '
            f'{ms(r["first_command_after_ms"])} ms | '
            f'{r["late_commands"]:9d}  {r["estop"] or "none"} | '
            f'{r["carrier_ms"]:5.0f}'
        )
    return '\n'.join(lines)


# -- the two recorders (each runs on its host) -------------------------------------------


def _plant_side(out_path, ros_args):
    """sim_plant with every command arrival and set-point recorded; JSON at exit."""
    from airgait_common.node_helpers import run_node
    from airgait_sim.nodes.sim_plant import SimPlantNode

    arrivals, setpoints, estops = [], [], []

    class RecordedPlant(SimPlantNode):
        def _on_command(self, msg):
            stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            arrivals.append((time.monotonic(), stamp))
            if len(arrivals) == 1:
                print(f'COMMAND {arrivals[0][0]:.6f}', flush=True)
            return super()._on_command(msg)

    def make():
        node = RecordedPlant()
        apply = node.plant.set_pressure_command

        def record(sp):
            g = node.guard
            setpoints.append(
                (
                    time.monotonic(),
                    [float(v) for v in sp],
                    bool(g.ramping or (g.vented and g.last_valid_s is not None)),
                )
            )
            if node.guard.estop_reason is not None and not estops:
                estops.append((time.monotonic(), node.guard.estop_reason))
            return apply(sp)

        node.plant.set_pressure_command = record
        return node

    status = run_node(make, ['airgait_two_hosts_plant', '--ros-args', *ros_args])
    with open(out_path, 'w', encoding='utf-8') as handle:
        json.dump({'arrivals': arrivals, 'setpoints': setpoints, 'estops': estops}, handle)
    return status


def _control_side(out_path):
    """A recorder of controller_state (receipt time, commanding, status); JSON at exit."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from airgait_common.node_helpers import SENSOR_QOS, STATE_QOS, run_node
    from airgait_msgs.msg import CoupleControllerState

    states, samples = [], []

    class StateLog(Node):
        def __init__(self):
            super().__init__('airgait_two_hosts_recorder')
            self.create_subscription(
                CoupleControllerState, 'controller_state', self._on, STATE_QOS
            )
            self.create_subscription(
                JointState, 'joint_states', lambda _: samples.append(time.monotonic()), SENSOR_QOS
            )

        def _on(self, msg):
            states.append((time.monotonic(), bool(msg.commanding), msg.status))
            if msg.commanding and sum(1 for s in states if s[1]) == 1:
                print(f'COMMANDING {states[-1][0]:.6f}', flush=True)

    def make():
        # Scheduled as the controller it watches, so what it sees is the controller's
        # timing, not a normal-priority process's on a loaded machine.
        from airgait_common.realtime import RealtimeSettings, apply_realtime

        node = StateLog()
        done = apply_realtime(RealtimeSettings(RECORDER_PRIORITY))
        node.get_logger().info(f'scheduling: {done}')
        return node

    status = run_node(make, ['airgait_two_hosts_recorder'])
    with open(out_path, 'w', encoding='utf-8') as handle:
        json.dump({'states': states, 'samples': samples}, handle)
    return status


# -- the two hosts ------------------------------------------------------------------------


class NetworkError(RuntimeError):
    """The namespaces or the veth pair could not be set up (not root, no ``ip``)."""


def _ip(*args):
    proc = subprocess.run(['ip', *args], capture_output=True, text=True, timeout=10)
    if proc.returncode != 0:
        raise NetworkError(f'ip {" ".join(args)}: {proc.stderr.strip() or proc.returncode}')


def why_unavailable():
    """Why two network namespaces cannot be made here ('' if they can)."""
    if shutil.which('ip') is None:
        return 'no `ip` command (iproute2)'
    if os.geteuid() != 0:
        return 'needs root (network namespaces and a veth pair)'
    return ''


class TwoHosts:
    """The two namespaces joined by a veth pair; removed on exit (context manager).

    ``static_neighbours``: each host gets the other's MAC address as a permanent ARP
    entry, as on a dedicated point-to-point link, so address resolution never waits on
    the kernel's retransmit timer after the link comes back.
    """

    def __init__(self, static_neighbours=False):
        self.static_neighbours = static_neighbours

    def __enter__(self):
        problem = why_unavailable()
        if problem:
            raise NetworkError(problem)
        self._remove()
        _ip('netns', 'add', CONTROL_NS)
        _ip('netns', 'add', PLANT_NS)
        _ip('link', 'add', CONTROL_DEV, 'type', 'veth', 'peer', 'name', PLANT_DEV)
        for ns, dev, addr in (
            (CONTROL_NS, CONTROL_DEV, CONTROL_IP),
            (PLANT_NS, PLANT_DEV, PLANT_IP),
        ):
            _ip('link', 'set', dev, 'netns', ns)
            _ip('-n', ns, 'addr', 'add', f'{addr}/{PREFIX_LEN}', 'dev', dev)
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
            _ip('-n', ns, 'link', 'set', dev, 'up')
        if self.static_neighbours:
            for ns, dev, peer_ns, peer_dev, peer_ip in (
                (CONTROL_NS, CONTROL_DEV, PLANT_NS, PLANT_DEV, PLANT_IP),
                (PLANT_NS, PLANT_DEV, CONTROL_NS, CONTROL_DEV, CONTROL_IP),
            ):
                _ip(
                    '-n',
                    ns,
                    'neigh',
                    'replace',
                    peer_ip,
                    'lladdr',
                    _mac(peer_ns, peer_dev),
                    'dev',
                    dev,
                    'nud',
                    'permanent',
                )
        return self

    def __exit__(self, *exc):
        self._remove()
        return False

    @staticmethod
    def _remove():
        for ns in (CONTROL_NS, PLANT_NS):
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True, timeout=10)

    @staticmethod
    def link(up):
        """Bring the orthosis PC's end of the link up or down; the monotonic time (s)."""
        _ip('-n', PLANT_NS, 'link', 'set', PLANT_DEV, 'up' if up else 'down')
        return time.monotonic()

    @staticmethod
    def carrier(timeout_s=5.0):
        """Wait until both ends report the link up (operstate UP); the monotonic time (s).

        The kernel applies a carrier change through its link watch, which runs at most
        once a second: traffic can wait up to 1 s after ``ip link set up`` returns (a
        real Ethernet link takes longer still to negotiate).
        """
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            states = [
                subprocess.run(
                    ['ip', '-n', ns, '-o', 'link', 'show', dev],
                    capture_output=True,
                    text=True,
                    timeout=5,
                ).stdout
                for ns, dev in ((CONTROL_NS, CONTROL_DEV), (PLANT_NS, PLANT_DEV))
            ]
            if all(' state UP ' in line for line in states):
                return time.monotonic()
            time.sleep(0.002)
        raise NetworkError(f'the link did not come up within {timeout_s:g} s')

    @staticmethod
    def prefix(ns):
        """The command prefix that runs a command on a host."""
        return ['ip', 'netns', 'exec', ns]


def _mac(ns, dev):
    out = subprocess.run(
        ['ip', '-n', ns, '-o', 'link', 'show', dev], capture_output=True, text=True, timeout=10
    ).stdout.split()
    return out[out.index('link/ether') + 1]


class _Lines:
    """A child process whose output lines are kept (the recorders announce themselves)."""

    def __init__(self, argv, env, log_path):
        self.lines = []
        self._log = open(log_path, 'w', encoding='utf-8')  # noqa: SIM115
        self.proc = subprocess.Popen(
            argv,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
            start_new_session=True,
        )
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line.rstrip('\n'))
            self._log.write(line)

    def seen(self, word):
        return any(line.startswith(word) for line in self.lines)

    def stop(self, timeout_s=10.0):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._log.close()
        return self.proc.returncode


def _wait(predicate, timeout_s, what, procs):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        dead = [p for p in procs if p.poll() is not None]
        if dead:
            raise NetworkError(f'{what}: {dead[0].args} exited with {dead[0].returncode}')
        time.sleep(0.02)
    raise NetworkError(f'timed out waiting for {what}')


def run(
    out_dir, cuts_s=(0.2, 2.0), period_s=2.0, amplitude=0.5, static_neighbours=False, log=print
):
    """Walk on two hosts, cut the link for each of ``cuts_s``; the figures of every cut."""
    from airgait_bringup.demo import graph_specs
    from airgait_bringup.graph import NodeGraph
    from airgait_common.config_files import config_dir, read_yaml

    config = config_dir()
    profile = os.path.join(config, PROFILE)
    env = dict(
        os.environ,
        FASTDDS_DEFAULT_PROFILES_FILE=profile,
        FASTRTPS_DEFAULT_PROFILES_FILE=profile,
        ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
    )
    env.pop('ROS_STATIC_PEERS', None)
    safety_cfg = read_yaml(os.path.join(config, 'safety.yaml'))
    safety = {
        'watchdog_timeout_s': safety_cfg['watchdog_timeout_s'],
        'safe_pa': safety_cfg['pressure']['safe_pa'],
        'max_pa': safety_cfg['pressure']['max_pa'],
        'command_loss_ramp_pa_per_s': safety_cfg['command_loss_ramp_pa_per_s'],
    }
    os.makedirs(out_dir, exist_ok=True)
    plant_json = os.path.join(out_dir, 'orthosis_pc.json')
    control_json = os.path.join(out_dir, 'control_pc.json')
    py = [sys.executable, '-m', 'airgait_bringup.two_hosts']
    cuts, carrier_ms = [], []
    with TwoHosts(static_neighbours) as hosts:
        graph = NodeGraph(
            graph_specs(
                config, {'gait_reference': {'period_s': period_s, 'amplitude_scale': amplitude}}
            )[:2],
            os.path.join(out_dir, 'logs'),
            env=env,
            prefix=hosts.prefix(CONTROL_NS),
        )
        plant = recorder = None
        try:
            plant = _Lines(
                hosts.prefix(PLANT_NS)
                + py
                + [
                    '--plant-side',
                    plant_json,
                    '--ros-args',
                    '--params-file',
                    os.path.join(config, 'sim_plant.yaml'),
                ],
                env,
                os.path.join(out_dir, 'orthosis_pc.log'),
            )
            recorder = _Lines(
                hosts.prefix(CONTROL_NS) + py + ['--control-side', control_json],
                env,
                os.path.join(out_dir, 'control_pc.log'),
            )
            graph.start()
            procs = [plant.proc, recorder.proc, *graph.procs.values()]
            log('two hosts up; waiting for the controller to command across the link')
            _wait(
                lambda: recorder.seen('COMMANDING') and plant.seen('COMMAND '),
                90.0,
                'the first command across the link',
                procs,
            )
            time.sleep(SETTLE_S)
            for seconds in cuts_s:
                down_wall = time.time()
                down = hosts.link(False)
                time.sleep(seconds)
                asked = hosts.link(True)
                up = hosts.carrier()
                cuts.append((down, up, down_wall))
                carrier_ms.append(1e3 * (up - asked))
                log(
                    f'  link down for {1e3 * (up - down):.0f} ms (carrier '
                    f'{carrier_ms[-1]:.0f} ms after `ip link set up`)'
                )
                time.sleep(AFTER_CUT_S)
            dead = [p.args for p in procs if p.poll() is not None]
            if dead:
                raise NetworkError(f'exited during the walk: {dead}')
        finally:
            codes = graph.stop()
            for proc in (recorder, plant):
                if proc is not None:
                    proc.stop()
    bad = {name: code for name, code in codes.items() if code not in (0, None)}
    if bad:
        log(f'warning: nodes exited with {bad} (logs in {out_dir}/logs)')
    with open(plant_json, encoding='utf-8') as handle:
        plant_rec = json.load(handle)
    with open(control_json, encoding='utf-8') as handle:
        control_rec = json.load(handle)
    states = [tuple(s) for s in control_rec['states']]
    arrivals = [tuple(a) for a in plant_rec['arrivals']]
    setpoints = [tuple(r) for r in plant_rec['setpoints']]
    estops = plant_rec['estops']
    rows = []
    for cut in cuts:
        row = cut_figures(cut, arrivals, setpoints, states, control_rec['samples'], safety)
        row['estop'] = next((reason for t, reason in estops if t <= cut[1] + AFTER_CUT_S), None)
        row['carrier_ms'] = carrier_ms[len(rows)]
        rows.append(row)
    return {
        'cuts': rows,
        'safety': safety,
        'exit_codes': codes,
        'estops': estops,
        'setpoints': len(setpoints),
        'arrivals': len(arrivals),
    }


def add_arguments(parser):
    """The options of `airgait two-hosts`."""
    parser.add_argument(
        '--cuts', default='0.2,2', help='link cuts, s, comma-separated (default 0.2,2)'
    )
    parser.add_argument('--period', type=float, default=2.0, help='gait cycle, s')
    parser.add_argument(
        '--amplitude',
        type=float,
        default=0.5,
        help='gait amplitude scale (default 0.5: a cut unloads the muscles '
        'and the leg swings; at full amplitude it reaches the hip soft '
        'limit and latches the e-stop in some runs, which ends the walk)',
    )
    parser.add_argument(
        '--static-neighbours',
        action='store_true',
        help='permanent ARP entries for the peer on both hosts',
    )
    parser.add_argument('--results', default='results', help='folder for the results')
    parser.add_argument('--plant-side', help=argparse.SUPPRESS)
    parser.add_argument('--control-side', help=argparse.SUPPRESS)


def main(args, ros_args=()):
    """Entry point of ``airgait two-hosts``."""
    if args.plant_side:
        return _plant_side(args.plant_side, list(ros_args))
    if args.control_side:
        return _control_side(args.control_side)
    from airgait_bringup.results import ToolError, results_folder

    problem = why_unavailable()
    if problem:
        raise ToolError(f'two hosts need network namespaces: {problem}')
    out = results_folder(args.results, 'two-hosts')
    cuts = [float(c) for c in args.cuts.split(',') if c.strip()]
    try:
        result = run(out, cuts, args.period, args.amplitude, args.static_neighbours)
    except NetworkError as exc:
        raise ToolError(str(exc)) from None
    print(format_figures(result['cuts'], os.getloadavg()[0]))
    with open(os.path.join(out, 'two_hosts.json'), 'w', encoding='utf-8') as handle:
        json.dump(result, handle, indent=2)
    print(f'wrote {out}')
    return 0


if __name__ == '__main__':
    _parser = argparse.ArgumentParser(prog='airgait two-hosts')
    add_arguments(_parser)
    _argv = sys.argv[1:]
    _ros = _argv[_argv.index('--ros-args') + 1 :] if '--ros-args' in _argv else []
    _own = _argv[: _argv.index('--ros-args')] if '--ros-args' in _argv else _argv
    raise SystemExit(main(_parser.parse_args(_own), _ros))
