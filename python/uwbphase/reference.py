"""Boring numpy twins of every compiled kernel, and of the whole per-capture step.

They follow the Rust core stage for stage (rust/cfar.rs, rust/filter/, rust/pipeline/: where
docs/architecture.md lags behind, the core is the spec) and exist for two reasons: property
tests compare the core against them, and ``uwbphase bench`` measures the core against them.
They are a fair reference, not a straw man: vectorised numpy, the spline as a precomputed
linear operator, log-domain weights, no Python loop over particles, cells or the
acquisition's velocity grid. The filter draws from its own PCG64 (statistically equal to the
core's generators, not draw for draw).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from .config import PARTICLE_FILTER_PARAMS
from .constants import SPEED_OF_LIGHT_AIR_MPS
from .geometry import distance_from_path_m, path_of_plane_m, plane_geometry
from .phase import wrap_rad as wrap
from .signal import Detections  # the production record: the twin returns the same type

TWO_PI = 2.0 * math.pi

# --------------------------------------------------------------------------------------------
# A. Upsampling: natural cubic spline as a linear operator
# --------------------------------------------------------------------------------------------


@lru_cache(maxsize=32)
def spline_operator(m: int, factor: int) -> np.ndarray:
    """Matrix W ((m-1) f + 1, m) with upsampled = W @ samples for a natural cubic spline.

    Unit knot spacing. Second derivatives M solve M_0 = M_{m-1} = 0 and
    M_{i-1} + 4 M_i + M_{i+1} = 6 (y_{i+1} - 2 y_i + y_{i-1}); on [i, i+1] at t = x - i:
    S = (1-t) y_i + t y_{i+1} + ((1-t)^3 - (1-t)) M_i / 6 + (t^3 - t) M_{i+1} / 6.
    """
    if m < 2 or factor < 1:
        raise ValueError(f"spline needs m >= 2 and factor >= 1, got m={m}, factor={factor}")
    eye = np.eye(m)
    second = np.zeros((m, m))
    if m > 2:
        a = 4.0 * np.eye(m - 2) + np.eye(m - 2, k=1) + np.eye(m - 2, k=-1)
        rhs = 6.0 * (eye[2:] - 2.0 * eye[1:-1] + eye[:-2])
        second[1:-1] = np.linalg.solve(a, rhs)
    x = np.arange((m - 1) * factor + 1) / factor
    i = np.minimum(np.floor(x).astype(int), m - 2)
    t = (x - i)[:, None]
    u = 1.0 - t
    return (
        u * eye[i]
        + t * eye[i + 1]
        + (u**3 - u) * second[i] / 6.0
        + (t**3 - t) * second[i + 1] / 6.0
    )


def upsample(cir: np.ndarray, factor: int = 4) -> np.ndarray:
    """Natural cubic spline upsampling of one CIR (1-D) or of rows (2-D), complex128 out."""
    cir = np.asarray(cir)
    wt = spline_operator(cir.shape[-1], factor).T
    # the operator is real: apply it to both parts (no complex copy of the operator per call)
    out = np.empty(cir.shape[:-1] + (wt.shape[1],), dtype=np.complex128)
    out.real = np.real(cir) @ wt
    out.imag = np.imag(cir) @ wt
    return out


# --------------------------------------------------------------------------------------------
# A. CA-CFAR
# --------------------------------------------------------------------------------------------


def smooth(magnitude: np.ndarray, cells: int) -> np.ndarray:
    """Centred moving average over [k - (s-1)//2, k + s//2], clipped, mean of present cells."""
    if cells <= 1:
        return np.asarray(magnitude, dtype=np.float64)
    a = np.asarray(magnitude, dtype=np.float64)
    n = a.size
    c = np.concatenate([[0.0], np.cumsum(a)])
    k = np.arange(n)
    lo = np.clip(k - (cells - 1) // 2, 0, n)
    hi = np.clip(k + cells // 2 + 1, 0, n)
    return (c[hi] - c[lo]) / (hi - lo)


def cfar_noise(
    magnitude: np.ndarray, guard_cells: int, reference_cells: int, side_ratio: float = 0.0
) -> np.ndarray:
    """n[k] = mean of a over [k-G-R, k-G-1] and [k+G+1, k+G+R], clipped; +inf if empty.

    ``side_ratio > 1`` (masking; the mean-ratio test of variability-index CFAR, as
    ``CfarWorkspace::choose_sides``): where both windows have cells and one window's mean
    exceeds ``side_ratio`` times the other's, n[k] is the smaller mean alone. 0 (the default),
    any ratio <= 1 or NaN: cell averaging, the paper.
    """
    a = np.asarray(magnitude, dtype=np.float64)
    n = a.size
    c = np.concatenate([[0.0], np.cumsum(a)])
    k = np.arange(n)
    lag_lo = np.clip(k - guard_cells - reference_cells, 0, n)
    lag_hi = np.clip(k - guard_cells, 0, n)
    lead_lo = np.clip(k + guard_cells + 1, 0, n)
    lead_hi = np.clip(k + guard_cells + reference_cells + 1, 0, n)
    lag_sum, lead_sum = c[lag_hi] - c[lag_lo], c[lead_hi] - c[lead_lo]
    lag_n, lead_n = lag_hi - lag_lo, lead_hi - lead_lo
    count = lag_n + lead_n
    # n[k] = sum / count, clamped at 0 against prefix-sum rounding (as the core)
    ca = np.where(count > 0, np.maximum((lag_sum + lead_sum) / np.maximum(count, 1), 0.0), np.inf)
    if not side_ratio > 1.0:  # (NaN: off)
        return ca
    lag = np.maximum(lag_sum / np.maximum(lag_n, 1), 0.0)
    lead = np.maximum(lead_sum / np.maximum(lead_n, 1), 0.0)
    lo, hi = np.minimum(lag, lead), np.maximum(lag, lead)
    # one side only: CA already is that side
    masked = (lag_n > 0) & (lead_n > 0) & (hi > side_ratio * lo)
    return np.where(masked, lo, ca)


def smallest_of_in(
    noise: np.ndarray,
    magnitude: np.ndarray,
    guard_cells: int,
    reference_cells: int,
    lo: int,
    hi: int,
    min_amplitude: float = 0.0,
) -> np.ndarray:
    """``noise`` with the strongest interior local maximum of cells ``[lo, hi]`` (clipped;
    first on ties) set to the quieter reference window's mean, where both windows have cells
    and the louder one holds an echo stronger than it (``CfarWorkspace::smallest_of_in``: the
    tracked echo, not measured against a stronger echo beside it), if its amplitude is at least
    ``min_amplitude`` (NaN: never)."""
    a = np.asarray(magnitude, dtype=np.float64)
    n = a.size
    out = np.array(noise, dtype=np.float64)
    k = np.arange(max(lo, 1), min(hi + 1, n - 1))
    k = k[(a[k] >= a[k - 1]) & (a[k] > a[k + 1])]
    if k.size == 0:
        return out
    k = int(k[np.argmax(a[k])])
    if not a[k] >= min_amplitude:
        return out
    g, r = guard_cells, reference_cells
    lag_lo, lag_hi = max(k - g - r, 0), max(k - g, 0)
    lead_lo, lead_hi = min(k + g + 1, n), min(k + g + r + 1, n)
    if lag_hi == lag_lo or lead_hi == lead_lo:
        return out  # one side only: CA already is that side
    c = np.concatenate([[0.0], np.cumsum(a)])
    lag = max(c[lag_hi] - c[lag_lo], 0.0) / (lag_hi - lag_lo)
    lead = max(c[lead_hi] - c[lead_lo], 0.0) / (lead_hi - lead_lo)
    quiet, loud = (lag, a[lead_lo:lead_hi]) if lag <= lead else (lead, a[lag_lo:lag_hi])
    if np.any(loud > a[k]):
        out[k] = quiet
    return out


def parabolic_offset(a: np.ndarray, k: np.ndarray) -> np.ndarray:
    """delta = 0.5 (a[k-1] - a[k+1]) / (a[k-1] - 2 a[k] + a[k+1]); 0 at edges/flat; in [-.5, .5]."""
    a = np.asarray(a, dtype=np.float64)
    k = np.asarray(k, dtype=np.int64)
    interior = (k >= 1) & (k <= a.size - 2)
    kk = np.clip(k, 1, max(a.size - 2, 1))
    if a.size < 3:
        return np.zeros(k.shape)
    left, mid, right = a[kk - 1], a[kk], a[kk + 1]
    den = left - 2.0 * mid + right
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(den != 0.0, 0.5 * (left - right) / den, 0.0)
    return np.where(interior, np.clip(delta, -0.5, 0.5), 0.0)


def cfar_detect(
    upsampled: np.ndarray,
    factor: int,
    guard_bins: int = 1,
    reference_bins: int = 6,
    threshold: float = 1.7,
    smoothing: int = 1,
    side_ratio: float = 0.0,
) -> Detections:
    """Every local maximum of the (smoothed) magnitude above threshold x local noise (with the
    side test of :func:`cfar_noise` when ``side_ratio > 1``)."""
    u = np.asarray(upsampled, dtype=np.complex128)
    a = smooth(np.abs(u), smoothing)
    noise = cfar_noise(a, guard_bins * factor, reference_bins * factor, side_ratio)
    return local_maxima(u, a, noise, factor, threshold)


def local_maxima(
    u: np.ndarray, a: np.ndarray, noise: np.ndarray, factor: int, threshold: float
) -> Detections:
    """Candidates: a[k] >= a[k-1], a[k] > a[k+1], a[k] > threshold n[k]; parabola-refined."""
    k = np.arange(1, a.size - 1)
    is_peak = (a[k] >= a[k - 1]) & (a[k] > a[k + 1]) & (a[k] > threshold * noise[k])
    k = k[is_peak]
    delta = parabolic_offset(a, k)
    with np.errstate(divide="ignore"):
        snr_db = 20.0 * np.log10(a[k] / noise[k])
    return Detections(
        index=k.astype(np.int64),
        position_bins=(k + delta) / factor,
        value=u[k],
        amplitude=a[k],
        noise=noise[k],
        snr_db=snr_db,
    )


# --------------------------------------------------------------------------------------------
# A. Merged echoes: two pulses for a peak wider than one (rust/pipeline/merged.rs)
# --------------------------------------------------------------------------------------------

WIDE_PEAK_RATIO = 1.35
MIN_SEPARATION_SIGMAS = 1.25
MIN_AMPLITUDE_RATIO = 0.25
SEARCH_SIGMAS = 2.5
TEMPLATE_SIGMAS = 2.5
WIDTH_TAU_S = 0.32  # s: 20 captures per channel at 62.5 per channel
TRACK_WIDTH_HITS = 50  # a count of hits: the mean's precision
MIN_SIGMA_CELLS, MAX_SIGMA_CELLS = 1.0, 16.0
HWHM_PER_SIGMA = math.sqrt(2.0 * math.log(2.0))  # hwhm = sigma sqrt(2 ln 2)


def leading_half_width_cells(a: np.ndarray, cell: int, centre: float, max_cells: int) -> float:
    """Leading half-width at half maximum, cells from ``centre``: the crossing interpolated
    linearly between the last cell below ``a[cell] / 2`` and the next; NaN past max_cells."""
    h = 0.5 * a[cell]
    stop, k = max(cell - max_cells, 0), cell
    while k > stop and a[k] >= h:
        k -= 1
    if a[k] >= h:
        return math.nan
    return centre - (k + (h - a[k]) / (a[k + 1] - a[k]))


def full_width_cells(a: np.ndarray, cell: int, max_cells: int) -> float:
    """Full width at half maximum, cells; inf if a side stays above half within max_cells."""
    h = 0.5 * a[cell]
    stop_lo, stop_hi = max(cell - max_cells, 0), min(cell + max_cells, a.size - 1)
    lo = hi = cell
    while lo > stop_lo and a[lo] >= h:
        lo -= 1
    while hi < stop_hi and a[hi] >= h:
        hi += 1
    if a[lo] >= h or a[hi] >= h:
        return math.inf
    x_lo = lo + (h - a[lo]) / (a[lo + 1] - a[lo])
    x_hi = hi - (h - a[hi]) / (a[hi - 1] - a[hi])
    return x_hi - x_lo


def _pair_energy(r, rr, e, i1, i2):
    """Q = Re(conj(a1) r1 + conj(a2) r2) of two pulses at i1, i2 (arrays), and a1, a2."""
    rs = rr[np.abs(i2 - i1)]
    det = e * e - rs * rs
    with np.errstate(divide="ignore", invalid="ignore"):
        a1 = (r[i1] * e - r[i2] * rs) / det
        a2 = (r[i2] * e - r[i1] * rs) / det
        q = (np.conj(a1) * r[i1] + np.conj(a2) * r[i2]).real
    return np.where(det > 0.0, q, -np.inf), a1, a2


def vertex_2d(lo, mid, hi) -> tuple[float, float]:
    """Vertex of the quadratic through a 3 x 3 neighbourhood q[1 + d1][1 + d2] of a maximum:
    d = -H^-1 g clipped to [-0.5, 0.5]; H not negative definite: the 1-D parabolas (0 where
    not finite)."""
    q0 = mid[1]
    g1, g2 = 0.5 * (hi[1] - lo[1]), 0.5 * (mid[2] - mid[0])
    h11, h22 = hi[1] - 2.0 * q0 + lo[1], mid[2] - 2.0 * q0 + mid[0]
    h12 = 0.25 * (hi[2] - hi[0] - lo[2] + lo[0])
    det = h11 * h22 - h12 * h12
    if h11 < 0.0 and det > 0.0:
        d1, d2 = -(h22 * g1 - h12 * g2) / det, -(h11 * g2 - h12 * g1) / det
        if math.isfinite(d1) and math.isfinite(d2):
            return min(max(d1, -0.5), 0.5), min(max(d2, -0.5), 0.5)

    def parabola(left: float, right: float) -> float:
        with np.errstate(invalid="ignore"):
            d = float(parabolic_offset(np.array([left, q0, right]), np.array([1]))[0])
        return d if math.isfinite(d) else 0.0  # (a neighbour with no fit, -inf: no offset)

    return parabola(lo[1], hi[1]), parabola(mid[0], mid[2])


def two_pulse_fit(u: np.ndarray, c: int, sigma_cells: float):
    """Least squares of two Gaussian pulses about the merged peak at cell c: ((cell,
    position_cells, amplitude), (...)) or None (rust/pipeline/merged.rs two_pulse_fit)."""
    if not MIN_SIGMA_CELLS <= sigma_cells <= MAX_SIGMA_CELLS:
        return None
    half = math.ceil(TEMPLATE_SIGMAS * sigma_cells)
    search = math.ceil(SEARCH_SIGMAS * sigma_cells)
    min_sep = math.ceil(MIN_SEPARATION_SIGMAS * sigma_cells)
    reach = search + 1 + half
    if c < reach or c + reach >= u.size:
        return None
    first, m = c - search - 1, 2 * search + 3
    g = np.exp(-0.5 * ((np.arange(2 * half + 1) - half) / sigma_cells) ** 2)
    rr = np.array([g[: g.size - min(lag, g.size)] @ g[min(lag, g.size) :] for lag in range(m)])
    r = np.array([g @ u[first + i - half : first + i - half + g.size] for i in range(m)])
    e, centre = rr[0], search + 1
    i1, i2 = np.meshgrid(np.arange(1, centre + 1), np.arange(centre, 2 * search + 2), indexing="ij")
    ok = i2 >= i1 + min_sep
    i1, i2 = i1[ok], i2[ok]  # (row-major: i1 outer, i2 inner, as the core's loops)
    if i1.size == 0:
        return None
    q_all = _pair_energy(r, rr, e, i1, i2)[0]
    b = int(np.argmax(q_all))
    q, j1, j2 = float(q_all[b]), int(i1[b]), int(i2[b])
    single = float(np.max(np.abs(r) ** 2)) / e
    if not q > single:
        return None
    _, a1, a2 = _pair_energy(r, rr, e, np.array(j1), np.array(j2))

    def q_at(k1: int, k2: int) -> float:
        return float(_pair_energy(r, rr, e, np.array(k1), np.array(k2))[0])

    nb = [[q if (k1, k2) == (0, 0) else q_at(j1 + k1, j2 + k2) for k2 in (-1, 0, 1)]
          for k1 in (-1, 0, 1)]  # fmt: skip
    d1, d2 = vertex_2d(*nb)

    def pulse(j: int, d: float, a) -> tuple[int, float, complex]:
        return first + j, first + j + d, complex(a)

    return pulse(j1, d1, a1), pulse(j2, d2, a2)


class MergedEchoes:
    """The pulse width learned per channel from the LOS, and the resolution of wide peaks."""

    def __init__(self, n_slots: int) -> None:
        self.hwhm_bins = [math.nan] * n_slots
        #: per slot: the tracked echo's own width at half maximum (cells), the mean over its
        #: first TRACK_WIDTH_HITS hits, and their count (an extended target is wider than the
        #: LOS, and not two echoes)
        self.track_width_cells = [math.nan] * n_slots
        self.track_width_hits = [0] * n_slots
        #: per detection of the capture, out of the range term: a wide peak left whole, or
        #: the fitted pulse farther from the track's prediction
        self.merged = np.zeros(0, dtype=bool)

    def is_merged(self, idx) -> np.ndarray:
        """Per detection index: out of the range term (False past the capture's)."""
        idx = np.asarray(idx, dtype=np.int64)
        out = np.zeros(idx.shape, dtype=bool)
        inside = idx < self.merged.size
        out[inside] = self.merged[idx[inside]]
        return out

    def forget_track(self) -> None:
        """A new track: its echo's width is learnt again."""
        self.track_width_cells = [math.nan] * len(self.track_width_cells)
        self.track_width_hits = [0] * len(self.track_width_hits)

    def learn_width(
        self, slot: int, magnitude, los_cell: int, los_pos: float, f: int, interval_s: float
    ) -> None:
        """hwhm <- ema(hwhm, the LOS's leading half-width) on the unsmoothed magnitude, weight
        1 - exp(-dt / WIDTH_TAU_S) (dt: the channel's mean capture interval)."""
        max_cells = math.ceil(MAX_SIGMA_CELLS * HWHM_PER_SIGMA)
        hw = leading_half_width_cells(magnitude, los_cell, los_pos * f, max_cells) / f
        if math.isfinite(hw) and hw > 0.0:
            alpha = ema_weight(interval_s, WIDTH_TAU_S)
            self.hwhm_bins[slot] = ema_step(self.hwhm_bins[slot], hw, alpha)

    def resolve(
        self, slot, det: Detections, u, a, noise, f, los_cell, min_pos, threshold, track=None
    ) -> Detections:
        """With a running track (lo, hi, predicted cell), each detection in its gate's cells, at
        pos >= min_pos, its fit's window clear of the LOS's main lobe (from los_cell), wider
        than WIDE_PEAK_RATIO pulses (or than the tracked echo's own width) replaced by the
        two fitted pulses if each passes |a| > threshold n and the weaker has
        MIN_AMPLITUDE_RATIO of the stronger's amplitude; a pulse within the minimum
        separation of another detection dropped (both: the peak kept, marked merged); of a
        split pair, the pulse farther from the predicted cell marked too."""
        self.merged = np.zeros(0, dtype=bool)
        sigma = self.hwhm_bins[slot] * f / HWHM_PER_SIGMA
        if track is None or not MIN_SIGMA_CELLS <= sigma <= MAX_SIGMA_CELLS:
            return det  # (without a running track: the acquisition keeps the plain peaks)
        # the two-pulse model has no LOS term: its window must clear the LOS's main lobe
        half, search = math.ceil(TEMPLATE_SIGMAS * sigma), math.ceil(SEARCH_SIGMAS * sigma)
        first_cell = los_cell + search + 1 + 2 * half
        # wider than WIDE_PEAK_RATIO single pulses, or than the tracked echo has been
        pulse_cells, own = 2.0 * HWHM_PER_SIGMA * sigma, self.track_width_cells[slot]
        wide_cells = WIDE_PEAK_RATIO * (own if own > pulse_cells else pulse_cells)
        max_cells, min_sep = math.ceil(wide_cells), MIN_SEPARATION_SIGMAS * sigma
        lo, hi, predicted = track
        # the tracked echo (the candidate nearest the prediction in the gate) teaches its width
        in_gate = np.flatnonzero((det.index >= lo) & (det.index <= hi))
        if in_gate.size and self.track_width_hits[slot] < TRACK_WIDTH_HITS:
            i = int(in_gate[np.argmin(np.abs(det.index[in_gate] - predicted))])
            # mean <- mean + (w - mean) / n over the finite widths (the first: w)
            w = full_width_cells(a, int(det.index[i]), 4 * max_cells)
            if math.isfinite(w):
                self.track_width_hits[slot] += 1
                mean = w if math.isnan(own) else own
                self.track_width_cells[slot] = mean + (w - mean) / self.track_width_hits[slot]
        wide = [
            bool(det.position_bins[i] >= min_pos)
            and det.index[i] >= first_cell
            and lo <= det.index[i] <= hi
            and full_width_cells(a, int(det.index[i]), max_cells) > wide_cells
            for i in range(det.index.size)
        ]
        if not any(wide):
            return det
        rows, merged = [], []  # (index, position, value, amplitude, noise, snr); wide, whole
        for i in range(det.index.size):
            keep = (
                det.index[i], det.position_bins[i], det.value[i],
                det.amplitude[i], det.noise[i], det.snr_db[i],
            )  # fmt: skip
            split = two_pulse_fit(u, int(det.index[i]), sigma) if wide[i] else None
            if split is None:
                rows.append(keep)
                merged.append(wide[i])
                continue
            mags = [abs(p[2]) for p in split]
            others = np.delete(det.index, i).astype(float)
            free = [bool(np.all(np.abs(others - p[1]) >= min_sep)) for p in split]
            if not (
                min(mags) >= MIN_AMPLITUDE_RATIO * max(mags)
                and all(m > threshold * noise[p[0]] for p, m in zip(split, mags, strict=True))
                and any(free)
            ):
                rows.append(keep)
                merged.append(True)
                continue
            # with a track, the pulse farther from its prediction is the other echo
            far = [abs(p[1] - predicted) > abs(q[1] - predicted) for p, q in (split, split[::-1])]
            for (cell, x, amp), ok, other in zip(split, free, far, strict=True):
                if ok:
                    n = noise[cell]
                    rows.append((cell, x / f, amp, abs(amp), n, 20.0 * math.log10(abs(amp) / n)))
                    merged.append(other)
        self.merged = np.array(merged, dtype=bool)
        cols = list(zip(*rows, strict=True))
        return Detections(
            index=np.array(cols[0], dtype=np.int64),
            position_bins=np.array(cols[1], dtype=np.float64),
            value=np.array(cols[2], dtype=np.complex128),
            amplitude=np.array(cols[3], dtype=np.float64),
            noise=np.array(cols[4], dtype=np.float64),
            snr_db=np.array(cols[5], dtype=np.float64),
        )


# --------------------------------------------------------------------------------------------
# A/B. LOS peak
# --------------------------------------------------------------------------------------------


def find_los(
    upsampled: np.ndarray,
    factor: int,
    fp_index: float = math.nan,
    before_bins: float = 2.0,
    after_bins: float = 4.0,
    relative_threshold: float = 0.5,
    first_peak_fraction: float = 0.0,
) -> tuple[int, float]:
    """(cell, position_bins) of the LOS peak: near fp_index (the window's largest, or with
    first_peak_fraction > 0 its first local maximum of at least that fraction of the largest),
    else the first strong peak."""
    a = np.abs(np.asarray(upsampled))
    n = a.size
    if math.isfinite(fp_index):
        lo = int(np.clip(_round_half_away((fp_index - before_bins) * factor), 0, n - 1))
        hi = int(np.clip(_round_half_away((fp_index + after_bins) * factor), 0, n - 1))
        if hi < lo:
            lo, hi = hi, lo
        cell = lo + int(np.argmax(a[lo : hi + 1]))
        floor = first_peak_fraction * a[cell]
        if floor > 0:
            k = np.arange(max(lo, 1), min(hi, n - 2) + 1)
            peak = (a[k] >= a[k - 1]) & (a[k] > a[k + 1]) & (a[k] >= floor)
            cell = int(k[peak][0]) if peak.any() else cell
    else:
        k = np.arange(1, n - 1)
        strong = (a[k] >= a[k - 1]) & (a[k] > a[k + 1]) & (a[k] >= relative_threshold * a.max())
        cell = int(k[strong][0]) if strong.any() else int(np.argmax(a))
    delta = float(parabolic_offset(a, np.array([cell]))[0])
    return cell, (cell + delta) / factor


def _round_half_away(x: float) -> float:
    """Rust's f64::round: halves away from zero (numpy rounds halves to even)."""
    return math.copysign(math.floor(abs(x) + 0.5), x)


# --------------------------------------------------------------------------------------------
# Reliability (geometry and wrapping: uwbphase.geometry, uwbphase.phase)
# --------------------------------------------------------------------------------------------


def ema_step(avg: float, x: float, alpha: float) -> float:
    """avg <- (1 - alpha) avg + alpha x; the first value (avg NaN) is x (rust/math.rs)."""
    return (1.0 - alpha) * avg + alpha * x if math.isfinite(avg) else x


def ema_weight(dt_s: float, tau_s: float) -> float:
    """alpha = 1 - exp(-dt / tau), dt clamped to [0, tau] (NaN: 0) (rust/math.rs)."""
    dt = min(dt_s, tau_s) if dt_s > 0.0 else 0.0
    return -math.expm1(-dt / tau_s)


class CaptureClock:
    """The mean interval between a stream's captures (rust/pipeline/clock.rs): a running mean
    of the intervals (clamped to 0.1 s; time going backwards is none) over the first 16, an
    exponential average with weight 1/16 after; NaN before the second capture."""

    MEAN_SAMPLES = 16
    MAX_INTERVAL_S = 0.1

    def __init__(self) -> None:
        self.last_t_s = math.nan
        self.interval_s = math.nan
        self.n = 0

    def tick(self, t_s: float) -> None:
        dt = t_s - self.last_t_s
        if dt >= 0.0:
            self.n = min(self.n + 1, self.MEAN_SAMPLES)
            x = min(dt, self.MAX_INTERVAL_S)
            mean = x if math.isnan(self.interval_s) else self.interval_s
            self.interval_s = mean + (x - mean) / self.n
        self.last_t_s = t_s

    def weight(self, tau_s: float) -> float:
        return ema_weight(self.interval_s, tau_s)


def confidence(snr_db, slope_per_db: float = 0.3, midpoint_db: float = 5.0) -> np.ndarray:
    """w = 1 / (1 + exp(-k (SNR - SNR0)))."""
    x = -slope_per_db * (np.asarray(snr_db, float) - midpoint_db)
    return 1.0 / (1.0 + np.exp(np.clip(x, -700.0, 700.0)))


# --------------------------------------------------------------------------------------------
# D. Particle filter pieces
# --------------------------------------------------------------------------------------------


def pf_predict(d, v, dt_s: float, eps_d, eps_v):
    """d' = d + v dt + e_d, v' = v + e_v (constant velocity; noise given, already scaled)."""
    d, v = np.asarray(d, float), np.asarray(v, float)
    return d + v * dt_s + np.asarray(eps_d, float), v + np.asarray(eps_v, float)


def range_log_norm(range_std_m: float, dof: float) -> float:
    """t: log Gamma((nu+1)/2) - log Gamma(nu/2) - 0.5 log(nu pi) - log sigma;
    Gaussian (nu = 0): -log(sigma sqrt(2 pi))."""
    if dof > 0:
        return (
            math.lgamma(0.5 * (dof + 1.0))
            - math.lgamma(0.5 * dof)
            - 0.5 * math.log(dof * math.pi)
            - math.log(range_std_m)
        )
    return -math.log(range_std_m * math.sqrt(TWO_PI))


def pf_log_likelihood_range(
    d,
    z_m,
    weights,
    range_std_m: float,
    dof: float,
    outlier_weight: float = 0.0,
    outlier_density_per_m: float = 1.0,
) -> np.ndarray:
    """log p(z | d) = log sum_k pi_k f(z_k - d; sigma), pi_k = c_k / sum_j c_j.

    f: Student-t, log t_nu(r) = log_norm - (nu+1)/2 log(1 + r^2 / (nu sigma^2)); nu = 0:
    Gaussian, -0.5 r^2 / sigma^2 - log(sigma sqrt(2 pi)). Log-sum-exp over the K terms.
    With ``outlier_weight`` eps > 0, the max-mixture with a uniform density u (1/m):
    max(log(1 - eps) + log sum_k .., log(eps u)) (``RangeMixture::with_outliers``).
    No candidates: zeros (no outlier term either).
    """
    if not 0.0 <= outlier_weight < 1.0:
        raise ValueError(
            f"range_outlier_weight: expected a fraction in [0, 1), got {outlier_weight}"
        )
    d = np.asarray(d, float)
    z = np.atleast_1d(np.asarray(z_m, float))
    c = np.atleast_1d(np.asarray(weights, float))
    if z.size == 0:
        return np.zeros(d.shape)
    log_pi = np.log(c / c.sum())
    r = d[:, None] - z[None, :]
    if dof > 0:
        terms = -0.5 * (dof + 1.0) * np.log1p(r * r / (dof * range_std_m**2))
    else:
        terms = -0.5 * (r / range_std_m) ** 2
    lse = np.logaddexp.reduce(log_pi[None, :] + terms, axis=1)
    ll = range_log_norm(range_std_m, dof) + lse
    if outlier_weight > 0:
        if not outlier_density_per_m > 0:
            raise ValueError(f"outlier density: expected > 0, got {outlier_density_per_m}")
        floor = math.log(outlier_weight * outlier_density_per_m)
        ll = np.maximum(math.log(1.0 - outlier_weight) + ll, floor)
    return ll


def pf_log_likelihood_phase(
    d,
    prev_d,
    dphi_rad: float,
    wavelength_m: float,
    phase_std_rad: float,
    tx,
    rx,
    target_normal=None,
    inlier_probability: float = 1.0,
) -> np.ndarray:
    """-0.5 (wrap(dphi - dphi_pred)/sigma)^2 - log(sigma sqrt(2 pi)), dphi_pred = -2 pi dL / lambda.

    ``L`` is the mirror-image path for the plane with ``target_normal`` (None: +x), unchecked
    like the core's per-particle ``path_m``. Particles whose prev_d is NaN get 0 (no phase term).
    Soft gating, ``inlier_probability`` p_in < 1 (``PhaseLikelihood::with_inlier_probability``):
    the max-mixture max(log p_in + log N_w, log((1 - p_in) / (2 pi))).
    """
    if not 0.0 < inlier_probability <= 1.0:
        raise ValueError(
            f"phase inlier probability: expected a number in (0, 1], got {inlier_probability}"
        )
    d, prev_d = np.asarray(d, float), np.asarray(prev_d, float)
    valid = np.isfinite(prev_d)
    plane = plane_geometry(tx, rx, target_normal)
    pred = (
        -TWO_PI
        * (path_of_plane_m(d, plane) - path_of_plane_m(np.where(valid, prev_d, d), plane))
        / wavelength_m
    )
    r = wrap(dphi_rad - pred)
    ll = -0.5 * (r / phase_std_rad) ** 2 - math.log(phase_std_rad * math.sqrt(TWO_PI))
    if inlier_probability < 1.0:
        floor = math.log((1.0 - inlier_probability) / TWO_PI)
        ll = np.maximum(ll + math.log(inlier_probability), floor)
    return np.where(valid, ll, 0.0)


def pf_normalize(log_w) -> tuple[np.ndarray, float]:
    """w = exp(log_w - logsumexp(log_w)); ESS = 1 / sum w^2."""
    log_w = np.asarray(log_w, float)
    top = np.max(log_w)
    w = np.exp(log_w - top)
    w /= w.sum()
    return w, float(1.0 / np.sum(w * w))


def pf_fixed_point_bits(n: int) -> int:
    """Fraction bits S of the resampling's fixed-point weights: min(51, 62 - bits(n))."""
    return min(51, 62 - min(int(n).bit_length(), 32))


def pf_systematic_resample(w, u0: float) -> np.ndarray:
    """Index of pointer j = first i with N C_i > j 2^S + U0 (last if short).

    In the fixed point of the core (rust/filter/resample.rs): W_i = round(w_i 2^S) (ties to
    even), C = cumsum(W) (exact integers), U0 = floor(u0 2^S); the textbook pointers
    (u0 + j) / N < cumsum(w)[i] with the weights rounded to 2^-S.
    """
    w = np.asarray(w, float)
    n = w.size
    bits = pf_fixed_point_bits(n)
    scale = float(2**bits)
    cum = np.cumsum(np.rint(w * scale).astype(np.uint64), dtype=np.uint64)
    u0_fixed = np.uint64(np.floor(u0 * scale))
    pointers = (np.arange(n, dtype=np.uint64) << np.uint64(bits)) + u0_fixed
    idx = np.searchsorted(np.uint64(n) * cum, pointers, side="right")
    return np.minimum(idx, n - 1).astype(np.int64)


@dataclass(frozen=True)
class Outliers:
    """The outlier components of one update (as ``filter::Outliers``)."""

    #: eps: weight of the uniform range outlier term, in [0, 1)
    range_weight: float = 0.0
    #: u: its density, 1/m (one over the span of observable distances)
    range_density_per_m: float = 1.0
    #: p_in: probability that the phase belongs to the tracked reflection, in (0, 1]
    phase_inlier_probability: float = 1.0


#: no outlier components (the paper)
NO_OUTLIERS = Outliers()


@dataclass
class ReferenceParticleFilter:
    """The filter of docs/architecture.md in numpy (PCG64; not draw-for-draw equal to Rust)."""

    n_particles: int
    wavelengths_m: list[float]
    tx_position_m: np.ndarray
    rx_position_m: np.ndarray
    range_std_m: float = 0.07
    phase_std_rad: float = 0.04
    process_std_m: float = 0.0012
    process_std_mps: float = 0.06
    init_std_m: float = 0.2
    init_std_mps: float = 0.05
    ess_threshold: float = 0.5
    process_noise_ref_dt_s: float = 0.008
    range_dof: float = 3.0
    offset_std_m: float = 0.003
    seed: int = 0
    #: the target plane's normal (None: +x)
    target_normal: tuple[float, float, float] | None = None
    initialized: bool = field(default=False, init=False)

    def __post_init__(self) -> None:
        self.rng = np.random.Generator(np.random.PCG64(self.seed))
        n, k = self.n_particles, len(self.wavelengths_m)
        self.d = np.zeros(n)
        self.v = np.zeros(n)
        self.prev_d = np.full((n, k), np.nan)
        self.log_w = np.zeros(n)
        self.ess = float(n)

    def initialize(self, distance_m: float, velocity_mps: float = 0.0) -> None:
        """d ~ N(z, init_std_m^2), v ~ N(v0, init_std_mps^2), equal weights, prev_d = NaN."""
        self.initialize_with_spread(distance_m, velocity_mps, self.init_std_m, self.init_std_mps)

    def initialize_with_spread(
        self, distance_m: float, velocity_mps: float, sd_m: float, sv_mps: float
    ) -> None:
        """d ~ N(d0, sd^2), v ~ N(v0, sv^2) (a start from a fitted line and its errors)."""
        if not (math.isfinite(distance_m) and math.isfinite(velocity_mps)):
            raise ValueError(f"start: expected finite numbers, got {distance_m}, {velocity_mps}")
        if not (sd_m >= 0 and sv_mps >= 0):
            raise ValueError(f"start spreads: expected numbers >= 0, got {sd_m}, {sv_mps}")
        n = self.n_particles
        self.d = distance_m + sd_m * self.rng.standard_normal(n)
        self.v = velocity_mps + sv_mps * self.rng.standard_normal(n)
        self.prev_d[:] = np.nan
        self.log_w = np.full(n, -math.log(n))
        self.ess = float(n)
        self.initialized = True

    def reset(self) -> None:
        """Forgets the state (a time jump or a lost track) until the next initialisation."""
        self.initialized = False
        self.ess = math.nan

    def constrain(self, d_min_m: float, d_max_m: float, v_max_mps: float) -> None:
        """d into [d_min, d_max], |v| <= v_max (clamps; fmax/fmin ignore NaN as Rust's max)."""
        self.d = np.fmin(np.fmax(self.d, d_min_m), np.fmax(d_max_m, d_min_m))
        self.v = np.fmin(np.fmax(self.v, -v_max_mps), v_max_mps)

    def predict(self, dt_s: float) -> None:
        # e ~ N(0, (sigma sqrt(dt / ref_dt))^2)
        scale = math.sqrt(max(dt_s, 0.0) / self.process_noise_ref_dt_s)
        n = self.n_particles
        eps_d = self.process_std_m * scale * self.rng.standard_normal(n)
        eps_v = self.process_std_mps * scale * self.rng.standard_normal(n)
        self.d, self.v = pf_predict(self.d, self.v, dt_s, eps_d, eps_v)
        if self.offset_std_m > 0:
            # offset diffusion: d += delta, prev_d[:, c] += delta (NaN stays NaN); the
            # increments d - prev_d, and so the phase term, do not see it
            delta = self.offset_std_m * scale * self.rng.standard_normal(n)
            self.d = self.d + delta
            self.prev_d = self.prev_d + delta[:, None]

    def mean_d_m(self) -> float:
        if not self.initialized:
            return math.nan
        w = np.exp(self.log_w)
        return float(np.dot(w / w.sum(), self.d))

    def update(
        self, slot: int, ranges_m, dphi_rad: float, range_weights=None, outliers=NO_OUTLIERS
    ) -> float:
        """ranges_m: one range (NaN: none) or an array of candidates (empty: none)."""
        z = np.atleast_1d(np.asarray(ranges_m, float))
        if z.size == 1 and not np.isfinite(z[0]) and range_weights is None:
            z = z[:0]
        c = (
            np.ones(z.size)
            if range_weights is None
            else np.atleast_1d(np.asarray(range_weights, float))
        )
        return self.update_robust(slot, z, c, dphi_rad, outliers)

    def update_robust(
        self, slot: int, ranges_m, range_weights, dphi_rad: float, outliers: Outliers
    ) -> float:
        """log w += the range max-mixture (K candidates and eps u) + the phase max-mixture
        (p_in N_w and (1 - p_in) / 2 pi); prev_d[slot] = d; normalised. Returns the ESS."""
        ll = pf_log_likelihood_range(
            self.d,
            ranges_m,
            range_weights,
            self.range_std_m,
            self.range_dof,
            outliers.range_weight,
            outliers.range_density_per_m,
        )
        if math.isfinite(dphi_rad):
            ll = ll + pf_log_likelihood_phase(
                self.d,
                self.prev_d[:, slot],
                dphi_rad,
                self.wavelengths_m[slot],
                self.phase_std_rad,
                self.tx_position_m,
                self.rx_position_m,
                self.target_normal,
                outliers.phase_inlier_probability,
            )
        self.prev_d[:, slot] = self.d
        w, self.ess = pf_normalize(self.log_w + ll)
        self.log_w = np.log(np.maximum(w, 1e-300))
        return self.ess

    def estimate(self) -> tuple[float, float, float]:
        if not self.initialized:
            return math.nan, math.nan, math.nan
        w = np.exp(self.log_w)
        w /= w.sum()
        mean_d = float(np.dot(w, self.d))
        mean_v = float(np.dot(w, self.v))
        std_d = float(math.sqrt(max(np.dot(w, (self.d - mean_d) ** 2), 0.0)))
        return mean_d, mean_v, std_d

    def resample_if_needed(self) -> bool:
        if not self.initialized or self.ess >= self.ess_threshold * self.n_particles:
            return False
        w = np.exp(self.log_w)
        idx = pf_systematic_resample(w / w.sum(), float(self.rng.random()))
        self.d, self.v, self.prev_d = self.d[idx], self.v[idx], self.prev_d[idx]
        self.log_w[:] = -math.log(self.n_particles)
        self.ess = float(self.n_particles)
        return True


# --------------------------------------------------------------------------------------------
# D. Acquisition: Hough transform over velocity, then weighted least squares
# (rust/pipeline/acquisition.rs, constant for constant)
# --------------------------------------------------------------------------------------------


def _as_usize(x: float) -> int:
    """Rust's saturating ``f64 as usize`` for the sizes here: NaN and negatives 0."""
    if not x > 0:
        return 0
    return int(x) if math.isfinite(x) else 2**63


#: a fitted line slower than this is static, m/s (rust/pipeline/acquisition.rs)
STATIC_MPS = 0.1
#: a parabola's acceleration this many standard errors from zero makes the end fit the
#: parabola's (acquisition.rs: where its end velocity has the smaller mean squared error)
ACCEL_SIGMAS = math.sqrt(2.0)
#: fewest inliers a parabola is fitted to
MIN_PARABOLA_POINTS = 6
#: the radar's own echoes lie within this many bins after the LOS (rust/pipeline/mod.rs)
NEAR_ECHO_BINS = 3.0
RANGE_GATE_SIGMAS = 5.0  # the range term's validation gate, sigmas
MIN_RANGE_GATE_M = 0.25


@dataclass(frozen=True)
class AcquisitionParams:
    """Window length (s), largest speed (m/s), inlier tolerance (m), least support."""

    window_s: float
    max_speed_mps: float
    tol_m: float
    min_support: float


@dataclass(frozen=True)
class Fit:
    """A line d(t) = d_m + v_mps (t - t_now) fitted to the window (as ``acquisition::Fit``)."""

    d_m: float
    v_mps: float
    d_std_m: float
    v_std_mps: float
    #: fraction of the window's captures with an inlier
    support: float
    #: mean SNR of the inliers, dB
    snr_db: float


class Acquisition:
    """The recent captures' range candidates and the robust line fit over them."""

    #: most points (16 candidates x 512 captures) and captures the window keeps
    MAX_POINTS = 8192
    MAX_CAPTURES = 1024
    #: histogram bins (0.05 m bins up to ~100 m)
    MAX_BINS = 2048

    def __init__(self, params: AcquisitionParams) -> None:
        self.p = params
        self.points: deque[tuple[float, float, float, float, int]] = deque()  # t z w snr id
        self.captures: deque[tuple[float, int]] = deque()
        self.n_captures = 0

    def clear(self) -> None:
        self.points.clear()
        self.captures.clear()

    def push(self, t_s: float, candidates) -> None:
        """One capture's candidates (distance m, weight, SNR dB); drops what left the window."""
        cid = self.n_captures
        self.n_captures = (self.n_captures + 1) % 2**32
        t_min = t_s - self.p.window_s
        caps, pts = self.captures, self.points
        while caps and (caps[0][0] < t_min or len(caps) >= self.MAX_CAPTURES):
            caps.popleft()
        while pts and (pts[0][0] < t_min or len(pts) + len(candidates) > self.MAX_POINTS):
            pts.popleft()
        caps.append((t_s, cid))
        pts.extend((t_s, z, w, s, cid) for z, w, s in candidates if math.isfinite(z) and w > 0)

    def span_s(self) -> float:
        """Time span of the window's captures (0 with fewer than two)."""
        return self.captures[-1][0] - self.captures[0][0] if self.captures else 0.0

    def fit(
        self, t_now: float, d_min_m: float, d_max_m: float, d_near_m: float = -math.inf
    ) -> Fit | None:
        """The best line at t_now over [d_min, d_max], or None without min_support; a static
        line nearer than d_near_m (the radar's own echoes) gives way to the best line
        elsewhere when that one has the support too (rust/pipeline/acquisition.rs)."""
        best = self._best_line(t_now, d_min_m, d_max_m, d_near_m)
        return None if best is None else best[0]

    def fit_with_end(
        self, t_now: float, d_min_m: float, d_max_m: float, d_near_m: float = -math.inf
    ) -> tuple[Fit, Fit] | None:
        """(fit(), the fit at the window's end): the parabola's distance and velocity when the
        line's inliers accelerate (ACCEL_SIGMAS), else the line again (acquisition.rs)."""
        best = self._best_line(t_now, d_min_m, d_max_m, d_near_m)
        if best is None:
            return None
        line, exclude_m = best
        pts = np.array(self.points, dtype=np.float64).T  # rows t, z, w, snr, id
        if math.isfinite(exclude_m):
            pts = pts[:, ~(np.abs(pts[1] - exclude_m) <= 2.0 * self.p.tol_m)]
        par = self._parabola(pts, t_now, line, 2.0 * self.p.tol_m)
        if par is None or not abs(par[4]) >= ACCEL_SIGMAS * par[5]:
            return line, line
        vmax = self.p.max_speed_mps
        end = replace(
            line, d_m=par[0], v_mps=min(max(par[1], -vmax), vmax), d_std_m=par[2], v_std_mps=par[3]
        )
        return line, end

    def _best_line(self, t_now: float, d_min_m: float, d_max_m: float, d_near_m: float):
        """(fit(), the distance whose candidates it left out, NaN: none) or None."""
        first = self._fit_line(t_now, d_min_m, d_max_m)
        if first is not None and first.d_m < d_near_m and abs(first.v_mps) < STATIC_MPS:
            other = self._fit_line(t_now, d_min_m, d_max_m, exclude_m=first.d_m)
            if other is not None:
                return other, first.d_m
        return None if first is None else (first, math.nan)

    def _parabola(self, pts, t_now: float, line: Fit, gate_m: float):
        """Weighted least squares d = p0 + p1 u + p2 u^2, u = (t - t_now) / span, through the
        line's inliers: (d, v, d_std, v_std, accel, accel_std) at t_now, or None (fewer than
        MIN_PARABOLA_POINTS inliers, a singular system); acquisition.rs `parabola`."""
        span = self.span_s()
        if not span > 0.0:
            return None
        idx, _ = self._nearest_per_capture(pts, t_now, line.v_mps, line.d_m, gate_m)
        if idx.size < MIN_PARABOLA_POINTS:
            return None
        u, z, w = (pts[0][idx] - t_now) / span, pts[1][idx], pts[2][idx]
        m = np.array([(w * u**k).sum() for k in range(5)])
        b = np.array([(w * z * u**k).sum() for k in range(3)])
        # the symmetric inverse by cofactors (as the core)
        c00, c01, c02 = m[2] * m[4] - m[3] ** 2, m[2] * m[3] - m[1] * m[4], m[1] * m[3] - m[2] ** 2
        c11, c12, c22 = m[0] * m[4] - m[2] ** 2, m[1] * m[2] - m[0] * m[3], m[0] * m[2] - m[1] ** 2
        det = m[0] * c00 + m[1] * c01 + m[2] * c02
        if not det > 1e-9 * m[0] ** 3:
            return None
        p0 = (c00 * b[0] + c01 * b[1] + c02 * b[2]) / det
        p1 = (c01 * b[0] + c11 * b[1] + c12 * b[2]) / det
        p2 = (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det
        r = z - (p0 + u * (p1 + u * p2))
        # covariance s^2 (sum w / n) M^-1, s^2 with n - 3 degrees of freedom
        scale = float((r * r).sum()) / (idx.size - 3) * m[0] / idx.size / det
        return (
            float(p0),
            float(p1 / span),
            math.sqrt(scale * c00),
            math.sqrt(scale * c11) / span,
            float(2.0 * p2 / span**2),
            2.0 * math.sqrt(scale * c22) / span**2,
        )

    def line_support(self, t_now: float, d_m: float, v_mps: float) -> float:
        """The fraction of the window's captures with a candidate within 2 tol of the line
        d = d_m + v_mps (t - t_now) (0 with an empty window)."""
        if not self.points:
            return 0.0
        pts = np.array(self.points, dtype=np.float64).T  # rows t, z, w, snr, id
        with np.errstate(invalid="ignore"):
            near = np.abs(pts[1] - (d_m + v_mps * (pts[0] - t_now))) <= 2.0 * self.p.tol_m
        return np.unique(pts[4][near]).size / max(len(self.captures), 1)

    def _fit_line(
        self, t_now: float, d_min_m: float, d_max_m: float, exclude_m: float = math.nan
    ) -> Fit | None:
        """fit() without the near-static preference; candidates within 2 tol of exclude_m are
        left out."""
        if len(self.captures) < 4 or not self.points:
            return None
        pts = np.array(self.points, dtype=np.float64).T  # rows t, z, w, snr, id
        if math.isfinite(exclude_m):
            pts = pts[:, ~(np.abs(pts[1] - exclude_m) <= 2.0 * self.p.tol_m)]
            if pts.shape[1] == 0:
                return None
        seed = self._hough(pts, t_now, d_min_m, d_max_m)
        if seed is None:
            return None
        tol = self.p.tol_m
        first = self._line_through(pts, t_now, seed[0], seed[1], 2.0 * tol)
        if first is None:
            return None
        fit = self._line_through(pts, t_now, first.v_mps, first.d_m, 2.0 * tol)
        if fit is None:
            return None
        in_range = d_min_m - tol <= fit.d_m <= d_max_m + tol
        return fit if fit.support >= self.p.min_support and in_range else None

    def _hough(self, pts, t_now: float, d_min_m: float, d_max_m: float):
        """(v, a) of the grid velocity and histogram pair with the heaviest weight."""
        p = self.p
        t, z, w = pts[0], pts[1], pts[2]
        span = max(self.span_s(), 1e-3)
        # step: |dv| span / 2 <= tol / 2
        n_steps = min(max(_as_usize(math.ceil(2.0 * p.max_speed_mps * span / p.tol_m)), 1), 400)
        dv = 2.0 * p.max_speed_mps / n_steps
        lo = d_min_m - p.tol_m
        n_bins = min(max(_as_usize(math.ceil((d_max_m - lo) / p.tol_m)) + 2, 2), self.MAX_BINS)
        v = -p.max_speed_mps + dv * np.arange(n_steps + 1, dtype=np.float64)
        # a = z - v (t - t_now): every candidate carried to the present, per grid velocity
        b = (z[None, :] - v[:, None] * (t - t_now)[None, :] - lo) / p.tol_m
        ok = (b >= 0.0) & (b < n_bins - 1)
        rows = np.broadcast_to(np.arange(n_steps + 1)[:, None], b.shape)
        flat = rows[ok] * n_bins + b[ok].astype(np.int64)
        # bincount adds in row-major order: the core's summation order, bin for bin
        h = np.bincount(
            flat, weights=np.broadcast_to(w, b.shape)[ok], minlength=(n_steps + 1) * n_bins
        ).reshape(n_steps + 1, n_bins)
        score = h[:, :-1] + h[:, 1:]
        best = int(np.argmax(score))  # the first maximum, as the core's strict > scan
        if not score.flat[best] > 0.0:
            return None
        s, cell = divmod(best, n_bins - 1)
        return float(v[s]), lo + (cell + 1.0) * p.tol_m

    @staticmethod
    def _nearest_per_capture(pts, t_now: float, v: float, a: float, gate_m: float):
        """Each capture's candidate nearest the line (first on ties), if within gate_m:
        (indices, residuals z - (a + v (t - t_now)))."""
        t, z, cap = pts[0], pts[1], pts[4]
        r = z - (a + v * (t - t_now))
        ar = np.abs(r)
        starts = np.flatnonzero(np.r_[True, cap[1:] != cap[:-1]])  # a capture is contiguous
        group = np.cumsum(np.r_[False, cap[1:] != cap[:-1]])
        least = np.minimum.reduceat(ar, starts)
        at_min = np.flatnonzero(ar == least[group])
        _, first = np.unique(group[at_min], return_index=True)
        chosen = at_min[first]
        chosen = chosen[ar[chosen] <= gate_m]
        return chosen, r[chosen]

    def _line_through(self, pts, t_now: float, v: float, a: float, gate_m: float) -> Fit | None:
        """Weighted least squares d = a + v (t - t_now) through each capture's candidate
        nearest the line (v, a) within gate_m."""
        idx, _ = self._nearest_per_capture(pts, t_now, v, a, gate_m)
        x, y, w, snr = pts[0][idx] - t_now, pts[1][idx], pts[2][idx], pts[3][idx]
        sw = w.sum()
        if idx.size < 3 or not sw > 0:
            return None
        sx, sxx, sy, sxy = (w * x).sum(), (w * x * x).sum(), (w * y).sum(), (w * x * y).sum()
        # normal equations: v = (sw sxy - sx sy) / (sw sxx - sx^2), a = (sy - v sx) / sw
        det = sw * sxx - sx * sx
        v_fit = (sw * sxy - sx * sy) / det if det > 1e-12 * sw * sw else 0.0
        a_fit = (sy - v_fit * sx) / sw
        resid_var = self._residual_var(pts, t_now, v_fit, a_fit, gate_m)
        x_mean = sx / sw
        sxx_c = max(sxx / sw - x_mean * x_mean, 1e-12)
        n = float(idx.size)
        vmax = self.p.max_speed_mps
        return Fit(
            d_m=float(a_fit),
            v_mps=float(min(max(v_fit, -vmax), vmax)),
            # var(a) = s^2 (1/n + x_mean^2 / (n sxx_c)), var(v) = s^2 / (n sxx_c)
            d_std_m=float(math.sqrt(resid_var * (1.0 / n + x_mean * x_mean / (n * sxx_c)))),
            v_std_mps=float(math.sqrt(resid_var / (n * sxx_c))),
            support=n / len(self.captures),
            snr_db=float((w * snr).sum() / sw),
        )

    def _residual_var(self, pts, t_now: float, v: float, a: float, gate_m: float) -> float:
        """Mean squared residual (n - 2 dof) of the nearest inlier per capture about the line."""
        _, r = self._nearest_per_capture(pts, t_now, v, a, gate_m)
        return float((r * r).sum() / (r.size - 2)) if r.size > 2 else gate_m * gate_m


# --------------------------------------------------------------------------------------------
# D. Track health (rust/pipeline/health.rs) and robot-fixed echoes (fixed_echoes.rs)
# --------------------------------------------------------------------------------------------

#: track states (the ``state`` column)
ACQUIRING, TRACKING, COASTING, LOST = 0, 1, 2, 3


class Health:
    """Is the filter still on its reflection? Hits of the normalised coarse-range innovation
    test per channel over ``lost_after_s``, and the tracked reflection's remembered strength."""

    GATE_SIGMAS = 3.0
    MIN_GATE_M = 0.15
    STRENGTH_TAU_S = 0.4
    STRENGTH_MARGIN_DB = 6.0
    FORGET_STRENGTH_S = 3.0
    FULL = 0.9
    RECENT_CAPACITY = 1024
    MAX_SLOTS = 8
    PROVISIONAL_MARGIN_DB = 3.0
    PROVISIONAL_S = 3.0
    PROVISIONAL_CHECK_S = 0.25
    STRENGTH_DECAY_DB_PER_S = 2.0
    PROVISIONAL_JUMP_M = 0.5
    LONG_STRENGTH_TAU_S = 8.0
    DOUBT_MARGIN_DB = 6.0
    CHALLENGE_CHECK_S = 0.5
    CHALLENGE_MARGIN_DB = 10.0

    def __init__(self, lost_after_s: float, min_support: float) -> None:
        self.state = ACQUIRING
        self.lost_after_s = lost_after_s
        self.min_support = min_support
        self.recent: deque[tuple[float, int, bool]] = deque()
        self.last_hit_s = math.nan
        self.lost_since_s = math.nan  # NaN: running, or never started
        self.ever_started = False
        self.first_acquiring = False  # this capture is the first after a declared loss
        self.strength_db = math.nan
        self.peak = (math.nan, math.nan)  # peak-hold of the strength, dB, and its time
        self.lost_db = math.nan  # the hold when last lost
        self.lost_track = (math.nan, math.nan, math.nan)  # its last (d, v, t); NaN: unknown
        # a provisional track: its reflection's strength, until when it looks and when next
        # (None: not provisional)
        self.provisional: dict | None = None
        self.long_strength_db = math.nan  # long-term average of the running track's hits
        self.next_doubt_check_s = -math.inf
        self.next_challenge_s = -math.inf  # a challenged track's next look
        self.rival_db = math.nan  # average SNR of the strongest echo outside the track's gate

    @classmethod
    def gate_m(cls, range_std_m: float, std_pred_m: float) -> float:
        """gate = 3 sqrt(range_std^2 + std_pred^2), at least 0.15 m."""
        return max(cls.GATE_SIGMAS * math.sqrt(range_std_m**2 + std_pred_m**2), cls.MIN_GATE_M)

    def next_capture(self) -> None:
        """A new capture: lost at the capture that declared it, acquiring from the next."""
        self.first_acquiring = self.state == LOST
        if self.first_acquiring:
            self.state = ACQUIRING

    def started(self, t_s: float, snr_db: float, d_m: float) -> None:
        """A re-acquisition over 3 dB weaker than the lost strength, or over 0.5 m from the
        lost track's prediction, is provisional."""
        weaker = math.isfinite(self.lost_db) and snr_db < self.lost_db - self.PROVISIONAL_MARGIN_DB
        far = abs(d_m - self._lost_prediction_m(t_s)) > self.PROVISIONAL_JUMP_M
        self.provisional = (
            dict(
                start_db=snr_db,
                until_s=t_s + self.PROVISIONAL_S,
                next_check_s=t_s + self.PROVISIONAL_CHECK_S,
            )
            if weaker or far
            else None
        )
        if self.provisional is None:
            self._forget_lost_track()
        self.long_strength_db = snr_db
        self.rival_db = math.nan
        self.state = TRACKING
        self.recent.clear()
        self.last_hit_s = t_s
        self.lost_since_s = math.nan
        self.peak = (snr_db, t_s)
        self.ever_started = True
        if math.isfinite(snr_db) and not math.isfinite(self.strength_db):
            self.strength_db = snr_db

    def _held_strength_db(self, t_s: float) -> float:
        """The peak-hold at t_s: peak - 2 dB/s (t_s - t_peak)."""
        return self.peak[0] - self.STRENGTH_DECAY_DB_PER_S * (t_s - self.peak[1])

    def observe(
        self, t_s: float, slot: int, hit_snr_db: float, recovery: bool, interval_s: float
    ) -> int:
        """One capture of a running track (hit_snr_db NaN: no hit; interval_s the mean capture
        interval); returns the new state."""
        hit = math.isfinite(hit_snr_db)
        rec = self.recent
        while rec and (rec[0][0] < t_s - self.lost_after_s or len(rec) >= self.RECENT_CAPACITY):
            rec.popleft()
        rec.append((t_s, slot, hit))
        if recovery and self._support_too_low(t_s):
            self.lose(t_s)
            return self.state
        if hit:
            self.last_hit_s = t_s
            # strength <- (1 - alpha) strength + alpha snr, alpha = 1 - exp(-dt / tau); the
            # long-term one likewise
            alpha = ema_weight(interval_s, self.STRENGTH_TAU_S)
            self.strength_db = ema_step(self.strength_db, hit_snr_db, alpha)
            alpha_long = ema_weight(interval_s, self.LONG_STRENGTH_TAU_S)
            self.long_strength_db = ema_step(self.long_strength_db, hit_snr_db, alpha_long)
            held = self._held_strength_db(t_s)
            if math.isnan(held) or held < self.strength_db:
                self.peak = (self.strength_db, t_s)
            self.state = TRACKING
        elif recovery and t_s - self.last_hit_s > self.lost_after_s:
            self.lose(t_s)
        else:
            self.state = COASTING
        return self.state

    def _support_too_low(self, t_s: float) -> bool:
        """Over a full window, fewer than min_support of every channel's captures were hits."""
        # (at capacity the window is the last RECENT_CAPACITY captures)
        full = len(self.recent) >= self.RECENT_CAPACITY or (
            self.recent and t_s - self.recent[0][0] >= self.FULL * self.lost_after_s
        )
        if not full:
            return False
        n, h = self._slot_counts()
        return not bool(np.any((n > 0) & (h >= self.min_support * n)))

    def _slot_counts(self) -> tuple[np.ndarray, np.ndarray]:
        """(captures, hits) per channel slot over the recent window."""
        recent = np.array(self.recent, dtype=np.float64).reshape(-1, 3)  # rows (t, slot, hit)
        slots = np.minimum(recent[:, 1].astype(np.int64), self.MAX_SLOTS - 1)
        n = np.bincount(slots, minlength=self.MAX_SLOTS)
        h = np.bincount(slots, weights=recent[:, 2], minlength=self.MAX_SLOTS)
        return n, h

    def best_support(self) -> float:
        """The best channel's fraction of hits over the recent window (NaN: no capture)."""
        if not self.recent:
            return math.nan
        n, h = self._slot_counts()
        return float(np.max(h[n > 0] / n[n > 0]))

    def looks(self, t_s: float) -> bool:
        """A provisional track looks for the lost target every 0.25 s, for 3 s; a doubtful
        one every 0.25 s while doubtful; a challenged one every 0.5 s while challenged."""
        p = self.provisional
        if p is None:
            if self._doubtful() and t_s >= self.next_doubt_check_s:
                self.next_doubt_check_s = t_s + self.PROVISIONAL_CHECK_S
                return True
            if self._challenged() and t_s >= self.next_challenge_s:
                self.next_challenge_s = t_s + self.CHALLENGE_CHECK_S
                return True
            return False
        if t_s > p["until_s"]:
            self.provisional = None
            self._forget_lost_track()
            return False
        if t_s < p["next_check_s"]:
            return False
        p["next_check_s"] = t_s + self.PROVISIONAL_CHECK_S
        return True

    def _doubtful(self) -> bool:
        """A running track over 6 dB weaker than its long-term strength."""
        return self.state in (TRACKING, COASTING) and (
            self.strength_db < self.long_strength_db - self.DOUBT_MARGIN_DB
        )

    def _challenged(self) -> bool:
        """A running track whose rival is 10 dB stronger than the track."""
        return self.state in (TRACKING, COASTING) and (
            self.rival_db >= self.strength_db + self.CHALLENGE_MARGIN_DB
        )

    def observe_rival(self, rival_snr_db: float, hit_snr_db: float, interval_s: float) -> None:
        """rival <- (1 - alpha) rival + alpha x: x the strongest candidate outside the gate, or
        the track's own hit when there is none; neither: unchanged; alpha = 1 - exp(-dt /
        tau)."""
        x = rival_snr_db if math.isfinite(rival_snr_db) else hit_snr_db
        if math.isfinite(x):
            alpha = ema_weight(interval_s, self.STRENGTH_TAU_S)
            self.rival_db = ema_step(self.rival_db, x, alpha)

    def _forget_lost_track(self) -> None:
        self.lost_db = math.nan
        self.lost_track = (math.nan, math.nan, math.nan)

    def _lost_prediction_m(self, t_s: float) -> float:
        """d + v (t_s - t_lost) of the lost track's last estimate (NaN: unknown)."""
        d, v, t = self.lost_track
        return d + v * (t_s - t)

    def takes_over(self, t_s: float, snr_db: float, d_m: float, track_m: float) -> bool:
        """Within 6 dB of the lost target, and either 3 dB stronger than the provisional
        reflection or nearer the lost track's prediction than the track (by 0.15 m) and not
        3 dB weaker."""
        p = self.provisional
        if p is None:
            # a doubtful track: stronger than it is now, as strong as it was; any track: a
            # line an order of magnitude stronger
            doubt = (
                self._doubtful()
                and snr_db >= self.strength_db + self.PROVISIONAL_MARGIN_DB
                and snr_db >= self.long_strength_db - self.STRENGTH_MARGIN_DB
            )
            return doubt or snr_db >= self.strength_db + self.CHALLENGE_MARGIN_DB
        strong_enough = math.isnan(self.lost_db) or snr_db >= self.lost_db - self.STRENGTH_MARGIN_DB
        stronger = snr_db >= p["start_db"] + self.PROVISIONAL_MARGIN_DB
        pred = self._lost_prediction_m(t_s)
        nearer = (
            abs(d_m - pred) + self.MIN_GATE_M < abs(track_m - pred)
            and snr_db >= p["start_db"] - self.PROVISIONAL_MARGIN_DB
        )
        return strong_enough and (stronger or nearer)

    def remember_lost_track(self, d_m: float, v_mps: float, t_s: float) -> None:
        self.lost_track = (d_m, v_mps, t_s)

    def lose(self, t_s: float) -> None:
        """Declares a running track lost (none running: the state stays acquiring)."""
        self.provisional = None
        if self.state in (TRACKING, COASTING):
            self.lost_since_s = t_s
            self.lost_db = self._held_strength_db(t_s)
            self.lost_track = (math.nan, math.nan, math.nan)
            self.state = LOST

    def accepts(self, t_s: float, snr_db: float) -> bool:
        """A re-acquisition on a reflection of snr_db is taken: no remembered strength (or
        forgotten after 3 s lost), or at most 6 dB weaker than it."""
        # (lost_since_s NaN: not re-acquiring, nothing remembered)
        remembered = (
            math.isfinite(self.strength_db) and t_s - self.lost_since_s < self.FORGET_STRENGTH_S
        )
        return not remembered or snr_db >= self.strength_db - self.STRENGTH_MARGIN_DB


def occupancy_step(occupancy, marked, cells, a: float, mark: float, unmark: float):
    """One observation of an occupancy map (rust/pipeline/occupancy.rs): o <- (1 - a) o + a hit
    per cell, a hit in cell c (-1: none) counting for c-1, c, c+1; marked at o >= mark, free
    below unmark. Returns the new (occupancy, marked)."""
    hit = np.zeros(occupancy.size + 2, dtype=bool)  # padded: cell c marks c-1, c, c+1
    c = cells[cells >= 0]
    hit[c] = hit[c + 1] = hit[c + 2] = True
    occupancy = (1.0 - a) * occupancy + np.where(hit[1:-1], a, 0.0)
    return occupancy, (occupancy >= mark) | (marked & ~(occupancy < unmark))


class FixedEchoes:
    """Excess-delay cells that stay occupied while the track moves: echoes fixed to the robot.
    o <- (1 - a) o + a hit per 0.25-bin cell (a = 1 - exp(-dt / 2 s)), fixed at o >= 0.4, free
    below 0.2."""

    CELL_BINS = 0.25
    N_CELLS = 32
    MOVING_MPS = 0.2
    MEMORY_S = 2.0
    MARK = 0.4
    UNMARK = 0.2

    def __init__(self) -> None:
        self.occupancy = np.zeros(self.N_CELLS)
        self.fixed = np.zeros(self.N_CELLS, dtype=bool)

    def _cells(self, excess_bins) -> np.ndarray:
        c = np.asarray(excess_bins, float) / self.CELL_BINS
        return np.where((c >= 0) & (c < self.N_CELLS), c, -1.0).astype(np.int64)  # -1: none

    def learn(self, excess_bins, track_speed_mps: float, interval_s: float) -> None:
        """One capture's candidates, counted only while the track moves (NaN: no track)."""
        if math.isnan(track_speed_mps) or abs(track_speed_mps) < self.MOVING_MPS:
            return
        self.occupancy, self.fixed = occupancy_step(
            self.occupancy,
            self.fixed,
            self._cells(excess_bins),
            ema_weight(interval_s, self.MEMORY_S),
            self.MARK,
            self.UNMARK,
        )

    def is_fixed(self, excess_bins) -> np.ndarray:
        c = self._cells(excess_bins)
        return (c >= 0) & self.fixed[np.maximum(c, 0)]


class VelocityCheck:
    """A troubled track (best channel's recent hit fraction under TROUBLED_SUPPORT) that
    coasts while a target-strong echo lies near it, outside its gate, fits the window, at most
    every CHECK_S s; a line that near and that strong moving at another velocity (a phase
    alias) restarts the filter (rust/pipeline/velocity_check.rs)."""

    TROUBLED_SUPPORT = 0.9
    CHECK_S = 0.25
    NEAR_M = 1.0
    MISMATCH_MPS = 0.5

    def __init__(self) -> None:
        self.next_check_s = -math.inf

    def looks(self, t_s: float, troubled, near_snr_db: float, long_db: float) -> bool:
        support, coasting = troubled
        if not (
            support < self.TROUBLED_SUPPORT
            and coasting
            and t_s >= self.next_check_s
            and near_snr_db >= long_db - Health.STRENGTH_MARGIN_DB
        ):
            return False
        self.next_check_s = t_s + self.CHECK_S
        return True

    @classmethod
    def takes_over(cls, fit: Fit, track, support, long_db: float) -> bool:
        """track: (predicted m, velocity m/s); support: (the share of the window the track's
        own line explains, the least any line needs)."""
        (predicted_m, v_mps), (track_support, min_support) = track, support
        mismatch = abs(fit.v_mps - v_mps)
        return (
            track_support < min_support
            and abs(fit.d_m - predicted_m) <= cls.NEAR_M
            and fit.snr_db >= long_db - Health.PROVISIONAL_MARGIN_DB
            and mismatch > cls.MISMATCH_MPS
            and mismatch > 3.0 * fit.v_std_mps
        )


class Companions:
    """Echoes at a steady offset from the track (rust/pipeline/companions.rs): over the captures
    with a hit, o <- (1 - a) o + a hit per 0.05 m cell of offset z - z_hit in [-0.6, 0.6)
    (a = 1 - exp(-dt / 0.4 s); a candidate marks its cell and the two beside it), a companion
    at o >= 0.3, free below 0.15; it claims the candidates whose offset z - (d + v dt) lies
    within 2 cells of it. Offsets under 0.15 m are the track's own echo (never marked, never
    claimed)."""

    CELL_M = 0.05
    N_CELLS = 24
    MAX_OFFSET_M = 0.5 * N_CELLS * CELL_M
    MIN_OFFSET_M = 0.15
    MEMORY_S = 0.4
    MARK = 0.3
    UNMARK = 0.15
    CLAIM_CELLS = 2

    def __init__(self) -> None:
        self.occupancy = np.zeros(self.N_CELLS)
        self.marked = np.zeros(self.N_CELLS, dtype=bool)

    def _cells(self, offsets_m) -> np.ndarray:
        o = np.asarray(offsets_m, float)
        c = (o + self.MAX_OFFSET_M) / self.CELL_M
        with np.errstate(invalid="ignore"):
            ok = (np.abs(o) >= self.MIN_OFFSET_M) & (c >= 0) & (c < self.N_CELLS)
        return np.where(ok, c, -1.0).astype(np.int64)  # -1: none

    def learn(self, offsets_m, interval_s: float) -> None:
        """One capture with a hit: the other ranked candidates' offsets from the hit."""
        self.occupancy, self.marked = occupancy_step(
            self.occupancy,
            self.marked,
            self._cells(offsets_m),
            ema_weight(interval_s, self.MEMORY_S),
            self.MARK,
            self.UNMARK,
        )

    def claims(self, offsets_m) -> np.ndarray:
        """Whether candidates at these offsets are a companion's (within 2 cells of one)."""
        c = self._cells(offsets_m)
        k = self.CLAIM_CELLS
        padded = np.concatenate([np.zeros(k, bool), self.marked, np.zeros(k, bool)])
        near = np.zeros(c.shape, bool)
        for j in range(2 * k + 1):  # cell c - k + j, padded index c + j
            near |= padded[np.clip(c, 0, None) + j]
        return (c >= 0) & near


class LosAnchor:
    """Where the LOS peak follows the first-path index, per channel (rust/pipeline/
    los_anchor.rs): o <- (1 - a) o + a x, x = los_pos - fp, a = 1 - exp(-dt / 0.32 s), over the
    captures with x <= o + 0.5 bins; a later peak is merged with an echo, and the LOS is put at
    fp + o."""

    TAU_S = 0.32
    TOL_BINS = 0.5

    def __init__(self, n_slots: int) -> None:
        self.offset = [math.nan] * n_slots

    def observe(
        self, slot: int, los_pos: float, fp_index: float, interval_s: float
    ) -> float | None:
        """None for a clean capture (learnt), or the anchored LOS position fp + o."""
        x = los_pos - fp_index
        if not math.isfinite(x):
            return None
        o = self.offset[slot]
        if x > o + self.TOL_BINS:  # (NaN o: the first capture, clean)
            return fp_index + o
        self.offset[slot] = ema_step(o, x, ema_weight(interval_s, self.TAU_S))
        return None


class SelfEchoes:
    """The radar's own echoes as a learnt LOS-referenced template per channel
    (rust/pipeline/self_echoes.rs): T(k) = mean(u(x + k) / u(x)), k = 0 .. ceil(6 f) cells after
    the refined LOS position x (u between cells linearly interpolated), over the captures where
    the track moves (|v| >= 0.1 m/s); a running mean at first, an exponential average with time
    constant 4 s after; once the learnt captures span 2 s, u[j] -= u(x) T(j - x) for the cells j
    after the LOS cell."""

    TEMPLATE_BINS = 6.0
    MOVING_MPS = 0.1
    MEMORY_S = 4.0
    MIN_LEARNT_S = 2.0

    def __init__(self, n_slots: int, factor: int) -> None:
        self.cells = int(math.ceil(self.TEMPLATE_BINS * factor)) + 1
        self.template = np.zeros((n_slots, self.cells), dtype=np.complex128)
        self.learnt = [0] * n_slots
        self.learnt_s = [0.0] * n_slots  # the time the learnt captures span

    @staticmethod
    def _interp(v: np.ndarray, x: np.ndarray) -> np.ndarray:
        """v at fractional indices x (linear; 0 outside [0, len - 1))."""
        j = np.floor(x).astype(np.int64)
        w = x - j
        ok = (j >= 0) & (j + 1 < v.size)
        jj = np.where(ok, j, 0)
        return np.where(ok, (1.0 - w) * v[jj] + w * v[np.minimum(jj + 1, v.size - 1)], 0.0)

    def _reference(self, u: np.ndarray, los_cell: int, los_x: float) -> complex:
        """u(x), or u[l] where that is 0 (outside the window)."""
        v = complex(self._interp(u, np.array([los_x]))[0])
        return v if v != 0 else complex(u[los_cell])

    def learn(
        self, slot, u, los_cell: int, los_x: float, track_speed_mps: float, interval_s: float
    ) -> None:
        if not abs(track_speed_mps) >= self.MOVING_MPS or los_cell >= u.size:
            return
        los = self._reference(u, los_cell, los_x)
        p = abs(los) ** 2
        if not (p > 0 and math.isfinite(p)):
            return
        n = self.learnt[slot] + 1
        a = max(1.0 / n, ema_weight(interval_s, self.MEMORY_S))
        # x_k = u(x + k) conj(u(x)) / |u(x)|^2
        x = self._interp(u, los_x + np.arange(self.cells)) * (np.conj(los) / p)
        self.template[slot] += (x - self.template[slot]) * a
        self.learnt[slot] = n
        if interval_s > 0.0:  # (NaN: no time)
            self.learnt_s[slot] += interval_s

    def subtract(self, slot, u, los_cell: int, los_x: float) -> bool:
        if self.learnt_s[slot] < self.MIN_LEARNT_S - 1e-9 or los_cell >= u.size:
            return False
        los = self._reference(u, los_cell, los_x)
        j = np.arange(los_cell + 1, min(u.size, los_cell + self.cells))
        u[j] -= los * self._interp(self.template[slot], j - los_x)
        return True


# --------------------------------------------------------------------------------------------
# A. Candidates: qualification, ranking, weights, fallback (rust/pipeline/candidates.rs)
# --------------------------------------------------------------------------------------------


class Target(NamedTuple):
    """A target peak of one capture (NaN fields: none)."""

    pos: float
    value: complex
    snr_db: float
    coarse_m: float


NO_TARGET = Target(math.nan, complex(math.nan, math.nan), math.nan, math.nan)


def target_of_detection(det: Detections, i: int, coarse_m: float) -> Target:
    return Target(
        float(det.position_bins[i]), complex(det.value[i]), float(det.snr_db[i]), coarse_m
    )


class Candidates:
    """The qualifying CFAR candidates of one capture and the ranked ones drawn from them."""

    def qualify(self, det: Detections, los_pos: float, exclusion_bins: float, max_m, coarse):
        """Qualifying: pos >= los_pos + exclusion_bins and d <= max_m (NaN: no limit)."""
        idx = np.flatnonzero(det.position_bins >= los_pos + exclusion_bins)
        d = coarse(det.position_bins[idx] - los_pos)
        keep = ~(d > max_m)  # (false for NaN: no limit)
        self.q_idx, self.q_d = idx[keep], d[keep]

    def rank(self, det: Detections, k_max: int, k_range: int) -> None:
        """The k_max highest-SNR qualifying candidates (ties: earlier first); the range term
        takes the first k_range."""
        order = np.argsort(-det.snr_db[self.q_idx], kind="stable")[:k_max]
        self.r_idx, self.z_m = self.q_idx[order], self.q_d[order]
        self.k_range = min(k_range, k_max)

    def best(self) -> tuple[int, float] | None:
        return (int(self.r_idx[0]), float(self.z_m[0])) if self.r_idx.size else None

    def weigh(self, det, los_pos: float, slope: float, midpoint: float, fallback_m: float):
        """c_k = confidence(snr_k); no candidate: the fallback distance with weight 1."""
        self.snr_db = det.snr_db[self.r_idx]
        self.excess_bins = det.position_bins[self.r_idx] - los_pos
        self.w = confidence(self.snr_db, slope, midpoint)
        self.fallback = self.r_idx.size == 0 and math.isfinite(fallback_m)
        if self.fallback:
            self.ranges_m, self.weights = np.array([fallback_m]), np.array([1.0])
        else:
            self.ranges_m, self.weights = self.z_m[: self.k_range], self.w[: self.k_range]

    def ranked(self):
        """Every ranked detection: distances, weights, SNRs, excess delays (fallback: none)."""
        return self.z_m, self.w, self.snr_db, self.excess_bins

    def strongest_outside(self, to_m: float, gate_m: float) -> float:
        """SNR of the highest-SNR ranked detection farther than gate_m from to_m (NaN: none)."""
        return self.strongest_between(to_m, gate_m, math.inf)

    def strongest_between(self, to_m: float, gate_m: float, near_m: float) -> float:
        """SNR of the highest-SNR ranked detection farther than gate_m from to_m but within
        near_m (NaN: none)."""
        z, _, snr, _ = self.ranked()
        e = np.abs(z - to_m)
        between = np.flatnonzero((e > gate_m) & (e <= near_m))
        return float(snr[between[0]]) if between.size else math.nan

    def nearest(self, to_m: float) -> tuple[int, float] | None:
        """The qualifying candidate nearest to_m (first on ties): (detection index, coarse
        distance m)."""
        if self.q_idx.size == 0:
            return None
        j = 0 if math.isnan(to_m) else int(np.argmin(np.abs(self.q_d - to_m)))
        return int(self.q_idx[j]), float(self.q_d[j])


# --------------------------------------------------------------------------------------------
# The per-capture step, stages A-D (rust/pipeline/mod.rs, stage for stage)
# --------------------------------------------------------------------------------------------

#: candidates per capture the acquisition keeps
ACQUISITION_CANDIDATES = 4
#: a running track is kept while this fraction of the acquisition's support is met
KEEP_SUPPORT = 0.75
#: the acquisition window when init_window_s = 0 (re-acquisition only), s
DEFAULT_ACQUISITION_WINDOW_S = 0.5
#: the fit starts once the window spans this fraction of its length
FULL_WINDOW = 0.9
#: the fit's velocity grid covers at most this speed, m/s; its tolerance is at least MIN_FIT_TOL_M
MAX_FIT_SPEED_MPS = 10.0
MIN_FIT_TOL_M = 0.05
#: start spreads of the velocity from a fit, m/s
MIN_START_SPEED_STD_MPS = 0.1
MAX_START_SPEED_STD_MPS = 0.4


def start_speed_std_mps(fit: Fit) -> float:
    """The velocity spread a start from ``fit`` gets: twice its standard error within
    MIN/MAX_START_SPEED_STD_MPS (NaN: the widest)."""
    se = 2.0 * fit.v_std_mps
    if not math.isfinite(se):
        return MAX_START_SPEED_STD_MPS
    return min(max(se, MIN_START_SPEED_STD_MPS), MAX_START_SPEED_STD_MPS)


#: the uniform range outlier term spans at least this, m
MIN_GATE_SPAN_M = 1.0
#: soft gating keeps at least this inlier probability
MIN_PHASE_INLIER = 0.05
#: time constant of the tracked echo's level, s (50 captures at 125 captures/s)
LEVEL_TAU_S = 0.4


class PhaseOutcome(NamedTuple):
    """Stage B and C's outcome: phase, its change, the confidence, dphi if used (else NaN)."""

    phase_rad: float
    dphi_rad: float
    confidence: float
    dphi_used: float


def acquisition_window_s(p: dict) -> float:
    """init_window_s, or DEFAULT_ACQUISITION_WINDOW_S when 0."""
    return p["init_window_s"] if p["init_window_s"] > 0 else DEFAULT_ACQUISITION_WINDOW_S


def empty_record(t_s: float, channel: int) -> dict:
    """The capture record before the stages (the fields of ``_core.CAPTURE_FIELDS``)."""
    nan = math.nan
    return {
        "t_s": t_s,
        "channel": channel,
        "los_position_bins": nan,
        "target_position_bins": nan,
        "detected": False,
        "snr_db": nan,
        "coarse_distance_m": nan,
        "phase_rad": nan,
        "dphi_rad": nan,
        "confidence": nan,
        "phase_used": False,
        "distance_m": nan,
        "velocity_mps": nan,
        "std_m": nan,
        "ess": nan,
        "resampled": False,
        "state": ACQUIRING,
    }


class ReferenceRanger:
    """One capture at a time through stages A-D, as ``Ranger::process`` in rust/pipeline/.

    ``params`` are the flattened keyword arguments of ``_core.Ranger`` (the keys of
    ``_core.RANGER_PARAMS``: ``PipelineConfig.core_kwargs``, with ``target_normal``). One
    method per stage of the core: :meth:`_stage_a`, :meth:`_choose_candidates` (qualification,
    ranking, fallback), :meth:`_remember` (acquisition window, fixed echoes),
    :meth:`_health_association`, :meth:`_predict`, :meth:`_associate`,
    :meth:`_phase_and_gate`, :meth:`_update_filter` (with :meth:`_start_filter`).
    """

    @classmethod
    def for_recording(cls, rec, stages: str = "ABCD", config=None, seed: int = 0):
        """The reference ranger for a Recording, as ``pipeline.Ranger.for_recording`` does."""
        from .config import PipelineConfig

        config = config or PipelineConfig()
        channels = sorted(int(c) for c in rec.channels)
        params = config.core_kwargs(channels)
        # the config's [radar] target_normal, else the recording's, else +x (as pipeline.Ranger)
        params["target_normal"] = list(
            config.radar.target_normal_for(getattr(rec, "target_normal", None))
        )
        return cls(
            channels,
            [rec.channels[c] for c in channels],
            rec.tx_position_m,
            rec.rx_position_m,
            rec.cir_sample_period_s,
            stages,
            seed=seed,
            **params,
        )

    def process_recording(self, rec) -> list[dict]:
        """Every capture of ``rec`` through :meth:`process`, in order."""
        return [
            self.process(rec.cir[i], rec.fp_index[i], int(rec.channel[i]), rec.t_s[i])
            for i in range(rec.n_captures)
        ]

    def __init__(
        self,
        channels: list[int],
        center_frequencies_hz: list[float],
        tx_position_m,
        rx_position_m,
        cir_sample_period_s: float,
        stages: str,
        seed: int = 0,
        **params,
    ) -> None:
        self.slots = {int(c): i for i, c in enumerate(channels)}
        self.wavelengths_m = [SPEED_OF_LIGHT_AIR_MPS / f for f in center_frequencies_hz]
        self.tx = np.asarray(tx_position_m, float)
        self.rx = np.asarray(rx_position_m, float)
        self.baseline_m = float(np.linalg.norm(self.tx - self.rx))
        self.ts = float(cir_sample_period_s)
        self.stages = stages
        self.p = p = params
        self.target_normal = params.get("target_normal")
        self.prev_phase = [math.nan] * len(channels)
        self.prev_excess_bins = [math.nan] * len(channels)
        self.prev_excess_t_s = [math.nan] * len(channels)  # the time of that capture
        self.last_t_s = math.nan
        #: the mean capture interval, of all channels and per slot (CaptureClock)
        self.clock = CaptureClock()
        self.slot_clocks = [CaptureClock() for _ in channels]
        self.candidates = Candidates()
        self.acquisition = Acquisition(
            AcquisitionParams(
                window_s=acquisition_window_s(p),
                max_speed_mps=min(p["max_speed_mps"], MAX_FIT_SPEED_MPS),
                tol_m=max(p["range_std_m"], MIN_FIT_TOL_M),
                min_support=p["acquisition_min_support"],
            )
        )
        self.health = Health(p["lost_after_s"], KEEP_SUPPORT * p["acquisition_min_support"])
        self.fixed_echoes = FixedEchoes()
        self.velocity_check = VelocityCheck()
        self.companions = Companions()
        self.merged = MergedEchoes(len(channels))
        self.self_echoes = SelfEchoes(len(channels), p["upsample_factor"])
        self.los_anchor = LosAnchor(len(channels))
        self.last_estimate = (math.nan, math.nan, math.nan)
        #: the tracked echo's amplitude relative to the LOS's over its hits, dB (NaN: none)
        self.track_level_db = math.nan
        self.offset_m = 0.0  # the capture's channel's range_offset_m
        # the plate cannot be nearer than the antennas: d(L) at L = |tx - rx|
        self.d_min_m = float(self.coarse_distance_m(0.0))
        self.d_max_m = math.inf
        self.pf = None
        if "D" in stages:
            self.pf = ReferenceParticleFilter(
                n_particles=p["n_particles"],
                wavelengths_m=self.wavelengths_m,
                tx_position_m=self.tx,
                rx_position_m=self.rx,
                **{name: p[name] for name in PARTICLE_FILTER_PARAMS},
                seed=seed,
                target_normal=self.target_normal,
            )

    def coarse_distance_m(self, excess_bins):
        """L = |tx - rx| + c_air excess Ts, then d(L) - offset, the current channel's calibrated
        offset (scalar or array)."""
        path = self.baseline_m + SPEED_OF_LIGHT_AIR_MPS * np.asarray(excess_bins, float) * self.ts
        d = distance_from_path_m(path, self.tx, self.rx, self.target_normal)
        return d - self.offset_m

    def _running(self) -> bool:
        return self.pf is not None and self.pf.initialized

    def process(self, cir: np.ndarray, fp_index: float, channel: int, t_s: float) -> dict:
        slot = self.slots[int(channel)]
        if not self.p["track_recovery"] and self._running() and t_s < self.last_t_s:
            raise ValueError(f"t_s: expected a time >= the previous capture's, got {t_s}")
        out = empty_record(t_s, channel)
        self.clock.tick(t_s)
        self.slot_clocks[slot].tick(t_s)
        # the running track's prediction and gate, once (stage A's unmasking, the health's
        # association, the range term's validation gate and a look read it)
        track = self._track_gate(t_s)
        # --- A: upsampling, CFAR, LOS; candidates, the stage-A target ---
        los_cell, los_pos = self._stage_a(np.asarray(cir), fp_index, slot, track)
        stage_a, detected = self._choose_candidates(slot, los_pos)
        # (after the candidates: the channel's offset is this capture's now)
        self.d_max_m = self._window_end_m(len(cir), los_pos)
        # lost at the capture that declared it; acquiring from the next one
        self.health.next_capture()
        self._watch_time(t_s)
        self._remember(t_s)
        # --- D's prediction first: the phase association needs the predicted mean ---
        hit_snr_db = self._health_association(track, los_cell)
        target = self._associate(stage_a, self._predict(t_s))
        # --- B and C: LOS-referenced phase of the phase target, its gate ---
        phase = self._phase_and_gate(slot, target, los_pos, self.u[los_cell], t_s, track)
        out.update(
            los_position_bins=los_pos,
            target_position_bins=target.pos,
            detected=detected,
            snr_db=target.snr_db,
            coarse_distance_m=stage_a.coarse_m,
            phase_rad=phase.phase_rad,
            dphi_rad=phase.dphi_rad,
            confidence=phase.confidence,
        )
        # --- D: update (or acquisition), then the track's health ---
        if self.pf is not None:
            self._update_filter(slot, t_s, phase, (hit_snr_db, track), out)
        else:
            out["distance_m"] = stage_a.coarse_m
            out["state"] = TRACKING if detected else COASTING
        return out

    def _track_gate(self, t_s: float) -> tuple[float, float] | None:
        """The running track's prediction d + v dt and its innovation gate; None without a
        track or (with recovery) over a time jump."""
        d, v, std = self.last_estimate
        if not self._running() or not math.isfinite(d):
            return None
        dt = t_s - self.last_t_s
        if self.p["track_recovery"] and not (0.0 <= dt <= self.p["max_gap_s"]):
            return None
        return d + v * dt, Health.gate_m(self.p["range_std_m"], std)

    def _excess_bins(self, slot: int, d: float) -> float:
        """The excess delay of distance d: (L(d + offset) - |tx - rx|) / (c Ts)."""
        offset = float(self.p["range_offset_m"][slot])
        plane = plane_geometry(self.tx, self.rx, self.target_normal)
        path = float(path_of_plane_m(max(d + offset, self.d_min_m), plane))
        return (path - self.baseline_m) / (SPEED_OF_LIGHT_AIR_MPS * self.ts)

    def _distance_cell(self, slot: int, los_pos: float, d: float) -> float:
        """Upsampled cell of distance d after the LOS at los_pos (:meth:`_excess_bins`)."""
        return (los_pos + self._excess_bins(slot, d)) * self.p["upsample_factor"]

    def _gate_cells(self, slot: int, los_pos: float, gate: tuple[float, float]) -> tuple[int, int]:
        """Upsampled cells of predicted +- gate (:meth:`_distance_cell`)."""
        predicted, g = gate
        lo = np.floor(self._distance_cell(slot, los_pos, predicted - g))
        hi = np.ceil(self._distance_cell(slot, los_pos, predicted + g))
        return _as_usize(float(lo)), _as_usize(float(hi))

    def _stage_a(self, cir: np.ndarray, fp_index: float, slot: int, gate) -> tuple[int, float]:
        """Upsampling, the LOS peak, CFAR with the side test (and with it and recovery the
        unmasking of the tracked peak in the running track's gate; with resolve_merged the wide
        peaks split in two, :class:`MergedEchoes`); returns the LOS cell and its position."""
        p = self.p
        f = p["upsample_factor"]
        self.u = u = upsample(cir, f)
        los_cell, los_pos = find_los(
            u, f, fp_index, p["los_before_bins"], p["los_after_bins"], p["los_relative_threshold"],
            p["los_first_peak_fraction"],
        )  # fmt: skip
        if p["cfar_subtract_own_echoes"]:
            los_cell, los_pos = self._subtract_own_echoes(slot, fp_index, (los_cell, los_pos), gate)
        self.amplitude = smooth(np.abs(u), p["cfar_smoothing"])
        g, r = p["cfar_guard_bins"] * f, p["cfar_reference_bins"] * f
        self.noise = cfar_noise(self.amplitude, g, r, p["cfar_side_ratio"])
        # (the masking remedies are off with the side test, as in the paper)
        if gate is not None and p["track_recovery"] and p["cfar_side_ratio"] > 1.0:
            lo, hi = self._gate_cells(slot, los_pos, gate)
            # a >= a_los 10^((level - margin) / 20)
            min_db = self.track_level_db - Health.STRENGTH_MARGIN_DB
            min_a = self.amplitude[los_cell] * 10.0 ** (min_db / 20.0)
            self.noise = smallest_of_in(self.noise, self.amplitude, g, r, lo, hi, min_a)
        self.det = local_maxima(u, self.amplitude, self.noise, f, p["cfar_threshold"])
        if p["cfar_resolve_merged"]:
            # the pulse width from the LOS's leading side, then the wide peaks split in two
            # (only with a running track, in its gate: the common capture fits nothing)
            track = None
            if gate is not None and p["track_recovery"]:
                lo, hi = self._gate_cells(slot, los_pos, (gate[0], self._range_gate_m()))
                track = (lo, hi, self._distance_cell(slot, los_pos, gate[0]))
            dt = self.slot_clocks[slot].interval_s
            self.merged.learn_width(slot, np.abs(u), los_cell, los_pos, f, dt)
            min_pos = los_pos + p["los_exclusion_bins"]
            self.det = self.merged.resolve(
                slot, self.det, u, self.amplitude, self.noise, f, los_cell, min_pos,
                p["cfar_threshold"], track,
            )  # fmt: skip
        return los_cell, los_pos

    def _subtract_own_echoes(self, slot: int, fp_index: float, los, gate):
        """The radar's own echoes: a capture with a clean LOS (:class:`LosAnchor`) is learnt
        into the template while the track moves; with a running track predicted within the
        template, a LOS peak merged with a later echo is put at fp + o and the template is
        subtracted from self.u after the LOS (:class:`SelfEchoes`). Returns the LOS cell and
        position."""
        f = self.p["upsample_factor"]
        los_cell, los_pos = los
        dt = self.slot_clocks[slot].interval_s
        anchored = self.los_anchor.observe(slot, los_pos, fp_index, dt)
        if anchored is None:
            # the previous capture's state and velocity (this capture's come after stage A)
            speed = self.last_estimate[1] if self.health.state == TRACKING else math.nan
            self.self_echoes.learn(slot, self.u, los_cell, los_pos * f, speed, dt)
        near = gate is not None and (
            self._distance_cell(slot, los_pos, gate[0]) < los_cell + self.self_echoes.cells
        )
        if not near:
            return los_cell, los_pos
        if anchored is not None:
            los_pos = anchored
            los_cell = int(np.clip(_round_half_away(anchored * f), 0, self.u.size - 1))
        self.self_echoes.subtract(slot, self.u, los_cell, los_pos * f)
        return los_cell, los_pos

    def _window_end_m(self, m: int, los_pos: float) -> float:
        """The coarse distance of the last CIR sample, capped by max_distance_m."""
        end = float(self.coarse_distance_m(m - 1.0 - los_pos))
        return self.p["max_distance_m"] if self.p["max_distance_m"] < end else end

    def _choose_candidates(self, slot: int, los_pos: float) -> tuple[Target, bool]:
        """Qualification, ranking, the stage-A target (or the fallback) and the weights."""
        p, det, c = self.p, self.det, self.candidates
        self.offset_m = float(p["range_offset_m"][slot])
        c.qualify(
            det, los_pos, p["los_exclusion_bins"], p["max_distance_m"], self.coarse_distance_m
        )
        k_range = p["range_candidates"]
        c.rank(det, max(k_range, ACQUISITION_CANDIDATES), k_range)
        best = c.best()
        stage_a = target_of_detection(det, *best) if best else self._fallback(slot, los_pos)
        slope, mid = p["confidence_slope_per_db"][slot], p["confidence_midpoint_db"][slot]
        c.weigh(det, los_pos, slope, mid, stage_a.coarse_m)
        return stage_a, best is not None

    def _fallback(self, slot: int, los_pos: float) -> Target:
        """No qualifying candidate: the peak at the channel's previous excess delay."""
        prev = self.prev_excess_bins[slot]
        if math.isnan(prev):
            return NO_TARGET
        pos = los_pos + prev
        cell = int(np.clip(_round_half_away(pos * self.p["upsample_factor"]), 0, self.u.size - 1))
        with np.errstate(divide="ignore"):
            # SNR = 20 log10(a / n)
            snr = float(20.0 * np.log10(self.amplitude[cell] / self.noise[cell]))
        return Target(pos, complex(self.u[cell]), snr, float(self.coarse_distance_m(prev)))

    def _watch_time(self, t_s: float) -> None:
        """With recovery: time going backwards or a gap over max_gap_s loses the track."""
        gap = t_s - self.last_t_s
        if self.p["track_recovery"] and (gap < 0 or gap > self.p["max_gap_s"]):
            self.acquisition.clear()
            self._lose_track(t_s)

    def _lose_track(self, t_s: float) -> None:
        """Lost at this capture (acquiring from the next until a fit is taken)."""
        self.health.lose(t_s)
        if self.pf is not None:
            self.pf.reset()
        self.last_t_s = math.nan

    def _remember(self, t_s: float) -> None:
        """Ranked candidates into the acquisition window (less fixed echoes), and into the
        fixed-echo map while the track moves."""
        z, w, snr, excess = self.candidates.ranked()
        speed = self.last_estimate[1] if self.health.state == TRACKING else math.nan
        self.fixed_echoes.learn(excess, speed, self.clock.interval_s)
        keep = ~self.fixed_echoes.is_fixed(excess)
        self.acquisition.push(t_s, list(zip(z[keep], w[keep], snr[keep], strict=True)))

    def _health_association(self, track, los_cell: int) -> float:
        """SNR of the qualifying candidate nearest d + v dt if within the innovation gate
        (``track``: _track_gate's); the strongest ranked candidate outside it is the rival."""
        if track is None:
            return math.nan
        predicted, gate = track
        near = self.candidates.nearest(predicted)
        hit_snr_db = math.nan
        if near and abs(near[1] - predicted) <= gate:
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = self.det.amplitude[near[0]] / self.amplitude[los_cell]
                level_db = float(20.0 * np.log10(ratio))
            # level <- (1 - alpha) level + alpha hit (a zero amplitude teaches nothing)
            if math.isfinite(level_db):
                alpha = self.clock.weight(LEVEL_TAU_S)
                self.track_level_db = ema_step(self.track_level_db, level_db, alpha)
            hit_snr_db = float(self.det.snr_db[near[0]])
            # the other echoes seen with the track's own: their offsets from it (echo to echo,
            # so a cloud drifting off does not move them)
            c = self.candidates
            self.companions.learn(c.z_m[c.r_idx != near[0]] - near[1], self.clock.interval_s)
        rival_snr_db = self.candidates.strongest_outside(predicted, gate)
        self.health.observe_rival(rival_snr_db, hit_snr_db, self.clock.interval_s)
        return hit_snr_db

    def _predict(self, t_s: float) -> float:
        """D's prediction (kept observable with recovery); the predicted mean if the phase
        association reads it, else NaN."""
        if not self._running():
            return math.nan
        self.pf.predict(t_s - self.last_t_s)
        if self.p["track_recovery"]:
            self.pf.constrain(self.d_min_m, self.d_max_m, self.p["max_speed_mps"])
        return self.pf.mean_d_m() if self.p["phase_association_gate_m"] > 0 else math.nan

    def _associate(self, stage_a: Target, predicted_m: float) -> Target:
        """With the gate and a prediction: the candidate nearest it within the gate, or none;
        without (the paper): the stage-A target."""
        gate = self.p["phase_association_gate_m"]
        if not (gate > 0 and math.isfinite(predicted_m)):
            return stage_a
        near = self.candidates.nearest(predicted_m)
        if near and abs(near[1] - predicted_m) <= gate:
            return target_of_detection(self.det, near[0], math.nan)
        return NO_TARGET

    def _predicted_excess_change_bins(self, slot: int, t_s: float, track) -> float:
        """excess(d) - excess(d - v dt): the running track's predicted change since the slot's
        previous phase target (d the prediction at t_s, v the last velocity; 0: no track)."""
        v, dt = self.last_estimate[1], t_s - self.prev_excess_t_s[slot]
        if track is None or not (math.isfinite(v) and math.isfinite(dt)):
            return 0.0
        d = track[0]
        return self._excess_bins(slot, d) - self._excess_bins(slot, d - v * dt)

    def _phase_and_gate(
        self, slot, target: Target, los_pos: float, los_value, t_s: float, track
    ) -> PhaseOutcome:
        """B: phi = angle(u_t conj(u_los)), dphi = wrap(phi - phi_prev); C: the sigmoid
        confidence, its threshold and the continuity of the excess delay beyond the track's
        predicted motion."""
        p = self.p
        excess = target.pos - los_pos
        moved = self._predicted_excess_change_bins(slot, t_s, track)
        jump = abs(excess - self.prev_excess_bins[slot] - moved)
        continuous = math.isnan(jump) or jump <= p["phase_continuity_bins"]
        if math.isfinite(target.pos):
            self.prev_excess_bins[slot] = excess
            self.prev_excess_t_s[slot] = t_s
            phi = float(np.angle(target.value * np.conj(los_value)))
            dphi = float(wrap(phi - self.prev_phase[slot]))
            self.prev_phase[slot] = phi
        else:
            # no phase target: the phase restarts on this channel
            phi = dphi = self.prev_phase[slot] = math.nan
        slope, mid = p["confidence_slope_per_db"][slot], p["confidence_midpoint_db"][slot]
        # confidence = 1 / (1 + exp(-slope (snr - midpoint)))
        conf = float(confidence(target.snr_db, slope, mid))
        gate_open = "C" not in self.stages or (conf >= p["confidence_threshold"] and continuous)
        use_phase = "B" in self.stages and gate_open
        return PhaseOutcome(phi, dphi, conf, dphi if use_phase else math.nan)

    def _update_filter(self, slot, t_s: float, phase: PhaseOutcome, hit_and_track, out) -> None:
        """D: the update of a running filter, or the acquisition; outputs and track state."""
        hit_snr_db, track = hit_and_track
        running = self._running()
        if running:
            state = self.health.observe(
                t_s, slot, hit_snr_db, self.p["track_recovery"], self.clock.interval_s
            )
            if state == LOST:
                d, v, _ = self.last_estimate
                self.health.remember_lost_track(d, v, self.last_t_s)
                self._lose_track(t_s)
                out["state"] = state
                return
            fit = self._takeover(t_s, track)
            if fit is not None:
                self._begin(slot, t_s, fit, out)
                running = False  # this capture started the filter: no update
        elif not self._start_filter(slot, t_s, out):
            out["state"] = self.health.state
            return
        if running:
            outliers = self._outliers(phase.confidence)
            z, w = self._gated_ranges(track, outliers.range_weight)
            out["ess"] = self.pf.update_robust(slot, z, w, phase.dphi_used, outliers)
            out["phase_used"] = math.isfinite(phase.dphi_used)
        self.last_t_s = t_s
        self.last_estimate = self.pf.estimate()
        out["distance_m"], out["velocity_mps"], std_cloud_m = self.last_estimate
        # the coarse ranges' systematic error, unknown to the cloud: std = sqrt(cloud^2 + b^2)
        out["std_m"] = math.hypot(std_cloud_m, self.p["range_bias_std_m"])
        out["resampled"] = self.pf.resample_if_needed()
        out["state"] = self.health.state

    def _gated_ranges(self, track, outlier_weight: float):
        """The range term's candidates; with an outlier component only those with
        |z - (d + v dt)| <= max(5 sqrt(range_std^2 + std^2), 0.25 m) (d + v dt: ``track``'s),
        less the merged ones (:meth:`MergedEchoes.is_merged`) and those on a companion."""
        z, w = self.candidates.ranges_m, self.candidates.weights
        predicted = math.nan if track is None else track[0]
        gate = self._range_gate_m()
        if not (outlier_weight > 0 and math.isfinite(predicted) and math.isfinite(gate)):
            return z, w
        keep = np.abs(z - predicted) <= gate
        # a peak wider than one pulse, not resolved, biases the range: the phase carries on
        c = self.candidates
        if not c.fallback:
            keep &= ~self.merged.is_merged(c.r_idx[: c.k_range])[: keep.size]
        # a steady second echo beside the target walks the cloud onto it
        keep &= ~self.companions.claims(z - predicted)
        return z[keep], w[keep]

    def _range_gate_m(self) -> float:
        """max(5 sqrt(range_std^2 + std^2), 0.25 m); NaN without a posterior spread."""
        s = math.hypot(self.p["range_std_m"], self.last_estimate[2])
        return max(RANGE_GATE_SIGMAS * s, MIN_RANGE_GATE_M) if math.isfinite(s) else math.nan

    def _outliers(self, confidence_: float) -> Outliers:
        """eps and u = 1 / max(d_max - d_min, 1 m); p_in = (1 - w_out) max(confidence, 0.05)
        with soft gating."""
        p = self.p
        span_m = max(self.d_max_m - self.d_min_m, MIN_GATE_SPAN_M)
        p_in = 1.0 - p["phase_outlier_weight"]
        if p["phase_soft_gating"] and math.isfinite(confidence_):
            p_in *= max(confidence_, MIN_PHASE_INLIER)
        return Outliers(p["range_outlier_weight"], 1.0 / span_m, p_in)

    def _start_filter(self, slot: int, t_s: float, out: dict) -> bool:
        """Starts the filter when the acquisition has a start (no weight from this capture,
        but prev_d[slot] = d, the phase reference of the channel's next capture)."""
        start = self._start_value(t_s, out["coarse_distance_m"])
        if start is None:
            return False
        self._begin(slot, t_s, start, out)
        return True

    def _takeover(self, t_s: float, track) -> Fit | None:
        """A provisional, doubtful or challenged track's look: the window's best line if it
        lies outside the track's gate (``track``: _track_gate's) and is strong enough to take
        the track over; without one, the velocity check."""
        if not self.p["track_recovery"]:
            return None
        if not self.health.looks(t_s):
            return self._velocity_takeover(t_s, track)
        if track is None:
            return None
        predicted, gate = track
        fit = self._fit_window(t_s)
        if fit is None:
            return None
        elsewhere = abs(fit.d_m - predicted) > gate
        takes_over = self.health.takes_over(t_s, fit.snr_db, fit.d_m, predicted)
        return fit if elsewhere and takes_over else None

    def _velocity_takeover(self, t_s: float, track) -> Fit | None:
        """A coasting track's velocity check (VelocityCheck): the window's best line if it
        is near the track, as strong as its target and moving at another velocity."""
        if track is None:
            return None
        predicted, gate = track
        # only a coasting track looks: the rest reads the candidates and the recent window
        coasting = self.health.state == COASTING
        if not coasting:
            return None
        support = self.health.best_support()
        long_db = self.health.long_strength_db
        near_db = self.candidates.strongest_between(predicted, gate, VelocityCheck.NEAR_M)
        if not self.velocity_check.looks(t_s, (support, coasting), near_db, long_db):
            return None
        fit = self._fit_window(t_s)
        if fit is None:
            return None
        v_mps = self.last_estimate[1]
        # how much of the window the track's own line explains, against what any line needs
        track_support = self.acquisition.line_support(t_s, predicted, v_mps)
        support = (track_support, self.p["acquisition_min_support"])
        return fit if VelocityCheck.takes_over(fit, (predicted, v_mps), support, long_db) else None

    def _begin(self, slot: int, t_s: float, start: Fit | float, out: dict) -> None:
        """(Re)starts the filter at ``start``."""
        self.merged.forget_track()
        self.companions = Companions()
        if isinstance(start, Fit):
            fp = self.p
            # the fit's standard errors, widened: the filter refines what the fit gives
            # (max of min, as the core: the configured bounds may cross)
            sd = max(min(2.0 * start.d_std_m, fp["init_std_m"]), 0.25 * fp["range_std_m"])
            sv = start_speed_std_mps(start)
            self.pf.initialize_with_spread(start.d_m, start.v_mps, sd, sv)
            snr, d = start.snr_db, start.d_m
        else:
            self.pf.initialize(start, 0.0)
            snr, d = out["snr_db"], start
        out["ess"] = self.pf.update(slot, math.nan, math.nan)
        self.health.started(t_s, snr, d)

    def _start_value(self, t_s: float, coarse_m: float) -> Fit | float | None:
        """The paper (init_window_s = 0, first start): the capture's coarse distance; else the
        acquisition's fit once its window is full, for a lost track only one as strong as the
        lost reflection."""
        if self.health.first_acquiring:
            return None  # lost, then acquiring for at least this capture, then tracking
        if not self.health.ever_started and self.p["init_window_s"] <= 0:
            return coarse_m if math.isfinite(coarse_m) else None
        if self.acquisition.span_s() < FULL_WINDOW * acquisition_window_s(self.p):
            return None
        fit = self._start_fit(t_s)
        return fit if fit is not None and self.health.accepts(t_s, fit.snr_db) else None

    def _start_fit(self, t_s: float) -> Fit | None:
        """The line, or the fit at the window's end where the line's start (off by D, the two
        fits' difference, spread by sv) reaches half the narrowest phase-alias interval
        lambda / (2 dt) of a channel: |D| + sv >= min lambda / (4 dt) (mod.rs `start_fit`)."""
        d_near_m = float(self.coarse_distance_m(NEAR_ECHO_BINS))
        fits = self.acquisition.fit_with_end(t_s, self.d_min_m, self.d_max_m, d_near_m)
        if fits is None:
            return None
        line, end = fits
        halves = [
            lam / (4.0 * c.interval_s)
            for lam, c in zip(self.wavelengths_m, self.slot_clocks, strict=True)
            if c.interval_s > 0.0  # (NaN: not known yet; the core's lambda / 0 is inf)
        ]
        off = abs(end.v_mps - line.v_mps) + start_speed_std_mps(line)
        return end if off >= min(halves, default=math.inf) else line

    def _fit_window(self, t_s: float) -> Fit | None:
        """The acquisition's best line over the observable distances (a static one within
        NEAR_ECHO_BINS of the LOS gives way to a supported one elsewhere)."""
        d_near_m = float(self.coarse_distance_m(NEAR_ECHO_BINS))
        return self.acquisition.fit(t_s, self.d_min_m, self.d_max_m, d_near_m)


# =============================================================================================
# Wire format v1: numpy twin of the compiled decoder (rust/wire/, docs/wire-format.md).
#
# Plain Python and numpy, one step at a time, for the tests to compare the compiled decoder
# against: CRC-32C, COBS, the frame parser with its fault classification, the per-device
# sequence check and the 40-bit device-time unwrapping. Slow (a Python loop per byte) and
# obvious on purpose.
# =============================================================================================

WIRE_MAGIC = b"UW"
WIRE_VERSION = 1
WIRE_MAX_FRAME_LEN = 8192
WIRE_TICK_S = 1.0 / (128.0 * 499.2e6)
WIRE_ROLLOVER = 1 << 40
WIRE_REORDER_WINDOW = 1024
_WIRE_BYTES_PER_SAMPLE = {1: 4, 2: 6, 3: 8}


def _crc32c_table() -> np.ndarray:
    # reflected Castagnoli polynomial 0x82F63B78, one table entry per byte value
    table = np.zeros(256, dtype=np.uint32)
    for b in range(256):
        c = b
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        table[b] = c
    return table


_CRC32C_TABLE = _crc32c_table()


def wire_crc32c(data: bytes) -> int:
    """CRC-32C: crc = ~0; per byte crc = T[(crc ^ b) & 0xFF] ^ (crc >> 8); result ~crc."""
    crc = 0xFFFFFFFF
    for b in data:
        crc = int(_CRC32C_TABLE[(crc ^ b) & 0xFF]) ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


def wire_cobs_encode(frame: bytes) -> bytes:
    """COBS encoding of ``frame`` plus the 0x00 delimiter (canonical: a full 254-byte block at
    the very end opens no empty block)."""
    out = bytearray()
    block = bytearray()
    for k, b in enumerate(frame):
        if b == 0:
            out += bytes([len(block) + 1]) + block
            block.clear()
            continue
        block.append(b)
        if len(block) == 254:
            out += b"\xff" + block
            block.clear()
            if k == len(frame) - 1:
                return bytes(out) + b"\x00"
    out += bytes([len(block) + 1]) + block
    return bytes(out) + b"\x00"


def wire_cobs_decode(piece: bytes) -> bytes | None:
    """Decoded bytes of one COBS piece, None when a code runs past its end (or a 0x00 is in it)."""
    out = bytearray()
    i = 0
    while i < len(piece):
        code = piece[i]
        if code == 0 or i + code > len(piece):
            return None
        run = piece[i + 1 : i + code]
        if 0 in run:
            return None
        out += run
        i += code
        if code < 0xFF and i < len(piece):
            out.append(0)
    return bytes(out)


def _wire_implied_len(f: bytes) -> int | None:
    if len(f) < 8 or f[0:2] != WIRE_MAGIC or f[2] != WIRE_VERSION:
        return None
    kind = f[3]
    if kind == 1:
        if len(f) < 28:
            return 32
        bps = _WIRE_BYTES_PER_SAMPLE.get(f[10])
        return None if bps is None else 28 + int.from_bytes(f[24:26], "little") * bps + 4
    if kind == 2:
        return 18 if len(f) < 14 else 14 + f[13] + 4
    if kind == 3:
        return 25
    if kind == 4:
        return 13 if len(f) < 9 else 9 + f[8] + 4
    return None


def wire_parse_frame(f: bytes) -> tuple[str, dict | None]:
    """("ok", fields) or (fault name, None); the checks in the order of docs/wire-format.md."""
    if len(f) < 12:
        return "truncated", None
    if len(f) > WIRE_MAX_FRAME_LEN:
        return "length", None
    if wire_crc32c(f[:-4]) != int.from_bytes(f[-4:], "little"):
        n = _wire_implied_len(f)
        return ("truncated" if n is not None and n > len(f) else "crc"), None
    if f[0:2] != WIRE_MAGIC:
        return "magic", None
    if f[2] != WIRE_VERSION:
        return "version", {"version": f[2]}
    kind = f[3]
    if kind not in (1, 2, 3, 4):
        return "kind", None
    if _wire_implied_len(f) != len(f):
        unknown_format = kind == 1 and len(f) >= 28 and f[10] not in _WIRE_BYTES_PER_SAMPLE
        return ("field" if unknown_format else "length"), None
    seq = int.from_bytes(f[4:8], "little")
    u16 = lambda at: int.from_bytes(f[at : at + 2], "little")  # noqa: E731
    u32 = lambda at: int.from_bytes(f[at : at + 4], "little")  # noqa: E731
    if kind == 1:
        ts = int.from_bytes(f[12:20], "little")
        if ts >> 40:
            return "field", None
        fmt, m = f[10], u16(24)
        raw = np.frombuffer(f[28:-4], dtype=np.uint8)
        if fmt == 1:
            v = raw.view("<i2").astype(np.float32)
        elif fmt == 2:
            b = raw.reshape(-1, 3).astype(np.int32)
            v = ((b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)) ^ 0x800000) - 0x800000
            v = v.astype(np.float32)
        else:
            v = raw.view("<f4")
        cir = (v[0::2] + 1j * v[1::2]).astype(np.complex64) if m else np.zeros(0, np.complex64)
        if fmt == 3:
            # keep the exact float bits (the arithmetic above may canonicalise NaNs)
            cir = np.frombuffer(f[28:-4], dtype="<f4").copy().view(np.complex64)
        flags, ws, fpi = f[11], u16(22), u16(20)
        fp = fpi / 64.0 - ws if flags & 1 else math.nan
        fields = dict(
            seq=seq,
            device_id=f[8],
            channel=f[9],
            sample_format=fmt,
            flags=flags,
            rx_timestamp=ts,
            first_path_index=fpi,
            window_start=ws,
            n_samples=m,
            preamble_symbols=u16(26),
            fp_index=fp,
            cir=cir,
        )
        return "ok", {"kind": "capture", **fields}
    if kind == 2:
        return "ok", {
            "kind": "hello",
            "seq": seq,
            "device_id": f[8],
            "chip_id": u32(9),
            "firmware": f[14:-4].decode("utf-8", "replace"),
        }
    if kind == 3:
        return "ok", {
            "kind": "status",
            "seq": seq,
            "device_id": f[8],
            "captures_read": u32(9),
            "captures_dropped": u32(13),
            "rx_errors": u32(17),
        }
    return "ok", {"kind": "log_header", "json": f[9:-4].decode("utf-8", "replace")}


class WireDecoderReference:
    """The compiled ``WireDecoder`` in plain Python: same captures, events and counters."""

    FAULTS = ("crc", "magic", "version", "kind", "length", "field", "truncated")

    def __init__(self) -> None:
        keys = (
            "bytes",
            "frames",
            "captures",
            "hellos",
            "statuses",
            "log_headers",
            *self.FAULTS,
            "duplicates",
            "reordered",
            "seq_gaps",
            "frames_missing",
            "restarts",
        )
        self.counters = dict.fromkeys(keys, 0)
        self.buf = bytearray()
        self.discarding = False
        self.last_seq: dict[int, int] = {}
        self.clock: dict[int, list[float]] = {}  # device -> [last_raw, last_ticks, host_s]
        self.versions_seen: set[int] = set()
        self.marked_host_s = math.nan
        self.captures: list[dict] = []
        self.events: list[dict] = []

    def feed(self, data: bytes, arrival_s: float = math.nan) -> None:
        max_piece = WIRE_MAX_FRAME_LEN + WIRE_MAX_FRAME_LEN // 254 + 1
        self.counters["bytes"] += len(data)
        for b in data:
            if b == 0:
                if not self.discarding and self.buf:
                    self._piece(bytes(self.buf), arrival_s, at_end=False)
                self.buf.clear()
                self.discarding = False
            elif not self.discarding:
                self.buf.append(b)
                if len(self.buf) > max_piece:
                    self.counters["length"] += 1
                    self.buf.clear()
                    self.discarding = True

    def finish(self) -> None:
        if not self.discarding and self.buf:
            self._piece(bytes(self.buf), math.nan, at_end=True)
        self.buf.clear()
        self.discarding = False

    def feed_datagram(self, data: bytes, arrival_s: float = math.nan) -> None:
        self.counters["bytes"] += len(data)
        self._frame(bytes(data), arrival_s, at_end=False)

    def _piece(self, piece: bytes, arrival_s: float, at_end: bool) -> None:
        frame = wire_cobs_decode(piece)
        if frame is None:
            self.counters["truncated"] += 1
            return
        self._frame(frame, arrival_s, at_end)

    def _frame(self, frame: bytes, arrival_s: float, at_end: bool) -> None:
        status, fields = wire_parse_frame(frame)
        if status != "ok":
            self.counters["truncated" if at_end else status] += 1
            if status == "version" and not at_end and fields["version"] not in self.versions_seen:
                self.versions_seen.add(fields["version"])
                self.events.append({"kind": "version", "version": fields["version"]})
            return
        kind = fields["kind"]
        if kind == "log_header":
            self.counters["frames"] += 1
            self.counters["log_headers"] += 1
            self._mark(fields["json"])
            self.events.append(fields)
            return
        if not self._in_sequence(fields["device_id"], fields["seq"], kind == "hello"):
            return
        self.counters["frames"] += 1
        if kind == "capture":
            arrival = arrival_s
            if not math.isfinite(arrival):
                arrival, self.marked_host_s = self.marked_host_s, math.nan
            fields["t_s"] = self._unwrap(fields["device_id"], fields["rx_timestamp"], arrival)
            fields["arrival_s"] = arrival
            self.counters["captures"] += 1
            self.captures.append(fields)
        else:
            self.counters["hellos" if kind == "hello" else "statuses"] += 1
            self.events.append(fields)

    def _mark(self, text: str) -> None:
        import json

        try:
            obj = json.loads(text)
        except ValueError:
            return
        for key in ("host_time_unix_s", "host_start_unix_s"):
            v = obj.get(key) if isinstance(obj, dict) else None
            if isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v):
                self.marked_host_s = float(v)
                return

    def _in_sequence(self, device: int, seq: int, restart: bool) -> bool:
        c = self.counters
        last = self.last_seq.get(device)
        if last is None or restart:
            self.last_seq[device] = seq
            return True
        d = (seq - last) % (1 << 32)
        if d == 0:
            c["duplicates"] += 1
            return False
        if (1 << 32) - d <= WIRE_REORDER_WINDOW:
            c["reordered"] += 1
            return False
        if 1 < d < (1 << 31):
            c["seq_gaps"] += 1
            c["frames_missing"] += d - 1
        elif d >= (1 << 31):
            c["restarts"] += 1
        self.last_seq[device] = seq
        return True

    def _unwrap(self, device: int, raw: int, arrival_s: float) -> float:
        # t = (ticks - ticks_first) * tick; ticks += (raw - raw_prev) mod 2^40 + n 2^40,
        # n = round((arrival - arrival_prev - delta tick) / (2^40 tick)) when both are known
        state = self.clock.get(device)
        if state is None:
            self.clock[device] = [raw, 0, arrival_s]
            return 0.0
        last_raw, ticks, host_s = state
        delta = (raw - last_raw) % WIRE_ROLLOVER
        delta_s = delta * WIRE_TICK_S
        rollover_s = WIRE_ROLLOVER * WIRE_TICK_S
        n = 0
        elapsed = arrival_s - host_s
        if math.isfinite(elapsed):
            x = max(-1e6, min(1e6, (elapsed - delta_s) / rollover_s))
            n = int(math.copysign(math.floor(abs(x) + 0.5), x))  # Rust's f64::round
        ticks = ticks + delta + n * WIRE_ROLLOVER
        host_s = arrival_s if math.isfinite(arrival_s) else host_s + delta_s + n * rollover_s
        self.clock[device] = [raw, ticks, host_s]
        return ticks * WIRE_TICK_S
