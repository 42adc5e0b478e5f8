"""What every source yields: :class:`Capture`, and the decoder that makes them from wire bytes.

:class:`FrameDecoder` wraps the compiled streaming decoder (``_core.WireDecoder``): it turns the
decoded columns into :class:`Capture` objects, keeps what the devices said about themselves
(hello and status frames, :class:`DeviceInfo`) and turns what the user must hear into notices
(a firmware speaking another protocol version, firmware drop counters that rose).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: The wire protocol version this host speaks.
PROTOCOL_VERSION = 1
#: DW3000 DEV_ID register values this host knows (ridentifier 0xDECA, model 0x03).
#: The decoder's counters that are corrupt frames (the wire format's fault kinds).
CORRUPT_KINDS = ("crc", "magic", "version", "kind", "length", "field", "truncated")
KNOWN_CHIP_IDS = {0xDECA0302: "DW3000 (C0)", 0xDECA0312: "DW3000 (PDOA)"}


@dataclass(frozen=True, eq=False, slots=True)
class Capture:
    """One CIR capture as a source delivers it (wire-format.md, kind 1).

    ``t_s``: device time unwrapped across the 40-bit rollover, seconds from the device's first
    capture. ``arrival_s``: host clock (Unix seconds) when its bytes arrived; in a replayed log
    the host time of the log-header frame before it, NaN for the others. ``fp_index``:
    first-path index relative to ``cir[0]``, samples, NaN when the device did not report one.
    """

    device_id: int
    channel: int
    t_s: float
    fp_index: float
    cir: np.ndarray  # complex64[m]
    arrival_s: float
    seq: int
    rx_timestamp: int
    flags: int
    sample_format: int
    window_start: int
    preamble_symbols: int

    @property
    def sts(self) -> bool:
        """Samples from the STS accumulator (else Ipatov)."""
        return bool(self.flags & 2)


@dataclass
class DeviceInfo:
    """What a device said about itself (hello and status frames)."""

    device_id: int
    chip_id: int | None = None
    firmware: str | None = None
    captures_read: int | None = None
    captures_dropped: int | None = None
    rx_errors: int | None = None

    @property
    def chip_name(self) -> str:
        if self.chip_id is None:
            return "unknown chip"
        return KNOWN_CHIP_IDS.get(self.chip_id, f"unknown chip 0x{self.chip_id:08X}")


#: The decoder's per-capture columns, in :class:`Capture`'s field order after ``cir``.
_SCALAR_COLUMNS = (
    "arrival_s",
    "seq",
    "rx_timestamp",
    "flags",
    "sample_format",
    "window_start",
    "preamble_symbols",
)


def captures_from_columns(cols: dict[str, np.ndarray]) -> list[Capture]:
    """The decoder's columns as :class:`Capture` objects (each CIR its own array)."""
    n = cols["seq"].shape[0]
    if n == 0:
        return []  # (most reads of a live link end mid-frame or hold one frame)
    samples = cols["samples"]
    # one tolist per column (Python ints and floats) instead of a numpy scalar per field
    head = zip(
        *(cols[k].tolist() for k in ("device_id", "channel", "t_s", "fp_index")), strict=True
    )
    tail = zip(*(cols[k].tolist() for k in _SCALAR_COLUMNS), strict=True)
    spans = zip(cols["offsets"].tolist(), cols["n_samples"].tolist(), strict=True)
    return [
        Capture(*h, samples[start : start + m].copy(), *t)
        for h, t, (start, m) in zip(head, tail, spans, strict=True)
    ]


