"""Fan-out of the live frames to browsers without ever waiting on one (ROS-free).

Each client gets a :class:`DropOldestQueue` of bounded length: :meth:`Broadcaster.publish`
only appends (O(1), never blocks), a client that reads too slowly loses its oldest
frames (counted), and a client that is gone is simply removed.  Nothing a browser does
can hold back the thread that publishes, let alone the ROS callbacks behind it.
"""

import collections
import threading


class DropOldestQueue:
    """A bounded FIFO whose ``put`` drops the oldest item when full; ``get`` waits."""

    def __init__(self, maxlen: int):
        if int(maxlen) < 1:
            raise ValueError(f'maxlen: must be >= 1, got {maxlen!r}')
        self._items = collections.deque(maxlen=int(maxlen))
        self._cond = threading.Condition()
        self.dropped = 0
        self.closed = False

    def put(self, item) -> None:
        """Append ``item``; drop (and count) the oldest one if the queue is full."""
        with self._cond:
            if len(self._items) == self._items.maxlen:
                self.dropped += 1
            self._items.append(item)
            self._cond.notify()

    def get(self, timeout_s: float):
        """The oldest item, or None after ``timeout_s`` (or once closed and empty)."""
        with self._cond:
            if not self._items and not self.closed:
                self._cond.wait(timeout_s)
            return self._items.popleft() if self._items else None

    def close(self) -> None:
        """Wake the reader; it drains what is left and then gets None."""
        with self._cond:
            self.closed = True
            self._cond.notify_all()

    def __len__(self):
        with self._cond:
            return len(self._items)


class Broadcaster:
    """Hands every published frame to each subscribed client's queue.

    Parameters
    ----------
    max_clients : int
        Streams served at once; :meth:`subscribe` returns None beyond it.
    queue_frames : int
        Frames a client may fall behind before its oldest are dropped.
    """

    def __init__(self, max_clients: int = 4, queue_frames: int = 8):
        self.max_clients = int(max_clients)
        self.queue_frames = int(queue_frames)
        self._clients = []
        self._lock = threading.Lock()
        self.published = 0

    def subscribe(self):
        """A new client queue, or None when ``max_clients`` streams are open."""
        with self._lock:
            if len(self._clients) >= self.max_clients:
                return None
            queue = DropOldestQueue(self.queue_frames)
            self._clients.append(queue)
            return queue

    def unsubscribe(self, queue) -> None:
        """Forget a client (its stream ended)."""
        with self._lock:
            if queue in self._clients:
                self._clients.remove(queue)
        queue.close()

    def publish(self, frame) -> None:
        """Offer ``frame`` to every client; never blocks on one."""
        with self._lock:
            clients = list(self._clients)
            self.published += 1
        for queue in clients:
            queue.put(frame)

    @property
    def clients(self) -> int:
        """Streams open now."""
        with self._lock:
            return len(self._clients)

    def dropped(self) -> int:
        """Frames dropped for slow clients, summed over the open streams."""
        with self._lock:
            return sum(q.dropped for q in self._clients)

    def close(self) -> None:
        """End every stream."""
        with self._lock:
            clients, self._clients = self._clients, []
        for queue in clients:
            queue.close()
