"""Helpers and fixtures of the hw_bridge tests (import the fixtures you use from here).

Not a conftest.py: a second module named ``conftest`` would shadow ``tests/conftest.py``
for the tests that import from it.
"""

import itertools
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from child_priority import EMULATOR_PRIORITY, realtime

HERE = os.path.dirname(os.path.realpath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
_names = itertools.count()


def source_env(**extra):
    """Environment for a Python subprocess that imports the packages from src/ first."""
    env = dict(os.environ)
    paths = [os.path.join(ROOT, 'src', pkg) for pkg in ('airgait_hw', 'airgait_control')]
    env['PYTHONPATH'] = os.pathsep.join(paths + [env.get('PYTHONPATH', '')])
    env.update(extra)
    return env


def unique_ns(prefix):
    """A namespace no other test in this process uses."""
    return f'/{prefix}_{os.getpid()}_{next(_names)}'


class Rig:
    """hw_bridge (injected device, autostart off) plus a probe node that talks to it."""

    def __init__(self, ctx, prefix, dev=None, **params):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from lifecycle_msgs.srv import ChangeState, GetState
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter
        from sensor_msgs.msg import JointState
        from std_srvs.srv import Trigger

        from airgait_common.node_helpers import COMMAND_QOS, SENSOR_QOS
        from airgait_hw.devices import FakeDevice
        from airgait_hw.nodes.hw_bridge import HwBridgeNode
        from airgait_msgs.msg import MusclePressures

        self.ns = unique_ns(prefix)
        from conftest import SAFETY_KEYS, write_safety_config

        safety = {k: params.pop(k) for k in list(params) if k in SAFETY_KEYS}
        safety.setdefault('max_slew_pa_per_s', 0.0)
        values = {'autostart': False, 'safety_config': write_safety_config(None, **safety)}
        values.update(params)
        self.device = dev if dev is not None else FakeDevice()
        self.node = HwBridgeNode(
            namespace=self.ns,
            context=ctx,
            device=self.device,
            parameter_overrides=[Parameter(k, value=v) for k, v in values.items()],
        )
        self.probe = rclpy.create_node('probe', namespace=self.ns, context=ctx)
        self.msg_type = MusclePressures
        self.cmd_pub = self.probe.create_publisher(
            MusclePressures, 'pressure_command', COMMAND_QOS
        )
        self.joints = []
        self.probe.create_subscription(JointState, 'joint_states', self.joints.append, SENSOR_QOS)
        self.diags = []
        self._diag_name = f'{self.ns}/hw_bridge: orthosis'
        self.probe.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        base = f'{self.ns}/hw_bridge'
        self.reset_cli = self.probe.create_client(Trigger, f'{base}/reset_estop')
        self.estop_cli = self.probe.create_client(Trigger, f'{base}/estop')
        self.change_cli = self.probe.create_client(ChangeState, f'{base}/change_state')
        self.get_cli = self.probe.create_client(GetState, f'{base}/get_state')
        self._trigger = Trigger
        self._change = ChangeState
        self._get = GetState
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)

    def _on_diag(self, msg):
        for status in msg.status:
            if status.name == self._diag_name:
                self.diags.append((time.monotonic(), status))

    def command(self, pressures):
        msg = self.msg_type()
        msg.header.stamp = self.probe.get_clock().now().to_msg()
        msg.pressure_pa = [float(p) for p in pressures]
        self.cmd_pub.publish(msg)

    def spin(self, seconds, command=None, rate_hz=200.0):
        """Spin for ``seconds``, publishing ``command`` at ``rate_hz`` if given."""
        return self.spin_until(lambda: False, seconds, command, rate_hz)

    def spin_until(self, predicate, timeout_s=5.0, command=None, rate_hz=200.0):
        deadline = time.monotonic() + timeout_s
        next_cmd = time.monotonic()
        while time.monotonic() < deadline:
            if command is not None and time.monotonic() >= next_cmd:
                self.command(command)
                next_cmd += 1.0 / rate_hz
            self.executor.spin_once(timeout_sec=0.001)
            if predicate():
                return True
        return False

    def call(self, client, request, timeout_s=5.0):
        assert client.wait_for_service(timeout_sec=timeout_s), client.srv_name
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout_s), f'no answer from {client.srv_name}'
        return future.result()

    def transition(self, transition_id):
        request = self._change.Request()
        request.transition.id = transition_id
        return self.call(self.change_cli, request).success

    def get_state(self):
        return self.call(self.get_cli, self._get.Request()).current_state.label

    def reset(self):
        return self.call(self.reset_cli, self._trigger.Request())

    def estop(self):
        return self.call(self.estop_cli, self._trigger.Request())

    def activate(self):
        from lifecycle_msgs.msg import Transition

        assert self.transition(Transition.TRANSITION_CONFIGURE)
        assert self.transition(Transition.TRANSITION_ACTIVATE)

    def pressures(self, outputs):
        """Pa for the outputs (V) the device got, through the bridge's calibration."""
        return self.node.calibration.pressures(outputs)

    def close(self):
        for node in (self.probe, self.node):
            self.executor.remove_node(node)
            node.destroy_node()


@pytest.fixture
def ctx():
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


