"""The compiled live path: a byte-stream source (a serial port, a pty, TCP) read, decoded and
tracked in Rust, so that Python wakes once per batch of estimates.

``_core.LiveReader`` (rust/live/, seam rust/py/live.rs) runs a reader thread on the source's
file descriptor: one ``poll`` and one ``read`` per wake-up, the bytes appended to the capture
log at once (before decoding: a lagging consumer, a signal or a kill cannot cost the log a
frame), the frames decoded into a bounded queue whose oldest captures are dropped and counted
when the consumer falls behind. The consumer's ``take`` waits for captures, runs them through
their device's tracker and writes the sinks the core can write itself (the track CSV and UDP
datagrams, byte for byte as the Python sinks write them) with the GIL released. When every
sink is compiled, ``take`` may gather estimates for a moment (``gather_s``) before it returns:
each estimate has left its sinks as soon as it was made, and Python wakes a few times a second
(status, counters) instead of once per frame. The source object keeps what only it knows: how
to open the link (pyserial's port settings, a TCP connection), the backoff of its reconnects.

Used by :class:`~uwbphase.live.loop.LiveSession` when the source has a pollable descriptor
(:meth:`~uwbphase.sources.base.StreamSource.fileno`) and the core has the reader (POSIX);
otherwise the Python source thread of :mod:`.loop` does the same work.
"""

from __future__ import annotations

import os
from typing import Any

from .. import _core


def available(source: Any) -> bool:
    """Whether ``source`` can be read by the compiled reader."""
    fileno = getattr(source, "fileno", None)
    return hasattr(_core, "LiveReader") and callable(fileno) and fileno() is not None


class CompiledReader:
    """The reader thread on ``source``'s descriptor and the trackers (copies of ``ranger``).

    ``recorder``: the capture log (a ``_SafeRecorder``), which the reader thread then writes:
    every byte as it is read, the reconnects' marks in order with them. ``take`` gives the
    estimates' tuples (:class:`LiveEstimate`'s fields) and, when the core's ``keep_cir``, the
    captures' (:class:`~uwbphase.sources.Capture`'s)."""

    def __init__(self, source: Any, ranger: Any, queue_size: int, recorder: Any = None) -> None:
        self.source = source
        self.recorder = recorder
        self.core = _core.LiveReader(
            ranger._core,
            ranger.stages,
            queue_size=max(1, int(queue_size)),
            keep_bytes=False,
            keep_cir=False,
        )
        if recorder is not None:
            # the reader thread appends every byte to the log as it reads it, before anything
            # else: a lagging consumer, a signal or a kill cannot cost the log a frame
            self.core.record_to(*recorder.writer.hand_over())
            source.record = _LogInCore(self.core)
        self.core.attach(source.fileno())
        self.connected = True
        self.stopped = False
        self._bound: set[int] = set()  # (indices in the SinkSet looked at)
        self._slots: list[int] = []  # the core's sink k is the SinkSet's _slots[k]

    @property
    def done(self) -> bool:
        """No more reading: stopped, or the link is down for good (the source's backoff gave
        up). What was read may still wait to be taken."""
        return self.stopped or (not self.connected and bool(self.source.ended))

    def bind(self, sinks: Any) -> None:
        """Hands the sinks of ``sinks`` (a :class:`~.sinks.SinkSet`) that the core can write
        itself (:meth:`~.sinks.Sink.native`: the track CSV, UDP) to the core; the sinks added
        since the last call (the CLI adds its sinks after the start)."""
        if len(self._bound) == len(sinks.sinks):
            return
        for k, sink in enumerate(sinks.sinks):
            if k in sinks.native or k in self._bound:
                continue
            self._bound.add(k)
            spec = sink.native()
            if spec is not None:
                kind, fd, columns = spec
                self._slots.append(k)
                self.core.add_sink(kind, fd, list(columns))
                sinks.set_native(k)

    def sink_failures(self) -> list[tuple[int, OSError]]:
        """(index in the SinkSet, error) of each compiled sink's failures since the last call."""
        return [
            (self._slots[slot], OSError(errno, os.strerror(errno)))
            for slot, errno in self.core.sink_errors()
        ]

    def take(
        self, timeout_s: float, gather_s: float = 0.0
    ) -> tuple[list[tuple], list[tuple] | None, list[float] | None]:
        """(estimates, captures or None, the time each estimate left the compiled sinks or
        None) of what arrived within ``timeout_s``, and ``gather_s`` after the first."""
        if not self.connected and not self.stopped:
            if not self.source.reconnect(timeout_s):
                return [], None, None
            self.core.attach(self.source.fileno())
            self.connected = True
        estimates, captures, events, _, link, sent = self.core.take(timeout_s, gather_s)
        if self.recorder is not None and not self.recorder.failed:
            errno = self.core.record_error
            if errno is not None:
                self.recorder.fail(OSError(errno, os.strerror(errno)))
        if events:
            self.source.decoder.events(events)  # (hello, status: the source's devices, notices)
        if link == "lost" and self.connected:
            # (lost: this batch held the link's last captures; the source counts the
            # disconnect, closes its side and reopens with its backoff)
            self.connected = False
            self.source.link_lost()
        return estimates, captures, sent

    def counters(self) -> dict[str, int]:
        """The decoder's counters and the source's own (reconnects, disconnects)."""
        return {**self.core.counters(), **self.source.stats}

    def stop(self) -> None:
        """Stops the reader thread; what it queued is still taken by :meth:`take`."""
        self.stopped = True
        self.core.stop()

    def release(self) -> None:
        """Closes the core's descriptors of the compiled sinks and the log (before they close)."""
        self.core.close_sinks()
        self.core.stop_recording()


class _LogInCore:
    """The source's ``record`` while the core writes the capture log: a reconnect's mark is
    written there too, in order with the bytes."""

    def __init__(self, core: Any) -> None:
        self.core = core

    def mark(self) -> None:
        self.core.mark_log()

    def write(self, data: bytes) -> None:
        raise RuntimeError("the compiled reader writes this capture log")
