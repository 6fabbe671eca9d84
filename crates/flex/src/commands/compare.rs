//! `flex compare TASK --out DIR [--perturb KEY=±X%]... [--robust KEY=±X%]...`: Polynomial, the
//! input-shaped quintics ZV, ZVD and EI, Constrained and Optimal for one task (thesis §4.3.2,
//! tables 4.5 and 4.7, fig. 4.13), the Robust optimum over model variants, and every one of
//! them on models with a parameter changed.

use crate::cancel::Cancel;
use crate::commands::optimize::{
    initial_start, load_problem, run_driver, simulate_result, with_robust, CHECKPOINT,
};
use crate::commands::SetArgs;
use crate::error::{CliError, CliResult};
use crate::output::{ensure_dir, write_atomic, write_json, write_knots, ResultDir, WriteTable};
use crate::plot::trajectory::draw_figures;
use crate::plot::trajectory::strain_energy_overlay;
use crate::trajectory_out::{compute, failed, trajectory_table, Computed};
use flex_multibody::params::Sweep;
use flex_pmp::driver::{Checkpoint, Finished};
use flex_pmp::input::{JointInput, KnotInput, QuinticInput};
use flex_pmp::optimize::{Mode, Settings};
use flex_pmp::optimize::{OptimizeResult, Start};
use flex_pmp::problem::{Costs, Problem};
use flex_pmp::robustness::{evaluate, variants, RobustnessTable};
use flex_pmp::shaping::{ShaperKind, ShapingDesign, ShapingError, EI_TOLERANCE, SECOND_MODE_SHARE};
use flex_pmp::spline::SplineBasis;
use flex_pmp::starts::warm_start;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The options of `flex compare`.
#[derive(clap::Args)]
pub struct Args {
    /// Task file (TOML).
    pub task: PathBuf,
    /// Output directory: compare.md, compare.json, strain_energy.svg and one sub-directory per
    /// trajectory (polynomial/, zv/, zvd/, ei/, constrained/, optimal/) with its trajectory.csv.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing --out that is not a flex result.
    #[arg(long)]
    pub force: bool,
    /// Interior knots of the optimised trajectories (default: the task's).
    #[arg(long)]
    pub knots: Option<usize>,
    /// Iteration limit of each knot level (default: 200 for Newton levels, 300 for BFGS).
    #[arg(long)]
    pub max_iters: Option<usize>,
    /// Also evaluate every trajectory on models with a parameter changed by −X, −X/2, 0, +X/2
    /// and +X per cent, e.g. `elbow.hinge.stiffness=±20%` (`+-` for `±`; parameters as
    /// `flex identify --free` names them). Repeat for several parameters, one table each.
    #[arg(long, value_name = "KEY=±X%")]
    pub perturb: Vec<String>,
    /// Add a row `Robust`: the optimum of the mean J over the models with a parameter at −X,
    /// −X/2, 0, +X/2 and +X per cent (repeatable; replaces the task's `[robust]`), started from
    /// the Optimal row's knots.
    #[arg(long, value_name = "KEY=±X%")]
    pub robust: Vec<String>,
    /// Continue the interrupted comparison whose `--out` was DIR (usually this `--out`): its
    /// finished optimised rows are taken as they are, the one that was running continues from
    /// its checkpoint, the rest run; exit 2 if DIR holds another task's, model's or options'
    /// rows.
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
    #[command(flatten)]
    pub overrides: SetArgs,
}

struct Row {
    name: &'static str,
    costs: Costs,
    max_strain_energy: f64,
    iterations: usize,
    wall_s: f64,
    sim: Computed,
    /// The trajectory, for the robustness tables.
    input: Box<dyn JointInput>,
    /// An optimised row's knot count and values.
    knots: Option<(usize, Vec<f64>)>,
}

