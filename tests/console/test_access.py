"""The console's access rules: bind address, token, origin, rate limit (no ROS, no browser)."""

import pytest

from airgait_bringup.console.access import (
    MIN_TOKEN_LENGTH,
    RateLimiter,
    check_bind,
    host_ok,
    is_loopback,
    origin_ok,
    token_ok,
)
from airgait_common.errors import ConfigError


@pytest.mark.parametrize('host', ['127.0.0.1', '127.3.2.1', '::1', 'localhost'])
def test_loopback_needs_no_token(host):
    assert is_loopback(host)
    check_bind(host, '')


@pytest.mark.parametrize('host', ['0.0.0.0', '192.168.1.20', '::', 'orthosis-pc'])
def test_any_other_address_needs_a_long_token(host):
    assert not is_loopback(host)
    with pytest.raises(ConfigError, match='token'):
        check_bind(host, '')
    with pytest.raises(ConfigError, match='token'):
        check_bind(host, 'x' * (MIN_TOKEN_LENGTH - 1))
    check_bind(host, 'x' * MIN_TOKEN_LENGTH)


def test_empty_host_is_refused():
    with pytest.raises(ConfigError, match='host'):
        check_bind('', 'x' * 32)


def test_token_check():
    secret = 's3cret-token-0123456789'
    assert token_ok(secret, secret)
    assert not token_ok(secret[:-1], secret)
    assert not token_ok(secret + 'x', secret)
    assert not token_ok('', secret)
    assert not token_ok(None, secret)
    assert not token_ok(['s3cret'], secret)
    assert token_ok(None, '')  # no token configured (loopback only)


def test_origin_check():
    assert origin_ok(None, '127.0.0.1:8080')  # curl, a local script
    assert origin_ok('http://127.0.0.1:8080', '127.0.0.1:8080')
    assert not origin_ok('http://127.0.0.1:9999', '127.0.0.1:8080')
    assert not origin_ok('https://evil.example', '127.0.0.1:8080')
    assert not origin_ok('null', '127.0.0.1:8080')
    assert not origin_ok('http://127.0.0.1:8080', None)


def test_host_check_against_dns_rebinding():
    assert host_ok('127.0.0.1:8080', '127.0.0.1')
    assert host_ok('localhost:8080', '127.0.0.1')
    assert host_ok('[::1]:8080', '127.0.0.1')
    assert not host_ok('evil.example:8080', '127.0.0.1')  # a name made to resolve here
    assert not host_ok('', '127.0.0.1') and not host_ok(None, '127.0.0.1')
    assert host_ok('192.168.1.20:8080', '192.168.1.20')
    assert not host_ok('evil.example', '192.168.1.20')
    assert host_ok('orthosis-pc:8080', '0.0.0.0')  # all interfaces: token guards


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_rate_limiter_burst_then_sustained_rate():
    clock = FakeClock()
    limiter = RateLimiter(rate_per_s=2.0, burst=3, clock=clock)
    assert [limiter.allow() for _ in range(5)] == [True, True, True, False, False]
    assert limiter.refused == 2
    clock.t += 0.49  # 0.98 tokens: still none
    assert not limiter.allow()
    clock.t += 0.02  # 1.02 tokens
    assert limiter.allow()
    assert not limiter.allow()
    # A long pause refills to the burst, never beyond it.
    clock.t += 1000.0
    assert sum(limiter.allow() for _ in range(10)) == 3
    # Over 10 s at 2/s, requests every 0.1 s: 20 tokens are credited from the empty
    # bucket (the last may fall short by a rounding error of the 0.2-token steps).
    passed = 0
    for _ in range(100):
        clock.t += 0.1
        passed += limiter.allow()
    assert passed in (19, 20)


def test_rate_limiter_ignores_a_clock_that_steps_back():
    clock = FakeClock()
    limiter = RateLimiter(rate_per_s=1.0, burst=1, clock=clock)
    assert limiter.allow()
    clock.t -= 50.0
    assert not limiter.allow()


@pytest.mark.parametrize(('rate', 'burst'), [(0.0, 1), (-1.0, 1), (float('nan'), 1), (1.0, 0)])
def test_rate_limiter_rejects_bad_settings(rate, burst):
    with pytest.raises(ConfigError):
        RateLimiter(rate, burst)
