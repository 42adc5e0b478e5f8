"""Which of a recording's channels a run uses (the pipeline's Ranger and the baselines alike)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from .errors import InputError


def select_channels(recording, channels: Sequence[int] | None) -> dict[int, float]:
    """Channel number -> centre frequency of the recording's channels to use (all by default)."""
    if not isinstance(getattr(recording, "channels", None), Mapping):
        raise InputError(f"expected a Recording or RecordingReader, got {recording!r:.60}")
    available = {int(c): float(f) for c, f in recording.channels.items()}
    if channels is None:
        return {c: available[c] for c in sorted(available)}
    missing = [c for c in channels if int(c) not in available]
    if missing:
        raise InputError(f"channels {missing} not in the recording (it has {sorted(available)})")
    return {int(c): available[int(c)] for c in channels}


__all__ = ["select_channels"]
