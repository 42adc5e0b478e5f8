"""The one interface every source has: an iterator of :class:`Capture` plus fault counters.

A consumer (``uwbphase live``, a test, a converter) does not care where captures come from::

    with open_source("serial:/dev/ttyACM0", record="run.uwbcap") as src:
        for capture in src:          # blocks until the next capture; ends with the source
            ...
        src.counters                 # faults by kind, reconnects, ...

or, when it has other work to do, ``src.read(timeout_s)`` returns whatever arrived within the
timeout (possibly nothing). ``src.devices`` holds what the devices said about themselves and
``src.notices`` the one-line notices for the user (also passed to ``on_notice``).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterator
from typing import Any

from ..io.capture_log import CaptureLogWriter
from .capture import Capture, DeviceInfo, FrameDecoder


class Source(Iterator[Capture]):
    """Base of every source. Subclasses implement :meth:`_poll` and :meth:`_shutdown`."""

    def __init__(
        self,
        name: str,
        *,
        record: CaptureLogWriter | None = None,
        on_notice: Callable[[str], None] | None = None,
    ) -> None:
        self.name = name
        self.record = record
        self.decoder = FrameDecoder(name=name, on_notice=on_notice)
        self.stats: dict[str, int] = {"reconnects": 0, "disconnects": 0}
        self.ended = False
        self._queue: deque[Capture] = deque()
        self._closed = False

    # ------------------------------------------------------------------------------- consumer

    def read(self, timeout_s: float = 0.1) -> list[Capture]:
        """Captures that arrived within ``timeout_s`` (may be empty; empty and :attr:`ended`
        once the source is exhausted)."""
        if self._queue:
            out = list(self._queue)
            self._queue.clear()
            return out
        if self.ended or self._closed:
            self.ended = True
            return []
        return self._poll(timeout_s)

    def __iter__(self) -> Source:
        return self

    def __next__(self) -> Capture:
        while not self._queue:
            if self.ended or self._closed:
                raise StopIteration
            self._queue.extend(self._poll(0.1))
        return self._queue.popleft()

    @property
    def counters(self) -> dict[str, int]:
        """Decoder counters (every fault kind) and the source's own (reconnects ...)."""
        return {**self.decoder.counters(), **self.stats}

    @property
    def devices(self) -> dict[int, DeviceInfo]:
        return self.decoder.devices

    @property
    def notices(self) -> list[str]:
        return self.decoder.notices

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._shutdown()

    def __enter__(self) -> Source:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        # sockets and ports are closed even when the consumer forgot to
        try:
            self.close()
        except Exception:
            pass

    # ---------------------------------------------------------------------------- subclasses

    def _poll(self, timeout_s: float) -> list[Capture]:
        raise NotImplementedError

    def _shutdown(self) -> None:
        pass


class Backoff:
    """Reconnect delays: 0.05 s doubling up to ``max_s``; give up ``give_up_s`` after the first
    failed attempt (None: never). It never sleeps itself: a source waits at most its read
    timeout at a time, so a consumer keeps control while the device is away."""

    def __init__(self, max_s: float = 2.0, give_up_s: float | None = None) -> None:
        self.max_s, self.give_up_s = max_s, give_up_s
        self.reset()

    def reset(self) -> None:
        self.delay_s = 0.05
        self.since: float | None = None
        self.next_at = 0.0

    def remaining_s(self) -> float:
        """Time until the next attempt is due."""
        return max(0.0, self.next_at - time.monotonic())

    def failed(self) -> bool:
        """Records a failed attempt; False when the source should give up."""
        now = time.monotonic()
        if self.since is None:
            self.since = now
        if self.give_up_s is not None and now - self.since >= self.give_up_s:
            return False
        self.next_at = now + self.delay_s
        self.delay_s = min(2 * self.delay_s, self.max_s)
        return True


class StreamSource(Source):
    """A byte stream (serial, TCP) that may go away and come back.

    Subclasses implement ``_connect()`` (raise ``OSError`` on failure), ``_recv(timeout_s)``
    (bytes; ``b""`` when the peer closed; ``None`` on timeout; ``OSError`` when the link broke)
    and ``_disconnect()``. After a break the torn frame is counted, the log marked, and the link
    reopened with :class:`Backoff` until ``reconnect_timeout_s`` (None: forever).
    """

    def __init__(self, name: str, *, reconnect_timeout_s: float | None = None, **kw: Any):
        super().__init__(name, **kw)
        self._backoff = Backoff(give_up_s=reconnect_timeout_s)
        self._connected = False

    def _start(self) -> None:
        """Opens the link for the first time (errors raise: a source that never opened)."""
        self._connect()
        self._connected = True

    def fileno(self) -> int | None:
        """The open link's file descriptor, for a reader that polls and reads it itself (the
        compiled live reader: ``uwbphase.live.compiled``); None when down or not pollable."""
        return None

    def reconnect(self, timeout_s: float) -> bool:
        """While the link is down: waits up to ``timeout_s`` for the next attempt, or makes
        it; True once the link is open (:attr:`ended` once the backoff gave up)."""
        if self._connected:
            return True
        wait_s = self._backoff.remaining_s()
        if wait_s > 0:
            time.sleep(min(wait_s, timeout_s))
            return False
        return self._reconnect()

    def link_lost(self) -> None:
        """A reader of :meth:`fileno` saw the link end: counted, closed, reopened later."""
        if self._connected:
            self._lost()

    def _poll(self, timeout_s: float) -> list[Capture]:
        if not self._connected and not self.reconnect(timeout_s):
            return []
        try:
            data = self._recv(timeout_s)
        except OSError:
            data = b""
        if data is None:
            return []
        if data == b"":
            self._lost()
            return []
        now = time.time()
        if self.record is not None:
            self.record.write(data)
        return self.decoder.feed(data, now)

    def _lost(self) -> None:
        self.stats["disconnects"] += 1
        self._connected = False
        self._disconnect()
        # the torn frame of the broken link is counted; the new link starts in step
        self._queue.extend(self.decoder.finish())

    def _reconnect(self) -> bool:
        """One attempt to reopen the link; the source ends when the backoff gives up."""
        try:
            self._connect()
        except OSError:
            if not self._backoff.failed():
                self.ended = True
            return False
        self._backoff.reset()
        self._connected = True
        self.stats["reconnects"] += 1
        if self.record is not None:
            self.record.mark()
        return True

    def _shutdown(self) -> None:
        if self._connected:
            self._disconnect()
        self._connected = False

    def _connect(self) -> None:
        raise NotImplementedError

    def _recv(self, timeout_s: float) -> bytes | None:
        raise NotImplementedError

    def _disconnect(self) -> None:
        raise NotImplementedError
