//! Stage A: natural cubic spline upsampling of a CIR.
//!
//! Knots at `0..m-1` (unit spacing), second derivative zero at both ends, real and imaginary
//! parts independently (a complex solve with real coefficients is exactly that). Evaluated at
//! `k / f` for `k = 0..(m-1) f`: `(m-1) f + 1` points, no extrapolation.
//!
//! With unit spacing the second derivatives `M_i` solve the tridiagonal system
//! `M_{i-1} + 4 M_i + M_{i+1} = 6 (y_{i-1} - 2 y_i + y_{i+1})`, `i = 1..m-2`, `M_0 = M_{m-1} = 0`.
//! Its Thomas factorisation depends only on `m` and is cached in [`Upsampler`]; the per-factor
//! evaluation weights are cached as well, so repeated calls with the same `(m, f)` do not
//! allocate.

use crate::{check_len, CirSample, Complex64, CoreError, CoreResult};

/// Number of output points of upsampling `m` samples by `factor`: `(m - 1) f + 1`.
pub fn upsampled_len(m: usize, factor: usize) -> CoreResult<usize> {
    if m < 2 {
        return Err(CoreError::invalid("cir", "at least 2 samples", m));
    }
    if factor < 1 {
        return Err(CoreError::invalid("factor", "an integer >= 1", factor));
    }
    (m - 1)
        .checked_mul(factor)
        .and_then(|x| x.checked_add(1))
        .ok_or_else(|| {
            CoreError::invalid("factor", "(m - 1) * factor + 1 to fit in memory", factor)
        })
}

/// Natural cubic spline upsampler with cached factorisation and buffers.
#[derive(Debug, Clone, Default)]
pub struct Upsampler {
    /// Length the factorisation was built for (0: none yet).
    m: usize,
    /// Thomas coefficients `c'_i` of the interior system, `c'_1 = 1/4`, `c'_i = 1 / (4 - c'_{i-1})`.
    c_prime: Vec<f64>,
    /// Factor the weights were built for (0: none yet).
    factor: usize,
    /// Per sub-cell `j = 0..f-1` with `t = j / f`: `[1 - t, t, ((1-t)^3 - (1-t)) / 6, (t^3 - t) / 6]`.
    weights: Vec<[f64; 4]>,
    /// Second derivatives `M_0..M_{m-1}` (scratch).
    second: Vec<Complex64>,
}

impl Upsampler {
    /// An empty upsampler; the factorisation is built on first use.
    pub fn new() -> Self {
        Self::default()
    }

    fn prepare(&mut self, m: usize, factor: usize) {
        if self.m != m {
            let n_interior = m.saturating_sub(2);
            self.c_prime.clear();
            let mut c = 0.0;
            for _ in 0..n_interior {
                // c'_i = 1 / (4 - c'_{i-1}), c'_0 = 0
                c = 1.0 / (4.0 - c);
                self.c_prime.push(c);
            }
            self.second.clear();
            self.second.resize(m, Complex64::new(0.0, 0.0));
            self.m = m;
        }
        if self.factor != factor {
            self.weights.clear();
            for j in 0..factor {
                let t = j as f64 / factor as f64;
                let a = 1.0 - t;
                // S(i + t) = (1-t) y_i + t y_{i+1} + ((1-t)^3 - (1-t)) M_i / 6 + (t^3 - t) M_{i+1} / 6
                self.weights
                    .push([a, t, (a * a * a - a) / 6.0, (t * t * t - t) / 6.0]);
            }
            self.factor = factor;
        }
    }

    /// Upsamples one CIR into `out` (length `(m-1) f + 1`).
    pub fn upsample_into<T: CirSample>(
        &mut self,
        cir: &[T],
        factor: usize,
        out: &mut [Complex64],
    ) -> CoreResult<()> {
        let m = cir.len();
        let n_out = upsampled_len(m, factor)?;
        check_len("out", n_out, out.len())?;
        if let Some(i) = cir.iter().position(|s| {
            let z = s.to_c64();
            !(z.re.is_finite() && z.im.is_finite())
        }) {
            return Err(CoreError::invalid(
                "cir",
                "finite samples",
                format!("{} at index {i}", cir[i].to_c64()),
            ));
        }
        self.prepare(m, factor);
        self.solve_second_derivatives(cir);
        self.evaluate(cir, out);
        Ok(())
    }

