"""The rclpy floor: the graph's control traffic between two minimal processes.

What rclpy and DDS themselves cost on this machine for the messages the live graph
exchanges, at its rates, with its QoS (:mod:`airgait_common.node_helpers`), executor and
scheduling, and nothing else: no model, no checks, no logging.  ``airgait bench`` runs it
next to the graph and reports the graph's CPU and latency as ratios to it.

- ``--role source`` stands where sim_plant and gait_reference stand: publishes
  ``joint_states`` (sensor_msgs/JointState, hip and knee) at ``--joint-rate-hz`` and
  ``gait_reference`` at ``--reference-rate-hz``, and takes every ``pressure_command``.
- ``--role answer`` stands where couple_controller stands: takes ``joint_states`` and
  ``gait_reference`` and publishes one ``pressure_command`` (stamped with the latest
  sample's stamp, as the controller stamps it) and one ``controller_state`` per step, at
  ``--rate-hz`` on a timer (``--trigger timer``) or on the first sample due on that grid
  (``--trigger joint_states``).

Messages are built once and refilled: the floor is what publishing costs, not what
building a message costs.  On SIGINT/SIGTERM each process prints one line with its
counts per topic (``floor <role>: joint_states N, ...``).

Run as ``python -m airgait_bringup.floor --role source`` (plus ``--ros-args`` as usual).
"""

import argparse

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from airgait_common.node_helpers import (
    COMMAND_QOS,
    EXECUTORS,
    SENSOR_QOS,
    STATE_QOS,
    make_executor,
    run_node,
)
from airgait_common.realtime import RealtimeSettings, apply_realtime
from airgait_msgs.msg import CoupleControllerState, GaitReference, MusclePressures

ROLES = ('source', 'answer')
TRIGGERS = ('timer', 'joint_states')


class FloorSource(Node):
    """Publishes joint_states and gait_reference on timers; counts pressure_command."""

    def __init__(self, joint_rate_hz: float, reference_rate_hz: float, **kwargs):
        super().__init__('floor_source', **kwargs)
        self.counts = {'joint_states': 0, 'gait_reference': 0, 'pressure_command': 0}
        self._joint = JointState(name=['hip', 'knee'], position=[0.0, 0.0])
        self._ref = GaitReference(period_s=2.0)
        self._joint_pub = self.create_publisher(JointState, 'joint_states', SENSOR_QOS)
        self._ref_pub = self.create_publisher(GaitReference, 'gait_reference', COMMAND_QOS)
        self.create_subscription(
            MusclePressures, 'pressure_command', self._on_command, COMMAND_QOS
        )
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / joint_rate_hz, self._publish_joint, clock=steady)
        self.create_timer(1.0 / reference_rate_hz, self._publish_reference, clock=steady)

    def _publish_joint(self):
        self._joint.header.stamp = self.get_clock().now().to_msg()
        self._joint_pub.publish(self._joint)
        self.counts['joint_states'] += 1

    def _publish_reference(self):
        self._ref.header.stamp = self.get_clock().now().to_msg()
        self._ref_pub.publish(self._ref)
        self.counts['gait_reference'] += 1

    def _on_command(self, msg):
        self.counts['pressure_command'] += 1


class FloorAnswer(Node):
    """Answers the latest joint_states sample with pressure_command and controller_state."""

    def __init__(self, rate_hz: float, trigger: str, **kwargs):
        super().__init__('floor_answer', **kwargs)
        self.counts = {
            'joint_states': 0,
            'gait_reference': 0,
            'pressure_command': 0,
            'controller_state': 0,
        }
        self._stamp = None
        self._have_ref = False
        self._cmd = MusclePressures()
        self._state = CoupleControllerState(mode='couple', commanding=True, status='ok')
        self._cmd_pub = self.create_publisher(MusclePressures, 'pressure_command', COMMAND_QOS)
        self._state_pub = self.create_publisher(
            CoupleControllerState, 'controller_state', STATE_QOS
        )
        self.create_subscription(JointState, 'joint_states', self._on_joint, SENSOR_QOS)
        self.create_subscription(GaitReference, 'gait_reference', self._on_reference, COMMAND_QOS)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._period_ns = int(1e9 / rate_hz)
        self._due_ns = 0
        self._on_sample = trigger == 'joint_states'
        if not self._on_sample:
            self.create_timer(1.0 / rate_hz, self._step, clock=self._steady)

    def _on_joint(self, msg):
        self.counts['joint_states'] += 1
        self._stamp = msg.header.stamp
        if self._on_sample:
            now_ns = self._steady.now().nanoseconds
            if now_ns >= self._due_ns:
                self._due_ns = max(self._due_ns + self._period_ns, now_ns)
                self._step()

    def _on_reference(self, msg):
        self.counts['gait_reference'] += 1
        self._have_ref = True

    def _step(self):
        if self._stamp is None or not self._have_ref:
            return
        self._cmd.header.stamp = self._stamp
        self._cmd_pub.publish(self._cmd)
        self.counts['pressure_command'] += 1
        self._state.header.stamp = self.get_clock().now().to_msg()
        self._state.joint_state_stamp = self._stamp
        self._state.step += 1
        self._state_pub.publish(self._state)
        self.counts['controller_state'] += 1


def parse_args(argv=None):
    """The floor's options (ROS arguments are left to rclpy)."""
    from rclpy.utilities import remove_ros_args

    parser = argparse.ArgumentParser(
        prog='python -m airgait_bringup.floor', description=__doc__.split('\n\n')[0]
    )
    parser.add_argument('--role', choices=ROLES, required=True)
    parser.add_argument(
        '--rate-hz', type=float, default=200.0, help='answer: steps per second (default 200)'
    )
    parser.add_argument('--trigger', choices=TRIGGERS, default='timer')
    parser.add_argument(
        '--joint-rate-hz',
        type=float,
        default=1000.0,
        help='source: joint_states per second (default 1000)',
    )
    parser.add_argument(
        '--reference-rate-hz',
        type=float,
        default=200.0,
        help='source: gait_reference per second (default 200)',
    )
    parser.add_argument('--executor', choices=EXECUTORS, default='events')
    parser.add_argument(
        '--realtime-priority',
        type=int,
        default=0,
        help='SCHED_FIFO priority, as the graph node it stands for (0 = none)',
    )
    args = parser.parse_args(remove_ros_args(argv)[1:] if argv else None)
    for name in ('rate_hz', 'joint_rate_hz', 'reference_rate_hz'):
        if not 1.0 <= getattr(args, name) <= 5000.0:
            parser.error(
                f'--{name.replace("_", "-")}: expected 1-5000 Hz, got {getattr(args, name):g}'
            )
    return args


def main(argv=None):
    """Run one floor process until SIGINT/SIGTERM; print its counts on the way out."""
    import sys

    argv = sys.argv if argv is None else argv
    args = parse_args(argv)
    built = []

    def factory():
        if args.role == 'source':
            node = FloorSource(args.joint_rate_hz, args.reference_rate_hz)
        else:
            node = FloorAnswer(args.rate_hz, args.trigger)
        built.append(node)
        return node

    def prepare(node):
        node.get_logger().info(apply_realtime(RealtimeSettings(args.realtime_priority)))

    status = run_node(factory, argv, lambda: make_executor(args.executor), prepare=prepare)
    if built:
        counts = built[0].counts
        print(
            f'floor {args.role}: ' + ', '.join(f'{k} {v}' for k, v in counts.items()), flush=True
        )
    return status


if __name__ == '__main__':
    raise SystemExit(main())
