"""The hand-off between the source thread and the tracker: a bounded FIFO that moves captures
in batches.

The source thread puts everything one read decoded as one batch; the consumer waits for the
first batch and takes every batch queued. Underneath is ``queue.SimpleQueue`` (C: one lock, the
wait inside C), not ``queue.Queue`` or a ``threading.Condition`` (Python code and a new lock per
wait): at 125 captures/s that difference alone is ~0.7 % of a core on the 2-core machine of the
README (two threads waking per frame cost 1.2 % with SimpleQueue, 1.9 % with a Condition).
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Iterable
from typing import Any


class BatchQueue:
    """Bounded FIFO of items, moved in batches. :meth:`put_many` drops the oldest batches while
    more than ``maxsize`` items are queued (and says how many items), or, ``lossless``, waits
    for room; :meth:`take_all` waits for items and takes them all; :meth:`wake` ends a wait.

    One producer thread and one consumer thread. Each counter is written by one thread only,
    so that no lock is needed for them."""

    def __init__(self, maxsize: int) -> None:
        self.maxsize = max(1, int(maxsize))
        self._q: queue.SimpleQueue[list[Any]] = queue.SimpleQueue()
        self._put_n = 0  # (producer)
        self._dropped_n = 0  # (producer)
        self._taken_n = 0  # (consumer)
        self._room = threading.Event()
        self._room_wanted = False

    def __len__(self) -> int:
        """Items queued now."""
        return max(0, self._put_n - self._taken_n - self._dropped_n)

    def put_many(
        self,
        items: Iterable[Any],
        lossless: bool = False,
        stopped: Callable[[], bool] = lambda: False,
    ) -> int:
        """Queues ``items`` as one batch; returns how many queued items were dropped to make
        room (always 0 when ``lossless``: then it waits, until ``stopped()``)."""
        batch = list(items)
        if not batch:
            return 0
        dropped = 0
        if lossless:
            self._wait_room(stopped)
        elif len(batch) > self.maxsize:  # (a backlog read at once: its newest items stay)
            dropped, batch = len(batch) - self.maxsize, batch[-self.maxsize :]  # (never queued)
        self._put_n += len(batch)
        self._q.put(batch)
        while not lossless and len(self) > self.maxsize:
            try:
                oldest = self._q.get_nowait()
            except queue.Empty:
                break  # (the consumer took it meanwhile)
            if oldest is batch:  # (the consumer took the others, and is counting them)
                self._q.put(batch)
                break
            self._dropped_n += len(oldest)
            dropped += len(oldest)
        return dropped

    def _wait_room(self, stopped: Callable[[], bool]) -> None:
        while len(self) >= self.maxsize and not stopped():
            # (cleared before the check, so that a take in between is not missed)
            self._room_wanted = True
            self._room.clear()
            if len(self) >= self.maxsize:
                self._room.wait(0.1)
        self._room_wanted = False

    def take_all(self, timeout_s: float) -> list[Any]:
        """Every queued item, oldest first, waiting up to ``timeout_s`` for the first batch
        (empty if none came or :meth:`wake` was called)."""
        try:
            out = self._q.get(timeout=timeout_s) if timeout_s > 0 else self._q.get_nowait()
        except queue.Empty:
            return []
        try:
            while not self._q.empty():
                out.extend(self._q.get_nowait())
        except queue.Empty:
            pass  # (the producer dropped the batch meanwhile)
        self._taken_n += len(out)
        if self._room_wanted:
            self._room.set()
        return out

    def wake(self) -> None:
        """Ends the consumer's current (or next) wait without items."""
        self._q.put([])
