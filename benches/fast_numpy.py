"""The per-capture step as a user would write it in numpy for speed (benchmark only).

``uwbphase.reference`` is the clear twin of the core, written for correctness. This is the
same work (stages A-D of ``ReferenceRanger.process``, the same parameters) written for speed,
so that ``uwbphase bench`` can report an honest compiled-vs-numpy ratio:

- the natural cubic spline as one precomputed real matrix applied to the CIR's (re, im) pairs;
- CA-CFAR by one cumulative sum and precomputed window-edge indices (one gather, no loop);
- the particle filter in whole preallocated arrays with in-place ufuncs, the prediction's
  3 x N normals drawn in one call, the prev_d rows slot-major and contiguous, and the phase
  term's "no previous distance" test once per slot (a slot's prev_d is set for every particle
  at once, and resampling and the offset diffusion keep NaN rows NaN);
- systematic resampling by ``cumsum`` + ``searchsorted`` (floating point, not the core's
  fixed point: the same algorithm, not the same indices).

It is not draw-for-draw equal to the core (numpy's PCG64 normals, float resampling), so tests
compare its stage-A outputs exactly and its track statistically. The geometry is the target
plane normal to x (``uwbphase.geometry``): ``L(d) = sqrt((2d - a)^2 + b^2)``,
``a = tx_x + rx_x``, ``b^2 = (tx_y - rx_y)^2 + (tx_z - rx_z)^2``.
"""

from __future__ import annotations

import math

import numpy as np

from uwbphase.config import PARTICLE_FILTER_PARAMS
from uwbphase.constants import SPEED_OF_LIGHT_AIR_MPS
from uwbphase.reference import spline_operator


def densest_value(z, radius: float) -> float:
    """The delayed initialisation's start of the pre-robustness pipeline, which this bench
    keeps: z* = the z_j with the most z_i within +-radius (ties: earliest), then the median
    of the z_i within +-radius of z* (NaN if z is empty)."""
    z = np.asarray(z, float)
    z = z[np.isfinite(z)]
    if z.size == 0:
        return math.nan
    counts = (np.abs(z[:, None] - z[None, :]) <= radius).sum(axis=1)
    centre = z[int(np.argmax(counts))]
    return float(np.median(z[np.abs(z - centre) <= radius]))


TWO_PI = 2.0 * math.pi


def _round_half_away(x: float) -> float:
    return math.copysign(math.floor(abs(x) + 0.5), x)


