"""Network sources: a TCP client (byte stream, reconnecting) and a UDP listener (one frame per
datagram)."""

from __future__ import annotations

import errno
import socket
import time
from typing import Any

from ..errors import SourceError
from .base import Source, StreamSource
from .capture import Capture


def _net_error(name: str, exc: OSError) -> SourceError:
    messages = {
        errno.ECONNREFUSED: "connection refused (is the device or emulator listening?)",
        errno.EADDRINUSE: "address already in use",
        errno.EACCES: "permission denied (ports below 1024 need privileges)",
        errno.EADDRNOTAVAIL: "address not available on this host",
    }
    if isinstance(exc, socket.gaierror):
        return SourceError(f"{name}: unknown host")
    if isinstance(exc, TimeoutError):
        return SourceError(f"{name}: connection timed out")
    return SourceError(f"{name}: {messages.get(exc.errno or 0, exc.strerror or str(exc))}")


class TcpSource(StreamSource):
    """``tcp://HOST:PORT``: connects to a device (or ``uwbphase emulate``) that listens."""

    def __init__(self, host: str, port: int, *, name: str | None = None, **kw: Any):
        super().__init__(name or f"tcp://{host}:{port}", **kw)
        self.host, self.port = host, int(port)
        self._sock: socket.socket | None = None
        try:
            self._start()
        except OSError as exc:
            raise _net_error(self.name, exc) from None

    def _connect(self) -> None:
        self._sock = socket.create_connection((self.host, self.port), timeout=2.0)

    def fileno(self) -> int | None:
        return self._sock.fileno() if self._connected and self._sock is not None else None

    def _recv(self, timeout_s: float) -> bytes | None:
        assert self._sock is not None
        self._sock.settimeout(max(timeout_s, 1e-3))
        try:
            return self._sock.recv(1 << 16)
        except TimeoutError:
            return None

    def _disconnect(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            sock.close()


class UdpSource(Source):
    """``udp://[HOST]:PORT``: listens; each datagram is one unencoded frame. The capture log
    stores each datagram COBS-encoded, as on a byte stream."""

    def __init__(self, host: str, port: int, *, name: str | None = None, **kw: Any):
        super().__init__(name or f"udp://{host}:{port}", **kw)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # room for bursts while the consumer is busy (the kernel may cap it lower)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        try:
            self._sock.bind((host or "0.0.0.0", int(port)))
        except OSError as exc:
            self._sock.close()
            raise _net_error(self.name, exc) from None
        self.address = self._sock.getsockname()

    def _poll(self, timeout_s: float) -> list[Capture]:
        out: list[Capture] = []
        self._sock.settimeout(max(timeout_s, 1e-3))
        try:
            data = self._sock.recv(1 << 16)
        except TimeoutError:
            return out
        except OSError:
            self.ended = True
            return out
        # drain whatever else is already waiting without blocking again
        while True:
            now = time.time()
            if self.record is not None:
                self.record.write_frame(data)
            out.extend(self.decoder.feed_datagram(data, now))
            self._sock.settimeout(0.0)
            try:
                data = self._sock.recv(1 << 16)
            except (BlockingIOError, TimeoutError, OSError):
                return out

    def _shutdown(self) -> None:
        self._sock.close()
