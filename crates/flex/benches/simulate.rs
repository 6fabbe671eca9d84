//! Simulation speed: the `remspatial` task along the quintic (thesis eq. 4.1), at the task's
//! tolerances (rtol 1e-8, atol 1e-10), with BDF, Adams (fixed point) and Adams–Newton, each with
//! the forward simulation's solver settings (`flex_pmp::simulate::method_options`).
//!
//! Run: `cargo bench -p flex --bench simulate [-- --reps N --task PATH --rtol X --atol X
//! --max-order Q --msbj K --msbp K --cvode-defaults --lu --profile bdf|adams|adams-newton]`.
//! `--lu` solves the Newton systems with SUNDIALS' dense LU instead of the dense inverse.
//! `--cvode-defaults` drops the order cap and the Jacobian / setup frequencies (CVODE's own
//! defaults: order 5 or 12, 51 and 20 steps); `--max-order`, `--msbj`, `--msbp` then override
//! them. Reports the median and fastest wall time of `simulate` (and of `simulate` + `analyse`,
//! what `flex simulate` does), simulated seconds per wall second, CVODE's counters, and the
//! per-call cost of the state equation and of its Jacobians, from which it estimates where the
//! time goes. Results are in docs/performance.md.

use flex_cvode::{Integrator, Method, Stats};
use flex_pmp::input::{JointInput, QuinticInput};
use flex_pmp::problem::Problem;
use flex_pmp::simulate::{analyse, integrator_options, method_options, simulate};
use flex_pmp::task::load_task;
use nalgebra::DMatrix;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

fn minimum(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::INFINITY, f64::min)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Seconds per call of `f`: the fastest of `reps` batches of `calls` calls each (on a shared
/// machine the fastest batch is the best estimate of the uncontended cost).
fn per_call(reps: usize, calls: usize, mut f: impl FnMut()) -> f64 {
    let times: Vec<f64> = (0..reps)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..calls {
                f();
            }
            start.elapsed().as_secs_f64() / calls as f64
        })
        .collect();
    minimum(&times)
}

struct Run {
    method: Method,
    simulate_min_s: f64,
    simulate_s: f64,
    with_analysis_s: f64,
    stats: Stats,
    total_cost: f64,
    energy_check: f64,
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
    // cargo runs benches in the package directory: a relative `--task` that does not exist from
    // there is taken relative to the workspace root.
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let task_path = flag("--task").map_or_else(
        || root.join("tasks/remspatial.toml"),
        |p| {
            let p = PathBuf::from(p);
            if p.exists() {
                p
            } else {
                root.join(p)
            }
        },
    );
    let mut task = load_task(&task_path).unwrap_or_else(|e| panic!("{e}"));
    // `--rtol X`: another relative tolerance than the task's, to see how the step count scales.
    if let Some(r) = flag("--rtol") {
        task.integrator.rtol = r.parse().expect("--rtol X");
    }
    if let Some(a) = flag("--atol") {
        task.integrator.atol = a.parse().expect("--atol X");
    }
    // `--max-order Q`, `--msbj K`, `--msbp K`: CVODE's order cap and Jacobian / setup
    // frequencies for every method that takes them, to sweep the settings.
    let parse_opt = |name: &str| flag(name).map(|s| s.parse::<usize>().expect("integer"));
    let (max_order, msbj, msbp) = (
        parse_opt("--max-order"),
        parse_opt("--msbj"),
        parse_opt("--msbp"),
    );
    let cvode_defaults = args.iter().any(|a| a == "--cvode-defaults");
    // `--lu`: SUNDIALS' dense LU instead of the dense inverse for the Newton systems.
    let dense_lu = args.iter().any(|a| a == "--lu");
    let tune = |o: &mut flex_cvode::Options| {
        if dense_lu {
            o.linear_solver = flex_cvode::LinearSolver::DenseLu;
        }
        if cvode_defaults {
            o.max_order = None;
            o.jac_eval_frequency = None;
            o.lsetup_frequency = None;
        }
        if o.method != Method::Adams {
            o.jac_eval_frequency = msbj.or(o.jac_eval_frequency);
            o.lsetup_frequency = msbp.or(o.lsetup_frequency);
        }
        o.max_order = max_order
            .map(|q| q.min(o.method.max_order()))
            .or(o.max_order);
    };
    let problem = Problem::new(task).expect("problem");
    let input = QuinticInput::new(&problem).expect("quintic");
    let t_end = problem.task.duration;
    let n = problem.model.n_state();
    let samples: Vec<f64> = (0..1001).map(|k| t_end * k as f64 / 1000.0).collect();

    // `--profile bdf|adams|adams-newton`: only repeat the solve (for `perf record`, see
    // docs/performance.md), and print its fastest and median time.
    if let Some(name) = flag("--profile") {
        let method = match name.as_str() {
            "adams" => Method::Adams,
            "adams-newton" => Method::AdamsNewton,
            _ => Method::Bdf,
        };
        let mut options = method_options(&problem, method);
        tune(&mut options);
        let mut integ = Integrator::new(n, options).expect("integrator");
        let mut times: Vec<f64> = (0..reps)
            .map(|_| {
                let start = Instant::now();
                black_box(simulate(&problem, &input, &mut integ).expect("simulate"));
                start.elapsed().as_secs_f64()
            })
            .collect();
        let fastest = minimum(&times);
        println!(
            "{method:?}: fastest {:.3} ms ({:.0}×), median {:.3} ms of {reps}",
            1e3 * fastest,
            t_end / fastest,
            1e3 * median(&mut times)
        );
        return;
    }

