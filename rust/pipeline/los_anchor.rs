//! Where the LOS peak sits after the first-path index, per channel: the LOS's place when a
//! stronger echo merges with it.
//!
//! The hardware's first-path index marks the direct path's leading edge, and the LOS peak
//! follows it by a delay of the chip and pulse (0.55-0.97 bins on the simulator, 1.2-2.0 on
//! the DW1000 logs of the shared data). A target 0.5 m away, 2.6 bins after the LOS and
//! stronger than it, merges with it into one peak whose maximum lies between the two: that
//! peak is then no LOS (its position shifts every excess delay, its phase is the target's).
//! An echo arrives after the direct path, never before, so a merged peak is always late: the
//! offset `o` is an exponential average of `x = los_pos - fp` (time constant [`TAU_S`]) over
//! the captures with `x <= o +` [`TOL_BINS`] (the first capture starts it; a start on merged peaks is pulled down by the
//! first clean ones, which pass that test). A later peak is merged: the LOS is put at `fp + o`.

use crate::math::{ema_step, ema_weight};

/// Time constant of the offset's average, s (20 captures per channel at 62.5 per channel).
pub const TAU_S: f64 = 0.32;
/// A LOS peak more than this many bins after `fp + o` is merged with a later echo (the
/// offset's own spread is +-0.2 bins on the simulator, +-0.35 on the DW1000 logs).
pub const TOL_BINS: f64 = 0.5;

/// The learnt offsets of one ranger, per channel slot.
#[derive(Debug, Clone)]
pub struct LosAnchor {
    /// `los_pos - fp`, bins (NaN: nothing learnt).
    offset_bins: Vec<f64>,
}

impl LosAnchor {
    pub fn new(n_slots: usize) -> Self {
        Self {
            offset_bins: vec![f64::NAN; n_slots],
        }
    }

    /// The learnt offset of `slot`, bins (NaN: none; the tests' probe).
    #[cfg(test)]
    pub fn offset_bins(&self, slot: usize) -> f64 {
        self.offset_bins.get(slot).copied().unwrap_or(f64::NAN)
    }

    /// One capture's LOS position `los_pos` and first-path index (bins): None when it is
    /// clean (then learnt; also without a first-path index, then nothing is learnt), or the
    /// anchored LOS position `fp + o` when the peak is merged with a later echo;
    /// `interval_s` is the channel's mean interval between captures ([`super::clock`]).
    pub fn observe(
        &mut self,
        slot: usize,
        (los_pos, fp_index): (f64, f64),
        interval_s: f64,
    ) -> Option<f64> {
        let x = los_pos - fp_index;
        let o = self.offset_bins.get_mut(slot)?;
        if !x.is_finite() {
            return None;
        }
        // (NaN o: the first capture, clean)
        if x > *o + TOL_BINS {
            return Some(fp_index + *o);
        }
        // o <- (1 - alpha) o + alpha x, alpha = 1 - exp(-dt / tau) (the first: x)
        *o = ema_step(*o, x, ema_weight(interval_s, TAU_S));
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A channel's capture interval in the tests, s (62.5 captures/s per channel).
    const DT: f64 = 0.016;

    #[test]
    fn a_late_peak_is_anchored_at_the_learnt_offset_and_a_merged_start_is_pulled_down() {
        let mut a = LosAnchor::new(2);
        assert!(a.offset_bins(0).is_nan());
        for k in 0..100 {
            let x = 0.75 + 0.1 * ((k % 5) as f64 - 2.0);
            assert_eq!(a.observe(0, (10.0 + x, 10.0), DT), None);
        }
        assert!((a.offset_bins(0) - 0.75).abs() < 0.1);
        // the plate merged: the peak 2 bins late is anchored, and teaches nothing
        let o = a.offset_bins(0);
        assert_eq!(a.observe(0, (22.0 + 2.0, 22.0), DT), Some(22.0 + o));
        assert_eq!(a.offset_bins(0), o);
        // no first-path index: clean, nothing learnt; an unknown slot: nothing
        assert_eq!(a.observe(0, (12.0, f64::NAN), DT), None);
        assert_eq!(a.offset_bins(0), o);
        assert_eq!(a.observe(7, (12.0, 10.0), DT), None);
        // a start on merged peaks (2.5 bins) comes down to the clean 0.75 within ~100 captures
        for _ in 0..150 {
            a.observe(1, (12.5, 10.0), DT);
            a.observe(1, (10.75, 10.0), DT);
        }
        assert!(
            (a.offset_bins(1) - 0.75).abs() < 0.05,
            "{}",
            a.offset_bins(1)
        );
        assert!(a.observe(1, (12.5, 10.0), DT).is_some());
    }
}
