//! `flex compare TASK --out DIR [--perturb KEY=±X%]...`: Polynomial, the input-shaped
//! quintics ZV, ZVD and EI, Constrained and Optimal for one task (thesis §4.3.2, tables 4.5 and
//! 4.7, fig. 4.13), and every one of them on models with a parameter changed.

use crate::cancel::Cancel;
use crate::commands::optimize::{
    initial_start, joint_knot_values, load_problem, run_optimizer, simulate_result,
};
use crate::commands::SetArgs;
use crate::error::{CliError, CliResult};
use crate::output::{write_atomic, write_json, write_knots, ResultDir, WriteTable};
use crate::plot::trajectory::draw_figures;
use crate::plot::trajectory::strain_energy_overlay;
use crate::trajectory_out::{compute, failed, trajectory_table, Computed};
use flex_multibody::params::Sweep;
use flex_pmp::input::{JointInput, KnotInput, QuinticInput};
use flex_pmp::optimize::{Mode, Settings};
use flex_pmp::problem::{Costs, Problem};
use flex_pmp::robustness::{evaluate, variants, RobustnessTable};
use flex_pmp::shaping::{ShaperKind, ShapingDesign, ShapingError, EI_TOLERANCE, SECOND_MODE_SHARE};
use flex_pmp::spline::SplineBasis;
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
        write_knots(&dir.join("knots.csv"), &task, &joint_knot_values(p, res))?;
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
    })
}

/// Runs `flex compare`.
pub fn run(args: Args, cancel: &Cancel) -> CliResult {
    let problem = load_problem(&args.task, &args.overrides.set, args.knots, false)?;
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
    // The optimiser's rows (an optimum over perturbed models would be one more of them).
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
        // The checkpoints go to the staging directory: `compare` has no --resume, and an
        // interrupted comparison writes nothing.
        let (r, _) = run_optimizer(
            &problem,
            &s,
            start,
            None,
            &dir,
            &format!("{} {}", problem.task.name, name),
            cancel,
        )
        .map_err(|e| match e {
            CliError::Interrupted(_) => {
                CliError::Interrupted("interrupted; nothing was written".into())
            }
            e => e,
        })?;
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
            wall_s: t0.elapsed().as_secs_f64(),
            sim,
            input: Box::new(input),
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
