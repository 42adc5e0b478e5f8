"""Boring numpy twins of every compiled kernel, and of the whole per-capture step.

They follow docs/architecture.md line by line and exist for two reasons: property tests
compare the Rust core against them, and ``uwbphase bench`` measures the core against them.
They are a fair reference, not a straw man: vectorised numpy, the spline as a precomputed
linear operator, log-domain weights, no Python loop over particles or cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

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


def cfar_noise(magnitude: np.ndarray, guard_cells: int, reference_cells: int) -> np.ndarray:
    """n[k] = mean of a over [k-G-R, k-G-1] and [k+G+1, k+G+R], clipped; +inf if empty."""
    a = np.asarray(magnitude, dtype=np.float64)
    n = a.size
    c = np.concatenate([[0.0], np.cumsum(a)])
    k = np.arange(n)
    lag_lo = np.clip(k - guard_cells - reference_cells, 0, n)
    lag_hi = np.clip(k - guard_cells, 0, n)
    lead_lo = np.clip(k + guard_cells + 1, 0, n)
    lead_hi = np.clip(k + guard_cells + reference_cells + 1, 0, n)
    total = (c[lag_hi] - c[lag_lo]) + (c[lead_hi] - c[lead_lo])
    count = (lag_hi - lag_lo) + (lead_hi - lead_lo)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.inf)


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
) -> Detections:
    """Every local maximum of the (smoothed) magnitude above threshold x local noise."""
    u = np.asarray(upsampled, dtype=np.complex128)
    a = smooth(np.abs(u), smoothing)
    noise = cfar_noise(a, guard_bins * factor, reference_bins * factor)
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
# A/B. LOS peak
# --------------------------------------------------------------------------------------------


def find_los(
    upsampled: np.ndarray,
    factor: int,
    fp_index: float = math.nan,
    before_bins: float = 2.0,
    after_bins: float = 4.0,
    relative_threshold: float = 0.5,
) -> tuple[int, float]:
    """(cell, position_bins) of the LOS peak: near fp_index, else the first strong peak."""
    a = np.abs(np.asarray(upsampled))
    n = a.size
    if math.isfinite(fp_index):
        lo = int(np.clip(_round_half_away((fp_index - before_bins) * factor), 0, n - 1))
        hi = int(np.clip(_round_half_away((fp_index + after_bins) * factor), 0, n - 1))
        if hi < lo:
            lo, hi = hi, lo
        cell = lo + int(np.argmax(a[lo : hi + 1]))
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


def pf_log_likelihood_range(d, z_m, weights, range_std_m: float, dof: float) -> np.ndarray:
    """log p(z | d) = log sum_k pi_k f(z_k - d; sigma), pi_k = c_k / sum_j c_j.

    f: Student-t, log t_nu(r) = log_norm - (nu+1)/2 log(1 + r^2 / (nu sigma^2)); nu = 0:
    Gaussian, -0.5 r^2 / sigma^2 - log(sigma sqrt(2 pi)). Log-sum-exp over the K terms.
    No candidates: zeros.
    """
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
    return range_log_norm(range_std_m, dof) + lse


def pf_log_likelihood_phase(
    d,
    prev_d,
    dphi_rad: float,
    wavelength_m: float,
    phase_std_rad: float,
    tx,
    rx,
    target_normal=None,
) -> np.ndarray:
    """-0.5 (wrap(dphi - dphi_pred)/sigma)^2 - log(sigma sqrt(2 pi)), dphi_pred = -2 pi dL / lambda.

    ``L`` is the mirror-image path for the plane with ``target_normal`` (None: +x), unchecked
    like the core's per-particle ``path_m``. Particles whose prev_d is NaN get 0 (no phase term).
    """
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
        n = self.n_particles
        self.d = distance_m + self.init_std_m * self.rng.standard_normal(n)
        self.v = velocity_mps + self.init_std_mps * self.rng.standard_normal(n)
        self.prev_d[:] = np.nan
        self.log_w[:] = -math.log(n)
        self.ess = float(n)
        self.initialized = True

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
        w = np.exp(self.log_w)
        return float(np.dot(w / w.sum(), self.d))

    def update(self, slot: int, ranges_m, dphi_rad: float, range_weights=None) -> float:
        """ranges_m: one range (NaN: none) or an array of candidates (empty: none)."""
        z = np.atleast_1d(np.asarray(ranges_m, float))
        if z.size == 1 and not np.isfinite(z[0]) and range_weights is None:
            z = z[:0]
        c = (
            np.ones(z.size)
            if range_weights is None
            else np.atleast_1d(np.asarray(range_weights, float))
        )
        ll = pf_log_likelihood_range(self.d, z, c, self.range_std_m, self.range_dof)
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
            )
        self.prev_d[:, slot] = self.d
        w, self.ess = pf_normalize(self.log_w + ll)
        self.log_w = np.log(np.maximum(w, 1e-300))
        return self.ess

    def estimate(self) -> tuple[float, float, float]:
        w = np.exp(self.log_w)
        w /= w.sum()
        mean_d = float(np.dot(w, self.d))
        mean_v = float(np.dot(w, self.v))
        std_d = float(math.sqrt(max(np.dot(w, (self.d - mean_d) ** 2), 0.0)))
        return mean_d, mean_v, std_d

    def resample_if_needed(self) -> bool:
        if self.ess >= self.ess_threshold * self.n_particles:
            return False
        w = np.exp(self.log_w)
        idx = pf_systematic_resample(w / w.sum(), float(self.rng.random()))
        self.d, self.v, self.prev_d = self.d[idx], self.v[idx], self.prev_d[idx]
        self.log_w[:] = -math.log(self.n_particles)
        self.ess = float(self.n_particles)
        return True


def densest_value(z, radius: float) -> float:
    """z* = the z_j with the most z_i within +-radius (ties: earliest); the median of the z_i
    within +-radius of z* (NaN if z is empty)."""
    z = np.asarray(z, float)
    if z.size == 0:
        return math.nan
    counts = (np.abs(z[:, None] - z[None, :]) <= radius).sum(axis=1)
    centre = z[int(np.argmax(counts))]
    return float(np.median(z[np.abs(z - centre) <= radius]))


# --------------------------------------------------------------------------------------------
# The per-capture step, stages A-D
# --------------------------------------------------------------------------------------------


class ReferenceRanger:
    """One capture at a time through stages A-D, as rust/pipeline.rs (numpy, for tests/bench).

    ``params`` are the flattened keyword arguments of ``_core.Ranger``
    (``PipelineConfig.core_kwargs``).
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
        self.p = params
        self.target_normal = params.get("target_normal")
        self.prev_phase = [math.nan] * len(channels)
        self.prev_excess_bins = [math.nan] * len(channels)
        self.t_last = math.nan
        self.init_z: list[float] = []
        self.init_t0 = math.nan
        self.pf = ReferenceParticleFilter(
            n_particles=params["n_particles"],
            wavelengths_m=self.wavelengths_m,
            tx_position_m=self.tx,
            rx_position_m=self.rx,
            **{name: params[name] for name in PARTICLE_FILTER_PARAMS},
            seed=seed,
            target_normal=self.target_normal,
        )

    def coarse_distance_m(self, target_pos_bins: float, los_pos_bins: float) -> float:
        # L = |tx - rx| + c (tau_peak - tau_LOS); d = d(L)
        path = self.baseline_m + SPEED_OF_LIGHT_AIR_MPS * (target_pos_bins - los_pos_bins) * self.ts
        return float(distance_from_path_m(path, self.tx, self.rx, self.target_normal))

    def process(self, cir: np.ndarray, fp_index: float, channel: int, t_s: float) -> dict:
        p = self.p
        slot = self.slots[int(channel)]
        f = p["upsample_factor"]
        slope = p["confidence_slope_per_db"][slot]
        mid = p["confidence_midpoint_db"][slot]
        u = upsample(cir, f)
        los_cell, los_pos = find_los(
            u, f, fp_index, p["los_before_bins"], p["los_after_bins"], p["los_relative_threshold"]
        )
        det = cfar_detect(
            u,
            f,
            p["cfar_guard_bins"],
            p["cfar_reference_bins"],
            p["cfar_threshold"],
            p["cfar_smoothing"],
        )
        # qualifying candidates: beyond the LOS exclusion, within max_distance_m
        idx = np.flatnonzero(det.position_bins >= los_pos + p["los_exclusion_bins"])
        cand_d = np.array([self.coarse_distance_m(x, los_pos) for x in det.position_bins[idx]])
        if math.isfinite(p["max_distance_m"]) and idx.size:
            ok = cand_d <= p["max_distance_m"]
            idx, cand_d = idx[ok], cand_d[ok]
        out = {
            "t_s": t_s,
            "channel": channel,
            "los_position_bins": los_pos,
            "target_position_bins": math.nan,
            "detected": False,
            "snr_db": math.nan,
            "coarse_distance_m": math.nan,
            "phase_rad": math.nan,
            "dphi_rad": math.nan,
            "confidence": math.nan,
            "phase_used": False,
            "distance_m": math.nan,
            "velocity_mps": math.nan,
            "std_m": math.nan,
            "ess": math.nan,
            "resampled": False,
        }
        # stage-A target: highest SNR (first on ties); none: previous excess delay (fallback)
        target = None  # (position_bins, value, snr_db)
        if idx.size:
            best = int(np.argmax(det.snr_db[idx]))
            target = (
                float(det.position_bins[idx[best]]),
                det.value[idx[best]],
                float(det.snr_db[idx[best]]),
            )
            out["detected"] = True
            out["coarse_distance_m"] = float(cand_d[best])
        elif math.isfinite(self.prev_excess_bins[slot]):
            pos = los_pos + self.prev_excess_bins[slot]
            cell = int(np.clip(_round_half_away(pos * f), 0, u.size - 1))
            a = smooth(np.abs(u), p["cfar_smoothing"])
            noise = cfar_noise(a, p["cfar_guard_bins"] * f, p["cfar_reference_bins"] * f)
            with np.errstate(divide="ignore"):
                snr = float(20.0 * np.log10(a[cell] / noise[cell]))
            target = (pos, u[cell], snr)
            out["coarse_distance_m"] = self.coarse_distance_m(pos, los_pos)
        z = out["coarse_distance_m"]

        # range candidates: the K highest-SNR qualifying ones (stable: ties keep the earlier),
        # weights c_k = confidence(snr_k); none: the fallback target with weight 1
        order = np.argsort(-det.snr_db[idx], kind="stable")[: p["range_candidates"]]
        ranges = cand_d[order]
        range_w = confidence(det.snr_db[idx][order], slope, mid)
        if ranges.size == 0 and math.isfinite(z):
            ranges, range_w = np.array([z]), np.array([1.0])

        # D: predict first (the association needs the predicted mean)
        running = "D" in self.stages and self.pf.initialized
        predicted = math.nan
        if running:
            self.pf.predict(t_s - self.t_last)
            predicted = self.pf.mean_d_m()

        # phase target: the qualifying candidate nearest the predicted mean within the gate
        gate = p["phase_association_gate_m"]
        if gate > 0 and math.isfinite(predicted) and idx.size:
            j = int(np.argmin(np.abs(cand_d - predicted)))
            if abs(cand_d[j] - predicted) <= gate:
                target = (
                    float(det.position_bins[idx[j]]),
                    det.value[idx[j]],
                    float(det.snr_db[idx[j]]),
                )

        continuous = True
        if target is not None:
            pos, value, snr = target
            excess = pos - los_pos
            # continuity: |excess - excess_prev| <= continuity_bins (NaN prev: continuous)
            continuous = not (
                abs(excess - self.prev_excess_bins[slot]) > p["phase_continuity_bins"]
            )
            self.prev_excess_bins[slot] = excess
            out["target_position_bins"] = pos
            out["snr_db"] = snr
            # phi = angle(h_target conj(h_LOS)); dphi = wrap(phi - phi_prev) per channel
            phi = float(np.angle(value * np.conj(u[los_cell])))
            out["phase_rad"] = phi
            if math.isfinite(self.prev_phase[slot]):
                out["dphi_rad"] = float(wrap(phi - self.prev_phase[slot]))
            self.prev_phase[slot] = phi
            out["confidence"] = float(confidence(snr, slope, mid))
        use_phase = (
            "B" in self.stages
            and math.isfinite(out["dphi_rad"])
            and (
                "C" not in self.stages
                or (out["confidence"] >= p["confidence_threshold"] and continuous)
            )
        )
        if "D" not in self.stages:
            out["distance_m"] = z
            return out
        if running:
            self.pf.update(slot, ranges, out["dphi_rad"] if use_phase else math.nan, range_w)
            out["phase_used"] = bool(use_phase)
        else:
            if p["init_window_s"] > 0:
                # delayed initialisation: densest stage-A coarse range of the window
                if out["detected"]:
                    if not self.init_z:
                        self.init_t0 = t_s
                    self.init_z.append(z)
                start = math.nan
                if self.init_z and t_s - self.init_t0 >= p["init_window_s"]:
                    start = densest_value(self.init_z, p["range_std_m"])
            else:
                start = z
            if not math.isfinite(start):
                return out
            self.pf.initialize(start, 0.0)
            self.pf.update(slot, math.nan, math.nan)
            self.init_z = []
        self.t_last = t_s
        out["distance_m"], out["velocity_mps"], out["std_m"] = self.pf.estimate()
        out["ess"] = self.pf.ess
        out["resampled"] = self.pf.resample_if_needed()
        return out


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
