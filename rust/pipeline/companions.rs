//! Echoes that travel with the track: a second reflection at a steady offset from the tracked
//! one. A reflector standing near the target, static in the same world (a post 30 cm in front
//! of a wall, a shelf beside it), approaches the robot at the robot's speed, so its coarse
//! range stays `d + delta` while the track moves, and while the robot stands still every
//! static echo does. Inside the range term's validation gate it is a candidate the mixture
//! cannot tell from the target: the phase term sees only the change of `d`, so the cloud's
//! absolute distance follows the range term, and a steady second candidate there walks the
//! cloud onto it within a second or two whenever the target's own echo is missed (merged with
//! it, faded on one channel).
//!
//! Over the captures in which the track's own echo was seen (a hit: the health's association),
//! the offset of every other ranked candidate from that hit is counted in cells of [`CELL_M`]
//! (echo to echo: counted from the prediction, the map followed a cloud drifting off and began
//! to claim the target's own candidates); a candidate counts for its cell and the two beside
//! it. Occupancy is an exponential average `o <- (1 - a) o + a hit`, `a = 1 - exp(-dt /
//! MEMORY_S)` (`dt` the mean capture interval: a hit weighs the interval it was seen in); a
//! cell is a companion once `o >= MARK` and free again below `UNMARK` (hysteresis). Range
//! candidates whose offset from the prediction lies within [`CLAIM_CELLS`] cells of a
//! companion are left to the outlier term: a cloud that has drifted a few centimetres toward
//! the companion sees its echo that much nearer (traced: a drift of 5 cm let a reflector 0.3 m
//! in front back into the range term, which then pulled the cloud onto it). Offsets under
//! [`MIN_OFFSET_M`] are the track's own echo (its coarse ranges scatter by the range noise;
//! two echoes closer than about a pulse merge into one peak, the merged-echo fit's case):
//! never marked, never claimed.

/// Cell width, m of distance (a third of a CIR bin).
pub const CELL_M: f64 = 0.05;
const N_CELLS: usize = 24;
/// Offsets watched: `[-MAX_OFFSET_M, MAX_OFFSET_M)`, 0.6 m (the widest validation gate with a
/// spread posterior).
pub const MAX_OFFSET_M: f64 = 0.5 * N_CELLS as f64 * CELL_M;
/// Nearer than this (to the hit, to the prediction) a candidate is the track's own echo, m
/// (about one CIR bin of distance, twice the range noise).
pub const MIN_OFFSET_M: f64 = 0.15;
/// Time constant of the average, s (50 hits at 125 captures/s).
pub const MEMORY_S: f64 = 0.4;
const MARK: f64 = 0.3;
const UNMARK: f64 = 0.15;
/// A companion claims the candidates within this many cells of it (+-0.1 m).
pub const CLAIM_CELLS: usize = 2;

use super::occupancy::Occupancy;
use crate::math::ema_weight;

/// The companion-echo map of one ranger.
#[derive(Debug, Clone)]
pub struct Companions {
    cells: Occupancy<N_CELLS>,
}

impl Default for Companions {
    fn default() -> Self {
        Self::new()
    }
}

impl Companions {
    pub fn new() -> Self {
        Self {
            cells: Occupancy::new(),
        }
    }

    /// Forgets every companion (a new track starts with none).
    pub fn clear(&mut self) {
        *self = Self::new();
    }

    /// The cell of an offset (m); None outside the watched span or nearer than
    /// [`MIN_OFFSET_M`].
    fn cell(offset_m: f64) -> Option<usize> {
        // (NaN: no cell)
        if offset_m.is_nan() || offset_m.abs() < MIN_OFFSET_M {
            return None;
        }
        let c = (offset_m + MAX_OFFSET_M) / CELL_M;
        (c >= 0.0 && c < N_CELLS as f64).then_some(c as usize)
    }

    /// One capture in which the track's echo was seen: the other ranked candidates' offsets
    /// from it, m; `interval_s` the mean interval between captures ([`super::clock`]).
    pub fn learn(&mut self, offsets_m: impl Iterator<Item = f64>, interval_s: f64) {
        let cells = offsets_m.filter_map(Self::cell);
        let a = ema_weight(interval_s, MEMORY_S);
        self.cells.observe(cells, a, (MARK, UNMARK));
    }

    /// Whether a candidate at `offset_m` from the prediction is a companion's: at least
    /// [`MIN_OFFSET_M`] off, within [`CLAIM_CELLS`] of a companion cell.
    pub fn claims(&self, offset_m: f64) -> bool {
        Self::cell(offset_m).is_some_and(|c| {
            self.cells
                .any_marked(c.saturating_sub(CLAIM_CELLS), c + CLAIM_CELLS)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The capture interval of the tests' streams, s (125 captures/s).
    const DT: f64 = 0.008;

    #[test]
    fn an_echo_at_a_steady_offset_becomes_a_companion_and_is_freed_when_gone() {
        let mut c = Companions::new();
        for _ in 0..10 {
            c.learn([-0.3].into_iter(), DT);
        }
        assert!(!c.claims(-0.3), "seen for 10 hits only");
        for i in 0..200 {
            // a reflector 0.3 m in front in 2 captures of 3, jittering by +-2 cm
            let jitter = 0.02 * ((i % 5) as f64 - 2.0) / 2.0;
            let others: &[f64] = if i % 3 == 0 { &[] } else { &[-0.3 + jitter] };
            c.learn(others.iter().copied(), DT);
        }
        assert!(c.claims(-0.3) && c.claims(-0.27) && c.claims(-0.33));
        // (a cloud drifted 10 cm either way still sees it as the companion's)
        assert!(c.claims(-0.2) && c.claims(-0.42));
        assert!(!c.claims(0.3) && !c.claims(-0.5) && !c.claims(0.0) && !c.claims(f64::NAN));
        assert!(!c.claims(-0.14), "the track's own scatter");
        // junk that lands anywhere marks nothing
        let mut junk = Companions::new();
        for i in 0..400 {
            let o = -0.55 + 1.1 * ((i * 37) % 101) as f64 / 101.0;
            junk.learn([o].into_iter(), DT);
        }
        assert!((0..=24).all(|k| !junk.claims(-0.6 + 0.05 * k as f64)));
        // the reflector gone, the cell is freed
        for _ in 0..200 {
            c.learn([].into_iter(), DT);
        }
        assert!(!c.claims(-0.3));
    }

    #[test]
    fn the_tracks_own_scatter_is_never_a_companion() {
        let mut c = Companions::new();
        for _ in 0..200 {
            c.learn([0.1, -0.12, 0.149].into_iter(), DT);
        }
        assert!(!c.claims(0.1) && !c.claims(-0.12) && !c.claims(0.149));
    }

    #[test]
    fn a_companion_is_marked_after_the_same_time_at_any_capture_rate() {
        // a reflector 0.3 m in front in every hit: o = 1 - exp(-t / MEMORY_S) crosses MARK
        // (0.3) at 0.143 s, at 60 captures/s as at 250 (with a = 1/50 per hit: 0.30 s at
        // 60/s, 0.07 s at 250)
        for rate_hz in [60.0, 250.0] {
            let mut c = Companions::new();
            let dt = 1.0 / rate_hz;
            let mut t = 0.0;
            while !c.claims(-0.3) {
                c.learn([-0.3].into_iter(), dt);
                t += dt;
                assert!(t < 1.0, "never marked");
            }
            assert!((t - 0.143).abs() <= dt + 1e-9, "{rate_hz}: {t}");
        }
    }
}
