"""Serial port source (UART or USB CDC) through pyserial, reopened with backoff when the device
disappears and comes back (a replugged USB cable)."""

from __future__ import annotations

import errno
from typing import Any

from ..errors import SourceError
from .base import StreamSource

#: Default baud rate: a 50-sample int24 window at 125 captures/s needs at least 460800.
DEFAULT_BAUD = 921_600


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
            self._port = serial.Serial(self.path, self.baud, timeout=0.1, exclusive=True)
        except serial.SerialException as exc:
            err = OSError(getattr(exc, "errno", None) or errno.EIO, str(exc))
            raise err from None

    def _recv(self, timeout_s: float) -> bytes | None:
        import serial

        port = self._port
        try:
            port.timeout = timeout_s
            data = port.read(max(1, port.in_waiting))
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
