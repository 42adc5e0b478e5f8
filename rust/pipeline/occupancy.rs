//! Cells marked by how often something falls in or beside them: per cell an exponential
//! average `o <- (1 - a) o + a hit` over the observations, marked once `o >= mark` and free
//! again below `unmark` (hysteresis). A hit counts for its cell and the two beside it (a
//! detection's position jitters by a fraction of a cell). The map behind the robot-fixed
//! echoes ([`super::fixed_echoes`]) and the companion echoes ([`super::companions`]).

/// `N` cells with their averages and marks.
#[derive(Debug, Clone)]
pub struct Occupancy<const N: usize> {
    occupancy: [f64; N],
    marked: [bool; N],
}

impl<const N: usize> Default for Occupancy<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Occupancy<N> {
    pub const fn new() -> Self {
        Self {
            occupancy: [0.0; N],
            marked: [false; N],
        }
    }

    /// One observation with hits in `cells` (each `< N`): weight `a`, thresholds `mark` and
    /// `unmark`.
    pub fn observe(
        &mut self,
        cells: impl Iterator<Item = usize>,
        a: f64,
        (mark, unmark): (f64, f64),
    ) {
        let mut hit = [false; N];
        for c in cells {
            hit[c.saturating_sub(1)..(c + 2).min(N)].fill(true);
        }
        for ((o, marked), &h) in self.occupancy.iter_mut().zip(&mut self.marked).zip(&hit) {
            // o <- (1 - a) o + a hit
            *o = (1.0 - a) * *o + if h { a } else { 0.0 };
            if *o >= mark {
                *marked = true;
            } else if *o < unmark {
                *marked = false;
            }
        }
    }

    /// Whether any cell of `lo..=hi` (clipped to the map) is marked.
    pub fn any_marked(&self, lo: usize, hi: usize) -> bool {
        self.marked[lo.min(N)..(hi + 1).min(N)].iter().any(|&m| m)
    }
}
