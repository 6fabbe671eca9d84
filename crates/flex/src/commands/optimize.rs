//! `flex optimize TASK --out DIR [...]`: minimum-vibration trajectories by the PMP optimiser
//! (thesis ch. 3), with progress on stderr, atomic checkpoints, `--resume`, result files and the
//! figures of thesis §3.4.

use crate::cancel::Cancel;
use crate::commands::SetArgs;
use crate::error::{CliError, CliResult};
use crate::output::{write_json, write_knots, ResultDir, WriteTable};
use crate::plot::trajectory::draw_figures;
use crate::trajectory_out::{compute, failed, trajectory_table, Computed};
use flex_multibody::file::overrides::Override;
use flex_pmp::driver::{Checkpoint, Control, Driver};
use flex_pmp::input::{LineInput, SplineInput};
use flex_pmp::optimize::Progress;
use flex_pmp::optimize::{GradientKind, Method, Mode, OptimizeResult, Settings, Start};
use flex_pmp::options::{OptimizeOptions, OptionError};
use flex_pmp::problem::Problem;
use flex_pmp::spline::SplineBasis;
use flex_pmp::starts::{apply_choice, StartChoice, StartError};
use flex_pmp::task::load_task_with;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The options of `flex optimize`.
#[derive(clap::Args, Clone)]
pub struct Args {
    /// Task file (TOML).
    pub task: PathBuf,
    /// Output directory (created if needed; replaced as a whole).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing --out that is not a flex result.
    #[arg(long)]
    pub force: bool,
    /// Interior knots of the final solution (default: the task's `knots`).
    #[arg(long)]
    pub knots: Option<usize>,
    /// Optimise only the speed along the straight joint-space line (thesis §4.3.2).
    #[arg(long)]
    pub constrained: bool,
    /// `exact` (∫ ∂H/∂u φ_k dt) or `thesis` (Δt ∂H/∂u(t_k), eq. 3.24).
    #[arg(long, default_value = "exact", value_parser = ["exact", "thesis"])]
    pub gradient: String,
    /// The local method of the knot levels: `newton` (trust-region Newton with the exact
    /// Hessian on levels of at most 256 unknowns, BFGS above) or `bfgs` (preconditioned BFGS on
    /// every level, the thesis's method).
    #[arg(long, default_value = "newton", value_parser = ["newton", "bfgs"])]
    pub method: String,
    /// Iteration limit of each knot level (default: 200 for Newton levels, 300 for BFGS).
    #[arg(long)]
    pub max_iters: Option<usize>,
    /// Stop the last Newton level when a Newton step would lower J by less than this fraction
    /// of J (at a positive-definite exact Hessian).
    #[arg(long, default_value_t = flex_pmp::optimize::FINAL_DECREASE_TOL)]
    pub decrease_tol: f64,
    /// Threads for the first level's starts (default: one per core; the result does not depend
    /// on it).
    #[arg(long)]
    pub threads: Option<usize>,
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
    /// Initial guess: `family` (the first level runs from the quintic, the Coupling Map's
    /// least-coupling path and bumps of ±90° and ±180° on every moving joint, and the best
    /// continues), `polynomial` (the quintic's accelerations, the symmetry broken by a small
    /// perturbation), `coupling-map` (the least-coupling path of the first two moving
    /// joints' Coupling Map, with the quintic's speed along it, at rest at its corners), or
    /// `auto`: the Coupling Map for a symmetric task (a moving joint ends where it starts, so
    /// the straight line is a stationary point of J) with two or more moving joints in free
    /// mode, the polynomial otherwise.
    #[arg(long, default_value = "family", value_parser = ["family", "auto", "polynomial", "coupling-map"])]
    pub init: String,
    #[command(flatten)]
    pub overrides: SetArgs,
}

const CHECKPOINT: &str = "checkpoint.json";
/// Iterations between checkpoints.
const CHECKPOINT_EVERY: usize = 5;

fn input_error(msg: String) -> CliError {
    CliError::Input(msg)
}