    let mut runs = Vec::new();
    for method in [Method::Bdf, Method::Adams, Method::AdamsNewton] {
        let mut options = method_options(&problem, method);
        tune(&mut options);
        let mut integ = Integrator::new(n, options).expect("integrator");
        // One unmeasured run warms caches and the allocator.
        let sol = simulate(&problem, &input, &mut integ).expect("simulate");
        let analysis = analyse(&problem, &sol, &input, &samples).expect("analyse");
        let mut sim_times = Vec::with_capacity(reps);
        let mut full_times = Vec::with_capacity(reps);
        for _ in 0..reps {
            let start = Instant::now();
            let sol = simulate(&problem, &input, &mut integ).expect("simulate");
            sim_times.push(start.elapsed().as_secs_f64());
            black_box(&sol);
            let start = Instant::now();
            let sol = simulate(&problem, &input, &mut integ).expect("simulate");
            let a = analyse(&problem, &sol, &input, &samples).expect("analyse");
            full_times.push(start.elapsed().as_secs_f64());
            black_box(&a);
        }
        runs.push(Run {
            method,
            simulate_min_s: minimum(&sim_times),
            simulate_s: median(&mut sim_times),
            with_analysis_s: median(&mut full_times),
            stats: *sol.stats(),
            total_cost: analysis.costs.total,
            energy_check: analysis.energy_check_max_rel_error,
        });
    }

    // Per-call costs at a mid-motion state (the shoulder at full speed, the beam bent).
    let mut integ = Integrator::new(n, integrator_options(&problem)).expect("integrator");
    let sol = simulate(&problem, &input, &mut integ).expect("simulate");
    let mut x = vec![0.0; n];
    sol.eval(0.5 * t_end, &mut x);
    let m = problem.model.n_rigid();
    let mut u = vec![0.0; m];
    input.accel(0.3 * t_end, &mut u);
    let mut ws = problem.workspace();
    let mut xdot = vec![0.0; n];
    let mut fx = DMatrix::zeros(n, n);
    let mut fu = DMatrix::zeros(n, m);
    let model = &problem.model;
    let rhs_s = per_call(15, 20_000, || {
        model
            .state_derivative(&mut ws, black_box(&x), black_box(&u), &mut xdot)
            .expect("rhs");
        black_box(&xdot);
    });
    // ∂f/∂x alone: what the forward simulation's Newton iteration uses.
    let jac_s = per_call(15, 2_000, || {
        model
            .state_jacobian_x(&mut ws, black_box(&x), black_box(&u), &mut xdot, &mut fx)
            .expect("jac");
        black_box(&fx);
    });
    let jacs_s = per_call(15, 2_000, || {
        model
            .state_jacobians(
                &mut ws,
                black_box(&x),
                black_box(&u),
                &mut xdot,
                &mut fx,
                &mut fu,
            )
            .expect("jac");
        black_box(&fx);
    });
    let mut tau = vec![0.0; m];
    let inv_s = per_call(15, 20_000, || {
        model
            .inverse_dynamics(&mut ws, black_box(&x), black_box(&u), &mut tau)
            .expect("inverse dynamics");
        black_box(&tau);
    });

    println!(
        "task {} (T = {t_end} s, n = {n} states), rtol {:e}, atol {:e}, median of {reps} runs",
        problem.task.name, problem.task.integrator.rtol, problem.task.integrator.atol
    );
    println!();
    println!("| method | simulate, median (ms) | sim s / wall s | simulate, fastest (ms) | sim s / wall s | + analyse, 1001 rows (ms) | sim s / wall s | steps | rhs evals | jac evals | failed steps (error test / nonlinear) | rhs + jac est. (ms, % of fastest) | total cost | energy check |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &runs {
        let est = r.stats.rhs_evals as f64 * rhs_s + r.stats.jac_evals as f64 * jac_s;
        println!(
            "| {:?} | {:.3} | {:.0} | {:.3} | {:.0} | {:.3} | {:.0} | {} | {} | {} | {} / {} | {:.3} ({:.0} %) | {:.9e} | {:.1e} |",
            r.method,
            1e3 * r.simulate_s,
            t_end / r.simulate_s,
            1e3 * r.simulate_min_s,
            t_end / r.simulate_min_s,
            1e3 * r.with_analysis_s,
            t_end / r.with_analysis_s,
            r.stats.steps,
            r.stats.rhs_evals,
            r.stats.jac_evals,
            r.stats.error_test_failures,
            r.stats.nonlinear_failures,
            1e3 * est,
            100.0 * est / r.simulate_min_s,
            r.total_cost,
            r.energy_check
        );
    }
    println!();
    println!(
        "per call: state_derivative {:.3} µs, state_jacobian_x {:.3} µs, state_jacobians {:.3} µs, inverse_dynamics {:.3} µs",
        1e6 * rhs_s,
        1e6 * jac_s,
        1e6 * jacs_s,
        1e6 * inv_s
    );
}
