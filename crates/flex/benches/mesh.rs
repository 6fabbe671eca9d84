//! Cost against the mesh: testbed-task1 with its beam meshed with 1 element (the benchmark
//! model) and with finer meshes reduced to a few modes, simulated along the quintic (as `flex
//! simulate` does: the integration and the analysis at 1001 rows) and optimised (as `flex
//! optimize` does by default for this task: the polynomial start, refinement 15 → 31 → … → the
//! task's 400 knots, the task's own settings). Reports the median, fastest and slowest wall
//! time of each (the meshes take turns, run by run, so that a shared machine's load falls on all
//! alike), the integrator's steps, the first natural frequency and the costs, so that the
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

    struct Case {
        mesh: String,
        problem: Problem,
        f1: f64,
        f_max: f64,
        steps: usize,
        strain: f64,
        sim: Vec<f64>,
        opt: Vec<f64>,
        iterations: usize,
        optimum: f64,
    }
    let mut cases: Vec<Case> = meshes
        .iter()
        .map(|&(elements, modes)| {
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
            Case {
                mesh: match modes {
                    Some(k) => format!("{elements} elements, {k} modes"),
                    None => format!("{elements} elements"),
                },
                f1: freq[0],
                f_max: freq.last().copied().unwrap_or(0.0),
                problem,
                steps: 0,
                strain: 0.0,
                sim: Vec::new(),
                opt: Vec::new(),
                iterations: 0,
                optimum: 0.0,
            }
        })
        .collect();
    // The meshes take turns, repetition by repetition, so that the machine's load (shared, and
    // noisy) falls on all of them alike.
    let samples = |p: &Problem| -> Vec<f64> {
        let t_end = p.task.duration;
        (0..1001).map(|k| t_end * k as f64 / 1000.0).collect()
    };
    for c in &mut cases {
        // One unmeasured run warms caches and the allocator, and gives the counters.
        let p = &c.problem;
        let input = QuinticInput::new(p).expect("quintic");
        let mut integ = Integrator::new(p.model.n_state(), integrator_options(p)).expect("cvode");
        let sol = simulate(p, &input, &mut integ).expect("simulate");
        c.steps = sol.stats().steps;
        c.strain = analyse(p, &sol, &input, &samples(p))
            .expect("analyse")
            .costs
            .strain;
    }
    for _ in 0..reps {
        for c in &mut cases {
            let p = &c.problem;
            let input = QuinticInput::new(p).expect("quintic");
            let t0 = Instant::now();
            let mut integ =
                Integrator::new(p.model.n_state(), integrator_options(p)).expect("cvode");
            let sol = simulate(p, &input, &mut integ).expect("simulate");
            black_box(analyse(p, &sol, &input, &samples(p)).expect("analyse"));
            c.sim.push(t0.elapsed().as_secs_f64());
        }
    }
    if run_optimize {
        for _ in 0..repeats {
            for c in &mut cases {
                let p = &c.problem;
                let s = Settings::for_problem(p);
                let t0 = Instant::now();
                let knots = s.levels()[0];
                let values = initial_guess(p, knots, Mode::Free).expect("initial guess");
                let res =
                    optimize(p, &s, Some(Start { knots, values }), |_| true).expect("optimize");
                c.opt.push(t0.elapsed().as_secs_f64());
                c.iterations = res.iterations;
                c.optimum = res.cost.total;
            }
        }
    }

    println!(
        "testbed-task1: simulate + analyse (1001 rows), {reps} runs; optimize, {repeats} runs; the meshes interleaved"
    );
    println!();
    println!("| mesh | coordinates | f1 (Hz) | f_max (Hz) | steps | simulate median (ms) | fastest | slowest | polynomial Strain | optimize median (s) | fastest | slowest | iterations | optimal J |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for c in &mut cases {
        let (sm, sf, ss) = spread(&mut c.sim);
        let opt = if c.opt.is_empty() {
            "– | – | – | – | –".to_owned()
        } else {
            let (om, of, os) = spread(&mut c.opt);
            format!(
                "{om:.2} | {of:.2} | {os:.2} | {} | {:.4e}",
                c.iterations, c.optimum
            )
        };
        println!(
            "| {} | {} | {:.6} | {:.1} | {} | {:.2} | {:.2} | {:.2} | {:.6e} | {opt} |",
            c.mesh,
            c.problem.model.n_elastic(),
            c.f1,
            c.f_max,
            c.steps,
            1e3 * sm,
            1e3 * sf,
            1e3 * ss,
            c.strain
        );
    }
}
