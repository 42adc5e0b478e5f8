//! Stages A/B: parabolic sub-cell refinement and the line-of-sight (LOS) peak search.

use crate::{check_finite, CoreError, CoreResult};

/// Parabolic vertex offset through three neighbouring magnitudes:
/// `delta = 0.5 (a_{k-1} - a_{k+1}) / (a_{k-1} - 2 a_k + a_{k+1})`, 0 if the denominator is 0,
/// clipped to [-0.5, 0.5].
#[inline]
pub fn parabolic_offset(left: f64, centre: f64, right: f64) -> f64 {
    let denom = left - 2.0 * centre + right;
    if denom == 0.0 {
        return 0.0;
    }
    (0.5 * (left - right) / denom).clamp(-0.5, 0.5)
}

/// Refined position of cell `k` in cells: `k + delta`; `delta = 0` at the edges (no neighbour).
#[inline]
pub fn refine_cell(magnitude: &[f64], k: usize) -> f64 {
    if k == 0 || k + 1 >= magnitude.len() {
        return k as f64;
    }
    k as f64 + parabolic_offset(magnitude[k - 1], magnitude[k], magnitude[k + 1])
}

/// Rounds half away from zero (`f64::round`), saturating into `i64`.
#[inline]
pub(crate) fn round_to_i64(x: f64) -> i64 {
    x.round() as i64
}

/// Clips a (possibly negative) cell number to `[0, len - 1]`; `len >= 1`.
#[inline]
pub(crate) fn clip_cell(cell: i64, len: usize) -> usize {
    cell.clamp(0, len as i64 - 1) as usize
}

/// Index of the maximum (first on ties) of a non-empty slice.
#[inline]
fn argmax(a: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in a.iter().enumerate().skip(1) {
        if x > a[best] {
            best = i;
        }
    }
    best
}

/// LOS search parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LosParams {
    /// Search window start before `fp_index`, bins.
    pub before_bins: f64,
    /// Search window end after `fp_index`, bins.
    pub after_bins: f64,
    /// Without `fp_index`: first local maximum with `a >= relative_threshold * max(a)`.
    pub relative_threshold: f64,
    /// With `fp_index`: the first local maximum of the window with `a >= first_peak_fraction *
    /// max(window)`, not the window's largest (nothing arrives before the direct path: a
    /// target 0.5-0.8 m away is stronger than the LOS 1.5-4 bins after it, inside the window);
    /// 0: the window's largest (the paper).
    pub first_peak_fraction: f64,
}

impl Default for LosParams {
    fn default() -> Self {
        Self {
            before_bins: 2.0,
            after_bins: 4.0,
            relative_threshold: 0.5,
            first_peak_fraction: 0.0,
        }
    }
}

impl LosParams {
    /// Checks the parameters are finite (a reversed window is searched with its ends swapped).
    pub fn validate(&self) -> CoreResult<()> {
        check_finite("before_bins", self.before_bins)?;
        check_finite("after_bins", self.after_bins)?;
        check_finite("relative_threshold", self.relative_threshold)?;
        check_finite("first_peak_fraction", self.first_peak_fraction)?;
        Ok(())
    }
}

/// LOS cell and refined position (bins) on the unsmoothed upsampled magnitude.
///
/// - `fp_index` finite: argmax (first on ties) over cells
///   `[round((fp - before) f), round((fp + after) f)]` clipped to `[0, M-1]` (halves rounded
///   away from zero; ends swapped if reversed); with `first_peak_fraction > 0` the first
///   interior local maximum of that window with `a[k] >= first_peak_fraction * max(window)`
///   instead (none: the argmax).
/// - `fp_index` NaN: first interior local maximum (`a[k] >= a[k-1]`, `a[k] > a[k+1]`) with
///   `a[k] >= relative_threshold * max(a)`; none: global argmax.
///
/// Position = `(cell + delta) / f` with the parabolic offset of [`refine_cell`].
pub fn find_los(
    magnitude: &[f64],
    factor: usize,
    fp_index: f64,
    params: &LosParams,
) -> CoreResult<(usize, f64)> {
    let n = magnitude.len();
    if n == 0 {
        return Err(CoreError::invalid("upsampled", "at least 1 cell", 0));
    }
    if factor < 1 {
        return Err(CoreError::invalid("factor", "an integer >= 1", factor));
    }
    if fp_index.is_infinite() {
        return Err(CoreError::invalid(
            "fp_index",
            "a finite number or NaN",
            fp_index,
        ));
    }
    params.validate()?;
    let f = factor as f64;
    let cell = if fp_index.is_nan() {
        let a_max = magnitude.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let floor = params.relative_threshold * a_max;
        first_local_max(magnitude, 0, n - 1, floor).unwrap_or_else(|| argmax(magnitude))
    } else {
        // window [round((fp - before) f), round((fp + after) f)] clipped to [0, M-1]
        let lo = clip_cell(round_to_i64((fp_index - params.before_bins) * f), n);
        let hi = clip_cell(round_to_i64((fp_index + params.after_bins) * f), n);
        let (lo, hi) = if hi < lo { (hi, lo) } else { (lo, hi) };
        let best = lo + argmax(&magnitude[lo..=hi]);
        // (a floor that is not positive, or NaN: off)
        let floor = params.first_peak_fraction * magnitude[best];
        (floor > 0.0)
            .then(|| first_local_max(magnitude, lo, hi, floor))
            .flatten()
            .unwrap_or(best)
    };
    Ok((cell, refine_cell(magnitude, cell) / f))
}

