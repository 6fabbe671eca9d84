//! `flex simulate TASK --trajectory polynomial|FILE.csv --out DIR [--samples N]`: integrates a
//! task's dynamics along the quintic of thesis eq. (4.1) or along a knot file's splines, and
//! writes the trajectory, its costs and two figures.

use crate::error::{CliError, CliResult};
use crate::output::{ensure_dir, write_json, Table};
use crate::plot::{line_chart, Series};
use crate::trajectory_csv::read_knots;
use flex_cvode::Integrator;
use flex_multibody::desc::{ChainDesc, LinkDesc};
use flex_pmp::input::{JointInput, QuinticInput, SplineInput};
use flex_pmp::problem::Problem;
use flex_pmp::simulate::{analyse, integrator_options, simulate, Analysis};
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

fn failed(path: &Path, e: impl std::fmt::Display) -> CliError {
    CliError::Failed(format!("{}: {e}", path.display()))
}

/// A finished simulation: its analysis and the integrator's counters.
struct Computed {
    analysis: Analysis,
    stats: flex_cvode::Stats,
}

fn compute<I: JointInput>(problem: &Problem, input: &I, samples: usize) -> CliResult<Computed> {
    let t_end = problem.task.duration;
    let task_path = &problem.task.path;
    let mut integrator = Integrator::new(problem.model.n_state(), integrator_options(problem))
        .map_err(|e| failed(task_path, e))?;
    let solution = simulate(problem, input, &mut integrator).map_err(|e| failed(task_path, e))?;
    let times = sample_times(t_end, samples);
    let analysis = analyse(problem, &solution, input, &times).map_err(|e| failed(task_path, e))?;
    if analysis.samples.len() != samples {
        return Err(CliError::Failed(format!(
            "{}: the analysis returned {} of {samples} sample rows",
            task_path.display(),
            analysis.samples.len()
        )));
    }
    Ok(Computed {
        analysis,
        stats: *solution.stats(),
    })
}

/// `samples` times spaced uniformly over [0, T], the last exactly T.
fn sample_times(t_end: f64, samples: usize) -> Vec<f64> {
    let last = samples - 1;
    (0..samples)
        .map(|k| {
            if k == last {
                t_end
            } else {
                t_end * k as f64 / last as f64
            }
        })
        .collect()
}

/// Names of the elastic coordinates in the model's order: for each flexible link in chain
/// order, `<joint>_hinge` if it has a virtual hinge, then `<joint>_w<k>`, `<joint>_theta<k>`
/// (deflection and slope of node k = 1..elements, root to tip).
pub fn elastic_names(desc: &ChainDesc) -> Vec<String> {
    let mut names = Vec::new();
    for j in &desc.joints {
        if let LinkDesc::Flexible(f) = &j.link {
            if f.hinge.is_some() {
                names.push(format!("{}_hinge", j.name));
            }
            for k in 1..=f.elements {
                names.push(format!("{}_w{k}", j.name));
                names.push(format!("{}_theta{k}", j.name));
            }
        }
    }
    names
}

/// trajectory.csv's header: t, q_, qd_, u_ per joint, qe_, qed_ per elastic coordinate,
/// strain_energy, tau_ per joint, energy_residual.
fn header(desc: &ChainDesc) -> Vec<String> {
    let joints: Vec<&str> = desc.joints.iter().map(|j| j.name.as_str()).collect();
    let elastic = elastic_names(desc);
    let mut h = vec!["t".to_owned()];
    for prefix in ["q", "qd", "u"] {
        h.extend(joints.iter().map(|j| format!("{prefix}_{j}")));
    }
    for prefix in ["qe", "qed"] {
        h.extend(elastic.iter().map(|e| format!("{prefix}_{e}")));
    }
    h.push("strain_energy".to_owned());
    h.extend(joints.iter().map(|j| format!("tau_{j}")));
    h.push("energy_residual".to_owned());
    h
}

fn trajectory_table(problem: &Problem, analysis: &Analysis) -> CliResult<Table> {
    let model = &problem.model;
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let header = header(model.desc());
    if header.len() != 1 + 3 * m + 2 * s + 1 + m + 1 {
        return Err(CliError::Failed(format!(
            "{}: the model has {s} elastic coordinates, but its description names {}",
            problem.task.model_path.display(),
            elastic_names(model.desc()).len()
        )));
    }
    let mut table = Table::new(header);
    let nc = m + s;
    for sample in &analysis.samples {
        let x = &sample.x;
        let mut row = Vec::with_capacity(2 + 4 * m + 2 * s + 1);
        row.push(sample.t);
        row.extend_from_slice(&x[..m]);
        row.extend_from_slice(&x[nc..nc + m]);
        row.extend_from_slice(&sample.u);
        row.extend_from_slice(&x[m..nc]);
        row.extend_from_slice(&x[nc + m..]);
        row.push(sample.strain_energy);
        row.extend_from_slice(&sample.tau);
        row.push(sample.energy_residual);
        // Adding +0 turns −0 (a locked joint's quintic, 0·(−1)) into 0, which reads better.
        table.push(row.into_iter().map(|v| v + 0.0).collect());
    }
    Ok(table)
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
        "integrator": {
            "steps": st.steps,
            "rhs_evals": st.rhs_evals,
            "jac_evals": st.jac_evals,
        },
    })
}

/// Draws a figure to a temporary name beside `path`; the caller renames it into place once
/// every file has been produced, so a failure leaves no figure behind.
fn draw_to_temp(path: &Path, draw: impl FnOnce(&Path) -> CliResult) -> CliResult<PathBuf> {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp.{}", std::process::id()));
    let tmp = path.with_file_name(name);
    if let Err(e) = draw(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    Ok(tmp)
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

#[cfg(test)]
mod tests {
    use super::*;
    use flex_multibody::file::load_model;
    use flex_multibody::Model;

    fn model(name: &str) -> Model {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../models")
            .join(format!("{name}.toml"));
        Model::new(load_model(&path).unwrap())
    }

    /// The names follow the model's own coordinate layout: each beam's first coordinate (the
    /// model's `first_coord`) is named `<joint>_w1`, a hinge sits just before it.
    #[test]
    fn elastic_names_match_the_model_layout() {
        for name in ["remspatial", "laura-sara", "testbed"] {
            let model = model(name);
            let names = elastic_names(model.desc());
            assert_eq!(names.len(), model.n_elastic(), "{name}");
            let m = model.n_rigid();
            for beam in model.beams() {
                let joint = &model.desc().joints[beam.link].name;
                let first = beam.first_coord - m;
                assert_eq!(names[first], format!("{joint}_w1"), "{name}");
                assert_eq!(names[first + 1], format!("{joint}_theta1"), "{name}");
            }
        }
        let tb = elastic_names(model("testbed").desc());
        assert_eq!(tb, ["elbow_hinge", "elbow_w1", "elbow_theta1"]);
    }

    #[test]
    fn sample_times_are_uniform_and_end_exactly_at_t() {
        let t = sample_times(4.0, 7);
        assert_eq!(t.len(), 7);
        assert_eq!(t[0], 0.0);
        assert_eq!(t[6], 4.0);
        for w in t.windows(2) {
            assert!((w[1] - w[0] - 4.0 / 6.0).abs() <= 1e-15);
        }
    }
}
