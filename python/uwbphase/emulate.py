"""``uwbphase emulate``: a virtual radar that sends a recording (a simulated scene) as wire
format v1 frames to a pseudo-terminal, TCP, UDP or a capture-log file, at the recorded pace or
as fast as the reader takes them, optionally with faults.

The frames are what a DW3000 firmware would send (docs/wire-format.md): a hello frame, then one
capture frame per CIR and a status frame about once a second of device time. Device time is
the 40-bit RX timestamp, started near the end of its range so that it rolls over within the
first second (the host's unwrapping is exercised by every stream). Integer sample formats are
scaled so the largest component of the whole recording sits at half the format's range.

Faults (:func:`inject_faults`), each frame with probability ``rate``, one fault at most per
frame: a bit flip, a dropped byte, a truncation (each corrupts exactly that frame), a duplicate
(the frame sent twice: intact, the copy is dropped and counted by the host), on UDP a swap with
the next datagram (the late one is dropped and counted). A bit flip on a byte stream never
makes a ``0x00`` (that would split the frame in two and cost two counts for one fault); the
delimiter is never touched, so every fault corrupts one frame only. A disconnect and
reconnect is a separate option (``disconnect_at_s``).
"""

from __future__ import annotations

import contextlib
import os
import select
import socket
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import UwbPhaseError
from .io.recording import Recording

#: Sample format names of the command line and their format bytes.
SAMPLE_FORMATS = {"int16": 1, "int24": 2, "float32": 3}
#: Fault kinds :func:`inject_faults` knows.
FAULT_KINDS = ("bitflip", "drop", "truncate", "duplicate", "reorder")
#: Faults that corrupt the frame they hit.
CORRUPTING = ("bitflip", "drop", "truncate")
#: Seconds per device-time tick, 1 / (128 x 499.2 MHz).
TICK_S = 1.0 / (128.0 * 499.2e6)
#: The DW3000's DEV_ID register value the virtual device reports.
EMULATED_CHIP_ID = 0xDECA0302
#: Accumulator index of the first sample the virtual device sends.
DEFAULT_WINDOW_START = 720
_INT_FULL_SCALE = {1: 2**15 - 1, 2: 2**23 - 1}


@dataclass(frozen=True)
class WireFrame:
    """One frame of the virtual device: device time (s from the first), kind, raw bytes."""

    t_s: float
    seq: int
    kind: int
    raw: bytes


def _samples(rec: Recording, sample_format: int) -> np.ndarray:
    cir = np.asarray(rec.cir, dtype=np.complex64)
    if sample_format == 3:
        return cir
    peak = float(max(np.abs(cir.real).max(initial=0.0), np.abs(cir.imag).max(initial=0.0)))
    scale = 0.5 * _INT_FULL_SCALE[sample_format] / peak if peak > 0 else 1.0
    # rint(x scale): the integers the accumulator would hold
    re = np.rint(cir.real.astype(np.float64) * scale)
    im = np.rint(cir.imag.astype(np.float64) * scale)
    return (re + 1j * im).astype(np.complex64)


def scene_frames(
    rec: Recording,
    *,
    sample_format: str = "int24",
    device_id: int = 0,
    clock_start_s: float = 17.0,
    window_start: int = DEFAULT_WINDOW_START,
    status_interval_s: float = 1.0,
    firmware: str | None = None,
) -> list[WireFrame]:
    """The frames a device would send for ``rec``: hello, captures, status frames."""
    from . import __version__, _core

    fmt = SAMPLE_FORMATS[sample_format]
    samples = _samples(rec, fmt)
    firmware = firmware or f"uwbphase-emulate {__version__}"
    t_rel = rec.t_s - (rec.t_s[0] if rec.n_captures else 0.0)
    frames = [
        WireFrame(0.0, 0, 2, _core.wire_encode_hello(0, device_id, EMULATED_CHIP_ID, firmware))
    ]
    seq = 1
    next_status = status_interval_s
    for k in range(rec.n_captures):
        t = float(t_rel[k])
        while t >= next_status:
            raw = _core.wire_encode_status(seq, device_id, k, 0, 0)
            frames.append(WireFrame(next_status, seq, 3, raw))
            seq += 1
            next_status += status_interval_s
        ticks = int(round((clock_start_s + t) / TICK_S)) % (1 << 40)
        fp = float(rec.fp_index[k])
        valid = np.isfinite(fp) and 0 <= (fp + window_start) * 64 < 65535.5
        raw = _core.wire_encode_capture(
            seq,
            samples[k],
            device_id=device_id,
            channel=int(rec.channel[k]),
            sample_format=fmt,
            flags=1 if valid else 0,
            rx_timestamp=ticks,
            first_path_index=int(round((fp + window_start) * 64)) if valid else 0,
            window_start=window_start,
            preamble_symbols=64,
        )
        frames.append(WireFrame(t, seq, 1, raw))
        seq += 1
    return frames