@pytest.fixture
def rig_factory(ctx):
    from airgait_common.config_files import config_dir
    from airgait_common.param_spec import node_parameters
    from airgait_common.realtime import fifo_while

    # As hw_bridge's main does: the in-process I/O thread gets the GIL back within 0.5 ms,
    # and the process runs real-time at the bridge's realtime_priority (where the OS
    # allows), so a machine saturated by other work does not starve the bridge under test.
    # Round robin, not FIFO: this process also holds the test's own nodes and their
    # middleware threads, and under saturating load one of Fast DDS's threads at FIFO
    # spun on a core for 35 minutes while the rest of the process, its timeout included,
    # made no progress.
    previous = sys.getswitchinterval()
    sys.setswitchinterval(0.0005)
    rigs = []

    def make(prefix='bridge', dev=None, **params):
        rig = Rig(ctx, prefix, dev, **params)
        rigs.append(rig)
        return rig

    priority = node_parameters(config_dir(), 'hw_bridge')['realtime_priority']
    with fifo_while(priority, round_robin=True):
        yield make
        for rig in rigs:
            rig.close()
    sys.setswitchinterval(previous)


# -- processes: the real executable, the emulator and a stand-in controller ------------

RATE_HZ = 500.0
WATCHDOG_S = 0.05
# The emulator is a Python process sharing two cores with the bridge, the walker and
# pytest, not firmware that answers in microseconds: give its replies 20 ms (5 in a row)
# so a scheduling stall is not a device failure here.  The lost-reply rules themselves
# are tested with tight timeouts in test_serial_pty.py.
SERIAL = ('-p', 'serial_timeout_s:=0.02', '-p', 'serial_max_errors:=5')
# The DAQ's own watchdog (ms): the longest the host accepts, so that a stall of the
# bridge on a loaded machine is not taken for a silent link.
DAQ_WATCHDOG_MS = 250
# What the vent may take beyond the watchdog: two bridge cycles plus this allowance for
# transit (DDS, pty) and scheduling on a loaded machine.
ALLOWANCE_S = 0.008


class Proc:
    """A child process whose output lines are collected by a thread."""

    def __init__(self, argv, env=None, priority=0):
        self.lines = []
        self.proc = subprocess.Popen(
            argv,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
            preexec_fn=realtime(priority) if priority else None,
        )
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line.rstrip('\n'))

    @property
    def output(self):
        return '\n'.join(self.lines)

    def stop(self, sig=signal.SIGTERM, timeout_s=10.0):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._reader.join(timeout=2.0)
        return self.proc.returncode


def start_bridge(ns, port, *extra, **safety_changes):
    """The hw_bridge executable on the emulator's port; ``safety_changes`` edit safety.yaml."""
    from conftest import write_safety_config

    from airgait_bringup.graph import executable
    from airgait_common.config_files import config_dir

    safety = write_safety_config(None, **{'watchdog_timeout_s': WATCHDOG_S, **safety_changes})
    argv = [
        executable('airgait_hw', 'hw_bridge'),
        '--ros-args',
        '--params-file',
        os.path.join(config_dir(), 'hw_bridge.yaml'),
        '-r',
        f'__ns:={ns}',
        '-p',
        'device:=serial',
        '-p',
        f'serial_port:={port}',
        '-p',
        f'rate_hz:={RATE_HZ}',
        '-p',
        f'safety_config:={safety}',
        '-p',
        'allow_nominal_calibration:=true',
        *SERIAL,
        *extra,
    ]
    return Proc(argv)


def start_walker(ns, rate_hz=200.0, stall_before_last_s=0.0):
    return Proc(
        [sys.executable, os.path.join(HERE, 'walker.py'), ns, str(rate_hz)]
        + ([str(stall_before_last_s)] if stall_before_last_s else []),
        env=source_env(),
        priority=30,
    )


def wait_for(predicate, timeout_s, what, *procs):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.005)
    logs = '\n'.join(f'--- {p.proc.args[0]} ---\n{p.output}' for p in procs)
    raise AssertionError(f'timed out waiting for {what}\n{logs}')


class Emulator(Proc):
    """``python -m airgait_hw.devices.emulator`` in its own process, logging to a file."""

    def __init__(self, log_path, watchdog_ms=DAQ_WATCHDOG_MS):
        self.log_path = str(log_path)
        self._offset = 0
        self._entries = []
        super().__init__(
            [
                sys.executable,
                '-m',
                'airgait_hw.devices.emulator',
                '--log',
                self.log_path,
                '--watchdog-ms',
                str(watchdog_ms),
            ],
            env=source_env(),
            priority=EMULATOR_PRIORITY,
        )
        wait_for(
            lambda: any(line.startswith('PORT ') for line in self.lines), 10.0, 'the emulator port'
        )
        self.port = next(line.split()[1] for line in self.lines if line.startswith('PORT '))
        self.unplugged_at = None

    @property
    def log(self):
        """``(t, source, outputs_mv)`` of every output the DAQ applied, so far."""
        # Read only what was appended since the last call: the log grows 500 lines/s.
        if os.path.exists(self.log_path):
            with open(self.log_path, encoding='ascii') as handle:
                handle.seek(self._offset)
                chunk = handle.read()
            complete = chunk[: chunk.rfind('\n') + 1]
            self._offset += len(complete)
            for line in complete.splitlines():
                parts = line.split()
                self._entries.append((float(parts[0]), parts[1], tuple(int(v) for v in parts[2:])))
        return self._entries

    def applied_since(self, t0):
        return [entry for entry in self.log if entry[0] >= t0]

    @property
    def outputs_mv(self):
        log = self.log
        return log[-1][2] if log else (0,) * 6

    def unplug(self):
        self.proc.send_signal(signal.SIGUSR1)
        wait_for(
            lambda: any(line.startswith('UNPLUGGED ') for line in self.lines), 5.0, 'the unplug'
        )
        self.unplugged_at = next(
            float(line.split()[1]) for line in self.lines if line.startswith('UNPLUGGED ')
        )


def walking(emu, since=0.0):
    """True once the DAQ applies commanded (non-vent) outputs after ``since``."""
    return any(src == 'W' and any(out) for t, src, out in emu.applied_since(since))
