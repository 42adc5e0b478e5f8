"""Range calibration: per-channel offsets of the coarse distance from a static recording.

A real radar's coarse range is biased by centimetres: the antennas' group delay, the pulse's
shape (the CFAR peak of a band-limited pulse is not its centre of energy), the chips' RX/TX
delays. With the target held at a known distance ``D``, the offset of channel ``c`` is the
median of ``z - D`` over its captures' stage-A coarse distances ``z`` that are the target's
(within :data:`TARGET_GATE_M` of ``D``: a clutter peak elsewhere is not the target). The
pipeline then subtracts it from every coarse distance of that channel (``[calibration]
range_offset_m``). Medians, not means: a few captures on a neighbouring reflection must not
move the offset.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace

import numpy as np

from .config import CalibrationConfig, PipelineConfig
from .errors import InputError

#: Coarse distances within this of the known distance are the target's, m (two CIR bins of
#: distance: a bias is centimetres, a neighbouring reflection decimetres away).
TARGET_GATE_M = 0.3
#: Fewest target detections per channel for an offset.
MIN_DETECTIONS = 20
#: A spread (1.4826 MAD) above this says the scene was not static, m.
STATIC_SPREAD_M = 0.05


@dataclass(frozen=True)
class ChannelOffset:
    """One channel's calibration: offset (m), detections used, their robust spread (m)."""

    channel: int
    offset_m: float
    n: int
    spread_m: float


def channel_offsets(
    source, distance_m: float, config: PipelineConfig | None = None
) -> list[ChannelOffset]:
    """The offsets of every channel of ``source`` (a Recording, reader or path) at the known
    ``distance_m``; InputError when a channel has too few target detections."""
    from .pipeline import track

    if not (isinstance(distance_m, (int, float)) and math.isfinite(distance_m) and distance_m > 0):
        raise InputError(f"distance: expected a positive distance in metres, got {distance_m!r}")
    # stage A on the plain cell-averaging CFAR: its highest-SNR peak is the target's when the
    # target is the strongest echo, while the side test can pick the robot's own floor echo
    # near the LOS (docs/robustness.md); the peak's position, the bias measured, is the same
    cfg = config or PipelineConfig()
    cfg = cfg.replace(calibration=CalibrationConfig(), cfar=replace(cfg.cfar, side_ratio=0.0))
    trk = track(source, cfg, stages="A")
    out = []
    for c in sorted(set(int(x) for x in np.unique(trk.channel))):
        z = trk.coarse_distance_m[(trk.channel == c) & trk.detected]
        near = z[np.abs(z - distance_m) <= TARGET_GATE_M]
        if near.size < MIN_DETECTIONS:
            raise InputError(
                f"channel {c}: only {near.size} detections within {TARGET_GATE_M} m of "
                f"{distance_m} m (of {z.size}); is the target at that distance?"
            )
        e = near - distance_m
        med = float(np.median(e))
        spread = float(1.4826 * np.median(np.abs(e - med)))
        out.append(ChannelOffset(c, med, int(near.size), spread))
    return out


def calibration_toml(offsets: list[ChannelOffset], recording: str, distance_m: float) -> str:
    """A config fragment that ``--config`` takes (with a header saying where it came from)."""
    table = ", ".join(f"{o.channel} = {o.offset_m!r}" for o in offsets)
    lines = [
        f"# uwbphase calibrate {os.path.basename(recording)} --distance {distance_m}",
        *(
            f"# channel {o.channel}: offset {100 * o.offset_m:+.2f} cm from {o.n} detections, "
            f"spread {100 * o.spread_m:.2f} cm"
            for o in offsets
        ),
        "[calibration]",
        f"range_offset_m = {{{table}}}",
    ]
    return "\n".join(lines) + "\n"


__all__ = ["ChannelOffset", "calibration_toml", "channel_offsets"]
