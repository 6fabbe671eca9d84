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
use flex_pmp::driver::{Checkpoint, Control, Driver, DriverError, RunOutcome};
use flex_pmp::input::{LineInput, SplineInput};
use flex_pmp::min_time::{minimize_duration, RunResult as MinTimeRun, Settings as MinTimeSettings};
use flex_pmp::optimize::OptimizeError;
use flex_pmp::optimize::Progress;
use flex_pmp::optimize::{GradientKind, Method, Mode, OptimizeResult, Settings, Start};
use flex_pmp::options::{OptimizeOptions, OptionError};
use flex_pmp::problem::Problem;
use flex_pmp::robust::{variant_costs, Robust};
use flex_pmp::spline::SplineBasis;
use flex_pmp::starts::{apply_choice, StartChoice, StartError};
use flex_pmp::task::load_task_with;
use flex_pmp::terms::Term;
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
    /// Exact Newton steps at most after BFGS on a last level with more unknowns than the
    /// Newton levels take (the run then ends on the exact Hessian's test); 0: none.
    #[arg(long, default_value_t = flex_pmp::optimize::POLISH_ITERS)]
    pub polish_iters: usize,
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
    /// Find the shortest duration whose optimal J (Final + Strain + Inputs) is at most
    /// `--budget`: bracketing and regula falsi on the duration, every run after the first from
    /// the nearest one's knots; summary.json records the duration and every run.
    #[arg(long)]
    pub min_time: bool,
    /// The budget on J of `--min-time` (dimensionless, > 0).
    #[arg(long, value_name = "J_MAX")]
    pub budget: Option<f64>,
    /// Minimise the mean J over the models with a parameter at −X, −X/2, 0, +X/2 and +X per
    /// cent, e.g. `elbow.hinge.stiffness=±20%` (repeatable; replaces the task's `[robust]`).
    #[arg(long, value_name = "KEY=±X%")]
    pub robust: Vec<String>,
    #[command(flatten)]
    pub overrides: SetArgs,
}

/// The optimiser's checkpoint file in a result directory (`--resume DIR` reads it).
pub const CHECKPOINT: &str = "checkpoint.json";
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
        polish_iters: args.polish_iters,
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
    let s = options(args)?.settings(problem).map_err(option_error)?;
    match (args.min_time, args.budget) {
        (true, None) => {
            return Err(input_error(
                "--min-time: needs --budget J_MAX, the largest J the move may have".into(),
            ))
        }
        (false, Some(_)) => {
            return Err(input_error(
                "--budget: only with --min-time (the budget of the shortest move)".into(),
            ))
        }
        (_, Some(b)) if !(b.is_finite() && b > 0.0) => {
            return Err(input_error(format!(
                "--budget: must be a positive number (J is dimensionless and positive), got {b}"
            )))
        }
        _ => {}
    }
    if args.min_time && args.resume.is_some() {
        return Err(input_error(
            "--resume: continues one optimisation; a --min-time search runs many and starts afresh"
                .into(),
        ));
    }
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
    let problem = with_robust(problem, &args.robust)?;
    let mut s = settings(&args, &problem)?;
    // Limits no move of the task's duration can meet fail before anything is written.
    if !args.min_time {
        flex_pmp::limits::check_feasible(&problem).map_err(|e| failed(&problem.task.path, e))?;
    }
    if args.min_time {
        return run_min_time(&args, problem, s, cancel);
    }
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
    let outcome = run_driver(
        &problem,
        &s,
        start,
        resume,
        out.live_dir()?,
        &problem.task.name,
        cancel,
    )?;
    let result = outcome.result.clone();
    let wall = outcome.elapsed_s.max(started.elapsed().as_secs_f64());
    let final_sim = simulate_result(&problem, &result, cancel)?;
    let extra = objective_json(&problem, &outcome)?;
    write_results(
        out.path(),
        &args,
        &problem,
        &s,
        &result,
        &final_sim,
        wall,
        init,
        extra,
    )?;
    out.carry_over(CHECKPOINT)?;
    out.commit(cancel)?;
    report_line(&problem, &result, outcome.limits.as_ref(), wall);
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

/// The run's line on stderr: J and its terms, the counters, and the limits' state.
fn report_line(
    problem: &Problem,
    result: &OptimizeResult,
    limits: Option<&flex_pmp::limits::LimitReport>,
    wall: f64,
) {
    let c = &result.cost;
    let terms: Vec<String> = Term::ALL
        .iter()
        .filter(|t| t.always_reported() || t.of(c) != 0.0)
        .map(|t| format!("{} {:.3e}", t.key(), t.of(c)))
        .collect();
    let limits = match limits {
        Some(r) if r.satisfied => "; limits satisfied".to_owned(),
        Some(r) => format!(
            "; limits NOT satisfied: {}",
            r.binding().map(|b| b.describe()).unwrap_or_default()
        ),
        None => String::new(),
    };
    eprintln!(
        "{}: J {:.6e} ({}); {} iterations, {} evaluations, {:.1} s; {}{limits}",
        problem.task.name,
        c.total,
        terms.join(", "),
        result.iterations,
        result.evaluations,
        wall,
        if result.converged {
            "converged"
        } else {
            "not converged"
        }
    );
}

