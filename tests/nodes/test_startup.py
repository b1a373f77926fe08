"""Every node starts from the shipped YAML and refuses an invalid value with a clear message."""

import os
import signal
import subprocess
import time

import pytest

from airgait_bringup.graph import config_dir, executable

NODES = [('airgait_control', 'gait_reference'), ('airgait_control', 'couple_controller'),
         ('airgait_sim', 'sim_plant'), ('airgait_hw', 'hw_bridge')]
BAD = {
    'gait_reference': ('period_s', '-2.0'),
    'couple_controller': ('base_force_n', '-5.0'),
    'sim_plant': ('watchdog_timeout_s', '0.0'),
    'hw_bridge': ('max_pressure_pa', '5.0e9'),
}


def _argv(package, name, *extra):
    return [executable(package, name), '--ros-args', '--params-file',
            os.path.join(config_dir(), f'{name}.yaml'), *extra]


@pytest.mark.parametrize(('package', 'name'), NODES)
def test_node_starts_with_shipped_yaml_and_stops_on_sigterm(package, name):
    proc = subprocess.Popen(_argv(package, name), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(2.5)
        assert proc.poll() is None, proc.communicate()[0]
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert 'Traceback' not in out


@pytest.mark.parametrize(('package', 'name'), NODES)
def test_node_rejects_invalid_value_with_reason(package, name):
    param, value = BAD[name]
    proc = subprocess.run(_argv(package, name, '-p', f'{param}:={value}'),
                          capture_output=True, text=True, timeout=30)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert 'Traceback' not in out
    assert param in out and 'cannot start' in out


def test_controller_rejects_missing_model_file():
    proc = subprocess.run(_argv('airgait_control', 'couple_controller', '-p',
                                'model_config:=/nonexistent/model.yaml'),
                          capture_output=True, text=True, timeout=30)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2 and 'Traceback' not in out
    assert '/nonexistent/model.yaml' in out


def test_controller_rejects_malformed_model_yaml(tmp_path):
    bad = tmp_path / 'model.yaml'
    bad.write_text('leg: {thigh: [1, 2\n')
    proc = subprocess.run(_argv('airgait_control', 'couple_controller', '-p',
                                f'model_config:={bad}'),
                          capture_output=True, text=True, timeout=30)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2 and 'Traceback' not in out
    assert 'malformed YAML' in out
