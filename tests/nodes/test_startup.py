"""Every node starts from the shipped YAML and refuses an invalid value with a clear message."""

import os
import signal
import subprocess
import threading
import time

import pytest

from airgait_bringup.graph import executable
from airgait_common.config_files import config_dir

pytestmark = [pytest.mark.live, pytest.mark.timeout(120)]

NODES = [
    ('airgait_control', 'gait_reference'),
    ('airgait_control', 'couple_controller'),
    ('airgait_sim', 'sim_plant'),
    ('airgait_hw', 'hw_bridge'),
]
BAD = {
    'gait_reference': ('period_s', '-2.0'),
    'couple_controller': ('base_force_n', '-5.0'),
    'sim_plant': ('safety_config', '/nonexistent/safety.yaml'),
    'hw_bridge': ('safety_config', '/nonexistent/safety.yaml'),
}


def _argv(package, name, *extra):
    return [
        executable(package, name),
        '--ros-args',
        '--params-file',
        os.path.join(config_dir(), f'{name}.yaml'),
        *extra,
    ]


def _run_then_sigterm(argv):
    """Start a node, wait until it runs, let it run 1 s, SIGTERM it; it must exit 0 cleanly.

    "Runs" is the node's own word for it: run_node logs its scheduling line once the
    node is built and its signal handlers are in place (on a loaded machine the imports
    alone can take seconds; a SIGTERM before that would be a test artefact).
    Returns its output.
    """
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 60.0
        while not any('scheduling:' in line for line in lines):
            assert proc.poll() is None, ''.join(lines)
            assert time.monotonic() < deadline, f'never came up:\n{"".join(lines)}'
            time.sleep(0.05)
        time.sleep(1.0)
        assert proc.poll() is None, ''.join(lines)
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(timeout=5)
    out = ''.join(lines)
    assert proc.returncode == 0, out
    assert 'Traceback' not in out
    # The way out: every thread back on the normal scheduler before the teardown, after
    # the scheduling the node ran with.
    ran = next(line for line in lines if 'scheduling:' in line)
    teardown = [line for line in lines if 'teardown: normal scheduling (' in line]
    assert len(teardown) == 1, out
    if 'SCHED_FIFO priority' in ran:
        assert '(0 real-time threads released)' not in teardown[0], out
    return out


@pytest.mark.parametrize(('package', 'name'), NODES)
def test_node_starts_with_shipped_yaml_and_stops_on_sigterm(package, name):
    _run_then_sigterm(_argv(package, name))


@pytest.mark.parametrize(('package', 'name'), NODES)
def test_node_rejects_invalid_value_with_reason(package, name):
    param, value = BAD[name]
    proc = subprocess.run(
        _argv(package, name, '-p', f'{param}:={value}'), capture_output=True, text=True, timeout=30
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert 'Traceback' not in out
    assert param in out and 'cannot start' in out


def _refused(*params):
    """Start couple_controller with overrides; it must refuse (status 2, no traceback)."""
    args = [a for p in params for a in ('-p', p)]
    proc = subprocess.run(
        _argv('airgait_control', 'couple_controller', *args),
        capture_output=True,
        text=True,
        timeout=30,
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2 and 'Traceback' not in out, out
    return out


def test_controller_rejects_missing_model_file():
    assert '/nonexistent/model.yaml' in _refused('model_config:=/nonexistent/model.yaml')


def test_controller_rejects_malformed_model_yaml(tmp_path):
    bad = tmp_path / 'model.yaml'
    bad.write_text('leg: {thigh: [1, 2\n')
    assert 'malformed YAML' in _refused(f'model_config:={bad}')


def _save_plan(folder, fingerprint):
    import numpy as np

    from airgait_control.model.planned_law import FeedforwardPlan

    n, nx = 20, 34  # 0.1 s at 200 Hz, 20 ms dead time = 4 steps
    FeedforwardPlan(
        0.1,
        0.005,
        np.full((n, 6), 1e5),
        np.zeros((n, nx)),
        np.zeros((n, 6, nx)),
        np.zeros((n, 2)),
        0.1,
        0.02,
        fingerprint,
    ).save(str(folder / 'p.npz'))


def test_mode_plan_refuses_a_plan_made_for_another_model(tmp_path):
    _save_plan(tmp_path, 'b' * 64)
    out = _refused(f'plan_dir:={tmp_path}', 'mode:=plan')
    assert 'another model' in out and 'airgait plan' in out


def test_mode_plan_refuses_an_unreadable_plan(tmp_path):
    (tmp_path / 'junk.npz').write_bytes(b'not a plan')
    assert 'not a plan file' in _refused(f'plan_dir:={tmp_path}', 'mode:=plan')


def test_other_modes_leave_unfit_plans_out_and_say_why():
    # The shipped plans are for 200 Hz: at 500 Hz couple control must still start.
    out = _run_then_sigterm(_argv('airgait_control', 'couple_controller', '-p', 'rate_hz:=500.0'))
    assert 'plan 1 s left out: its control step is 0.005 s' in out, out


@pytest.mark.parametrize(
    ('package', 'name', 'param', 'value', 'shown'),
    [
        ('airgait_control', 'couple_controller', 'base_force_n', '150', 'R = 150 N'),
        ('airgait_control', 'gait_reference', 'period_s', '3', 'period 3 s'),
    ],
)
def test_an_integer_literal_is_taken_for_a_double_parameter(package, name, param, value, shown):
    """``-p base_force_n:=150`` (what people type) starts the node with 150.0."""
    out = _run_then_sigterm(_argv(package, name, '-p', f'{param}:={value}'))
    assert shown in out, out
