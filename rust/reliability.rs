//! Stage C: SNR -> confidence by a sigmoid.

use crate::{check_finite, CoreResult};

/// `confidence = 1 / (1 + exp(-slope (snr - midpoint)))`, the exponent clipped to [-700, 700]
/// (so `exp` stays finite, as the numpy twin); NaN SNR gives NaN.
#[inline]
pub fn confidence_scalar(snr_db: f64, slope_per_db: f64, midpoint_db: f64) -> f64 {
    let x = (-slope_per_db * (snr_db - midpoint_db)).clamp(-700.0, 700.0);
    1.0 / (1.0 + x.exp())
}

/// Sigmoid confidence of each SNR; slope and midpoint must be finite.
pub fn confidence(snr_db: &[f64], slope_per_db: f64, midpoint_db: f64) -> CoreResult<Vec<f64>> {
    check_finite("slope_per_db", slope_per_db)?;
    check_finite("midpoint_db", midpoint_db)?;
    Ok(snr_db
        .iter()
        .map(|&s| confidence_scalar(s, slope_per_db, midpoint_db))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigmoid_values() {
        let c = confidence(&[5.0, 1e6, -1e6, f64::NAN], 0.3, 5.0).unwrap();
        assert_eq!(c[0], 0.5);
        assert_eq!(c[1], 1.0);
        assert!(c[2] > 0.0 && c[2] < 1e-300);
        assert!(c[3].is_nan());
        // the paper's gate 0.7 sits at 5 + ln(0.7/0.3)/0.3 ~ 7.82 dB
        let snr_gate = 5.0 + (0.7f64 / 0.3).ln() / 0.3;
        assert!((confidence_scalar(snr_gate, 0.3, 5.0) - 0.7).abs() < 1e-12);
        assert!(confidence(&[1.0], f64::NAN, 5.0).is_err());
    }
}
