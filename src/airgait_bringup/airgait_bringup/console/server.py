"""The console's web server: the page, the live stream and the control requests (ROS-free).

Runs in its own threads (one per request, :class:`http.server.ThreadingHTTPServer`), so
neither a slow page nor a long request holds anything else back.  The page and its
assets are public (``web/``); every ``/api/`` request needs the token when one is set.
Controls are ``POST`` with a JSON body, from the console's own origin only, at most
``control_rate_per_s`` (the e-stop is never rate limited).  What a control does is the
backend's: it forwards each to the node's own parameter or service, whose checks decide.

Endpoints
---------
``GET /api/stream``
    Server-sent events: one full frame, then one frame per refresh (see
    :class:`airgait_bringup.console.live.LiveState`).
``GET /api/state``, ``GET /api/trials``, ``GET /api/trials/<id>/excursion.png``
``POST /api/estop``, ``/api/reset`` (``{"confirm": "reset"}``), ``/api/walk``
    (``{"walking": bool}``), ``/api/param`` (``{"node", "name", "value"}``),
    ``/api/record/start`` (``{"name", "notes"}``), ``/api/record/stop``
"""

import json
import mimetypes
import os
import socket
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Protocol
from urllib.parse import parse_qs, urlsplit

from airgait_bringup.console.access import RateLimiter, host_ok, origin_ok, token_ok
from airgait_bringup.console.stream import Broadcaster

#: Largest accepted request body (bytes).
MAX_BODY = 16 * 1024
#: A stream write that takes longer ends that stream (a stalled browser), s.
STREAM_WRITE_TIMEOUT_S = 2.0
#: Seconds between keep-alive comments on an idle stream.
KEEPALIVE_S = 1.0
#: Kernel send buffer of a stream (bytes; Linux doubles it): a few frames, so a page that
#: stalls catches up from the drop-oldest queue rather than from seconds of old frames.
STREAM_SNDBUF = 8192

SECURITY_HEADERS = {
    # Nothing from another origin: no CDN, no inline script, no framing of the e-stop.
    'Content-Security-Policy': "default-src 'self'; img-src 'self' data:; frame-ancestors 'none'",
    'X-Frame-Options': 'DENY',
    'X-Content-Type-Options': 'nosniff',
    'Referrer-Policy': 'no-referrer',
}


class Backend(Protocol):
    """What the console node provides to the server; each returns ``(status, body)``."""

    def snapshot(self) -> dict:
        """The whole live state, with the kept history."""

    def estop(self) -> tuple:
        """Latch the boundary's emergency stop."""

    def reset_estop(self) -> tuple:
        """Clear it through the boundary's own checks."""

    def set_walking(self, walking: bool) -> tuple:
        """Start or stop walking through the reference's ramp."""

    def set_parameter(self, node: str, name: str, value) -> tuple:
        """Set one control's parameter through the node's set_parameters."""

    def start_recording(self, name: str, notes: str) -> tuple:
        """Start recording a trial."""

    def stop_recording(self) -> tuple:
        """Finish the trial being recorded."""

    def trials(self) -> list:
        """The recorded trials, newest first."""

    def trial_file(self, trial_id: str, name: str):
        """Path of a trial's report file, or None."""


class ConsoleServer:
    """Serves the console on ``host:port`` until :meth:`stop`.

    Parameters
    ----------
    host, port : str, int
        Where to listen (``port`` 0 picks a free one; see :attr:`port`).
    backend : Backend
        The console node (or a test double).
    web_dir : str
        Folder of the page's files.
    token : str
        Access token of ``/api/`` ('' = none; only for loopback, see access.check_bind).
    broadcaster : Broadcaster
        Where the live frames come from.
    control_rate_per_s, control_burst : float, int
        Rate limit of the control requests (not the e-stop).
    """

    def __init__(
        self,
        host,
        port,
        backend,
        web_dir,
        token='',
        broadcaster=None,
        control_rate_per_s=5.0,
        control_burst=10,
    ):
        self.backend = backend
        self.host = host
        self.web_dir = os.path.realpath(web_dir)
        self.token = token
        self.broadcaster = broadcaster or Broadcaster()
        self.limiter = RateLimiter(control_rate_per_s, control_burst)
        self._stopping = threading.Event()
        handler = type('Handler', (_Handler,), {'console': self})
        self.httpd = ThreadingHTTPServer((host, int(port)), handler)
        self.httpd.daemon_threads = True
        self._thread = None

    @property
    def port(self) -> int:
        """The port listened on."""
        return self.httpd.server_address[1]

    def start(self):
        """Serve in a background thread."""
        self._thread = threading.Thread(
            target=self.httpd.serve_forever,
            kwargs={'poll_interval': 0.2},
            name='console-http',
            daemon=True,
        )
        self._thread.start()
        return self

    def stop(self):
        """Stop serving and end every stream."""
        self._stopping.set()
        self.broadcaster.close()
        self.httpd.shutdown()
        self.httpd.server_close()
        if self._thread is not None:
            self._thread.join(5.0)


