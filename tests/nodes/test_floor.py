"""The rclpy floor of `airgait bench`: two processes that exchange the graph's traffic.

The floor's source and answer run as processes (``python -m airgait_bringup.floor``, from
the sources under test) on the suite's ROS domain; this test listens to every topic and
checks that each command answers a sample the source published, that controller_state
goes with every command, and that both processes count what they exchanged.
"""

import os
import re
import signal
import subprocess
import sys

import pytest
from conftest import REPO_ROOT
from nodetest import spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile

from airgait_common.node_helpers import COMMAND_QOS, SENSOR_QOS, STATE_QOS

pytestmark = [pytest.mark.live, pytest.mark.timeout(90)]


def _start(role, *options):
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join(
            [os.path.join(REPO_ROOT, 'src', pkg) for pkg in ('airgait_bringup', 'airgait_common')]
            + [os.environ.get('PYTHONPATH', '')]
        ),
    )
    return subprocess.Popen(
        [sys.executable, '-m', 'airgait_bringup.floor', '--role', role, *options],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )


def _stop(proc):
    """SIGINT, wait, and return the process's counts line as ``{topic: count}``."""
    proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail(f'floor process did not stop on SIGINT:\n{out}')
    assert proc.returncode == 0, out
    line = next((t for t in out.splitlines() if t.startswith('floor ')), None)
    assert line is not None, out
    return {k: int(v) for k, v in re.findall(r'(\w+) (\d+)', line.split(':', 1)[1])}


@pytest.mark.parametrize('trigger', ['timer', 'joint_states'])
def test_floor_pair_exchanges_and_answers(ctx, trigger):
    import rclpy
    from sensor_msgs.msg import JointState

    from airgait_msgs.msg import CoupleControllerState, MusclePressures

    node = rclpy.create_node('floor_listener', context=ctx)
    stamps, commands, states = set(), [], []
    # The graph's sensor QoS, with a deep queue so this listener keeps every sample.
    deep_sensor = QoSProfile(
        history=SENSOR_QOS.history, depth=2000, reliability=SENSOR_QOS.reliability
    )
    node.create_subscription(
        JointState,
        'joint_states',
        lambda m: stamps.add((m.header.stamp.sec, m.header.stamp.nanosec)),
        deep_sensor,
    )
    node.create_subscription(
        MusclePressures,
        'pressure_command',
        lambda m: commands.append((m.header.stamp.sec, m.header.stamp.nanosec)),
        COMMAND_QOS,
    )
    node.create_subscription(
        CoupleControllerState, 'controller_state', lambda m: states.append(m.step), STATE_QOS
    )
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    source = _start('source', '--joint-rate-hz', '500', '--reference-rate-hz', '100')
    answer = _start('answer', '--rate-hz', '100', '--trigger', trigger)

    def checkable():
        # Commands from the first sample this node got on: the answer node may match the
        # source before this node does (discovery; on a loaded machine this node matched
        # the source only after 100 commands had come), and its first answers then refer
        # to samples this node never saw (8 of 100 once, on a quiet machine).
        first = min(stamps, default=None)
        return [] if first is None else [c for c in commands if c >= first]

    try:
        assert spin_until(executor, lambda: len(checkable()) >= 100, timeout_s=30.0), (
            f'{len(commands)} commands, {len(stamps)} samples'
        )
    finally:
        answer_counts = _stop(answer)
        source_counts = _stop(source)
        node.destroy_node()
    # Each command answers a sample the source published (its stamp, as the controller's).
    checked = checkable()
    answered = [c for c in checked if c in stamps]
    assert len(checked) >= 100, (len(checked), len(commands))
    assert len(answered) >= 0.95 * len(checked)  # best effort: a sample may be lost here
    # One controller_state per step, in order.
    assert states and states == list(range(states[0], states[0] + len(states)))
    assert answer_counts['pressure_command'] == answer_counts['controller_state']
    assert answer_counts['pressure_command'] >= len(commands)
    # The source took every command the answer sent before the source stopped (reliable):
    # at least as many as this listener saw.
    assert source_counts['pressure_command'] >= len(commands)
    assert answer_counts['joint_states'] > answer_counts['pressure_command']
    assert source_counts['joint_states'] >= answer_counts['joint_states']
    assert answer_counts['gait_reference'] <= source_counts['gait_reference']
