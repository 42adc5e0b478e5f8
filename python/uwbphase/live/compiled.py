"""The compiled live path: a byte-stream source (a serial port, a pty, TCP) read, decoded and
tracked in Rust, so that Python wakes once per batch of estimates.

``_core.LiveReader`` (rust/live/, seam rust/py/live.rs) runs a reader thread on the source's
file descriptor: one ``poll`` and one ``read`` per wake-up, the bytes kept for the capture log,
the frames decoded into a bounded queue whose oldest captures are dropped and counted when the
consumer falls behind. The consumer's ``take`` waits for captures and runs them through their
device's tracker with the GIL released. Nothing of this touches the interpreter per frame
except the estimates and the sinks. The source object keeps what only it knows: how to open
the link (pyserial's port settings, a TCP connection), the backoff of its reconnects and the
capture log's marks.

Used by :class:`~uwbphase.live.loop.LiveSession` when the source has a pollable descriptor
(:meth:`~uwbphase.sources.base.StreamSource.fileno`) and the core has the reader (POSIX);
otherwise the Python source thread of :mod:`.loop` does the same work.
"""

from __future__ import annotations

from typing import Any

from .. import _core


def available(source: Any) -> bool:
    """Whether ``source`` can be read by the compiled reader."""
    fileno = getattr(source, "fileno", None)
    return hasattr(_core, "LiveReader") and callable(fileno) and fileno() is not None


class CompiledReader:
    """The reader thread on ``source``'s descriptor and the trackers (copies of ``ranger``).

    ``recorder``: the capture log (``write``), which gets every byte read, in order, before
    the reconnect's mark. ``take`` gives the estimates' tuples (:class:`LiveEstimate`'s fields)
    and, when :attr:`keep_cir`, the captures' (:class:`~uwbphase.sources.Capture`'s)."""

    def __init__(self, source: Any, ranger: Any, queue_size: int, recorder: Any = None) -> None:
        self.source = source
        self.recorder = recorder
        self.core = _core.LiveReader(
            ranger._core,
            ranger.stages,
            queue_size=max(1, int(queue_size)),
            keep_bytes=recorder is not None,
            keep_cir=False,
        )
        self.core.attach(source.fileno())
        self.connected = True
        self.stopped = False

    @property
    def done(self) -> bool:
        """No more reading: stopped, or the link is down for good (the source's backoff gave
        up). What was read may still wait to be taken."""
        return self.stopped or (not self.connected and bool(self.source.ended))

    def take(self, timeout_s: float) -> tuple[list[tuple], list[tuple] | None]:
        """(estimates, captures or None) of what arrived within ``timeout_s``."""
        if not self.connected and not self.stopped:
            if not self.source.reconnect(timeout_s):
                return [], None
            self.core.attach(self.source.fileno())
            self.connected = True
        estimates, captures, events, data, link = self.core.take(timeout_s)
        if data and self.recorder is not None:
            self.recorder.write(data)
        if events:
            self.source.decoder._events(events)  # (hello, status: the source's devices, notices)
        if link == "lost" and self.connected:
            # (lost: this batch held the link's last captures; the source counts the
            # disconnect, closes its side and reopens with its backoff)
            self.connected = False
            self.source.link_lost()
        return estimates, captures

    def counters(self) -> dict[str, int]:
        """The decoder's counters and the source's own (reconnects, disconnects)."""
        return {**self.core.counters(), **self.source.stats}

    def stop(self) -> None:
        """Stops the reader thread; what it queued is still taken by :meth:`take`."""
        self.stopped = True
        self.core.stop()
