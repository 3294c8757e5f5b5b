//! The per-sample path allocates nothing: a counting global allocator watches it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use fnn::Observation;
use hil::simulate::{run_loop, LoopOptions};
use hil::ResolvedScenario;

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Only the measuring thread counts (the test harness allocates on its own threads).
    static WATCHED: Cell<bool> = const { Cell::new(false) };
}

fn note() {
    if WATCHED.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    WATCHED.with(|w| w.set(true));
    f();
    WATCHED.with(|w| w.set(false));
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

#[test]
fn controller_step_allocates_nothing() {
    for scenario in ["pendulum", "msd"] {
        let resolved = ResolvedScenario::load(scenario).unwrap();
        let mut controller = resolved.controller();
        let zeros = [0.0; 2];
        let mut x = [0.3, 0.1];
        let allocations = count(|| {
            for k in 0..20_000 {
                let xdot = [-x[1], x[0]];
                let obs = Observation {
                    t: k as f64 * 1e-3,
                    x: &x,
                    xdot: &xdot,
                    u_applied: 0.01 * k as f64,
                    x_ref: &zeros,
                    xdot_ref: &zeros,
                };
                let u = controller.step(&obs).unwrap();
                x = [x[0] * 0.999 + 1e-4 * u, x[1] * 0.999];
            }
        });
        assert_eq!(allocations, 0, "{scenario}: controller step allocated");
        assert!(controller.stats().trainings > 0 && controller.stats().placements > 0);
    }
}

#[test]
fn closed_loop_allocates_only_its_delay_line_once() {
    let resolved = ResolvedScenario::load("pendulum").unwrap();
    let mut totals = Vec::new();
    for duration in [1.0, 10.0] {
        let options = LoopOptions {
            duration_s: duration,
            ..LoopOptions::from_bench(&resolved, 0.0123)
        };
        let mut controller = resolved.controller();
        totals.push(count(|| {
            run_loop(
                resolved.plant.as_ref(),
                controller.as_mut(),
                &options,
                |_| true,
            );
        }));
    }
    assert_eq!(
        totals[0], totals[1],
        "allocations grow with the number of samples: {totals:?}"
    );
    assert!(totals[0] <= 1, "{totals:?}");
}

#[test]
fn rig_loop_with_sensor_estimator_and_swing_up_allocates_nothing_per_sample() {
    // Encoder noise, the estimator, stage 1 and the hand-over to stage 2 all run per sample.
    let resolved = ResolvedScenario::load("rig").unwrap();
    let mut totals = Vec::new();
    for duration in [4.0, 12.0] {
        let options = LoopOptions {
            duration_s: duration,
            ..LoopOptions::from_bench(&resolved, 0.0)
        };
        let mut controller = resolved.controller();
        totals.push(count(|| {
            run_loop(
                resolved.plant.as_ref(),
                controller.as_mut(),
                &options,
                |_| true,
            );
        }));
        assert!(
            controller.stages().unwrap().handover_s.is_some(),
            "the run reached stage 2"
        );
    }
    assert_eq!(
        totals[0], totals[1],
        "allocations grow with the number of samples: {totals:?}"
    );
    assert!(totals[0] <= 1, "{totals:?}");
}
