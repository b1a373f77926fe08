"""Live frames fan out without ever waiting on a client (no ROS, no browser)."""

import threading
import time

import pytest

from airgait_bringup.console.stream import Broadcaster, DropOldestQueue


def test_queue_drops_the_oldest_when_full():
    q = DropOldestQueue(3)
    for i in range(5):
        q.put(i)
    assert q.dropped == 2
    assert [q.get(0.0) for _ in range(3)] == [2, 3, 4]
    assert q.get(0.0) is None


@pytest.mark.timing
@pytest.mark.timeout(30)
def test_get_waits_for_a_put_and_times_out():
    q = DropOldestQueue(2)
    t0 = time.monotonic()
    assert q.get(0.05) is None
    assert time.monotonic() - t0 >= 0.045
    threading.Timer(0.05, q.put, args=('x',)).start()
    assert q.get(2.0) == 'x'


@pytest.mark.timing
@pytest.mark.timeout(30)
def test_close_wakes_a_waiting_reader():
    q = DropOldestQueue(2)
    threading.Timer(0.05, q.close).start()
    t0 = time.monotonic()
    assert q.get(5.0) is None
    assert time.monotonic() - t0 < 2.0


def test_bad_length():
    with pytest.raises(ValueError):
        DropOldestQueue(0)


@pytest.mark.timing
@pytest.mark.timeout(30)
def test_publish_never_blocks_on_clients_that_do_not_read():
    b = Broadcaster(max_clients=3, queue_frames=4)
    stalled = [b.subscribe() for _ in range(3)]
    assert b.subscribe() is None  # the fourth stream is refused, not queued
    t0 = time.monotonic()
    for i in range(20000):
        b.publish(i)
    # 20000 publishes to 3 dead clients: O(1) each (tens of ms here), never a wait.
    assert time.monotonic() - t0 < 2.0
    for q in stalled:
        assert len(q) == 4 and q.dropped == 20000 - 4
        assert [q.get(0.0) for _ in range(4)] == [19996, 19997, 19998, 19999]
    assert b.published == 20000


def test_unsubscribe_frees_a_slot_and_ends_the_stream():
    b = Broadcaster(max_clients=1, queue_frames=2)
    q = b.subscribe()
    assert b.subscribe() is None
    b.unsubscribe(q)
    assert q.closed and b.clients == 0
    assert b.subscribe() is not None


def test_a_reading_client_gets_every_frame_in_order():
    b = Broadcaster(max_clients=2, queue_frames=1000)
    q = b.subscribe()
    got = []

    def reader():
        while len(got) < 500:
            item = q.get(1.0)
            if item is None:
                return
            got.append(item)

    thread = threading.Thread(target=reader)
    thread.start()
    for i in range(500):
        b.publish(i)
    thread.join(5.0)
    assert got == list(range(500))
