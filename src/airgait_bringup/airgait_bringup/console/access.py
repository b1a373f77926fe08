"""Who may use the console: bind address, access token, request origin, rate limits.

ROS-free.  The console drives a patient's orthosis, so it is reachable from this machine
only unless configured otherwise, and then only with a token:

* :func:`check_bind` refuses a non-loopback address without a token of at least
  :data:`MIN_TOKEN_LENGTH` characters;
* :func:`token_ok` compares in constant time;
* :func:`origin_ok` refuses a control request sent by a page of another origin (a web
  page on the internet posting to ``127.0.0.1``);
* :func:`host_ok` refuses a request addressed to another host name (DNS rebinding: a
  site whose name was made to resolve to this machine);
* :class:`RateLimiter` (token bucket) bounds how fast control requests reach the nodes.
"""

import hmac
import ipaddress
import math
import threading
import time
from urllib.parse import urlsplit

from airgait_common.errors import ConfigError

#: Shortest accepted access token (characters).
MIN_TOKEN_LENGTH = 16


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and the loopback addresses (127.0.0.0/8, ::1)."""
    if host == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_bind(host: str, token: str) -> None:
    """Refuse to serve ``host`` without a good enough token unless it is loopback.

    Raises
    ------
    ConfigError
        If ``host`` is empty, or not loopback and ``token`` is shorter than
        :data:`MIN_TOKEN_LENGTH`.
    """
    if not host:
        raise ConfigError('host: empty (use 127.0.0.1, or an address with a token)')
    if is_loopback(host):
        return
    if len(token or '') < MIN_TOKEN_LENGTH:
        raise ConfigError(
            f'host: {host!r} is reachable from other machines; set token to '
            f'a secret of at least {MIN_TOKEN_LENGTH} characters'
        )


def token_ok(given, expected: str) -> bool:
    """Whether a request's token matches (always True when no token is configured)."""
    if not expected:
        return True
    if not isinstance(given, str):
        return False
    return hmac.compare_digest(given.encode('utf-8'), expected.encode('utf-8'))


def origin_ok(origin, host_header) -> bool:
    """Whether a control request comes from the console's own page.

    Browsers send ``Origin`` with every cross-site POST; a request without one (curl, a
    script on this machine) is accepted, one from another scheme/host/port is not.
    """
    if origin is None:
        return True
    if not host_header:
        return False
    parts = urlsplit(origin)
    return parts.scheme in ('http', 'https') and parts.netloc == host_header


def host_ok(host_header, bind_host: str) -> bool:
    """Whether the request's ``Host`` names this server.

    Served on loopback, only loopback names are accepted; served on one address, that
    address too; served on every interface (``0.0.0.0``, ``::``), any name (the token
    then guards it).
    """
    if not host_header:
        return False
    name = urlsplit(f'http://{host_header}').hostname
    if name is None:
        return False
    if bind_host in ('0.0.0.0', '::'):
        return True
    return is_loopback(name) or name == bind_host.strip('[]')


class RateLimiter:
    """Token bucket: ``burst`` requests at once, refilled at ``rate_per_s``.

    Parameters
    ----------
    rate_per_s : float
        Sustained requests per second, > 0.
    burst : int
        Requests allowed at once, >= 1.
    clock : callable, optional
        Monotonic time in s (default ``time.monotonic``).
    """

    def __init__(self, rate_per_s: float, burst: int, clock=time.monotonic):
        if not (math.isfinite(rate_per_s) and rate_per_s > 0.0):
            raise ConfigError(f'rate_per_s: must be > 0, got {rate_per_s!r}')
        if int(burst) < 1:
            raise ConfigError(f'burst: must be >= 1, got {burst!r}')
        self.rate_per_s = float(rate_per_s)
        self.burst = int(burst)
        self._clock = clock
        self._tokens = float(self.burst)
        self._last = clock()
        self.refused = 0
        self._lock = threading.Lock()

    def allow(self) -> bool:
        """Take one token if there is one; count a refusal otherwise."""
        with self._lock:
            now = self._clock()
            self._tokens = min(
                self.burst, self._tokens + max(now - self._last, 0.0) * self.rate_per_s
            )
            self._last = now
            if self._tokens >= 1.0:
                self._tokens -= 1.0
                return True
            self.refused += 1
            return False
