"""What a node does once at start so its loop is not held back by what it can control.

Measured on the development VM (`airgait stalls`): the loop's rare long delays come
from the scheduler (other processes on two shared cores), not from Python's garbage
collector, whose pauses in these nodes stay under a millisecond; a collection still
walks every object the start-up made (the model, the plans, rclpy), so that heap is
frozen out of it (``gc.freeze``).  Against the scheduler the node asks for ``SCHED_FIFO``
at ``realtime_priority`` for every thread of the process (the executor, DDS's receive
threads; threads made later, e.g. hw_bridge's I/O thread, inherit it), and optionally a
CPU set.  Where the OS refuses (no ``CAP_SYS_NICE``, ``ulimit -r`` 0, a container without
the capability) the node says so in one log line and runs on the normal scheduler: it
is a best effort, never a reason not to start.
"""

import contextlib
import gc
import os
from dataclasses import dataclass


@dataclass(frozen=True)
class RealtimeSettings:
    """How a node asks to be scheduled.

    ``priority``: SCHED_FIFO priority 1-98, 0 = normal scheduling; ``cpus``: CPU ids the
    process may run on, empty = any.
    """

    priority: int = 0
    cpus: tuple = ()


def settings_from(values):
    """RealtimeSettings from a node's parameter values; ValueError on a bad CPU list."""
    text = values.get('cpu_affinity', '').strip()
    try:
        cpus = tuple(sorted({int(c) for c in text.split(',') if c.strip()}))
    except ValueError:
        raise ValueError(f'cpu_affinity: expected CPU ids like "0,1", got {text!r}') from None
    if any(c < 0 for c in cpus):
        raise ValueError(f'cpu_affinity: CPU ids are >= 0, got {text!r}')
    return RealtimeSettings(int(values.get('realtime_priority', 0)), cpus)


def _threads():
    try:
        return [int(t) for t in os.listdir('/proc/self/task')]
    except OSError:
        return [0]


def apply_realtime(settings):
    """Freeze the start-up heap, then ask for the scheduling; return what was done.

    The returned line names what the OS granted and what it refused (and why), for the
    node's log.
    """
    gc.collect()
    gc.freeze()
    done = ['start-up heap frozen out of gc']
    if settings.cpus:
        try:
            os.sched_setaffinity(0, settings.cpus)
            for tid in _threads():
                os.sched_setaffinity(tid, settings.cpus)
            done.append(f'CPUs {",".join(map(str, settings.cpus))}')
        except (OSError, ValueError) as exc:
            done.append(f'CPU affinity {settings.cpus} refused ({exc}): any CPU')
    if settings.priority > 0:
        try:
            param = os.sched_param(settings.priority)
            for tid in _threads():
                os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            done.append(f'SCHED_FIFO priority {settings.priority}')
        except (OSError, AttributeError) as exc:
            reason = getattr(exc, 'strerror', None) or str(exc)
            done.append(
                f'SCHED_FIFO {settings.priority} refused by the OS ({reason}): normal '
                'scheduling (grant CAP_SYS_NICE or an rtprio limit)'
            )
    else:
        done.append('normal scheduling (realtime_priority 0)')
    return ', '.join(done)


def release_realtime():
    """Every thread of this process back to normal scheduling; return what was done.

    For a node's way out, once it has done what must still run at its priority (the
    bridge's vent): the middleware's teardown then runs on the normal scheduler.  A
    thread that spins at a real-time priority while it waits for another (seen: a Fast
    DDS thread at SCHED_FIFO 40 in a test process, 35 minutes) keeps that other thread
    off the core, and the process does not end; on the normal scheduler every thread gets
    its share.  Threads that end meanwhile are skipped.
    """
    released = 0
    for tid in _threads():
        try:
            if os.sched_getscheduler(tid) not in (os.SCHED_OTHER, os.SCHED_BATCH, os.SCHED_IDLE):
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
                released += 1
        except OSError:  # a thread that ended meanwhile
            pass
    return f'normal scheduling ({released} real-time threads released)'


@contextlib.contextmanager
def fifo_while(priority, round_robin=False):
    """SCHED_FIFO at ``priority`` for every thread of this process inside the block.

    For a tool that must keep up with the graph for a while (a recorder) and then return
    to ordinary work: threads started inside inherit it, and every thread that was there
    at the start gets its previous policy back at the end; processes started inside do
    not (``SCHED_RESET_ON_FORK``).  Best effort as :func:`apply_realtime`: yields the log
    line saying what the OS granted.  With ``round_robin``, SCHED_RR at that priority:
    threads of equal priority then share a core by time slices, so one that spins (a
    middleware thread waiting on another) cannot hold the core for good.
    """
    before = {}
    policy, name = (os.SCHED_RR, 'SCHED_RR') if round_robin else (os.SCHED_FIFO, 'SCHED_FIFO')
    try:
        param = os.sched_param(int(priority))
        for tid in _threads():
            before[tid] = (os.sched_getscheduler(tid), os.sched_getparam(tid))
            os.sched_setscheduler(tid, policy | os.SCHED_RESET_ON_FORK, param)
        done = f'{name} priority {priority}'
    except (OSError, AttributeError) as exc:
        reason = getattr(exc, 'strerror', None) or str(exc)
        done = f'{name} {priority} refused by the OS ({reason}): normal scheduling'
    try:
        yield done
    finally:
        for tid in _threads():
            policy, param = before.get(tid, (os.SCHED_OTHER, os.sched_param(0)))
            try:
                os.sched_setscheduler(tid, policy, param)
            except OSError:  # a thread that ended meanwhile
                pass
