"""Serial port source (UART or USB CDC) through pyserial, reopened with backoff when the device
disappears and comes back (a replugged USB cable).

pyserial opens and configures the port (baud rate, raw mode, exclusive access); on POSIX the
bytes are then read from its file descriptor directly: one ``poll`` and one ``os.read`` of
everything waiting (up to :data:`READ_BLOCK_BYTES`) per wakeup, and the compiled decoder splits
the frames. (pyserial's own ``read`` costs a ``select`` per call and, to change its timeout, a
``tcsetattr``: at 125 frames/s that was ~6 % of a core.)
"""

from __future__ import annotations

import errno
import os
import select
from typing import Any

from ..errors import SourceError
from .base import StreamSource

#: Default baud rate: a 50-sample int24 window at 125 captures/s needs at least 460800.
DEFAULT_BAUD = 921_600
#: The most one read takes: ~0.5 s of a 921600-baud link, so that a backlog drains in one call.
READ_BLOCK_BYTES = 1 << 16
#: Without a file descriptor to poll (Windows), the longest pyserial's read waits, s.
PYSERIAL_TIMEOUT_S = 0.05
_POLL_EVENTS = select.POLLIN | select.POLLERR | select.POLLHUP if hasattr(select, "poll") else 0


def _open_error(name: str, exc: Exception) -> SourceError:
    """One line for why a port would not open (pyserial keeps the OS errno)."""
    code = getattr(exc, "errno", None)
    if code == errno.ENOENT:
        what = "no such port"
    elif code in (errno.EACCES, errno.EPERM):
        what = "permission denied (on Linux: add the user to the 'dialout' group)"
    elif code in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EBUSY):
        what = "port already in use by another program"
    elif code == errno.ENOTTY or code == errno.EINVAL:
        what = "not a serial port"
    else:
        what = f"cannot open: {exc}"
    return SourceError(f"{name}: {what}")


class SerialSource(StreamSource):
    """``serial:PATH[?baud=N]``. The port is opened exclusively (a second reader is refused)."""

    def __init__(self, path: str, baud: int = DEFAULT_BAUD, *, name: str | None = None, **kw: Any):
        super().__init__(name or f"serial:{path}", **kw)
        self.path, self.baud = path, int(baud)
        self._port: Any = None
        try:
            self._start()
        except OSError as exc:
            raise _open_error(self.name, exc) from None

    def _connect(self) -> None:
        import serial

        try:
            # (timeout 0: no blocking in pyserial; the wait is the poll's)
            self._port = serial.Serial(self.path, self.baud, timeout=0, exclusive=True)
        except serial.SerialException as exc:
            err = OSError(getattr(exc, "errno", None) or errno.EIO, str(exc))
            raise err from None
        self._fd, self._poller = -1, None
        if _POLL_EVENTS and hasattr(self._port, "fileno"):
            self._fd = self._port.fileno()
            self._poller = select.poll()
            self._poller.register(self._fd, _POLL_EVENTS)
        else:
            self._port.timeout = PYSERIAL_TIMEOUT_S

    def fileno(self) -> int | None:
        return self._fd if self._connected and self._poller is not None else None

    def _recv(self, timeout_s: float) -> bytes | None:
        if self._poller is None:
            return self._recv_pyserial()
        try:
            ready = self._poller.poll(max(0, int(timeout_s * 1e3)))
            if not ready:
                return None
            data = os.read(self._fd, READ_BLOCK_BYTES)
        except BlockingIOError:
            return None
        except OSError:
            return b""  # EIO: the device vanished (a USB port unplugged, a pty's master closed)
        if data or ready[0][1] & (select.POLLHUP | select.POLLERR):
            return data  # (b"" with a hang-up: the device left)
        return None

    def _recv_pyserial(self) -> bytes | None:
        """Where the port has no file descriptor (Windows): pyserial's read, waiting up to the
        port's timeout (set once, at the open) for the first byte, then taking the rest."""
        import serial

        port = self._port
        try:
            data = port.read(max(1, port.in_waiting))
            if data and port.in_waiting:
                data += port.read(port.in_waiting)
        except (serial.SerialException, OSError, TypeError):
            # pyserial reports a vanished device as "returned no data", an EIO or a closed fd
            return b""
        return data or None

    def _disconnect(self) -> None:
        port, self._port = self._port, None
        if port is not None:
            try:
                port.close()
            except Exception:
                pass
