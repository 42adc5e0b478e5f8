"""The capture log (``.uwbcap``, wire-format.md): the byte stream of a device, stored as it came.

Writing (:class:`CaptureLogWriter`): the file starts with one log-header frame (kind 4: JSON with
the host's start time, the source and the radar geometry). Every chunk of bytes is appended with
one unbuffered ``os.write`` as it arrives, so a killed process loses at most what was still in
flight; a background thread ``fsync``s the file every 0.25 s while there is unsynced data, so a
power loss costs at most half a second. After a reconnect, and before the first bytes after a
silence of more than one second, the writer appends another kind-4 frame with the host's clock
(``host_time_unix_s``): the decoder uses it as the arrival time of the next capture, which lets
the converter resolve gaps longer than the 17.2 s rollover of the device clock. A torn frame in
front of such a mark is first closed with a ``0x00`` (it counts as one truncated frame).

Reading (:func:`read_capture_log`, :func:`capture_log_to_recording`): every intact frame is kept,
every fault counted; the torn tail of a crashed writer counts as one truncated frame.
"""

from __future__ import annotations

import contextlib
import json
import os
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import CHANNEL_CENTER_FREQUENCY_HZ, DW_CIR_SAMPLE_PERIOD_S
from ..errors import CaptureLogError
from .recording import Recording

#: File suffix of capture logs.
CAPTURE_LOG_SUFFIX = ".uwbcap"
#: The writer fsyncs unsynced data this often (the format asks for at least every 0.5 s).
FSYNC_INTERVAL_S = 0.25
#: A silence this long before new bytes makes the writer mark the host time in the log.
SILENCE_MARK_S = 1.0
_READ_CHUNK = 1 << 20
_MAX_JSON_BYTES = 255


def _header_json(fields: dict[str, Any]) -> str:
    """Compact JSON of the log header, the ``source`` text shortened to fit 255 bytes."""
    text = json.dumps(fields, separators=(",", ":"))
    source = str(fields.get("source", ""))
    while len(text.encode()) > _MAX_JSON_BYTES and source:
        source = source[: max(0, len(source) - 8)]
        text = json.dumps({**fields, "source": source}, separators=(",", ":"))
    if len(text.encode()) > _MAX_JSON_BYTES:
        raise CaptureLogError(f"log header of {len(text.encode())} bytes, at most 255 fit")
    return text


