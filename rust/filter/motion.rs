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
}
