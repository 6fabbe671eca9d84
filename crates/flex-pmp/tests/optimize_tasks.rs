//! The thesis's qualitative results from full optimisations of the benchmark tasks, and the
//! optimum the default pipeline must reach: within 2 % of the best J known for the same
//! objective. They take a minute or more each (docs/results.md), so they are `#[ignore]`d: run
//! them with `cargo test --release -p flex-pmp --test optimize_tasks -- --ignored`.

use flex_cvode::Integrator;
use flex_pmp::input::{QuinticInput, SplineInput};
use flex_pmp::optimize::{optimize, LevelStop, Mode, OptimizeResult, Settings};
use flex_pmp::problem::{Costs, Problem};
use flex_pmp::simulate::{costs, integrator_options, simulate};
use flex_pmp::spline::SplineBasis;
use flex_pmp::task::load_task;
use std::path::PathBuf;

/// The best J known for each task's objective (same model, same clamped-spline inputs on the
/// task's knots): optima of an independent direct-collocation NLP solved by IPOPT with the
/// exact Hessian, whose knot values re-simulated by `flex simulate` (CVODE at rtol 1e-11) give
/// these values (docs/results.md).
const BEST_KNOWN: [(&str, f64); 3] = [
    ("testbed-task1", 2.75064e-7),
    ("testbed-task2", 1.13576e-7),
    ("remspatial", 1.89880e-7),
];

/// The default pipeline's J may exceed the best known by this factor (2 %, the optimiser's
/// accuracy target, docs/results.md).
const WITHIN: f64 = 1.02;

fn best_known(name: &str) -> f64 {
    BEST_KNOWN.iter().find(|(n, _)| *n == name).unwrap().1
}

/// Whether the default run of each task ends `converged`: on the exact Hessian's first-order
/// test everywhere since the last level ends with exact Newton steps (before them, testbed task
/// 1's BFGS level stopped on a failed line search, reported as not converged).
const CONVERGES: [(&str, bool); 3] = [
    ("testbed-task1", true),
    ("testbed-task2", true),
    ("remspatial", true),
];

/// The optimum of the default pipeline: within [`WITHIN`] of the best known J, and converged
/// on a first-order test where [`CONVERGES`] says so.
fn check_optimum(name: &str, r: &OptimizeResult) {
    let best = best_known(name);
    eprintln!(
        "{name}: J {:.6e} = {:.4} x best known; converged {} ({:?}); |grad J| {:.3e}; {} iterations",
        r.cost.total,
        r.cost.total / best,
        r.converged,
        r.stop,
        r.gradient_norm,
        r.iterations
    );
    let converges = CONVERGES.iter().find(|(n, _)| *n == name).unwrap().1;
    assert!(
        r.converged || (!converges && r.stop == LevelStop::LineSearchFailed),
        "{name}: stopped on {:?}",
        r.stop
    );
    assert!(r.cost.total.is_finite() && r.gradient_norm.is_finite());
    assert!(
        r.cost.total <= WITHIN * best,
        "{name}: J {:.6e} is {:.3} x the best known {best:.6e}",
        r.cost.total,
        r.cost.total / best
    );
}

fn problem(name: &str) -> Problem {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tasks")
        .join(format!("{name}.toml"));
    Problem::new(load_task(&path).unwrap()).unwrap()
}

fn polynomial(p: &Problem) -> Costs {
    let input = QuinticInput::new(p).unwrap();
    let mut integ = Integrator::new(p.model.n_state(), integrator_options(p)).unwrap();
    let sol = simulate(p, &input, &mut integ).unwrap();
    costs(p, &sol, &input)
}

fn run(p: &Problem, mode: Mode) -> OptimizeResult {
    let mut s = Settings::for_problem(p);
    s.mode = mode;
    optimize(p, &s, None, |_| true).unwrap()
}

#[test]
#[ignore]
fn testbed_optimal_beats_constrained_beats_polynomial() {
    for name in ["testbed-task1", "testbed-task2"] {
        let p = problem(name);
        let poly = polynomial(&p);
        let line = run(&p, Mode::Line).cost;
        let r = run(&p, Mode::Free);
        check_optimum(name, &r);
        let free = r.cost;
        eprintln!("{name}: polynomial {poly:?}\n constrained {line:?}\n optimal {free:?}");
        assert!(
            free.strain < line.strain && line.strain < poly.strain,
            "{name}: strain order"
        );
        assert!(
            free.total < line.total && line.total < poly.total,
            "{name}: total order"
        );
    }
}

#[test]
#[ignore]
fn remspatial_rolls_the_elbow_before_slewing() {
    let p = problem("remspatial");
    let poly = polynomial(&p);
    let r = run(&p, Mode::Free);
    check_optimum("remspatial", &r);
    assert!(r.cost.strain < poly.strain && r.cost.total < poly.total);
    let basis = SplineBasis::new(p.task.duration, r.knots).unwrap();
    let input = SplineInput::new(&p, basis, &r.values).unwrap();
    let mut integ = Integrator::new(p.model.n_state(), integrator_options(&p)).unwrap();
    let sol = simulate(&p, &input, &mut integ).unwrap();
    let mut x = vec![0.0; p.model.n_state()];
    let (q1_0, q1_t) = (p.task.start[0], p.task.goal[0]);
    let mut rolled = false;
    for k in 0..=1000 {
        sol.eval(p.task.duration * k as f64 / 1000.0, &mut x);
        rolled |= x[1].abs() >= 80f64.to_radians();
        if (x[0] - q1_0) / (q1_t - q1_0) >= 0.2 {
            break;
        }
    }
    assert!(
        rolled,
        "the elbow did not reach 80° before the shoulder covered 20 % of its travel"
    );
}
