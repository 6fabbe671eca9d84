//! `flex optimize TASK --out DIR [...]`: minimum-vibration trajectories by the PMP optimiser
//! (thesis ch. 3), with progress on stderr, atomic checkpoints, `--resume`, result files and the
//! figures of thesis §3.4.

use crate::commands::SetArgs;
use crate::error::{CliError, CliResult};
use crate::output::{ensure_dir, write_json, write_knots, WriteTable};
use crate::plot::trajectory::draw_figures;
use crate::trajectory_out::{compute, failed, trajectory_table, Computed};
use flex_multibody::file::overrides::Override;
use flex_pmp::bfgs;
use flex_pmp::input::{LineInput, SplineInput};
use flex_pmp::optimize::{
    optimize, polynomial_start_on_plateau, GradientKind, Mode, OptimizeResult, Settings, Start,
};
use flex_pmp::problem::Problem;
use flex_pmp::spline::SplineBasis;
use flex_pmp::task::load_task_with;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// The options of `flex optimize`.
#[derive(clap::Args, Clone)]
pub struct Args {
    /// Task file (TOML).
    pub task: PathBuf,
    /// Output directory (created if needed).
    #[arg(long)]
    pub out: PathBuf,
    /// Interior knots of the final solution (default: the task's `knots`).
    #[arg(long)]
    pub knots: Option<usize>,
    /// Optimise only the speed along the straight joint-space line (thesis §4.3.2).
    #[arg(long)]
    pub constrained: bool,
    /// `exact` (∫ ∂H/∂u φ_k dt) or `thesis` (Δt ∂H/∂u(t_k), eq. 3.24).
    #[arg(long, default_value = "exact", value_parser = ["exact", "thesis"])]
    pub gradient: String,
    /// Iteration limit of each knot level (MAXITERS).
    #[arg(long, default_value_t = 300)]
    pub max_iters: usize,
    /// Stop the last level when J falls by less than this fraction per iteration, on average
    /// over the last `--tol-window` iterations (the default: 0.1 % over 50).
    #[arg(long, default_value_t = flex_pmp::optimize::FINAL_TOL)]
    pub tol: f64,
    /// Iterations over which `--tol` measures the decrease.
    #[arg(long, default_value_t = flex_pmp::optimize::FINAL_TOL_WINDOW)]
    pub tol_window: usize,
    /// Stop a level when ‖∇J‖ falls below this fraction of its first value.
    #[arg(long, default_value_t = 1e-6)]
    pub gtol: f64,
    /// Use L-BFGS with this many correction pairs instead of dense BFGS.
    #[arg(long)]
    pub lbfgs: Option<usize>,
    /// Start BFGS from a scaled identity instead of the exact curvature of the final joint
    /// state (docs/method.md, "Preconditioning").
    #[arg(long)]
    pub no_precondition: bool,
    /// Start each refinement level's BFGS from the previous level's inverse Hessian, prolonged:
    /// lower optima for more forward solves (docs/performance.md).
    #[arg(long)]
    pub transfer_hessian: bool,
    /// Solve at the final knot count only (no coarse-to-fine refinement).
    #[arg(long)]
    pub no_refine: bool,
    /// Continue from the checkpoint in this directory (written by an earlier run).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Initial guess: `polynomial` (the quintic's accelerations, the symmetry broken by a small
    /// elbow perturbation), `coupling-map` (the least-coupling path of the first two moving
    /// joints' Coupling Map, with the quintic's speed along it, at rest at its corners), or
    /// `auto`: the Coupling Map for a symmetric task (a moving joint ends where it starts, so
    /// the straight line is a stationary point of J) with two or more moving joints in free
    /// mode, the polynomial otherwise.
    #[arg(long, default_value = "auto", value_parser = ["auto", "polynomial", "coupling-map"])]
    pub init: String,
    #[command(flatten)]
    pub overrides: SetArgs,
}

/// What the checkpoint holds: enough to restart the optimisation where it was.
#[derive(serde::Serialize, serde::Deserialize)]
struct Checkpoint {
    task: String,
    mode: Mode,
    gradient: GradientKind,
    final_knots: usize,
    knots: usize,
    values: Vec<f64>,
    total_iterations: usize,
    value: f64,
}

const CHECKPOINT: &str = "checkpoint.json";
/// Iterations between checkpoints.
const CHECKPOINT_EVERY: usize = 5;

fn input_error(msg: String) -> CliError {
    CliError::Input(msg)
}

