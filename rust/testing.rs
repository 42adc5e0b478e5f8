//! Synthetic captures shared by the Rust tests and benches: the rover's radar geometry and a
//! band-limited two-path CIR. One copy, included three ways:
//! - by the crate's unit tests: `#[cfg(test)] mod testing;` in lib.rs (`crate::testing::...`);
//! - by `benches/kernels.rs` and `rust/tests/*.rs`: `#[path = "../rust/testing.rs"] mod testing;`
//!   (path relative to the including file), with the crate items below brought into the
//!   including crate's root by `use uwbphase_core::{geometry, pipeline, Complex32, Complex64,
//!   SPEED_OF_LIGHT_AIR_MPS};`: this file names them through `super::`, which is the crate
//!   root in both cases.
// each including crate uses a part of it
#![allow(dead_code)]

use std::f64::consts::PI;

use super::geometry::Geometry;
use super::pipeline::{Ranger, RangerParams, Stages};
use super::{Complex32, Complex64, SPEED_OF_LIGHT_AIR_MPS};

/// DW1000/DW3000 CIR sample period, s: 1 / (2 * 499.2 MHz).
pub const TS_S: f64 = 1.0 / (2.0 * 499.2e6);
/// The rover's transmitter and receiver antennas, m (radar frame).
pub const TX_M: [f64; 3] = [0.186, 0.0, 0.181];
pub const RX_M: [f64; 3] = [0.0, 0.0, 0.0];
/// Channels 5 and 9 (slots 0 and 1), Hz.
pub const FREQS_HZ: [f64; 2] = [6489.6e6, 7987.2e6];

/// The rover's bistatic geometry.
pub fn rover() -> Geometry {
    Geometry::new(TX_M, RX_M).expect("the rover's geometry is valid")
}

/// `lambda = c_air / f_c` of slots 0 and 1 (46.2 mm, 37.5 mm).
pub fn wavelengths_m() -> [f64; 2] {
    FREQS_HZ.map(|f| SPEED_OF_LIGHT_AIR_MPS / f)
}

/// An `m`-bin CIR: a unit LOS pulse at `los_bin` and the reflection (amplitude 0.5) of a plane
/// at distance `d_m` at its excess delay `(L(d) - |tx - rx|) / (c Ts)`, on channel slot
/// `slot`, carrier phases `theta - 2 pi L / lambda` (`theta`: the capture's common oscillator
/// phase), plus a small deterministic clutter `0.01 (sin 1.7k + j cos 2.3k)`. Gaussian pulses
/// of 0.6 bins standard deviation.
pub fn synthetic_cir(d_m: f64, slot: usize, theta: f64, los_bin: f64, m: usize) -> Vec<Complex64> {
    let g = rover();
    let lambda = wavelengths_m()[slot];
    let (direct, path) = (g.direct_path_m(), g.path_m(d_m));
    let excess_bins = (path - direct) / (SPEED_OF_LIGHT_AIR_MPS * TS_S);
    let pulse = |x: f64| (-0.5 * (x / 0.6).powi(2)).exp();
    (0..m)
        .map(|k| {
            let x = k as f64;
            let los =
                Complex64::from_polar(1.0, theta - 2.0 * PI * direct / lambda) * pulse(x - los_bin);
            let tgt = Complex64::from_polar(0.5, theta - 2.0 * PI * path / lambda)
                * pulse(x - los_bin - excess_bins);
            los + tgt + Complex64::new(0.01 * (x * 1.7).sin(), 0.01 * (x * 2.3).cos())
        })
        .collect()
}

/// `cir` times `scale` in single precision, as the radar's raw integers arrive (complex64).
pub fn to_complex32(cir: &[Complex64], scale: f64) -> Vec<Complex32> {
    cir.iter()
        .map(|z| Complex32::new((z.re * scale) as f32, (z.im * scale) as f32))
        .collect()
}

/// `n` captures of a plate receding from 2 m at 0.3 m/s, channels 5 and 9 interleaved at
/// 125 captures/s (capture `i` on slot `i % 2` at `t = 0.008 i` s, common phase `0.77 i` rad):
/// 50 bins, LOS at bin 10, raw-integer scale (LOS amplitude 1000).
pub fn moving_target_captures(n: usize) -> Vec<Vec<Complex32>> {
    (0..n)
        .map(|i| {
            let d_m = 2.0 + 0.3 * 0.008 * i as f64;
            to_complex32(
                &synthetic_cir(d_m, i % 2, 0.77 * i as f64, 10.0, 50),
                1000.0,
            )
        })
        .collect()
}

/// One period of a plate shuttling between 2.0 and 3.2 m at 0.3 m/s (8 s, 1000 captures; the
/// channels, times and scale of [`moving_target_captures`]): replayed cyclically with the time
/// running on, the trajectory stays continuous (a cyclic replay of a one-way trajectory makes
/// the target jump back at every wrap, and the filter re-acquire).
pub fn shuttle_captures() -> Vec<Vec<Complex32>> {
    const PERIOD: usize = 1000;
    (0..PERIOD)
        .map(|i| {
            let leg = i.min(PERIOD - i) as f64;
            let d_m = 2.0 + 0.3 * 0.008 * leg;
            to_complex32(
                &synthetic_cir(d_m, i % 2, 0.77 * i as f64, 10.0, 50),
                1000.0,
            )
        })
        .collect()
}

/// A Ranger over channels 5 and 9 of the rover.
pub fn rover_ranger(stages: Stages, params: RangerParams, seed: u64) -> Ranger {
    Ranger::new(&[5, 9], &FREQS_HZ, TX_M, RX_M, TS_S, stages, params, seed)
        .expect("valid rover parameters")
}
