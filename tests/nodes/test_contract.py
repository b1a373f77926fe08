"""The message contract: names, types, QoS and the pressure order the regulators rely on."""

import importlib
import os

import pytest
import rclpy
from nodetest import spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy

from airgait_common import conventions

pytestmark = [pytest.mark.live, pytest.mark.timeout(120)]


def test_pressure_order_matches_conventions():
    from airgait_msgs.msg import MusclePressures

    for index, name in enumerate(conventions.MUSCLES):
        assert getattr(MusclePressures, name.upper()) == index
    assert MusclePressures.COUNT == conventions.N_MUSCLES == 6
    assert conventions.MUSCLES == (
        'hip_flexor',
        'hip_extensor',
        'knee_extensor',
        'knee_flexor',
        'rectus_femoris',
        'hamstring',
    )
    msg = MusclePressures()
    assert len(msg.pressure_pa) == 6


def test_message_fields_are_si_and_complete():
    from airgait_msgs.msg import CoupleControllerState, GaitReference

    ref = GaitReference.get_fields_and_field_types()
    for field in (
        'header',
        'phase',
        'period_s',
        'hip_position_rad',
        'hip_velocity_rad_s',
        'hip_acceleration_rad_s2',
        'knee_position_rad',
        'knee_velocity_rad_s',
        'knee_acceleration_rad_s2',
    ):
        assert field in ref
    state = CoupleControllerState.get_fields_and_field_types()
    assert state['pressure_pa'] == 'double[6]'
    assert state['clamped'] == 'boolean[6]'
    assert state['contraction'] == 'double[6]'
    assert state['force_n'] == 'double[6]'
    for field in (
        'mode',
        'commanding',
        'status',
        'reference_position_rad',
        'measured_position_rad',
        'tracking_error_rad',
        'couple_c1_nm',
        'couple_c2_nm',
        'joint_state_stamp',
        'header',
    ):
        assert field in state


def _spin_until(executor, predicate, timeout_s=10.0):
    return spin_until(executor, predicate, timeout_s)


