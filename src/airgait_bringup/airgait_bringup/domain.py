"""A ROS domain id of one's own: held with an fcntl lock so concurrent runs never share one.

Graphs started by tests and benchmarks on one machine must not see each other: two
``make test`` runs on the same domain would mix their nodes' topics.  ROS documents
domain ids 0-101 as safe on Linux (higher ids collide with the ephemeral port range), and
0 is everyone's default, so ids are drawn from 1-101.  A run holds an exclusive
``fcntl.flock`` on ``<lock_dir>/airgait-ros-domain-<id>.lock`` for as long as it lives;
the kernel drops the lock when the process ends, however it ends, so a crashed run never
leaves an id taken.

A graph the tools start (:func:`claim_graph_domain`) runs on the shell's ``ROS_DOMAIN_ID``
(0 without one), where the user's ``ros2 topic echo`` looks, and holds the same lock: a
second graph on that domain (two demos in two terminals would drive one simulated leg
from two controllers) is refused before any node starts.
"""

import fcntl
import os
import tempfile
from typing import NamedTuple

from airgait_common.errors import ConfigError

FIRST_ID = 1
LAST_ID = 101
LOCK_NAME = 'airgait-ros-domain-{}.lock'
# Ids this process holds already (a second flock on the same file from the same process
# would be refused: the lock belongs to the open file, not to the process).
_HELD: dict = {}


class DomainClaim(NamedTuple):
    """A claimed domain id; keep ``handle`` open for as long as the id is in use."""

    domain_id: int
    handle: object
    explicit: bool


class DomainBusyError(RuntimeError):
    """Every domain id in range is held by another run (or an explicit one is)."""


def _lock_path(domain_id: int, lock_dir: str) -> str:
    return os.path.join(lock_dir, LOCK_NAME.format(domain_id))


def _try_lock(domain_id: int, lock_dir: str):
    path = _lock_path(domain_id, lock_dir)
    if path in _HELD and not _HELD[path].closed:
        return _HELD[path]
    handle = open(_lock_path(domain_id, lock_dir), 'a+', encoding='ascii')  # noqa: SIM115
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        return None
    handle.seek(0)
    handle.truncate()
    handle.write(f'{os.getpid()}\n')
    handle.flush()
    _HELD[path] = handle
    return handle


def holder(domain_id: int, lock_dir: str | None = None) -> str:
    """The pid written by the run holding ``domain_id`` ('' if unknown)."""
    try:
        with open(
            _lock_path(domain_id, lock_dir or tempfile.gettempdir()), encoding='ascii'
        ) as handle:
            return handle.read().strip()
    except OSError:
        return ''


def claim_domain_id(environ=None, lock_dir: str | None = None) -> DomainClaim:
    """Claim a domain id for this process.

    An explicit ``ROS_DOMAIN_ID`` in ``environ`` is honoured (and locked, so a second run
    on it is refused rather than mixed in); otherwise the first free id in 1-101 is taken,
    starting from one derived from the pid so concurrent runs rarely probe the same id.

    Raises
    ------
    DomainBusyError
        The explicit id is held by another run, or no id in 1-101 is free.
    ValueError
        The explicit ``ROS_DOMAIN_ID`` is not an integer in 0-232.
    """
    environ = os.environ if environ is None else environ
    lock_dir = lock_dir or tempfile.gettempdir()
    explicit = environ.get('ROS_DOMAIN_ID', '').strip()
    if explicit:
        try:
            domain_id = int(explicit)
        except ValueError:
            raise ValueError(f'ROS_DOMAIN_ID={explicit!r} is not an integer') from None
        if not 0 <= domain_id <= 232:
            raise ValueError(f'ROS_DOMAIN_ID={domain_id} is outside 0-232')
        handle = _try_lock(domain_id, lock_dir)
        if handle is None:
            raise DomainBusyError(
                f'ROS_DOMAIN_ID={domain_id} is in use by another run (pid '
                f'{holder(domain_id, lock_dir) or "?"}): unset it to get a free one'
            )
        return DomainClaim(domain_id, handle, True)
    span = LAST_ID - FIRST_ID + 1
    start = os.getpid() % span
    for k in range(span):
        domain_id = FIRST_ID + (start + k) % span
        handle = _try_lock(domain_id, lock_dir)
        if handle is not None:
            return DomainClaim(domain_id, handle, False)
    raise DomainBusyError(f'every ROS domain id {FIRST_ID}-{LAST_ID} is held by another run')


def _ancestors() -> list[int]:
    """Pids of this process's ancestors, parent first (Linux ``/proc``; none elsewhere)."""
    pids, pid = [], os.getppid()
    while pid > 1 and pid not in pids:
        pids.append(pid)
        try:
            with open(f'/proc/{pid}/stat', encoding='ascii', errors='replace') as handle:
                pid = int(handle.read().rsplit(')', 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            break
    return pids


def claim_graph_domain(environ=None, lock_dir: str | None = None) -> DomainClaim:
    """Claim the domain a graph started from this process runs on.

    That is ``ROS_DOMAIN_ID`` of ``environ`` (the graph's environment), or ROS's default 0
    without one.  A run that holds it already and is this process or one of its
    ancestors (a test run, a bench that started this tool) shares it: the claim then has
    no handle of its own.

    Raises
    ------
    DomainBusyError
        Another run holds the domain (another graph is running on it).
    ConfigError
        ``ROS_DOMAIN_ID`` is not an integer in 0-232.
    """
    environ = os.environ if environ is None else environ
    lock_dir = lock_dir or tempfile.gettempdir()
    wanted = environ.get('ROS_DOMAIN_ID', '').strip() or '0'
    try:
        return claim_domain_id({'ROS_DOMAIN_ID': wanted}, lock_dir)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    except DomainBusyError:
        domain_id = int(wanted)
        pid = holder(domain_id, lock_dir)
        if pid.isdigit() and int(pid) in _ancestors():
            return DomainClaim(domain_id, None, True)
        raise DomainBusyError(
            f'ROS_DOMAIN_ID={domain_id} is in use by another AIRGAIT graph (pid {pid or "?"}):'
            ' stop it, or give this one a free domain (ROS_DOMAIN_ID=1 to 101)'
        ) from None
