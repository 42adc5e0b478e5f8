//! Measurement log-likelihoods: coarse range (a mixture over the capture's CFAR candidates of
//! Student-t or Gaussian terms) and the wrapped-Gaussian phase change.

use crate::geometry::Geometry;
use crate::{check_finite, check_len, check_positive, wrap_rad, CoreError, CoreResult};
use std::f64::consts::{PI, TAU};

/// Most range candidates one update can carry (`range_candidates` is validated against it).
pub const MAX_RANGE_CANDIDATES: usize = 16;

pub use crate::math::{ln_at_least_one, ln_at_least_one_lanes, ln_gamma, ln_positive};

/// The range noise model: Student-t with `dof` degrees of freedom and scale `sigma`, or a
/// Gaussian (`dof = 0`, the paper).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeNoise {
    /// `nu` (0: Gaussian).
    pub dof: f64,
    /// `sigma`, m.
    pub std_m: f64,
    /// t: `log Gamma((nu+1)/2) - log Gamma(nu/2) - 0.5 log(nu pi) - log sigma`;
    /// Gaussian: `-log(sigma sqrt(2 pi))`.
    log_norm: f64,
    /// t: `1 / (nu sigma^2)`; Gaussian: `1 / (2 sigma^2)`.
    inv_scale: f64,
    /// t: `(nu + 1) / 2`.
    half_dof_plus_one: f64,
}

impl RangeNoise {
    /// `std_m > 0`, `dof` finite and >= 0.
    pub fn new(std_m: f64, dof: f64) -> CoreResult<Self> {
        check_positive("range_std_m", std_m)?;
        check_dof(dof)?;
        Ok(if dof > 0.0 {
            Self {
                dof,
                std_m,
                log_norm: ln_gamma(0.5 * (dof + 1.0))
                    - ln_gamma(0.5 * dof)
                    - 0.5 * (dof * PI).ln()
                    - std_m.ln(),
                inv_scale: 1.0 / (dof * std_m * std_m),
                half_dof_plus_one: 0.5 * (dof + 1.0),
            }
        } else {
            Self {
                dof,
                std_m,
                log_norm: -(std_m * (TAU).sqrt()).ln(),
                inv_scale: 0.5 / (std_m * std_m),
                half_dof_plus_one: 0.0,
            }
        })
    }

    /// Which loop evaluates this model with `k` candidates.
    pub(crate) fn kind(&self, k: usize) -> RangeKind {
        if k == 0 {
            RangeKind::None
        } else if self.dof == 0.0 {
            if k == 1 {
                RangeKind::GaussianSingle
            } else {
                RangeKind::GaussianMixture
            }
        } else if self.dof == 3.0 {
            if k == 1 {
                RangeKind::StudentT3Single
            } else if k <= T3_FIXED_TERMS {
                RangeKind::StudentT3Fixed
            } else {
                RangeKind::StudentT3
            }
        } else {
            RangeKind::StudentT
        }
    }
}

pub(crate) fn check_dof(dof: f64) -> CoreResult<()> {
    if !(dof.is_finite() && dof >= 0.0) {
        return Err(CoreError::invalid(
            "range_dof",
            "a finite number >= 0 (0: Gaussian)",
            dof,
        ));
    }
    Ok(())
}

/// How the range term of one update is evaluated (monomorphised loops).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub(crate) enum RangeKind {
    None = 0,
    GaussianSingle = 1,
    GaussianMixture = 2,
    StudentT3Single = 3,
    StudentT3 = 4,
    StudentT = 5,
    StudentT3Fixed = 6,
}

/// Up to this many candidates the Student-t (nu = 3) mixture runs a loop of fixed length (the
/// unused terms have weight 0): a per-particle inner loop of run-time length keeps LLVM from
/// vectorising across particles, which cost ~20 us per capture at K = 4.
pub(crate) const T3_FIXED_TERMS: usize = 4;

