"""benches/fast_numpy.py with its particle-filter loops compiled by numba (benchmark only).

What a user who reaches for numba would write: the per-capture control flow stays Python (the
same as fast_numpy's), and the filter's per-particle work (prediction, range and phase
likelihood, log-sum-exp normalisation, moments, systematic resampling) runs as ``@njit``
loops, one pass each, over the same preallocated arrays; the normals are drawn in bulk by
numpy's generator (numba's draws one at a time, ~3x slower). Like fast_numpy it is
statistically, not draw-for-draw, equal to the reference. Importing this module needs numba;
the first call compiles (the bench warms up first).
"""

from __future__ import annotations

import math

import numpy as np
from fast_numpy import FastNumpyRanger, FastParticleFilter
from numba import njit

from uwbphase.config import PARTICLE_FILTER_PARAMS

TWO_PI = 2.0 * math.pi


@njit(cache=False)
def _predict(d, v, prev_d, dt, z, sd, sv, so):
    # d += v dt + e_d, v += e_v; offset diffusion d += delta, prev_d[c] += delta
    n = d.size
    for i in range(n):
        d[i] += v[i] * dt + sd * z[0, i]
        v[i] += sv * z[1, i]
    if so > 0.0:
        for i in range(n):
            delta = so * z[2, i]
            d[i] += delta
            for c in range(prev_d.shape[0]):
                prev_d[c, i] += delta


@njit(cache=False)
def _range_term(r, nu, s2):
    # Student-t: -(nu + 1)/2 log(1 + r^2 / (nu sigma^2)); Gaussian (nu = 0): -r^2 / (2 sigma^2)
    if nu > 0:
        return -0.5 * (nu + 1.0) * math.log1p(r * r / (nu * s2))
    return -0.5 * r * r / s2


@njit(cache=False)
def _update(
    d,
    prev,
    log_w,
    w,
    ranges,
    log_pi,
    nu,
    s2,
    norm,
    use_phase,
    dphi,
    k_phase,
    a,
    b2,
    phase_scale,
    phase_norm,
):
    # log w += log sum_k pi_k t_nu(z_k - d) + log N(wrap(dphi - dphi_pred); sigma)
    n = d.size
    k = ranges.size
    top = -np.inf
    for i in range(n):
        ll = 0.0
        if k > 0:
            m = -np.inf
            for j in range(k):
                r = d[i] - ranges[j]
                m = max(m, _range_term(r, nu, s2) + log_pi[j])
            acc = 0.0
            for j in range(k):
                r = d[i] - ranges[j]
                acc += math.exp(_range_term(r, nu, s2) + log_pi[j] - m)
            ll += norm + m + math.log(acc)
        if use_phase:
            x = 2.0 * d[i] - a
            y = 2.0 * prev[i] - a
            pred = -k_phase * (math.sqrt(x * x + b2) - math.sqrt(y * y + b2))
            r = math.pi - ((math.pi - (dphi - pred)) % TWO_PI)
            ll += phase_norm - phase_scale * r * r
        log_w[i] += ll
        prev[i] = d[i]
        top = max(top, log_w[i])
    total = 0.0
    for i in range(n):
        w[i] = math.exp(log_w[i] - top)
        total += w[i]
    lse = top + math.log(total)
    sq = 0.0
    for i in range(n):
        w[i] /= total
        log_w[i] -= lse
        sq += w[i] * w[i]
    return 1.0 / sq


@njit(cache=False)
def _estimate(w, d, v):
    md = 0.0
    mv = 0.0
    for i in range(d.size):
        md += w[i] * d[i]
        mv += w[i] * v[i]
    var = 0.0
    for i in range(d.size):
        var += w[i] * (d[i] - md) ** 2
    return md, mv, math.sqrt(max(var, 0.0))


@njit(cache=False)
def _resample(w, d, v, prev_d, d_out, v_out, prev_out, u0):
    # systematic: pointer j at (u0 + j) / N takes the first i with cumsum(w)[i] > pointer
    n = w.size
    c = w[0]
    i = 0
    for j in range(n):
        p = (u0 + j) / n
        while c <= p and i < n - 1:
            i += 1
            c += w[i]
        d_out[j] = d[i]
        v_out[j] = v[i]
        for s in range(prev_d.shape[0]):
            prev_out[s, j] = prev_d[s, i]


class NumbaParticleFilter(FastParticleFilter):
    """FastParticleFilter with its per-particle passes as numba loops."""

    def __init__(self, n, wavelengths_m, geometry, seed, **p):
        super().__init__(n, wavelengths_m, geometry, seed, **p)
        self.d_out, self.v_out = np.empty(n), np.empty(n)
        self.prev_out = np.empty_like(self.prev_d)
        self.no_range = np.empty(0)

    def predict(self, dt_s: float) -> None:
        scale = math.sqrt(max(dt_s, 0.0) / self.process_noise_ref_dt_s)
        # the normals in bulk from numpy's generator (faster than numba's one at a time)
        _predict(
            self.d,
            self.v,
            self.prev_d,
            dt_s,
            self.rng.standard_normal(out=self.z),
            self.process_std_m * scale,
            self.process_std_mps * scale,
            self.offset_std_m * scale,
        )

    def update(self, slot, ranges, range_w, dphi) -> float:
        log_pi = np.log(range_w / range_w.sum()) if ranges.size else self.no_range
        use_phase = math.isfinite(dphi) and self.has_prev[slot]
        self.ess = _update(
            self.d,
            self.prev_d[slot],
            self.log_w,
            self.w,
            np.ascontiguousarray(ranges, dtype=np.float64),
            log_pi,
            self.range_dof,
            self.range_std_m**2,
            self.range_norm,
            use_phase,
            dphi if use_phase else 0.0,
            TWO_PI / self.lam[slot],
            self.a,
            self.b2,
            0.5 / self.phase_std_rad**2,
            self.phase_norm,
        )
        self.has_prev[slot] = True
        return self.ess

    def estimate(self):
        return _estimate(self.w, self.d, self.v)

    def resample_if_needed(self) -> bool:
        if self.ess >= self.ess_threshold * self.n:
            return False
        _resample(
            self.w,
            self.d,
            self.v,
            self.prev_d,
            self.d_out,
            self.v_out,
            self.prev_out,
            float(self.rng.random()),
        )
        self.d, self.d_out = self.d_out, self.d
        self.v, self.v_out = self.v_out, self.v
        self.prev_d, self.prev_out = self.prev_out, self.prev_d
        self._reset_weights()
        return True


class NumbaRanger(FastNumpyRanger):
    """FastNumpyRanger on the numba filter (same constructor and outputs)."""

    def __init__(self, *args, seed: int = 0, **params) -> None:
        super().__init__(*args, seed=seed, **params)
        old = self.pf
        self.pf = NumbaParticleFilter(
            old.n,
            old.lam,
            (old.a, old.b2),
            seed,
            **{name: getattr(old, name) for name in PARTICLE_FILTER_PARAMS},
        )


__all__ = ["NumbaRanger", "NumbaParticleFilter"]
