//! Trajectory results shared by `flex simulate`, `flex optimize` and `flex compare`: a
//! simulation with its analysis at the rows of trajectory.csv, and that table
//! ([`flex_pmp::formats::trajectory`]).

use crate::cancel::Cancel;
use crate::error::{CliError, CliResult};
use crate::progress::Progress;
use flex_pmp::formats::trajectory::sample_times;
use flex_pmp::formats::Table;
use flex_pmp::input::JointInput;
use flex_pmp::problem::Problem;
use flex_pmp::simulate::{simulate_and_analyse_watched, Analysis, Stats};
use std::path::Path;

/// A computation error naming the file it concerns: exit code 1.
pub fn failed(path: &Path, e: impl std::fmt::Display) -> CliError {
    CliError::Failed(format!("{}: {e}", path.display()))
}

/// A finished simulation: its analysis and the integrator's counters.
pub struct Computed {
    pub analysis: Analysis,
    pub stats: Stats,
}

/// Simulates `input` and analyses it at `samples` uniform times over [0, T], with progress on
/// stderr; stops with [`CliError::Interrupted`] when `cancel` is set.
pub fn compute<I: JointInput>(
    problem: &Problem,
    input: &I,
    samples: usize,
    cancel: &Cancel,
) -> CliResult<Computed> {
    cancel.check()?;
    let task_path = &problem.task.path;
    let times = sample_times(problem.task.duration, samples);
    let progress = Progress::new(format!("simulating {}", problem.task.name));
    let (analysis, stats) =
        simulate_and_analyse_watched(problem, input, &times, &cancel.watch(&progress))
            .map_err(|e| failed(task_path, e))?;
    cancel.check()?;
    if analysis.samples.len() != samples {
        return Err(CliError::Failed(format!(
            "{}: the analysis returned {} of {samples} sample rows",
            task_path.display(),
            analysis.samples.len()
        )));
    }
    Ok(Computed { analysis, stats })
}

/// trajectory.csv of an analysed simulation.
pub fn trajectory_table(problem: &Problem, analysis: &Analysis) -> CliResult<Table> {
    flex_pmp::formats::trajectory::trajectory_table(problem, analysis)
        .map_err(|e| failed(&problem.task.model_path, e))
}
