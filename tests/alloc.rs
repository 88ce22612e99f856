//! Zero-allocation stepping (STYLE.md's tested contract): a counting global
//! allocator wraps the system allocator and counts every allocation made by
//! this test's thread while armed; after a warm-up, ≥ 10,000 `Simulator::step`
//! calls of the paper-moving dig under PD, compliance and adaptive compliance,
//! and of the layered-rock and a noisy carved two-pass dig, must make exactly
//! none. The count is taken by the allocator itself, so it does not depend on
//! anything the simulator reports. This binary holds this one test
//! only, so no other test thread can run while the counter is armed (and the
//! thread-local arming flag ignores the harness's own threads anyway).
//!
//! A counting allocator needs `unsafe impl GlobalAlloc`: this test binary is
//! the one place outside the Python array glue allowed `unsafe` (the workspace
//! denies it; the library crates forbid it).
#![allow(unsafe_code)]

use excav::{ControllerKind, Scenario};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // A const-initialised `Cell<bool>` has no destructor and needs no lazy
    // initialisation, so reading it inside the allocator cannot allocate.
    static ARMED: Cell<bool> = const { Cell::new(false) };
}

fn note_allocation() {
    if ARMED.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every call forwards to `System` with the caller's arguments
// unchanged; the counter only observes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        // SAFETY: forwarded contract of `GlobalAlloc::alloc`.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        // SAFETY: forwarded contract of `GlobalAlloc::alloc_zeroed`.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_allocation();
        // SAFETY: forwarded contract of `GlobalAlloc::realloc`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded contract of `GlobalAlloc::dealloc`.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on this thread.
fn count_allocations(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    ARMED.with(|a| a.set(true));
    f();
    ARMED.with(|a| a.set(false));
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

#[test]
fn stepping_allocates_nothing() {
    // The counter itself works (otherwise a zero below would prove nothing).
    let probe = count_allocations(|| {
        let v: Vec<u64> = Vec::with_capacity(std::hint::black_box(16));
        std::hint::black_box(&v);
    });
    assert_eq!(probe, 1, "the counting allocator missed an allocation");

    // The paper's dig under each controller, and the variations of the
    // "beyond the paper" issue: layers and a rock, a carved two-pass trench
    // with a noisy, band-limited, sampled sensor, friction, lag and limits.
    let mut noisy = Scenario::two_pass();
    noisy.sensor.noise_std = [2.0, 2.0];
    noisy.sensor.bandwidth_hz = 50.0;
    noisy.sensor.rate_hz = 200.0;
    noisy.actuator.viscous = [0.5, 0.5, 0.01];
    noisy.actuator.motor_tau = 0.005;
    noisy.actuator.torque_limit = [200.0, 200.0, 50.0];
    noisy.profile.field.std = 0.2;
    let cases = [
        (Scenario::paper_moving(), ControllerKind::Pd),
        (Scenario::paper_moving(), ControllerKind::Compliance),
        (Scenario::paper_moving(), ControllerKind::Adaptive),
        (Scenario::layered_rock(), ControllerKind::Pd),
        (noisy, ControllerKind::Adaptive),
    ];
    for (base, controller) in cases {
        let mut sc = base;
        sc.controller = controller;
        let mut sim = sc.build().expect("the scenario builds");
        for _ in 0..1000 {
            sim.step().expect("warm-up step");
        }
        let steps = 20_000;
        let mut ok = true;
        let n = count_allocations(|| {
            for _ in 0..steps {
                ok &= sim.step().is_ok();
            }
        });
        assert!(ok, "{controller:?}: a step failed");
        assert_eq!(
            n, 0,
            "{controller:?}: {n} allocations over {steps} steps after warm-up"
        );
        // The dig really ran: in soil, against a resisting force.
        assert!(sim.record().in_soil);
        assert!(sim.record().force.norm() > 0.0);
    }
}

#[test]
fn a_batch_step_allocates_nothing() {
    use excav::batch::Batch;
    for controller in [
        ControllerKind::Pd,
        ControllerKind::Compliance,
        ControllerKind::Adaptive,
    ] {
        let mut sc = Scenario::paper_moving();
        sc.controller = controller;
        let mut b = Batch::<4>::new(controller, 1);
        for i in 0..4 {
            sc.soil.k[0] = 1000.0 + 100.0 * i as f64;
            b.load(i, i, &sc.build().expect("the scenario builds"));
        }
        for _ in 0..1000 {
            b.step();
        }
        let steps = 20_000;
        let n = count_allocations(|| {
            for _ in 0..steps {
                b.step();
            }
        });
        assert_eq!(
            n, 0,
            "{controller:?}: {n} allocations over {steps} batch steps"
        );
        for i in 0..4 {
            assert!(b.record(i).in_soil && b.record(i).force.norm() > 0.0);
        }
    }
}