def test_graph_topics_types_and_qos(ctx):
    """All four nodes in one namespace: relative names resolve into it, types match."""
    from airgait_control.nodes.couple_controller import CoupleControllerNode
    from airgait_control.nodes.gait_reference import GaitReferenceNode
    from airgait_hw.nodes.hw_bridge import HwBridgeNode
    from airgait_sim.nodes.sim_plant import SimPlantNode

    ns = '/contract'
    nodes = [
        GaitReferenceNode(namespace=ns, context=ctx),
        CoupleControllerNode(namespace=ns, context=ctx),
        SimPlantNode(namespace=ns, context=ctx),
        HwBridgeNode(namespace='/hw', context=ctx),
    ]
    executor = SingleThreadedExecutor(context=ctx)
    for node in nodes:
        executor.add_node(node)
    probe = nodes[1]
    expected = {
        f'{ns}/gait_reference': 'airgait_msgs/msg/GaitReference',
        f'{ns}/joint_states': 'sensor_msgs/msg/JointState',
        f'{ns}/pressure_command': 'airgait_msgs/msg/MusclePressures',
        f'{ns}/controller_state': 'airgait_msgs/msg/CoupleControllerState',
        '/hw/joint_states': 'sensor_msgs/msg/JointState',
        '/hw/pressure_command': 'airgait_msgs/msg/MusclePressures',
    }

    def seen():
        topics = dict(probe.get_topic_names_and_types())
        return all(name in topics and typ in topics[name] for name, typ in expected.items())

    try:
        assert _spin_until(executor, seen), dict(probe.get_topic_names_and_types())
        assert [n.get_name() for n in nodes] == [
            'gait_reference',
            'couple_controller',
            'sim_plant',
            'hw_bridge',
        ]
        # Angles as sensor data (best effort), commands reliable.
        pubs = probe.get_publishers_info_by_topic(f'{ns}/joint_states')
        assert pubs and pubs[0].qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        pubs = probe.get_publishers_info_by_topic(f'{ns}/pressure_command')
        assert pubs and pubs[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
        subs = probe.get_subscriptions_info_by_topic(f'{ns}/pressure_command')
        assert {s.node_name for s in subs} == {'sim_plant'}
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()


def test_runtime_parameters_are_validated(ctx):
    from airgait_control.nodes.couple_controller import CoupleControllerNode

    node = CoupleControllerNode(namespace='/params', context=ctx)
    try:
        ok = node.set_parameters([Parameter('base_force_n', value=150.0)])[0]
        assert ok.successful
        assert node.law.settings.base_force_n == 150.0
        bad = node.set_parameters([Parameter('base_force_n', value=-1.0)])[0]
        assert not bad.successful and 'base_force_n' in bad.reason
        assert node.law.settings.base_force_n == 150.0
        bad = node.set_parameters([Parameter('contraction_source', value='sideways')])[0]
        assert not bad.successful and 'contraction_source' in bad.reason
        frozen = node.set_parameters([Parameter('rate_hz', value=500.0)])[0]
        assert not frozen.successful and 'read-only' in frozen.reason
        off = node.set_parameters([Parameter('use_biarticular', value=False)])[0]
        assert off.successful and node.law.settings.use_biarticular is False
    finally:
        node.destroy_node()


def test_controller_commands_nothing_without_inputs(ctx):
    """No joint_states: controller_state says why and no pressure_command appears."""
    from airgait_control.nodes.couple_controller import CoupleControllerNode
    from airgait_msgs.msg import CoupleControllerState, MusclePressures

    ns = '/stale'
    node = CoupleControllerNode(namespace=ns, context=ctx)
    listener = rclpy.create_node('listener', namespace=ns, context=ctx)
    states, commands = [], []
    listener.create_subscription(CoupleControllerState, 'controller_state', states.append, 10)
    listener.create_subscription(MusclePressures, 'pressure_command', commands.append, 10)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    executor.add_node(listener)
    try:
        assert _spin_until(executor, lambda: len(states) >= 5)
        assert not commands
        assert all(not s.commanding for s in states)
        assert 'joint_states' in states[-1].status
    finally:
        for n in (node, listener):
            executor.remove_node(n)
            n.destroy_node()


def test_gait_period_change_is_smooth(ctx):
    from airgait_control.nodes.gait_reference import GaitReferenceNode
    from airgait_msgs.msg import GaitReference

    node = GaitReferenceNode(namespace='/gait', context=ctx)
    listener = rclpy.create_node('listener', namespace='/gait', context=ctx)
    got = []
    listener.create_subscription(GaitReference, 'gait_reference', got.append, 100)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    executor.add_node(listener)
    try:
        assert _spin_until(executor, lambda: len(got) >= 50)
        assert node.set_parameters([Parameter('period_s', value=1.0)])[0].successful
        assert not node.set_parameters([Parameter('period_s', value=0.1)])[0].successful
        n0 = len(got)
        assert _spin_until(executor, lambda: len(got) >= n0 + 100)
        hips = [m.hip_position_rad for m in got]
        # 200 Hz samples of a < 3 rad/s motion never jump by more than a few mrad.
        assert max(abs(a - b) for a, b in zip(hips, hips[1:], strict=False)) < 0.05
        assert abs(got[0].hip_position_rad) < 1e-3  # starts from standing
    finally:
        for n in (node, listener):
            executor.remove_node(n)
            n.destroy_node()


def test_gait_walking_false_ramps_back_to_standing(ctx):
    from airgait_control.nodes.gait_reference import GaitReferenceNode
    from airgait_msgs.msg import GaitReference

    node = GaitReferenceNode(
        namespace='/walk',
        context=ctx,
        parameter_overrides=[
            Parameter('ramp_time_s', value=0.3),
            Parameter('period_s', value=1.0),
        ],
    )
    listener = rclpy.create_node('listener', namespace='/walk', context=ctx)
    got = []
    listener.create_subscription(GaitReference, 'gait_reference', got.append, 1000)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    executor.add_node(listener)
    try:
        assert _spin_until(executor, lambda: len(got) >= 200)  # 1 s: walking
        assert max(abs(m.knee_position_rad) for m in got[-200:]) > 0.3
        assert node.set_parameters([Parameter('walking', value=False)])[0].successful
        n0 = len(got)
        assert _spin_until(executor, lambda: len(got) >= n0 + 160)
        hips = [m.hip_position_rad for m in got]
        assert max(abs(a - b) for a, b in zip(hips, hips[1:], strict=False)) < 0.05
        # 0.3 s ramp, then standing still: the last 0.3 s sit at the start pose.
        tail = got[n0 + 100 :]
        assert max(abs(m.hip_position_rad) + abs(m.knee_position_rad) for m in tail) < 1e-6
        assert node.set_parameters([Parameter('walking', value=True)])[0].successful
        n1 = len(got)
        assert _spin_until(executor, lambda: len(got) >= n1 + 200)
        assert max(abs(m.knee_position_rad) for m in got[-100:]) > 0.3
    finally:
        for n in (node, listener):
            executor.remove_node(n)
            n.destroy_node()


@pytest.mark.parametrize('name', ['gait_reference', 'couple_controller', 'sim_plant', 'hw_bridge'])
def test_shipped_yaml_values_reach_the_node(name):
    """The /**/ keys of config/*.yaml apply in any namespace, value by value."""
    import yaml

    from airgait_common.config_files import config_dir

    path = os.path.join(config_dir(), f'{name}.yaml')
    with open(path, encoding='utf-8') as handle:
        expected = next(iter(yaml.safe_load(handle).values()))['ros__parameters']
    factory = _node_class(name)
    context = rclpy.Context()
    rclpy.init(context=context, args=['--ros-args', '--params-file', path])
    try:
        node = factory(namespace='/some/ns', context=context)
        try:
            for key, value in expected.items():
                assert node.get_parameter(key).value == value, key
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_integer_values_are_taken_for_double_parameters_at_run_time(ctx):
    """``ros2 param set /couple_controller base_force_n 150`` sends an integer."""
    from airgait_control.nodes.couple_controller import CoupleControllerNode

    node = CoupleControllerNode(namespace='/params_int', context=ctx)
    try:
        ok = node.set_parameters([Parameter('base_force_n', value=150)])[0]
        assert ok.successful, ok.reason
        assert node.law.settings.base_force_n == 150.0
        stored = node.get_parameter('base_force_n')
        assert stored.type_ == Parameter.Type.DOUBLE and stored.value == 150.0
        # What is not a number is still refused, and nothing changes.
        bad = node.set_parameters([Parameter('base_force_n', value='150')])[0]
        assert not bad.successful
        assert node.law.settings.base_force_n == 150.0
    finally:
        node.destroy_node()


def test_a_change_is_applied_only_once_every_callback_accepted_it(ctx):
    """Validation in the on-set callback, the change applied in the post-set callback."""
    from rcl_interfaces.msg import SetParametersResult
    from rclpy.node import Node

    from airgait_common.node_helpers import ParameterSet

    node = Node('param_order', namespace='/params_order', context=ctx)
    try:
        # rclpy runs the on-set callbacks newest first, so this one runs after
        # ParameterSet's: a ParameterSet that applied a change in its on-set callback
        # would already have applied the value this one refuses.
        node.add_on_set_parameters_callback(
            lambda params: SetParametersResult(
                successful=all(p.value != 999.0 for p in params), reason='999 refused'
            )
        )
        ps = ParameterSet(node)
        ps.float('gain', 1.0, 'a gain', '1', 0.0, 1000.0)
        applied = []
        ps.on_change(lambda values: applied.append(values['gain']))
        assert node.set_parameters([Parameter('gain', value=2.0)])[0].successful
        refused = node.set_parameters([Parameter('gain', value=999.0)])[0]
        assert not refused.successful
        assert applied == [2.0]
        assert ps.values['gain'] == 2.0 and node.get_parameter('gain').value == 2.0
    finally:
        node.destroy_node()


@pytest.mark.parametrize(
    'name', ['couple_controller', 'gait_reference', 'sim_plant', 'hw_bridge', 'console']
)
def test_node_declares_exactly_its_parameter_spec(ctx, name):
    """Names, types, defaults, ranges and read-only flags are the spec's, one by one."""
    from rcl_interfaces.msg import ParameterType

    from airgait_common.param_spec import spec_of

    spec = spec_of(name)
    # The console's default port may be taken on a shared machine: any free one.
    overrides = [Parameter('port', value=0)] if name == 'console' else []
    node = _make_node(name, ctx, overrides)
    try:
        declared = set(node.get_parameters_by_prefix('')) - {
            'use_sim_time',
            'start_type_description_service',
        }
        assert declared == set(spec.names)
        kinds = {
            'double': ParameterType.PARAMETER_DOUBLE,
            'int': ParameterType.PARAMETER_INTEGER,
            'bool': ParameterType.PARAMETER_BOOL,
            'string': ParameterType.PARAMETER_STRING,
        }
        for p in spec.params:
            desc = node.describe_parameter(p.name)
            assert desc.type == kinds[p.type], p.name
            assert desc.read_only == p.read_only, p.name
            if p.name != 'port':
                assert node.get_parameter(p.name).value == p.default, p.name
            if p.bounds is not None:
                rng = (desc.floating_point_range or desc.integer_range)[0]
                assert (rng.from_value, rng.to_value) == p.bounds, p.name
    finally:
        node.destroy_node()


NODE_CLASSES = {
    'gait_reference': 'airgait_control.nodes.gait_reference:GaitReferenceNode',
    'couple_controller': 'airgait_control.nodes.couple_controller:CoupleControllerNode',
    'sim_plant': 'airgait_sim.nodes.sim_plant:SimPlantNode',
    'hw_bridge': 'airgait_hw.nodes.hw_bridge:HwBridgeNode',
    'console': 'airgait_bringup.console.nodes.console:ConsoleNode',
}


def _node_class(name):
    module, cls = NODE_CLASSES[name].split(':')
    return getattr(importlib.import_module(module), cls)


def _make_node(name, ctx, overrides):
    return _node_class(name)(namespace='/spec', context=ctx, parameter_overrides=overrides)


def test_node_and_harness_build_the_same_controller():
    """The node started with the shipped YAML and harness.build agree, setting by setting."""
    from airgait_common.config_files import config_dir
    from airgait_control.nodes.couple_controller import CoupleControllerNode
    from airgait_sim.harness import build

    folder = config_dir()
    context = rclpy.Context()
    rclpy.init(
        context=context,
        args=['--ros-args', '--params-file', os.path.join(folder, 'couple_controller.yaml')],
    )
    try:
        node = CoupleControllerNode(namespace='/same', context=context)
        try:
            couple, _, params = build(folder, seed=1)
            cocontraction, _, _ = build(folder, seed=1, law_overrides={'mode': 'cocontraction'})
            mpc, _, _ = build(folder, seed=1, law_overrides={'mode': 'mpc'})
            assert node.law.settings == couple.settings
            assert node.cocontraction_law.settings == cocontraction.settings
            assert node.mpc_law.mpc_settings == mpc.mpc_settings
            assert (
                node.planned_law.plan_periods_s
                == build(folder, seed=1, law_overrides={'mode': 'plan'})[0].plan_periods_s
            )
            for key, value in node.params.values.items():
                assert params[key] == value, key
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