/// Validates the options and builds the optimiser settings.
fn settings(args: &Args, problem: &Problem) -> CliResult<Settings> {
    if args.knots == Some(0) {
        return Err(input_error("--knots: need at least 1 interior knot".into()));
    }
    if args.tol_window == 0 {
        return Err(input_error(
            "--tol-window: need at least 1 iteration".into(),
        ));
    }
    for (name, v) in [("--tol", args.tol), ("--gtol", args.gtol)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(input_error(format!(
                "{name}: must be a finite number ≥ 0, got {v}"
            )));
        }
    }
    if args.max_iters == 0 {
        return Err(input_error("--max-iters: must be at least 1".into()));
    }
    if args.lbfgs == Some(0) {
        return Err(input_error(
            "--lbfgs: needs at least 1 correction pair".into(),
        ));
    }
    let mut s = Settings::for_problem(problem);
    s.mode = if args.constrained {
        Mode::Line
    } else {
        Mode::Free
    };
    s.gradient = if args.gradient == "thesis" {
        GradientKind::Thesis
    } else {
        GradientKind::Exact
    };
    s.bfgs = bfgs::Settings {
        max_iters: args.max_iters,
        tol: args.tol,
        tol_window: args.tol_window,
        gtol: args.gtol,
        memory: args.lbfgs,
        precondition: !args.no_precondition,
        ..bfgs::Settings::default()
    };
    s.refine = !args.no_refine;
    s.transfer_hessian = args.transfer_hessian;
    s.coarse_max_iters = args.max_iters;
    // `--max-iters` also bounds the trust-region Newton levels (never raising their own limit).
    s.newton.max_iters = s.newton.max_iters.min(args.max_iters);
    Ok(s)
}

/// Loads the task with its `--set` overrides, applying `--knots`, and checks that the line
/// mode has a line to follow.
pub fn load_problem(
    task: &Path,
    set: &[Override],
    knots: Option<usize>,
    constrained: bool,
) -> CliResult<Problem> {
    let mut task = load_task_with(task, set)?;
    if let Some(n) = knots {
        task.knots = n;
    }
    if constrained && task.moving_joints().is_empty() {
        return Err(input_error(format!(
            "{}: no joint moves",
            task.path.display()
        )));
    }
    let problem = Problem::new(task.clone()).map_err(|e| failed(&task.path, e))?;
    if let Some(w) = flex_pmp::simulate::integration_warning(&problem) {
        eprintln!("warning: {}: {w}", task.model_path.display());
    }
    Ok(problem)
}

fn read_checkpoint(dir: &Path, problem: &Problem, s: &Settings) -> CliResult<Start> {
    let path = dir.join(CHECKPOINT);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| input_error(format!("{}: cannot read checkpoint: {e}", path.display())))?;
    let c: Checkpoint = serde_json::from_str(&text)
        .map_err(|e| input_error(format!("{}: not a flex checkpoint: {e}", path.display())))?;
    let channels = if s.mode == Mode::Line {
        1
    } else {
        problem.moving.len()
    };
    if c.task != problem.task.name || c.mode != s.mode || c.final_knots != s.knots {
        return Err(input_error(format!(
            "{}: checkpoint is for task `{}` ({:?}, {} knots), not `{}` ({:?}, {} knots)",
            path.display(),
            c.task,
            c.mode,
            c.final_knots,
            problem.task.name,
            s.mode,
            s.knots
        )));
    }
    if c.values.len() != c.knots * channels
        || c.values.iter().any(|v| !v.is_finite())
        || c.knots == 0
    {
        return Err(input_error(format!(
            "{}: checkpoint values are damaged",
            path.display()
        )));
    }
    Ok(Start {
        knots: c.knots,
        values: c.values,
    })
}

/// Whether `--init auto` starts `problem` from the Coupling Map: free mode, at least two moving
/// joints, and the task mirror-symmetric in one of them ([`flex_pmp::optimize::symmetric_joints`]: the straight line
/// is a stationary point of J). The polynomial, with its small symmetry-breaking perturbation,
/// then starts on the plateau around that point, which BFGS leaves slowly and at a
/// path-dependent cost, while the least-coupling path starts off it (REMSPATIAL: J 3.0e-7 in
/// 13–15 s against 4e-7–2e-6 in 15–18 s, docs/performance.md).
pub fn auto_uses_coupling_map(problem: &Problem, s: &Settings) -> CliResult<bool> {
    // The Coupling Map start needs two moving joints.
    if problem.moving.len() < 2 {
        return Ok(false);
    }
    polynomial_start_on_plateau(problem, s.mode, s.levels()[0])
        .map_err(|e| failed(&problem.task.path, e))
}

