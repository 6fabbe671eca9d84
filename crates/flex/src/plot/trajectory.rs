//! Figures of simulated trajectories: `flex simulate`'s strain energy and joint angles, and
//! `flex compare`'s strain energies overlaid (thesis fig. 4.13).

use super::{line_chart, Drawn, Series};
use crate::error::CliResult;
use flex_pmp::problem::Problem;
use flex_pmp::simulate::Analysis;
use std::path::Path;

/// (t s, strain energy J) of every sample.
fn strain_energy(a: &Analysis) -> Vec<(f64, f64)> {
    a.samples.iter().map(|s| (s.t, s.strain_energy)).collect()
}

/// `DIR/strain_energy.svg` and `DIR/joints.svg` (joint angles in degrees) of a simulation of
/// `problem` along the trajectory `label`, drawn to temporary names.
pub fn simulation_figures(
    dir: &Path,
    problem: &Problem,
    analysis: &Analysis,
    label: &str,
) -> CliResult<Drawn> {
    let name = &problem.task.name;
    let mut drawn = Drawn::default();
    drawn.draw(dir.join("strain_energy.svg"), |p| {
        line_chart(
            p,
            &format!("{name}: strain energy ({label})"),
            "t (s)",
            "strain energy (J)",
            &[Series::new("", strain_energy(analysis))],
        )
    })?;
    let joints: Vec<Series> = problem
        .model
        .joint_names()
        .enumerate()
        .map(|(i, joint)| {
            Series::new(
                joint,
                analysis
                    .samples
                    .iter()
                    .map(|s| (s.t, s.x[i].to_degrees()))
                    .collect(),
            )
        })
        .collect();
    drawn.draw(dir.join("joints.svg"), |p| {
        line_chart(
            p,
            &format!("{name}: joint angles ({label})"),
            "t (s)",
            "joint angle (°)",
            &joints,
        )
    })?;
    Ok(drawn)
}

/// `path`: the strain energies of several trajectories of the task `task` overlaid, one curve
/// per (label, analysis), drawn to a temporary name.
pub fn strain_energy_overlay(
    path: &Path,
    task: &str,
    runs: &[(&str, &Analysis)],
) -> CliResult<Drawn> {
    let series: Vec<Series> = runs
        .iter()
        .map(|(label, a)| Series::new(*label, strain_energy(a)))
        .collect();
    let mut drawn = Drawn::default();
    drawn.draw(path.to_owned(), |p| {
        line_chart(
            p,
            &format!("{task}: strain energy"),
            "t (s)",
            "strain energy (J)",
            &series,
        )
    })?;
    Ok(drawn)
}
