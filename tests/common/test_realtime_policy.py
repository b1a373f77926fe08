"""The real-time scheduling block of airgait_common.realtime (no ROS)."""

import contextlib
import os
import threading

import pytest

from airgait_common.realtime import fifo_while, release_realtime


@contextlib.contextmanager
def other_thread():
    """A second thread of this process for the block; yields its native id."""
    started = threading.Event()
    stop = threading.Event()
    seen = {}

    def worker():
        seen['tid'] = threading.get_native_id()
        started.set()
        stop.wait(5.0)

    thread = threading.Thread(target=worker)
    thread.start()
    started.wait(5.0)
    try:
        yield seen['tid']
    finally:
        stop.set()
        thread.join(5.0)


@pytest.mark.parametrize(('round_robin', 'policy'), [(False, 'FIFO'), (True, 'RR')])
def test_every_thread_gets_the_policy_inside_and_its_own_back_after(round_robin, policy):
    expected = getattr(os, f'SCHED_{policy}')
    before = os.sched_getscheduler(0)
    with other_thread() as tid_other:
        with fifo_while(20, round_robin=round_robin) as done:
            if 'refused by the OS' in done:
                # Where the OS grants no real-time scheduling the block says so and runs on.
                assert done.startswith(f'SCHED_{policy} 20 refused')
                assert os.sched_getscheduler(0) == before
            else:
                assert done == f'SCHED_{policy} priority 20'
                for tid in (0, tid_other):
                    assert os.sched_getscheduler(tid) & ~os.SCHED_RESET_ON_FORK == expected
                    assert os.sched_getparam(tid).sched_priority == 20
        assert os.sched_getscheduler(0) == before
        assert os.sched_getscheduler(tid_other) == before


def test_release_returns_every_thread_to_normal_scheduling():
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        with other_thread() as tid_other:
            granted = 0
            for tid in (0, tid_other):
                try:
                    os.sched_setscheduler(tid, os.SCHED_RR, os.sched_param(20))
                    granted += 1
                except PermissionError:
                    pass  # no real-time scheduling here: nothing to release
            done = release_realtime()
            assert f'({granted} real-time threads released)' in done
            for tid in (0, tid_other):
                assert os.sched_getscheduler(tid) == os.SCHED_OTHER
            # Nothing left to release: a second call changes nothing.
            assert '(0 real-time threads released)' in release_realtime()
    finally:
        os.sched_setscheduler(0, policy, param)
