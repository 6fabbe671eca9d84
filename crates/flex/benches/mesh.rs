//! Cost against the mesh: testbed-task1 with its beam meshed with 1 element (the benchmark
//! model) and with finer meshes reduced to a few modes, simulated along the quintic (as `flex
//! simulate` does: the integration and the analysis at 1001 rows) and optimised (as `flex
//! optimize` does by default for this task: the polynomial start, refinement 15 → 31 → … → the
//! task's 400 knots, the task's own settings). Reports the median, fastest and slowest wall
//! time of each, the integrator's steps, the first natural frequency and the costs, so that the
//! reduced fine meshes can be compared with the 1-element model (docs/performance.md, "Fine
//! meshes").
//!
//! Run: `cargo bench -p flex --bench mesh [-- --meshes 1,8:2,16:2 --reps N --repeats K
//! --no-optimize]`; a mesh is `ELEMENTS` (all finite-element coordinates) or `ELEMENTS:MODES`.

use flex_cvode::Integrator;
use flex_multibody::desc::LinkDesc;
use flex_multibody::GravityStiffness;
use flex_pmp::input::QuinticInput;
use flex_pmp::optimize::{initial_guess, optimize, Mode, Settings, Start};
use flex_pmp::problem::Problem;
use flex_pmp::simulate::{analyse, integrator_options, simulate};
use flex_pmp::task::load_task;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

/// (median, fastest, slowest) of `v`.
fn spread(v: &mut [f64]) -> (f64, f64, f64) {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    (median, v[0], v[n - 1])
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let reps: usize = flag("--reps").map_or(10, |s| s.parse().expect("--reps N"));
    let repeats: usize = flag("--repeats").map_or(3, |s| s.parse().expect("--repeats K"));
    let run_optimize = !args.iter().any(|a| a == "--no-optimize");
    let meshes: Vec<(usize, Option<usize>)> = flag("--meshes")
        .unwrap_or_else(|| "1,8:2,16:2".to_owned())
        .split(',')
        .map(|m| match m.split_once(':') {
            Some((e, k)) => (
                e.parse().expect("elements"),
                Some(k.parse().expect("modes")),
            ),
            None => (m.parse().expect("elements"), None),
        })
        .collect();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let base = load_task(&root.join("tasks/testbed-task1.toml")).unwrap_or_else(|e| panic!("{e}"));

    println!("testbed-task1, simulate (+ analyse, 1001 rows) median of {reps}, optimize of {repeats} repeats");
    println!();
    println!("| mesh | coordinates | f1 (Hz) | f_max (Hz) | steps | simulate median (ms) | fastest | slowest | polynomial Strain | optimize median (s) | fastest | slowest | iterations | optimal J |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (elements, modes) in meshes {
        let mut task = base.clone();
        for j in &mut task.model.joints {
            if let LinkDesc::Flexible(f) = &mut j.link {
                f.elements = elements;
                f.modes = modes;
            }
        }
        let problem = Problem::new(task).expect("problem");
        let mut ws = problem.workspace();
        let freq = problem
            .model
            .natural_modes(&mut ws, &problem.task.start, GravityStiffness::Include)
            .expect("modes")
            .frequencies_hz;
        let input = QuinticInput::new(&problem).expect("quintic");
        let t_end = problem.task.duration;
        let samples: Vec<f64> = (0..1001).map(|k| t_end * k as f64 / 1000.0).collect();
        let mut integ =
            Integrator::new(problem.model.n_state(), integrator_options(&problem)).expect("cvode");
        // One unmeasured run warms caches and the allocator.
        let sol = simulate(&problem, &input, &mut integ).expect("simulate");
        let strain = analyse(&problem, &sol, &input, &samples)
            .expect("analyse")
            .costs
            .strain;
        let steps = sol.stats().steps;
        let mut sim: Vec<f64> = (0..reps)
            .map(|_| {
                let t0 = Instant::now();
                let sol = simulate(&problem, &input, &mut integ).expect("simulate");
                black_box(analyse(&problem, &sol, &input, &samples).expect("analyse"));
                t0.elapsed().as_secs_f64()
            })
            .collect();
        let (sm, sf, ss) = spread(&mut sim);
        let mesh = match modes {
            Some(k) => format!("{elements} elements, {k} modes"),
            None => format!("{elements} elements"),
        };
        let opt = if run_optimize {
            let s = Settings::for_problem(&problem);
            let mut walls = Vec::new();
            let mut last = (0, 0.0);
            for _ in 0..repeats {
                let t0 = Instant::now();
                let knots = s.levels()[0];
                let values = initial_guess(&problem, knots, Mode::Free).expect("initial guess");
                let res = optimize(&problem, &s, Some(Start { knots, values }), |_| true)
                    .expect("optimize");
                walls.push(t0.elapsed().as_secs_f64());
                last = (res.iterations, res.cost.total);
            }
            let (om, of, os) = spread(&mut walls);
            format!("{om:.2} | {of:.2} | {os:.2} | {} | {:.4e}", last.0, last.1)
        } else {
            "– | – | – | – | –".to_owned()
        };
        println!(
            "| {mesh} | {} | {:.6} | {:.1} | {steps} | {:.2} | {:.2} | {:.2} | {strain:.6e} | {opt} |",
            problem.model.n_elastic(),
            freq[0],
            freq.last().copied().unwrap_or(0.0),
            1e3 * sm,
            1e3 * sf,
            1e3 * ss
        );
    }
}
