//! The per-capture step allocates nothing once its buffers have grown: a counting global
//! allocator watches `Ranger::process` over many captures after a warm-up.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use uwbphase_core::geometry;
use uwbphase_core::pipeline::{Ranger, RangerParams, Stages};
// (geometry, Complex32, Complex64 and SPEED_OF_LIGHT_AIR_MPS at the root: testing.rs names
// them through `super::`)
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

#[path = "../testing.rs"]
mod testing;
use testing::{synthetic_cir, to_complex32, FREQS_HZ, RX_M, TS_S, TX_M};

/// A 50-bin capture, LOS at bin 10, a plate at `d_m` (carrier phase -2 pi L / lambda).
fn cir(d_m: f64, slot: usize) -> Vec<Complex32> {
    to_complex32(&synthetic_cir(d_m, slot, 0.0, 10.0, 50), 1000.0)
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
