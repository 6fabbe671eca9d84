//! `flex run-experiment TASK --trajectory FILE.csv --out DIR [--plant PLANT.toml]`: runs a
//! trajectory on the emulated testbed under the PD controller of thesis §4.2.4 and writes the
//! 100 Hz log, tracking errors, gauge-estimated strain energy and measured costs (§4.3.3–4.3.5).
//!
//! `flex run-experiment [TASK] --test pluck|strike|slap --out DIR [--plant PLANT.toml]`: a
//! free-vibration test with the motors off (§4.2.3), written as `DIR/<test>.csv` (t, M1, M2).

use crate::error::{CliError, CliResult};
use crate::output::{ensure_dir, write_atomic, write_json, Table};
use crate::plot::{line_chart, Series};
use flex_experiment::controller::{
    FeedForward, PdController, PdGains, SetPoints, THESIS_SET_POINTS,
};
use flex_experiment::emulated::{EmulatedConfig, EmulatedPlant, JointMode};
use flex_experiment::plant_file::{ideal_plant, load_plant};
use flex_experiment::records::{read_table, to_csv};
use flex_experiment::run::{analyse, run_trajectory};
use flex_experiment::trajectory::DesiredTrajectory;
use flex_experiment::vibration::{vibration_test, Excitation};
use flex_experiment::ExperimentError;
use flex_pmp::problem::Problem;
use flex_pmp::task::load_task;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// Task file (TOML); required with --trajectory. With --test it only supplies the model and
    /// joint angles when there is no --plant.
    pub task: Option<PathBuf>,
    /// Desired trajectory CSV (columns t, q_<joint> rad, qd_<joint> rad/s, optional u_<joint>).
    #[arg(long, conflicts_with = "test")]
    pub trajectory: Option<PathBuf>,
    /// Free-vibration test instead of a trajectory: pluck, strike or slap.
    #[arg(long)]
    pub test: Option<String>,
    /// Output directory (created if needed).
    #[arg(long)]
    pub out: PathBuf,
    /// Plant file (TOML, plants/*.toml); default: an ideal plant on the task's model.
    #[arg(long)]
    pub plant: Option<PathBuf>,
    /// Add computed-torque feed-forward from the planning model (beyond the thesis).
    #[arg(long)]
    pub feedforward: bool,
    /// Number of set points over the trajectory, linearly interpolated (thesis: 100).
    #[arg(long, default_value_t = THESIS_SET_POINTS)]
    pub set_points: usize,
    /// Seconds to keep logging after the task's duration (set points held at the goal).
    #[arg(long, default_value_t = 0.0)]
    pub settle: f64,
    /// Log / record rate, Hz (thesis: 100).
    #[arg(long, default_value_t = 100.0)]
    pub rate: f64,
    /// Length of a vibration record, s.
    #[arg(long, default_value_t = 20.0)]
    pub duration: f64,
}

/// Maps a library error to the binary's: bad input exits 2, a failed computation 1.
pub fn cli_error(e: ExperimentError) -> CliError {
    if e.is_input() {
        CliError::Input(e.to_string())
    } else {
        CliError::Failed(e.to_string())
    }
}

fn plant_config(
    args: &Args,
    fallback: Option<&flex_multibody::desc::ChainDesc>,
) -> CliResult<(EmulatedConfig, String)> {
    match (&args.plant, fallback) {
        (Some(p), _) => Ok((load_plant(p)?, p.display().to_string())),
        (None, Some(desc)) => Ok((ideal_plant(desc), "ideal".to_owned())),
        (None, None) => Err(CliError::Input(
            "--test needs a --plant file or a TASK whose model to use".into(),
        )),
    }
}

pub fn run(args: Args) -> CliResult {
    if !(args.rate.is_finite() && args.rate > 0.0) {
        return Err(CliError::Input(format!(
            "--rate must be positive, got {}",
            args.rate
        )));
    }
    match (&args.test, &args.trajectory) {
        (Some(test), _) => run_test(&args, test),
        (None, Some(traj)) => run_motion(&args, traj),
        (None, None) => Err(CliError::Input(
            "give --trajectory FILE.csv (with a TASK) or --test pluck|strike|slap".into(),
        )),
    }
}

fn run_test(args: &Args, test: &str) -> CliResult {
    let excitation: Excitation = test.parse().map_err(cli_error)?;
    let task = args.task.as_ref().map(|t| load_task(t)).transpose()?;
    let (config, _) = plant_config(args, task.as_ref().map(|t| &t.model))?;
    let q_r = match &task {
        Some(t) if t.start.len() == config.truth.joints.len() => t.start.clone(),
        _ => vec![0.0; config.truth.joints.len()],
    };
    let rec =
        vibration_test(&config, &q_r, excitation, args.duration, args.rate).map_err(cli_error)?;
    ensure_dir(&args.out)?;
    let mut header = vec!["t".to_owned()];
    header.extend(rec.names.iter().cloned());
    let rows = (0..rec.t.len()).map(|i| {
        let mut r = vec![rec.t[i]];
        r.extend(rec.moments.iter().map(|c| c[i]));
        r
    });
    let path = args.out.join(format!("{test}.csv"));
    write_atomic(&path, to_csv(&header, rows).as_bytes())?;
    println!(
        "{}: {} samples at {} Hz",
        path.display(),
        rec.t.len(),
        args.rate
    );
    Ok(())
}

