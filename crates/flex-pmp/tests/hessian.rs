//! The exact Hessian of J (forward sensitivities, costate, quadrature; flex_pmp::sensitivity)
//! against central differences of the gradient, and the coarser Hessian quadrature an
//! evaluator adopts at its first Hessian (flex_pmp::evaluator::HESSIAN_COARSE_PERIODS).

mod common;

use common::{assert_hessian_matches_differences, problem};
use flex_pmp::evaluator::HESSIAN_NODE_TOL;
use flex_pmp::optimize::{initial_guess, Evaluator, GradientKind, Mode};

/// Every column of the exact Hessian at 5 knots (10 unknowns) of testbed task 2, from the
/// quintic's knots, against central differences of the sensitivities' gradient. The step,
/// 1e-3 in knot values of order 1–10 rad/s², balances the differences' truncation (∝ h²)
/// against the gradients' integration noise (~1e-7 relative at rtol 1e-8, divided by h): a
/// step of 1e-5 left entries 1e-4 of the largest off. Measured worst: 9.2e-7 of the largest
/// entry; asserted: 1e-5.
#[test]
fn exact_hessian_matches_finite_differences_of_the_gradient() {
    let p = problem("testbed-task2");
    let x = initial_guess(&p, 5, Mode::Free).unwrap();
    let mut ev = Evaluator::new(&p, 5, Mode::Free, GradientKind::Exact).unwrap();
    let (_, d) = ev.derivatives_at(&x, true).unwrap();
    let hmax = d.hessian.amax();
    assert!(hmax > 0.0 && hmax.is_finite());
    assert_hessian_matches_differences(&mut ev, &x, &d.hessian, 1e-3, 1e-5);
}

/// The first Hessian of an evaluator compares the coarser quadrature with the finer one and
/// keeps the coarser (on the testbed the highest mode, 52 Hz, is hardly excited by the
/// smooth inputs); a later Hessian on the coarser nodes equals the finer quadrature's at the
/// same point to the adoption tolerance.
#[test]
fn the_coarser_hessian_quadrature_gives_the_same_hessian() {
    let p = problem("testbed-task2");
    let knots = 7;
    let x0 = initial_guess(&p, knots, Mode::Free).unwrap();
    let x1: Vec<f64> = x0
        .iter()
        .enumerate()
        .map(|(i, v)| v * (1.0 + 0.01 * (i as f64).sin()))
        .collect();
    let mut coarse = Evaluator::new(&p, knots, Mode::Free, GradientKind::Exact).unwrap();
    let fine_nodes = coarse.hessian_node_count();
    coarse.derivatives_at(&x0, true).unwrap();
    let coarse_nodes = coarse.hessian_node_count();
    assert!(
        coarse_nodes * 2 <= fine_nodes,
        "{coarse_nodes} nodes kept of {fine_nodes}"
    );
    let (_, dc) = coarse.derivatives_at(&x1, true).unwrap();
    // A fresh evaluator's first Hessian is always the finer quadrature's.
    let mut fine = Evaluator::new(&p, knots, Mode::Free, GradientKind::Exact).unwrap();
    let (_, df) = fine.derivatives_at(&x1, true).unwrap();
    let diff = (&dc.hessian - &df.hessian).amax() / df.hessian.amax();
    assert!(diff > 0.0, "the two quadratures are not different nodes");
    assert!(
        diff <= HESSIAN_NODE_TOL,
        "coarse vs fine Hessian: {diff:.2e}"
    );
    assert_eq!(
        dc.gradient, df.gradient,
        "the gradient's nodes are the same"
    );
}
