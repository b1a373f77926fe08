"""sim_plant's e-stop: the same ~/estop and ~/reset_estop as hw_bridge, on the same guard."""

import time

import pytest
import rclpy
from nodetest import spin_until
from rclpy.executors import SingleThreadedExecutor

pytestmark = [pytest.mark.live, pytest.mark.timeout(120)]


def _spin_until(executor, predicate, timeout_s=10.0):
    return spin_until(executor, predicate, timeout_s, period_s=0.01)


def _call(executor, client, request):
    # A request sent before the server is matched is lost: wait for it first.
    assert _spin_until(executor, client.service_is_ready, 20.0), client.srv_name
    future = client.call_async(request)
    assert _spin_until(executor, future.done), client.srv_name
    return future.result()


def test_estop_vents_drops_commands_and_reset_needs_new_commands(ctx):
    from diagnostic_msgs.msg import DiagnosticArray
    from std_srvs.srv import Trigger

    from airgait_msgs.msg import MusclePressures
    from airgait_sim.nodes.sim_plant import SimPlantNode

    plant = SimPlantNode(namespace='/estop', context=ctx)
    peer = rclpy.create_node('peer', namespace='/estop', context=ctx)
    diags = []
    peer.create_subscription(
        DiagnosticArray,
        '/diagnostics',
        lambda m: diags.extend(
            {kv.key: kv.value for kv in s.values}
            for s in m.status
            if '/estop/sim_plant:' in s.name
        ),
        50,
    )
    pub = peer.create_publisher(MusclePressures, 'pressure_command', 10)
    estop = peer.create_client(Trigger, 'sim_plant/estop')
    reset = peer.create_client(Trigger, 'sim_plant/reset_estop')
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(plant)
    executor.add_node(peer)

    def command(p):
        msg = MusclePressures()
        msg.header.stamp = peer.get_clock().now().to_msg()  # a command from a fresh sample
        msg.pressure_pa = [p] * 6
        pub.publish(msg)

    try:
        assert _spin_until(executor, lambda: estop.service_is_ready() and reset.service_is_ready())
        # Commanded: the guard passes 300 kPa to the regulators.
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and plant.guard.setpoints[0] != 3e5:
            command(3e5)
            _spin_until(executor, lambda: False, 0.01)
        assert plant.guard.setpoints == (3e5,) * 6
        t0 = time.time()
        result = _call(executor, estop, Trigger.Request())
        assert result.success and 'latched' in result.message
        # The next plant step vents all six and says so on /diagnostics at once.
        assert _spin_until(executor, lambda: any(d['estop_vented_at_s'] for d in diags), 2.0)
        vented = next(d for d in diags if d['estop_vented_at_s'])
        assert 0.0 < float(vented['estop_vented_at_s']) - t0 < 0.5
        assert vented['estop'] == 'latched' and 'operator request' in vented['estop_reason']
        assert vented['setpoints_pa'] == ', '.join(['0'] * 6)
        # Commands are dropped while latched.
        dropped = plant.guard.dropped
        for _ in range(10):
            command(3e5)
            _spin_until(executor, lambda: False, 0.01)
        assert plant.guard.dropped >= dropped + 5
        assert plant.guard.setpoints == (0.0,) * 6
        result = _call(executor, reset, Trigger.Request())
        assert result.success and 'cleared' in result.message
        # Nothing moves before a new command arrives.
        _spin_until(executor, lambda: False, 0.1)
        assert plant.guard.setpoints == (0.0,) * 6
        assert _call(executor, reset, Trigger.Request()).message == 'no emergency stop latched'
    finally:
        for node in (plant, peer):
            executor.remove_node(node)
            node.destroy_node()
