//! Device time: the chip's 40-bit RX timestamp, unwrapped across its rollover.
//!
//! One tick is `1 / (128 x 499.2 MHz)` = 15.65 ps; the counter wraps every
//! `2^40` ticks = 17.21 s. Between two captures the device time advances by
//! `delta = (raw - raw_prev) mod 2^40` ticks, which is right whenever the gap is shorter than
//! one rollover. A longer gap (a disconnected cable, a silent device) is resolved with the
//! host's arrival time: the number of whole rollovers `n` is the one that brings the device
//! time closest to the arrival time, `n = round((arrival - arrival_prev - delta tick) / 2^40
//! tick)`. `n` may be negative, which undoes a `delta` near `2^40` that really is a small step
//! back in time (the device clock reset).

/// Seconds per device-time tick: `1 / (128 x 499.2e6)`.
pub const TICK_S: f64 = 1.0 / (128.0 * 499.2e6);
/// Ticks per rollover of the 40-bit counter.
pub const ROLLOVER_TICKS: i64 = 1 << 40;
/// Seconds per rollover, 17.2 s.
pub const ROLLOVER_S: f64 = ROLLOVER_TICKS as f64 * TICK_S;

/// Unwraps one device's 40-bit timestamps into seconds from its first capture.
#[derive(Debug, Clone, Default)]
pub struct DeviceClock {
    /// (first unwrapped tick, last raw tick, last unwrapped tick, host time of the last
    /// capture, estimated when the last capture had no arrival time)
    state: Option<ClockState>,
}

#[derive(Debug, Clone, Copy)]
struct ClockState {
    last_raw: u64,
    last_ticks: i64,
    host_s: f64,
}

impl DeviceClock {
    pub fn new() -> Self {
        Self::default()
    }

    /// Seconds from the first capture of `raw` (40-bit device time); `arrival_s` is the host's
    /// clock at arrival (any origin, seconds) or NaN when not known.
    pub fn unwrap(&mut self, raw: u64, arrival_s: f64) -> f64 {
        let raw = raw & (ROLLOVER_TICKS as u64 - 1);
        let Some(s) = self.state.as_mut() else {
            self.state = Some(ClockState {
                last_raw: raw,
                last_ticks: 0,
                host_s: arrival_s,
            });
            return 0.0;
        };
        // delta = (raw - raw_prev) mod 2^40, in [0, 2^40)
        let delta = (raw.wrapping_sub(s.last_raw) & (ROLLOVER_TICKS as u64 - 1)) as i64;
        let delta_s = delta as f64 * TICK_S;
        let mut n: i64 = 0;
        let elapsed_s = arrival_s - s.host_s;
        if elapsed_s.is_finite() {
            // n = round((elapsed - delta tick) / rollover), bounded to stay in i64
            n = ((elapsed_s - delta_s) / ROLLOVER_S)
                .round()
                .clamp(-1e6, 1e6) as i64;
        }
        s.last_ticks = s
            .last_ticks
            .saturating_add(delta)
            .saturating_add(n.saturating_mul(ROLLOVER_TICKS));
        s.last_raw = raw;
        s.host_s = if arrival_s.is_finite() {
            arrival_s
        } else {
            s.host_s + delta_s + n as f64 * ROLLOVER_S
        };
        s.last_ticks as f64 * TICK_S
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ticks(t_s: f64) -> u64 {
        ((t_s / TICK_S).round() as i64).rem_euclid(ROLLOVER_TICKS) as u64
    }

    #[test]
    fn rollover_is_17_2_s() {
        assert!((ROLLOVER_S - 17.207_4).abs() < 1e-3);
    }

    #[test]
    fn unwraps_across_rollovers_without_arrival_times() {
        let mut c = DeviceClock::new();
        let start = 17.0; // device time of the first capture: wraps after 0.2 s
        for k in 0..10_000 {
            let t = k as f64 * 0.008;
            let got = c.unwrap(ticks(start + t), f64::NAN);
            assert!((got - t).abs() < 1e-9, "{k}: {got} vs {t}");
        }
    }

    #[test]
    fn arrival_time_resolves_a_gap_of_several_rollovers() {
        let mut c = DeviceClock::new();
        let host0 = 1.7e9;
        assert_eq!(c.unwrap(ticks(3.0), host0), 0.0);
        // a 60 s silence: 3 rollovers and a bit; arrival jitter of 0.3 s is harmless
        let got = c.unwrap(ticks(63.0), host0 + 60.3);
        assert!((got - 60.0).abs() < 1e-9, "{got}");
        // then captures without arrival time keep counting from there
        let got = c.unwrap(ticks(63.5), f64::NAN);
        assert!((got - 60.5).abs() < 1e-9, "{got}");
    }

    #[test]
    fn survives_any_arrival_value() {
        let mut c = DeviceClock::new();
        c.unwrap(5, 0.0);
        for a in [f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300, f64::NAN] {
            assert!(c.unwrap(10, a).is_finite());
        }
    }
}
