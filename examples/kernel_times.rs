//! Wall time of each filter kernel on every instruction-set path this CPU has: prediction
//! (with its normal draws), update (likelihood pass and normalisation), estimate and
//! resampling, 1000 particles, two channel slots, the default filter with the pipeline's
//! outlier terms. Prints the minimum over repetitions (the least disturbed run on a shared
//! machine), to see which kernel the portable path loses its time in:
//!
//! ```text
//! cargo build --profile profiling --example kernel_times
//! target/profiling/examples/kernel_times [REPS]
//! ```

use std::time::Instant;
use uwbphase_core::filter::{FilterParams, Outliers, ParticleFilter};
use uwbphase_core::geometry::Geometry;
use uwbphase_core::isa::Isa;

#[path = "../rust/testing.rs"]
mod testing;

// (testing.rs names these through the crate root)
use uwbphase_core::{geometry, pipeline, Complex32, Complex64, SPEED_OF_LIGHT_AIR_MPS};

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3000);
    let g = testing::rover();
    let lambdas: Vec<f64> = testing::FREQS_HZ
        .iter()
        .map(|f| SPEED_OF_LIGHT_AIR_MPS / f)
        .collect();
    let outliers = Outliers {
        range_weight: 0.05,
        range_density_per_m: 0.1,
        phase_inlier_probability: 0.95,
    };
    for isa in Isa::available() {
        let mut pf =
            ParticleFilter::new(1000, &lambdas, g, FilterParams::default(), 1).expect("valid");
        pf.set_isa(isa).expect("an available path");
        pf.initialize(2.0, 0.1).expect("finite");
        let mut best_us = [f64::INFINITY; 4];
        for k in 0..reps {
            let t0 = Instant::now();
            pf.predict(0.008).expect("initialised");
            let t1 = Instant::now();
            pf.update_robust(k % 2, &[2.0], &[1.0], 0.01, outliers)
                .expect("valid measurement");
            let t2 = Instant::now();
            std::hint::black_box(pf.estimate());
            let t3 = Instant::now();
            pf.resample(0.37).expect("initialised");
            let t4 = Instant::now();
            for (best, (a, b)) in best_us
                .iter_mut()
                .zip([(t0, t1), (t1, t2), (t2, t3), (t3, t4)])
            {
                *best = best.min((b - a).as_nanos() as f64 / 1e3);
            }
        }
        let [p, u, e, r] = best_us;
        println!(
            "{isa:8} predict {p:.2} us, update {u:.2} us, estimate {e:.2} us, resample {r:.2} us"
        );
    }
    let _ = (
        Geometry::new,
        geometry::Geometry::new,
        pipeline::Stages::ABCD,
        Complex32::new(0.0, 0.0),
        Complex64::new(0.0, 0.0),
    );
}