/// The [`RangeKind`]s as `u8` codes, the const-generic parameter of the monomorphised
/// likelihood pass (rust/filter/mod.rs): one name per kind instead of bare numbers.
pub(crate) mod range_code {
    use super::RangeKind;
    pub const NONE: u8 = RangeKind::None as u8;
    pub const GAUSSIAN_SINGLE: u8 = RangeKind::GaussianSingle as u8;
    pub const GAUSSIAN_MIXTURE: u8 = RangeKind::GaussianMixture as u8;
    pub const STUDENT_T3_SINGLE: u8 = RangeKind::StudentT3Single as u8;
    pub const STUDENT_T3: u8 = RangeKind::StudentT3 as u8;
    pub const STUDENT_T: u8 = RangeKind::StudentT as u8;
    pub const STUDENT_T3_FIXED: u8 = RangeKind::StudentT3Fixed as u8;
}

/// `log sum_k exp(l_k - m)` with `m = max_k l_k` (finite): the log-sum-exp tail, so that
/// `log sum_k exp(l_k) = m + log_sum_exp_shifted(l, m)`.
#[inline(always)]
fn log_sum_exp_shifted(l: &[f64], m: f64) -> f64 {
    let mut s = 0.0;
    for &lk in l {
        s += super::weights::exp_non_positive(lk - m);
    }
    // s >= exp(0) = 1: the maximum's own term
    ln_at_least_one(s)
}

/// Range likelihood over the `K` candidates of one capture:
/// `log p(z | d) = log sum_k pi_k f(z_k - d; sigma)`, `pi_k = c_k / sum_j c_j`, `f` Student-t
/// (`nu > 0`) or Gaussian (`nu = 0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeMixture {
    noise: RangeNoise,
    k: usize,
    z_m: [f64; MAX_RANGE_CANDIDATES],
    /// `pi_k`.
    pi: [f64; MAX_RANGE_CANDIDATES],
    /// `log pi_k`.
    log_pi: [f64; MAX_RANGE_CANDIDATES],
    /// Outlier mixture: `log(1 - eps)` on the candidates' term, and the floor
    /// `log(eps u)` of the uniform outlier density `u` (0 and -inf: none, the paper).
    log_inlier: f64,
    log_floor: f64,
}

impl RangeMixture {
    /// Placeholder for monomorphised loops that do not use the range term.
    pub(crate) const NONE: RangeMixture = RangeMixture {
        noise: RangeNoise {
            dof: 0.0,
            std_m: 1.0,
            log_norm: 0.0,
            inv_scale: 0.0,
            half_dof_plus_one: 0.0,
        },
        k: 0,
        z_m: [0.0; MAX_RANGE_CANDIDATES],
        pi: [0.0; MAX_RANGE_CANDIDATES],
        log_pi: [0.0; MAX_RANGE_CANDIDATES],
        log_inlier: 0.0,
        log_floor: f64::NEG_INFINITY,
    };

    /// With an outlier component: `p(z | d) = (1 - eps) sum_k pi_k f(z_k - d) + eps u`, a
    /// uniform density `u` (1/m) over the distances the window can show. Evaluated as the
    /// max-mixture `log p ~ max(log(1 - eps) + log sum_k .., log(eps u))` (Olson and Agarwal's
    /// max-mixtures: within ln 2 of the sum, where the two terms cross, and no exp or log
    /// more per particle). A candidate metres away then costs a particle `log(eps u)`, not
    /// the tail of f: one bad measurement cannot dominate. `eps` in [0, 1): 0 is none.
    pub fn with_outliers(mut self, eps: f64, density_per_m: f64) -> CoreResult<Self> {
        if !(0.0..1.0).contains(&eps) {
            return Err(CoreError::invalid(
                "range_outlier_weight",
                "a fraction in [0, 1)",
                eps,
            ));
        }
        if eps > 0.0 {
            check_positive("outlier density", density_per_m)?;
            self.log_inlier = (1.0 - eps).ln();
            self.log_floor = (eps * density_per_m).ln();
        }
        Ok(self)
    }

    /// The outlier max-mixture on an inlier log-density `x` (NaN stays NaN).
    #[inline(always)]
    fn floored(&self, x: f64) -> f64 {
        let y = self.log_inlier + x;
        if y < self.log_floor {
            self.log_floor
        } else {
            y
        }
    }

