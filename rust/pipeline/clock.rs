//! The interval between captures of a stream: what the averages' time constants (seconds) are
//! turned into per-capture weights with.
//!
//! The tracker's exponential averages (the tracked echo's strength and level, the rival, the
//! fixed-echo and companion maps, the LOS anchor, the pulse width, the own-echo template) are
//! specified by time constants in seconds, so that a radar at 60 or 250 captures/s remembers as
//! long as the one at 125 captures/s they were tuned on. Their weight per sample is
//! [`ema_weight`]`(dt, tau) = 1 - exp(-dt / tau)` with `dt` the stream's mean interval: the
//! whole stream's for averages over every capture (or every hit: a hit stands for the capture
//! interval it was seen in), a channel's own for the per-channel ones.
//!
//! The mean, not the last interval: two channels captured at the same instant give the second
//! a `dt` of 0 (it would learn nothing) and the next capture a double one, while their mean
//! is the rate at which the average gets samples. The mean is a running mean of the clamped
//! intervals over the first [`MEAN_SAMPLES`], an exponential average with weight
//! `1 / MEAN_SAMPLES` after (a count of samples by design: it estimates an interval, not a
//! quantity that changes in time). An interval is clamped to [`MAX_INTERVAL_S`] (a gap is no
//! rate: with track recovery a gap over `max_gap_s` loses the track anyway); time going
//! backwards is no interval. Before a stream's second capture the interval is unknown and the
//! weight is 0 (an average's first value is taken whole by [`crate::math::ema_step`]).

use crate::math::ema_weight;

/// Intervals the mean is taken over (then its exponential average's memory).
pub const MEAN_SAMPLES: u32 = 16;
/// The longest interval counted, s (10 captures/s: slower radars are not rate-converted).
pub const MAX_INTERVAL_S: f64 = 0.1;

/// The mean interval between the captures of one stream.
#[derive(Debug, Clone, Copy)]
pub struct CaptureClock {
    /// Time of the stream's last capture, s (NaN: none).
    last_t_s: f64,
    /// Mean interval, s (NaN: fewer than two captures).
    interval_s: f64,
    /// Intervals counted (at most [`MEAN_SAMPLES`]).
    n: u32,
}

impl Default for CaptureClock {
    fn default() -> Self {
        Self::new()
    }
}

impl CaptureClock {
    pub const fn new() -> Self {
        Self {
            last_t_s: f64::NAN,
            interval_s: f64::NAN,
            n: 0,
        }
    }

    /// The clock after a capture at `t_s` (self unchanged: the caller commits it once the
    /// capture is accepted).
    pub fn ticked(&self, t_s: f64) -> Self {
        let mut c = *self;
        let dt = t_s - self.last_t_s;
        // (NaN: the first capture; negative: time went backwards)
        if dt >= 0.0 {
            c.n = (c.n + 1).min(MEAN_SAMPLES);
            let x = dt.min(MAX_INTERVAL_S);
            // mean <- mean + (x - mean) / n (the first: x)
            let mean = if c.interval_s.is_nan() {
                x
            } else {
                c.interval_s
            };
            c.interval_s = mean + (x - mean) / f64::from(c.n);
        }
        c.last_t_s = t_s;
        c
    }

    /// The mean interval, s (NaN: unknown).
    pub fn interval_s(&self) -> f64 {
        self.interval_s
    }

    /// The weight of this stream's newest sample in an average with time constant `tau_s`:
    /// `1 - exp(-interval / tau)` (0 while the interval is unknown).
    pub fn weight(&self, tau_s: f64) -> f64 {
        ema_weight(self.interval_s, tau_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(times: impl Iterator<Item = f64>) -> CaptureClock {
        times.fold(CaptureClock::new(), |c, t| c.ticked(t))
    }

    #[test]
    fn the_mean_interval_is_the_rate_whatever_the_pattern() {
        assert!(CaptureClock::new().interval_s().is_nan());
        assert_eq!(CaptureClock::new().weight(0.4), 0.0);
        assert!(run([1.0].into_iter()).interval_s().is_nan());
        // regular captures at 250/s
        let c = run((0..100).map(|k| 0.004 * k as f64));
        assert!((c.interval_s() - 0.004).abs() < 1e-12);
        // two channels captured together at 62.5/s: 8 ms per capture on average
        let c = run((0..200).map(|k| 0.016 * (k / 2) as f64));
        assert!(
            (c.interval_s() - 0.008).abs() < 0.0006,
            "{}",
            c.interval_s()
        );
        // a gap counts as MAX_INTERVAL_S at most, time going backwards not at all
        let c = run([0.0, 0.01, 5.0, 4.0].into_iter());
        assert!((c.interval_s() - 0.5 * (0.01 + MAX_INTERVAL_S)).abs() < 1e-12);
        // (ticked leaves the clock itself unchanged)
        let c0 = CaptureClock::new();
        let _ = c0.ticked(1.0);
        assert!(c0.last_t_s.is_nan());
    }

    #[test]
    fn weights_keep_the_time_constant_in_seconds() {
        // after 0.4 s of samples at 1, an average with tau 0.4 s from 0 reaches 1 - 1/e at
        // 60, 125 and 250 captures/s alike
        for rate_hz in [60.0, 125.0, 250.0] {
            let c = run((0..50).map(|k| k as f64 / rate_hz));
            let a = c.weight(0.4);
            let n = (0.4 * rate_hz) as i32;
            let avg = 1.0 - (1.0 - a).powi(n);
            let exact = 1.0 - (-(n as f64) / rate_hz / 0.4).exp();
            assert!((avg - exact).abs() < 1e-9, "{rate_hz}: {avg} vs {exact}");
        }
        // the weight at 125 captures/s of a 0.4 s constant is the old 1/50 (within 1 %)
        let c = run((0..50).map(|k| k as f64 * 0.008));
        assert!((c.weight(0.4) / 0.02 - 1.0).abs() < 0.01);
    }
}