/// `problem` with the robust objective over the sweeps `specs` (`--robust`), unchanged if
/// there are none.
pub fn with_robust(problem: Problem, specs: &[String]) -> CliResult<Problem> {
    if specs.is_empty() {
        return Ok(problem);
    }
    let mut task = problem.task.clone();
    task.robust = Some(
        Robust::new(&task.model, specs).map_err(|e| input_error(format!("--robust: {}", e.0)))?,
    );
    Problem::new(task.clone()).map_err(|e| failed(&task.path, e))
}

/// summary.json's entries on the objective beyond the thesis's: `limits` (the task's limits on
/// the result, with the stages' penalty weights) and `robust` (the result's costs on every
/// model of the robust objective).
pub fn objective_json(
    problem: &Problem,
    outcome: &RunOutcome,
) -> CliResult<serde_json::Map<String, serde_json::Value>> {
    let mut extra = serde_json::Map::new();
    if let Some(r) = &outcome.limits {
        let mut v = serde_json::to_value(r).map_err(|e| CliError::Failed(e.to_string()))?;
        v["stage_weights"] = outcome.weights.clone().into();
        extra.insert("limits".into(), v);
    }
    if let Some(robust) = &problem.task.robust {
        let r = &outcome.result;
        let basis = SplineBasis::new(problem.task.duration, r.knots)
            .map_err(|e| failed(&problem.task.path, e))?;
        let input = flex_pmp::input::KnotInput::new(problem, r.mode, basis, &r.values)
            .map_err(|e| failed(&problem.task.path, e))?;
        let costs = variant_costs(problem, &input).map_err(|e| failed(&problem.task.path, e))?;
        extra.insert(
            "robust".into(),
            serde_json::json!({
                "objective": "mean",
                "perturb": robust.specs,
                "variants": costs.iter().map(|(v, c)| serde_json::json!({
                    "label": v.label(),
                    "parameter": v.parameter,
                    "relative": v.relative,
                    "value": v.value,
                    "cost": c.to_json(),
                })).collect::<Vec<_>>(),
                "worst_strain": costs.iter().map(|(_, c)| c.strain).fold(0.0, f64::max),
                "worst_total": costs.iter().map(|(_, c)| c.total).fold(0.0, f64::max),
            }),
        );
    }
    Ok(extra)
}

