"""couple_controller mode mpc in a graph: commands, fallbacks shown in controller_state."""

import math

import pytest
import rclpy
from nodetest import spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from airgait_control.model.mpc import FALLBACK_REASONS

pytestmark = [pytest.mark.live, pytest.mark.timeout(180)]


def _spin_until(executor, predicate, timeout_s=20.0):
    return spin_until(executor, predicate, timeout_s)


def test_mode_mpc_commands_and_reports_each_step(ctx):
    from airgait_control.nodes.couple_controller import CoupleControllerNode
    from airgait_control.nodes.gait_reference import GaitReferenceNode
    from airgait_msgs.msg import CoupleControllerState
    from airgait_sim.nodes.sim_plant import SimPlantNode

    ns = '/mpc'
    controller = CoupleControllerNode(
        namespace=ns,
        context=ctx,
        parameter_overrides=[
            Parameter('mode', value='mpc'),
            Parameter('input_timeout_s', value=0.5),
            # Timing is make bench's; here the contract (loaded VM).
            Parameter('mpc_budget_s', value=0.05),
        ],
    )
    nodes = [
        GaitReferenceNode(namespace=ns, context=ctx),
        controller,
        SimPlantNode(namespace=ns, context=ctx),
    ]
    listener = rclpy.create_node('listener', namespace=ns, context=ctx)
    states = []
    listener.create_subscription(CoupleControllerState, 'controller_state', states.append, 500)
    executor = SingleThreadedExecutor(context=ctx)
    for node in (*nodes, listener):
        executor.add_node(node)
    try:

        def commanded():
            return sum(s.commanding for s in states) >= 60

        assert _spin_until(executor, commanded), [s.status for s in states[-5:]]
        active = [s for s in states if s.commanding]
        assert all(s.mode == 'mpc' for s in states)
        for s in active:
            assert all(math.isfinite(p) and 0.0 <= p <= 6e5 for p in s.pressure_pa)
            # Either the QP's command, or the couple law's with the reason.
            assert s.mpc_solved != (s.mpc_fallback in FALLBACK_REASONS), s
            if s.mpc_solved:
                assert s.mpc_iterations >= 1 and s.mpc_step_time_s > 0.0
        assert any(s.mpc_solved for s in active)
        # The count in the message is the controller's.
        assert states[-1].mpc_fallbacks == controller.mpc_law.fallbacks
        bad = controller.set_parameters([Parameter('mpc_knots', value=1)])[0]
        assert not bad.successful and 'mpc_knots' in bad.reason
        ok = controller.set_parameters([Parameter('mode', value='couple')])[0]
        assert ok.successful
        n0 = len(states)
        assert _spin_until(executor, lambda: len(states) >= n0 + 20)
        assert states[-1].mode == 'couple' and not states[-1].mpc_solved
    finally:
        for node in (*nodes, listener):
            executor.remove_node(node)
            node.destroy_node()
