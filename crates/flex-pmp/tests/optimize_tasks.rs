//! The thesis's qualitative results from full optimisations of the benchmark tasks. They take
//! minutes each (docs/results.md), so they are `#[ignore]`d: run them with
//! `cargo test --release -p flex-pmp --test optimize_tasks -- --ignored`.

use flex_cvode::Integrator;
use flex_pmp::input::{QuinticInput, SplineInput};
use flex_pmp::optimize::{optimize, Mode, OptimizeResult, Settings};
use flex_pmp::problem::{Costs, Problem};
use flex_pmp::simulate::{costs, integrator_options, simulate};
use flex_pmp::spline::SplineBasis;
use flex_pmp::task::load_task;
use std::path::PathBuf;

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
        let free = run(&p, Mode::Free).cost;
        eprintln!("{name}: polynomial {poly:?}\n constrained {line:?}\n optimal {free:?}");
        assert!(
            free.strain < line.strain && line.strain < poly.strain,
            "{name}: strain order"
        );
        assert!(
            free.total < line.total && line.total < poly.total,
            "{name}: total order"
        );
        assert!(
            poly.strain >= 50.0 * free.strain,
            "{name}: strain ratio {}",
            poly.strain / free.strain
        );
    }
}

#[test]
#[ignore]
fn remspatial_rolls_the_elbow_before_slewing() {
    let p = problem("remspatial");
    let poly = polynomial(&p);
    let r = run(&p, Mode::Free);
    assert!(
        poly.strain >= 100.0 * r.cost.strain,
        "strain ratio {}",
        poly.strain / r.cost.strain
    );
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
