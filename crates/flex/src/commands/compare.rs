//! `flex compare TASK --out DIR`: Polynomial, Constrained and Optimal for one task (thesis
//! §4.3.2, tables 4.5 and 4.7, fig. 4.13).

use crate::commands::optimize::{
    initial_start, joint_knot_values, load_problem, run_optimizer, simulate_result,
};
use crate::commands::SetArgs;
use crate::error::{CliError, CliResult};
use crate::output::{ensure_dir, write_atomic, write_json, write_knots, WriteTable};
use crate::plot::trajectory::draw_figures;
use crate::plot::trajectory::strain_energy_overlay;
use crate::trajectory_out::{compute, failed, trajectory_table, Computed};
use flex_pmp::input::QuinticInput;
use flex_pmp::optimize::{Mode, Settings};
use flex_pmp::problem::{Costs, Problem};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The options of `flex compare`.
#[derive(clap::Args)]
pub struct Args {
    /// Task file (TOML).
    pub task: PathBuf,
    /// Output directory: compare.md, compare.json, strain_energy.svg and one sub-directory per
    /// trajectory (polynomial/, constrained/, optimal/) with its trajectory.csv.
    #[arg(long)]
    pub out: PathBuf,
    /// Interior knots of the optimised trajectories (default: the task's).
    #[arg(long)]
    pub knots: Option<usize>,
    /// Iteration limit of each knot level.
    #[arg(long, default_value_t = 300)]
    pub max_iters: usize,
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
}

fn write_one(
    dir: &Path,
    problem: &Problem,
    sim: &Computed,
    knots: Option<(&Problem, &flex_pmp::optimize::OptimizeResult)>,
) -> CliResult {
    ensure_dir(dir)?;
    let figures = draw_figures(dir, problem, sim)?;
    trajectory_table(problem, &sim.analysis)?.write(&dir.join("trajectory.csv"))?;
    if let Some((p, res)) = knots {
        let mut task = p.task.clone();
        task.knots = res.knots;
        write_knots(&dir.join("knots.csv"), &task, &joint_knot_values(p, res))?;
    }
    figures.place()
}

/// Runs `flex compare`.
pub fn run(args: Args) -> CliResult {
    let problem = load_problem(&args.task, &args.overrides.set, args.knots, false)?;
    if args.max_iters == 0 {
        return Err(CliError::Input("--max-iters: must be at least 1".into()));
    }
    ensure_dir(&args.out)?;
    let mut rows = Vec::new();
    // Whether each optimised row converged, and why its last level stopped.
    let mut convergence: Vec<(&str, bool, String)> = Vec::new();
    let t0 = Instant::now();
    let input = QuinticInput::new(&problem).map_err(|e| failed(&problem.task.path, e))?;
    let sim = compute(&problem, &input, 1001)?;
    write_one(&args.out.join("polynomial"), &problem, &sim, None)?;
    rows.push(Row {
        name: "Polynomial",
        costs: sim.analysis.costs,
        max_strain_energy: sim.analysis.max_strain_energy,
        iterations: 0,
        wall_s: t0.elapsed().as_secs_f64(),
        sim,
    });
    for (name, mode, sub) in [
        ("Constrained", Mode::Line, "constrained"),
        ("Optimal", Mode::Free, "optimal"),
    ] {
        let t0 = Instant::now();
        let mut s = Settings::for_problem(&problem);
        s.mode = mode;
        s.bfgs.max_iters = args.max_iters;
        s.coarse_max_iters = args.max_iters;
        let dir = args.out.join(sub);
        ensure_dir(&dir)?;
        // The same initial guess as `flex optimize`'s default (`--init auto`).
        let start = initial_start(&problem, &s, "auto")?;
        let r = run_optimizer(
            &problem,
            &s,
            start,
            &dir,
            &format!("{} {}", problem.task.name, name),
        )?;
        let sim = simulate_result(&problem, &r)?;
        write_one(&dir, &problem, &sim, Some((&problem, &r)))?;
        let stop = r
            .levels
            .last()
            .map_or_else(String::new, |l| format!("{:?}", l.stop));
        convergence.push((name, r.converged, stop));
        rows.push(Row {
            name,
            costs: r.cost,
            max_strain_energy: sim.analysis.max_strain_energy,
            iterations: r.iterations,
            wall_s: t0.elapsed().as_secs_f64(),
            sim,
        });
    }
    let mut md = format!(
        "# {}: Polynomial, Constrained and Optimal\n\nCosts as thesis tables 4.5/4.7 (dimensionless; the terms of J, docs/method.md §3).\n\n| Trajectory | Final | Strain | Inputs | Total | max strain energy (J) | iterations | wall (s) |\n|---|---|---|---|---|---|---|---|\n",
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
    let poly = rows[0].costs.strain;
    md.push_str(&format!(
        "\nPolynomial / Optimal strain: {:.0}×; Polynomial / Constrained strain: {:.2}×.\n",
        poly / rows[2].costs.strain,
        poly / rows[1].costs.strain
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
    let figure = strain_energy_overlay(
        &args.out.join("strain_energy.svg"),
        &problem.task.name,
        &runs,
    )?;
    write_json(&args.out.join("compare.json"), &json)?;
    write_atomic(&args.out.join("compare.md"), md.as_bytes())?;
    figure.place()?;
    eprint!("{md}");
    Ok(())
}
