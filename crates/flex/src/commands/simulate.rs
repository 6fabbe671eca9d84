//! `flex simulate TASK --trajectory polynomial|FILE.csv --out DIR [--samples N]`: integrates a
//! task's dynamics along the quintic of thesis eq. (4.1) or along a knot file's splines, and
//! writes the trajectory, its costs and two figures.

use crate::error::{CliError, CliResult};
use crate::output::{ensure_dir, write_json};
use crate::plot::{line_chart, Series};
use crate::trajectory_csv::read_knots;
use crate::trajectory_out::{compute, draw_to_temp, failed, trajectory_table, Computed};
use flex_pmp::input::{QuinticInput, SplineInput};
use flex_pmp::problem::Problem;
use flex_pmp::simulate::integration_warning;
use flex_pmp::spline::SplineBasis;
use flex_pmp::task::load_task;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The keyword of `--trajectory` for the quintic of eq. (4.1).
const POLYNOMIAL: &str = "polynomial";

/// The options of `flex simulate`.
#[derive(clap::Args)]
pub struct Args {
    /// Task file (TOML).
    pub task: PathBuf,
    /// `polynomial` (the quintic of thesis eq. 4.1 on every moving joint) or a knot CSV file
    /// (`t,<joint>,...` at the task's N interior knots, rad/s²).
    #[arg(long)]
    pub trajectory: String,
    /// Output directory (created if needed).
    #[arg(long)]
    pub out: PathBuf,
    /// Rows of trajectory.csv, uniformly spaced over [0, T] (≥ 2).
    #[arg(long, default_value_t = 1001)]
    pub samples: usize,
}

/// Runs `flex simulate`: exit 2 ([`CliError::Input`]) for a bad task, knot file or option, exit 1
/// ([`CliError::Failed`]) if the integration fails; nothing is written unless everything worked.
pub fn run(args: Args) -> CliResult {
    if args.samples < 2 {
        return Err(CliError::Input(format!(
            "--samples: need at least 2 rows (t = 0 and t = T), got {}",
            args.samples
        )));
    }
    let task = load_task(&args.task)?;
    // Read the knot file before any computation, so a bad file costs nothing and writes nothing.
    let knots = if args.trajectory == POLYNOMIAL {
        None
    } else {
        Some(read_knots(Path::new(&args.trajectory), &task)?)
    };
    let problem = Problem::new(task).map_err(|e| failed(&args.task, e))?;
    if let Some(w) = integration_warning(&problem) {
        eprintln!("warning: {}: {w}", problem.task.model_path.display());
    }
    let started = Instant::now();
    let result = match &knots {
        None => {
            let input = QuinticInput::new(&problem).map_err(|e| failed(&args.task, e))?;
            compute(&problem, &input, args.samples)?
        }
        Some(values) => {
            let basis = SplineBasis::new(problem.task.duration, problem.task.knots)
                .map_err(|e| failed(&args.task, e))?;
            let input = SplineInput::new(&problem, basis, values)
                .map_err(|e| CliError::Input(format!("{}: {e}", args.trajectory)))?;
            compute(&problem, &input, args.samples)?
        }
    };
    let wall = started.elapsed().as_secs_f64();
    write_results(&args, &problem, &result)?;
    let c = &result.analysis.costs;
    eprintln!(
        "{} along {}: cost final {:.6e}, strain {:.6e}, inputs {:.6e}, total {:.6e}",
        problem.task.name, args.trajectory, c.final_, c.strain, c.inputs, c.total
    );
    if problem.model.is_damped() {
        eprintln!(
            "work dissipated by structural damping {:.6e} J",
            result.analysis.dissipated_work
        );
    }
    eprintln!(
        "max strain energy {:.6e} J, energy check {:.2e}; {} steps, {} rhs, {} jac evaluations; {:.3} s wall ({:.0}× real time)",
        result.analysis.max_strain_energy,
        result.analysis.energy_check_max_rel_error,
        result.stats.steps,
        result.stats.rhs_evals,
        result.stats.jac_evals,
        wall,
        problem.task.duration / wall
    );
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

fn summary(problem: &Problem, trajectory: &str, result: &Computed) -> serde_json::Value {
    let a = &result.analysis;
    let st = &result.stats;
    serde_json::json!({
        "task": problem.task.name,
        "trajectory": trajectory,
        "cost": {
            "final": a.costs.final_,
            "strain": a.costs.strain,
            "inputs": a.costs.inputs,
            "total": a.costs.total,
        },
        "max_strain_energy": a.max_strain_energy,
        "energy_check_max_rel_error": a.energy_check_max_rel_error,
        "dissipated_work": a.dissipated_work,
        "integrator": {
            "steps": st.steps,
            "rhs_evals": st.rhs_evals,
            "jac_evals": st.jac_evals,
        },
    })
}

fn write_results(args: &Args, problem: &Problem, result: &Computed) -> CliResult {
    let a = &result.analysis;
    let numbers = [
        a.costs.final_,
        a.costs.strain,
        a.costs.inputs,
        a.costs.total,
        a.max_strain_energy,
        a.energy_check_max_rel_error,
        a.dissipated_work,
    ];
    if numbers.iter().any(|v| !v.is_finite()) {
        return Err(failed(
            &args.task,
            format!("the simulation produced non-finite costs {numbers:?}"),
        ));
    }
    let table = trajectory_table(problem, a)?;
    let json = summary(problem, &args.trajectory, result);

    let dir = &args.out;
    ensure_dir(dir)?;
    let strain_points: Vec<(f64, f64)> = a.samples.iter().map(|s| (s.t, s.strain_energy)).collect();
    let strain_svg = dir.join("strain_energy.svg");
    let strain_tmp = draw_to_temp(&strain_svg, |p| {
        line_chart(
            p,
            &format!("{}: strain energy ({})", problem.task.name, args.trajectory),
            "t (s)",
            "strain energy (J)",
            &[Series::new("", strain_points)],
        )
    })?;
    let joint_series: Vec<Series> = problem
        .model
        .joint_names()
        .enumerate()
        .map(|(i, name)| {
            Series::new(
                name,
                a.samples
                    .iter()
                    .map(|s| (s.t, s.x[i].to_degrees()))
                    .collect(),
            )
        })
        .collect();
    let joints_svg = dir.join("joints.svg");
    let joints_tmp = match draw_to_temp(&joints_svg, |p| {
        line_chart(
            p,
            &format!("{}: joint angles ({})", problem.task.name, args.trajectory),
            "t (s)",
            "joint angle (°)",
            &joint_series,
        )
    }) {
        Ok(p) => p,
        Err(e) => {
            let _ = std::fs::remove_file(&strain_tmp);
            return Err(e);
        }
    };
    let written = table
        .write(&dir.join("trajectory.csv"))
        .and_then(|()| write_json(&dir.join("summary.json"), &json));
    let placed = written.and_then(|()| {
        for (tmp, path) in [(&strain_tmp, &strain_svg), (&joints_tmp, &joints_svg)] {
            std::fs::rename(tmp, path)
                .map_err(|e| CliError::Failed(format!("{}: cannot write: {e}", path.display())))?;
        }
        Ok(())
    });
    if placed.is_err() {
        let _ = std::fs::remove_file(&strain_tmp);
        let _ = std::fs::remove_file(&joints_tmp);
    }
    placed
}