/// The initial guess `--init` asks for: None for the polynomial (the optimiser's own).
pub fn initial_start(problem: &Problem, s: &Settings, init: &str) -> CliResult<Option<Start>> {
    match init {
        "coupling-map" => Ok(Some(coupling_map_start(problem, s)?)),
        "auto" if auto_uses_coupling_map(problem, s)? => Ok(Some(coupling_map_start(problem, s)?)),
        _ => Ok(None),
    }
}

/// The optimiser's first level started on the Coupling Map's least-coupling path
/// ([`flex_coupling::least_coupling_start`], the least-coupling path planner).
pub fn coupling_map_start(problem: &Problem, s: &Settings) -> CliResult<Start> {
    if s.mode == Mode::Line {
        return Err(input_error(
            "--init coupling-map: the constrained mode has no path to plan".into(),
        ));
    }
    if problem.moving.len() < 2 {
        return Err(input_error(format!(
            "--init coupling-map: {} moves fewer than two joints",
            problem.task.path.display()
        )));
    }
    let task = &problem.task;
    let knots = s.levels()[0];
    let basis = SplineBasis::new(task.duration, knots).map_err(|e| failed(&task.path, e))?;
    let values = flex_coupling::least_coupling_start(
        &problem.model,
        &task.start,
        &task.goal,
        &problem.moving,
        task.duration,
        &basis.interior_knot_times(),
    )
    .map_err(|e| failed(&task.path, format!("coupling-map initial guess: {e}")))?;
    Ok(Start { knots, values })
}

