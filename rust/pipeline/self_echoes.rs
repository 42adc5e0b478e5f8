//! The radar's own echoes as a learnt template, subtracted before CFAR and the phase read.
//!
//! The LOS's tail and its floor bounce (and the mount's echoes) arrive at a constant delay
//! after the LOS with a constant phase relative to it, whatever the robot does. At near range
//! (0.5-0.8 m) a target's echo sits 1.5-4 bins after the LOS, on top of them: CFAR measures
//! the target against them, the two merge into one peak, and the phase read at the target's
//! peak mixes in a static component that rotates at zero rate.
//!
//! Per channel, the template is the LOS-aligned, LOS-phase-referenced complex CIR after the
//! LOS: `T(k) = mean(u(x_los + k) / u(x_los))`, `k = 0 .. ceil(TEMPLATE_BINS f)` upsampled
//! cells after the refined LOS position `x_los` (cells; `u` between cells interpolated
//! linearly: an alignment on whole cells leaves up to an eighth of a bin of jitter, which on
//! the LOS's steep tail left 4-7 % of the LOS in the residual, against 1-2 %). It is averaged only over
//! captures where the track moves (`|v| >= MOVING_MPS`): every echo of the world, the target's
//! included, then rotates against the LOS (by `4 pi v / lambda` rad/s for a bistatic path
//! changing by `2 v`: 54 rad/s at 0.2 m/s on channel 5) and averages out; only the radar's
//! own echoes stay. Nothing is learnt while standing (a standing target would be learnt), and
//! nothing is subtracted before captures spanning [`MIN_LEARNT_S`] of the channel were learnt
//! (the world's echoes average out over time, not over a count: at a higher rate each capture
//! rotates them less). Then
//! `u[j] <- u[j] - u(x_los) T(j - x_los)` for the cells `j` after the LOS cell `l` (`T`
//! interpolated linearly); the LOS cell itself, the phase reference, is kept.
//!
//! The average is a running mean at first and an exponential average with time constant
//! [`MEMORY_S`] after: `T <- T + a (x - T)`, `a = max(1 / n, 1 - exp(-dt / MEMORY_S))`, `dt`
//! the channel's mean interval between captures ([`super::clock`]).

use crate::math::ema_weight;
use crate::Complex64;

/// Bins after the LOS the template covers (the radar's own echoes are close to the LOS: the
/// floor bounce of a 45 cm mount is ~2.3 bins late, its tail ends ~2 bins later).
pub const TEMPLATE_BINS: f64 = 6.0;
/// The track must move at least this fast for a capture to be learnt, m/s.
pub const MOVING_MPS: f64 = 0.1;
/// Time constant of the average, s (250 captures at 62.5 captures/s per channel).
pub const MEMORY_S: f64 = 4.0;
/// Time a channel's learnt captures span before anything is subtracted, s (125 captures at
/// 62.5 captures/s per channel).
pub const MIN_LEARNT_S: f64 = 2.0;

const ZERO: Complex64 = Complex64::new(0.0, 0.0);

/// `v` at the fractional index `x`, linearly interpolated; 0 outside `[0, len - 1)`.
fn interpolate(v: &[Complex64], x: f64) -> Complex64 {
    let j = x.floor();
    // (NaN and negatives: outside)
    if j.is_nan() || j < 0.0 || j + 1.0 >= v.len() as f64 {
        return ZERO;
    }
    let (j, w) = (j as usize, x - j);
    v[j] * (1.0 - w) + v[j + 1] * w
}

/// The LOS's value at its refined position `los_x` (cells), `u(x_los)`; `u[l]` where that is
/// not inside the window (NaN, or the window's end); 0 without the LOS cell.
fn reference(u: &[Complex64], los_cell: usize, los_x: f64) -> Complex64 {
    let v = interpolate(u, los_x);
    if v == ZERO {
        u.get(los_cell).copied().unwrap_or(ZERO)
    } else {
        v
    }
}

/// The templates of one ranger, per channel slot.
#[derive(Debug, Clone)]
pub struct SelfEchoes {
    /// Cells per template (`ceil(TEMPLATE_BINS f) + 1`: `k = 0 ..`).
    cells: usize,
    /// `cells` values per slot, slot-major: `template[s * cells + k]` is `T(k)`.
    template: Vec<Complex64>,
    /// Captures learnt per slot.
    learnt: Vec<u32>,
    /// Time the learnt captures span per slot (the sum of their intervals), s.
    learnt_s: Vec<f64>,
}

impl SelfEchoes {
    /// Templates for `n_slots` channels at upsampling factor `factor`.
    pub fn new(n_slots: usize, factor: usize) -> Self {
        let cells = (TEMPLATE_BINS * factor as f64).ceil() as usize + 1;
        Self {
            cells,
            template: vec![ZERO; n_slots * cells],
            learnt: vec![0; n_slots],
            learnt_s: vec![0.0; n_slots],
        }
    }

    /// Cells per template (after the LOS position, from 0).
    pub fn cells(&self) -> usize {
        self.cells
    }