/// `flex optimize --min-time --budget J_MAX`: [`flex_pmp::min_time::minimize_duration`] with
/// every run through the driver (progress, Ctrl-C; no resume), then the shortest feasible
/// duration's files.
fn run_min_time(args: &Args, problem: Problem, s: Settings, cancel: &Cancel) -> CliResult {
    let budget = args.budget.expect("checked by settings()");
    let mut s = s;
    let start = initial_start(&problem, &mut s, &args.init)?;
    let out = ResultDir::create(&args.out, args.force, "optimize")?;
    cancel.check()?;
    let started = Instant::now();
    let dir = out.live_dir()?.to_path_buf();
    let robust = problem.task.robust.clone();
    let mut make = |mut task: flex_pmp::task::Task| -> Result<Problem, String> {
        task.robust = robust.clone();
        Problem::new(task).map_err(|e| e.to_string())
    };
    let mut interrupted: Option<CliError> = None;
    let mut reports: Vec<(f64, Option<flex_pmp::limits::LimitReport>, Vec<f64>)> = Vec::new();
    let mut first = Some(start);
    let mut run = |p: &Problem, warm: Option<Start>| -> Result<MinTimeRun, OptimizeError> {
        let start = match warm {
            Some(w) => Some(w),
            None => first.take().flatten(),
        };
        let label = format!("{} T = {:.4} s", p.task.name, p.task.duration);
        match drive(p, &s, start, None, &dir, &label, cancel) {
            Ok(Ok(o)) => {
                let ok = o.limits.as_ref().is_none_or(|r| r.satisfied);
                reports.push((p.task.duration, o.limits, o.weights));
                Ok(MinTimeRun {
                    result: o.result,
                    limits_satisfied: ok,
                })
            }
            // The search decides what the optimiser's failure at this duration means.
            Ok(Err(DriverError::Optimize(e))) => Err(e),
            Ok(Err(e)) => {
                let msg = e.to_string();
                interrupted = Some(failed(&p.task.path, e));
                Err(OptimizeError::Run(msg))
            }
            Err(e) => {
                let msg = e.to_string();
                interrupted = Some(e);
                Err(OptimizeError::Run(msg))
            }
        }
    };
    let ms = MinTimeSettings::new(budget);
    let found = minimize_duration(&problem.task, &s, &ms, &mut make, &mut run);
    if let Some(e) = interrupted {
        return Err(e);
    }
    let found = found.map_err(|e| failed(&problem.task.path, e))?;
    let p = &found.problem;
    let wall = started.elapsed().as_secs_f64();
    let final_sim = simulate_result(p, &found.result, cancel)?;
    let (limits, weights) = reports
        .into_iter()
        .find(|(t, _, _)| *t == found.duration_s)
        .map(|(_, l, w)| (l, w))
        .unwrap_or_default();
    let outcome = RunOutcome {
        result: found.result.clone(),
        limits,
        weights,
        interrupted: false,
        elapsed_s: wall,
    };
    let mut extra = objective_json(p, &outcome)?;
    // A bracket's ends, each where known (summary.json has no nulls).
    let bracket = |lo: Option<f64>, hi: Option<f64>| {
        let mut m = serde_json::Map::new();
        if let Some(lo) = lo {
            m.insert("infeasible".into(), lo.into());
        }
        if let Some(hi) = hi {
            m.insert("feasible".into(), hi.into());
        }
        serde_json::Value::Object(m)
    };
    let runs: Vec<serde_json::Value> = found
        .trials
        .iter()
        .map(|t| {
            let mut v = serde_json::json!({
                "duration_s": t.duration_s,
                "feasible": t.feasible,
                "bracket_s": bracket(t.bracket.0, t.bracket.1),
            });
            if let Some(c) = t.cost {
                v["cost"] = c.to_json();
            }
            if let Some(e) = &t.error {
                v["error"] = e.clone().into();
            }
            v
        })
        .collect();
    extra.insert(
        "min_time".into(),
        serde_json::json!({
            "budget": budget,
            "duration_s": found.duration_s,
            "task_duration_s": problem.task.duration,
            "bracket_s": bracket(found.bracket.0, Some(found.bracket.1)),
            "runs": runs,
        }),
    );
    write_results(
        out.path(),
        args,
        p,
        &s,
        &found.result,
        &final_sim,
        wall,
        if start_is_family(&args.init) {
            "family"
        } else {
            "polynomial"
        },
        extra,
    )?;
    out.commit(cancel)?;
    eprintln!(
        "{}: shortest duration {:.4} s within the budget {budget:e} ({} runs; bracket {})",
        problem.task.name,
        found.duration_s,
        found.trials.len(),
        match found.bracket.0 {
            Some(lo) => format!("[{lo:.4}, {:.4}] s", found.bracket.1),
            None => format!("down to {:.4} s, all within the budget", found.bracket.1),
        }
    );
    report_line(p, &found.result, outcome.limits.as_ref(), wall);
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

fn start_is_family(init: &str) -> bool {
    init == "family"
}

/// Runs the optimiser ([`flex_pmp::driver::Driver`]) with a progress bar, checkpoints into
/// `dir`, and Ctrl-C handling through `cancel`: on an interrupt the checkpoint is written and
/// the command fails ([`CliError::Interrupted`]) with a message saying how to resume. With
/// `resume`, continues the run that wrote that checkpoint (exit 2 if it was another task,
/// model or set of options). Returns the whole outcome: the result, the limits on it, the
/// stages' weights and the run's wall time (s, the resumed run's included).
pub fn run_driver(
    problem: &Problem,
    s: &Settings,
    start: Option<Start>,
    resume: Option<(Checkpoint, PathBuf)>,
    dir: &Path,
    label: &str,
    cancel: &Cancel,
) -> CliResult<RunOutcome> {
    drive(problem, s, start, resume, dir, label, cancel)?.map_err(|e| failed(&problem.task.path, e))
}

/// [`run_driver`] with the optimiser's own failure (an integration, infeasible limits) apart
/// from the command's (an interrupt, a checkpoint of another run).
fn drive(
    problem: &Problem,
    s: &Settings,
    start: Option<Start>,
    resume: Option<(Checkpoint, PathBuf)>,
    dir: &Path,
    label: &str,
    cancel: &Cancel,
) -> CliResult<Result<RunOutcome, DriverError>> {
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
        .run();
    bar.finish_and_clear();
    let outcome = match outcome {
        Ok(o) => o,
        Err(e @ DriverError::Optimize(_)) => return Ok(Err(e)),
        Err(e) => return Err(failed(&problem.task.path, e)),
    };
    if cancel.is_set() || outcome.interrupted {
        return Err(CliError::Interrupted(format!(
            "interrupted; the checkpoint is in {} — continue with --resume {}",
            checkpoint_path.display(),
            dir.display()
        )));
    }
    Ok(Ok(outcome))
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
    extra: serde_json::Map<String, serde_json::Value>,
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
        "cost": r.cost.to_json(),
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
    let mut summary = summary;
    if let Some(m) = summary.as_object_mut() {
        m.extend(extra);
    }
    let figures = draw_figures(dir, problem, sim)?;
    table.write(&dir.join("trajectory.csv"))?;
    write_knots(&dir.join("knots.csv"), &task, &r.joint_knot_values(problem))?;
    write_json(&dir.join("summary.json"), &summary)?;
    figures.place()
}
