"""The console's web server with a stand-in backend: access, controls, e-stop under load.

No ROS and no browser: plain HTTP from the test, so the rules are checked one by one.
"""

import http.client
import json
import os
import re
import socket
import threading
import time

import numpy as np
import pytest

from airgait_bringup.console.nodes.console import web_dir
from airgait_bringup.console.server import ConsoleServer
from airgait_bringup.console.stream import Broadcaster

TOKEN = 'test-token-0123456789abcdef'


class FakeBackend:
    def __init__(self):
        self.calls = []

    def snapshot(self):
        return {'full': True, 'samples': []}

    def estop(self):
        self.calls.append(('estop',))
        return 200, {'ok': True, 'message': 'emergency stop latched'}

    def reset_estop(self):
        self.calls.append(('reset',))
        return 200, {'ok': True, 'message': 'cleared'}

    def set_walking(self, walking):
        self.calls.append(('walk', walking))
        return 200, {'ok': True, 'message': f'walking {walking}'}

    def set_parameter(self, node, name, value):
        self.calls.append(('param', node, name, value))
        return 409, {'ok': False, 'message': f'{node} refused {name}: out of range'}

    def start_recording(self, name, notes):
        self.calls.append(('record', name, notes))
        return 200, {'ok': True, 'message': 'recording'}

    def stop_recording(self):
        return 409, {'ok': False, 'message': 'not recording'}

    def trials(self):
        return []

    def trial_file(self, trial_id, name):
        return None


@pytest.fixture
def served():
    servers = []

    def make(token='', **kwargs):
        backend = FakeBackend()
        server = ConsoleServer('127.0.0.1', 0, backend, web_dir(), token, **kwargs).start()
        servers.append(server)
        return server, backend

    yield make
    for server in servers:
        server.stop()


def request(server, method, path, body=None, headers=None, timeout=5.0):
    conn = http.client.HTTPConnection('127.0.0.1', server.port, timeout=timeout)
    head = dict(headers or {})
    data = None
    if body is not None:
        data = body if isinstance(body, bytes) else json.dumps(body).encode()
        head.setdefault('Content-Type', 'application/json')
    conn.request(method, path, body=data, headers=head)
    resp = conn.getresponse()
    payload = resp.read()
    conn.close()
    return resp.status, resp, payload


def test_page_and_assets_are_served_locally_with_a_strict_policy(served):
    server, _ = served()
    status, resp, page = request(server, 'GET', '/')
    assert status == 200 and b'E-STOP' in page
    assert "default-src 'self'" in resp.getheader('Content-Security-Policy')
    assert resp.getheader('X-Frame-Options') == 'DENY'
    refs = re.findall(rb'(?:src|href)="([^"]+)"', page)
    assert refs, page
    for ref in refs:
        assert ref.startswith(b'/static/'), ref  # nothing from another host (no CDN)
        status, _, body = request(server, 'GET', ref.decode())
        assert status == 200 and body
    for name in os.listdir(web_dir()):
        text = open(os.path.join(web_dir(), name), encoding='utf-8').read()
        assert not re.search(r'https?://', text), name


@pytest.mark.parametrize(
    'path',
    [
        '/static/../server.py',
        '/static/.hidden',
        '/static/',
        '/etc/passwd',
        '/api/trials/x/../../secret.png',
    ],
)
def test_nothing_outside_the_page_is_served(served, path):
    server, _ = served()
    status, _, _ = request(server, 'GET', path)
    assert status == 404


def test_api_needs_the_token_when_one_is_set(served):
    server, backend = served(token=TOKEN)
    assert request(server, 'GET', '/')[0] == 200  # the page itself is public
    assert request(server, 'GET', '/api/state')[0] == 401
    assert request(server, 'GET', '/api/state?token=wrong')[0] == 401
    assert request(server, 'GET', f'/api/state?token={TOKEN}')[0] == 200
    assert request(server, 'GET', '/api/state', headers={'X-Airgait-Token': TOKEN})[0] == 200
    assert request(server, 'POST', '/api/estop', {})[0] == 401
    assert backend.calls == []
    assert request(server, 'POST', '/api/estop', {}, {'X-Airgait-Token': TOKEN})[0] == 200
    assert backend.calls == [('estop',)]


