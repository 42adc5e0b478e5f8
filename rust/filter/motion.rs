//! Constant-velocity motion model (prediction step).

use crate::{check_len, check_non_negative, CoreResult};

/// Process-noise standard deviation over `dt_s`: `sigma sqrt(dt / ref_dt)` (the per-step
/// values are quoted at `ref_dt`).
#[inline]
pub fn scaled_process_std(std_per_ref_step: f64, dt_s: f64, ref_dt_s: f64) -> f64 {
    std_per_ref_step * (dt_s / ref_dt_s).sqrt()
}

/// Checks `d`, `v`, `eps_d`, `eps_v` have one length and `dt_s` is finite and >= 0.
pub fn check_predict_args(
    d: &[f64],
    v: &[f64],
    dt_s: f64,
    eps_d: &[f64],
    eps_v: &[f64],
) -> CoreResult<()> {
    check_len("v", d.len(), v.len())?;
    check_len("eps_d", d.len(), eps_d.len())?;
    check_len("eps_v", d.len(), eps_v.len())?;
    check_non_negative("dt_s", dt_s)?;
    Ok(())
}

/// Constant-velocity prediction with already-scaled noise, in place:
/// `d += v dt + e_d`, `v += e_v` (the position uses the velocity before its update).
pub fn predict(
    d: &mut [f64],
    v: &mut [f64],
    dt_s: f64,
    eps_d: &[f64],
    eps_v: &[f64],
) -> CoreResult<()> {
    check_predict_args(d, v, dt_s, eps_d, eps_v)?;
    for (((d, v), ed), ev) in d.iter_mut().zip(v.iter_mut()).zip(eps_d).zip(eps_v) {
        // d_i = d_{i-1} + v_{i-1} dt + e_d ; v_i = v_{i-1} + e_v
        *d += *v * dt_s + ed;
        *v += ev;
    }
    Ok(())
}

/// Absolute-offset diffusion, in place: `d += delta`, `prev_d[c] += delta` for every slot `c`
/// (`prev_d` slot-major `[slot][particle]`; NaN stays NaN). The increments `d - prev_d[c]`, and
/// so the phase likelihood, are unchanged; only the range term sees the shift.
pub fn diffuse_offset(d: &mut [f64], prev_d: &mut [f64], delta: &[f64]) -> CoreResult<()> {
    check_len("delta", d.len(), delta.len())?;
    let n = d.len();
    if n == 0 || prev_d.len() % n != 0 {
        return check_len("prev_d", n, prev_d.len());
    }
    for (x, dx) in d.iter_mut().zip(delta) {
        // d_i <- d_i + delta_i
        *x += dx;
    }
    for row in prev_d.chunks_exact_mut(n) {
        for (x, dx) in row.iter_mut().zip(delta) {
            // prev_d_i <- prev_d_i + delta_i (NaN + delta = NaN)
            *x += dx;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_velocity_step() {
        let mut d = vec![1.0, 2.0];
        let mut v = vec![0.5, -1.0];
        predict(&mut d, &mut v, 0.1, &[0.0, 0.01], &[0.2, 0.0]).unwrap();
        assert!((d[0] - 1.05).abs() < 1e-15);
        assert!((d[1] - (2.0 - 0.1 + 0.01)).abs() < 1e-15);
        assert_eq!(v, vec![0.7, -1.0]);
        assert!(predict(&mut d, &mut v, -1.0, &[0.0; 2], &[0.0; 2]).is_err());
        assert!(predict(&mut d, &mut v, 0.1, &[0.0; 3], &[0.0; 2]).is_err());
        assert!((scaled_process_std(0.06, 0.032, 0.008) - 0.12).abs() < 1e-15);
    }

    #[test]
    fn offset_diffusion_keeps_increments() {
        let mut d = vec![1.0, 2.0];
        let mut prev = vec![0.9, f64::NAN, 1.5, 2.1];
        diffuse_offset(&mut d, &mut prev, &[0.25, -0.125]).unwrap();
        assert_eq!(d, vec![1.25, 1.875]);
        assert_eq!(prev[0], 1.15);
        assert!(prev[1].is_nan());
        assert_eq!(prev[2], 1.75);
        assert_eq!(prev[3], 1.975);
        assert!(diffuse_offset(&mut d, &mut prev, &[0.0]).is_err());
        assert!(diffuse_offset(&mut d, &mut prev[..3], &[0.0, 0.0]).is_err());
    }
}
