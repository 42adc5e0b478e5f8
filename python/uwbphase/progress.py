"""A dependency-free progress bar on stderr for long work (simulation, tracking, evaluation)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """``bar(done, total)`` redraws one line on a terminal; elsewhere prints only the last line.

    Usable directly as a ``progress(done, total)`` callback.
    """

    def __init__(self, label: str, stream: TextIO | None = None, enabled: bool = True) -> None:
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = time.monotonic()
        self._last_draw = 0.0
        self._finished = False

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled or self._finished:
            return
        now = time.monotonic()
        final = total > 0 and done >= total
        if not final and (not self.tty or now - self._last_draw < 0.1):
            return
        self._last_draw = now
        elapsed = now - self.start
        frac = done / total if total else 1.0
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        width = 28
        filled = int(round(width * frac))
        line = (
            f"{self.label:<18} [{'#' * filled}{'.' * (width - filled)}] {done}/{total} "
            f"{elapsed:5.1f}s" + ("" if final else f" eta {eta:4.0f}s")
        )
        if self.tty:
            self.stream.write("\r" + line + ("\n" if final else ""))
        elif final:
            self.stream.write(line + "\n")
        self.stream.flush()
        self._finished = final


__all__ = ["ProgressBar"]
