//! Figures of simulated trajectories: `flex simulate`'s strain energy and joint angles, the
//! figures of an optimised motion (thesis §3.4, figs. 3.3–3.10), and `flex compare`'s strain
//! energies overlaid on a log axis (thesis fig. 4.13).

use super::{joint_colour, trajectory_colour, Axis, Drawn, LineChart, Marker, Series, PALETTE};
use crate::error::CliResult;
use crate::trajectory_out::Computed;
use flex_pmp::problem::Problem;
use flex_pmp::simulate::{Analysis, Sample};
use std::path::Path;

/// (t s, strain energy J) of every sample.
fn strain_energy(a: &Analysis) -> Vec<(f64, f64)> {
    a.samples.iter().map(|s| (s.t, s.strain_energy)).collect()
}

/// One curve per joint of `joints` (chain indices) of `f(sample, joint)` against t, each in
/// its joint's colour.
fn per_joint(
    problem: &Problem,
    a: &Analysis,
    joints: &[usize],
    f: impl Fn(&Sample, usize) -> f64,
) -> Vec<Series> {
    let names: Vec<&str> = problem.model.joint_names().collect();
    joints
        .iter()
        .map(|&j| {
            Series::new(
                names[j],
                a.samples.iter().map(|s| (s.t, f(s, j))).collect(),
                joint_colour(j),
            )
        })
        .collect()
}

/// `DIR/strain_energy.svg` and `DIR/joints.svg` (joint angles in degrees) of a simulation of
/// `problem` along the trajectory `label`, each with its PNG, drawn to temporary names.
pub fn simulation_figures(
    dir: &Path,
    problem: &Problem,
    analysis: &Analysis,
    label: &str,
) -> CliResult<Drawn> {
    let name = &problem.task.name;
    let mut drawn = Drawn::default();
    drawn.add(
        dir.join("strain_energy.svg"),
        &LineChart::new(
            format!("{name}: strain energy ({label})"),
            Axis::linear("t (s)"),
            Axis::linear("strain energy (J)"),
            vec![Series::new("", strain_energy(analysis), PALETTE[0])],
        ),
    )?;
    let all: Vec<usize> = (0..problem.model.n_rigid()).collect();
    drawn.add(
        dir.join("joints.svg"),
        &LineChart::new(
            format!("{name}: joint angles ({label})"),
            Axis::linear("t (s)"),
            Axis::linear("joint angle (°)"),
            per_joint(problem, analysis, &all, |s, j| s.x[j].to_degrees()),
        ),
    )?;
    Ok(drawn)
}

/// `path` (and its PNG): the strain energies of several trajectories of the task `task`
/// overlaid on a log axis (an optimum's is orders of magnitude below the others), one curve per
/// (label, analysis) in the label's colour ([`trajectory_colour`]), drawn to temporary names.
pub fn strain_energy_overlay(
    path: &Path,
    task: &str,
    runs: &[(&str, &Analysis)],
) -> CliResult<Drawn> {
    let series: Vec<Series> = runs
        .iter()
        .map(|(label, a)| Series::new(*label, strain_energy(a), trajectory_colour(label)))
        .collect();
    let mut drawn = Drawn::default();
    drawn.add(
        path.to_owned(),
        &LineChart::new(
            format!("{task}: strain energy"),
            Axis::linear("t (s)"),
            Axis::log("strain energy (J, log scale)"),
            series,
        ),
    )?;
    Ok(drawn)
}

/// The figures of thesis §3.4 (figs. 3.3–3.10) in `dir`, each with its PNG: joint path (the
/// first two moving joints, with start and goal) and path speed, joint angles, rates and
/// accelerations, elastic coordinates and strain energy; drawn to temporary names.
pub fn draw_figures(dir: &Path, problem: &Problem, sim: &Computed) -> CliResult<Drawn> {
    let a = &sim.analysis;
    let model = &problem.model;
    let (m, nc) = (model.n_rigid(), model.n_coords());
    let names: Vec<&str> = model.joint_names().collect();
    let elastic = flex_pmp::formats::trajectory::elastic_names(model.desc());
    let name = &problem.task.name;
    let moving = &problem.moving;
    let t_axis = || Axis::linear("t (s)");
    let mut figs: Vec<(&str, LineChart)> = vec![
        (
            "joint_angles.svg",
            LineChart::new(
                format!("{name}: joint angles"),
                t_axis(),
                Axis::linear("joint angle (°)"),
                per_joint(problem, a, moving, |s, j| s.x[j].to_degrees()),
            ),
        ),
        (
            "joint_rates.svg",
            LineChart::new(
                format!("{name}: joint rates"),
                t_axis(),
                Axis::linear("joint rate (rad/s)"),
                per_joint(problem, a, moving, |s, j| s.x[nc + j]),
            ),
        ),
        (
            "joint_accelerations.svg",
            LineChart::new(
                format!("{name}: joint accelerations"),
                t_axis(),
                Axis::linear("joint acceleration (rad/s²)"),
                per_joint(problem, a, moving, |s, j| s.u[j]),
            ),
        ),
        (
            "elastic.svg",
            LineChart::new(
                format!("{name}: elastic coordinates"),
                t_axis(),
                Axis::linear("elastic coordinate (m or rad)"),
                elastic
                    .iter()
                    .enumerate()
                    .map(|(e, en)| {
                        Series::new(
                            en.clone(),
                            a.samples.iter().map(|s| (s.t, s.x[m + e])).collect(),
                            PALETTE[e % PALETTE.len()],
                        )
                    })
                    .collect(),
            ),
        ),
        (
            "strain_energy.svg",
            LineChart::new(
                format!("{name}: strain energy"),
                t_axis(),
                Axis::linear("strain energy (J)"),
                vec![Series::new("", strain_energy(a), PALETTE[0])],
            ),
        ),
        (
            "path_speed.svg",
            LineChart::new(
                format!("{name}: path speed"),
                t_axis(),
                Axis::linear("joint-space path speed (rad/s)"),
                vec![Series::new(
                    "",
                    a.samples
                        .iter()
                        .map(|s| {
                            let v2: f64 = moving.iter().map(|&j| s.x[nc + j].powi(2)).sum();
                            (s.t, v2.sqrt())
                        })
                        .collect(),
                    PALETTE[0],
                )],
            ),
        ),
    ];
    if moving.len() >= 2 {
        let (i, j) = (moving[0], moving[1]);
        let deg = |s: &Sample| (s.x[i].to_degrees(), s.x[j].to_degrees());
        let pts: Vec<(f64, f64)> = a.samples.iter().map(deg).collect();
        let task = &problem.task;
        let ends = [
            Marker::Start((task.start[i].to_degrees(), task.start[j].to_degrees())),
            Marker::Goal((task.goal[i].to_degrees(), task.goal[j].to_degrees())),
        ];
        figs.push((
            "joint_path.svg",
            LineChart::new(
                format!("{name}: joint path"),
                Axis::linear(format!("{} (°)", names[i])),
                Axis::linear(format!("{} (°)", names[j])),
                vec![Series::new("path", pts, PALETTE[0])],
            )
            .with_markers(ends.to_vec()),
        ));
    }
    let mut drawn = Drawn::default();
    for (file, chart) in &figs {
        drawn.add(dir.join(file), chart)?;
    }
    Ok(drawn)
}
