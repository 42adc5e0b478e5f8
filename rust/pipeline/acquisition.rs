//! Where the filter starts: the delayed initialisation's start value.

/// Start value of the delayed initialisation: `z* = z_j` with the most `z_i` within
/// `+-radius` (ties: earliest), and the median of the `z_i` within `+-radius` of `z*`
/// (NaN if `z` is empty). `scratch` holds the cluster (it may grow).
pub fn densest_value(z: &[f64], radius: f64, scratch: &mut Vec<f64>) -> f64 {
    let mut best: Option<(usize, usize)> = None; // (j, count)
    for (j, &zj) in z.iter().enumerate() {
        let count = z.iter().filter(|&&zi| (zi - zj).abs() <= radius).count();
        if best.is_none_or(|(_, c)| count > c) {
            best = Some((j, count));
        }
    }
    let Some((j, _)) = best else {
        return f64::NAN;
    };
    let centre = z[j];
    scratch.clear();
    scratch.extend(
        z.iter()
            .copied()
            .filter(|&zi| (zi - centre).abs() <= radius),
    );
    scratch.sort_by(f64::total_cmp);
    let n = scratch.len();
    // median (mean of the two middle values for an even count)
    if n % 2 == 1 {
        scratch[n / 2]
    } else {
        0.5 * (scratch[n / 2 - 1] + scratch[n / 2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn densest_value_picks_the_biggest_cluster() {
        let mut scratch = Vec::new();
        let z = [3.7, 2.5, 2.52, 2.48, 3.69, 2.6];
        assert!((densest_value(&z, 0.07, &mut scratch) - 2.5).abs() < 1e-12);
        assert!(densest_value(&[], 0.07, &mut scratch).is_nan());
        // ties: the earliest centre
        assert_eq!(densest_value(&[1.0, 5.0], 0.07, &mut scratch), 1.0);
    }
}
