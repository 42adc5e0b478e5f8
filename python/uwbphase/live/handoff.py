"""The hand-off between the source thread and the tracker: a bounded FIFO that moves captures
in batches.

The source thread puts everything one read decoded under one lock acquisition (and one
wake-up); the consumer takes everything queued at once. A ``queue.Queue`` costs a lock, a
condition and a wake-up per capture on each side; here it is one per read and one per drain,
which at 125 captures/s is the difference between a few and a fraction of a percent of a core.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Iterable
from typing import Any


class BatchQueue:
    """Bounded FIFO. :meth:`put_many` drops the oldest items beyond ``maxsize`` (and says how
    many), or, ``lossless``, waits for room; :meth:`take_all` waits for items and takes them
    all. :meth:`wake` ends a consumer's wait early (the producer is done)."""

    def __init__(self, maxsize: int) -> None:
        self.maxsize = max(1, int(maxsize))
        self._items: deque[Any] = deque()
        self._cond = threading.Condition(threading.Lock())
        self._woken = False

    def __len__(self) -> int:
        return len(self._items)

    def put_many(
        self,
        items: Iterable[Any],
        lossless: bool = False,
        stopped: Callable[[], bool] = lambda: False,
    ) -> int:
        """Appends ``items``; returns how many of the oldest queued items were dropped to make
        room (always 0 when ``lossless``: then it waits, until ``stopped()``)."""
        items = list(items)
        if not items:
            return 0
        dropped = 0
        with self._cond:
            if lossless:
                for item in items:
                    while len(self._items) >= self.maxsize and not stopped():
                        self._cond.notify_all()  # (full: the consumer must hear of it)
                        self._cond.wait(0.1)
                    self._items.append(item)
            else:
                self._items.extend(items)
                while len(self._items) > self.maxsize:
                    self._items.popleft()
                    dropped += 1
            self._cond.notify_all()
        return dropped

    def take_all(self, timeout_s: float) -> list[Any]:
        """Every queued item, oldest first, waiting up to ``timeout_s`` for the first (empty if
        none came or :meth:`wake` was called)."""
        with self._cond:
            if not self._items and not self._woken and timeout_s > 0:
                self._cond.wait(timeout_s)
            self._woken = False
            out = list(self._items)
            self._items.clear()
            if out:
                self._cond.notify_all()  # (a lossless producer waits for room)
        return out

    def wake(self) -> None:
        """Ends the consumer's current (or next) wait without items."""
        with self._cond:
            self._woken = True
            self._cond.notify_all()