@dataclass
class FaultReport:
    """What :func:`inject_faults` did: counts by kind, and which frames (by sequence number)
    were corrupted, duplicated or sent late."""

    counts: Counter = field(default_factory=Counter)
    corrupted: set[int] = field(default_factory=set)
    duplicated: set[int] = field(default_factory=set)
    late: set[int] = field(default_factory=set)
    disconnects: int = 0

    def summary(self) -> str:
        parts = [f"{n} {k}" for k, n in sorted(self.counts.items()) if n]
        if self.disconnects:
            parts.append(f"{self.disconnects} disconnect")
        return ", ".join(parts) or "none"


def _corrupt(kind: str, data: bytearray, rng: np.random.Generator, datagram: bool) -> bytearray:
    body = len(data) if datagram else len(data) - 1  # a stream frame keeps its 0x00
    if kind == "bitflip":
        at = int(rng.integers(body))
        bits = [1 << b for b in range(8) if datagram or data[at] ^ (1 << b)]
        data[at] ^= bits[int(rng.integers(len(bits)))]
    elif kind == "drop":
        del data[int(rng.integers(body))]
    else:  # truncate
        cut = int(rng.integers(1, body))
        del data[cut:body]
    return data


def inject_faults(
    frames: list[WireFrame],
    rate: float,
    *,
    kinds: Iterable[str] = ("bitflip", "drop", "truncate", "duplicate"),
    datagram: bool = False,
    seed: int | None = 0,
) -> tuple[list[tuple[WireFrame, bytes]], FaultReport]:
    """Each frame's payload (COBS-encoded with its ``0x00`` on streams, raw on datagrams),
    faults applied to a fraction ``rate`` of frames."""
    from . import _core

    kinds = tuple(kinds)
    unknown = set(kinds) - set(FAULT_KINDS)
    if unknown or not 0.0 <= rate <= 1.0:
        raise ValueError(
            f"faults: rate in [0, 1] and kinds among {FAULT_KINDS}, got {rate}, {kinds}"
        )
    rng = np.random.default_rng(seed)
    report = FaultReport()
    out: list[tuple[WireFrame, bytes]] = []
    swap_next = False
    for f in frames:
        payload = f.raw if datagram else _core.wire_cobs_encode(f.raw)
        kind = str(rng.choice(kinds)) if kinds and rng.random() < rate else None
        if kind == "reorder" and not datagram:
            kind = None
        if kind is not None:
            report.counts[kind] += 1
        if kind in CORRUPTING:
            payload = bytes(_corrupt(kind, bytearray(payload), rng, datagram))
            report.corrupted.add(f.seq)
        out.append((f, payload))
        if kind == "duplicate":
            out.append((f, payload))
            report.duplicated.add(f.seq)
        if swap_next and kind is None and len(out) >= 2:
            # the previous frame goes after this one: it arrives late
            out[-2], out[-1] = out[-1], out[-2]
            report.late.add(out[-1][0].seq)
        swap_next = kind == "reorder"
    return out, report


# ------------------------------------------------------------------------------------ targets


class Target:
    """Where the virtual device writes. ``describe`` is what the user connects to."""

    describe = ""
    datagram = False

    def send(self, payload: bytes) -> None:
        raise NotImplementedError

    def wait_ready(self) -> None:
        """Waits until a send can go out at once (a reader is there); send does it too."""

    def disconnect(self) -> None:
        """Drops the link and offers a new one (the reader reconnects)."""

    def close(self) -> None:
        pass


class FileTarget(Target):
    """A ``.uwbcap`` capture log, written to a temporary file and renamed when complete."""

    def __init__(self, path: str | os.PathLike[str], source: str, rec: Recording) -> None:
        from .io.atomic import atomic_path
        from .io.capture_log import CaptureLogWriter

        self.path = Path(path)
        self._stack = contextlib.ExitStack()
        tmp = self._stack.enter_context(atomic_path(self.path))
        os.unlink(tmp)
        self._writer = CaptureLogWriter(
            tmp, source=source, tx_position_m=rec.tx_position_m, rx_position_m=rec.rx_position_m
        )
        self.describe = str(self.path)

    def send(self, payload: bytes) -> None:
        self._writer.write(payload)

    def close(self) -> None:
        self._writer.close()
        self._stack.close()

    def abort(self) -> None:
        """Stops without a file at ``path``: the temporary file is removed, nothing renamed."""
        self._writer.close()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self._writer.path)
        self._stack.pop_all()


