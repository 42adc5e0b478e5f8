//! Criterion benchmarks of the compiled kernels and of the whole per-capture step.
//!
//! `cargo bench --bench kernels -- --warm-up-time 1 --measurement-time 2`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use uwbphase_core::cfar::CfarWorkspace;
use uwbphase_core::filter::{motion, FilterParams, ParticleFilter};
use uwbphase_core::geometry::{self, Geometry};
use uwbphase_core::pipeline::{self, RangerParams, Stages};
use uwbphase_core::spline::Upsampler;
// (geometry, pipeline, Complex32, Complex64 and SPEED_OF_LIGHT_AIR_MPS at the root: testing.rs names
// them through `super::`)
use uwbphase_core::{Complex32, Complex64, SPEED_OF_LIGHT_AIR_MPS};

#[path = "../rust/testing.rs"]
mod testing;
use testing::{rover_ranger, shuttle_captures, synthetic_cir, to_complex32, FREQS_HZ, RX_M, TX_M};

/// The benches' capture: 50 bins, LOS at bin 10, raw-integer scale (LOS amplitude 1000).
fn capture(d_m: f64, slot: usize, theta: f64) -> Vec<Complex32> {
    to_complex32(&synthetic_cir(d_m, slot, theta, 10.0, 50), 1000.0)
}

fn bench_upsample(c: &mut Criterion) {
    let cir: Vec<Complex64> = capture(2.0, 0, 0.3)
        .iter()
        .map(|z| Complex64::new(z.re.into(), z.im.into()))
        .collect();
    let mut up = Upsampler::new();
    let mut out = vec![Complex64::new(0.0, 0.0); 197];
    c.bench_function("upsample 50 bins x4", |b| {
        b.iter(|| up.upsample_into(black_box(&cir), 4, &mut out).unwrap())
    });
}

fn bench_cfar(c: &mut Criterion) {
    let cir = capture(2.0, 0, 0.3);
    let u = Upsampler::new().upsample(&cir, 4).unwrap();
    let params = RangerParams::paper_defaults(2).cfar;
    let mut ws = CfarWorkspace::new();
    c.bench_function("cfar 197 cells", |b| {
        b.iter(|| ws.run(black_box(&u), 4, &params).unwrap())
    });
}

fn bench_prediction(c: &mut Criterion) {
    // the filter's own path: 1000 particles, two slots, 3000 draws (e_d, e_v, delta)
    let mut g = uwbphase_core::filter::normal::NormalStream::new(1);
    let (mut d, mut v, mut prev_d) = (vec![2.0; 1000], vec![0.0; 1000], vec![2.0; 2000]);
    let noise = motion::StepNoise {
        d_m: 0.0012,
        v_mps: 0.06,
        offset_m: 0.003,
    };
    c.bench_function(
        "prediction with its 3000 normal draws, 1000 particles",
        |b| {
            b.iter(|| {
                motion::predict_drawing(
                    uwbphase_core::isa::Isa::selected().unwrap(),
                    &mut g,
                    &mut d,
                    &mut v,
                    &mut prev_d,
                    black_box(0.008),
                    noise,
                )
                .unwrap()
            })
        },
    );
}

/// 1000 particles, both channels, default parameters, initialised at 2 m.
fn filter_1000() -> ParticleFilter {
    let lambdas: Vec<f64> = FREQS_HZ
        .iter()
        .map(|f| SPEED_OF_LIGHT_AIR_MPS / f)
        .collect();
    let g = Geometry::new(TX_M, RX_M).unwrap();
    let mut pf = ParticleFilter::new(1000, &lambdas, g, FilterParams::default(), 1).unwrap();
    pf.initialize(2.0, 0.0).unwrap();
    pf
}

fn bench_resample(c: &mut Criterion) {
    // indices and the gathers of d, v and both slots' prev_d (branch-free: the cost does not
    // depend on the weights, so the uniform weights a resampling leaves behind are as good
    // as any)
    let mut pf = filter_1000();
    c.bench_function("systematic resampling, 1000 particles 2 channels", |b| {
        b.iter(|| pf.resample(black_box(0.37)).unwrap())
    });
}

fn bench_filter(c: &mut Criterion) {
    let mut pf = filter_1000();
    pf.update(0, f64::NAN, f64::NAN).unwrap();
    pf.update(1, f64::NAN, f64::NAN).unwrap();
    let mut step = 0usize;
    c.bench_function("filter step 1000 particles 2 channels", |b| {
        b.iter(|| {
            step += 1;
            let slot = step % 2;
            pf.predict(0.008).unwrap();
            let ess = pf.update(slot, black_box(2.0), black_box(0.01)).unwrap();
            let est = pf.estimate();
            let resampled = pf.resample_if_needed();
            black_box((ess, est, resampled))
        })
    });
    let mut step = 0usize;
    c.bench_function("filter step, forced resampling", |b| {
        b.iter(|| {
            step += 1;
            pf.predict(0.008).unwrap();
            let ess = pf
                .update(step % 2, black_box(2.0), black_box(0.01))
                .unwrap();
            pf.resample(0.5).unwrap();
            black_box(ess)
        })
    });
}

fn bench_ranger(c: &mut Criterion) {
    // a plate shuttling at 0.3 m/s, channels interleaved: one period replayed cyclically with
    // the time running on, so the trajectory stays continuous (no re-acquisition)
    let cirs = shuttle_captures();
    let mut ranger = rover_ranger(Stages::ABCD, RangerParams::defaults(2), 7);
    let mut i = 0usize;
    c.bench_function("ranger ABCD per capture (50 bins, 1000 particles)", |b| {
        b.iter(|| {
            let k = i % cirs.len();
            let o = ranger
                .process(&cirs[k], 10.0, [5, 9][k % 2], i as f64 * 0.008)
                .unwrap();
            i += 1;
            black_box(o)
        })
    });
}

criterion_group!(
    benches,
    bench_upsample,
    bench_cfar,
    bench_prediction,
    bench_resample,
    bench_filter,
    bench_ranger
);
criterion_main!(benches);