/// The first interior local maximum (`a[k] >= a[k-1]`, `a[k] > a[k+1]`) among cells `[lo, hi]`
/// with `a[k] >= floor` (None: there is none).
fn first_local_max(a: &[f64], lo: usize, hi: usize, floor: f64) -> Option<usize> {
    (lo.max(1)..=hi.min(a.len().saturating_sub(2)))
        .find(|&k| a[k] >= a[k - 1] && a[k] > a[k + 1] && a[k] >= floor)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parabola_vertex_is_recovered() {
        // a(x) = 5 - (x - 10.3)^2 sampled at 9, 10, 11
        let a = |x: f64| 5.0 - (x - 10.3) * (x - 10.3);
        let d = parabolic_offset(a(9.0), a(10.0), a(11.0));
        assert!((d - 0.3).abs() < 1e-12);
        assert_eq!(parabolic_offset(1.0, 1.0, 1.0), 0.0);
        assert_eq!(parabolic_offset(0.0, 1.0, 10.0), -0.5);
    }

    #[test]
    fn los_with_fp_index_searches_the_window() {
        // peaks at cells 4 (in the window) and 30 (larger, outside)
        let mut a = vec![0.0; 40];
        a[3] = 1.0;
        a[4] = 2.0;
        a[5] = 1.5;
        a[30] = 10.0;
        let (cell, pos) = find_los(&a, 2, 2.0, &LosParams::default()).unwrap();
        assert_eq!(cell, 4);
        let delta = 0.5 * (1.0 - 1.5) / (1.0 - 4.0 + 1.5);
        assert!((pos - (4.0 + delta) / 2.0).abs() < 1e-15);
        // window clipped at the edges
        assert_eq!(find_los(&a, 2, -50.0, &LosParams::default()).unwrap().0, 0);
        assert_eq!(find_los(&a, 2, 500.0, &LosParams::default()).unwrap().0, 39);
    }

    #[test]
    fn los_with_a_first_peak_fraction_is_the_first_strong_peak_of_the_window() {
        // the LOS at cell 8, a target 3x stronger 6 cells later (both in the window), a
        // precursor at cell 5 under 0.3 of the largest
        let mut a = vec![0.0; 40];
        a[5] = 0.5;
        a[7] = 0.8;
        a[8] = 1.0;
        a[9] = 0.9;
        a[13] = 2.0;
        a[14] = 3.0;
        a[15] = 2.5;
        let first = LosParams {
            first_peak_fraction: 0.3,
            ..LosParams::default()
        };
        assert_eq!(find_los(&a, 2, 4.0, &LosParams::default()).unwrap().0, 14);
        assert_eq!(find_los(&a, 2, 4.0, &first).unwrap().0, 8);
        // a LOS under the fraction: the largest; no interior local maximum: the largest
        a[8] = 0.85;
        let strict = LosParams {
            first_peak_fraction: 0.5,
            ..LosParams::default()
        };
        assert_eq!(find_los(&a, 2, 4.0, &strict).unwrap().0, 14);
        let ramp: Vec<f64> = (0..10).map(|k| k as f64).collect();
        assert_eq!(find_los(&ramp, 1, 5.0, &first).unwrap().0, 9);
        let nan = LosParams {
            first_peak_fraction: f64::NAN,
            ..LosParams::default()
        };
        assert!(find_los(&a, 2, 4.0, &nan).is_err());
    }

    #[test]
    fn los_without_fp_index_takes_first_strong_local_max() {
        let mut a = vec![0.0; 40];
        a[5] = 1.0; // local max, too weak (< 0.5 * 10)
        a[12] = 6.0; // first strong local max
        a[30] = 10.0;
        let (cell, _) = find_los(&a, 4, f64::NAN, &LosParams::default()).unwrap();
        assert_eq!(cell, 12);
        // monotonic: no interior local max -> argmax
        let ramp: Vec<f64> = (0..10).map(|k| k as f64).collect();
        assert_eq!(
            find_los(&ramp, 1, f64::NAN, &LosParams::default()).unwrap(),
            (9, 9.0)
        );
    }

    #[test]
    fn los_rejects_bad_arguments() {
        let a = [1.0, 2.0, 1.0];
        assert!(find_los(&[], 1, 0.0, &LosParams::default()).is_err());
        assert!(find_los(&a, 0, 0.0, &LosParams::default()).is_err());
        assert!(find_los(&a, 1, f64::INFINITY, &LosParams::default()).is_err());
        let nan = LosParams {
            relative_threshold: f64::NAN,
            ..LosParams::default()
        };
        assert!(find_los(&a, 1, 0.0, &nan).is_err());
        // a reversed window [round(3.4), round(1.5)] = [3, 2] is searched as [2, 3]
        let ramp = [0.0, 1.0, 5.0, 2.0, 9.0];
        let reversed = LosParams {
            before_bins: -3.4,
            after_bins: 1.5,
            ..LosParams::default()
        };
        assert_eq!(find_los(&ramp, 1, 0.0, &reversed).unwrap().0, 2);
    }
}
