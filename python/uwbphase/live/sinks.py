"""Where live estimates go: a track CSV, JSON lines, UDP datagrams, a Python callback.

Every sink takes one :class:`~uwbphase.live.loop.LiveEstimate` at a time. A sink that fails
(disk full, UDP unreachable) is reported once and, unless it may recover by itself (UDP: the
listener may come later), not called again; the other sinks go on (:class:`SinkSet`).
"""

from __future__ import annotations

import contextlib
import math
import operator
import os
import socket
import sys
import typing
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from ..errors import InputError
from ..pipeline import TRACK_COLUMNS, Estimate

#: The live track CSV's columns: ``uwbphase track``'s, then the device id.
LIVE_TRACK_COLUMNS = (*TRACK_COLUMNS, "device_id")
#: The JSON objects' keys (UDP, JSON lines): the CSV's columns, then ``arrival_s``.
JSON_KEYS = (*LIVE_TRACK_COLUMNS, "arrival_s")


def _column_types(names: tuple[str, ...]) -> list[type]:
    hints = {**typing.get_type_hints(Estimate), "device_id": int, "arrival_s": float}
    return [hints[name] for name in names]


def _csv_row_template(names: tuple[str, ...]) -> str:
    """One row's ``%`` template: ``%d`` for integers and booleans (0/1), ``%s`` for floats
    (``str`` of a float is ``repr``: the shortest text that reads back to the same float64,
    ``nan``, ``inf``; as ``write_track_csv`` writes them, and the core's ``float_repr``)."""
    return ",".join("%s" if t is float else "%d" for t in _column_types(names)) + "\n"


def _json_value(value: Any) -> Any:
    # JSON has no NaN or infinity: a value that does not exist is null
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def estimate_dict(est: Any) -> dict[str, Any]:
    """An estimate as a JSON-ready dict (the track CSV's columns, then ``arrival_s``)."""
    return {name: _json_value(getattr(est, name)) for name in JSON_KEYS}


_JSON_GET = operator.attrgetter(*JSON_KEYS)
#: ``%d`` for integers, ``%s`` for floats (``repr``) and booleans (``True``): every value comes
#: right after its key's ``:``, so the few texts JSON spells otherwise are replaced after
#: formatting (no key contains them; a float's repr is ``nan``, ``inf``, ``-inf`` or digits).
_JSON_TEMPLATE = (
    "{"
    + ",".join(
        f'"{name}":{"%d" if t is int else "%s"}'
        for name, t in zip(JSON_KEYS, _column_types(JSON_KEYS), strict=True)
    )
    + "}"
)
_JSON_SPELLINGS = ((":nan", ":null"), (":-inf", ":null"), (":inf", ":null"))
_JSON_BOOLS = ((":True", ":true"), (":False", ":false"))


def estimate_json(est: Any) -> str:
    """``json.dumps(estimate_dict(est))`` (compact): one ``%`` of a template and a few
    ``str.replace`` (C), where a ``json.dumps`` of a dict costs twice as much and a function
    per cell more still (at 125 estimates/s, per JSON sink)."""
    text = _JSON_TEMPLATE % _JSON_GET(est)
    for old, new in _JSON_SPELLINGS:  # JSON has no NaN or infinity: what does not exist is null
        text = text.replace(old, new)
    for old, new in _JSON_BOOLS:
        text = text.replace(old, new)
    return text


class Sink:
    """One output. ``recovers``: keep calling :meth:`write` after a failure. ``batched``: a log
    no one reads while it is written (a bag), so its estimates may reach it a batch at a time
    (the compiled reader's gathering, at most ``gather_s`` late) and it may hold them until
    :meth:`end_batch`."""

    name = "sink"
    recovers = False
    batched = False

    def write(self, est: Any) -> None:
        raise NotImplementedError

    def end_batch(self) -> None:
        """The estimates of one poll are written: a batched sink puts them in its file."""

    def native(self) -> tuple[str, int, tuple[str, ...]] | None:
        """(kind, file descriptor, columns) for the compiled reader to write this sink itself,
        byte for byte as :meth:`write` would (``uwbphase.live.compiled``); None: Python only."""
        return None

    def close(self) -> None:
        pass


class CsvSink(Sink):
    """A track CSV written as the estimates come: the header, then one row per estimate, each
    row one ``os.write`` (no buffer to lose): a killed process leaves every complete row.
    A live file is never renamed into place (readers may follow it while it grows)."""

    _row = _csv_row_template(LIVE_TRACK_COLUMNS)
    _cells = operator.attrgetter(*LIVE_TRACK_COLUMNS)

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.name = str(self.path)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND, 0o666)
        self._put(",".join(LIVE_TRACK_COLUMNS) + "\n")

    def _put(self, text: str) -> None:
        data = text.encode()
        written = os.write(self._fd, data)
        if written < len(data):  # (a regular file takes it whole, unless the disk is full)
            view = memoryview(data)[written:]
            while view:
                view = view[os.write(self._fd, view) :]

    def write(self, est: Any) -> None:
        self._put(self._row % self._cells(est))

    def native(self) -> tuple[str, int, tuple[str, ...]] | None:
        return ("csv", self._fd, LIVE_TRACK_COLUMNS) if self._fd >= 0 else None

    def close(self) -> None:
        if self._fd >= 0:
            try:
                os.fsync(self._fd)
            except OSError:
                pass
            os.close(self._fd)
            self._fd = -1


