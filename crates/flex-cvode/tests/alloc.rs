//! The right-hand side runs without heap allocation: the Rust allocations of a whole solve are
//! the Solution's (amortised) growth, far fewer than the right-hand-side calls.
//!
//! Its own test binary because it installs a counting global allocator.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::Harmonic;
use flex_cvode::{Integrator, Method, Options};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The counter is global, so the tests take turns (the harness runs them on parallel threads).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn solve_allocates_only_for_the_solution() {
    let _turn = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    for method in [Method::Bdf, Method::Adams] {
        let mut sys = Harmonic { omega: 2.0 };
        let mut integ = Integrator::new(2, Options::new(method, 1e-10, 1e-12)).unwrap();
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let sol = integ.solve(&mut sys, 0.0, &[1.0, 0.0], 20.0).unwrap();
        let count = ALLOCATIONS.load(Ordering::Relaxed) - before;
        let steps = sol.stats().steps;
        // Three Vecs (times, the points' y ẏ ÿ, flags) grow by doubling: ~3·log2(steps)
        // reallocations.
        let bound = 3 * (usize::BITS - steps.leading_zeros()) as usize + 10;
        println!(
            "{method:?}: {count} allocations for {steps} steps, {} rhs calls, bound {bound}",
            sol.stats().rhs_evals
        );
        assert!(count <= bound, "{count} allocations, bound {bound}");
        assert!(sol.stats().rhs_evals > 10 * bound);
    }
}

/// A repeated solve reserves the previous solve's length, so its Solution is allocated once per
/// stored array (times, the points' y ẏ ÿ, flags) and never regrown.
#[test]
fn a_repeated_solve_allocates_its_solution_once() {
    let _turn = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    for method in [Method::Bdf, Method::Adams, Method::AdamsNewton] {
        let mut sys = Harmonic { omega: 2.0 };
        let mut integ = Integrator::new(2, Options::new(method, 1e-10, 1e-12)).unwrap();
        let first = integ.solve(&mut sys, 0.0, &[1.0, 0.0], 20.0).unwrap();
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let again = integ.solve(&mut sys, 0.0, &[1.0, 0.0], 20.0).unwrap();
        let count = ALLOCATIONS.load(Ordering::Relaxed) - before;
        assert_eq!(
            again.len(),
            first.len(),
            "{method:?}: same problem, same steps"
        );
        assert!(first.len() > 100, "{method:?}: {} points", first.len());
        assert_eq!(
            count, 3,
            "{method:?}: {count} allocations for the second solve"
        );
    }
}