    /// Captures learnt on `slot` (0 for an unknown slot). (the tests' probe)
    #[cfg(test)]
    pub fn learnt(&self, slot: usize) -> u32 {
        self.learnt.get(slot).copied().unwrap_or(0)
    }

    /// The template of `slot` (`T(0 ..)`; empty for an unknown slot). (the tests' probe)
    #[cfg(test)]
    pub fn template(&self, slot: usize) -> &[Complex64] {
        let c = self.cells;
        self.template.get(slot * c..(slot + 1) * c).unwrap_or(&[])
    }

    /// Learns one capture of `slot` (upsampled `u`, LOS cell `los_cell`, refined LOS position
    /// `los_x` in cells) if the track moves at `track_speed_mps` (NaN: no track, nothing
    /// learnt); `interval_s` is the channel's mean interval between captures (NaN: unknown,
    /// the capture spans no time); a zero LOS teaches nothing.
    pub fn learn(
        &mut self,
        slot: usize,
        u: &[Complex64],
        (los_cell, los_x): (usize, f64),
        track_speed_mps: f64,
        interval_s: f64,
    ) {
        // (NaN: no track)
        if track_speed_mps.is_nan()
            || track_speed_mps.abs() < MOVING_MPS
            || slot >= self.learnt.len()
        {
            return;
        }
        let los = reference(u, los_cell, los_x);
        let p = los.norm_sqr();
        if !(p > 0.0 && p.is_finite()) {
            return;
        }
        // x_k = u(x_los + k) / u(x_los) = u(x_los + k) conj(u(x_los)) / |u(x_los)|^2
        let r = los.conj() / p;
        let n = self.learnt[slot].saturating_add(1);
        let a = (1.0 / n as f64).max(ema_weight(interval_s, MEMORY_S));
        let c = self.cells;
        for (k, t) in self.template[slot * c..(slot + 1) * c]
            .iter_mut()
            .enumerate()
        {
            let x = interpolate(u, los_x + k as f64) * r;
            *t += (x - *t) * a;
        }
        self.learnt[slot] = n;
        // (NaN or negative: no time)
        if interval_s > 0.0 {
            self.learnt_s[slot] += interval_s;
        }
    }

    /// Time the learnt captures of `slot` span, s (0 for an unknown slot).
    pub fn learnt_s(&self, slot: usize) -> f64 {
        self.learnt_s.get(slot).copied().unwrap_or(0.0)
    }