class JsonLinesSink(Sink):
    """One JSON object per line on a text stream (stdout), flushed per estimate."""

    def __init__(self, stream: IO[str] | None = None) -> None:
        self.stream = stream or sys.stdout
        self.name = "stdout" if stream is None else getattr(stream, "name", "stream")

    def write(self, est: Any) -> None:
        try:
            self.stream.write(estimate_json(est) + "\n")
            self.stream.flush()
        except BrokenPipeError:
            # the reader went away (`| head`): stdout goes to /dev/null, so that the final
            # flush at exit stays quiet; the other sinks go on
            if self.stream is sys.stdout:
                with contextlib.suppress(OSError, ValueError):
                    devnull = os.open(os.devnull, os.O_WRONLY)
                    os.dup2(devnull, sys.stdout.fileno())
                    os.close(devnull)
            raise


def parse_host_port(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[::1]:PORT`` for IPv6) of ``--udp``; InputError if malformed."""
    host, sep, port = text.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(f"{text}: expected HOST:PORT (port 1..65535)")
    return host, int(port)


class UdpSink(Sink):
    """One datagram per estimate (one JSON object, UTF-8) to HOST:PORT. The socket is
    connected, so an unreachable port is reported (ICMP); sending goes on, since a listener
    (a ROS node) may start later."""

    recovers = True

    def __init__(self, host: str, port: int) -> None:
        self.name = f"udp {host}:{port}"
        try:
            info = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
        except socket.gaierror as exc:
            raise InputError(f"{host}:{port}: unknown host ({exc.strerror})") from None
        self._sock = socket.socket(info[0], socket.SOCK_DGRAM)
        self._sock.connect(info[4])

    def write(self, est: Any) -> None:
        self._sock.send(estimate_json(est).encode())

    def native(self) -> tuple[str, int, tuple[str, ...]] | None:
        return ("udp", self._sock.fileno(), JSON_KEYS)

    def close(self) -> None:
        self._sock.close()


class CallbackSink(Sink):
    """Calls ``fn(estimate)``; an exception in it is the caller's (it propagates)."""

    def __init__(self, fn: Callable[[Any], Any]) -> None:
        self.fn = fn
        self.name = getattr(fn, "__name__", "callback")

    def write(self, est: Any) -> None:
        self.fn(est)


class SinkSet:
    """Every sink of a run; a failing one is reported once (``warn``) and the rest go on."""

    def __init__(self, sinks: list[Sink], warn: Callable[[str], None]) -> None:
        self.sinks = list(sinks)
        self.warn = warn
        self.failures: dict[str, int] = {}
        self._dead: set[int] = set()
        #: sinks written elsewhere (the compiled reader), by index: :meth:`write` skips them
        self.native: set[int] = set()
        self._skip: set[int] = set()

    def set_native(self, k: int) -> None:
        """Sink ``k`` is written by the compiled reader from now on."""
        self.native.add(k)
        self._skip = self._dead | self.native

    @property
    def in_python(self) -> bool:
        """Whether :meth:`write` still has a sink to call."""
        return len(self._skip) < len(self.sinks)

    @property
    def realtime_in_python(self) -> bool:
        """Whether :meth:`write` has a sink to call at once, each estimate as it comes (one
        that is not :attr:`Sink.batched`)."""
        return any(k not in self._skip and not sink.batched for k, sink in enumerate(self.sinks))

    def end_batch(self) -> None:
        """After the writes of one poll: the batched sinks put them in their files."""
        for k, sink in enumerate(self.sinks):
            if k in self._skip or not sink.batched:
                continue
            try:
                sink.end_batch()
            except (OSError, ValueError) as exc:
                self._failed(k, sink, exc)

    def write(self, est: Any) -> None:
        for k, sink in enumerate(self.sinks):
            if k in self._skip:
                continue
            if isinstance(sink, CallbackSink):
                sink.write(est)  # the application's own code: its errors are its own
                continue
            try:
                sink.write(est)
            except (OSError, ValueError) as exc:
                self._failed(k, sink, exc)

    def failed(self, k: int, exc: Exception) -> None:
        """Sink ``k`` failed where it is written (the compiled reader): reported once."""
        self._failed(k, self.sinks[k], exc)

    def _failed(self, k: int, sink: Sink, exc: Exception) -> None:
        n = self.failures.get(sink.name, 0)
        self.failures[sink.name] = n + 1
        if n == 0:
            what = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
            then = "will keep trying" if sink.recovers else "no more output there"
            self.warn(f"{sink.name}: {what}; tracking goes on with the other outputs ({then})")
        if not sink.recovers:
            self._dead.add(k)
            self._skip = self._dead | self.native

    def close(self) -> None:
        for k, sink in enumerate(self.sinks):
            try:
                sink.close()
            except OSError as exc:
                if k not in self._dead:
                    self._failed(k, sink, exc)
