//! Echoes fixed to the robot: the direct path's floor bounce, the mount, the antenna
//! coupling. They sit at a constant excess delay after the LOS whatever the robot does, so
//! once the LOS-side CFAR looks close to the LOS they are detected in most captures and look
//! like a static target at ~0.5 m. While the tracked target moves (relative to the radar),
//! an excess-delay cell that stays occupied cannot be the target: it is marked as a fixed echo
//! and the acquisition ignores candidates there (the track itself still uses them, so a target
//! passing through such a cell is followed).
//!
//! Occupancy per cell of [`CELL_BINS`] is an exponential average over the captures taken while
//! the track moves (`|v| >= MOVING_MPS`): `o <- (1 - a) o + a hit`, `a = 1 - exp(-dt /
//! MEMORY_S)` (`dt` the mean capture interval, [`super::clock`]).
//! A detection counts for its cell and the two beside it. A cell is fixed once `o >= 0.4` and
//! free again below `0.2` (hysteresis).

/// Cell width, CIR bins.
pub const CELL_BINS: f64 = 0.25;
/// Cells after the LOS that are watched (fixed echoes are close to the LOS: 8 bins, 1.2 m).
const N_CELLS: usize = 32;
/// The track must move at least this fast for a capture to count, m/s.
pub const MOVING_MPS: f64 = 0.2;
/// Time constant of the average, s (250 captures at 125 captures/s).
pub const MEMORY_S: f64 = 2.0;
const MARK: f64 = 0.4;
const UNMARK: f64 = 0.2;

use super::occupancy::Occupancy;
use crate::math::ema_weight;

/// The fixed-echo map of one ranger.
#[derive(Debug, Clone)]
pub struct FixedEchoes {
    cells: Occupancy<N_CELLS>,
}

impl Default for FixedEchoes {
    fn default() -> Self {
        Self::new()
    }
}

impl FixedEchoes {
    pub fn new() -> Self {
        Self {
            cells: Occupancy::new(),
        }
    }

    fn cell(excess_bins: f64) -> Option<usize> {
        let c = excess_bins / CELL_BINS;
        (c >= 0.0 && c < N_CELLS as f64).then_some(c as usize)
    }

    /// One capture's candidates (excess delays, bins), counted only while the track moves;
    /// `interval_s` the mean interval between captures.
    pub fn learn(&mut self, excess_bins: &[f64], track_speed_mps: f64, interval_s: f64) {
        // (NaN speed: no track, nothing learnt)
        if track_speed_mps.is_nan() || track_speed_mps.abs() < MOVING_MPS {
            return;
        }
        let cells = excess_bins.iter().filter_map(|&e| Self::cell(e));
        let a = ema_weight(interval_s, MEMORY_S);
        self.cells.observe(cells, a, (MARK, UNMARK));
    }

    /// Whether an excess delay (bins) falls on a fixed echo.
    pub fn is_fixed(&self, excess_bins: f64) -> bool {
        Self::cell(excess_bins).is_some_and(|c| self.cells.any_marked(c, c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The capture interval of the tests' streams, s (125 captures/s).
    const DT: f64 = 0.008;

    #[test]
    fn an_echo_that_stays_while_the_target_moves_is_fixed() {
        let mut f = FixedEchoes::new();
        for i in 0..600 {
            // the floor bounce at 2.2 bins in 3 captures of 4, the moving target elsewhere
            let target = 10.0 + 0.01 * i as f64;
            let cands: &[f64] = if i % 4 == 0 {
                &[target]
            } else {
                &[2.2, target]
            };
            f.learn(cands, 0.8, DT);
        }
        assert!(f.is_fixed(2.2) && f.is_fixed(2.3));
        assert!(!f.is_fixed(4.0) && !f.is_fixed(14.0) && !f.is_fixed(-1.0));
        // a static track teaches nothing: the echo is kept, nothing new is marked
        let mut g = FixedEchoes::new();
        for _ in 0..600 {
            g.learn(&[3.0], 0.0, DT);
        }
        assert!(!g.is_fixed(3.0));
        // the echo gone (while moving), the cell is freed
        for _ in 0..600 {
            f.learn(&[], -1.0, DT);
        }
        assert!(!f.is_fixed(2.2));
    }

    #[test]
    fn an_echo_is_fixed_after_the_same_time_at_any_capture_rate() {
        // an echo in every capture while moving: o = 1 - exp(-t / MEMORY_S) crosses MARK
        // (0.4) at 1.02 s, at 60 captures/s as at 250 (with a = 1/250 per capture: 2.1 s at
        // 60/s, 0.51 s at 250)
        for rate_hz in [60.0, 250.0] {
            let mut f = FixedEchoes::new();
            let dt = 1.0 / rate_hz;
            let mut t = 0.0;
            while !f.is_fixed(2.2) {
                f.learn(&[2.2], 0.8, dt);
                t += dt;
                assert!(t < 5.0, "never fixed");
            }
            assert!((t - 1.022).abs() <= dt + 1e-3, "{rate_hz}: {t}");
        }
    }
}