    /// Subtracts the template of `slot` from `u` after the LOS cell `l`: `u[j] -= u(x_los) T(j -
    /// x_los)`. Returns whether it did (a template learnt over [`MIN_LEARNT_S`]).
    pub fn subtract(
        &self,
        slot: usize,
        u: &mut [Complex64],
        (los_cell, los_x): (usize, f64),
    ) -> bool {
        // (a nanosecond's slack: the sum of 125 intervals of 16 ms may fall short of 2 s by
        // rounding)
        if self.learnt_s(slot) < MIN_LEARNT_S - 1e-9 || los_cell >= u.len() {
            return false;
        }
        // (before any cell changes)
        let los = reference(u, los_cell, los_x);
        let c = self.cells;
        let t = &self.template[slot * c..(slot + 1) * c];
        let end = u.len().min(los_cell + c);
        for (j, v) in u.iter_mut().enumerate().take(end).skip(los_cell + 1) {
            *v -= los * interpolate(t, j as f64 - los_x);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A channel's capture interval in the tests, s (62.5 captures/s per channel).
    const DT: f64 = 0.016;

    /// A capture: the LOS at cell 10 (amplitude 1, phase `los_rad`), a fixed echo 8 cells
    /// later (0.4, +1 rad against the LOS) and a moving one at cell 20 (0.5, phase `echo_rad`).
    fn capture(los_rad: f64, echo_rad: f64) -> Vec<Complex64> {
        let mut u = vec![ZERO; 40];
        let los = Complex64::from_polar(1.0, los_rad);
        u[10] = los;
        u[18] = los * Complex64::from_polar(0.4, 1.0);
        u[20] = Complex64::from_polar(0.5, echo_rad);
        u
    }

    #[test]
    fn learnt_while_moving_the_fixed_echo_stays_and_the_world_averages_out() {
        let mut s = SelfEchoes::new(2, 4);
        let mut u = capture(0.3, 0.0);
        assert!(
            !s.subtract(0, &mut u, (10, 10.0)),
            "nothing subtracted before it has learnt"
        );
        for i in 0..400 {
            // the LOS phase wanders (carrier offsets), the world echo rotates against it
            let los_rad = 0.01 * i as f64;
            s.learn(0, &capture(los_rad, 0.9 * i as f64), (10, 10.0), 0.5, DT);
        }
        let t = s.template(0);
        assert!((t[0] - Complex64::new(1.0, 0.0)).norm() < 1e-9);
        assert!((t[8] - Complex64::from_polar(0.4, 1.0)).norm() < 1e-9);
        assert!(
            t[10].norm() < 0.05,
            "the moving echo averaged out: {}",
            t[10].norm()
        );
        let mut u = capture(2.0, 0.7);
        assert!(s.subtract(0, &mut u, (10, 10.0)));
        assert!(u[18].norm() < 1e-9 && (u[10].norm() - 1.0).abs() < 1e-12);
        assert!((u[20].norm() - 0.5).abs() < 0.05);
        // standing still, or without a track, nothing is learnt; the other slot has nothing
        let before = s.template(0).to_vec();
        s.learn(0, &capture(0.0, 0.0), (10, 10.0), 0.05, DT);
        s.learn(0, &capture(0.0, 0.0), (10, 10.0), f64::NAN, DT);
        assert_eq!(s.template(0), &before[..]);
        assert_eq!(s.learnt(1), 0);
        let mut v = capture(0.0, 0.0);
        assert!(!s.subtract(1, &mut v, (10, 10.0)) && v[18].norm() > 0.3);
    }

    #[test]
    fn the_template_follows_the_los_between_cells() {
        // a smooth LOS (Gaussian, sigma 4 cells) refined at 10.25 with an echo 7.5 cells
        // later, then a capture whose LOS sits at 10.75: aligned on the refined position, the
        // residual after the LOS cell is a fraction of what an alignment on the cell leaves
        let pulse = |j: usize, x: f64| (-0.5 * ((j as f64 - x) / 4.0).powi(2)).exp();
        let capture = |los_x: f64| -> Vec<Complex64> {
            (0..40)
                .map(|j| Complex64::new(pulse(j, los_x) + 0.4 * pulse(j, los_x + 7.5), 0.0))
                .collect()
        };
        let residual = |(learnt_x, now_x): (f64, f64)| {
            let mut s = SelfEchoes::new(1, 4);
            for _ in 0..200 {
                s.learn(0, &capture(10.25), (10, learnt_x), 1.0, DT);
            }
            let mut u = capture(10.75);
            assert!(s.subtract(0, &mut u, (10, now_x)));
            u[11..30].iter().map(|v| v.norm()).sum::<f64>()
        };
        let (fractional, whole) = (residual((10.25, 10.75)), residual((10.0, 10.0)));
        assert!(fractional < 0.1 * whole, "{fractional} vs {whole}");
    }

    #[test]
    fn odd_windows_and_zero_los_do_nothing_harmful() {
        let mut s = SelfEchoes::new(1, 4);
        let short = vec![Complex64::new(1.0, 0.0); 5];
        for _ in 0..200 {
            s.learn(0, &short, (2, 2.0), 1.0, DT); // the window ends inside the template
            s.learn(0, &short, (99, 99.0), 1.0, DT); // no LOS cell
            s.learn(0, &[ZERO; 8], (1, 1.0), 1.0, DT); // a zero LOS
            s.learn(0, &short, (2, f64::NAN), 1.0, DT); // no position: zeros learnt
            s.learn(3, &short, (2, 2.0), 1.0, DT); // no such slot
        }
        assert_eq!(s.learnt(0), 400);
        let mut u = short.clone();
        assert!(s.subtract(0, &mut u, (2, 2.0)));
        assert!(u.iter().all(|v| v.norm().is_finite()) && u[2].norm() == 1.0);
        assert!(!s.subtract(0, &mut u, (99, 99.0)) && !s.subtract(5, &mut u, (0, 0.0)));
    }

    #[test]
    fn subtraction_starts_after_the_same_time_at_any_capture_rate() {
        // 30 and 125 captures/s per channel: nothing subtracted before 2 s of learnt captures,
        // then subtracted (with a count of 125 it began after 4.2 s and after 1 s)
        for rate_hz in [30.0, 125.0] {
            let dt = 1.0 / rate_hz;
            let mut s = SelfEchoes::new(1, 4);
            let mut k = 0;
            loop {
                let mut u = capture(0.3, 0.0);
                if s.subtract(0, &mut u, (10, 10.0)) {
                    break;
                }
                s.learn(
                    0,
                    &capture(0.01 * k as f64, 0.9 * k as f64),
                    (10, 10.0),
                    0.5,
                    dt,
                );
                k += 1;
            }
            let t = k as f64 * dt;
            assert!((t - MIN_LEARNT_S).abs() <= dt + 1e-9, "{rate_hz}: {t}");
        }
        // the exponential average's weight follows the rate too: learnt long enough, the
        // template forgets a changed echo in MEMORY_S at either rate
        for rate_hz in [30.0, 125.0] {
            let dt = 1.0 / rate_hz;
            let mut s = SelfEchoes::new(1, 4);
            let n = (10.0 * rate_hz) as usize;
            for k in 0..n {
                s.learn(0, &capture(0.0, 0.9 * k as f64), (10, 10.0), 0.5, dt);
            }
            // the fixed echo vanishes; one time constant later a fraction 1/e of it remains
            let m = (MEMORY_S * rate_hz).round() as usize;
            for k in 0..m {
                let mut u = capture(0.0, 0.9 * k as f64);
                u[18] = ZERO;
                s.learn(0, &u, (10, 10.0), 0.5, dt);
            }
            let left = s.template(0)[8].norm() / 0.4;
            assert!((left - (-1.0f64).exp()).abs() < 0.02, "{rate_hz}: {left}");
        }
    }
}
