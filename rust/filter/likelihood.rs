//! Measurement log-likelihoods: coarse range (Gaussian with an optional uniform outlier
//! floor) and the wrapped-Gaussian phase change.

use crate::geometry::Geometry;
use crate::{check_finite, check_len, check_positive, wrap_rad, CoreError, CoreResult};
use std::f64::consts::{PI, TAU};

/// `log(a + b)` from `log a`, `log b`: `max + log1p(exp(-|la - lb|))` (exact at -inf).
#[inline(always)]
pub fn log_add_exp(la: f64, lb: f64) -> f64 {
    let hi = la.max(lb);
    if hi == f64::NEG_INFINITY {
        return hi;
    }
    hi + (-(la - lb).abs()).exp().ln_1p()
}

/// Range likelihood `p(z | d) = (1 - eps) N(z; d, sigma^2) + eps / span`, in log domain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeLikelihood {
    z_m: f64,
    /// `1 / (2 sigma^2)`.
    inv_two_var: f64,
    /// `-log(sigma sqrt(2 pi))`.
    log_norm: f64,
    /// `log(1 - eps)`.
    log_inlier: f64,
    /// `log(eps / span)` (-inf for eps = 0).
    log_outlier: f64,
    mixture: bool,
}

impl RangeLikelihood {
    /// Placeholder for monomorphised loops that do not use the range term.
    pub(crate) const NONE: RangeLikelihood = RangeLikelihood {
        z_m: 0.0,
        inv_two_var: 0.0,
        log_norm: 0.0,
        log_inlier: 0.0,
        log_outlier: f64::NEG_INFINITY,
        mixture: false,
    };

    /// `z_m` finite, `range_std_m > 0`, `outlier_prob` in [0, 1], `outlier_span_m > 0` if used.
    pub fn new(
        z_m: f64,
        range_std_m: f64,
        outlier_prob: f64,
        outlier_span_m: f64,
    ) -> CoreResult<Self> {
        check_finite("range_m", z_m)?;
        check_positive("range_std_m", range_std_m)?;
        check_outlier(outlier_prob, outlier_span_m)?;
        let mixture = outlier_prob > 0.0;
        Ok(Self {
            z_m,
            inv_two_var: 0.5 / (range_std_m * range_std_m),
            log_norm: -(range_std_m * (TAU).sqrt()).ln(),
            log_inlier: (-outlier_prob).ln_1p(),
            log_outlier: if mixture {
                (outlier_prob / outlier_span_m).ln()
            } else {
                f64::NEG_INFINITY
            },
            mixture,
        })
    }

    /// True if the outlier floor is active (`eps > 0`).
    pub fn is_mixture(&self) -> bool {
        self.mixture
    }

    /// `log N(z; d, sigma^2) = -(d - z)^2 / (2 sigma^2) - log(sigma sqrt(2 pi))`.
    #[inline(always)]
    pub fn log_gaussian(&self, d_m: f64) -> f64 {
        let r = d_m - self.z_m;
        self.log_norm - r * r * self.inv_two_var
    }

    /// `log((1 - eps) N + eps / span) = logaddexp(log(1 - eps) + log N, log(eps / span))`.
    #[inline(always)]
    pub fn log_mixture(&self, d_m: f64) -> f64 {
        log_add_exp(self.log_inlier + self.log_gaussian(d_m), self.log_outlier)
    }

    /// `log p(z | d)`.
    #[inline(always)]
    pub fn log_p(&self, d_m: f64) -> f64 {
        if self.mixture {
            self.log_mixture(d_m)
        } else {
            self.log_gaussian(d_m)
        }
    }
}

pub(crate) fn check_outlier(outlier_prob: f64, outlier_span_m: f64) -> CoreResult<()> {
    if !(0.0..=1.0).contains(&outlier_prob) {
        return Err(CoreError::invalid(
            "range_outlier_prob",
            "a probability in [0, 1]",
            outlier_prob,
        ));
    }
    if outlier_prob > 0.0 {
        check_positive("range_outlier_span_m", outlier_span_m)?;
    }
    Ok(())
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
}

impl PhaseLikelihood {
    /// Placeholder for monomorphised loops that do not use the phase term.
    pub(crate) const NONE: PhaseLikelihood = PhaseLikelihood {
        dphi_rad: 0.0,
        wavenumber_rad_per_m: 0.0,
        inv_sigma: 0.0,
        log_norm: 0.0,
    };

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
        })
    }

    /// Log-likelihood from the path lengths `L(d)` and `L(d')` (NaN if `L(d')` is NaN).
    #[inline(always)]
    pub fn log_p_from_paths(&self, path_m: f64, prev_path_m: f64) -> f64 {
        // dphi - dphi_pred = dphi + 2 pi (L(d) - L(d')) / lambda
        let r = wrap_rad(self.dphi_rad + self.wavenumber_rad_per_m * (path_m - prev_path_m))
            * self.inv_sigma;
        self.log_norm - 0.5 * r * r
    }
}

/// `log p(z | d)` per particle; `z_m` NaN: no range term (all zeros).
pub fn range_log_likelihood(
    d_m: &[f64],
    z_m: f64,
    range_std_m: f64,
    outlier_prob: f64,
    outlier_span_m: f64,
) -> CoreResult<Vec<f64>> {
    if z_m.is_nan() {
        check_positive("range_std_m", range_std_m)?;
        check_outlier(outlier_prob, outlier_span_m)?;
        return Ok(vec![0.0; d_m.len()]);
    }
    let lik = RangeLikelihood::new(z_m, range_std_m, outlier_prob, outlier_span_m)?;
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
        let ll = range_log_likelihood(&[1.0, 1.07, 4.0], 1.0, 0.07, 0.0, 10.0).unwrap();
        let norm = -(0.07 * (2.0 * PI).sqrt()).ln();
        assert!((ll[0] - norm).abs() < 1e-12);
        assert!((ll[1] - (norm - 0.5)).abs() < 1e-12);
        // 3 m off: -0.5 (3 / 0.07)^2, large but finite (no underflow to -inf)
        assert!((ll[2] - (norm - 0.5 * (3.0f64 / 0.07).powi(2))).abs() < 1e-9);
        assert!(range_log_likelihood(&[1.0], f64::NAN, 0.07, 0.0, 1.0).unwrap() == vec![0.0]);
        assert!(range_log_likelihood(&[1.0], 1.0, 0.0, 0.0, 1.0).is_err());
        assert!(range_log_likelihood(&[1.0], 1.0, 0.07, 1.5, 1.0).is_err());
    }

    #[test]
    fn range_mixture_is_stable_in_log_domain() {
        let (eps, span) = (0.1, 10.0);
        let ll = range_log_likelihood(&[1.0, 1.05, 30.0], 1.0, 0.07, eps, span).unwrap();
        for (&d, &l) in [1.0f64, 1.05].iter().zip(&ll) {
            let g =
                (-(d - 1.0f64).powi(2) / (2.0 * 0.07 * 0.07)).exp() / (0.07 * (2.0 * PI).sqrt());
            assert!((l - ((1.0 - eps) * g + eps / span).ln()).abs() < 1e-12);
        }
        // far outlier: the Gaussian underflows, the mixture is the floor log(eps / span)
        assert!((ll[2] - (eps / span).ln()).abs() < 1e-12);
        assert_eq!(
            log_add_exp(f64::NEG_INFINITY, f64::NEG_INFINITY),
            f64::NEG_INFINITY
        );
        assert!((log_add_exp(0.0, 0.0) - 2f64.ln()).abs() < 1e-15);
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