def test_requests_for_another_host_name_are_refused(served):
    server, backend = served()
    headers = {'Host': f'rebound.example:{server.port}'}
    assert request(server, 'GET', '/api/state', headers=headers)[0] == 403
    assert request(server, 'POST', '/api/estop', {}, headers)[0] == 403
    assert backend.calls == []
    assert (
        request(server, 'GET', '/api/state', headers={'Host': f'localhost:{server.port}'})[0]
        == 200
    )


def test_controls_from_another_site_or_as_a_form_are_refused(served):
    server, backend = served()
    status, _, body = request(
        server, 'POST', '/api/walk', {'walking': True}, {'Origin': 'https://elsewhere.example'}
    )
    assert status == 403, body
    status, _, body = request(
        server,
        'POST',
        '/api/walk',
        b'walking=true',
        {'Content-Type': 'application/x-www-form-urlencoded'},
    )
    assert status == 415, body
    assert backend.calls == []
    status, _, _ = request(
        server,
        'POST',
        '/api/walk',
        {'walking': True},
        {'Origin': f'http://127.0.0.1:{server.port}'},
    )
    assert status == 200 and backend.calls == [('walk', True)]


def test_bad_requests_get_the_reason_and_reach_no_node(served):
    server, backend = served()
    cases = [
        ('/api/walk', b'{not json'),
        ('/api/walk', {'walking': 'yes'}),
        ('/api/walk', [1, 2]),
        ('/api/param', {'node': 'gait'}),
        ('/api/reset', {}),
        ('/api/reset', {'confirm': True}),
        ('/api/nope', {}),
    ]
    for path, body in cases:
        status, _, payload = request(server, 'POST', path, body)
        assert status in (400, 404), (path, status)
        assert json.loads(payload)['message'], payload
    assert backend.calls == []
    status, _, payload = request(
        server, 'POST', '/api/param', {'node': 'gait', 'name': 'period_s', 'value': 0.1}
    )
    assert status == 409 and 'refused' in json.loads(payload)['message']
    status, _, payload = request(server, 'POST', '/api/walk', b'x' * 20000)
    assert status == 400


def test_controls_are_rate_limited_but_never_the_estop(served):
    server, backend = served(control_rate_per_s=0.01, control_burst=2)  # no refill here
    codes = [request(server, 'POST', '/api/walk', {'walking': False})[0] for _ in range(4)]
    assert codes == [200, 200, 429, 429]
    codes = [request(server, 'POST', '/api/estop', {})[0] for _ in range(20)]
    assert codes == [200] * 20
    assert backend.calls.count(('estop',)) == 20


def _stalled_stream(port):
    """A client that opens the live stream and never reads from it."""
    sock = socket.create_connection(('127.0.0.1', port))
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.sendall(b'GET /api/stream HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n')
    return sock


@pytest.mark.timing
@pytest.mark.timeout(60)
def test_estop_answers_at_once_while_the_stream_is_saturated(served):
    broadcaster = Broadcaster(max_clients=3, queue_frames=4)
    server, backend = served(broadcaster=broadcaster)
    stalled = [_stalled_stream(server.port) for _ in range(3)]
    deadline = time.monotonic() + 5.0
    while broadcaster.clients < 3 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert broadcaster.clients == 3
    # A fourth stream is refused rather than queued behind the stalled ones.
    assert request(server, 'GET', '/api/stream')[0] == 503
    stop = threading.Event()
    published = [0]
    frame = json.dumps({'samples': [[0.0] * 6] * 4000})  # ~100 kB per frame

    def flood():
        while not stop.is_set():
            broadcaster.publish(frame)
            published[0] += 1

    thread = threading.Thread(target=flood)
    thread.start()
    try:
        time.sleep(1.0)  # the stalled sockets' buffers are full by now
        latencies = []
        for _ in range(10):
            t0 = time.monotonic()
            status, _, _ = request(server, 'POST', '/api/estop', {})
            latencies.append(time.monotonic() - t0)
            assert status == 200
        n_before = published[0]
        time.sleep(0.2)
        assert published[0] > n_before + 100  # publishing never waited on a client
    finally:
        stop.set()
        thread.join(5.0)
        for sock in stalled:
            sock.close()
    # Loopback HTTP with a thread per request: milliseconds, on this loaded 2-core machine
    # tens of ms (hundreds when its load average passes 10); a server that queued the
    # e-stop behind the stalled streams would not answer before the 5 s timeout.
    assert np.median(latencies) < 0.25 and max(latencies) < 2.0, latencies
    assert backend.calls.count(('estop',)) == 10
    assert broadcaster.dropped() > 0 or broadcaster.clients < 3
