//! `flex animate RESULT_DIR [--out DIR] [--exaggeration F] [--snapshots N] [--task TASK]
//! [--set KEY=VALUE]...`: the manipulator moving along a result's trajectory.csv, with its
//! beams' deflection drawn to a stated exaggeration: `animation.html` (self-contained: inline
//! SVG and a few lines of JavaScript, nothing fetched) and `arm_snapshots.svg`/`.png`, the arm
//! at evenly spaced instants.
//!
//! The task (and so the model) is the one the result directory's summary.json names
//! (`task_file`, with its `set` overrides) — or, for a sub-directory of `flex compare`, the
//! compare.json above it — unless `--task` names another.

use crate::cancel::Cancel;
use crate::commands::SetArgs;
use crate::error::{CliError, CliResult};
use crate::output::{ensure_dir, write_atomic};
use crate::plot::arm::{animation_html, round_factor, ArmMotion, Pose, SnapshotStrip, View};
use crate::plot::Drawn;
use flex_multibody::file::overrides::Override;
use flex_multibody::Model;
use flex_pmp::formats::trajectory::configurations;
use flex_pmp::formats::Table;
use flex_pmp::task::{load_task_with, Task};
use std::path::{Path, PathBuf};

/// The options of `flex animate`.
#[derive(clap::Args)]
pub struct Args {
    /// A result directory with a trajectory.csv: of `flex simulate`, `flex optimize`, or a
    /// trajectory's sub-directory of `flex compare`.
    pub result: PathBuf,
    /// Output directory (default: RESULT_DIR).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Factor the elastic coordinates are multiplied by before drawing (1: to scale). Default:
    /// the largest 1, 2 or 5 × 10ᵏ that draws the largest deflection at most 8 % of the arm's
    /// length (at least 1).
    #[arg(long)]
    pub exaggeration: Option<f64>,
    /// Snapshots in arm_snapshots.svg, evenly spaced from t = 0 to T (≥ 2).
    #[arg(long, default_value_t = 8)]
    pub snapshots: usize,
    /// Task file (default: the one the result names).
    #[arg(long)]
    pub task: Option<PathBuf>,
    #[command(flatten)]
    pub overrides: SetArgs,
}

/// Animation frames per second of simulated time (played in real time).
const FPS: f64 = 30.0;
/// Frames at most, so that a long motion keeps the page small.
const MAX_FRAMES: usize = 600;
/// Largest drawn deflection, as a fraction of the arm's length, of the default exaggeration.
const DEFLECTION_SHARE: f64 = 0.08;

/// The task file and overrides recorded by the command that wrote `dir`.
fn recorded_task(dir: &Path) -> CliResult<(PathBuf, Vec<Override>)> {
    let candidates = [dir.join("summary.json"), dir.join("../compare.json")];
    for path in &candidates {
        let Ok(text) = std::fs::read_to_string(path) else {
            continue;
        };
        let v: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| CliError::Input(format!("{}: not JSON: {e}", path.display())))?;
        let Some(task) = v.get("task_file").and_then(|t| t.as_str()) else {
            continue;
        };
        let set = v
            .get("set")
            .and_then(|s| s.as_array())
            .map(|a| {
                a.iter()
                    .filter_map(|s| s.as_str())
                    .map(|s| {
                        s.parse::<Override>()
                            .map_err(|e| CliError::Input(format!("{}: set: {e}", path.display())))
                    })
                    .collect::<CliResult<Vec<_>>>()
            })
            .transpose()?
            .unwrap_or_default();
        return Ok((PathBuf::from(task), set));
    }
    Err(CliError::Input(format!(
        "{}: no summary.json (or ../compare.json) naming its task_file; give the task with --task",
        dir.display()
    )))
}

/// Points per beam element of the animation's shapes (the page draws at sub-pixel precision).
const FINE: usize = 10;
/// Points per beam element of the snapshots: plotters rounds every point to a whole pixel, so
/// closely spaced points on a panel a few hundred pixels wide would draw a straight beam jagged.
const COARSE: usize = 4;

/// Draws the model at configuration `q` (elastic coordinates already scaled) with `per_element`
/// points per beam element: every link's world points, m.
fn shape(
    model: &Model,
    ws: &mut flex_multibody::Workspace,
    q: &[f64],
    per_element: usize,
) -> CliResult<Vec<Vec<[f64; 3]>>> {
    (0..model.n_rigid())
        .map(|link| {
            let points = model
                .beams()
                .iter()
                .find(|b| b.link == link)
                .map_or(2, |b| per_element * b.fem.elements + 1);
            model
                .link_polyline(ws, q, link, points)
                .map(|pts| pts.iter().map(|p| [p.x, p.y, p.z]).collect())
                .map_err(|e| CliError::Failed(format!("the arm's shape: {e}")))
        })
        .collect()
}

fn scaled(q: &[f64], m: usize, factor: f64) -> Vec<f64> {
    q.iter()
        .enumerate()
        .map(|(i, &v)| if i < m { v } else { factor * v })
        .collect()
}

