"""Ranging error metrics of a distance track against ground truth (paper section VI).

Pure numpy. Everything works on plain arrays so that it can be tested with hand-made cases;
the experiment runner feeds it the columns of a ``Track`` and of a ``GroundTruth``.

Definitions (all errors in metres internally, statistics reported in cm):

- **Truth at a track row**: linear interpolation of the ground truth at the row's ``t_s``.
  A row whose time lies outside the truth's time span, or between two truth samples of which
  one is NaN (target lost by the motion-capture system), has no truth and is excluded.
- **Signed error** ``e = estimate - truth``; **absolute error** ``|e|``.
- **Excluded rows**: no truth (above), a NaN estimate (the filter is not initialised yet, no
  detection so far), and the first moving second: ``t < onset + exclude_s`` where the motion
  onset is the first time the truth has moved more than ``onset_threshold_m`` (1 cm) from its
  first finite value, or the truth's start for a static scene (paper section V: "the first
  moving second of each trajectory is excluded to allow the particle filter to converge").
- **ErrorStats**, from the pooled errors of all rows (and all runs, all recordings):
  ``MAE`` = mean |e|, ``MedAE`` = median |e|, ``AE90`` = 90th percentile of |e| (linear
  interpolation between order statistics, numpy's default), and
  ``Std`` = **standard deviation of the signed error** (population, ddof = 0).

Why Std is the spread of the signed error and not of |e|: for any error sample
``std(|e|)^2 = RMSE^2 - MAE^2`` and ``std(e)^2 = RMSE^2 - bias^2 >= std(|e|)^2``. The paper's
PF (A+D) row has MedAE/MAE = 0.72 and AE90/MAE = 2.02, the ratios of a zero-mean Gaussian
(0.85 and 2.06 would be exact; its |e| is half-normal), for which ``std(e) = 1.25 MAE`` = 4.1 cm
and ``std(|e|) = 0.76 MAE`` = 2.5 cm; the paper reports 3.89 cm, close to the signed reading
and far from the absolute one. The full system (MAE 2.48, Std 3.39: Std/MAE = 1.37) likewise
needs Laplace-like tails under the signed reading (1.41) but much heavier tails under the
absolute one (~1.0 for Laplace). ``ErrorStats`` also carries ``std_abs_cm``, ``rmse_cm`` and
``bias_cm`` so either reading can be compared.

Speed bins follow the per-channel phase-ambiguity limits ``v_max = lambda / (4 dt)``
(paper eq. vmax) with ``dt`` the per-channel capture period (1/62.5 Hz in the paper): 0.586 m/s
for channel 9 and 0.722 m/s for channel 5. They are computed from the wavelengths here, never
hard-coded. The truth's instantaneous speed is the absolute finite-difference derivative of the
truth, smoothed by a centred moving average over ``smooth_s`` (50 ms).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from ..constants import CHANNEL_CENTER_FREQUENCY_HZ, wavelength_m
from ..io.recording import GroundTruth

#: Per-channel capture rate of the paper's recordings (125 Hz interleaved over two channels).
PAPER_PER_CHANNEL_RATE_HZ = 62.5


@dataclass(frozen=True)
class ErrorStats:
    """Error statistics in cm of a pool of signed errors (see the module docstring)."""

    mae_cm: float
    medae_cm: float
    ae90_cm: float
    std_cm: float
    n: int
    rmse_cm: float = math.nan
    std_abs_cm: float = math.nan
    bias_cm: float = math.nan

    @classmethod
    def from_errors(cls, signed_error_m: np.ndarray | Sequence[float]) -> ErrorStats:
        """Statistics of signed errors in metres; NaNs are dropped. Empty: all NaN, n = 0."""
        e = np.asarray(signed_error_m, dtype=np.float64).ravel()
        e = e[np.isfinite(e)]
        if e.size == 0:
            nan = math.nan
            return cls(nan, nan, nan, nan, 0, nan, nan, nan)
        a = np.abs(e)
        cm = 100.0
        return cls(
            mae_cm=float(np.mean(a) * cm),
            medae_cm=float(np.median(a) * cm),
            ae90_cm=float(np.percentile(a, 90.0) * cm),
            std_cm=float(np.std(e) * cm),
            n=int(e.size),
            rmse_cm=float(np.sqrt(np.mean(e * e)) * cm),
            std_abs_cm=float(np.std(a) * cm),
            bias_cm=float(np.mean(e) * cm),
        )

    def to_dict(self) -> dict[str, float | int | None]:
        """JSON-friendly dict (NaN becomes None)."""
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in asdict(self).items()
        }


def truth_at(t_s: np.ndarray, truth_t_s: np.ndarray, truth_m: np.ndarray) -> np.ndarray:
    """Linear interpolation of the truth at ``t_s``; NaN outside the truth's span and wherever
    an interpolation neighbour is NaN (``GroundTruth.distance_at``). ``truth_t_s`` must be
    non-decreasing."""
    gt_t = np.asarray(truth_t_s, dtype=np.float64).ravel()
    gt_d = np.asarray(truth_m, dtype=np.float64).ravel()
    if gt_t.shape != gt_d.shape:
        raise ValueError(f"truth_t_s and truth_m differ in length: {gt_t.size} vs {gt_d.size}")
    return GroundTruth(gt_t, gt_d).distance_at(t_s)


def motion_onset_s(truth_t_s: np.ndarray, truth_m: np.ndarray, threshold_m: float = 0.01) -> float:
    """First truth time at which ``|d - d_start| > threshold_m`` (``d_start``: the first finite
    truth value); the first finite truth time if the truth never moves (static scene). NaN if
    the truth holds no finite value."""
    gt_t = np.asarray(truth_t_s, dtype=np.float64).ravel()
    gt_d = np.asarray(truth_m, dtype=np.float64).ravel()
    finite = np.flatnonzero(np.isfinite(gt_d) & np.isfinite(gt_t))
    if finite.size == 0:
        return math.nan
    start = gt_d[finite[0]]
    moved = finite[np.abs(gt_d[finite] - start) > threshold_m]
    return float(gt_t[moved[0]] if moved.size else gt_t[finite[0]])


def truth_speed_mps(
    truth_t_s: np.ndarray, truth_m: np.ndarray, smooth_s: float = 0.05
) -> np.ndarray:
    """Instantaneous speed |dd/dt| of the truth at its own samples: central finite differences
    (``np.gradient`` on the sample times), then a centred moving average over ``smooth_s``
    (window of ``max(1, round(smooth_s / median dt))`` samples, odd, NaN-aware: the mean of
    the finite values present). NaN where no finite neighbour exists."""
    gt_t = np.asarray(truth_t_s, dtype=np.float64).ravel()
    gt_d = np.asarray(truth_m, dtype=np.float64).ravel()
    n = gt_t.size
    if n < 2:
        return np.full(n, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.abs(np.gradient(gt_d, gt_t))
    dt = np.diff(gt_t)
    dt = dt[dt > 0]
    if dt.size == 0:
        return np.full(n, np.nan)
    w = max(1, int(round(smooth_s / float(np.median(dt)))))
    if w % 2 == 0:
        w += 1
    if w == 1:
        return v
    finite = np.isfinite(v)
    vv = np.where(finite, v, 0.0)
    kernel = np.ones(w)
    s = np.convolve(vv, kernel, mode="same")
    c = np.convolve(finite.astype(np.float64), kernel, mode="same")
    with np.errstate(invalid="ignore", divide="ignore"):
        out = s / c
    out[c == 0] = np.nan
    return out


def ambiguity_limits_mps(
    center_frequencies_hz: Mapping[int, float] | None = None,
    per_channel_rate_hz: float = PAPER_PER_CHANNEL_RATE_HZ,
) -> dict[int, float]:
    """Per-channel phase-ambiguity speed ``lambda_c / (4 dt)``, ``dt = 1 / per_channel_rate_hz``
    (a bistatic path changes by twice the distance change). Default channels: 5 and 9."""
    freqs = (
        dict(center_frequencies_hz)
        if center_frequencies_hz
        else {c: CHANNEL_CENTER_FREQUENCY_HZ[c] for c in (5, 9)}
    )
    dt = 1.0 / per_channel_rate_hz
    return {int(c): wavelength_m(f) / (4.0 * dt) for c, f in sorted(freqs.items())}


@dataclass(frozen=True)
class SpeedBin:
    """Half-open speed interval ``[low_mps, high_mps)`` with a label."""

    label: str
    low_mps: float
    high_mps: float

    def contains(self, speed_mps: np.ndarray) -> np.ndarray:
        s = np.asarray(speed_mps, dtype=np.float64)
        return (s >= self.low_mps) & (s < self.high_mps)


def speed_bins(limits_mps: Mapping[int, float] | None = None) -> list[SpeedBin]:
    """Speed bins delimited by the sorted ambiguity limits: below the lowest (unambiguous),
    between consecutive limits (ambiguous for the channels whose limit is below), above the
    highest (ambiguous for all)."""
    lim = dict(limits_mps) if limits_mps else ambiguity_limits_mps()
    edges = sorted(set(lim.values()))
    bounds = [0.0, *edges, math.inf]
    bins = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        if lo == 0.0:
            label = f"< {hi:.2f} m/s"
        elif math.isinf(hi):
            label = f"> {lo:.2f} m/s"
        else:
            label = f"{lo:.2f}-{hi:.2f} m/s"
        bins.append(SpeedBin(label, lo, hi))
    return bins


@dataclass(frozen=True)
class TrackErrors:
    """Per-row errors of one track; ``valid`` marks the rows that enter the statistics."""

    t_s: np.ndarray
    estimate_m: np.ndarray
    truth_m: np.ndarray
    error_m: np.ndarray
    speed_mps: np.ndarray
    valid: np.ndarray
    onset_s: float

    @property
    def valid_error_m(self) -> np.ndarray:
        return self.error_m[self.valid]

    @property
    def valid_speed_mps(self) -> np.ndarray:
        return self.speed_mps[self.valid]

    def stats(self) -> ErrorStats:
        return ErrorStats.from_errors(self.valid_error_m)


def track_errors(
    t_s: np.ndarray,
    estimate_m: np.ndarray,
    truth_t_s: np.ndarray,
    truth_m: np.ndarray,
    *,
    exclude_s: float = 1.0,
    onset_threshold_m: float = 0.01,
    smooth_s: float = 0.05,
) -> TrackErrors:
    """Errors of a track (rows ``t_s``, ``estimate_m``) against the truth; see the module
    docstring for the exclusions. ``exclude_s = 0`` keeps the first moving second."""
    t = np.asarray(t_s, dtype=np.float64).ravel()
    est = np.asarray(estimate_m, dtype=np.float64).ravel()
    if t.shape != est.shape:
        raise ValueError(f"t_s and estimate_m differ in length: {t.size} vs {est.size}")
    if exclude_s < 0:
        raise ValueError(f"exclude_s must be >= 0, got {exclude_s}")
    truth = truth_at(t, truth_t_s, truth_m)
    err = est - truth
    onset = motion_onset_s(truth_t_s, truth_m, onset_threshold_m)
    speed_gt = truth_speed_mps(truth_t_s, truth_m, smooth_s)
    speed = truth_at(t, truth_t_s, speed_gt)
    valid = np.isfinite(err)
    if math.isfinite(onset):
        valid &= t >= onset + exclude_s
    else:
        valid[:] = False
    return TrackErrors(t, est, truth, err, speed, valid, onset)


def stats_by_speed(
    errors_m: np.ndarray, speed_mps: np.ndarray, bins: Sequence[SpeedBin]
) -> dict[str, ErrorStats]:
    """ErrorStats of the errors whose truth speed falls in each bin (NaN speeds in none)."""
    e = np.asarray(errors_m, dtype=np.float64).ravel()
    s = np.asarray(speed_mps, dtype=np.float64).ravel()
    if e.shape != s.shape:
        raise ValueError(f"errors and speeds differ in length: {e.size} vs {s.size}")
    return {b.label: ErrorStats.from_errors(e[b.contains(s)]) for b in bins}


__all__ = [
    "PAPER_PER_CHANNEL_RATE_HZ",
    "ErrorStats",
    "SpeedBin",
    "TrackErrors",
    "ambiguity_limits_mps",
    "motion_onset_s",
    "speed_bins",
    "stats_by_speed",
    "track_errors",
    "truth_at",
    "truth_speed_mps",
]
