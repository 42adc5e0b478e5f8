//! A profiling driver: the full pipeline (default parameters, or the paper's with `--paper`,
//! or the defaults without the merged-echo stage with `--no-merged`; 1000 particles) over one
//! continuous recording, for `valgrind --tool=callgrind` (instruction counts per function,
//! repeatable under any load; wall-clock timing is `uwbphase bench`'s).
//!
//! ```text
//! cargo build --profile profiling --example profile_ranger
//! python benches/dump_captures.py /tmp/bench.bin
//! UWBPHASE_ISA=baseline valgrind --tool=callgrind \
//!     target/profiling/examples/profile_ranger [--paper | --no-merged] [DUMP] [N]
//! ```
//!
//! (valgrind hides AVX-512 from the program: under it, `auto` is the AVX2 path.) It prints a
//! checksum of the distances, so that two builds or two paths can be compared, and the
//! median wall time per capture after the warm-up (noisy on a loaded machine).
//!
//! `DUMP`: captures written by `benches/dump_captures.py` (the recording `uwbphase bench`
//! times); without it, the synthetic plate of rust/testing.rs receding at 0.3 m/s (never
//! replayed cyclically: a replay makes the target jump and the filter re-acquire). `N`: only
//! the first N captures. The cost per capture in steady state is the difference of two runs
//! (N = 2001 and N = 200, say) over their difference in captures: start-up and warm-up cancel.

use std::io::Read;

use uwbphase_core::geometry;
use uwbphase_core::pipeline::{self, RangerParams, Stages};
use uwbphase_core::{Complex32, Complex64, SPEED_OF_LIGHT_AIR_MPS};

#[path = "../rust/testing.rs"]
mod testing;

/// Captures: the radar (antennas, sample period, channels with their centre frequencies),
/// then per capture the CIR, first-path index, channel and time.
struct Captures {
    tx_m: [f64; 3],
    rx_m: [f64; 3],
    sample_period_s: f64,
    channels: [u8; 2],
    freqs_hz: [f64; 2],
    cir: Vec<Vec<Complex32>>,
    fp: Vec<f64>,
    channel: Vec<u8>,
    t_s: Vec<f64>,
}

/// The dump's layout (little-endian): `n: u64, m: u64`, 11 `f64` (tx xyz, rx xyz, sample
/// period, channel a, its frequency, channel b, its frequency), then per capture `m`
/// complex64 samples (re, im as f32), `fp_index: f64`, `channel: u8`, `t_s: f64`.
fn read_dump(path: &str) -> std::io::Result<Captures> {
    let mut bytes = Vec::new();
    std::fs::File::open(path)?.read_to_end(&mut bytes)?;
    let mut at = 0usize;
    let mut take = |k: usize| {
        let s = &bytes[at..at + k];
        at += k;
        s.to_vec()
    };
    let word = |s: Vec<u8>| u64::from_le_bytes(s.try_into().expect("8 bytes"));
    let (n, m) = (word(take(8)) as usize, word(take(8)) as usize);
    let float = |s: Vec<u8>| f64::from_le_bytes(s.try_into().expect("8 bytes"));
    let head: Vec<f64> = (0..11).map(|_| float(take(8))).collect();
    let mut out = Captures {
        tx_m: [head[0], head[1], head[2]],
        rx_m: [head[3], head[4], head[5]],
        sample_period_s: head[6],
        channels: [head[7] as u8, head[9] as u8],
        freqs_hz: [head[8], head[10]],
        cir: Vec::with_capacity(n),
        fp: Vec::with_capacity(n),
        channel: Vec::with_capacity(n),
        t_s: Vec::with_capacity(n),
    };
    for _ in 0..n {
        let raw = take(8 * m);
        let row = raw
            .chunks_exact(8)
            .map(|c| {
                let re = f32::from_le_bytes(c[..4].try_into().expect("4 bytes"));
                let im = f32::from_le_bytes(c[4..].try_into().expect("4 bytes"));
                Complex32::new(re, im)
            })
            .collect();
        out.cir.push(row);
        out.fp.push(float(take(8)));
        out.channel.push(take(1)[0]);
        out.t_s.push(float(take(8)));
    }
    Ok(out)
}

fn synthetic(n: usize) -> Captures {
    Captures {
        tx_m: testing::TX_M,
        rx_m: testing::RX_M,
        sample_period_s: testing::TS_S,
        channels: [5, 9],
        freqs_hz: testing::FREQS_HZ,
        cir: testing::moving_target_captures(n),
        fp: vec![10.0; n],
        channel: (0..n).map(|i| [5, 9][i % 2]).collect(),
        t_s: (0..n).map(|i| i as f64 * 0.008).collect(),
    }
}

/// Captures before the timed ones (the filter starts after its 0.5 s window).
const WARMUP: usize = 200;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let paper = args.iter().any(|a| a == "--paper");
    let rest: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let limit: Option<usize> = rest.get(1).and_then(|s| s.parse().ok());
    let caps = match rest.first() {
        Some(path) => read_dump(path).expect("a readable dump"),
        None => synthetic(limit.unwrap_or(2200)),
    };
    let n = limit.unwrap_or(caps.cir.len()).min(caps.cir.len());
    let mut params = if paper {
        RangerParams::paper_defaults(2)
    } else {
        RangerParams::defaults(2)
    };
    // the defaults without the merged-echo stage: its cost is the difference
    if args.iter().any(|a| a == "--no-merged") {
        params.resolve_merged_echoes = false;
    }
    // the defaults without the radar's own echoes subtracted
    if args.iter().any(|a| a == "--no-own-echoes") {
        params.subtract_own_echoes = false;
    }
    let mut ranger = pipeline::Ranger::new(
        &caps.channels,
        &caps.freqs_hz,
        caps.tx_m,
        caps.rx_m,
        caps.sample_period_s,
        Stages::ABCD,
        params,
        0,
    )
    .expect("valid radar parameters");
    let mut checksum = 0u64;
    let mut times_ns = Vec::with_capacity(n);
    for i in 0..n {
        let t0 = std::time::Instant::now();
        let o = ranger
            .process(&caps.cir[i], caps.fp[i], caps.channel[i], caps.t_s[i])
            .expect("a valid capture");
        if i >= WARMUP {
            times_ns.push(t0.elapsed().as_nanos() as f64);
        }
        checksum = checksum.rotate_left(7) ^ o.distance_m.to_bits();
    }
    times_ns.sort_by(f64::total_cmp);
    let median_us = times_ns
        .get(times_ns.len() / 2)
        .map_or(f64::NAN, |t| t / 1e3);
    println!("{n} captures, checksum {checksum:016x}, median {median_us:.2} us per capture after {WARMUP}");
    // (testing.rs names these through the crate root)
    let _ = (
        geometry::Geometry::new,
        SPEED_OF_LIGHT_AIR_MPS,
        Complex64::new(0.0, 0.0),
    );
}
