//! `flex run-experiment TASK --trajectory FILE.csv --out DIR [--plant PLANT.toml]`: runs a
//! trajectory on the emulated testbed under the PD controller of thesis §4.2.4 and writes the
//! 100 Hz log, tracking errors, gauge-estimated strain energy and measured costs (§4.3.3–4.3.5).
//!
//! `flex run-experiment [TASK] --test pluck|strike|slap --out DIR [--plant PLANT.toml]`: a
//! free-vibration test with the motors off (§4.2.3), written as `DIR/<test>.csv` (t, M1, M2).

use crate::cancel::Cancel;
use crate::commands::SetArgs;
use crate::error::{CliError, CliResult};
use crate::output::{write_json, ResultDir, WriteTable};
use crate::plot::experiment::{joint_rates, strain_energy};
use crate::plot::Drawn;
use crate::progress::Progress;
use flex_experiment::controller::THESIS_SET_POINTS;
use flex_experiment::emulated::EmulatedConfig;
use flex_experiment::motion::{MotionExperiment, MotionOptions};
use flex_experiment::plant_file::{ideal_plant, load_plant};
use flex_experiment::trajectory::DesiredTrajectory;
use flex_experiment::vibration::{
    check_record_length as record_length, vibration_test_watched, Excitation,
};
use flex_pmp::formats::trajectory::read_joint_history;
use flex_pmp::task::load_task_with;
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
    /// Output directory (created if needed; replaced as a whole).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing --out that is not a flex result.
    #[arg(long)]
    pub force: bool,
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
    #[command(flatten)]
    pub overrides: SetArgs,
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

pub fn run(args: Args, cancel: &Cancel) -> CliResult {
    if !(args.rate.is_finite() && args.rate > 0.0) {
        return Err(CliError::Input(format!(
            "--rate must be positive, got {}",
            args.rate
        )));
    }
    match (&args.test, &args.trajectory) {
        (Some(test), _) => run_test(&args, test, cancel),
        (None, Some(traj)) => run_motion(&args, traj, cancel),
        (None, None) => Err(CliError::Input(
            "give --trajectory FILE.csv (with a TASK) or --test pluck|strike|slap".into(),
        )),
    }
}

fn run_test(args: &Args, test: &str, cancel: &Cancel) -> CliResult {
    let excitation: Excitation = test.parse()?;
    check_record_length(args.duration, args.rate)?;
    let task = args
        .task
        .as_ref()
        .map(|t| load_task_with(t, &args.overrides.set))
        .transpose()?;
    let (config, _) = plant_config(args, task.as_ref().map(|t| &t.model))?;
    let q_r = match &task {
        Some(t) if t.start.len() == config.truth.joints.len() => t.start.clone(),
        _ => vec![0.0; config.truth.joints.len()],
    };
    let out = ResultDir::create(&args.out, args.force, "run-experiment")?;
    let progress = Progress::new(format!("{test} test"));
    let rec = vibration_test_watched(
        &config,
        &q_r,
        excitation,
        args.duration,
        args.rate,
        &cancel.watch(&progress),
    )?;
    drop(progress);
    let name = format!("{test}.csv");
    rec.to_table().write(&out.join(&name))?;
    out.commit(cancel)?;
    println!(
        "{}: {} samples at {} Hz",
        args.out.join(name).display(),
        rec.t.len(),
        args.rate
    );
    Ok(())
}

fn run_motion(args: &Args, traj_path: &Path, cancel: &Cancel) -> CliResult {
    let task_path = args
        .task
        .as_ref()
        .ok_or_else(|| CliError::Input("--trajectory needs a TASK file".into()))?;
    let options = MotionOptions {
        set_points: args.set_points,
        feedforward: args.feedforward,
        settle: args.settle,
        log_rate: args.rate,
    };
    options.check()?;
    let task = load_task_with(task_path, &args.overrides.set)?;
    let (config, plant_name) = plant_config(args, Some(&task.model))?;
    let experiment = MotionExperiment::new(task, config)?;
    experiment.check_options(&options)?;
    let names = experiment.joint_names();
    let name_refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let history = read_joint_history(traj_path, &name_refs)?;
    // The model strain energy of the trajectory file, when it has one (flex simulate writes it).
    let model_strain: Option<Vec<(f64, f64)>> = history
        .strain_energy
        .as_ref()
        .map(|e| history.t.iter().copied().zip(e.iter().copied()).collect());
    let desired = DesiredTrajectory::from_history(history);
    experiment
        .check_trajectory(&desired)
        .map_err(|e| CliError::Input(format!("{}: {e}", traj_path.display())))?;
    let out = ResultDir::create(&args.out, args.force, "run-experiment")?;
    let started = Instant::now();
    let progress = Progress::new(format!("running {}", experiment.problem().task.name));
    let run = experiment.run_watched(&desired, &options, &cancel.watch(&progress))?;
    drop(progress);
    let wall = started.elapsed().as_secs_f64();
    let analysis = &run.analysis;
    let task = &experiment.problem().task;

    let mut figures = Drawn::default();
    figures.add(
        out.join("rates.svg"),
        &joint_rates(&task.name, &names, &desired, analysis),
    )?;
    figures.add(
        out.join("strain_energy.svg"),
        &strain_energy(&task.name, analysis, model_strain),
    )?;
    run.log.to_table().write(&out.join("log.csv"))?;
    let (max_v, max_t) = analysis.peak_strain_energy();
    let summary = serde_json::json!({
        "task": task.name,
        "task_file": task_path.display().to_string(),
        "set": args.overrides.texts(),
        "trajectory": traj_path.display().to_string(),
        "plant": plant_name,
        "joints": names,
        "control_rate_hz": 1.0 / experiment.config().period,
        "log_rate_hz": args.rate,
        "set_points": args.set_points,
        "feedforward": args.feedforward,
        "duration_s": run.duration,
        "rk4_substeps_per_period": run.substeps,
        "wall_s": wall,
        "tracking_error": analysis.tracking,
        "max_strain_energy": max_v,
        "max_strain_energy_at_s": max_t,
        "cost": analysis.costs,
    });
    write_json(&out.join("summary.json"), &summary)?;
    figures.place()?;
    out.commit(cancel)?;
    println!(
        "{}: max angle errors {:?} deg, strain cost {:.3e}, total {:.3e} ({wall:.2} s)",
        args.out.display(),
        analysis.tracking.angle_deg,
        analysis.costs.strain,
        analysis.costs.total
    );
    Ok(())
}

/// The vibration record's length × rate against its ceiling ([`record_length`]).
fn check_record_length(duration: f64, rate: f64) -> CliResult {
    record_length(duration, rate)
        .map(|_| ())
        .map_err(|e| CliError::Input(format!("--duration/--rate: {e}")))
}
