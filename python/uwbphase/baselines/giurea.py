"""Giurea et al. (arXiv 2512.01018) peak detection, re-implemented as the paper's baseline.

Steps (shared/reference/baselines.md): amplitude |CIR|, every local maximum is a candidate;
the first samples of the CIR are the noise floor (excluded from the search, used for the SNR);
candidates are filtered by peak width, peak prominence and SNR against that floor; the
strongest survivor is the target. The AoA-based stages need several receive antennas and are
left out, as in the paper. As in the paper's re-implementation it runs on the same 4x spline
upsampled magnitude, LOS reference and bistatic geometry as the main pipeline, so the
comparison isolates the peak selection.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks

from .. import signal
from ..channels import select_channels
from ..config import PipelineConfig
from ..geometry import distance_from_path_m, path_from_excess_delay_m


@dataclass(frozen=True)
class GiureaConfig:
    """Thresholds of the baseline.

    "Parameters were tuned to our configuration" (paper): tuned once, by MAE, on the
    simulator's traj1-approach (its default seed 1) over prominence
    {1.5, 2, 3, 5, 7, 10, 15, 20, 30} x width {0.3 .. 1.6} bins x SNR {4 .. 12} dB; the SNR
    threshold never bound once the prominence was 5x the floor or more. Not re-tuned per scene.
    """

    #: leading CIR samples taken as the noise floor
    noise_samples: int = 4
    #: minimum peak width at half prominence, CIR bins
    min_width_bins: float = 1.0
    #: minimum prominence, as a multiple of the noise floor amplitude
    min_prominence: float = 15.0
    #: minimum SNR against the noise floor, dB (20 log10 of the amplitude ratio)
    min_snr_db: float = 10.0


class GiureaDetector:
    """Per-capture amplitude baseline with the Ranger's batch interface (stage-A outputs)."""

    def __init__(
        self,
        channels: Mapping[int, float],
        tx_position_m,
        rx_position_m,
        cir_sample_period_s: float,
        config: PipelineConfig | None = None,
        baseline: GiureaConfig | None = None,
        target_normal=None,
    ) -> None:
        self.config = config or PipelineConfig()
        self.baseline = baseline or GiureaConfig()
        self.channels = {int(c): float(f) for c, f in channels.items()}
        self.tx = np.asarray(tx_position_m, dtype=np.float64)
        self.rx = np.asarray(rx_position_m, dtype=np.float64)
        self.ts = float(cir_sample_period_s)
        # the target plane's normal, as the Ranger takes it (config, else recording, else +x)
        self.target_normal = self.config.radar.target_normal_for(target_normal)
        self._prev_excess_bins: dict[int, float] = {}

    @classmethod
    def for_recording(
        cls, recording, config: PipelineConfig | None = None, channels: Sequence[int] | None = None
    ) -> GiureaDetector:
        return cls(
            select_channels(recording, channels),
            recording.tx_position_m,
            recording.rx_position_m,
            recording.cir_sample_period_s,
            config,
            target_normal=getattr(recording, "target_normal", None),
        )

    def _coarse_m(self, excess_bins: float) -> float:
        # L = |tx - rx| + c (tau_peak - tau_LOS); d = d(L)
        path = path_from_excess_delay_m(excess_bins * self.ts, self.tx, self.rx)
        return float(distance_from_path_m(path, self.tx, self.rx, self.target_normal))

    def process_batch(self, cir, fp_index, channel, t_s) -> dict[str, np.ndarray]:
        cfg, b = self.config, self.baseline
        f = cfg.upsample.factor
        up = signal.upsample(np.asarray(cir), f)
        n = up.shape[0]
        out = {
            name: np.full(n, np.nan)
            for name in (
                "distance_m",
                "velocity_mps",
                "coarse_distance_m",
                "std_m",
                "snr_db",
                "confidence",
                "dphi_rad",
                "los_position_bins",
                "target_position_bins",
            )
        }
        out["t_s"] = np.asarray(t_s, dtype=np.float64).copy()
        out["channel"] = np.asarray(channel, dtype=np.uint8).copy()
        out["detected"] = np.zeros(n, dtype=bool)
        out["phase_used"] = np.zeros(n, dtype=bool)
        out["state"] = np.zeros(n, dtype=np.uint8)  # set per capture below
        noise_cells = max(1, (b.noise_samples - 1) * f + 1)
        for i in range(n):
            a = np.abs(up[i])
            _, los_pos = signal.find_los(
                up[i],
                f,
                float(fp_index[i]),
                cfg.los.before_bins,
                cfg.los.after_bins,
                cfg.los.relative_threshold,
            )
            out["los_position_bins"][i] = los_pos
            floor = float(np.mean(a[:noise_cells]))
            peaks, props = find_peaks(
                a, prominence=b.min_prominence * floor, width=b.min_width_bins * f
            )
            pos = peaks / f
            with np.errstate(divide="ignore"):
                snr = (
                    20.0 * np.log10(a[peaks] / floor) if floor > 0 else np.full(peaks.size, np.inf)
                )
            ok = (
                (peaks >= noise_cells)
                & (pos >= los_pos + cfg.los.exclusion_bins)
                & (snr >= b.min_snr_db)
            )
            ch = int(channel[i])
            if ok.any():
                best = np.flatnonzero(ok)[np.argmax(a[peaks[ok]])]
                excess = float(pos[best] - los_pos)
                coarse = self._coarse_m(excess)
                if cfg.max_distance_m is None or coarse <= cfg.max_distance_m:
                    self._prev_excess_bins[ch] = excess
                    out["detected"][i] = True
                    out["snr_db"][i] = snr[best]
            excess = self._prev_excess_bins.get(ch, math.nan)
            # no filter, so no health: tracking when this capture detected, coasting on the
            # previous excess delay, acquiring before any detection
            out["state"][i] = 1 if out["detected"][i] else (2 if math.isfinite(excess) else 0)
            if math.isfinite(excess):
                out["target_position_bins"][i] = los_pos + excess
                out["coarse_distance_m"][i] = out["distance_m"][i] = self._coarse_m(excess)
        return out


__all__ = ["GiureaConfig", "GiureaDetector"]
