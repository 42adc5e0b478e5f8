//! A track on its own echo with the wrong velocity.
//!
//! A phase change fixes the velocity only modulo `lambda / (2 dt)` per channel: 1.44 m/s on
//! channel 5 and 1.17 m/s on channel 9 at 62.5 captures/s each, and the two nearly agree
//! again about 1.3 m/s away (0.91 and 1.12 turns). A cloud that lost its target (an occlusion
//! across a reversal, a fade) is pulled back by the range term with the velocity of the pull,
//! and the phase can hold that alias: the cloud swings across its own target for seconds,
//! kept alive by the hits of each pass. The coarse ranges carry no such ambiguity. So a
//! troubled track (its best channel hit under [`TROUBLED_SUPPORT`] of its recent captures)
//! that coasts (no hit in this capture) while an echo as strong as its target (within
//! [`STRENGTH_MARGIN_DB`] of the long-term strength) lies within [`NEAR_M`] but outside its
//! gate fits the window, at most every [`CHECK_S`]. The line restarts the filter when it is
//! that near, within [`PROVISIONAL_MARGIN_DB`] of the long-term strength (the target as
//! strong as it was, not the clutter that an occlusion leaves), its velocity differs from the
//! track's by over [`MISMATCH_MPS`] (and three of its standard errors), and the track's own
//! line (its prediction and velocity) explains fewer of the window's captures than the
//! acquisition takes a line with. A reflector that travels with the target has the track's
//! velocity and never takes it. A healthy track is never checked, and a track whose own line
//! the coarse ranges support keeps it: a reflector appearing beside the target can fool the
//! line fit, which joins the target's earlier points to the reflector's new ones.

use super::acquisition::Fit;
use super::health::{PROVISIONAL_MARGIN_DB, STRENGTH_MARGIN_DB};

/// A track whose best channel hit less than this fraction of its recent captures is
/// troubled (one on its target misses it seldom).
pub const TROUBLED_SUPPORT: f64 = 0.9;
/// A troubled, coasting track fits at most this often, s.
pub const CHECK_S: f64 = 0.25;
/// The echo and the line must be this near the track's prediction, m (a coast of 1 s across
/// a reversal at 1 m/s ends ~0.4 m off).
pub const NEAR_M: f64 = 1.0;
/// A line whose velocity differs from the track's by more than this takes over, m/s (under
/// half the aliases' spacing, and ~8 standard errors of a 0.5 s fit with 7 cm range noise).
pub const MISMATCH_MPS: f64 = 0.5;

/// When a troubled track last looked.
#[derive(Debug, Clone)]
pub struct VelocityCheck {
    next_check_s: f64,
}

impl Default for VelocityCheck {
    fn default() -> Self {
        Self::new()
    }
}

impl VelocityCheck {
    pub fn new() -> Self {
        Self {
            next_check_s: f64::NEG_INFINITY,
        }
    }

    /// Whether the track looks at `t_s`: `support` is its best channel's recent hit fraction,
    /// `coasting` that this capture had no hit, `near_snr_db` the strongest echo near it
    /// outside its gate (NaN: none) and `long_db` its long-term strength.
    pub fn looks(
        &mut self,
        t_s: f64,
        (support, coasting): (f64, bool),
        near_snr_db: f64,
        long_db: f64,
    ) -> bool {
        let troubled = support < TROUBLED_SUPPORT && coasting;
        if !(troubled && t_s >= self.next_check_s && near_snr_db >= long_db - STRENGTH_MARGIN_DB) {
            return false;
        }
        self.next_check_s = t_s + CHECK_S;
        true
    }

    /// Whether the track has looked since the ranger was made (the tests' probe).
    #[cfg(test)]
    pub fn looked(&self) -> bool {
        self.next_check_s > f64::NEG_INFINITY
    }

    /// Whether `fit` takes over a track predicted at `predicted_m` moving at `v_mps` whose
    /// long-term strength is `long_db`; `track_support` is the fraction of the window's
    /// captures that the track's own line `predicted_m + v_mps (t - t_now)` explains, and
    /// `min_support` the least the acquisition takes a line with.
    pub fn takes_over(
        fit: &Fit,
        (predicted_m, v_mps): (f64, f64),
        (track_support, min_support): (f64, f64),
        long_db: f64,
    ) -> bool {
        let mismatch_mps = (fit.v_mps - v_mps).abs();
        // (a NaN standard error never passes)
        track_support < min_support
            && (fit.d_m - predicted_m).abs() <= NEAR_M
            && fit.snr_db >= long_db - PROVISIONAL_MARGIN_DB
            && mismatch_mps > MISMATCH_MPS
            && mismatch_mps > 3.0 * fit.v_std_mps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fit(d_m: f64, v_mps: f64, snr_db: f64) -> Fit {
        Fit {
            d_m,
            v_mps,
            d_std_m: 0.01,
            v_std_mps: 0.05,
            support: 0.9,
            snr_db,
        }
    }

    #[test]
    fn only_a_troubled_coasting_track_near_a_strong_echo_looks_and_not_too_often() {
        let mut c = VelocityCheck::new();
        // healthy, or not coasting, or the echo weak (6 dB under the 12 dB track) or none
        assert!(!c.looks(0.0, (0.95, true), 12.0, 12.0));
        assert!(!c.looks(0.0, (0.7, false), 12.0, 12.0));
        assert!(!c.looks(0.0, (0.7, true), 5.9, 12.0));
        assert!(!c.looks(0.0, (0.7, true), f64::NAN, 12.0));
        assert!(!c.looks(0.0, (f64::NAN, true), 12.0, 12.0));
        assert!(c.looks(0.0, (0.7, true), 6.1, 12.0));
        assert!(!c.looks(0.2, (0.7, true), 12.0, 12.0));
        assert!(c.looks(0.25, (0.7, true), 12.0, 12.0));
    }

    /// `takes_over` for a track at 2.0 m, -0.9 m/s, its line explaining 0.3 of the captures
    /// (a line needs 0.6), long-term strength 13 dB.
    fn takes(fit: &Fit) -> bool {
        VelocityCheck::takes_over(fit, (2.0, -0.9), (0.3, 0.6), 13.0)
    }

    #[test]
    fn a_near_strong_line_at_another_velocity_takes_over() {
        // the line at 2.3 m at +0.4 m/s (an alias away)
        assert!(takes(&fit(2.3, 0.4, 14.0)));
        // the same velocity (a reflector travelling with the target): no
        assert!(!takes(&fit(2.3, -0.7, 14.0)));
        // too far, too weak (over 3 dB under the track), or too uncertain a velocity: no
        assert!(!takes(&fit(3.1, 0.4, 14.0)));
        assert!(!takes(&fit(2.3, 0.4, 9.9)));
        let mut vague = fit(2.3, 0.4, 14.0);
        vague.v_std_mps = 0.5;
        assert!(!takes(&vague));
        assert!(!takes(&fit(2.3, f64::NAN, 14.0)));
        // the track's own line explains the window as well as a kept track's must: no
        let line = fit(2.3, 0.4, 14.0);
        assert!(!VelocityCheck::takes_over(
            &line,
            (2.0, -0.9),
            (0.5, 0.45),
            13.0
        ));
    }
}
