//! Systematic resampling with the uniform passed in (index-for-index comparable with a numpy
//! implementation).

use crate::{check_len, CoreError, CoreResult};

/// Systematic resampling without argument checks (`w` non-empty, `idx.len() == w.len()`).
///
/// Pointers `p_j = (u0 + j) / N`; index of pointer `j` = first `i` with `C_i > p_j`, `C` the
/// sequential cumulative sum of `w` (the last index if rounding leaves the sum short).
/// One merge pass over the weights and the pointers (both sorted): O(N), no allocation.
pub(crate) fn systematic_unchecked(w: &[f64], u0: f64, idx: &mut [usize]) {
    let n = w.len();
    let last = n - 1;
    let n_f = n as f64;
    let mut i = 0;
    // C_0 = w_0
    let mut cum = w[0];
    for (j, out) in idx.iter_mut().enumerate() {
        // p_j = (u0 + j) / N
        let ptr = (u0 + j as f64) / n_f;
        // advance to the first i with C_i > p_j (C_i = C_{i-1} + w_i)
        while cum <= ptr && i < last {
            i += 1;
            cum += w[i];
        }
        *out = i;
    }
}

/// Brute-force definition (tests only): first `i` with `cumsum(w)[i] > p_j`, else the last.
#[cfg(test)]
fn systematic_brute_force(w: &[f64], u0: f64) -> Vec<usize> {
    let n = w.len();
    let cumsum: Vec<f64> = w
        .iter()
        .scan(0.0, |c, &x| {
            *c += x;
            Some(*c)
        })
        .collect();
    (0..n)
        .map(|j| {
            let ptr = (u0 + j as f64) / n as f64;
            cumsum.iter().position(|&c| c > ptr).unwrap_or(n - 1)
        })
        .collect()
}

/// Systematic resampling of normalised weights `w` with the uniform `u0` in [0, 1); indices
/// into `idx` (same length as `w`).
pub fn systematic_resample_into(w: &[f64], u0: f64, idx: &mut [usize]) -> CoreResult<()> {
    if w.is_empty() {
        return Err(CoreError::invalid("w", "at least 1 weight", 0));
    }
    check_len("indices", w.len(), idx.len())?;
    if !(0.0..1.0).contains(&u0) {
        return Err(CoreError::invalid("u0", "a uniform in [0, 1)", u0));
    }
    if let Some(i) = w.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
        return Err(CoreError::invalid(
            "w",
            "finite weights >= 0",
            format!("{} at index {i}", w[i]),
        ));
    }
    systematic_unchecked(w, u0, idx);
    Ok(())
}

/// Systematic resampling (allocating wrapper).
pub fn systematic_resample(w: &[f64], u0: f64) -> CoreResult<Vec<usize>> {
    let mut idx = vec![0; w.len()];
    systematic_resample_into(w, u0, &mut idx)?;
    Ok(idx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_are_within_one_of_n_w() {
        let n = 1000;
        let raw: Vec<f64> = (0..n)
            .map(|i| 1.0 + ((i as f64) * 0.731).sin().powi(2) * 9.0)
            .collect();
        let total: f64 = raw.iter().sum();
        let w: Vec<f64> = raw.iter().map(|x| x / total).collect();
        for &u0 in &[0.0, 0.25, 0.5, 0.999_999] {
            let idx = systematic_resample(&w, u0).unwrap();
            let mut counts = vec![0usize; n];
            for &i in &idx {
                counts[i] += 1;
            }
            for (c, wi) in counts.iter().zip(&w) {
                assert!((*c as f64 - n as f64 * wi).abs() <= 1.0 + 1e-9);
            }
            assert!(idx.windows(2).all(|p| p[0] <= p[1]));
        }
    }

    #[test]
    fn matches_the_definition() {
        let mut state = 12345u64;
        let mut uniform = || {
            // xorshift64*: deterministic test weights
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        };
        for &n in &[1usize, 2, 3, 10, 1000] {
            for trial in 0..50 {
                let raw: Vec<f64> = (0..n)
                    .map(|_| {
                        let x = uniform();
                        // many exact zeros and a few dominant particles
                        if trial % 3 == 0 && x < 0.7 {
                            0.0
                        } else {
                            x.powi(8)
                        }
                    })
                    .collect();
                let total: f64 = raw.iter().sum();
                if total == 0.0 {
                    continue;
                }
                let w: Vec<f64> = raw.iter().map(|x| x / total).collect();
                let u0 = uniform();
                assert_eq!(
                    systematic_resample(&w, u0).unwrap(),
                    systematic_brute_force(&w, u0)
                );
            }
        }
        // sums short of and beyond 1
        for w in [vec![0.3, 0.3], vec![0.5, 0.4], vec![0.6, 0.6, 0.6]] {
            for u0 in [0.0, 0.5, 0.9] {
                assert_eq!(
                    systematic_resample(&w, u0).unwrap(),
                    systematic_brute_force(&w, u0)
                );
            }
        }
    }

    #[test]
    fn degenerate_and_short_sums() {
        assert_eq!(
            systematic_resample(&[0.0, 1.0, 0.0], 0.3).unwrap(),
            vec![1, 1, 1]
        );
        // a sum short of 1 by rounding: the last pointers take the last index
        assert_eq!(systematic_resample(&[0.3, 0.3], 0.9).unwrap(), vec![1, 1]);
        assert_eq!(systematic_resample(&[1.0], 0.0).unwrap(), vec![0]);
        assert!(systematic_resample(&[0.5, 0.5], 1.0).is_err());
        assert!(systematic_resample(&[0.5, f64::NAN], 0.1).is_err());
        assert!(systematic_resample(&[], 0.1).is_err());
    }
}
