//! Trajectory results shared by `flex simulate`, `flex optimize` and `flex compare`: simulating
//! an input with its analysis, the trajectory.csv table, and figures drawn to temporary names.

use crate::error::{CliError, CliResult};
use crate::output::Table;
use flex_cvode::Integrator;
use flex_multibody::desc::{ChainDesc, LinkDesc};
use flex_pmp::input::JointInput;
use flex_pmp::problem::Problem;
use flex_pmp::simulate::{analyse, integrator_options, simulate, Analysis};
use std::path::{Path, PathBuf};

/// A computation error naming the file it concerns: exit code 1.
pub fn failed(path: &Path, e: impl std::fmt::Display) -> CliError {
    CliError::Failed(format!("{}: {e}", path.display()))
}

/// A finished simulation: its analysis and the integrator's counters.
pub struct Computed {
    pub analysis: Analysis,
    pub stats: flex_cvode::Stats,
}

pub fn compute<I: JointInput>(problem: &Problem, input: &I, samples: usize) -> CliResult<Computed> {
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
pub fn sample_times(t_end: f64, samples: usize) -> Vec<f64> {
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
/// (deflection and slope of node k = 1..elements, root to tip), or `<joint>_eta<k>` (modal
/// amplitude k = 1..modes) for a link that keeps `modes`.
pub fn elastic_names(desc: &ChainDesc) -> Vec<String> {
    let mut names = Vec::new();
    for j in &desc.joints {
        if let LinkDesc::Flexible(f) = &j.link {
            if f.hinge.is_some() {
                names.push(format!("{}_hinge", j.name));
            }
            match f.modes {
                // Modal amplitudes η_k (m), `<joint>_eta<k>`.
                Some(modes) => names.extend((1..=modes).map(|k| format!("{}_eta{k}", j.name))),
                None => {
                    for k in 1..=f.elements {
                        names.push(format!("{}_w{k}", j.name));
                        names.push(format!("{}_theta{k}", j.name));
                    }
                }
            }
        }
    }
    names
}

/// trajectory.csv's header: t, q_, qd_, u_ per joint, qe_, qed_ per elastic coordinate,
/// strain_energy, tau_ per joint, energy_residual.
pub fn header(desc: &ChainDesc) -> Vec<String> {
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

pub fn trajectory_table(problem: &Problem, analysis: &Analysis) -> CliResult<Table> {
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

/// Draws a figure to a temporary name beside `path`; the caller renames it into place once
/// every file has been produced, so a failure leaves no figure behind.
pub fn draw_to_temp(path: &Path, draw: impl FnOnce(&Path) -> CliResult) -> CliResult<PathBuf> {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp.{}", std::process::id()));
    let tmp = path.with_file_name(name);
    if let Err(e) = draw(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    Ok(tmp)
}

#[cfg(test)]
mod tests {
    use super::*;
    use flex_multibody::file::load_model;
    use flex_multibody::Model;
    use std::path::PathBuf;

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
