"""rosbag2 round trips: a bag written from a harness run gives the harness's own metrics."""

import glob
import json
import os

import numpy as np
import pytest
from conftest import CONFIG_DIR

from airgait_bringup import bag, report
from airgait_bringup.cli import main
from airgait_bringup.experiment import make_law
from airgait_sim.harness import run_closed_loop

PERIOD_S = 2.0


@pytest.fixture(scope='module')
def trace():
    law, plant, params = make_law(CONFIG_DIR, 'couple', seed=5)
    return run_closed_loop(
        law, plant, 4 * PERIOD_S, period_s=PERIOD_S, control_rate_hz=params['rate_hz']
    )


def _messages(store, trace):
    """The graph's topics for every control step of a harness trace (stamp = step time)."""
    T = store.types
    time_t, header_t = T['builtin_interfaces/msg/Time'], T['std_msgs/msg/Header']
    out = {
        '/controller_state': [],
        '/gait_reference': [],
        '/joint_states': [],
        '/pressure_command': [],
    }
    for row in trace.data:
        t_ns = int(round(row[0] * 1e9))
        header = header_t(stamp=time_t(sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id='')
        ref, meas, tau, p = row[1:3], row[3:5], row[7:9], row[9:15]
        clamped = np.arange(6) < int(row[15])
        zeros2 = np.zeros(2)
        out['/controller_state'].append(
            (
                t_ns,
                T['airgait_msgs/msg/CoupleControllerState'](
                    header=header,
                    mode='couple',
                    commanding=True,
                    status='ok',
                    step=0,
                    joint_state_stamp=header.stamp,
                    reference_position_rad=ref,
                    reference_velocity_rad_s=zeros2,
                    reference_acceleration_rad_s2=zeros2,
                    measured_position_rad=meas,
                    measured_velocity_rad_s=zeros2,
                    tracking_error_rad=ref - meas,
                    couple_c1_nm=0.0,
                    couple_c2_nm=0.0,
                    joint_torque_nm=tau,
                    contraction=np.zeros(6),
                    force_n=np.zeros(6),
                    pressure_pa=p,
                    clamped=clamped,
                    contraction_clipped=np.zeros(6, dtype=bool),
                    slew_limited=np.zeros(6, dtype=bool),
                    feedback_gain=1.0,
                    mpc_solved=False,
                    mpc_fallback='',
                    mpc_solve_time_s=0.0,
                    mpc_step_time_s=0.0,
                    mpc_iterations=0,
                    mpc_fallbacks=0,
                    joint_states_rejected=0,
                    gait_reference_rejected=0,
                    last_input_rejection='',
                    parameter_changes_rejected=0,
                ),
            )
        )
        out['/gait_reference'].append(
            (
                t_ns,
                T['airgait_msgs/msg/GaitReference'](
                    header=header,
                    phase=0.0,
                    period_s=PERIOD_S,
                    hip_position_rad=ref[0],
                    hip_velocity_rad_s=0.0,
                    hip_acceleration_rad_s2=0.0,
                    knee_position_rad=ref[1],
                    knee_velocity_rad_s=0.0,
                    knee_acceleration_rad_s2=0.0,
                ),
            )
        )
        out['/joint_states'].append(
            (
                t_ns,
                T['sensor_msgs/msg/JointState'](
                    header=header,
                    name=['hip', 'knee'],
                    position=meas,
                    velocity=np.zeros(2),
                    effort=np.zeros(0),
                ),
            )
        )
        out['/pressure_command'].append(
            (t_ns, T['airgait_msgs/msg/MusclePressures'](header=header, pressure_pa=p))
        )
    return out


def _write(path, trace, topics, storage='mcap'):
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = bag.typestore()
    messages = _messages(store, trace)
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        for topic in topics:
            msgs = messages[topic]
            conn = writer.add_connection(topic, msgs[0][1].__msgtype__, typestore=store)
            for t_ns, msg in msgs:
                writer.write(conn, t_ns, store.serialize_cdr(msg, msg.__msgtype__))
    return str(path)


ALL = ('/controller_state', '/gait_reference', '/joint_states', '/pressure_command')


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_controller_state_bag_gives_the_harness_metrics(tmp_path, trace, storage):
    path = _write(tmp_path / 'bag', trace, ALL, storage)
    data, period, info = report.load(path)
    assert period == PERIOD_S and info['source'] == '/controller_state'
    assert info['mode'] == 'couple'
    # Same rows as the harness (columns t, ref, meas, tau, pressures, clamped count).
    cols = [0, 1, 2, 3, 4, 7, 8, 9, 10, 11, 12, 13, 14, 15]
    np.testing.assert_allclose(data, trace.data[:, cols], rtol=0, atol=1e-9)
    got = report.summarize_recording(data, period, trace.ramp_s)
    want = trace.metrics()  # computed from the harness trace, not from the bag
    for joint in ('hip', 'knee'):
        for key in ('rmse_deg', 'time_shift_ms', 'peak_excursion_error_pct'):
            assert got[joint][key] == pytest.approx(want[joint][key], abs=1e-6)
    for key in ('peak_pressure_pa', 'rms_pressure_pa', 'clamped_step_share'):
        assert got[key] == pytest.approx(want[key], abs=1e-6)


def test_lab_bag_without_controller_state_uses_joint_states_and_reference(tmp_path, trace):
    """What ``ros2 bag record /joint_states /gait_reference /pressure_command`` gives."""
    path = _write(tmp_path / 'bag', trace, ALL[1:])
    data, period, info = report.load(path)
    assert info['source'] == '/joint_states + /gait_reference' and info['mode'] is None
    got = report.summarize_recording(data, period, trace.ramp_s)
    want = trace.metrics()
    for joint in ('hip', 'knee'):
        assert got[joint]['rmse_deg'] == pytest.approx(want[joint]['rmse_deg'], abs=1e-6)
        assert got[joint]['time_shift_ms'] == pytest.approx(want[joint]['time_shift_ms'], abs=1e-3)
    assert got['peak_pressure_pa'] == pytest.approx(want['peak_pressure_pa'])
    assert got['clamped_step_share'] is None  # a lab bag has no clamp flags
    # Without pressure_command the pressure numbers are unknown, not zero.
    path = _write(tmp_path / 'bag2', trace, ALL[1:3])
    got = report.summarize_recording(*report.load(path)[:2], trace.ramp_s)
    assert got['peak_pressure_pa'] is None and got['rms_pressure_pa'] is None


def test_report_command_writes_metrics_and_plot(tmp_path, trace, capsys):
    path = _write(tmp_path / 'bag', trace, ALL)
    out_dir = tmp_path / 'out'
    assert main(['report', path, '--out-dir', str(out_dir), '--ramp', str(trace.ramp_s)]) == 0
    printed = capsys.readouterr().out
    assert 'hip' in printed and 'RMSE' in printed
    metrics = json.loads((out_dir / 'metrics.json').read_text())
    assert metrics['hip']['rmse_deg'] == pytest.approx(trace.metrics()['hip']['rmse_deg'])
    assert (out_dir / 'excursion.png').read_bytes()[:4] == b'\x89PNG'


def test_report_says_what_is_missing(tmp_path, trace, capsys):
    path = _write(tmp_path / 'bag', trace, ('/joint_states',))
    assert main(['report', path, '--out-dir', str(tmp_path / 'out')]) == 1
    assert 'gait_reference' in capsys.readouterr().out
    assert main(['report', path, '--period', '2', '--out-dir', str(tmp_path / 'o2')]) == 1
    assert 'controller_state' in capsys.readouterr().out
    assert main(['report', str(tmp_path / 'nothing')]) == 1
    out = capsys.readouterr().out
    assert f'{tmp_path / "nothing"}: no such file or folder' in out
    assert 'PosixPath' not in out and 'metadata.yaml' in out


def test_report_says_what_to_pass_for_a_folder_without_a_bag(tmp_path, trace, capsys):
    empty = tmp_path / 'results'
    empty.mkdir()
    assert main(['report', str(empty)]) == 1
    out = capsys.readouterr().out
    assert f'{empty}: no rosbag2 recording here' in out and 'Expected metadata' not in out
    # A results folder holding bags: name them.
    _write(empty / 'run1', trace, ('/controller_state',))
    assert main(['report', str(empty)]) == 1
    assert f'pass one of: {empty / "run1"}' in capsys.readouterr().out
    # A bag folder that lost its metadata.yaml: pass the .mcap itself.
    os.remove(empty / 'run1' / 'metadata.yaml')
    assert main(['report', str(empty / 'run1')]) == 1
    out = capsys.readouterr().out
    assert 'no metadata.yaml' in out and '.mcap' in out
    (mcap,) = glob.glob(str(empty / 'run1' / '*.mcap'))
    assert (
        main(
            [
                'report',
                mcap,
                '--period',
                '2',
                '--out-dir',
                str(tmp_path / 'out'),
                '--ramp',
                str(trace.ramp_s),
            ]
        )
        == 0
    )
    # Some other file.
    (tmp_path / 'notes.txt').write_text('x')
    assert main(['report', str(tmp_path / 'notes.txt')]) == 1
    assert 'not a rosbag2 recording' in capsys.readouterr().out


def test_airgait_types_hash_like_rosidl():
    """The RIHS01 hashes of the .msg-registered types equal rosidl's (the built share)."""
    from ament_index_python.packages import get_package_share_directory

    share = os.path.join(get_package_share_directory('airgait_msgs'), 'msg')
    store = bag.typestore()
    found = sorted(glob.glob(os.path.join(share, '*.json')))
    assert len(found) == 3
    for path in found:
        name = f'airgait_msgs/msg/{os.path.basename(path)[:-5]}'
        with open(path, encoding='utf-8') as handle:
            hashes = {h['type_name']: h['hash_string'] for h in json.load(handle)['type_hashes']}
        assert store.hash_rihs01(name) == hashes[name]