fn write_one(
    dir: &Path,
    problem: &Problem,
    sim: &Computed,
    knots: Option<(&Problem, &flex_pmp::optimize::OptimizeResult)>,
) -> CliResult {
    let figures = draw_figures(dir, problem, sim)?;
    trajectory_table(problem, &sim.analysis)?.write(&dir.join("trajectory.csv"))?;
    if let Some((p, res)) = knots {
        let mut task = p.task.clone();
        task.knots = res.knots;
        write_knots(&dir.join("knots.csv"), &task, &res.joint_knot_values(p))?;
    }
    figures.place()
}

/// A row that is simulated, not optimised: `input`'s costs, its files in `out/sub`.
fn baseline_row(
    out: &ResultDir,
    problem: &Problem,
    name: &'static str,
    sub: &str,
    input: impl JointInput + 'static,
    cancel: &Cancel,
) -> CliResult<Row> {
    let t0 = Instant::now();
    let sim = compute(problem, &input, 1001, cancel)?;
    write_one(&out.subdir(sub)?, problem, &sim, None)?;
    Ok(Row {
        name,
        costs: sim.analysis.costs,
        max_strain_energy: sim.analysis.max_strain_energy,
        iterations: 0,
        wall_s: t0.elapsed().as_secs_f64(),
        sim,
        input: Box::new(input),
        knots: None,
    })
}

/// Where a comparison keeps its optimised rows until its result is in place: `partial/<row>/`
/// in the live `--out` (which the new result replaces as a whole), with the row's checkpoint
/// while it runs and its [`Finished`] record once it has finished.
const PARTIAL: &str = "partial";
/// A finished row's record in its `partial/<row>/`.
const FINISHED: &str = "finished.json";

/// What an interrupted comparison left in `--out`, and where it goes on.
struct Partial<'a> {
    /// The result being written; `partial/` goes into its live `--out` when the first
    /// optimised row starts (an interrupt before that leaves nothing).
    out: &'a ResultDir,
    /// `partial/` of the `--resume` directory.
    from: Option<PathBuf>,
}

