"""The real-time scheduling block of airgait_common.realtime (no ROS)."""

import os
import threading

import pytest

from airgait_common.realtime import fifo_while, release_realtime


@pytest.mark.parametrize(('round_robin', 'policy'), [(False, 'FIFO'), (True, 'RR')])
def test_every_thread_gets_the_policy_inside_and_its_own_back_after(round_robin, policy):
    expected = getattr(os, f'SCHED_{policy}')
    before = os.sched_getscheduler(0)
    started = threading.Event()
    stop = threading.Event()
    seen = {}

    def worker():
        seen['tid'] = threading.get_native_id()
        started.set()
        stop.wait(5.0)

    other = threading.Thread(target=worker)
    other.start()
    started.wait(5.0)
    try:
        with fifo_while(20, round_robin=round_robin) as done:
            if 'refused by the OS' in done:
                # Where the OS grants no real-time scheduling the block says so and runs on.
                assert done.startswith(f'SCHED_{policy} 20 refused')
                assert os.sched_getscheduler(0) == before
            else:
                assert done == f'SCHED_{policy} priority 20'
                for tid in (0, seen['tid']):
                    assert os.sched_getscheduler(tid) & ~os.SCHED_RESET_ON_FORK == expected
                    assert os.sched_getparam(tid).sched_priority == 20
        assert os.sched_getscheduler(0) == before
        assert os.sched_getscheduler(seen['tid']) == before
    finally:
        stop.set()
        other.join(5.0)


def test_release_returns_every_thread_to_normal_scheduling():
    before = {0: (os.sched_getscheduler(0), os.sched_getparam(0))}
    started = threading.Event()
    stop = threading.Event()
    seen = {}

    def worker():
        seen['tid'] = threading.get_native_id()
        started.set()
        stop.wait(5.0)

    other = threading.Thread(target=worker)
    other.start()
    started.wait(5.0)
    try:
        granted = 0
        for tid in (0, seen['tid']):
            try:
                os.sched_setscheduler(tid, os.SCHED_RR, os.sched_param(20))
                granted += 1
            except PermissionError:
                pass  # no real-time scheduling here: nothing to release
        done = release_realtime()
        assert f'({granted} real-time threads released)' in done
        for tid in (0, seen['tid']):
            assert os.sched_getscheduler(tid) == os.SCHED_OTHER
        # Nothing left to release: a second call changes nothing.
        assert '(0 real-time threads released)' in release_realtime()
    finally:
        stop.set()
        other.join(5.0)
        policy, param = before[0]
        os.sched_setscheduler(0, policy, param)