@dataclass
class FrameDecoder:
    """Wire bytes in, :class:`Capture` objects out; device events kept and announced.

    ``on_notice(text)`` hears every one-line notice (also kept in ``notices``).
    """

    name: str = "<stream>"
    on_notice: Callable[[str], None] | None = None
    devices: dict[int, DeviceInfo] = field(default_factory=dict)
    log_headers: list[dict[str, Any]] = field(default_factory=list)
    notices: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        from .. import _core

        self._dec = _core.WireDecoder()

    def feed(self, data: bytes, arrival_s: float = float("nan")) -> list[Capture]:
        """Stream bytes (COBS frames) that arrived at ``arrival_s`` (Unix seconds)."""
        # (the core builds each capture's fields: no columns to index, for a live read that
        # holds one frame or none)
        if type(data) is not bytes:
            data = bytes(data)  # (a bytearray, a memoryview)
        fields, events = self._dec.feed_captures(data, arrival_s)
        if events:
            self._events(events)
        return [Capture(*f) for f in fields]

    def feed_columns(self, data: bytes, arrival_s: float = float("nan")) -> dict[str, np.ndarray]:
        """Like :meth:`feed`, but the decoded columns themselves (bulk conversion)."""
        cols, events = self._dec.feed(bytes(data), arrival_s)
        self._events(events)
        return cols

    def finish_columns(self) -> dict[str, np.ndarray]:
        """Like :meth:`finish`, but the decoded columns."""
        cols, events = self._dec.finish()
        self._events(events)
        return cols

    def feed_datagram(self, data: bytes, arrival_s: float = float("nan")) -> list[Capture]:
        """One datagram (one unencoded frame)."""
        cols, events = self._dec.feed_datagram(bytes(data), arrival_s)
        self._events(events)
        return captures_from_columns(cols)

    def finish(self) -> list[Capture]:
        """The stream ended: decode or count its unterminated tail."""
        cols, events = self._dec.finish()
        self._events(events)
        return captures_from_columns(cols)

    def counters(self) -> dict[str, int]:
        """Counts of every fault kind and of what was delivered (see docs/wire-format.md)."""
        return dict(self._dec.counters())

    @property
    def pending_bytes(self) -> int:
        return int(self._dec.pending_bytes)

    def _notice(self, text: str) -> None:
        self.notices.append(text)
        if self.on_notice is not None:
            self.on_notice(text)

    def events(self, events: list[dict[str, Any]]) -> None:
        """Device events decoded elsewhere (the compiled live reader), taken as if fed here."""
        self._events(events)

    def _events(self, events: list[dict[str, Any]]) -> None:
        for e in events:
            kind = e["kind"]
            if kind == "hello":
                self._hello(e)
            elif kind == "status":
                self._status(e)
            elif kind == "log_header":
                try:
                    self.log_headers.append(json.loads(e["json"]))
                except ValueError:
                    self._notice(f"{self.name}: log header is not JSON ({e['json'][:40]!r})")
            elif kind == "version":
                self._notice(
                    f"{self.name}: the device speaks wire protocol version {e['version']}, "
                    f"this host speaks version {PROTOCOL_VERSION}: its frames are skipped "
                    "(update uwbphase or the firmware)"
                )

    def _device(self, device_id: int) -> DeviceInfo:
        return self.devices.setdefault(device_id, DeviceInfo(device_id))

    def _hello(self, e: dict[str, Any]) -> None:
        d = self._device(e["device_id"])
        d.chip_id, d.firmware = int(e["chip_id"]), str(e["firmware"])
        self._notice(
            f"{self.name}: device {d.device_id}: {d.chip_name}, firmware {d.firmware!r}, "
            f"wire protocol {PROTOCOL_VERSION}"
        )
        if d.chip_id not in KNOWN_CHIP_IDS:
            self._notice(f"{self.name}: device {d.device_id}: {d.chip_name} (expected a DW3000)")

    def _status(self, e: dict[str, Any]) -> None:
        d = self._device(e["device_id"])
        before = (d.captures_dropped or 0, d.rx_errors or 0)
        d.captures_read = int(e["captures_read"])
        d.captures_dropped = int(e["captures_dropped"])
        d.rx_errors = int(e["rx_errors"])
        if d.captures_dropped > before[0] or d.rx_errors > before[1]:
            self._notice(
                f"{self.name}: device {d.device_id}: firmware dropped {d.captures_dropped} "
                f"of {d.captures_read} captures, {d.rx_errors} receive errors"
            )