    /// `z_m` finite (at most [`MAX_RANGE_CANDIDATES`]), `weights` finite, >= 0, with a
    /// positive sum, same length. An empty `z_m` is no range term.
    pub fn new(noise: RangeNoise, z_m: &[f64], weights: &[f64]) -> CoreResult<Self> {
        check_len("range_weights", z_m.len(), weights.len())?;
        if z_m.len() > MAX_RANGE_CANDIDATES {
            return Err(CoreError::invalid(
                "ranges_m",
                format!("at most {MAX_RANGE_CANDIDATES} range candidates"),
                z_m.len(),
            ));
        }
        for &z in z_m {
            check_finite("ranges_m", z)?;
        }
        let mut total = 0.0;
        for &w in weights {
            if !(w.is_finite() && w >= 0.0) {
                return Err(CoreError::invalid(
                    "range_weights",
                    "finite weights >= 0",
                    w,
                ));
            }
            total += w;
        }
        if !(z_m.is_empty() || (total > 0.0 && total.is_finite())) {
            return Err(CoreError::invalid(
                "range_weights",
                "weights with a positive finite sum",
                total,
            ));
        }
        let mut out = Self {
            noise,
            k: z_m.len(),
            ..Self::NONE
        };
        for (i, (&z, &w)) in z_m.iter().zip(weights).enumerate() {
            // pi_k = c_k / sum_j c_j
            let pi = w / total;
            out.z_m[i] = z;
            out.pi[i] = pi;
            out.log_pi[i] = pi.ln();
        }
        Ok(out)
    }

    /// Number of candidates (0: no range term).
    pub fn len(&self) -> usize {
        self.k
    }

    /// True if there is no candidate.
    pub fn is_empty(&self) -> bool {
        self.k == 0
    }

    pub(crate) fn kind(&self) -> RangeKind {
        self.noise.kind(self.k)
    }

    /// Gaussian, one candidate (the paper): `-(d - z)^2 / (2 sigma^2) - log(sigma sqrt(2 pi))`.
    #[inline(always)]
    pub fn log_gaussian_single(&self, d_m: f64) -> f64 {
        let r = d_m - self.z_m[0];
        self.floored(self.noise.log_norm - r * r * self.noise.inv_scale)
    }

    /// Gaussian mixture by log-sum-exp: `l_k = log pi_k - (z_k - d)^2 / (2 sigma^2)`,
    /// `log p = log_norm + m + log sum_k exp(l_k - m)`, `m = max_k l_k`.
    #[inline(always)]
    pub fn log_gaussian_mixture(&self, d_m: f64) -> f64 {
        self.log_mixture(d_m, |r2s| -r2s)
    }

    /// `log_norm + log sum_k exp(log pi_k + term((z_k - d)^2 / scale))` by log-sum-exp:
    /// `l_k = log pi_k + term(..)`, `m = max_k l_k`, `log p = log_norm + m + log sum exp(l_k - m)`.
    #[inline(always)]
    fn log_mixture(&self, d_m: f64, term: impl Fn(f64) -> f64) -> f64 {
        let mut l = [0.0; MAX_RANGE_CANDIDATES];
        let mut m = f64::NEG_INFINITY;
        for (lk, (&z, &lp)) in l
            .iter_mut()
            .zip(self.z_m.iter().zip(&self.log_pi))
            .take(self.k)
        {
            let r = d_m - z;
            *lk = lp + term(r * r * self.noise.inv_scale);
            m = if *lk > m { *lk } else { m };
        }
        self.floored(self.noise.log_norm + m + log_sum_exp_shifted(&l[..self.k], m))
    }

    /// Student-t, nu = 3, one candidate (the default): `log p = log_norm - 2 log(1 + (z - d)^2 /
    /// (3 sigma^2))` (pi = 1). No inner loop, so the particle loop vectorises.
    #[inline(always)]
    pub fn log_t3_single(&self, d_m: f64) -> f64 {
        let r = d_m - self.z_m[0];
        self.floored(
            self.noise.log_norm - 2.0 * ln_at_least_one(1.0 + r * r * self.noise.inv_scale),
        )
    }

