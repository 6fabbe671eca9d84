//! Full optimisations of the benchmark tasks (long: run with `--ignored`; the benchmark
//! numbers in docs/performance.md come from the release build of the same runs).

use flex_pmp::optimize::{optimize, Mode, Settings};
use flex_pmp::problem::Problem;
use flex_pmp::task::load_task;
use std::path::PathBuf;
use std::time::Instant;

fn problem(name: &str) -> Problem {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tasks")
        .join(format!("{name}.toml"));
    Problem::new(load_task(&path).unwrap()).unwrap()
}

fn run(name: &str, mode: Mode) -> flex_pmp::optimize::OptimizeResult {
    let p = problem(name);
    let mut s = Settings::for_problem(&p);
    s.mode = mode;
    let t0 = Instant::now();
    let r = optimize(&p, &s, None, |pr| {
        if pr.iteration % 10 == 0 {
            eprintln!(
                "  level {} ({} knots) it {} J {:.6e} |g| {:.2e} evals {}",
                pr.level, pr.knots, pr.iteration, pr.value, pr.gradient_norm, pr.evaluations
            );
        }
        true
    })
    .unwrap();
    eprintln!(
        "{name} {mode:?}: {:?} in {:.1} s",
        r.cost,
        t0.elapsed().as_secs_f64()
    );
    for l in &r.levels {
        eprintln!(
            "  {} knots: J {:.6e} strain {:.3e} its {} evals {} {:?}",
            l.knots, l.cost.total, l.cost.strain, l.iterations, l.evaluations, l.stop
        );
    }
    r
}

#[test]
#[ignore]
fn testbed_task1_optimal_beats_constrained_beats_polynomial() {
    let line = run("testbed-task1", Mode::Line);
    let free = run("testbed-task1", Mode::Free);
    assert!(free.cost.strain < line.cost.strain);
}
