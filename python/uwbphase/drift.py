"""Static phase-drift analysis (the paper's section VI-A).

For a static scene the true phase change between consecutive captures of a channel is zero.
The raw phase of a reflection tap, angle(h[target]), carries each capture's oscillator offset
and CFO drift and is spread over (-pi, pi]; the LOS-referenced phase
angle(h[target] * conj(h[LOS])) cancels them and stays near zero. The target tap is placed
relative to each capture's LOS peak (the CIR window moves between captures), either at a given
offset or at the strongest reflection of the LOS-aligned mean magnitude profile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _core
from .config import PipelineConfig
from .errors import InputError
from .phase import los_referenced_phase_rad, phase_change_rad


def _abs_quantile(field_name: str, q: float) -> property:
    """A read-only property: the q-quantile of |field|, rad (NaN for no phase change)."""

    def get(self) -> float:
        x = getattr(self, field_name)
        return float(np.quantile(np.abs(x), q)) if x.size else math.nan

    return property(get, doc=f"{q:.0%} quantile of |{field_name}|, rad")


@dataclass(frozen=True)
class ChannelDrift:
    """Inter-capture phase change of one channel at the target tap."""

    channel: int
    target_offset_bins: float
    t_s: np.ndarray
    raw_dphi_rad: np.ndarray
    corrected_dphi_rad: np.ndarray

    @property
    def n(self) -> int:
        return int(self.raw_dphi_rad.size)

    raw_median_rad = _abs_quantile("raw_dphi_rad", 0.5)
    raw_p90_rad = _abs_quantile("raw_dphi_rad", 0.9)
    corrected_median_rad = _abs_quantile("corrected_dphi_rad", 0.5)
    corrected_p90_rad = _abs_quantile("corrected_dphi_rad", 0.9)


@dataclass(frozen=True)
class DriftResult:
    channels: dict[int, ChannelDrift]

    def to_json(self) -> dict:
        """The shape `uwbphase drift --json` prints (docs/cli.md)."""
        return {
            "channels": {
                str(c): {
                    "raw_median_rad": d.raw_median_rad,
                    "raw_p90_rad": d.raw_p90_rad,
                    "corrected_median_rad": d.corrected_median_rad,
                    "corrected_p90_rad": d.corrected_p90_rad,
                    "n": d.n,
                    "target_offset_bins": d.target_offset_bins,
                }
                for c, d in sorted(self.channels.items())
            }
        }


def _strongest_offset_cells(u: np.ndarray, los_cell: np.ndarray, min_cells: int) -> int:
    """Offset (cells after the LOS cell) of the highest peak of the LOS-aligned mean magnitude.

    Aligning on each capture's LOS peak and averaging |u| over captures makes the static
    reflections stand out of the noise; the strongest one beyond the LOS main lobe is the tap.
    """
    max_cells = u.shape[1] - 1 - int(los_cell.max())
    if max_cells <= min_cells:
        return -1
    offsets = np.arange(min_cells, max_cells + 1)
    rows = np.arange(u.shape[0])[:, None]
    profile = np.abs(u[rows, los_cell[:, None] + offsets[None, :]]).mean(axis=0)
    # a reflection is a local maximum of the profile: the LOS pulse's decaying tail at the
    # start of the window is not one
    k = np.arange(1, profile.size - 1)
    peaks = k[(profile[k] >= profile[k - 1]) & (profile[k] > profile[k + 1])]
    if peaks.size == 0:
        return -1
    return int(offsets[peaks[np.argmax(profile[peaks])]])


def analyze_drift(
    recording, target_offset_bins: float | None = None, config: PipelineConfig | None = None
) -> DriftResult:
    """Raw and LOS-referenced inter-capture phase change per channel of a static recording."""
    cfg = config or PipelineConfig()
    f = cfg.upsample.factor
    if target_offset_bins is not None and not (
        math.isfinite(target_offset_bins) and target_offset_bins > 0
    ):
        raise InputError(
            f"target offset: expected a positive number of samples, got {target_offset_bins}"
        )
    result: dict[int, ChannelDrift] = {}
    for ch in sorted(int(c) for c in np.unique(recording.channel)):
        idx = np.flatnonzero(recording.channel == ch)
        if idx.size < 2:
            continue
        cir = np.ascontiguousarray(recording.cir[idx], dtype=np.complex128)
        u = _core.upsample(cir, f)
        los = [
            _core.find_los(
                row,
                f,
                float(fp),
                cfg.los.before_bins,
                cfg.los.after_bins,
                cfg.los.relative_threshold,
            )
            for row, fp in zip(u, recording.fp_index[idx], strict=True)
        ]
        los_cell = np.array([c for c, _ in los], dtype=np.int64)
        if target_offset_bins is not None:
            offset_cells = int(round(target_offset_bins * f))
        else:
            offset_cells = _strongest_offset_cells(
                u, los_cell, int(math.ceil(cfg.los.exclusion_bins * f))
            )
        if offset_cells < 0:
            continue
        cell = np.clip(los_cell + offset_cells, 0, u.shape[1] - 1)
        rows = np.arange(idx.size)
        target = u[rows, cell]
        raw = np.angle(target)
        # phi = angle(h_target conj(h_LOS)): the oscillator terms common to both taps cancel
        corrected = los_referenced_phase_rad(target, u[rows, los_cell])
        result[ch] = ChannelDrift(
            channel=ch,
            target_offset_bins=offset_cells / f,
            t_s=np.asarray(recording.t_s[idx][1:], dtype=np.float64),
            raw_dphi_rad=phase_change_rad(raw),
            corrected_dphi_rad=phase_change_rad(corrected),
        )
    return DriftResult(result)


__all__ = ["ChannelDrift", "DriftResult", "analyze_drift"]