fn run_motion(args: &Args, traj_path: &Path) -> CliResult {
    let task_path = args
        .task
        .as_ref()
        .ok_or_else(|| CliError::Input("--trajectory needs a TASK file".into()))?;
    if !(args.settle.is_finite() && args.settle >= 0.0) {
        return Err(CliError::Input(format!(
            "--settle must be ≥ 0 s, got {}",
            args.settle
        )));
    }
    let task = load_task(task_path)?;
    let (config, plant_name) = plant_config(args, Some(&task.model))?;
    let names: Vec<String> = task.model.joints.iter().map(|j| j.name.clone()).collect();
    let truth_names: Vec<String> = config.truth.joints.iter().map(|j| j.name.clone()).collect();
    if names != truth_names {
        return Err(CliError::Input(format!(
            "the plant's joints ({}) are not the task's ({})",
            truth_names.join(", "),
            names.join(", ")
        )));
    }
    let gains: PdGains = match (&task.controller, &config.gains) {
        (Some(g), _) => PdGains {
            kp: g.kp.clone(),
            kd: g.kd.clone(),
        },
        (None, Some(g)) => g.clone(),
        (None, None) => {
            return Err(CliError::Input(format!(
            "no PD gains: add a [controller] table (kp, kd by joint) to {} or to the plant file",
            task_path.display()
        )))
        }
    };
    let name_refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let traj = DesiredTrajectory::read(traj_path, &name_refs).map_err(cli_error)?;
    // The model strain energy of the trajectory file, when it has one (flex simulate writes it).
    let model_strain = read_table(traj_path).ok().and_then(|t| {
        Some(
            t.column("t")?
                .iter()
                .copied()
                .zip(t.column("strain_energy")?.iter().copied())
                .collect::<Vec<_>>(),
        )
    });
    let problem = Problem::new(task)
        .map_err(|e| CliError::Failed(format!("{}: {e}", task_path.display())))?;
    let points = SetPoints::sample(&traj, args.set_points).map_err(cli_error)?;
    let ff = if args.feedforward {
        Some(FeedForward::new(&problem.model, &traj, &points).map_err(cli_error)?)
    } else {
        None
    };
    let mut controller = PdController::new(gains, points, ff).map_err(cli_error)?;
    let mut plant = EmulatedPlant::new(config.clone(), &problem.task.start, JointMode::Driven)
        .map_err(cli_error)?;
    let started = Instant::now();
    let duration = problem.task.duration + args.settle;
    let log = run_trajectory(
        &mut plant,
        &mut controller,
        names.clone(),
        duration,
        1.0 / args.rate,
    )
    .map_err(cli_error)?;
    let wall = started.elapsed().as_secs_f64();
    let analysis = analyse(&problem, &log).map_err(cli_error)?;

    ensure_dir(&args.out)?;
    let mut table = Table::new(log.header());
    for r in log.row_values() {
        table.push(r);
    }
    table.write(&args.out.join("log.csv"))?;
    let (max_v, max_t) =
        analysis.strain_energy.iter().fold(
            (0.0_f64, 0.0),
            |acc, &(t, v)| if v > acc.0 { (v, t) } else { acc },
        );
    let summary = serde_json::json!({
        "task": problem.task.name,
        "trajectory": traj_path.display().to_string(),
        "plant": plant_name,
        "joints": names,
        "control_rate_hz": 1.0 / config.period,
        "log_rate_hz": args.rate,
        "set_points": args.set_points,
        "feedforward": args.feedforward,
        "duration_s": duration,
        "rk4_substeps_per_period": plant.substeps(),
        "wall_time_s": wall,
        "tracking_error": {
            "angle_deg": analysis.tracking.angle_deg,
            "rate_rad_s": analysis.tracking.rate_rad_s,
        },
        "strain_energy": { "max_j": max_v, "at_s": max_t },
        "cost": analysis.costs,
    });
    write_json(&args.out.join("summary.json"), &summary)?;

    // Fig. 4.10–4.12: model (commanded) and experimental (encoder differences) joint rates.
    let mut series = Vec::new();
    for (j, name) in names.iter().enumerate() {
        series.push(Series::new(
            format!("{name} model"),
            traj.t
                .iter()
                .copied()
                .zip(traj.qd[j].iter().copied())
                .collect(),
        ));
        series.push(Series::new(
            format!("{name} experiment"),
            analysis.rates_fd[j].clone(),
        ));
    }
    line_chart(
        &args.out.join("rates.svg"),
        &format!("{}: model and experimental joint rates", problem.task.name),
        "t (s)",
        "joint rate (rad/s)",
        &series,
    )?;
    // Fig. 4.14 (with fig. 4.13's model curve when the trajectory file carries it).
    let mut energy = vec![Series::new(
        "experiment (gauges, eq. 4.5)",
        analysis.strain_energy.clone(),
    )];
    if let Some(ms) = model_strain {
        energy.push(Series::new("model", ms));
    }
    line_chart(
        &args.out.join("strain_energy.svg"),
        &format!("{}: strain energy", problem.task.name),
        "t (s)",
        "strain energy (J)",
        &energy,
    )?;
    println!(
        "{}: max angle errors {:?} deg, strain cost {:.3e}, total {:.3e} ({wall:.2} s)",
        args.out.display(),
        analysis.tracking.angle_deg,
        analysis.costs.strain,
        analysis.costs.total
    );
    Ok(())
}