impl<'a> Partial<'a> {
    fn new(out: &'a ResultDir, out_path: &Path, resume: Option<&Path>) -> CliResult<Partial<'a>> {
        let from = match resume {
            Some(dir) => {
                let from = dir.join(PARTIAL);
                if !from.is_dir() {
                    return Err(CliError::Input(format!(
                        "--resume {}: no interrupted comparison there (no {PARTIAL}/)",
                        dir.display()
                    )));
                }
                Some(from)
            }
            None => {
                // A fresh comparison: an older one's rows are not this one's.
                let old = out_path.join(PARTIAL);
                if old.exists() {
                    std::fs::remove_dir_all(&old).map_err(|e| {
                        CliError::Failed(format!("{}: cannot remove: {e}", old.display()))
                    })?;
                }
                None
            }
        };
        Ok(Partial { out, from })
    }

    /// The optimised row `sub`: taken from the resumed comparison if it had finished there,
    /// continued from its checkpoint if it was running, else run from `start`. The result and
    /// the row's wall time (s, the earlier runs' included).
    fn row(
        &self,
        sub: &str,
        problem: &Problem,
        s: &Settings,
        start: Option<Start>,
        label: &str,
        cancel: &Cancel,
    ) -> CliResult<(OptimizeResult, f64)> {
        let here = self.out.live_dir()?.join(PARTIAL).join(sub);
        ensure_dir(&here)?;
        let mut resume = None;
        if let Some(from) = &self.from {
            let from = from.join(sub);
            let done = from.join(FINISHED);
            if done.is_file() {
                let f = Finished::read_for(&done, problem, s)
                    .map_err(|e| CliError::Input(format!("--resume: {e}")))?;
                if from != here {
                    f.write(&here.join(FINISHED))
                        .map_err(|e| CliError::Failed(e.to_string()))?;
                }
                return Ok((f.result, f.elapsed_s));
            }
            let path = from.join(CHECKPOINT);
            if path.is_file() {
                let c = Checkpoint::read(&path)
                    .map_err(|e| CliError::Input(format!("--resume: {e}")))?;
                resume = Some((c, path));
            }
        }
        let o = run_driver(problem, s, start, resume, &here, label, cancel)?;
        let (r, wall) = (o.result, o.elapsed_s);
        Finished::new(problem, s, r.clone(), wall)
            .write(&here.join(FINISHED))
            .map_err(|e| CliError::Failed(e.to_string()))?;
        let _ = std::fs::remove_file(here.join(CHECKPOINT));
        Ok((r, wall))
    }
}

/// The interrupted comparison's message: how to continue it.
fn interrupted(e: CliError, out: &Path) -> CliError {
    match e {
        CliError::Interrupted(_) if !out.join(PARTIAL).is_dir() => {
            CliError::Interrupted("interrupted; nothing was written".into())
        }
        CliError::Interrupted(_) => CliError::Interrupted(format!(
            "interrupted; the finished rows and the running row's checkpoint are in {} — continue with the same command and --resume {}",
            out.join(PARTIAL).display(),
            out.display()
        )),
        e => e,
    }
}

/// Runs `flex compare`.
pub fn run(args: Args, cancel: &Cancel) -> CliResult {
    let out = args.out.clone();
    compare(args, cancel).map_err(|e| match e {
        // A computation stopped by the interrupt may fail in its own words.
        _ if cancel.is_set() => interrupted(CliError::Interrupted(String::new()), &out),
        e => interrupted(e, &out),
    })
}

fn compare(args: Args, cancel: &Cancel) -> CliResult {
    let loaded = load_problem(&args.task, &args.overrides.set, args.knots, false)?;
    // The robust objective, if any, is the Robust row's; every other row is planned on the
    // nominal model.
    let robust = if args.robust.is_empty() {
        loaded.task.robust.as_ref().map(|r| r.specs.clone())
    } else {
        Some(args.robust.clone())
    };
    let problem = if loaded.task.robust.is_some() {
        let mut task = loaded.task.clone();
        task.robust = None;
        Problem::new(task).map_err(|e| failed(&loaded.task.path, e))?
    } else {
        loaded
    };
    let robust_problem = robust
        .map(|specs| with_robust(problem.clone(), &specs))
        .transpose()?;
    if args.max_iters == Some(0) {
        return Err(CliError::Input("--max-iters: must be at least 1".into()));
    }
    let sweeps = args
        .perturb
        .iter()
        .map(|spec| {
            Sweep::parse(&problem.task.model, spec)
                .map_err(|e| CliError::Input(format!("--perturb: {e}")))
        })
        .collect::<CliResult<Vec<_>>>()?;
    let out = ResultDir::create(&args.out, args.force, "compare")?;
    let partial = Partial::new(&out, &args.out, args.resume.as_deref())?;
    // Whether each optimised row converged, and why its last level stopped.
    let mut convergence: Vec<(&str, bool, String)> = Vec::new();
    let input = QuinticInput::new(&problem).map_err(|e| failed(&problem.task.path, e))?;
    let mut rows = vec![baseline_row(
        &out,
        &problem,
        "Polynomial",
        "polynomial",
        input,
        cancel,
    )?];
    // The shaped quintics; a shaper longer than the task is left out and said so.
    let design = ShapingDesign::for_problem(&problem).map_err(|e| failed(&problem.task.path, e))?;
    let mut not_applicable = Vec::new();
    for kind in ShaperKind::ALL {
        match design.input(&problem, kind) {
            Ok(input) => rows.push(baseline_row(
                &out,
                &problem,
                kind.label(),
                kind.keyword(),
                input,
                cancel,
            )?),
            Err(e @ ShapingError::DoesNotFit { .. }) => {
                not_applicable.push((kind.label(), e.to_string()))
            }
            Err(e) => return Err(failed(&problem.task.path, e)),
        }
    }
    // The optimiser's rows.
    for (name, mode, sub) in [
        ("Constrained", Mode::Line, "constrained"),
        ("Optimal", Mode::Free, "optimal"),
    ] {
        let t0 = Instant::now();
        let mut s = Settings::for_problem(&problem);
        s.mode = mode;
        if let Some(n) = args.max_iters {
            s.bfgs.max_iters = n;
            s.coarse_max_iters = n;
            s.newton.max_iters = n;
        }
        let dir = out.subdir(sub)?;
        // The same initial guesses as `flex optimize`'s default (`--init family`).
        let start = initial_start(&problem, &mut s, "family")?;
        let (r, row_wall) = partial.row(
            sub,
            &problem,
            &s,
            start,
            &format!("{} {}", problem.task.name, name),
            cancel,
        )?;
        let sim = simulate_result(&problem, &r, cancel)?;
        write_one(&dir, &problem, &sim, Some((&problem, &r)))?;
        let stop = r
            .levels
            .last()
            .map_or_else(String::new, |l| format!("{:?}", l.stop));
        convergence.push((name, r.converged, stop));
        let input = SplineBasis::new(problem.task.duration, r.knots)
            .and_then(|basis| KnotInput::new(&problem, r.mode, basis, &r.values))
            .map_err(|e| failed(&problem.task.path, e))?;
        rows.push(Row {
            name,
            costs: r.cost,
            max_strain_energy: sim.analysis.max_strain_energy,
            iterations: r.iterations,
            wall_s: row_wall.max(t0.elapsed().as_secs_f64()),
            sim,
            input: Box::new(input),
            knots: Some((r.knots, r.values.clone())),
        });
    }
    if let Some(rp) = &robust_problem {
        let t0 = Instant::now();
        let optimal = rows
            .iter()
            .find(|r| r.name == "Optimal")
            .and_then(|r| r.knots.clone())
            .expect("the Optimal row is optimised above");
        let mut s = Settings::for_problem(rp);
        if let Some(n) = args.max_iters {
            s.bfgs.max_iters = n;
            s.coarse_max_iters = n;
            s.newton.max_iters = n;
        }
        // From the nominal optimum, at the finest Newton level and up.
        let start = warm_start(rp, &s, Mode::Free, optimal.0, &optimal.1)
            .map_err(|e| failed(&rp.task.path, e))?;
        let dir = out.subdir("robust")?;
        let (r, row_wall) = partial.row(
            "robust",
            rp,
            &s,
            Some(start),
            &format!("{} Robust", rp.task.name),
            cancel,
        )?;
        let sim = simulate_result(&problem, &r, cancel)?;
        write_one(&dir, &problem, &sim, Some((&problem, &r)))?;
        let input = SplineBasis::new(problem.task.duration, r.knots)
            .and_then(|basis| KnotInput::new(&problem, r.mode, basis, &r.values))
            .map_err(|e| failed(&problem.task.path, e))?;
        // The nominal model's costs, as the other rows'.
        rows.push(Row {
            name: "Robust",
            costs: sim.analysis.costs,
            max_strain_energy: sim.analysis.max_strain_energy,
            iterations: r.iterations,
            wall_s: row_wall.max(t0.elapsed().as_secs_f64()),
            sim,
            input: Box::new(input),
            knots: Some((r.knots, r.values.clone())),
        });
    }
    let mut tables = Vec::new();
    for sweep in &sweeps {
        let models = variants(&problem, sweep).map_err(|e| failed(&problem.task.path, e))?;
        let mut table = RobustnessTable::new(sweep);
        for r in &rows {
            let c = evaluate(&models, sweep, r.input.as_ref())
                .map_err(|e| failed(&problem.task.path, format!("{}: {e}", r.name)))?;
            table.push(r.name, c);
        }
        tables.push(table);
    }
    let mut md = format!(
        "# {}: Polynomial, input shaping, Constrained and Optimal\n\nCosts as thesis tables 4.5/4.7 (dimensionless; the terms of J, docs/method.md §3).\n\n| Trajectory | Final | Strain | Inputs | Total | max strain energy (J) | iterations | wall (s) |\n|---|---|---|---|---|---|---|---|\n",
        problem.task.name
    );
    for r in &rows {
        md.push_str(&format!(
            "| {} | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {:.3e} | {} | {:.1} |\n",
            r.name,
            r.costs.final_,
            r.costs.strain,
            r.costs.inputs,
            r.costs.total,
            r.max_strain_energy,
            r.iterations,
            r.wall_s
        ));
    }
    let strain_of = |name: &str| {
        rows.iter()
            .find(|r| r.name == name)
            .map_or(f64::NAN, |r| r.costs.strain)
    };
    let poly = strain_of("Polynomial");
    md.push_str(&format!(
        "\nPolynomial / Optimal strain: {:.0}×; Polynomial / Constrained strain: {:.2}×.\n",
        poly / strain_of("Optimal"),
        poly / strain_of("Constrained")
    ));
    md.push_str(&format!(
        "Converged: {}.\n",
        convergence
            .iter()
            .map(|(n, c, stop)| format!(
                "{n} {} (last level: {stop})",
                if *c { "yes" } else { "no" }
            ))
            .collect::<Vec<_>>()
            .join("; ")
    ));
    md.push_str(&shaping_note(&design, &not_applicable));
    if let Some(r) = robust_problem.as_ref().and_then(|p| p.task.robust.as_ref()) {
        md.push_str(&format!(
            "\nRobust: the minimum of the mean J over {} models ({}), started from the Optimal row's knots; its costs above are the nominal model's.\n",
            r.variants.len(),
            r.specs.join(", ")
        ));
    }
    for t in &tables {
        md.push_str(&t.markdown());
    }
    let mut json = serde_json::json!({
        "task": problem.task.name,
        "task_file": args.task.display().to_string(),
        "set": args.overrides.texts(),
        "knots": problem.task.knots,
        "trajectories": rows.iter().map(|r| serde_json::json!({
            "name": r.name,
            "cost": r.costs,
            "max_strain_energy": r.max_strain_energy,
            "iterations": r.iterations,
            "wall_s": r.wall_s,
        })).collect::<Vec<_>>(),
        "shaping": {
            "design": design,
            "ei_tolerance": EI_TOLERANCE,
            "not_applicable": not_applicable.iter().map(|(n, why)| serde_json::json!({"name": n, "reason": why})).collect::<Vec<_>>(),
        },
        "robustness": tables,
    });
    if let Some(list) = json["trajectories"].as_array_mut() {
        for t in list {
            if let Some((_, c, stop)) = convergence.iter().find(|(n, _, _)| t["name"] == *n) {
                t["converged"] = serde_json::json!(c);
                t["stop"] = serde_json::json!(stop);
            }
        }
    }
    let runs: Vec<(&str, &_)> = rows.iter().map(|r| (r.name, &r.sim.analysis)).collect();
    let figure = strain_energy_overlay(&out.join("strain_energy.svg"), &problem.task.name, &runs)?;
    write_json(&out.join("compare.json"), &json)?;
    write_atomic(&out.join("compare.md"), md.as_bytes())?;
    figure.place()?;
    out.commit(cancel)?;
    eprint!("{md}");
    Ok(())
}

/// compare.md's lines on the shapers: the modes they cancel and the ones left out.
fn shaping_note(design: &ShapingDesign, not_applicable: &[(&str, String)]) -> String {
    let modes: Vec<String> = design
        .modes
        .iter()
        .map(|m| format!("{:.4} Hz (ζ = {})", m.frequency_hz, m.damping_ratio))
        .collect();
    let shares: Vec<String> = design
        .strain_shares
        .iter()
        .map(|s| format!("{s:.2e}"))
        .collect();
    let mut note = format!(
        "\nZV, ZVD, EI (tolerance {:.0} %): the quintic shortened by the shaper's length and convolved with the shaper for the start's locked-joint mode(s) {}, so that it ends at the goal at rest at the task's duration. The lowest modes' shares of the quintic's modal strain: {} (the second mode is shaped too when its share exceeds {:.0} %).\n",
        100.0 * EI_TOLERANCE,
        modes.join(" and "),
        shares.join(", "),
        100.0 * SECOND_MODE_SHARE
    );
    for (name, why) in not_applicable {
        note.push_str(&format!("\n{name}: not applicable, {why}.\n"));
    }
    note
}