def _ioctl_count(fd: int, request: int) -> int:
    import fcntl

    buf = bytearray(4)
    fcntl.ioctl(fd, request, buf)
    return int.from_bytes(buf, "little")


class PtyTarget(Target):
    """A pseudo-terminal in raw mode: readers open its slave path like a serial port.

    Nothing is sent before a reader has the port open (a serial reader flushes its input when
    it opens, so earlier bytes would be lost anyway): the target waits (up to ``wait_s``) for
    the reader, then ``settle_s`` more for its open to finish. ``link``: a symlink kept
    pointing at the current slave, stable across a disconnect.
    """

    def __init__(
        self,
        link: str | os.PathLike[str] | None = None,
        *,
        wait_s: float = 30.0,
        settle_s: float = 0.3,
        linger_s: float = 5.0,
    ) -> None:
        self.link = Path(link) if link else None
        self.wait_s, self.settle_s, self.linger_s = wait_s, settle_s, linger_s
        self._open()

    def _open(self) -> None:
        import tty

        self.master, slave = os.openpty()
        tty.setraw(slave)  # the line settings stay with the pty after this fd closes
        self.path = os.ttyname(slave)
        os.close(slave)
        self._ready = False
        if self.link is not None:
            tmp = self.link.with_name(f".{self.link.name}.tmp")
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            os.symlink(self.path, tmp)
            os.replace(tmp, self.link)
        self.describe = str(self.link or self.path)

    def _reader_present(self) -> bool:
        # the master reports a hang-up while no process has the slave open
        p = select.poll()
        p.register(self.master, select.POLLHUP)
        return not any(ev & select.POLLHUP for _, ev in p.poll(0))

    def _wait_reader(self) -> None:
        deadline = time.monotonic() + self.wait_s
        while not self._reader_present():
            if time.monotonic() > deadline:
                raise UwbPhaseError(f"{self.describe}: no reader opened it within {self.wait_s} s")
            time.sleep(0.02)
        time.sleep(self.settle_s)
        self._ready = True

    def wait_ready(self) -> None:
        if not self._ready:
            self._wait_reader()

    def send(self, payload: bytes) -> None:
        self.wait_ready()
        view = memoryview(payload)
        while view:
            _, writable, _ = select.select([], [self.master], [], 1.0)
            if writable:
                view = view[os.write(self.master, view) :]

    def _drain(self) -> None:
        """Waits (up to ``linger_s``) until the reader took every byte sent."""
        import termios

        if not self._ready or not self._reader_present():
            return
        fd = os.open(self.path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        try:
            deadline = time.monotonic() + self.linger_s
            empty_since = None
            while time.monotonic() < deadline and self._reader_present():
                # bytes still queued on the master's side or unread on the reader's
                queued = sum(
                    _ioctl_count(f, req)
                    for f, req in ((self.master, termios.TIOCOUTQ), (fd, termios.FIONREAD))
                )
                now = time.monotonic()
                if queued:
                    empty_since = None
                elif empty_since is None:
                    empty_since = now
                elif now - empty_since > 0.1:
                    return  # empty for 0.1 s: the tty's flip buffer is flushed too
                time.sleep(0.01)
        finally:
            os.close(fd)

    def disconnect(self) -> None:
        self._drain()
        os.close(self.master)
        time.sleep(0.2)
        self._open()

    def close(self) -> None:
        self._drain()
        os.close(self.master)
        if self.link is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.link)


class TcpTarget(Target):
    """Listens on HOST:PORT (port 0: any free port) and streams to one client at a time."""

    def __init__(self, host: str, port: int, wait_s: float = 30.0) -> None:
        self.wait_s = wait_s
        self._server = socket.create_server((host, port), reuse_port=False)
        self.host, self.port = self._server.getsockname()[:2]
        self.describe = f"tcp://{self.host}:{self.port}"
        self._client: socket.socket | None = None

    def _accept(self) -> socket.socket:
        self._server.settimeout(self.wait_s)
        try:
            client, _ = self._server.accept()
        except TimeoutError:
            raise UwbPhaseError(
                f"{self.describe}: no client connected within {self.wait_s} s"
            ) from None
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        return client

    def send(self, payload: bytes) -> None:
        while True:
            if self._client is None:
                self._client = self._accept()
            try:
                self._client.sendall(payload)
                return
            except OSError:
                self._client.close()
                self._client = None

    def disconnect(self) -> None:
        if self._client is not None:
            with contextlib.suppress(OSError):
                self._client.shutdown(socket.SHUT_RDWR)
            self._client.close()
            self._client = None

    def close(self) -> None:
        if self._client is not None:
            with contextlib.suppress(OSError):
                self._client.shutdown(socket.SHUT_WR)
            self._client.close()
        self._server.close()