class CaptureLogWriter:
    """Append-only writer of one new capture log (an existing file is never overwritten)."""

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        source: str,
        tx_position_m: Any = (0.0, 0.0, 0.0),
        rx_position_m: Any = (0.0, 0.0, 0.0),
        fsync_interval_s: float = FSYNC_INTERVAL_S,
    ) -> None:
        from .. import _core

        self._core = _core
        self.path = Path(path)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_APPEND, 0o666)
        self._lock = threading.Lock()
        self._dirty = False
        self._at_boundary = True
        self._closed = False
        self._external = False  # (another writer appends to the descriptor: hand_over)
        self.bytes_written = 0
        self.host_start_unix_s = time.time()
        self._last_write_s = time.monotonic()
        self._fields = {
            "host_start_unix_s": round(self.host_start_unix_s, 6),
            "source": source,
            "tx_position_m": [round(float(v), 6) for v in np.asarray(tx_position_m).ravel()],
            "rx_position_m": [round(float(v), 6) for v in np.asarray(rx_position_m).ravel()],
        }
        self._write_header(self.host_start_unix_s)
        self._stop = threading.Event()
        self._syncer = threading.Thread(
            target=self._sync_loop, args=(fsync_interval_s,), name="uwbcap-fsync", daemon=True
        )
        self._syncer.start()

    # -------------------------------------------------------------------------------- writing

    def _append(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        self.bytes_written += len(data)
        self._dirty = True
        if data:
            self._at_boundary = data[-1] == 0

    def _write_header(self, host_time_unix_s: float) -> None:
        text = _header_json({**self._fields, "host_time_unix_s": round(host_time_unix_s, 6)})
        frame = self._core.wire_encode_log_header(0, text)
        self._append(self._core.wire_cobs_encode(frame))

    def write(self, data: bytes) -> None:
        """Appends stream bytes exactly as they arrived."""
        if not data:
            return
        with self._lock:
            self._check_open()
            now = time.monotonic()
            if now - self._last_write_s > SILENCE_MARK_S and self._at_boundary:
                self._write_header(time.time())
            self._last_write_s = now
            self._append(bytes(data))

    def write_frame(self, frame: bytes) -> None:
        """Appends one unencoded frame (a datagram), COBS-encoded as on a byte stream."""
        self.write(self._core.wire_cobs_encode(bytes(frame)))

    def mark(self) -> None:
        """Marks the host time now (after a reconnect): a torn frame is closed first."""
        with self._lock:
            self._check_open()
            if not self._at_boundary:
                self._append(b"\x00")
            self._write_header(time.time())
            self._last_write_s = time.monotonic()

    def hand_over(self) -> tuple[int, str, bool]:
        """For a writer elsewhere that appends by the same rules (the compiled live reader:
        rust/live/recorder.rs): the file descriptor, the log header's JSON up to its host time
        (``,"host_time_unix_s":...}`` is the writer's to add), and whether the file ends with
        a whole frame. From then on :meth:`sync` fsyncs every interval (it cannot see those
        writes); :meth:`close` still closes the file."""
        # (the longest host time of this century: a header that fits with it fits always)
        text = _header_json({**self._fields, "host_time_unix_s": 9999999999.999998})
        with self._lock:
            self._check_open()
            self._external = True
            return self._fd, text[: text.rindex(',"host_time_unix_s":')], self._at_boundary

    def _check_open(self) -> None:
        if self._closed:
            raise CaptureLogError(f"{self.path}: capture log already closed")

    # ------------------------------------------------------------------------------- syncing

    def _sync_loop(self, interval_s: float) -> None:
        while not self._stop.wait(interval_s):
            self.sync()

    def sync(self) -> None:
        """fsync now if anything is unsynced."""
        with self._lock:
            if (self._dirty or self._external) and not self._closed:
                self._dirty = False
                os.fsync(self._fd)

    def close(self) -> None:
        if self._closed:
            return
        self._stop.set()
        self._syncer.join()
        with self._lock:
            with contextlib.suppress(OSError):
                os.fsync(self._fd)
            os.close(self._fd)
            self._closed = True

    def __enter__(self) -> CaptureLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ------------------------------------------------------------------------------------- reading


def check_capture_log(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The header of the capture log at ``path``; :class:`CaptureLogError` if it is not one."""
    from .. import _core

    path = Path(path)
    with open(path, "rb") as f:
        head = f.read(9000)
    end = head.find(b"\x00")
    not_log = CaptureLogError(f"{path}: not a capture log (it does not start with a log header)")
    if end <= 0:
        raise not_log
    dec = _core.WireDecoder()
    _, events = dec.feed(head[: end + 1])
    if dec.counters()["log_headers"] != 1 or not events:
        raise not_log
    try:
        header = json.loads(events[0]["json"])
    except ValueError:
        raise CaptureLogError(f"{path}: the log header is not JSON") from None
    if not isinstance(header, dict):
        raise CaptureLogError(f"{path}: the log header is not a JSON object")
    return header


_COLUMNS = ("device_id", "channel", "t_s", "fp_index", "n_samples", "seq", "arrival_s")


@dataclass
class CaptureLog:
    """Everything intact in a capture log, in columns; ``cir`` rows are the captures' samples."""

    path: Path
    header: dict[str, Any]
    columns: dict[str, np.ndarray]
    cirs: list[np.ndarray]
    counters: dict[str, int]
    devices: dict[int, Any] = field(default_factory=dict)
    notices: list[str] = field(default_factory=list)

    @property
    def n_captures(self) -> int:
        return len(self.cirs)


def read_capture_log(path: str | os.PathLike[str]) -> CaptureLog:
    """Decodes a whole capture log; faults are counted, never raised."""
    from ..sources.capture import FrameDecoder

    path = Path(path)
    header = check_capture_log(path)
    dec = FrameDecoder(name=str(path))
    parts: dict[str, list[np.ndarray]] = {k: [] for k in _COLUMNS}
    cirs: list[np.ndarray] = []

    def take(cols: dict[str, np.ndarray]) -> None:
        for k in _COLUMNS:
            parts[k].append(cols[k])
        samples = cols["samples"]
        spans = zip(cols["offsets"].tolist(), cols["n_samples"].tolist(), strict=True)
        cirs.extend(samples[o : o + n] for o, n in spans)

    with open(path, "rb") as f:
        while chunk := f.read(_READ_CHUNK):
            take(dec.feed_columns(chunk))
    take(dec.finish_columns())
    columns = {k: np.concatenate(v) for k, v in parts.items()}
    return CaptureLog(path, header, columns, cirs, dec.counters(), dec.devices, dec.notices)


def capture_log_to_recording(
    log: CaptureLog, device_id: int | None = None
) -> tuple[Recording, dict[str, int]]:
    """The recording (format v1) of one device's captures, and what was left out, by reason.

    Kept: the captures of ``device_id`` (default: the device of the first capture) with the
    most common window length, a known channel, finite samples and time order.
    """
    cols = log.columns
    n = log.n_captures
    if n == 0:
        raise CaptureLogError(f"{log.path}: no intact capture in the log")
    dev = cols["device_id"].astype(np.int64)
    device = int(dev[0]) if device_id is None else int(device_id)
    skipped: Counter[str] = Counter()
    keep = dev == device
    skipped["of other devices"] = int(np.count_nonzero(~keep))
    if not keep.any():
        raise CaptureLogError(f"{log.path}: no capture of device {device}")
    lengths = cols["n_samples"].astype(np.int64)
    m = int(np.bincount(lengths[keep]).argmax())
    bad_len = keep & (lengths != m)
    skipped[f"with a window length other than {m}"] = int(np.count_nonzero(bad_len))
    keep &= ~bad_len
    known = np.isin(cols["channel"], list(CHANNEL_CENTER_FREQUENCY_HZ))
    skipped["on unknown channels"] = int(np.count_nonzero(keep & ~known))
    keep &= known
    finite = np.array([bool(np.isfinite(c).all()) for c in log.cirs], dtype=bool)
    skipped["with non-finite samples"] = int(np.count_nonzero(keep & ~finite))
    keep &= finite
    # time order: a capture earlier than one kept before it cannot go into a recording
    t = cols["t_s"]
    order_ok = np.ones(n, dtype=bool)
    latest = -np.inf
    for k in np.flatnonzero(keep):
        order_ok[k] = t[k] >= latest
        latest = max(latest, t[k])
    skipped["out of time order"] = int(np.count_nonzero(keep & ~order_ok))
    keep &= order_ok
    idx = np.flatnonzero(keep)
    if idx.size == 0:
        raise CaptureLogError(f"{log.path}: no capture of device {device} can be converted")
    cir = np.stack([log.cirs[k] for k in idx]).astype(np.complex64, copy=False)
    channels = sorted({int(c) for c in cols["channel"][idx]})
    h = log.header
    source = f"capture log {log.path.name}: {h.get('source', '?')}"
    rec = Recording(
        t_s=t[idx],
        channel=cols["channel"][idx],
        cir=cir,
        fp_index=cols["fp_index"][idx],
        channels={c: CHANNEL_CENTER_FREQUENCY_HZ[c] for c in channels},
        cir_sample_period_s=DW_CIR_SAMPLE_PERIOD_S,
        tx_position_m=_position(log, "tx_position_m"),
        rx_position_m=_position(log, "rx_position_m"),
        source=source,
    )
    return rec, {k: v for k, v in skipped.items() if v}


def _position(log: CaptureLog, key: str) -> np.ndarray:
    value = np.asarray(log.header.get(key, [0.0, 0.0, 0.0]), dtype=np.float64).ravel()
    if value.shape != (3,) or not np.isfinite(value).all():
        raise CaptureLogError(f"{log.path}: log header {key} is not three finite numbers")
    return value


__all__ = [
    "CAPTURE_LOG_SUFFIX",
    "FSYNC_INTERVAL_S",
    "CaptureLog",
    "CaptureLogWriter",
    "capture_log_to_recording",
    "check_capture_log",
    "read_capture_log",
]
