"""The live graph: mode switch at run time, and a recorded MCAP bag through `airgait report`."""

import time

import numpy as np
import pytest
import rclpy
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from airgait_bringup import report
from airgait_bringup.bag import BagRecorder
from airgait_bringup.demo import run_live, summarize

pytestmark = [pytest.mark.live, pytest.mark.timeout(300)]

GRAPH_TOPICS = (
    '/joint_states',
    '/sim/true_joint_states',
    '/gait_reference',
    '/pressure_command',
    '/controller_state',
)


@pytest.fixture
def ctx():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


def test_mode_parameter_switches_the_law_at_run_time(ctx):
    from airgait_control.nodes.couple_controller import CoupleControllerNode
    from airgait_control.nodes.gait_reference import GaitReferenceNode
    from airgait_msgs.msg import CoupleControllerState
    from airgait_sim.nodes.sim_plant import SimPlantNode

    ns = '/modes'
    nodes = [
        GaitReferenceNode(namespace=ns, context=ctx),
        CoupleControllerNode(namespace=ns, context=ctx),
        SimPlantNode(namespace=ns, context=ctx),
    ]
    controller = nodes[1]
    seen = []
    probe = rclpy.create_node('probe', namespace=ns, context=ctx)
    probe.create_subscription(
        CoupleControllerState,
        'controller_state',
        lambda m: seen.append((m.mode, m.commanding)),
        10,
    )
    executor = SingleThreadedExecutor(context=ctx)
    for node in (*nodes, probe):
        executor.add_node(node)

    def spin_until(predicate, timeout_s=20.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not predicate():
            executor.spin_once(timeout_sec=0.02)
        return predicate()

    try:
        assert type(controller.active_law).__name__ == 'CoupleControlLaw'
        assert spin_until(lambda: ('couple', True) in seen), seen[-3:]
        ok = controller.set_parameters([Parameter('mode', value='cocontraction')])[0]
        assert ok.successful
        assert controller.active_law is controller.cocontraction_law
        assert spin_until(lambda: ('cocontraction', True) in seen), seen[-3:]
        # Baseline settings change at run time and are validated.
        ok = controller.set_parameters([Parameter('cocontraction_force_n', value=200.0)])[0]
        assert ok.successful
        assert controller.cocontraction_law.settings.cocontraction_force_n == 200.0
        bad = controller.set_parameters(
            [Parameter('cocontraction_kp_hip_pa_per_rad', value=-1.0)]
        )[0]
        assert not bad.successful
        bad = controller.set_parameters([Parameter('mode', value='position')])[0]
        assert not bad.successful and 'mode' in bad.reason
        ok = controller.set_parameters([Parameter('mode', value='couple')])[0]
        assert ok.successful and controller.active_law is controller.law
        seen.clear()
        assert spin_until(lambda: ('couple', True) in seen), seen[-3:]
    finally:
        for node in (*nodes, probe):
            executor.remove_node(node)
            node.destroy_node()


def test_live_recording_round_trips_through_report(tmp_path):
    bag_path = str(tmp_path / 'bag')
    data, period, ramp = run_live(
        str(tmp_path),
        cycles=2,
        period_s=1.0,
        log=lambda *_: None,
        extra_nodes=[lambda context: BagRecorder(bag_path, context=context)],
    )
    live = summarize(data, period, ramp)
    meta = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['bag.mcap']
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    for name in GRAPH_TOPICS:
        assert topics[name]['message_count'] > 0, name
        assert topics[name]['topic_metadata']['type_description_hash'].startswith('RIHS01_')
    # Read back: the same controller_state samples the live recorder kept.
    bag_data, bag_period, source = report.load(bag_path)
    assert bag_period == pytest.approx(1.0) and source['source'] == '/controller_state'
    assert source['topics']['/joint_states'] > 0
    # The bag subscribes once discovery shows the publisher (polled every 0.1 s), so it
    # may start a few samples later; compare from the first sample both have.
    t0 = max(data[0, 0], bag_data[0, 0])
    live_rows, bag_rows = data[data[:, 0] >= t0], bag_data[bag_data[:, 0] >= t0]
    n = min(len(live_rows), len(bag_rows))
    # (on a loaded 2-core machine discovery can take a second or two of the ~6 s run)
    assert n > 0.6 * len(data), (len(data), len(bag_data))
    np.testing.assert_allclose(bag_rows[:n], live_rows[:n], rtol=0, atol=1e-9)
    got = report.summarize_recording(bag_rows[:n], bag_period, ramp)
    want = summarize(live_rows[:n], period, ramp)
    for joint in ('hip', 'knee'):
        for key in ('rmse_deg', 'time_shift_ms', 'peak_excursion_error_pct'):
            assert got[joint][key] == pytest.approx(want[joint][key], abs=1e-9)
    assert got['clamped_step_share'] == pytest.approx(want['clamped_step_share'])
    assert live['control_steps'] > 0


def test_a_live_recording_loses_no_message(tmp_path):
    from airgait_bringup.bag_check import bag_losses, format_losses

    bag_path = str(tmp_path / 'bag')
    # 2 s ramp + 4 cycles of 2 s: a 10 s walk at the default rates (1 kHz joint_states,
    # 200 Hz commands and states).
    run_live(
        str(tmp_path),
        cycles=3,
        period_s=2.0,
        log=lambda *_: None,
        extra_nodes=[lambda context: BagRecorder(bag_path, context=context)],
    )
    losses = bag_losses(bag_path)
    text = format_losses(losses)
    for name in ('joint_states', 'pressure_command', 'controller_state'):
        entry = losses[name]
        assert not isinstance(entry, str), text
        assert entry['lost'] == 0, text
    # The checked windows cover most of the walk (discovery can take a second or two).
    assert losses['joint_states']['window_s'] >= 5.0, text
    assert losses['joint_states']['published'] >= 0.9 * 1000 * 5.0, text
    assert losses['controller_state']['window_s'] >= 6.0, text
    assert losses['pressure_command']['published'] >= 0.9 * 200 * 6.0, text