class _Cfar:
    """Precomputed CA-CFAR window edges for one upsampled length."""

    def __init__(self, n: int, guard: int, reference: int, smoothing: int) -> None:
        k = np.arange(n)
        lag_lo = np.clip(k - guard - reference, 0, n)
        lag_hi = np.clip(k - guard, 0, n)
        lead_lo = np.clip(k + guard + 1, 0, n)
        lead_hi = np.clip(k + guard + reference + 1, 0, n)
        # noise = (P[lag_hi] - P[lag_lo] + P[lead_hi] - P[lead_lo]) / count, one gather of P
        self.edges = np.concatenate([lag_hi, lead_hi, lag_lo, lead_lo])
        count = (lag_hi - lag_lo) + (lead_hi - lead_lo)
        self.inv_count = np.where(count > 0, 1.0 / np.maximum(count, 1), 0.0)
        self.empty = np.flatnonzero(count == 0)
        self.n = n
        self.prefix = np.zeros(n + 1)
        self.smoothing = smoothing
        if smoothing > 1:
            self.smooth_hi = np.clip(k + smoothing // 2 + 1, 0, n)
            self.smooth_lo = np.clip(k - (smoothing - 1) // 2, 0, n)
            self.smooth_inv = 1.0 / (self.smooth_hi - self.smooth_lo)

    def amplitude_and_noise(self, magnitude: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = self.prefix
        a = magnitude
        if self.smoothing > 1:
            np.cumsum(a, out=p[1:])
            a = (p[self.smooth_hi] - p[self.smooth_lo]) * self.smooth_inv
        np.cumsum(a, out=p[1:])
        g = p[self.edges].reshape(4, self.n)
        noise = ((g[0] - g[2]) + (g[1] - g[3])) * self.inv_count
        np.maximum(noise, 0.0, out=noise)
        if self.empty.size:
            noise[self.empty] = np.inf
        return a, noise


def _parabolic(a: np.ndarray, k: np.ndarray) -> np.ndarray:
    """delta = 0.5 (a[k-1] - a[k+1]) / (a[k-1] - 2 a[k] + a[k+1]) in [-1/2, 1/2] (k interior)."""
    left, mid, right = a[k - 1], a[k], a[k + 1]
    den = left - 2.0 * mid + right
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(den != 0.0, 0.5 * (left - right) / den, 0.0)
    return np.clip(delta, -0.5, 0.5)


class FastParticleFilter:
    """The filter of docs/architecture.md in whole arrays (state slot-major, preallocated)."""

    def __init__(self, n: int, wavelengths_m, geometry: tuple[float, float], seed: int, **p):
        self.n, self.k = n, len(wavelengths_m)
        self.lam = [float(x) for x in wavelengths_m]
        self.a, self.b2 = geometry
        for name in PARTICLE_FILTER_PARAMS:
            setattr(self, name, float(p[name]))
        self.rng = np.random.Generator(np.random.PCG64(seed))
        self.d, self.v = np.zeros(n), np.zeros(n)
        self.prev_d = np.full((self.k, n), np.nan)
        self.has_prev = [False] * self.k
        self.log_w, self.w = np.zeros(n), np.full(n, 1.0 / n)
        self.z = np.empty((3, n))
        self.tmp, self.ll = np.empty(n), np.empty(n)
        self.pointers = np.arange(n) / n
        self.ess = float(n)
        self.initialized = False
        nu = self.range_dof
        s = self.range_std_m
        if nu > 0:
            self.range_norm = (
                math.lgamma(0.5 * (nu + 1.0))
                - math.lgamma(0.5 * nu)
                - 0.5 * math.log(nu * math.pi)
                - math.log(s)
            )
        else:
            self.range_norm = -math.log(s * math.sqrt(TWO_PI))
        self.phase_norm = -math.log(self.phase_std_rad * math.sqrt(TWO_PI))

    def path(self, d: np.ndarray) -> np.ndarray:
        # L(d) = sqrt((2d - a)^2 + b^2)
        x = 2.0 * d - self.a
        x *= x
        x += self.b2
        return np.sqrt(x, out=x)

    def initialize(self, distance_m: float, velocity_mps: float = 0.0) -> None:
        z = self.rng.standard_normal((2, self.n))
        np.multiply(z[0], self.init_std_m, out=self.d)
        self.d += distance_m
        np.multiply(z[1], self.init_std_mps, out=self.v)
        self.v += velocity_mps
        self.prev_d.fill(np.nan)
        self.has_prev = [False] * self.k
        self._reset_weights()
        self.initialized = True

    def _reset_weights(self) -> None:
        self.log_w.fill(-math.log(self.n))
        self.w.fill(1.0 / self.n)
        self.ess = float(self.n)

    def predict(self, dt_s: float) -> None:
        # d += v dt + e_d, v += e_v, then d += delta, prev_d += delta (offset diffusion)
        scale = math.sqrt(max(dt_s, 0.0) / self.process_noise_ref_dt_s)
        z = self.rng.standard_normal(out=self.z)
        z[0] *= self.process_std_m * scale
        z[1] *= self.process_std_mps * scale
        np.multiply(self.v, dt_s, out=self.tmp)
        self.d += self.tmp
        self.d += z[0]
        self.v += z[1]
        if self.offset_std_m > 0:
            z[2] *= self.offset_std_m * scale
            self.d += z[2]
            self.prev_d += z[2]

    def mean_d_m(self) -> float:
        return float(self.w @ self.d)

    def update(self, slot: int, ranges: np.ndarray, range_w: np.ndarray, dphi: float) -> float:
        ll = self.ll
        ll.fill(0.0)
        if ranges.size:
            log_pi = np.log(range_w / range_w.sum())
            r = self.d[None, :] - ranges[:, None]
            r *= r
            nu, s2 = self.range_dof, self.range_std_m**2
            if nu > 0:
                # log t_nu = norm - (nu + 1)/2 log(1 + r^2 / (nu sigma^2))
                terms = np.log1p(r / (nu * s2)) * (-0.5 * (nu + 1.0))
            else:
                terms = r * (-0.5 / s2)
            if ranges.size == 1:
                ll += terms[0]
            else:
                terms += log_pi[:, None]
                top = terms.max(axis=0)
                terms -= top
                np.exp(terms, out=terms)
                ll += np.log(terms.sum(axis=0)) + top
            ll += self.range_norm
        if math.isfinite(dphi) and self.has_prev[slot]:
            # dphi_pred = -2 pi (L(d) - L(prev_d)) / lambda; r = wrap(dphi - dphi_pred)
            x = self.path(self.d)
            x -= self.path(self.prev_d[slot])
            x *= TWO_PI / self.lam[slot]
            x += dphi
            # wrap to (-pi, pi]: pi - ((pi - x) mod 2 pi)
            np.subtract(math.pi, x, out=x)
            np.mod(x, TWO_PI, out=x)
            np.subtract(math.pi, x, out=x)
            x *= x
            x *= -0.5 / self.phase_std_rad**2
            ll += x
            ll += self.phase_norm
        self.prev_d[slot] = self.d
        self.has_prev[slot] = True
        # log-sum-exp normalisation
        lw = self.log_w
        lw += ll
        top = lw.max()
        np.subtract(lw, top, out=self.w)
        np.exp(self.w, out=self.w)
        total = self.w.sum()
        self.w /= total
        lw -= top + math.log(total)
        self.ess = float(1.0 / (self.w @ self.w))
        return self.ess

    def estimate(self) -> tuple[float, float, float]:
        mean_d = float(self.w @ self.d)
        mean_v = float(self.w @ self.v)
        np.subtract(self.d, mean_d, out=self.tmp)
        self.tmp *= self.tmp
        return mean_d, mean_v, math.sqrt(max(float(self.w @ self.tmp), 0.0))

    def resample_if_needed(self) -> bool:
        if self.ess >= self.ess_threshold * self.n:
            return False
        c = np.cumsum(self.w)
        idx = np.searchsorted(c, self.pointers + self.rng.random() / self.n, side="right")
        np.minimum(idx, self.n - 1, out=idx)
        self.d = self.d[idx]
        self.v = self.v[idx]
        self.prev_d = self.prev_d[:, idx]
        self._reset_weights()
        return True


class FastNumpyRanger:
    """``ReferenceRanger``'s per-capture step, stages A-D, written for speed.

    Same constructor arguments; :meth:`process` returns
    ``(coarse_distance_m, dphi_rad, distance_m, velocity_mps, std_m)``.
    """

    def __init__(
        self,
        channels,
        center_frequencies_hz,
        tx_position_m,
        rx_position_m,
        cir_sample_period_s: float,
        stages: str,
        seed: int = 0,
        **params,
    ) -> None:
        p = params
        self.p = p
        self.slots = {int(c): i for i, c in enumerate(channels)}
        tx = np.asarray(tx_position_m, float)
        rx = np.asarray(rx_position_m, float)
        self.a = float(tx[0] + rx[0])
        self.b2 = float((tx[1] - rx[1]) ** 2 + (tx[2] - rx[2]) ** 2)
        self.baseline_m = float(np.linalg.norm(tx - rx))
        self.metres_per_bin = SPEED_OF_LIGHT_AIR_MPS * float(cir_sample_period_s)
        self.stages = stages
        self.f = int(p["upsample_factor"])
        self.slope = list(p["confidence_slope_per_db"])
        self.mid = list(p["confidence_midpoint_db"])
        self.prev_phase = [math.nan] * len(channels)
        self.prev_excess = [math.nan] * len(channels)
        self.t_last = math.nan
        self.init_z: list[float] = []
        self.init_t0 = math.nan
        self.m = -1
        lams = [SPEED_OF_LIGHT_AIR_MPS / f for f in center_frequencies_hz]
        self.pf = FastParticleFilter(
            int(p["n_particles"]),
            lams,
            (self.a, self.b2),
            seed,
            **{name: p[name] for name in PARTICLE_FILTER_PARAMS},
        )

    def _prepare(self, m: int) -> None:
        # the spline as one matrix, transposed for (m, 2) @ (m, M)
        self.wt = np.ascontiguousarray(spline_operator(m, self.f).T)
        n = self.wt.shape[1]
        p = self.p
        self.cfar = _Cfar(
            n, p["cfar_guard_bins"] * self.f, p["cfar_reference_bins"] * self.f, p["cfar_smoothing"]
        )
        self.m = m

    def coarse_m(self, excess_bins):
        # L = |tx - rx| + c (tau_peak - tau_LOS); d = (a + sqrt(max(L^2 - b^2, 0))) / 2
        path = self.baseline_m + self.metres_per_bin * excess_bins
        return 0.5 * (self.a + np.sqrt(np.maximum(path * path - self.b2, 0.0)))

    def _los(self, mag: np.ndarray, fp_index: float) -> tuple[int, float]:
        p, f, n = self.p, self.f, mag.size
        if math.isfinite(fp_index):
            lo = int(min(max(_round_half_away((fp_index - p["los_before_bins"]) * f), 0), n - 1))
            hi = int(min(max(_round_half_away((fp_index + p["los_after_bins"]) * f), 0), n - 1))
            if hi < lo:
                lo, hi = hi, lo
            cell = lo + int(np.argmax(mag[lo : hi + 1]))
        else:
            inner = mag[1:-1]
            strong = (inner >= mag[:-2]) & (inner > mag[2:])
            strong &= inner >= p["los_relative_threshold"] * mag.max()
            hits = np.flatnonzero(strong)
            cell = int(hits[0]) + 1 if hits.size else int(np.argmax(mag))
        delta = 0.0
        if 1 <= cell <= n - 2:
            left, mid, right = float(mag[cell - 1]), float(mag[cell]), float(mag[cell + 1])
            den = left - 2.0 * mid + right
            if den != 0.0:
                delta = min(max(0.5 * (left - right) / den, -0.5), 0.5)
        return cell, (cell + delta) / f

    def process(self, cir: np.ndarray, fp_index: float, channel: int, t_s: float):
        p, f = self.p, self.f
        slot = self.slots[int(channel)]
        if cir.shape[0] != self.m:
            self._prepare(cir.shape[0])
        # A: upsample both parts with one real matrix product
        pairs = np.asarray(cir, np.complex128).view(np.float64).reshape(-1, 2)
        u = (pairs.T @ self.wt).T.copy().view(np.complex128).ravel()
        mag = np.abs(u)
        los_cell, los_pos = self._los(mag, fp_index)
        a, noise = self.cfar.amplitude_and_noise(mag)
        inner = a[1:-1]
        peak = (inner >= a[:-2]) & (inner > a[2:]) & (inner > p["cfar_threshold"] * noise[1:-1])
        k = np.flatnonzero(peak) + 1
        pos = (k + _parabolic(a, k)) / f
        keep = pos >= los_pos + p["los_exclusion_bins"]
        k, pos = k[keep], pos[keep]
        cand_d = self.coarse_m(pos - los_pos)
        if math.isfinite(p["max_distance_m"]) and k.size:
            ok = cand_d <= p["max_distance_m"]
            k, pos, cand_d = k[ok], pos[ok], cand_d[ok]
        with np.errstate(divide="ignore"):
            snr = 20.0 * np.log10(a[k] / noise[k])
        target = None  # (position_bins, cell, snr_db)
        z = math.nan
        if k.size:
            best = int(np.argmax(snr))
            target = (float(pos[best]), int(k[best]), float(snr[best]))
            z = float(cand_d[best])
        elif math.isfinite(self.prev_excess[slot]):
            tpos = los_pos + self.prev_excess[slot]
            cell = int(min(max(_round_half_away(tpos * f), 0), u.size - 1))
            with np.errstate(divide="ignore"):
                tsnr = float(20.0 * np.log10(a[cell] / noise[cell]))
            target = (tpos, cell, tsnr)
            z = float(self.coarse_m(tpos - los_pos))
        # range candidates: the K highest-SNR, weights = confidence(snr)
        slope, mid = self.slope[slot], self.mid[slot]
        order = np.argsort(-snr, kind="stable")[: p["range_candidates"]]
        ranges = cand_d[order]
        range_w = 1.0 / (1.0 + np.exp(np.clip(-slope * (snr[order] - mid), -700.0, 700.0)))
        if ranges.size == 0 and math.isfinite(z):
            ranges, range_w = np.array([z]), np.array([1.0])
        pf = self.pf
        running = "D" in self.stages and pf.initialized
        predicted = math.nan
        if running:
            pf.predict(t_s - self.t_last)
            predicted = pf.mean_d_m()
        gate = p["phase_association_gate_m"]
        if gate > 0 and math.isfinite(predicted) and k.size:
            j = int(np.argmin(np.abs(cand_d - predicted)))
            if abs(cand_d[j] - predicted) <= gate:
                target = (float(pos[j]), int(k[j]), float(snr[j]))
        dphi = math.nan
        conf = math.nan
        continuous = True
        if target is not None:
            tpos, cell, tsnr = target
            excess = tpos - los_pos
            continuous = not (abs(excess - self.prev_excess[slot]) > p["phase_continuity_bins"])
            self.prev_excess[slot] = excess
            # phi = angle(h_target conj(h_LOS)); dphi = wrap(phi - phi_prev)
            h, r = u[cell], u[los_cell]
            prod = h * r.conjugate()
            phi = math.atan2(prod.imag, prod.real)
            if math.isfinite(self.prev_phase[slot]):
                dphi = math.pi - (math.pi - (phi - self.prev_phase[slot])) % TWO_PI
            self.prev_phase[slot] = phi
            conf = 1.0 / (1.0 + math.exp(min(max(-slope * (tsnr - mid), -700.0), 700.0)))
        use_phase = (
            "B" in self.stages
            and math.isfinite(dphi)
            and ("C" not in self.stages or (conf >= p["confidence_threshold"] and continuous))
        )
        if "D" not in self.stages:
            return z, dphi, z, math.nan, math.nan
        if running:
            pf.update(slot, ranges, range_w, dphi if use_phase else math.nan)
        else:
            if p["init_window_s"] > 0:
                if k.size:
                    if not self.init_z:
                        self.init_t0 = t_s
                    self.init_z.append(z)
                start = math.nan
                if self.init_z and t_s - self.init_t0 >= p["init_window_s"]:
                    start = densest_value(self.init_z, p["range_std_m"])
            else:
                start = z
            if not math.isfinite(start):
                return z, dphi, math.nan, math.nan, math.nan
            pf.initialize(start, 0.0)
            pf.update(slot, np.empty(0), np.empty(0), math.nan)
            self.init_z = []
        self.t_last = t_s
        est = pf.estimate()
        pf.resample_if_needed()
        return (z, dphi, *est)


__all__ = ["FastNumpyRanger", "FastParticleFilter"]