/// Runs `flex optimize`.
pub fn run(args: Args) -> CliResult {
    let problem = load_problem(
        &args.task,
        &args.overrides.set,
        args.knots,
        args.constrained,
    )?;
    let s = settings(&args, &problem)?;
    let start = match &args.resume {
        Some(dir) => Some(read_checkpoint(dir, &problem, &s)?),
        None => initial_start(&problem, &s, &args.init)?,
    };
    let init = if start.is_some() && args.resume.is_none() {
        "coupling-map"
    } else if args.resume.is_some() {
        "checkpoint"
    } else {
        "polynomial"
    };
    ensure_dir(&args.out)?;
    let started = Instant::now();
    let result = run_optimizer(&problem, &s, start, &args.out, &problem.task.name)?;
    let wall = started.elapsed().as_secs_f64();
    let final_sim = simulate_result(&problem, &result)?;
    write_results(&args, &problem, &s, &result, &final_sim, wall, init)?;
    let c = &result.cost;
    eprintln!(
        "{}: J {:.6e} (final {:.3e}, strain {:.3e}, inputs {:.3e}); {} iterations, {} evaluations, {:.1} s; {}",
        problem.task.name,
        c.total,
        c.final_,
        c.strain,
        c.inputs,
        result.iterations,
        result.evaluations,
        wall,
        if result.converged { "converged" } else { "not converged" }
    );
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

/// Runs the optimiser with a progress bar, checkpoints into `dir`, and Ctrl-C handling: on an
/// interrupt the checkpoint is written and the command fails with a message saying how to resume.
pub fn run_optimizer(
    problem: &Problem,
    s: &Settings,
    start: Option<Start>,
    dir: &Path,
    label: &str,
) -> CliResult<OptimizeResult> {
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        // A second handler cannot be installed (flex compare runs two optimisations): the
        // first one's flag then stays in charge, which is what we want.
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
    }
    let bar = ProgressBar::new_spinner();
    bar.set_style(
        ProgressStyle::with_template("{spinner} {elapsed_precise} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    let hidden = bar.is_hidden();
    let started = Instant::now();
    let checkpoint_path = dir.join(CHECKPOINT);
    let mut checkpoint_error: Option<CliError> = None;
    let result = optimize(problem, s, start, |p| {
        let msg = format!(
            "{label}: level {}/{} ({} knots) iteration {} J {:.6e} |∇J| {:.2e} evaluations {}",
            p.level + 1,
            p.levels,
            p.knots,
            p.iteration,
            p.value,
            p.gradient_norm,
            p.evaluations
        );
        if hidden && p.iteration % 10 == 0 {
            eprintln!("[{:>7.1} s] {msg}", started.elapsed().as_secs_f64());
        }
        bar.set_message(msg);
        bar.tick();
        let stop = interrupted.load(Ordering::SeqCst);
        if p.iteration % CHECKPOINT_EVERY == 0 || stop {
            let c = Checkpoint {
                task: problem.task.name.clone(),
                mode: s.mode,
                gradient: s.gradient,
                final_knots: s.knots,
                knots: p.knots,
                values: p.x.to_vec(),
                total_iterations: p.total_iterations,
                value: p.value,
            };
            if let Err(e) = serde_json::to_value(&c)
                .map_err(|e| CliError::Failed(e.to_string()))
                .and_then(|v| write_json(&checkpoint_path, &v))
            {
                checkpoint_error = Some(e);
                return false;
            }
        }
        !stop
    })
    .map_err(|e| failed(&problem.task.path, e))?;
    bar.finish_and_clear();
    if let Some(e) = checkpoint_error {
        return Err(e);
    }
    if interrupted.load(Ordering::SeqCst) {
        return Err(CliError::Failed(format!(
            "interrupted; the checkpoint is in {} — continue with --resume {}",
            checkpoint_path.display(),
            dir.display()
        )));
    }
    Ok(result)
}

/// Simulates the optimiser's final inputs for the output files.
pub fn simulate_result(problem: &Problem, r: &OptimizeResult) -> CliResult<Computed> {
    let basis = SplineBasis::new(problem.task.duration, r.knots)
        .map_err(|e| failed(&problem.task.path, e))?;
    match r.mode {
        Mode::Free => {
            let input = SplineInput::new(problem, basis, &r.values)
                .map_err(|e| failed(&problem.task.path, e))?;
            compute(problem, &input, 1001)
        }
        Mode::Line => {
            let input = LineInput::new(problem, basis, &r.values)
                .map_err(|e| failed(&problem.task.path, e))?;
            compute(problem, &input, 1001)
        }
    }
}

/// Knot values of the moving joints' accelerations (knot-major): the optimiser's values, or for
/// the line mode s̈_k (q_d − q₀)_j, which interpolate to the same joint splines.
pub fn joint_knot_values(problem: &Problem, r: &OptimizeResult) -> Vec<f64> {
    match r.mode {
        Mode::Free => r.values.clone(),
        Mode::Line => {
            let dir: Vec<f64> = problem
                .moving
                .iter()
                .map(|&j| problem.task.goal[j] - problem.task.start[j])
                .collect();
            r.values
                .iter()
                .flat_map(|s| dir.iter().map(move |d| s * d))
                .collect()
        }
    }
}

fn write_results(
    args: &Args,
    problem: &Problem,
    s: &Settings,
    r: &OptimizeResult,
    sim: &Computed,
    wall: f64,
    init: &str,
) -> CliResult {
    let dir = &args.out;
    let table = trajectory_table(problem, &sim.analysis)?;
    let mut task = problem.task.clone();
    task.knots = r.knots;
    let summary = serde_json::json!({
        "task": problem.task.name,
        "task_file": args.task.display().to_string(),
        "set": args.overrides.texts(),
        "mode": if s.mode == Mode::Line { "constrained" } else { "optimal" },
        "gradient": if s.gradient == GradientKind::Thesis { "thesis" } else { "exact" },
        "init": init,
        "cost": {
            "final": r.cost.final_,
            "strain": r.cost.strain,
            "inputs": r.cost.inputs,
            "total": r.cost.total,
        },
        "iterations": r.iterations,
        "evaluations": r.evaluations,
        "wall_s": wall,
        "converged": r.converged,
        "gradient_norm": r.gradient_norm,
        "knots": r.knots,
        "levels": r.levels.iter().map(|l| serde_json::json!({
            "knots": l.knots,
            "total": l.cost.total,
            "strain": l.cost.strain,
            "iterations": l.iterations,
            "evaluations": l.evaluations,
            "stop": format!("{:?}", l.stop),
        })).collect::<Vec<_>>(),
        "max_strain_energy": sim.analysis.max_strain_energy,
        "energy_check_max_rel_error": sim.analysis.energy_check_max_rel_error,
    });
    let figures = draw_figures(dir, problem, sim)?;
    table.write(&dir.join("trajectory.csv"))?;
    write_knots(
        &dir.join("knots.csv"),
        &task,
        &joint_knot_values(problem, r),
    )?;
    write_json(&dir.join("summary.json"), &summary)?;
    figures.place()
}
