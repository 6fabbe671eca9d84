//! Optimisation speed and reproducibility as `flex optimize TASK` runs it by default: the
//! family of starts screened on the first level, trust-region Newton with the exact Hessian on
//! the levels up to 256 unknowns, BFGS on the task's knots — the same
//! [`flex_pmp::driver::Driver`] the command runs. The wall time excludes loading the task and
//! writing files.
//!
//! Where J's minima lie depends on the task to round-off, so each task is run `--repeats K`
//! times (default 5), repeat r > 0 with every moving joint's goal angle multiplied by
//! 1 + ε·ξ (ε = `--jitter`, default 1e-12; ξ ∈ [−1, 1] from a fixed Weyl sequence): a
//! round-off-sized change of the task, whose spread of J is the honest uncertainty of a run.
//!
//! Run: `cargo bench -p flex --bench optimize_default [-- --task PATH ... --repeats K --jitter
//! EPS --threads T --method newton|bfgs --init family|auto|polynomial|coupling-map]`; without
//! `--task`: testbed-task1, testbed-task2, remspatial. `--threads 1` measures one core.
//! Results are in docs/performance.md.

use flex_pmp::driver::Driver;
use flex_pmp::optimize::{Method, Settings};
use flex_pmp::problem::Problem;
use flex_pmp::starts::{apply_choice, StartChoice};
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
    let mut tasks: Vec<PathBuf> = values("--task")
        .into_iter()
        .map(PathBuf::from)
        .map(|p| if p.exists() { p } else { root.join(p) })
        .collect();
    if tasks.is_empty() {
        tasks = ["testbed-task1", "testbed-task2", "remspatial"]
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
    let threads: Option<usize> = values("--threads")
        .first()
        .map(|v| v.parse().expect("--threads T"));
    let init = values("--init").first().map_or(StartChoice::Family, |v| {
        StartChoice::parse(v).expect("--init family|auto|polynomial|coupling-map")
    });
    let bfgs = values("--method").first().is_some_and(|m| m == "bfgs");

    println!("| task | repeat | wall (s) | iterations | forward solves | J total | strain | chosen start | converged |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut summary = Vec::new();
    for path in &tasks {
        let task = load_task(path).unwrap_or_else(|e| panic!("{e}"));
        let mut walls = Vec::new();
        let mut costs = Vec::new();
        for r in 0..repeats {
            let mut t = task.clone();
            // A fixed, deterministic sequence in [−1, 1] (Weyl sequence of the golden ratio);
            // repeat 0 is the task itself.
            if r > 0 {
                for j in t.moving_joints() {
                    let xi =
                        2.0 * ((j as f64 + 1.0) * (r as f64) * 0.618_033_988_749_895).fract() - 1.0;
                    t.goal[j] *= 1.0 + jitter * xi;
                }
            }
            let problem = Problem::new(t).expect("problem");
            let t0 = Instant::now();
            let mut s = Settings::for_problem(&problem);
            if bfgs {
                s.method = Method::Bfgs;
            }
            s.threads = threads;
            let start = apply_choice(&problem, &mut s, init).expect("start");
            let run = Driver::new(&problem, s, start).run().expect("optimize");
            let res = run.result;
            let wall = t0.elapsed().as_secs_f64();
            walls.push(wall);
            costs.push(res.cost.total);
            let chosen = res
                .starts
                .get(res.chosen_start)
                .map_or("given".to_string(), |s| s.kind.label());
            println!(
                "| {} | {r} | {wall:.1} | {} | {} | {:.5e} | {:.3e} | {chosen} | {} |",
                problem.task.name,
                res.iterations,
                res.evaluations,
                res.cost.total,
                res.cost.strain,
                res.converged
            );
        }
        walls.sort_by(|a, b| a.total_cmp(b));
        costs.sort_by(|a, b| a.total_cmp(b));
        summary.push((task.name.clone(), walls, costs));
    }
    println!();
    println!("| task | median wall (s) | fastest | slowest | J lowest | J highest | spread |");
    println!("|---|---|---|---|---|---|---|");
    for (name, w, c) in summary {
        println!(
            "| {name} | {:.1} | {:.1} | {:.1} | {:.5e} | {:.5e} | {:.2} % |",
            w[w.len() / 2],
            w[0],
            w[w.len() - 1],
            c[0],
            c[c.len() - 1],
            100.0 * (c[c.len() - 1] / c[0] - 1.0)
        );
    }
}
