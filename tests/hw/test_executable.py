"""The hw_bridge executable: start failures say why (exit 2), and the managed start path."""

import os
import signal
import subprocess
import time

import pytest
from conftest import write_safety_config
from hwtest import (
    Emulator,
    start_bridge,
    start_walker,
    unique_ns,
    wait_for,
    walking,
)
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState

from airgait_bringup.graph import executable
from airgait_common.config_files import config_dir

# The ctx and rig_factory fixtures (hwtest.py, not a second conftest.py).
pytest_plugins = ['hwtest']

pytestmark = [pytest.mark.live, pytest.mark.timeout(120)]


def _run(*extra):
    argv = [
        executable('airgait_hw', 'hw_bridge'),
        '--ros-args',
        '--params-file',
        os.path.join(config_dir(), 'hw_bridge.yaml'),
        *extra,
    ]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=60)
    return proc.returncode, proc.stdout + proc.stderr


@pytest.mark.parametrize(
    ('extra', 'words'),
    [
        (
            (
                '-p',
                'device:=serial',
                '-p',
                'serial_port:=/dev/does-not-exist',
                '-p',
                'allow_nominal_calibration:=true',
            ),
            ['serial /dev/does-not-exist: cannot open'],
        ),
        (
            ('-p', 'device:=nidaqmx', '-p', 'allow_nominal_calibration:=true'),
            ['NI-DAQmx driver is not installed'],
        ),
        (
            (
                '-p',
                'device:=serial',
            ),
            ['nominal calibration'],
        ),
        (
            (
                '-p',
                'calibration_file:=/nonexistent/cal.yaml',
            ),
            ['/nonexistent/cal.yaml'],
        ),
        (
            (
                '-p',
                'device:=usb',
            ),
            ['device', 'fake, serial, nidaqmx'],
        ),
        (
            (
                '-p',
                f'safety_config:={write_safety_config(None, watchdog_timeout_s=0.0)}',
            ),
            ['watchdog_timeout_s'],
        ),
        (
            (
                '-p',
                'safety_config:='
                + write_safety_config(None, safe_pressure_pa=90000.0, max_pressure_pa=50000.0),
            ),
            ['safe_pa'],
        ),
        (
            (
                '-p',
                'safety_config:=/nonexistent/safety.yaml',
            ),
            ['/nonexistent/safety.yaml'],
        ),
    ],
)
def test_start_failure_exits_2_with_the_reason(extra, words):
    status, out = _run(*extra)
    assert status == 2, out
    assert 'Traceback' not in out
    assert '[hw_bridge] cannot start' in out
    for word in words:
        assert word in out, out


def test_managed_start_drives_nothing_before_activate(tmp_path, ctx):
    import rclpy

    emu = Emulator(tmp_path / 'daq.log')
    ns = unique_ns('managed')
    bridge = start_bridge(ns, emu.port, '-p', 'autostart:=false')
    walker = start_walker(ns)
    client_node = rclpy.create_node('manager', context=ctx)
    client = client_node.create_client(ChangeState, f'{ns}/hw_bridge/change_state')
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(client_node)

    def transition(tid):
        request = ChangeState.Request()
        request.transition.id = tid
        future = client.call_async(request)
        deadline = time.monotonic() + 10.0
        while not future.done() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert future.done(), 'no answer from change_state'
        return future.result().success

    try:
        assert client.wait_for_service(timeout_sec=20.0), bridge.output
        time.sleep(1.0)  # the walker is publishing
        assert emu.log == [], 'the DAQ was written before configure'
        assert not transition(Transition.TRANSITION_ACTIVATE)  # not from unconfigured
        assert bridge.proc.poll() is None
        assert transition(Transition.TRANSITION_CONFIGURE)
        time.sleep(0.5)
        assert emu.log and all(not any(out) for _, _, out in emu.log)  # vent only
        assert transition(Transition.TRANSITION_ACTIVATE)
        wait_for(lambda: walking(emu), 10.0, 'the walk', bridge, walker, emu)
        assert transition(Transition.TRANSITION_DEACTIVATE)
        t_inactive = time.monotonic()
        time.sleep(0.5)
        last_walk = max(t for t, _, out in emu.log if any(out))
        assert last_walk < t_inactive
        assert not any(emu.outputs_mv)
    finally:
        executor.remove_node(client_node)
        client_node.destroy_node()
        walker.stop(signal.SIGKILL)
        status = bridge.stop()
        emu.stop()
    assert status == 0 and 'Traceback' not in bridge.output


def test_lifecycle_shutdown_vents_and_ends_the_process_with_status_0(tmp_path, ctx):
    """What `ros2 lifecycle set /hw_bridge shutdown` does, mid-walk."""
    import rclpy
    from lifecycle_msgs.srv import GetState

    emu = Emulator(tmp_path / 'daq.log')
    ns = unique_ns('finalize')
    bridge = start_bridge(ns, emu.port)
    walker = start_walker(ns)
    node = rclpy.create_node('manager', context=ctx)
    change = node.create_client(ChangeState, f'{ns}/hw_bridge/change_state')
    get = node.create_client(GetState, f'{ns}/hw_bridge/get_state')
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)

    def call(client, request):
        # A request sent before the server is matched is lost: wait for it (each client
        # is discovered on its own, the more slowly on a loaded machine).
        assert client.wait_for_service(timeout_sec=20.0), client.srv_name
        future = client.call_async(request)
        deadline = time.monotonic() + 10.0
        while not future.done() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert future.done(), f'no answer from {client.srv_name}'
        return future.result()

    try:
        assert change.wait_for_service(timeout_sec=20.0), bridge.output
        wait_for(lambda: walking(emu), 20.0, 'the walk', bridge, walker, emu)
        assert call(get, GetState.Request()).current_state.label == 'active'
        request = ChangeState.Request()
        request.transition.id = Transition.TRANSITION_ACTIVE_SHUTDOWN
        t_shutdown = time.monotonic()
        assert call(change, request).success
        status = bridge.proc.wait(timeout=10.0)
        t_exit = time.monotonic()
    finally:
        executor.remove_node(node)
        node.destroy_node()
        walker.stop(signal.SIGKILL)
        bridge.stop(signal.SIGKILL)
        emu.stop()
    bridge._reader.join(timeout=2.0)
    assert status == 0, bridge.output
    assert 'Traceback' not in bridge.output and 'finalized' in bridge.output
    # Vented by the bridge (not the DAQ's watchdog) before the process ended, and
    # nothing pressurized after that.
    after = emu.applied_since(t_shutdown)
    vents = [t for t, src, out in after if src == 'W' and not any(out)]
    assert vents and vents[0] < t_exit, after[-5:]
    assert not any(any(out) for t, _, out in after if t >= vents[0])