    /// `out[i] = log_t3_single(d_m[i])` (its bits), eight at a time: each step of the
    /// logarithm over four SSE2 vectors side by side ([`ln_at_least_one_lanes`]).
    #[inline(always)]
    pub fn log_t3_single_into(&self, d_m: &[f64], out: &mut [f64]) {
        const L: usize = 8;
        let (mut oc, mut dc) = (out.chunks_exact_mut(L), d_m.chunks_exact(L));
        for (o, d) in (&mut oc).zip(&mut dc) {
            let q: [f64; L] = std::array::from_fn(|k| {
                let r = d[k] - self.z_m[0];
                1.0 + r * r * self.noise.inv_scale
            });
            let l = ln_at_least_one_lanes(q);
            for (ok, lk) in o.iter_mut().zip(l) {
                *ok = self.floored(self.noise.log_norm - 2.0 * lk);
            }
        }
        for (o, &d) in oc.into_remainder().iter_mut().zip(dc.remainder()) {
            *o = self.log_t3_single(d);
        }
    }

    /// Student-t, nu = 3 (power -2, no log or pow per term):
    /// `log p = log_norm + log sum_k pi_k (1 + (z_k - d)^2 / (3 sigma^2))^-2`.
    #[inline(always)]
    pub fn log_t3(&self, d_m: f64) -> f64 {
        let mut s = 0.0;
        for k in 0..self.k {
            let r = d_m - self.z_m[k];
            let q = 1.0 + r * r * self.noise.inv_scale;
            s += self.pi[k] / (q * q);
        }
        self.floored(self.noise.log_norm + ln_positive(s))
    }

    /// [`log_t3`](Self::log_t3) for `k <= 4` over a fixed four terms (the unused ones have
    /// `pi = 0`), so that the particle loop vectorises, and with one division instead of four:
    /// with `Q_k = q_k^2`, `sum_k pi_k / Q_k = (Q_23 (pi_0 Q_1 + pi_1 Q_0) + Q_01 (pi_2 Q_3 +
    /// pi_3 Q_2)) / (Q_01 Q_23)`, `Q_01 = Q_0 Q_1`, `Q_23 = Q_2 Q_3` (`1 <= q < 2e4` for
    /// distances within 100 m: the product stays far from overflow).
    #[inline(always)]
    pub fn log_t3_fixed(&self, d_m: f64) -> f64 {
        let mut big_q = [0.0; T3_FIXED_TERMS];
        for (k, qk) in big_q.iter_mut().enumerate() {
            let r = d_m - self.z_m[k];
            let q = 1.0 + r * r * self.noise.inv_scale;
            *qk = q * q;
        }
        let (q01, q23) = (big_q[0] * big_q[1], big_q[2] * big_q[3]);
        let num = q23 * (self.pi[0] * big_q[1] + self.pi[1] * big_q[0])
            + q01 * (self.pi[2] * big_q[3] + self.pi[3] * big_q[2]);
        self.floored(self.noise.log_norm + ln_positive(num / (q01 * q23)))
    }

    /// Student-t, any nu > 0, by log-sum-exp:
    /// `l_k = log pi_k - (nu + 1)/2 log(1 + (z_k - d)^2 / (nu sigma^2))`,
    /// `log p = log_norm + m + log sum_k exp(l_k - m)`.
    #[inline(always)]
    pub fn log_t(&self, d_m: f64) -> f64 {
        let half_dof_plus_one = self.noise.half_dof_plus_one;
        self.log_mixture(d_m, |r2s| -(half_dof_plus_one * r2s.ln_1p()))
    }

