//! The per-capture step allocates nothing once its buffers have grown: a counting global
//! allocator watches `Ranger::process` over many captures after a warm-up.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use uwbphase_core::geometry;
use uwbphase_core::pipeline::{self, RangerParams, Stages};
// (geometry, pipeline, Complex32, Complex64 and SPEED_OF_LIGHT_AIR_MPS at the root: testing.rs names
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
use testing::{moving_target_captures, rover_ranger};

#[test]
fn the_per_capture_step_does_not_allocate() {
    // a target moving at 0.3 m/s, channels interleaved at 125 captures/s
    let captures = moving_target_captures(1300);
    let mut ranger = rover_ranger(Stages::ABCD, RangerParams::defaults(2), 7);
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