/// Runs `flex animate`.
pub fn run(args: Args, cancel: &Cancel) -> CliResult {
    if args.snapshots < 2 {
        return Err(CliError::Input(format!(
            "--snapshots: need at least 2 (t = 0 and t = T), got {}",
            args.snapshots
        )));
    }
    if let Some(f) = args.exaggeration {
        if !(f.is_finite() && f > 0.0) {
            return Err(CliError::Input(format!(
                "--exaggeration: must be a positive number, got {f}"
            )));
        }
    }
    let (task_path, mut set) = match &args.task {
        Some(t) => (t.clone(), Vec::new()),
        None => recorded_task(&args.result)?,
    };
    set.extend(args.overrides.set.iter().cloned());
    let task: Task = load_task_with(&task_path, &set)?;
    let traj_path = args.result.join("trajectory.csv");
    let table = Table::read(&traj_path)?;
    let conf = configurations(&table, &task.model)?;
    let model = Model::new(task.model.clone());
    let mut ws = model.workspace();
    let m = model.n_rigid();

    // World shapes of every row, undeflected and deflected, for the view and the factor.
    let rest: Vec<f64> = task
        .start
        .iter()
        .copied()
        .chain(std::iter::repeat_n(0.0, model.n_elastic()))
        .collect();
    let start_shape = shape(&model, &mut ws, &rest, COARSE)?;
    let length: f64 = start_shape
        .iter()
        .flat_map(|l| l.windows(2))
        .map(|w| dist(w[0], w[1]))
        .sum();
    let mut deflection = 0.0f64;
    let mut z_extent = 0.0f64;
    for q in &conf.q {
        let bent = shape(&model, &mut ws, q, FINE)?;
        let straight = shape(&model, &mut ws, &scaled(q, m, 0.0), FINE)?;
        for (a, b) in bent.iter().flatten().zip(straight.iter().flatten()) {
            deflection = deflection.max(dist(*a, *b));
            z_extent = z_extent.max(a[2].abs());
        }
    }
    let view = if z_extent <= 1e-9 * length {
        View::Top
    } else {
        View::SPATIAL
    };
    let factor = args
        .exaggeration
        .unwrap_or_else(|| round_factor(DEFLECTION_SHARE * length / deflection));
    let project = |s: Vec<Vec<[f64; 3]>>| -> Vec<Vec<(f64, f64)>> {
        s.into_iter()
            .map(|l| l.into_iter().map(|p| view.project(p)).collect())
            .collect()
    };
    let t_end = *conf.t.last().unwrap_or(&0.0);
    let row_at = |t: f64| -> usize {
        conf.t
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - t).abs().total_cmp(&(b.1 - t).abs()))
            .map_or(0, |(k, _)| k)
    };
    let mut pose_at = |k: usize, per_element: usize| -> CliResult<Pose> {
        Ok(Pose {
            t: conf.t[k],
            links: project(shape(
                &model,
                &mut ws,
                &scaled(&conf.q[k], m, factor),
                per_element,
            )?),
        })
    };
    let frames = ((t_end * FPS).round() as usize).clamp(2, MAX_FRAMES);
    let mut poses = Vec::with_capacity(frames + 1);
    for f in 0..=frames {
        poses.push(pose_at(row_at(t_end * f as f64 / frames as f64), FINE)?);
    }
    let mut snaps = Vec::with_capacity(args.snapshots);
    for s in 0..args.snapshots {
        snaps.push(pose_at(
            row_at(t_end * s as f64 / (args.snapshots - 1) as f64),
            COARSE,
        )?);
    }
    let goal: Vec<f64> = task
        .goal
        .iter()
        .copied()
        .chain(std::iter::repeat_n(0.0, model.n_elastic()))
        .collect();
    let ends = (
        Pose {
            t: 0.0,
            links: project(start_shape),
        },
        Pose {
            t: t_end,
            links: project(shape(&model, &mut ws, &goal, COARSE)?),
        },
    );
    let motion = |poses| ArmMotion {
        title: task.name.clone(),
        view,
        exaggeration: factor,
        poses,
        ends: Some(ends.clone()),
    };
    let (animation, strip) = (motion(poses), motion(snaps));

    let out = args.out.clone().unwrap_or_else(|| args.result.clone());
    cancel.check()?;
    ensure_dir(&out)?;
    let mut figures = Drawn::default();
    figures.add(
        out.join("arm_snapshots.svg"),
        &SnapshotStrip {
            motion: &strip,
            columns: 4,
        },
    )?;
    write_atomic(
        &out.join("animation.html"),
        animation_html(&animation, &traj_path.display().to_string()).as_bytes(),
    )?;
    figures.place()?;
    eprintln!(
        "{}: {} frames over {t_end} s, {}; largest deflection {deflection:.3e} m; wrote {}/animation.html and arm_snapshots.svg/.png",
        task.name,
        animation.poses.len(),
        animation.exaggeration_caption(),
        out.display()
    );
    Ok(())
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}
