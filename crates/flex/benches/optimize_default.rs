//! Optimisation speed as `flex optimize TASK` runs it by default (the target: each
//! benchmark task under 10 s on one core): the start `--init auto` picks (the Coupling Map's
//! least-coupling path for a task mirror-symmetric in a joint, else the quintic), refinement
//! 15 → 31 → … → N knots, the preconditioned dense BFGS, the exact gradient. The wall time
//! includes choosing and computing the start; it excludes loading the task and writing files.
//!
//! The BFGS path of these nonconvex problems depends on round-off: a change of the code that
//! only reorders floating-point sums moves the iteration count of the same task by tens of
//! per cent. So each task is run `--repeats K` times (default 5), repeat r > 0 with every
//! initial knot value multiplied by 1 + ε·ξ (ε = `--jitter`, default 1e-12; ξ ∈ [−1, 1] from a
//! fixed sequence): a round-off-sized change whose spread is the honest uncertainty of one run.
//!
//! Run: `cargo bench -p flex --bench optimize_default [-- --task PATH ... --repeats K
//! --jitter EPS --coarse-tol T --coarse-window W --tol T --window W]`; without `--task`:
//! remspatial, testbed-task1, testbed-task2. `--coarse-tol` and `--coarse-window` set the coarse
//! levels' function tolerance and its window (`flex_pmp::optimize::Settings`), `--tol` and
//! `--window` the last level's. Results are in
//! docs/performance.md.

use flex_pmp::optimize::{
    initial_guess, optimize, polynomial_start_on_plateau, Mode, Settings, Start,
};
use flex_pmp::problem::Problem;
use flex_pmp::spline::SplineBasis;
use flex_pmp::task::load_task;
use std::path::PathBuf;
use std::time::Instant;

/// The start `flex optimize --init auto` uses (crates/flex/src/commands/optimize.rs), and its
/// name.
fn auto_start(problem: &Problem, s: &Settings) -> (Start, &'static str) {
    let knots = s.levels()[0];
    let symmetric = problem.moving.len() >= 2
        && polynomial_start_on_plateau(problem, Mode::Free, knots).expect("symmetry test");
    if symmetric {
        let task = &problem.task;
        let basis = SplineBasis::new(task.duration, knots).expect("basis");
        let values = flex_coupling::least_coupling_start(
            &problem.model,
            &task.start,
            &task.goal,
            &problem.moving,
            task.duration,
            &basis.interior_knot_times(),
        )
        .expect("coupling-map start");
        (Start { knots, values }, "coupling-map")
    } else {
        let values = initial_guess(problem, knots, Mode::Free).expect("initial guess");
        (Start { knots, values }, "polynomial")
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let values = |name: &str| -> Vec<String> {
        args.windows(2)
            .filter(|w| w[0] == name)
            .map(|w| w[1].clone())
            .collect()
    };
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut tasks: Vec<PathBuf> = values("--task")
        .into_iter()
        .map(PathBuf::from)
        .map(|p| if p.exists() { p } else { root.join(p) })
        .collect();
    if tasks.is_empty() {
        tasks = ["remspatial", "testbed-task1", "testbed-task2"]
            .iter()
            .map(|t| root.join(format!("tasks/{t}.toml")))
            .collect();
    }
    let repeats: usize = values("--repeats")
        .first()
        .map_or(5, |v| v.parse().expect("--repeats K"));
    let jitter: f64 = values("--jitter")
        .first()
        .map_or(1e-12, |v| v.parse().expect("--jitter EPS"));

    println!("| task | init | repeat | wall (s) | iterations | forward solves | J total | strain | converged |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut summary = Vec::new();
    for path in &tasks {
        let problem =
            Problem::new(load_task(path).unwrap_or_else(|e| panic!("{e}"))).expect("problem");
        let mut s = Settings::for_problem(&problem);
        if let Some(v) = values("--coarse-tol").first() {
            s.coarse_tol = Some(v.parse().expect("--coarse-tol T"));
        }
        if let Some(v) = values("--coarse-window").first() {
            s.coarse_tol_window = Some(v.parse().expect("--coarse-window W"));
        }
        if let Some(v) = values("--tol").first() {
            s.bfgs.tol = v.parse().expect("--tol T");
        }
        if let Some(v) = values("--window").first() {
            s.bfgs.tol_window = v.parse().expect("--window W");
        }
        let mut walls = Vec::new();
        for r in 0..repeats {
            let t0 = Instant::now();
            let (mut start, init) = auto_start(&problem, &s);
            // A fixed, deterministic sequence in [−1, 1] (Weyl sequence of the golden ratio);
            // repeat 0 is the unperturbed start.
            for (k, v) in start.values.iter_mut().enumerate().filter(|_| r > 0) {
                let xi =
                    2.0 * ((k as f64 + 1.0) * (r as f64) * 0.618_033_988_749_895).fract() - 1.0;
                *v *= 1.0 + jitter * xi;
            }
            let res = optimize(&problem, &s, Some(start), |_| true).expect("optimize");
            let wall = t0.elapsed().as_secs_f64();
            walls.push(wall);
            println!(
                "| {} | {init} | {r} | {wall:.1} | {} | {} | {:.4e} | {:.3e} | {} |",
                problem.task.name,
                res.iterations,
                res.evaluations,
                res.cost.total,
                res.cost.strain,
                res.converged
            );
        }
        walls.sort_by(|a, b| a.total_cmp(b));
        summary.push((problem.task.name.clone(), walls));
    }
    println!();
    println!("| task | median wall (s) | fastest | slowest |");
    println!("|---|---|---|---|");
    for (name, w) in summary {
        println!(
            "| {name} | {:.1} | {:.1} | {:.1} |",
            w[w.len() / 2],
            w[0],
            w[w.len() - 1]
        );
    }
}
