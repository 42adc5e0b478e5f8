"""Replay sources: a capture log (as fast as possible, or paced at the recorded device times)
and a recording v1 (paced, for demos)."""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..io.capture_log import check_capture_log
from .base import Source
from .capture import Capture

_CHUNK = 1 << 16


class _Pacer:
    """Releases items at ``wall_start + (t - t_first) / speed``."""

    def __init__(self, speed: float) -> None:
        self.speed = float(speed)
        self.origin: tuple[float, float] | None = None

    def wait(self, t_s: float) -> float:
        now = time.monotonic()
        if self.origin is None:
            self.origin = (now, t_s)
        due = self.origin[0] + (t_s - self.origin[1]) / self.speed
        if due > now:
            time.sleep(due - now)
        return time.time()


class CaptureLogReplay(Source):
    """``file:LOG.uwbcap``: the log's bytes through the decoder, as if the device sent them.
    ``realtime``: each capture is released at its device time (``arrival_s`` = release time);
    otherwise as fast as possible (``arrival_s`` NaN)."""

    def __init__(self, path: str | Path, *, realtime: bool = False, speed: float = 1.0, **kw: Any):
        path = Path(path)
        super().__init__(kw.pop("name", None) or f"file:{path}", **kw)
        self.header = check_capture_log(path)
        self._file = open(path, "rb")
        self._pacer = _Pacer(speed) if realtime else None
        self._pending: list[Capture] = []

    def _poll(self, timeout_s: float) -> list[Capture]:
        if not self._pending:
            chunk = self._file.read(_CHUNK)
            self._pending = self.decoder.feed(chunk) if chunk else self.decoder.finish()
            if not chunk:
                self.ended = True
        if self._pacer is None or not self._pending:
            out, self._pending = self._pending, []
            return out
        c = self._pending.pop(0)
        return [dataclasses.replace(c, arrival_s=self._pacer.wait(c.t_s))]

    def _shutdown(self) -> None:
        self._file.close()


class RecordingReplay(Source):
    """``file:REC.h5``: a recording v1's captures, paced at their ``t_s`` (``realtime``) or as
    fast as possible; device 0, no wire decoding (its counters stay at zero)."""

    def __init__(self, path: str | Path, *, realtime: bool = True, speed: float = 1.0, **kw: Any):
        from ..io import read_recording

        path = Path(path)
        super().__init__(kw.pop("name", None) or f"file:{path}", **kw)
        self.recording = read_recording(path)
        self._k = 0
        self._pacer = _Pacer(speed) if realtime else None

    def _poll(self, timeout_s: float) -> list[Capture]:
        rec = self.recording
        if self._k >= rec.n_captures:
            self.ended = True
            return []
        k = self._k
        self._k += 1
        t = float(rec.t_s[k])
        arrival = self._pacer.wait(t) if self._pacer is not None else math.nan
        fp = float(rec.fp_index[k])
        return [
            Capture(
                device_id=0,
                channel=int(rec.channel[k]),
                t_s=t,
                fp_index=fp,
                cir=np.ascontiguousarray(rec.cir[k], dtype=np.complex64),
                arrival_s=arrival,
                seq=k,
                rx_timestamp=-1,
                flags=0 if math.isnan(fp) else 1,
                sample_format=3,
                window_start=0,
                preamble_symbols=0,
            )
        ]
