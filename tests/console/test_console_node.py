"""The console executable: refuses an exposed address without a token, stops cleanly, and
`airgait demo --console` serves it next to the walking graph."""

import json
import os
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request

import pytest

from airgait_bringup.graph import executable
from airgait_common.config_files import config_dir

pytestmark = [pytest.mark.live, pytest.mark.timeout(180)]


def _console(*params):
    argv = [
        executable('airgait_bringup', 'console'),
        '--ros-args',
        '--params-file',
        os.path.join(config_dir(), 'console.yaml'),
    ]
    for p in params:
        argv += ['-p', p]
    return argv


@pytest.mark.parametrize(
    'params', [('host:=0.0.0.0',), ('host:=192.168.7.2',), ('host:=0.0.0.0', 'token:=short')]
)
def test_an_exposed_address_without_a_good_token_is_refused(params):
    env = dict(os.environ)
    env.pop('AIRGAIT_CONSOLE_TOKEN', None)
    proc = subprocess.run(_console(*params), capture_output=True, text=True, timeout=60, env=env)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert 'cannot start' in out and 'token' in out and 'Traceback' not in out


def test_console_serves_on_loopback_and_stops_on_sigterm(tmp_path):
    proc = subprocess.Popen(
        _console('port:=0', f'trials_dir:={tmp_path}'),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        line = ''
        deadline = time.monotonic() + 60
        while 'console on http' not in line and time.monotonic() < deadline:
            line = proc.stdout.readline()
        assert 'console on http://localhost:' in line, line
        port = int(line.split('localhost:')[1].split('/')[0])
        with urllib.request.urlopen(f'http://127.0.0.1:{port}/api/state', timeout=10) as r:
            state = json.load(r)
        # No graph: the page says so instead of inventing a state.
        assert state['controller'] is None and state['bridge'] is None

        def post(path, body):
            req = urllib.request.Request(
                f'http://127.0.0.1:{port}{path}',
                data=json.dumps(body).encode(),
                method='POST',
                headers={'Content-Type': 'application/json'},
            )
            try:
                with urllib.request.urlopen(req, timeout=30) as r:
                    return r.status, json.load(r)
            except urllib.error.HTTPError as exc:
                return exc.code, json.load(exc)

        # Nobody to stop: the e-stop is reported as not confirmed, never as done.
        status, body = post('/api/estop', {})
        assert status == 503 and not body['ok'], body
        assert 'E-STOP NOT CONFIRMED' in body['message'] and 'sim_plant/estop' in body['message']
        status, body = post('/api/param', {'node': 'gait', 'name': 'period_s', 'value': 1.0})
        assert status == 503 and 'gait_reference/set_parameters' in body['message'], body
        status, body = post('/api/param', {'node': 'controller', 'name': 'rate_hz', 'value': 1.0})
        assert status == 400 and 'not a console control' in body['message'], body
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert 'Traceback' not in out


def test_demo_with_console_keeps_walking_until_ctrl_c(tmp_path):
    import socket

    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        port = sock.getsockname()[1]
    proc = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'airgait_bringup.cli',
            'demo',
            '--console',
            '--console-port',
            str(port),
            '--cycles',
            '1',
            '--results',
            str(tmp_path),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        out = ''
        deadline = time.monotonic() + 120
        while 'keeps running' not in out and time.monotonic() < deadline:
            out += proc.stdout.readline()
        assert 'keeps running' in out, out
        # The console process may still be importing on a loaded machine: ask until it sees
        # the commanding controller.
        state = None
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f'http://127.0.0.1:{port}/api/state', timeout=5) as r:
                    state = json.load(r)
                if state['controller'] and state['controller']['commanding']:
                    break
            except OSError:
                pass
            time.sleep(0.5)
        assert state and state['controller']['commanding'], state
        # The law's feedback gain, through controller_state (shipped floor 0.3).
        assert 0.3 <= state['controller']['feedback_gain'] <= 1.0, state['controller']
        assert proc.poll() is None  # still running: the session is the operator's
        os.killpg(proc.pid, signal.SIGINT)
        rest, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    out += rest
    assert proc.returncode == 0, out
    assert 'Traceback' not in out and 'RMSE' in out
    folder = next(tmp_path.iterdir())
    metrics = json.loads((folder / 'metrics.json').read_text())
    assert metrics['cycles_evaluated'] < 1.5  # the evaluated walk, not the whole session
    assert 'Traceback' not in (folder / 'logs' / 'console.log').read_text()
