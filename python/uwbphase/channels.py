"""Which of a recording's channels a run uses (the pipeline's Ranger and the baselines alike)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from .errors import InputError


def _channel_number(value, what: str = "channel") -> int:
    """An integral channel number (5 or np.uint8(5) or 5.0); 5.7 and True are errors."""
    if isinstance(value, (bool, np.bool_)):
        raise InputError(f"{what}: expected a channel number, got {value!r}")
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)) and float(value).is_integer():
        return int(value)
    raise InputError(f"{what}: expected an integer channel number, got {value!r}")


def select_channels(recording, channels: Sequence[int] | None) -> dict[int, float]:
    """Channel number -> centre frequency of the recording's channels to use (all by default)."""
    if not isinstance(getattr(recording, "channels", None), Mapping):
        raise InputError(f"expected a Recording or RecordingReader, got {recording!r:.60}")
    available = {int(c): float(f) for c, f in recording.channels.items()}
    if channels is None:
        return {c: available[c] for c in sorted(available)}
    if isinstance(channels, (str, bytes, int, np.integer)) or not isinstance(channels, Iterable):
        raise InputError(
            f"channels: expected a list of channel numbers like [5, 9], got {channels!r}"
        )
    numbers = [_channel_number(c, "channels") for c in channels]
    if not numbers:
        raise InputError("channels: expected at least one channel")
    missing = [c for c in numbers if c not in available]
    if missing:
        path = getattr(recording, "path", None)
        where = f"{path}: " if path is not None else ""
        raise InputError(
            f"{where}channels {missing} not in the recording (it has {sorted(available)})"
        )
    return {c: available[c] for c in numbers}


__all__ = ["select_channels"]