    /// `log p(z | d)` (0 without candidates).
    #[inline(always)]
    pub fn log_p(&self, d_m: f64) -> f64 {
        match self.kind() {
            RangeKind::None => 0.0,
            RangeKind::GaussianSingle => self.log_gaussian_single(d_m),
            RangeKind::GaussianMixture => self.log_gaussian_mixture(d_m),
            RangeKind::StudentT3 => self.log_t3(d_m),
            RangeKind::StudentT3Fixed => self.log_t3_fixed(d_m),
            RangeKind::StudentT3Single => self.log_t3_single(d_m),
            RangeKind::StudentT => self.log_t(d_m),
        }
    }
}

/// Wrapped-Gaussian phase-change likelihood of one channel:
/// `log p(dphi | d, d') = -0.5 (wrap(dphi - dphi_pred) / sigma)^2 - log(sigma sqrt(2 pi))`,
/// `dphi_pred = -2 pi (L(d) - L(d')) / lambda`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseLikelihood {
    dphi_rad: f64,
    /// `2 pi / lambda`, rad/m.
    wavenumber_rad_per_m: f64,
    inv_sigma: f64,
    log_norm: f64,
    /// Outlier mixture: `log p_in` on the Gaussian and the floor `log((1 - p_in) / (2 pi))`
    /// (0 and -inf: none, the paper).
    log_inlier: f64,
    log_floor: f64,
}

impl PhaseLikelihood {
    /// Placeholder for monomorphised loops that do not use the phase term.
    pub(crate) const NONE: PhaseLikelihood = PhaseLikelihood {
        dphi_rad: 0.0,
        wavenumber_rad_per_m: 0.0,
        inv_sigma: 0.0,
        log_norm: 0.0,
        log_inlier: 0.0,
        log_floor: f64::NEG_INFINITY,
    };

    /// Soft gating: `p(dphi | d, d') = p_in N_w(dphi; dphi_pred, sigma) + (1 - p_in) / (2 pi)`,
    /// `p_in` the probability that the phase belongs to the tracked reflection (a uniform
    /// phase otherwise), as the max-mixture `max(log p_in + log N_w, log((1 - p_in) / 2 pi))`.
    /// `p_in` in (0, 1]; 1 is the plain wrapped Gaussian.
    pub fn with_inlier_probability(mut self, p_in: f64) -> CoreResult<Self> {
        if !(p_in > 0.0 && p_in <= 1.0) {
            return Err(CoreError::invalid(
                "phase inlier probability",
                "a number in (0, 1]",
                p_in,
            ));
        }
        if p_in < 1.0 {
            self.log_inlier = p_in.ln();
            self.log_floor = ((1.0 - p_in) / TAU).ln();
        }
        Ok(self)
    }

    /// `dphi_rad` finite, `wavelength_m > 0`, `phase_std_rad > 0`.
    pub fn new(dphi_rad: f64, wavelength_m: f64, phase_std_rad: f64) -> CoreResult<Self> {
        check_finite("dphi_rad", dphi_rad)?;
        check_positive("wavelength_m", wavelength_m)?;
        check_positive("phase_std_rad", phase_std_rad)?;
        Ok(Self {
            dphi_rad,
            wavenumber_rad_per_m: 2.0 * PI / wavelength_m,
            inv_sigma: 1.0 / phase_std_rad,
            log_norm: -(phase_std_rad * TAU.sqrt()).ln(),
            ..Self::NONE
        })
    }

    /// Log-likelihood from the path lengths `L(d)` and `L(d')` (NaN if `L(d')` is NaN).
    #[inline(always)]
    pub fn log_p_from_paths(&self, path_m: f64, prev_path_m: f64) -> f64 {
        // dphi - dphi_pred = dphi + 2 pi (L(d) - L(d')) / lambda
        let r = wrap_rad(self.dphi_rad + self.wavenumber_rad_per_m * (path_m - prev_path_m))
            * self.inv_sigma;
        let x = self.log_norm + self.log_inlier - 0.5 * r * r;
        if x < self.log_floor {
            self.log_floor
        } else {
            x
        }
    }
}