class _Handler(BaseHTTPRequestHandler):
    console = None  # set per server
    server_version = 'airgait-console'
    sys_version = ''

    def log_message(self, fmt, *args):  # noqa: D102 - quiet: the node logs what matters
        pass

    # -- plumbing --------------------------------------------------------------------------

    def _send(self, status, body, content_type='application/json', cache=False):
        data = body if isinstance(body, bytes) else json.dumps(body).encode('utf-8')
        self.send_response(status)
        self.send_header('Content-Type', content_type)
        self.send_header('Content-Length', str(len(data)))
        self.send_header('Cache-Control', 'max-age=60' if cache else 'no-store')
        for key, value in SECURITY_HEADERS.items():
            self.send_header(key, value)
        self.end_headers()
        try:
            self.wfile.write(data)
        except (TimeoutError, BrokenPipeError, ConnectionResetError):
            pass

    def _error(self, status, message):
        self._send(status, {'ok': False, 'message': message})

    def _query(self):
        return parse_qs(urlsplit(self.path).query)

    def _authorized(self):
        given = self.headers.get('X-Airgait-Token')
        if given is None:
            given = (self._query().get('token') or [None])[0]
        return token_ok(given, self.console.token)

    # -- GET -------------------------------------------------------------------------------

    def do_GET(self):  # noqa: N802 - http.server's name
        path = urlsplit(self.path).path
        if path in ('/', '/index.html'):
            return self._static('index.html')
        if path.startswith('/static/'):
            return self._static(path[len('/static/') :])
        if not path.startswith('/api/'):
            return self._error(HTTPStatus.NOT_FOUND, 'no such page')
        if not host_ok(self.headers.get('Host'), self.console.host):
            return self._error(HTTPStatus.FORBIDDEN, 'request for another host name refused')
        if not self._authorized():
            return self._error(HTTPStatus.UNAUTHORIZED, 'missing or wrong token')
        backend = self.console.backend
        if path == '/api/stream':
            return self._stream()
        if path == '/api/state':
            return self._send(HTTPStatus.OK, backend.snapshot())
        if path == '/api/trials':
            return self._send(HTTPStatus.OK, {'ok': True, 'trials': backend.trials()})
        parts = path.split('/')
        if len(parts) == 5 and parts[2] == 'trials' and parts[4] == 'excursion.png':
            file = backend.trial_file(parts[3], 'excursion.png')
            if file is None:
                return self._error(HTTPStatus.NOT_FOUND, 'no such figure')
            with open(file, 'rb') as handle:
                return self._send(HTTPStatus.OK, handle.read(), 'image/png')
        return self._error(HTTPStatus.NOT_FOUND, 'no such endpoint')

    def _static(self, name):
        if '/' in name or name.startswith('.') or not name:
            return self._error(HTTPStatus.NOT_FOUND, 'no such file')
        path = os.path.join(self.console.web_dir, name)
        if not os.path.isfile(path):
            return self._error(HTTPStatus.NOT_FOUND, 'no such file')
        kind = mimetypes.guess_type(name)[0] or 'application/octet-stream'
        if kind.startswith('text/') or kind.endswith('javascript'):
            kind += '; charset=utf-8'
        with open(path, 'rb') as handle:
            self._send(HTTPStatus.OK, handle.read(), kind)

    def _stream(self):
        console = self.console
        queue = console.broadcaster.subscribe()
        if queue is None:
            return self._error(
                HTTPStatus.SERVICE_UNAVAILABLE,
                f'{console.broadcaster.max_clients} live streams are open '
                'already; close a console page',
            )
        try:
            self.connection.settimeout(STREAM_WRITE_TIMEOUT_S)
            self.connection.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, STREAM_SNDBUF)
            self.send_response(HTTPStatus.OK)
            self.send_header('Content-Type', 'text/event-stream')
            self.send_header('Cache-Control', 'no-store')
            for key, value in SECURITY_HEADERS.items():
                self.send_header(key, value)
            self.end_headers()
            first = json.dumps(console.backend.snapshot())
            self.wfile.write(f'data: {first}\n\n'.encode())
            self.wfile.flush()
            while not console._stopping.is_set():
                frame = queue.get(KEEPALIVE_S)
                chunk = b': keep-alive\n\n' if frame is None else (f'data: {frame}\n\n'.encode())
                self.wfile.write(chunk)
                self.wfile.flush()
        except (TimeoutError, BrokenPipeError, ConnectionResetError, OSError):
            pass  # the page went away or stopped reading: drop it, nothing else changes
        finally:
            console.broadcaster.unsubscribe(queue)
            self.close_connection = True

    # -- POST ------------------------------------------------------------------------------

    def do_POST(self):  # noqa: N802 - http.server's name
        path = urlsplit(self.path).path
        if not host_ok(self.headers.get('Host'), self.console.host):
            return self._error(HTTPStatus.FORBIDDEN, 'request for another host name refused')
        if not self._authorized():
            return self._error(HTTPStatus.UNAUTHORIZED, 'missing or wrong token')
        if not origin_ok(self.headers.get('Origin'), self.headers.get('Host')):
            return self._error(HTTPStatus.FORBIDDEN, 'request from another site refused')
        body = self._body()
        if body is None:
            return None
        backend = self.console.backend
        if path == '/api/estop':
            # First, before anything else that could fail or wait; never rate limited.
            return self._send(*backend.estop())
        if not self.console.limiter.allow():
            return self._error(
                HTTPStatus.TOO_MANY_REQUESTS, 'too many requests: wait a moment and try again'
            )
        if path == '/api/reset':
            if body.get('confirm') != 'reset':
                return self._error(
                    HTTPStatus.BAD_REQUEST, 'reset needs the confirmation {"confirm": "reset"}'
                )
            return self._send(*backend.reset_estop())
        if path == '/api/walk':
            walking = body.get('walking')
            if not isinstance(walking, bool):
                return self._error(HTTPStatus.BAD_REQUEST, 'walking: expected true or false')
            return self._send(*backend.set_walking(walking))
        if path == '/api/param':
            node, name = body.get('node'), body.get('name')
            if not isinstance(node, str) or not isinstance(name, str) or 'value' not in body:
                return self._error(HTTPStatus.BAD_REQUEST, 'expected node, name and value')
            return self._send(*backend.set_parameter(node, name, body['value']))
        if path == '/api/record/start':
            return self._send(*backend.start_recording(body.get('name'), body.get('notes')))
        if path == '/api/record/stop':
            return self._send(*backend.stop_recording())
        return self._error(HTTPStatus.NOT_FOUND, 'no such endpoint')

    def _body(self):
        """The JSON object of the request (``{}`` if empty), or None after an error reply."""
        try:
            length = int(self.headers.get('Content-Length') or 0)
        except ValueError:
            length = -1
        if length < 0 or length > MAX_BODY:
            self._error(HTTPStatus.BAD_REQUEST, f'body: 0-{MAX_BODY} bytes expected')
            return None
        if length and 'application/json' not in (self.headers.get('Content-Type') or ''):
            # A form post from another site cannot set this type without a preflight.
            self._error(HTTPStatus.UNSUPPORTED_MEDIA_TYPE, 'Content-Type: application/json')
            return None
        raw = self.rfile.read(length) if length else b''
        try:
            body = json.loads(raw.decode('utf-8')) if raw else {}
        except (ValueError, UnicodeDecodeError):
            self._error(HTTPStatus.BAD_REQUEST, 'body: not valid JSON')
            return None
        if not isinstance(body, dict):
            self._error(HTTPStatus.BAD_REQUEST, 'body: expected a JSON object')
            return None
        return body
