"""The SOURCE strings of the command line (cli.md) and :func:`open_source`.

``serial:/dev/ttyACM0[?baud=N]``, ``tcp://HOST:PORT``, ``udp://[HOST]:PORT`` (listen; empty
host: every interface), ``file:LOG.uwbcap`` (a capture log) or ``file:REC.h5`` (a recording v1,
recognised by its HDF5 signature).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs

from ..errors import SourceError
from .base import Source

_FORMS = "serial:PATH[?baud=N], tcp://HOST:PORT, udp://[HOST]:PORT or file:PATH"
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


@dataclass(frozen=True)
class SourceSpec:
    scheme: str  # serial, tcp, udp, file
    path: str = ""
    host: str = ""
    port: int = 0
    baud: int | None = None


def _malformed(text: str, why: str) -> SourceError:
    return SourceError(f"{text}: malformed source ({why}; expected {_FORMS})")


def _host_port(text: str, rest: str, need_host: bool) -> tuple[str, int]:
    m = re.fullmatch(r"\[?([^\[\]]*?)\]?:(\d{1,5})", rest)
    if not m:
        raise _malformed(text, "no HOST:PORT")
    host, port = m.group(1), int(m.group(2))
    if need_host and not host:
        raise _malformed(text, "no host")
    if not 0 < port < 65536:
        raise _malformed(text, f"port {port} out of 1..65535")
    return host, port


def parse_source(text: str) -> SourceSpec:
    """The parts of a SOURCE string; :class:`SourceError` naming it if malformed."""
    if text.startswith("serial:"):
        path, _, query = text[len("serial:") :].partition("?")
        if not path:
            raise _malformed(text, "no port path")
        baud = None
        if query:
            q = parse_qs(query, strict_parsing=False)
            unknown = set(q) - {"baud"}
            if unknown or "baud" not in q:
                raise _malformed(text, f"unknown option {sorted(unknown or q)[0]!r}")
            try:
                baud = int(q["baud"][-1])
            except ValueError:
                raise _malformed(text, "baud is not an integer") from None
            if baud <= 0:
                raise _malformed(text, "baud must be > 0")
        return SourceSpec("serial", path=path, baud=baud)
    if text.startswith("tcp://"):
        host, port = _host_port(text, text[len("tcp://") :], need_host=True)
        return SourceSpec("tcp", host=host, port=port)
    if text.startswith("udp://"):
        host, port = _host_port(text, text[len("udp://") :], need_host=False)
        return SourceSpec("udp", host=host, port=port)
    if text.startswith("file:"):
        path = text[len("file:") :]
        if not path:
            raise _malformed(text, "no file path")
        return SourceSpec("file", path=path)
    raise _malformed(text, "unknown kind")


def open_source(
    text: str,
    *,
    realtime: bool = False,
    record: Any = None,
    on_notice: Any = None,
    reconnect_timeout_s: float | None = None,
) -> Source:
    """Opens the source a SOURCE string names. ``record``: a
    :class:`~uwbphase.io.capture_log.CaptureLogWriter` that receives the raw bytes;
    ``realtime``: pace file replays at the recorded times. Errors are :class:`SourceError`
    with one line ``<source>: <what>``."""
    spec = parse_source(text)
    kw: dict[str, Any] = {"name": text, "record": record, "on_notice": on_notice}
    if spec.scheme == "serial":
        from .serial_port import DEFAULT_BAUD, SerialSource

        return SerialSource(
            spec.path, spec.baud or DEFAULT_BAUD, reconnect_timeout_s=reconnect_timeout_s, **kw
        )
    if spec.scheme == "tcp":
        from .network import TcpSource

        return TcpSource(spec.host, spec.port, reconnect_timeout_s=reconnect_timeout_s, **kw)
    if spec.scheme == "udp":
        from .network import UdpSource

        return UdpSource(spec.host, spec.port, **kw)
    path = Path(spec.path)
    if not path.exists():
        raise SourceError(f"{text}: no such file")
    if path.is_dir():
        raise SourceError(f"{text}: is a directory, expected a file")
    if not os.access(path, os.R_OK):
        raise SourceError(f"{text}: permission denied")
    with open(path, "rb") as f:
        is_hdf5 = f.read(8) == _HDF5_SIGNATURE
    if is_hdf5:
        from .replay import RecordingReplay

        return RecordingReplay(path, realtime=realtime, **kw)
    from ..errors import CaptureLogError
    from .replay import CaptureLogReplay

    try:
        return CaptureLogReplay(path, realtime=realtime, **kw)
    except CaptureLogError as exc:
        raise SourceError(f"{text}: {str(exc).split(': ', 1)[-1]}") from None