/// `log p(z | d) = log sum_k pi_k f(z_k - d)` per particle (no candidates: all zeros).
pub fn range_log_likelihood(
    d_m: &[f64],
    z_m: &[f64],
    weights: &[f64],
    range_std_m: f64,
    dof: f64,
) -> CoreResult<Vec<f64>> {
    let lik = RangeMixture::new(RangeNoise::new(range_std_m, dof)?, z_m, weights)?;
    Ok(d_m.iter().map(|&d| lik.log_p(d)).collect())
}

/// `log p(dphi | d, d')` per particle; 0 where `prev_d` is NaN; `dphi_rad` NaN: all zeros.
pub fn phase_log_likelihood(
    d_m: &[f64],
    prev_d_m: &[f64],
    dphi_rad: f64,
    wavelength_m: f64,
    phase_std_rad: f64,
    geometry: &Geometry,
) -> CoreResult<Vec<f64>> {
    check_len("prev_d", d_m.len(), prev_d_m.len())?;
    if dphi_rad.is_nan() {
        check_positive("wavelength_m", wavelength_m)?;
        check_positive("phase_std_rad", phase_std_rad)?;
        return Ok(vec![0.0; d_m.len()]);
    }
    let lik = PhaseLikelihood::new(dphi_rad, wavelength_m, phase_std_rad)?;
    Ok(d_m
        .iter()
        .zip(prev_d_m)
        .map(|(&d, &p)| {
            let t = lik.log_p_from_paths(geometry.path_m(d), geometry.path_m(p));
            if p.is_nan() {
                0.0
            } else {
                t
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_gaussian_matches_closed_form() {
        let ll = range_log_likelihood(&[1.0, 1.07, 4.0], &[1.0], &[1.0], 0.07, 0.0).unwrap();
        let norm = -(0.07 * (2.0 * PI).sqrt()).ln();
        assert!((ll[0] - norm).abs() < 1e-12);
        assert!((ll[1] - (norm - 0.5)).abs() < 1e-12);
        // 3 m off: -0.5 (3 / 0.07)^2, large but finite (no underflow to -inf)
        assert!((ll[2] - (norm - 0.5 * (3.0f64 / 0.07).powi(2))).abs() < 1e-9);
        assert_eq!(
            range_log_likelihood(&[1.0], &[], &[], 0.07, 0.0).unwrap(),
            vec![0.0]
        );
        assert!(range_log_likelihood(&[1.0], &[1.0], &[1.0], 0.0, 0.0).is_err());
        assert!(range_log_likelihood(&[1.0], &[1.0], &[1.0], 0.07, -1.0).is_err());
        assert!(range_log_likelihood(&[1.0], &[1.0], &[0.0], 0.07, 3.0).is_err());
        assert!(range_log_likelihood(&[1.0], &[1.0, 2.0], &[1.0], 0.07, 3.0).is_err());
        assert!(range_log_likelihood(&[1.0], &[f64::NAN], &[1.0], 0.07, 3.0).is_err());
        assert!(range_log_likelihood(&[1.0], &[1.0; 17], &[1.0; 17], 0.07, 3.0).is_err());
    }

    /// Direct (non-log-domain) mixture density for checks.
    fn direct_density(d: f64, z: &[f64], w: &[f64], sigma: f64, nu: f64) -> f64 {
        let total: f64 = w.iter().sum();
        z.iter()
            .zip(w)
            .map(|(&zk, &wk)| {
                let r = (zk - d) / sigma;
                let f = if nu > 0.0 {
                    (ln_gamma(0.5 * (nu + 1.0)) - ln_gamma(0.5 * nu)).exp()
                        / ((nu * PI).sqrt() * sigma)
                        * (1.0 + r * r / nu).powf(-0.5 * (nu + 1.0))
                } else {
                    (-0.5 * r * r).exp() / (sigma * TAU.sqrt())
                };
                wk / total * f
            })
            .sum()
    }

    #[test]
    fn t3_single_lanes_give_its_bits() {
        // eight at a time and the remainder one by one, with and without the outlier floor,
        // far tails (the floor), the candidate itself, NaN
        let noise = RangeNoise::new(0.07, 3.0).unwrap();
        for eps in [0.0, 0.05] {
            let lik = RangeMixture::new(noise, &[2.0], &[1.0])
                .unwrap()
                .with_outliers(eps, 0.1)
                .unwrap();
            let mut d: Vec<f64> = (0..1003).map(|i| -3.0 + 0.0071 * f64::from(i)).collect();
            d.extend([2.0, 1e150, -1e150, f64::NAN, 2.0 + 1e-300]);
            let mut out = vec![0.0; d.len()];
            lik.log_t3_single_into(&d, &mut out);
            for (&x, &o) in d.iter().zip(&out) {
                let e = lik.log_t3_single(x);
                assert!(
                    o.to_bits() == e.to_bits() || (o.is_nan() && e.is_nan()),
                    "{x}"
                );
            }
        }
    }

    #[test]
    fn range_mixtures_match_the_direct_density() {
        let z = [1.0, 1.3, 2.2, 0.4];
        let w = [0.9, 0.2, 0.6, 0.05];
        let d = [0.9, 1.0, 1.15, 1.8, 2.3];
        for nu in [0.0, 1.0, 2.5, 3.0, 10.0] {
            for k in 1..=4 {
                let ll = range_log_likelihood(&d, &z[..k], &w[..k], 0.07, nu).unwrap();
                for (&di, &l) in d.iter().zip(&ll) {
                    let p = direct_density(di, &z[..k], &w[..k], 0.07, nu);
                    assert!(
                        (l - p.ln()).abs() < 1e-10 * p.ln().abs().max(1.0),
                        "nu {nu} k {k} d {di}: {l} vs {}",
                        p.ln()
                    );
                }
            }
        }
        // a far candidate barely changes a t mixture near the right one, unlike a Gaussian
        let near = range_log_likelihood(&[1.0], &[1.0], &[1.0], 0.07, 3.0).unwrap()[0];
        let far = range_log_likelihood(&[1.0], &[1.0, 4.0], &[1.0, 1.0], 0.07, 3.0).unwrap()[0];
        assert!((near - far - 2f64.ln()).abs() < 1e-3);
        // Gaussian mixture far from every candidate: finite (log-sum-exp), no -inf
        let g = range_log_likelihood(&[30.0], &[1.0, 2.0], &[1.0, 1.0], 0.07, 0.0).unwrap()[0];
        assert!(g.is_finite());
    }

    #[test]
    fn phase_likelihood_peaks_at_the_predicted_change_modulo_2pi() {
        let g = Geometry::new([0.186, 0.0, 0.181], [0.0; 3]).unwrap();
        let lambda = 0.04618;
        let (d_prev, d) = (2.0, 2.003);
        let pred = -2.0 * PI * (g.path_m(d) - g.path_m(d_prev)) / lambda;
        let sigma = 0.04;
        let norm = -(sigma * (2.0 * PI).sqrt()).ln();
        // exact, shifted by 2 pi (wrapped) and off by one sigma
        for (dphi, expect) in [
            (wrap_rad(pred), norm),
            (wrap_rad(pred + 2.0 * PI), norm),
            (wrap_rad(pred + sigma), norm - 0.5),
        ] {
            let ll = phase_log_likelihood(&[d], &[d_prev], dphi, lambda, sigma, &g).unwrap();
            assert!((ll[0] - expect).abs() < 1e-9, "{} vs {expect}", ll[0]);
        }
        // a residual near +-pi is treated the same from both sides
        let a = phase_log_likelihood(
            &[d],
            &[d_prev],
            wrap_rad(pred + PI - 1e-6),
            lambda,
            sigma,
            &g,
        )
        .unwrap()[0];
        let b = phase_log_likelihood(
            &[d],
            &[d_prev],
            wrap_rad(pred - PI + 1e-6),
            lambda,
            sigma,
            &g,
        )
        .unwrap()[0];
        assert!((a - b).abs() < 1e-6 * a.abs());
        // no previous distance: no term
        let ll = phase_log_likelihood(&[d], &[f64::NAN], 0.3, lambda, sigma, &g).unwrap();
        assert_eq!(ll[0], 0.0);
    }
}