    /// Upsamples one CIR into a new vector.
    pub fn upsample<T: CirSample>(
        &mut self,
        cir: &[T],
        factor: usize,
    ) -> CoreResult<Vec<Complex64>> {
        let n_out = upsampled_len(cir.len(), factor)?;
        let mut out = vec![Complex64::new(0.0, 0.0); n_out];
        self.upsample_into(cir, factor, &mut out)?;
        Ok(out)
    }

    /// Upsamples the rows of a row-major `[n_rows, m]` array into `out` (`[n_rows, (m-1) f + 1]`).
    pub fn upsample_rows_into<T: CirSample>(
        &mut self,
        data: &[T],
        m: usize,
        factor: usize,
        out: &mut [Complex64],
    ) -> CoreResult<()> {
        let n_out = upsampled_len(m, factor)?;
        if data.len() % m != 0 {
            return Err(CoreError::invalid(
                "cir",
                format!("a multiple of the row length {m} elements"),
                data.len(),
            ));
        }
        let n_rows = data.len() / m;
        check_len("out", n_rows * n_out, out.len())?;
        for (row, out_row) in data.chunks_exact(m).zip(out.chunks_exact_mut(n_out)) {
            self.upsample_into(row, factor, out_row)?;
        }
        Ok(())
    }

    /// Thomas algorithm for `M_{i-1} + 4 M_i + M_{i+1} = 6 (y_{i-1} - 2 y_i + y_{i+1})`.
    fn solve_second_derivatives<T: CirSample>(&mut self, y: &[T]) {
        let m = y.len();
        let zero = Complex64::new(0.0, 0.0);
        let second = &mut self.second[..m];
        second[0] = zero;
        second[m - 1] = zero;
        if m < 3 {
            return;
        }
        let n = m - 2;
        // forward sweep: d'_i = (r_i - d'_{i-1}) c'_i (sub-diagonal 1, c'_i = 1 / (4 - c'_{i-1}))
        let mut prev = zero;
        for i in 0..n {
            let r = (y[i].to_c64() - y[i + 1].to_c64() * 2.0 + y[i + 2].to_c64()) * 6.0;
            prev = (r - prev) * self.c_prime[i];
            second[i + 1] = prev;
        }
        // back substitution: M_i = d'_i - c'_i M_{i+1}
        for i in (0..n.saturating_sub(1)).rev() {
            let next = second[i + 2];
            second[i + 1] -= next * self.c_prime[i];
        }
    }

    fn evaluate<T: CirSample>(&self, y: &[T], out: &mut [Complex64]) {
        let m = y.len();
        let f = self.factor;
        let second = &self.second[..m];
        for i in 0..m - 1 {
            let (y0, y1) = (y[i].to_c64(), y[i + 1].to_c64());
            let (m0, m1) = (second[i], second[i + 1]);
            let cells = &mut out[i * f..(i + 1) * f];
            for (o, w) in cells.iter_mut().zip(&self.weights) {
                // S = (1-t) y_i + t y_{i+1} + c M_i + d M_{i+1}
                *o = y0 * w[0] + y1 * w[1] + m0 * w[2] + m1 * w[3];
            }
        }
        out[(m - 1) * f] = y[m - 1].to_c64();
    }
}