/// The library's options ([`OptimizeOptions`]) of these flags.
pub fn options(args: &Args) -> CliResult<OptimizeOptions> {
    let init = StartChoice::parse(&args.init)
        .ok_or_else(|| input_error(format!("--init: unknown start `{}`", args.init)))?;
    Ok(OptimizeOptions {
        knots: args.knots,
        constrained: args.constrained,
        gradient: if args.gradient == "thesis" {
            GradientKind::Thesis
        } else {
            GradientKind::Exact
        },
        method: if args.method == "bfgs" {
            Method::Bfgs
        } else {
            Method::Newton
        },
        max_iters: args.max_iters,
        decrease_tol: args.decrease_tol,
        threads: args.threads,
        tol: args.tol,
        tol_window: args.tol_window,
        gtol: args.gtol,
        lbfgs: args.lbfgs,
        precondition: !args.no_precondition,
        transfer_hessian: args.transfer_hessian,
        refine: !args.no_refine,
        init,
    })
}

/// An option out of range, as the flag it came from: `--tol-window: ...`.
pub fn option_error(e: OptionError) -> CliError {
    input_error(format!("--{}: {}", e.option.replace('_', "-"), e.message))
}

/// Validates the options and builds the optimiser settings.
fn settings(args: &Args, problem: &Problem) -> CliResult<Settings> {
    options(args)?.settings(problem).map_err(option_error)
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
        task.knots =
            flex_pmp::task::check_knots(n).map_err(|m| input_error(format!("--knots: {m}")))?;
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

/// The start `--init` asks for ([`flex_pmp::starts::apply_choice`]): None for the family or
/// the polynomial (the optimiser makes those), the Coupling Map's path otherwise; `s`'s family
/// is narrowed to the quintic unless `init` is `family`.
pub fn initial_start(problem: &Problem, s: &mut Settings, init: &str) -> CliResult<Option<Start>> {
    let choice = StartChoice::parse(init)
        .ok_or_else(|| input_error(format!("--init: unknown start `{init}`")))?;
    apply_choice(problem, s, choice).map_err(|e| match e {
        StartError::NotApplicable(m) => input_error(format!("--init {init}: {m}")),
        e => failed(&problem.task.path, e),
    })
}

/// Runs `flex optimize`.
pub fn run(args: Args, cancel: &Cancel) -> CliResult {
    let problem = load_problem(
        &args.task,
        &args.overrides.set,
        args.knots,
        args.constrained,
    )?;
    let mut s = settings(&args, &problem)?;
    let start = match &args.resume {
        Some(_) => None,
        None => initial_start(&problem, &mut s, &args.init)?,
    };
    let init = if args.resume.is_some() {
        "checkpoint"
    } else if start.is_some() {
        "coupling-map"
    } else if args.init == "family" {
        "family"
    } else {
        "polynomial"
    };
    let out = ResultDir::create(&args.out, args.force, "optimize")?;
    cancel.check()?;
    let started = Instant::now();
    let resume = match &args.resume {
        Some(dir) => {
            let path = dir.join(CHECKPOINT);
            Some((
                Checkpoint::read(&path).map_err(|e| input_error(e.to_string()))?,
                path,
            ))
        }
        None => None,
    };
    let (result, elapsed) = run_optimizer(
        &problem,
        &s,
        start,
        resume,
        out.live_dir()?,
        &problem.task.name,
        cancel,
    )?;
    let wall = elapsed.max(started.elapsed().as_secs_f64());
    let final_sim = simulate_result(&problem, &result, cancel)?;
    write_results(
        out.path(),
        &args,
        &problem,
        &s,
        &result,
        &final_sim,
        wall,
        init,
    )?;
    out.carry_over(CHECKPOINT)?;
    out.commit(cancel)?;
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

/// Runs the optimiser ([`flex_pmp::driver::Driver`]) with a progress bar, checkpoints into
/// `dir`, and Ctrl-C handling through `cancel`: on an interrupt the checkpoint is written and
/// the command fails ([`CliError::Interrupted`]) with a message saying how to resume. With
/// `resume`, continues the run that wrote that checkpoint (exit 2 if it was another task,
/// model or set of options). Returns the result and the run's wall time (s, the resumed run's
/// included).
pub fn run_optimizer(
    problem: &Problem,
    s: &Settings,
    start: Option<Start>,
    resume: Option<(Checkpoint, PathBuf)>,
    dir: &Path,
    label: &str,
    cancel: &Cancel,
) -> CliResult<(OptimizeResult, f64)> {
    cancel.check()?;
    let bar = ProgressBar::new_spinner();
    bar.set_style(
        ProgressStyle::with_template("{spinner} {elapsed_precise} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    let hidden = bar.is_hidden();
    let started = Instant::now();
    let checkpoint_path = dir.join(CHECKPOINT);
    let driver = match resume {
        Some((c, path)) => {
            Driver::resume(problem, s.clone(), c, &path).map_err(|e| input_error(e.to_string()))?
        }
        None => Driver::new(problem, s.clone(), start),
    };
    let progress = |p: &Progress| {
        let start = if p.level == 0 && p.starts > 1 {
            format!(" start {}/{}", p.start + 1, p.starts)
        } else {
            String::new()
        };
        let msg = format!(
            "{label}: level {}/{} ({} knots){start} iteration {} J {:.6e} |∇J| {:.2e} evaluations {}",
            p.level + 1,
            p.levels,
            p.knots,
            p.iteration,
            p.value,
            p.gradient_norm,
            p.evaluations
        );
        if hidden && p.iteration.is_multiple_of(10) {
            eprintln!("[{:>7.1} s] {msg}", started.elapsed().as_secs_f64());
        }
        bar.set_message(msg);
        bar.tick();
        Control::Continue
    };
    let outcome = driver
        .observe(progress)
        .checkpoint(&checkpoint_path, CHECKPOINT_EVERY)
        .cancel(cancel.flag().clone())
        .run()
        .map_err(|e| failed(&problem.task.path, e))?;
    bar.finish_and_clear();
    if cancel.is_set() || outcome.interrupted {
        return Err(CliError::Interrupted(format!(
            "interrupted; the checkpoint is in {} — continue with --resume {}",
            checkpoint_path.display(),
            dir.display()
        )));
    }
    Ok((outcome.result, outcome.elapsed_s))
}

/// Simulates the optimiser's final inputs for the output files.
pub fn simulate_result(
    problem: &Problem,
    r: &OptimizeResult,
    cancel: &Cancel,
) -> CliResult<Computed> {
    let basis = SplineBasis::new(problem.task.duration, r.knots)
        .map_err(|e| failed(&problem.task.path, e))?;
    match r.mode {
        Mode::Free => {
            let input = SplineInput::new(problem, basis, &r.values)
                .map_err(|e| failed(&problem.task.path, e))?;
            compute(problem, &input, 1001, cancel)
        }
        Mode::Line => {
            let input = LineInput::new(problem, basis, &r.values)
                .map_err(|e| failed(&problem.task.path, e))?;
            compute(problem, &input, 1001, cancel)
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

#[allow(clippy::too_many_arguments)]
fn write_results(
    dir: &Path,
    args: &Args,
    problem: &Problem,
    s: &Settings,
    r: &OptimizeResult,
    sim: &Computed,
    wall: f64,
    init: &str,
) -> CliResult {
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
        "method": if s.method == Method::Bfgs { "bfgs" } else { "newton" },
        "stop": r.stop,
        "starts": r.starts.iter().map(|st| serde_json::json!({
            "start": st.kind.label(),
            "initial_total": st.initial_cost,
            "total": st.cost.total,
            "strain": st.cost.strain,
            "iterations": st.iterations,
            "stop": st.stop,
        })).collect::<Vec<_>>(),
        "chosen_start": r.starts.get(r.chosen_start).map_or_else(|| "given".into(), |st| st.kind.label()),
        "levels": r.levels.iter().map(|l| {
            let mut v = serde_json::json!({
                "knots": l.knots,
                "method": l.method,
                "total": l.cost.total,
                "strain": l.cost.strain,
                "iterations": l.iterations,
                "evaluations": l.evaluations,
                "stop": l.stop,
                "gradient_norm": l.gradient_norm,
            });
            // Only where defined (a Newton level ending at a positive-definite Hessian).
            if let Some(d) = l.predicted_decrease {
                v["predicted_decrease"] = d.into();
            }
            v
        }).collect::<Vec<_>>(),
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
