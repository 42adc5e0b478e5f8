"""What a live run counts, and its status and summary lines.

Latency is measured from a capture's arrival on the host (the time its last bytes were read,
``Capture.arrival_s``; the time it was queued when the source has no arrival time, as a fast
replay) to the moment its estimate has left every sink.
"""

from __future__ import annotations

import math
import time
from collections import Counter, deque
from typing import Any

import numpy as np

from ..sources.capture import CORRUPT_KINDS

_STATE_NAMES = ("acquiring", "tracking", "coasting", "lost")


def state_name(state: int) -> str:
    return _STATE_NAMES[state] if 0 <= state < len(_STATE_NAMES) else f"state {state}"


class LiveStats:
    """Counters of one run (updated by the tracking thread; read by anyone)."""

    def __init__(self, latency_window: int = 4096) -> None:
        self.start_s = time.monotonic()
        self.captures = Counter()  # by channel
        self.estimates = 0
        self.dropped_backpressure = 0
        self.rejected = 0  # captures the tracker refused (unknown channel, bad samples)
        self.source: dict[str, int] = {}
        self.queue_depth = 0
        self.latency_s: deque[float] = deque(maxlen=latency_window)
        self.last: dict[int, Any] = {}  # device id -> its last estimate
        self.states = Counter()  # (device, state) transitions seen, for the summary
        self._rate_mark: tuple[float, Counter] = (self.start_s, Counter())

    @property
    def corrupt(self) -> int:
        return sum(int(self.source.get(k, 0)) for k in CORRUPT_KINDS)

    def record(self, est: Any, latency_s: float) -> None:
        self.estimates += 1
        self.captures[est.channel] += 1
        if math.isfinite(latency_s):
            self.latency_s.append(latency_s)
        prev = self.last.get(est.device_id)
        if prev is None or prev.state != est.state:
            self.states[state_name(est.state)] += 1
        self.last[est.device_id] = est

    def latency_ms(self, q: float) -> float:
        if not self.latency_s:
            return math.nan
        return 1e3 * float(np.percentile(np.fromiter(self.latency_s, float), q))

    def rates(self) -> dict[int, int]:
        """Captures per second by channel since the previous call (the status line's: about
        a second; counted here, not per capture, so that tracking pays nothing for it)."""
        now, counts = time.monotonic(), Counter(self.captures)
        (then, before), self._rate_mark = self._rate_mark, (now, counts)
        if now <= then:
            return {}
        return {ch: round((n - before[ch]) / (now - then)) for ch, n in sorted(counts.items())}

    def _tracks(self) -> str:
        parts = []
        for dev, est in sorted(self.last.items()):
            d = f"{est.distance_m:.3f} m" if math.isfinite(est.distance_m) else "-"
            parts.append(f"dev {dev} {state_name(est.state)} {d}")
        return ", ".join(parts) or "no estimate yet"

    def status_line(self) -> str:
        rates = " ".join(f"ch{c} {n}/s" for c, n in self.rates().items()) or "0/s"
        return (
            f"{rates} | dropped {self.dropped_backpressure} corrupt {self.corrupt} "
            f"| queue {self.queue_depth} | latency p50 {self.latency_ms(50):.2f} "
            f"p99 {self.latency_ms(99):.2f} ms | {self._tracks()}"
        )

    def summary_line(self) -> str:
        elapsed = time.monotonic() - self.start_s
        per_ch = ", ".join(f"ch{c} {n}" for c, n in sorted(self.captures.items())) or "none"
        src = self.source
        return (
            f"live: {self.estimates} captures in {elapsed:.1f} s ({per_ch}); "
            f"dropped {self.dropped_backpressure} (backpressure), "
            f"{int(src.get('frames_missing', 0))} missing on the link, "
            f"corrupt {self.corrupt}, rejected {self.rejected}, "
            f"{int(src.get('reconnects', 0))} reconnects; "
            f"latency p50 {self.latency_ms(50):.2f} p99 {self.latency_ms(99):.2f} ms; "
            f"{self._tracks()}"
        )