class UdpTarget(Target):
    """Sends one unencoded frame per datagram to HOST:PORT."""

    datagram = True

    def __init__(self, host: str, port: int) -> None:
        self.address = (host, int(port))
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.describe = f"udp://{host}:{port}"

    def send(self, payload: bytes) -> None:
        self._sock.sendto(payload, self.address)

    def close(self) -> None:
        self._sock.close()


def run_emulator(
    payloads: list[tuple[WireFrame, bytes]],
    target: Target,
    *,
    realtime: bool = False,
    disconnect_at_s: float | None = None,
    report: FaultReport | None = None,
    pace_s: Callable[[], float] = time.monotonic,
    on_sent: Callable[[WireFrame, float], Any] | None = None,
) -> int:
    """Sends every payload to ``target`` (at the frames' device times when ``realtime``, the
    clock starting once the first frame went out: a target may wait for its reader first);
    returns the number of payloads sent. ``on_sent(frame, unix_s)`` hears each frame sent with
    the host time (``time.time()``) taken just before its bytes were written (a latency
    measured from it includes the write itself)."""
    start: float | None = None
    dropped_link = False
    for frame, payload in payloads:
        if realtime and start is not None:
            delay = start + frame.t_s - pace_s()
            if delay > 0:
                time.sleep(delay)
        if disconnect_at_s is not None and not dropped_link and frame.t_s >= disconnect_at_s:
            target.disconnect()
            dropped_link = True
            if report is not None:
                report.disconnects += 1
        if on_sent is None:
            target.send(payload)
        else:
            target.wait_ready()
            sent_s = time.time()
            target.send(payload)
            on_sent(frame, sent_s)
        if start is None:
            start = pace_s() - frame.t_s
    return len(payloads)


def write_sent_log(path: str | os.PathLike[str], sent: list[tuple[WireFrame, float]]) -> None:
    """The frames sent, as a CSV (``seq,kind,t_s,sent_unix_s``: sequence number, frame kind,
    device time from the first capture, host time its write began), written atomically: what
    a latency measurement on the reader's side compares its own clock with."""
    from .io.atomic import atomic_write_text

    rows = [f"{f.seq},{f.kind},{f.t_s!r},{unix_s!r}" for f, unix_s in sent]
    atomic_write_text(path, "\n".join(["seq,kind,t_s,sent_unix_s", *rows]) + "\n")


def check_target(text: str) -> str:
    """The kind of a ``--to`` string (pty, tcp, udp, file); ``InputError`` if it is none."""
    from .errors import InputError
    from .sources.spec import parse_source

    if text == "pty":
        return "pty"
    if text.startswith(("tcp://", "udp://")):
        spec = parse_source(text)
        if spec.scheme == "udp" and not spec.host:
            raise InputError(f"{text}: a UDP target needs a host")
        return spec.scheme
    if text.endswith(".uwbcap"):
        return "file"
    raise InputError(
        f"{text}: unknown target (expected pty, tcp://HOST:PORT, udp://HOST:PORT or a .uwbcap file)"
    )


def open_target(text: str, rec: Recording, source: str, **kw: Any) -> Target:
    """The target a ``--to`` string names: ``pty``, ``tcp://HOST:PORT``, ``udp://HOST:PORT``
    or a file path (``.uwbcap``)."""
    from .sources.spec import parse_source

    kind = check_target(text)
    if kind == "pty":
        return PtyTarget(link=kw.get("link"), wait_s=kw.get("wait_s", 30.0))
    if kind == "file":
        return FileTarget(text, source, rec)
    spec = parse_source(text)
    if kind == "tcp":
        return TcpTarget(spec.host, spec.port, wait_s=kw.get("wait_s", 30.0))
    return UdpTarget(spec.host, spec.port)


__all__ = [
    "FAULT_KINDS",
    "SAMPLE_FORMATS",
    "FaultReport",
    "FileTarget",
    "PtyTarget",
    "Target",
    "TcpTarget",
    "UdpTarget",
    "WireFrame",
    "check_target",
    "inject_faults",
    "open_target",
    "run_emulator",
    "scene_frames",
    "write_sent_log",
]
