//! The per-capture step allocates nothing once its buffers have grown: a counting global
//! allocator watches `Ranger::process` over many captures after a warm-up.

use std::alloc::{GlobalAlloc, Layout, System};
use std::f64::consts::PI;
use std::sync::atomic::{AtomicUsize, Ordering};

use uwbphase_core::geometry::Geometry;
use uwbphase_core::pipeline::{Ranger, RangerParams, Stages};
use uwbphase_core::{Complex32, Complex64, SPEED_OF_LIGHT_AIR_MPS};

/// The system allocator, counting allocations and reallocations.
struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

const TS_S: f64 = 1.0 / (2.0 * 499.2e6);
const TX_M: [f64; 3] = [0.186, 0.0, 0.181];
const RX_M: [f64; 3] = [0.0, 0.0, 0.0];
const FREQS_HZ: [f64; 2] = [6489.6e6, 7987.2e6];

/// A 50-bin CIR: LOS pulse at bin 10, a plate at `d_m` (carrier phase -2 pi L / lambda).
fn cir(d_m: f64, slot: usize) -> Vec<Complex32> {
    let g = Geometry::new(TX_M, RX_M).unwrap();
    let lambda = SPEED_OF_LIGHT_AIR_MPS / FREQS_HZ[slot];
    let (direct, path) = (g.direct_path_m(), g.path_m(d_m));
    let excess_bins = (path - direct) / (SPEED_OF_LIGHT_AIR_MPS * TS_S);
    let pulse = |x: f64| (-0.5 * (x / 0.6).powi(2)).exp();
    (0..50)
        .map(|k| {
            let x = k as f64;
            let z = Complex64::from_polar(1000.0, -2.0 * PI * direct / lambda) * pulse(x - 10.0)
                + Complex64::from_polar(500.0, -2.0 * PI * path / lambda)
                    * pulse(x - 10.0 - excess_bins)
                + Complex64::new(10.0 * (x * 1.7).sin(), 10.0 * (x * 2.3).cos());
            Complex32::new(z.re as f32, z.im as f32)
        })
        .collect()
}

#[test]
fn the_per_capture_step_does_not_allocate() {
    // a target moving at 0.3 m/s, channels interleaved at 125 captures/s
    let captures: Vec<Vec<Complex32>> = (0..1300)
        .map(|i| cir(2.0 + 0.3 * 0.008 * i as f64, i % 2))
        .collect();
    let mut ranger = Ranger::new(
        &[5, 9],
        &FREQS_HZ,
        TX_M,
        RX_M,
        TS_S,
        Stages::ABCD,
        RangerParams::defaults(2),
        7,
    )
    .unwrap();
    let mut run = |range: std::ops::Range<usize>| {
        let mut resampled = 0;
        for i in range {
            let out = ranger
                .process(&captures[i], 10.0, [5, 9][i % 2], i as f64 * 0.008)
                .unwrap();
            resampled += usize::from(out.resampled);
        }
        resampled
    };
    // warm-up: the filter starts after its 0.5 s window and the buffers reach their size
    run(0..300);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let resampled = run(300..1300);
    let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert_eq!(allocations, 0, "allocations in 1000 captures");
    // the loop did the expensive path too
    assert!(resampled > 100, "resampled {resampled} times");
}
