//! The right-hand side runs without heap allocation: the Rust allocations of a whole solve are
//! the Solution's (amortised) growth, far fewer than the right-hand-side calls.
//!
//! Its own test binary because it installs a counting global allocator.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use common::Harmonic;
use flex_cvode::{Integrator, Method, Options};

struct Counting;

thread_local! {
    /// Allocations made by this thread: the test harness's own threads (output capture, the
    /// next test's start) allocate concurrently, so a process-wide count is flaky.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count_one() {
    // `try_with`: a thread being torn down has no counter left, and must still allocate.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn solve_allocates_only_for_the_solution() {
    for method in [Method::Bdf, Method::Adams] {
        let mut sys = Harmonic { omega: 2.0 };
        let mut integ = Integrator::new(2, Options::new(method, 1e-10, 1e-12)).unwrap();
        let before = allocations();
        let sol = integ.solve(&mut sys, 0.0, &[1.0, 0.0], 20.0).unwrap();
        let count = allocations() - before;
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
    for method in [Method::Bdf, Method::Adams, Method::AdamsNewton] {
        let mut sys = Harmonic { omega: 2.0 };
        let mut integ = Integrator::new(2, Options::new(method, 1e-10, 1e-12)).unwrap();
        let first = integ.solve(&mut sys, 0.0, &[1.0, 0.0], 20.0).unwrap();
        let before = allocations();
        let again = integ.solve(&mut sys, 0.0, &[1.0, 0.0], 20.0).unwrap();
        let count = allocations() - before;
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
