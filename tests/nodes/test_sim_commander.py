"""sim_plant keeps hw_bridge's one-commander rule: a second publisher is refused, reported."""

import time

import pytest
import rclpy
from nodetest import spin_until
from rclpy.executors import SingleThreadedExecutor

pytestmark = [pytest.mark.live, pytest.mark.timeout(120)]

NS = '/commander'
WALK_PA = 3.0e5
ATTACK_PA = 5.9e5


def test_a_second_publisher_mid_walk_is_refused_and_reported(ctx):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from airgait_common.node_helpers import COMMAND_QOS
    from airgait_msgs.msg import MusclePressures
    from airgait_sim.nodes.sim_plant import SimPlantNode

    plant = SimPlantNode(namespace=NS, context=ctx)
    probe = rclpy.create_node('probe', namespace=NS, context=ctx)
    diags = []
    probe.create_subscription(
        DiagnosticArray,
        '/diagnostics',
        lambda m: diags.extend(s for s in m.status if f'{NS}/sim_plant:' in s.name),
        50,
    )
    pub = probe.create_publisher(MusclePressures, 'pressure_command', COMMAND_QOS)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(plant)
    executor.add_node(probe)

    def send(publisher, node, pressure_pa):
        msg = MusclePressures()
        msg.header.stamp = node.get_clock().now().to_msg()  # from a fresh sample
        msg.pressure_pa = [pressure_pa] * 6
        publisher.publish(msg)

    def walk_until(predicate, timeout_s=5.0, also=None):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            send(pub, probe, WALK_PA)
            if also:
                also()
            if spin_until(executor, predicate, 0.005, period_s=0.005):
                return True
        return False

    intruder = None
    try:
        # The probe, alone on the topic, claims it and drives the regulators.
        assert walk_until(lambda: plant.guard.setpoints == (WALK_PA,) * 6, 10.0)
        assert walk_until(lambda: plant.commanders.name == f'{NS}/probe')
        # Someone else on the domain publishes pressure_command mid-walk.
        intruder = rclpy.create_node('laptop', namespace=NS, context=ctx)
        attack = intruder.create_publisher(MusclePressures, 'pressure_command', COMMAND_QOS)
        executor.add_node(intruder)
        assert walk_until(lambda: plant.commanders.others == (f'{NS}/laptop',))
        accepted, dropped = plant.guard.accepted, plant.guard.dropped
        diags.clear()
        t0 = time.monotonic()
        walk_until(lambda: False, 1.0, also=lambda: send(attack, intruder, ATTACK_PA))
        # Not one command was taken, the commander's neither (messages carry no
        # publisher id): the guard holds, then ramps to safe as on any command loss.
        assert plant.guard.accepted == accepted
        assert plant.guard.dropped - dropped > 100
        assert 'one commander only' in plant.guard.last_problem
        assert time.monotonic() - t0 > plant.guard.timeout_s
        assert plant.guard.ramping or plant.guard.vented
        assert all(p < WALK_PA for p in plant.guard.setpoints), plant.guard.setpoints
        errors = [s for s in diags if s.level == DiagnosticStatus.ERROR]
        assert errors, [s.message for s in diags]
        values = {kv.key: kv.value for kv in errors[-1].values}
        assert values['other_publishers'] == f'{NS}/laptop'
        assert values['commander'] == f'{NS}/probe'
        assert 'laptop' in errors[-1].message
        # The intruder leaves: the commander drives again.
        executor.remove_node(intruder)
        intruder.destroy_node()
        intruder = None
        assert walk_until(lambda: not plant.commanders.others)
        assert walk_until(lambda: plant.guard.accepted > accepted + 20)
        assert plant.commanders.name == f'{NS}/probe'
    finally:
        for node in (plant, probe, intruder):
            if node is not None:
                executor.remove_node(node)
                node.destroy_node()
