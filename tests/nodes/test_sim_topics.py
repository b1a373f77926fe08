"""sim_plant's state topics: measured angles always, the true state while someone reads it."""

import math

import pytest
import rclpy
from nodetest import spin_until
from rclpy.executors import SingleThreadedExecutor

pytestmark = [pytest.mark.live, pytest.mark.timeout(120)]


def test_true_state_is_published_only_while_subscribed(ctx):
    from sensor_msgs.msg import JointState

    from airgait_common.node_helpers import SENSOR_QOS
    from airgait_sim.nodes.sim_plant import SimPlantNode

    plant = SimPlantNode(namespace='/topics', context=ctx)
    peer = rclpy.create_node('peer', namespace='/topics', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(plant)
    executor.add_node(peer)
    sent = []
    publish = plant._true_pub.publish
    plant._true_pub.publish = lambda msg: (sent.append(msg), publish(msg))
    measured, true = [], []
    try:
        peer.create_subscription(JointState, 'joint_states', measured.append, SENSOR_QOS)
        assert spin_until(executor, lambda: len(measured) >= 200, 20.0, period_s=0.01)
        # 200 samples at 1 kHz with nobody on sim/true_joint_states: none built or sent.
        assert sent == []
        sub = peer.create_subscription(
            JointState, 'sim/true_joint_states', true.append, SENSOR_QOS
        )
        assert spin_until(executor, lambda: len(true) >= 200, 20.0, period_s=0.01)
        for msg in true[-100:]:
            assert list(msg.name) == ['hip', 'knee']
            assert len(msg.position) == 2 and len(msg.velocity) == 2
            assert all(math.isfinite(v) for v in (*msg.position, *msg.velocity))
        # The true angle of a stamp is the measured one up to the potentiometers' noise
        # and quantization (config/sim_plant_model.yaml: well under 0.01 rad).
        by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in measured}
        pairs = [
            (by_stamp[key], m)
            for m in true
            if (key := (m.header.stamp.sec, m.header.stamp.nanosec)) in by_stamp
        ]
        assert len(pairs) >= 50
        for meas, tru in pairs:
            for a, b in zip(meas.position, tru.position, strict=True):
                assert abs(a - b) < 0.01
        peer.destroy_subscription(sub)
        spin_until(executor, lambda: False, 0.5, period_s=0.01)
        count = len(sent)
        spin_until(executor, lambda: False, 0.3, period_s=0.01)
        assert len(sent) == count  # unsubscribed again: nothing more sent
    finally:
        executor.shutdown()
        plant.destroy_node()
        peer.destroy_node()


def test_decimated_joint_states_with_the_plant_and_guard_at_1_khz(ctx):
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from airgait_common.node_helpers import SENSOR_QOS
    from airgait_sim.nodes.sim_plant import SimPlantNode

    plant = SimPlantNode(
        namespace='/decimated',
        context=ctx,
        parameter_overrides=[Parameter('joint_states_decimation', value=5)],
    )
    peer = rclpy.create_node('peer', namespace='/decimated', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(plant)
    executor.add_node(peer)
    measured = []
    try:
        peer.create_subscription(JointState, 'joint_states', measured.append, SENSOR_QOS)
        assert spin_until(executor, lambda: len(measured) >= 100, 20.0, period_s=0.01)
        stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in measured]
        assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
        # Five ticks (guard update, 1 ms plant step, interlock check) per sample, however
        # regularly the timer fired.
        assert plant.plant.dt == pytest.approx(1e-3)
        steps, published = plant._ticks, plant.joint_states_published
        assert 5 * published - 10 <= steps <= 5 * published + 10, (steps, published)
        # The guard is the 1 kHz one (it credits at most two update periods to a step).
        assert plant.guard.max_step_dt_s == pytest.approx(2e-3)
    finally:
        executor.shutdown()
        plant.destroy_node()
        peer.destroy_node()
