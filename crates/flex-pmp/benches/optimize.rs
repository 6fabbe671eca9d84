//! Optimisation speed (target: each task under 10 s on one core): a full `optimize` of each benchmark task — default settings
//! (refinement 15 → 31 → … → N knots, dense BFGS, polynomial start) — with the exact and with
//! the thesis gradient: wall time, iterations, forward solves, gradients and the costs, and the
//! same per refinement level. One core, sequential.
//!
//! Run: `cargo bench -p flex-pmp --bench optimize [-- --task PATH ... --gradient exact|thesis
//! --knots N --max-iters K --no-precondition --trace --coarse-max-iters K --coarse-tol T
//! --tol T --refine-ratio R --transfer-hessian]`. Without `--task` it runs remspatial (N = 500) and testbed tasks 1
//! and 2 (N = 400). Results are in docs/performance.md.

use flex_pmp::optimize::{optimize, GradientKind, Settings};
use flex_pmp::problem::Problem;
use flex_pmp::task::load_task;
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let values = |name: &str| -> Vec<String> {
        args.windows(2)
            .filter(|w| w[0] == name)
            .map(|w| w[1].clone())
            .collect()
    };
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    // cargo runs benches in the package directory: resolve a relative task path against the
    // workspace root when it does not exist from there.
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
    let mut gradients: Vec<GradientKind> = values("--gradient")
        .iter()
        .map(|g| match g.as_str() {
            "thesis" => GradientKind::Thesis,
            _ => GradientKind::Exact,
        })
        .collect();
    if gradients.is_empty() {
        gradients = vec![GradientKind::Exact, GradientKind::Thesis];
    }
    let knots: Option<usize> = values("--knots")
        .first()
        .map(|s| s.parse().expect("--knots N"));
    let max_iters: Option<usize> = values("--max-iters")
        .first()
        .map(|s| s.parse().expect("--max-iters K"));

    println!("| task | gradient | knots | wall (s) | iterations | forward solves | J total | strain | converged | levels: knots (iterations, stop) |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for path in &tasks {
        let task = load_task(path).unwrap_or_else(|e| panic!("{e}"));
        let problem = Problem::new(task).expect("problem");
        for &gradient in &gradients {
            let mut s = Settings::for_problem(&problem);
            s.gradient = gradient;
            if let Some(k) = knots {
                s.knots = k;
            }
            s.bfgs.precondition = !args.iter().any(|a| a == "--no-precondition");
            s.transfer_hessian = args.iter().any(|a| a == "--transfer-hessian");
            if let Some(k) = max_iters {
                s.bfgs.max_iters = k;
                s.coarse_max_iters = k;
            }
            let start = Instant::now();
            if let Some(v) = values("--coarse-max-iters").first() {
                s.coarse_max_iters = v.parse().expect("--coarse-max-iters K");
            }
            if let Some(v) = values("--coarse-tol").first() {
                s.coarse_tol = Some(v.parse().expect("--coarse-tol T"));
            }
            if let Some(v) = values("--refine-ratio").first() {
                s.refine_ratio = v.parse().expect("--refine-ratio R");
            }
            if let Some(v) = values("--coarse-window").first() {
                s.coarse_tol_window = Some(v.parse().expect("--coarse-window W"));
            }
            if let Some(v) = values("--coarse-knots").first() {
                s.coarse_knots = v.parse().expect("--coarse-knots K");
            }
            if args.iter().any(|a| a == "--no-refine") {
                s.refine = false;
            }
            if let Some(v) = values("--tol").first() {
                s.bfgs.tol = v.parse().expect("--tol T");
            }
            let trace = args.iter().any(|a| a == "--trace");
            let r = optimize(&problem, &s, None, |p| {
                if trace && p.iteration % 10 == 0 {
                    eprintln!(
                        "  level {} iteration {} evaluations {} J {:.4e}",
                        p.level, p.iteration, p.evaluations, p.value
                    );
                }
                true
            })
            .expect("optimize");
            let wall = start.elapsed().as_secs_f64();
            let levels: Vec<String> = r
                .levels
                .iter()
                .map(|l| format!("{} ({}, {:?})", l.knots, l.iterations, l.stop))
                .collect();
            println!(
                "| {} | {:?} | {} | {:.1} | {} | {} | {:.4e} | {:.3e} | {} | {} |",
                problem.task.name,
                gradient,
                r.knots,
                wall,
                r.iterations,
                r.evaluations,
                r.cost.total,
                r.cost.strain,
                r.converged,
                levels.join(", ")
            );
        }
    }
}