/// Upsamples one CIR (convenience wrapper around [`Upsampler`]).
pub fn upsample<T: CirSample>(cir: &[T], factor: usize) -> CoreResult<Vec<Complex64>> {
    Upsampler::new().upsample(cir, factor)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(re: f64, im: f64) -> Complex64 {
        Complex64::new(re, im)
    }

    #[test]
    fn line_is_reproduced_exactly() {
        // y = 2 - 0.5 x + i (1 + 3x): every second difference is zero, so M = 0
        let y: Vec<Complex64> = (0..7)
            .map(|k| c(2.0 - 0.5 * k as f64, 1.0 + 3.0 * k as f64))
            .collect();
        let u = upsample(&y, 4).unwrap();
        assert_eq!(u.len(), 6 * 4 + 1);
        for (k, v) in u.iter().enumerate() {
            let x = k as f64 / 4.0;
            assert!((v.re - (2.0 - 0.5 * x)).abs() < 1e-12);
            assert!((v.im - (1.0 + 3.0 * x)).abs() < 1e-12);
        }
    }

    #[test]
    fn passes_through_knots_and_factor_one_is_identity() {
        let y: Vec<Complex64> = (0..9)
            .map(|k| c((k as f64 * 0.7).sin(), (k as f64 * 1.3).cos()))
            .collect();
        let u = upsample(&y, 5).unwrap();
        for (k, yk) in y.iter().enumerate() {
            assert_eq!(u[5 * k], *yk);
        }
        assert_eq!(upsample(&y, 1).unwrap(), y);
    }

    #[test]
    fn natural_spline_known_small_case() {
        // knots y = [0, 1, 0]: M_1 = 6 (0 - 2 + 0) / 4 = -3, S(0.5) = 0.5 + (0.125 - 0.5)(-3)/6
        let y = [c(0.0, 0.0), c(1.0, 2.0), c(0.0, 0.0)];
        let u = upsample(&y, 2).unwrap();
        let s_half = 0.5 + (0.125 - 0.5) * -3.0 / 6.0; // 0.6875
        assert!((u[1].re - s_half).abs() < 1e-15);
        assert!((u[1].im - 2.0 * s_half).abs() < 1e-15);
        assert!((u[3].re - s_half).abs() < 1e-15);
        // y = [0, 0, 1, 0]: system [4 1; 1 4] M = [6, -12] -> M = [2.4, -3.6]
        let y = [c(0.0, 0.0), c(0.0, 0.0), c(1.0, 0.0), c(0.0, 0.0)];
        let u = upsample(&y, 2).unwrap();
        // S(0.5) = (0.125 - 0.5)(2.4)/6 (only M_1 contributes on [0, 1])
        assert!((u[1].re - (0.125 - 0.5) * 2.4 / 6.0).abs() < 1e-15);
        // S(1.5) = 0.5 + (0.125 - 0.5)(2.4 - 3.6)/6
        assert!((u[3].re - (0.5 + (0.125 - 0.5) * (2.4 - 3.6) / 6.0)).abs() < 1e-15);
    }

    #[test]
    fn two_samples_give_a_straight_line() {
        let y = [c(1.0, -1.0), c(3.0, 1.0)];
        let u = upsample(&y, 4).unwrap();
        assert_eq!(u.len(), 5);
        assert!((u[1] - c(1.5, -0.5)).norm() < 1e-15);
    }

    #[test]
    fn rows_match_single_rows_and_cache_survives_length_change() {
        let data: Vec<Complex64> = (0..30).map(|k| c(k as f64 * 0.1, (k * k) as f64)).collect();
        let mut up = Upsampler::new();
        let mut out = vec![c(0.0, 0.0); 3 * 37];
        up.upsample_rows_into(&data, 10, 4, &mut out).unwrap();
        for r in 0..3 {
            let single = upsample(&data[r * 10..(r + 1) * 10], 4).unwrap();
            assert_eq!(&out[r * 37..(r + 1) * 37], &single[..]);
        }
        let short = up.upsample(&data[..5], 3).unwrap();
        assert_eq!(short, upsample(&data[..5], 3).unwrap());
    }

    #[test]
    fn complex32_input_matches_complex64() {
        let y32: Vec<crate::Complex32> = (0..6)
            .map(|k| crate::Complex32::new(k as f32 * 0.25, 1.0 - k as f32))
            .collect();
        let y64: Vec<Complex64> = y32.iter().map(|z| c(z.re as f64, z.im as f64)).collect();
        assert_eq!(upsample(&y32, 3).unwrap(), upsample(&y64, 3).unwrap());
    }

    #[test]
    fn invalid_input_is_an_error() {
        assert!(upsample(&[c(1.0, 0.0)], 2).is_err());
        assert!(upsample(&[c(1.0, 0.0), c(2.0, 0.0)], 0).is_err());
        assert!(upsample(&[c(1.0, 0.0), c(f64::NAN, 0.0)], 2).is_err());
        let mut up = Upsampler::new();
        let mut out = vec![c(0.0, 0.0); 3];
        assert!(up
            .upsample_into(&[c(1.0, 0.0), c(2.0, 0.0)], 4, &mut out)
            .is_err());
        assert!(up
            .upsample_rows_into(&[c(1.0, 0.0); 5], 2, 1, &mut out)
            .is_err());
    }
}
