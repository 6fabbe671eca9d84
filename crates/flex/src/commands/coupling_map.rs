//! `flex coupling-map MODEL|TASK --joints I,J [--range DEG:DEG,DEG:DEG] [--grid N[xM]]
//! [--at DEG,...] [--scale linear|log] [--plan] [--path FILE.csv ...] --out DIR`: the Coupling
//! Map of thesis §3.3 over two joints (figs. 3.5, 3.14, 3.24, 4.8), written as a CSV table and an
//! SVG figure, optionally with the path of least coupling between a task's start and goal.
//!
//! Files written in DIR: `coupling.csv` (every grid point: angles, the restricted Q̃, λ_max,
//! λ_min, the least-coupling direction), `coupling_map.svg`, and with `--plan`
//! `planned_path.csv` (the path, degrees) and `planned_knots.csv` (the joint accelerations of
//! the path followed with the quintic's speed, at the task's interior knots: a knot file for
//! `flex simulate --trajectory`).

use crate::error::{CliError, CliResult};
use crate::output::{ensure_dir, Table};
use flex_coupling::{
    plan, CouplingMap, MapSpec, Metric, PathTrajectory, PlanOptions, PlannedPath, Speed,
};
use flex_multibody::desc::ChainDesc;
use flex_multibody::file::load_model;
use flex_multibody::Model;
use flex_pmp::task::{load_task, Task};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The largest grid accepted along one joint: 2001² points take about a minute and 0.5 GB.
const MAX_GRID: usize = 2001;

/// Colour scale of the shading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Scale {
    /// λ_max / max λ_max, from 0 (white) to 1 (darkest).
    Linear,
    /// log10 λ_max over the six decades below the map's maximum (lower values are white).
    Log,
}

/// The speed profile of planned_knots.csv along the planned path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SpeedArg {
    /// A quintic per piece between the path's corners, at rest at each corner.
    RestAtCorners,
    /// One quintic over the whole path (its corners are then rounded by the smoothing).
    Quintic,
}

/// The planner's metric.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MetricArg {
    /// ∫ (λ_max + ε λ̂) ds: avoid dark regions whatever the direction of motion.
    LambdaMax,
    /// ∫ √(dᵀ (Q̃ + ε λ̂ I) d) ds for the direction of motion d: move along least-coupling lines.
    Directional,
}

#[derive(clap::Args)]
pub struct Args {
    /// Model file or task file (TOML). A task file (one with a top-level `model` key) names its
    /// model and gives the start and goal to mark and to plan between.
    pub input: PathBuf,
    /// The two joints to map: 1-based joint numbers in chain order, or joint names, e.g. `1,2`
    /// or `shoulder,elbow`. The first is the horizontal axis.
    #[arg(long, value_delimiter = ',', required = true)]
    pub joints: Vec<String>,
    /// Ranges in degrees, `MIN:MAX,MIN:MAX` (one range applies to both joints). Default: each
    /// joint's limits if the model gives them, else −180:180.
    #[arg(long, allow_hyphen_values = true)]
    pub range: Option<String>,
    /// Grid points, `N` for both joints or `NxM` (N along the first joint, M along the second),
    /// ends included; each between 2 and 2001.
    #[arg(long, default_value = "101")]
    pub grid: String,
    /// Angles in degrees of the joints not mapped (held there): one per other joint in chain
    /// order, or one per joint (the mapped joints' values are then ignored). Default: the task's
    /// start angles, or zero.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub at: Option<Vec<f64>>,
    /// Colour scale of the shading.
    #[arg(long, value_enum, default_value = "linear")]
    pub scale: Scale,
    /// Plan the path of least coupling from the task's start to its goal (needs a TASK).
    #[arg(long)]
    pub plan: bool,
    /// The planner's metric.
    #[arg(long, value_enum, default_value = "lambda-max")]
    pub metric: MetricArg,
    /// The planner's ε: the weight added everywhere, as a fraction of the map's largest λ_max.
    #[arg(long, default_value_t = PlanOptions::default().epsilon)]
    pub epsilon: f64,
    /// Half-width of the smoothing of the planned path between corners, degrees of joint-space
    /// arc length [default: 5.73 (0.1 rad)].
    #[arg(long)]
    pub smoothing: Option<f64>,
    /// The planned path has a corner where it turns by more than this many degrees within
    /// the planner's corner window (0.3 rad ≈ 17° of arc length, at least two grid cells) on
    /// either side.
    #[arg(long, default_value_t = PlanOptions::default().corner_angle.to_degrees())]
    pub corner_angle: f64,
    /// Speed along the planned path for planned_knots.csv.
    #[arg(long, value_enum, default_value = "rest-at-corners")]
    pub speed: SpeedArg,
    /// A joint path to draw over the map (repeatable): a CSV with columns `q_<joint>` (rad; the
    /// trajectory.csv of `flex simulate` and `flex optimize`) or `q_<joint>_deg` (degrees; the
    /// planned_path.csv of this command) for both mapped joints.
    #[arg(long = "path")]
    pub paths: Vec<PathBuf>,
    /// Output directory (created if needed).
    #[arg(long)]
    pub out: PathBuf,
}

/// A model or a task, as the input file turned out to be.
struct Input {
    desc: ChainDesc,
    task: Option<Task>,
}

/// Whether TOML text has a top-level `model` key (a task file): a key assignment before the
/// first table header. Model files have no such key, so this decides which loader's messages
/// the user sees.
fn has_top_level_model_key(text: &str) -> bool {
    for line in text.lines() {
        let line = line.trim_start();
        if line.starts_with('[') {
            return false;
        }
        if let Some((key, _)) = line.split_once('=') {
            let key = key.trim().trim_matches(|c| c == '"' || c == '\'');
            if key == "model" {
                return true;
            }
        }
    }
    false
}

fn load_input(path: &Path) -> CliResult<Input> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::Input(format!("{}: cannot read: {e}", path.display())))?;
    if has_top_level_model_key(&text) {
        let task = load_task(path)?;
        Ok(Input {
            desc: task.model.clone(),
            task: Some(task),
        })
    } else {
        Ok(Input {
            desc: load_model(path)?,
            task: None,
        })
    }
}

fn joint_list(desc: &ChainDesc) -> String {
    desc.joints
        .iter()
        .enumerate()
        .map(|(i, j)| format!("{} = {}", i + 1, j.name))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Parses `--joints`: two distinct joints by 1-based number or by name; 0-based indices.
fn parse_joints(given: &[String], desc: &ChainDesc) -> CliResult<[usize; 2]> {
    let m = desc.joints.len();
    if given.len() != 2 {
        return Err(CliError::Input(format!(
            "--joints: give exactly two joints (1-based numbers or names), got {}; the model's joints are {}",
            given.len(),
            joint_list(desc)
        )));
    }
    let mut out = [0; 2];
    for (k, g) in given.iter().enumerate() {
        let g = g.trim();
        out[k] = if let Ok(n) = g.parse::<i64>() {
            if n < 1 || n as usize > m {
                return Err(CliError::Input(format!(
                    "--joints: the model has no joint {n} (joints are numbered from 1): its joints are {}",
                    joint_list(desc)
                )));
            }
            n as usize - 1
        } else {
            desc.joints
                .iter()
                .position(|j| j.name == g)
                .ok_or_else(|| {
                    CliError::Input(format!(
                        "--joints: the model has no joint \"{g}\": its joints are {}",
                        joint_list(desc)
                    ))
                })?
        };
    }
    if out[0] == out[1] {
        return Err(CliError::Input(format!(
            "--joints: the two joints must differ (both are joint {} = {})",
            out[0] + 1,
            desc.joints[out[0]].name
        )));
    }
    Ok(out)
}

/// Parses `--range`: one or two `MIN:MAX` (degrees) → radians.
fn parse_ranges(
    given: Option<&str>,
    joints: [usize; 2],
    desc: &ChainDesc,
) -> CliResult<[(f64, f64); 2]> {
    let Some(text) = given else {
        return Ok(joints.map(|j| {
            desc.joints[j]
                .limits
                .unwrap_or((-std::f64::consts::PI, std::f64::consts::PI))
        }));
    };
    let parse_one = |s: &str| -> CliResult<(f64, f64)> {
        let bad = || {
            CliError::Input(format!(
                "--range: expected MIN:MAX in degrees, e.g. -180:180, got \"{s}\""
            ))
        };
        let (a, b) = s.split_once(':').ok_or_else(bad)?;
        let (min, max): (f64, f64) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        if !(min.is_finite() && max.is_finite()) {
            return Err(CliError::Input(format!("--range: \"{s}\" is not finite")));
        }
        if min >= max {
            return Err(CliError::Input(format!(
                "--range: the minimum must be below the maximum, got {min}° ≥ {max}° in \"{s}\""
            )));
        }
        Ok((min.to_radians(), max.to_radians()))
    };
    let parts: Vec<&str> = text.split(',').collect();
    match parts.as_slice() {
        [one] => {
            let r = parse_one(one)?;
            Ok([r, r])
        }
        [a, b] => Ok([parse_one(a)?, parse_one(b)?]),
        _ => Err(CliError::Input(format!(
            "--range: expected MIN:MAX or MIN:MAX,MIN:MAX (degrees), got \"{text}\""
        ))),
    }
}

/// Parses `--grid`: `N` or `NxM`, each in 2..=MAX_GRID.
fn parse_grid(text: &str) -> CliResult<[usize; 2]> {
    let bad = || {
        CliError::Input(format!(
            "--grid: expected N or NxM (grid points per joint), got \"{text}\""
        ))
    };
    let parts: Vec<&str> = text.split(['x', 'X']).collect();
    let nums: Vec<usize> = parts
        .iter()
        .map(|p| p.trim().parse::<usize>().map_err(|_| bad()))
        .collect::<CliResult<_>>()?;
    let grid = match nums.as_slice() {
        [n] => [*n, *n],
        [n, m] => [*n, *m],
        _ => return Err(bad()),
    };
    for n in grid {
        if n < 2 {
            return Err(CliError::Input(format!(
                "--grid: a map needs at least 2 grid points along each joint (both ends of its range), got {n}"
            )));
        }
        if n > MAX_GRID {
            return Err(CliError::Input(format!(
                "--grid: at most {MAX_GRID} points per joint, got {n}"
            )));
        }
    }
    Ok(grid)
}

/// The angles (rad) of every joint the map holds fixed.
fn base_angles(at: Option<&[f64]>, joints: [usize; 2], input: &Input) -> CliResult<Vec<f64>> {
    let m = input.desc.joints.len();
    let Some(at) = at else {
        return Ok(input
            .task
            .as_ref()
            .map_or_else(|| vec![0.0; m], |t| t.start.clone()));
    };
    if at.iter().any(|v| !v.is_finite()) {
        return Err(CliError::Input("--at: an angle is not finite".into()));
    }
    let others: Vec<usize> = (0..m).filter(|i| !joints.contains(i)).collect();
    let mut base = vec![0.0; m];
    if at.len() == m {
        for (b, a) in base.iter_mut().zip(at) {
            *b = a.to_radians();
        }
    } else if at.len() == others.len() {
        for (&i, a) in others.iter().zip(at) {
            base[i] = a.to_radians();
        }
    } else {
        return Err(CliError::Input(format!(
            "--at: give {} angles (the joints not mapped: {}) or {m} (every joint), got {}",
            others.len(),
            others
                .iter()
                .map(|&i| input.desc.joints[i].name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            at.len()
        )));
    }
    Ok(base)
}

/// A path read from a CSV file: its legend label and its points (q_i, q_j) in radians.
struct DrawnPath {
    label: String,
    points: Vec<[f64; 2]>,
}

/// Reads the two mapped joints' columns of a path CSV (`q_<name>` rad or `q_<name>_deg`).
fn read_path(path: &Path, names: [&str; 2]) -> CliResult<DrawnPath> {
    let file = path.display();
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::Input(format!("{file}: cannot read path file: {e}")))?;
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header = reader
        .headers()
        .map_err(|e| CliError::Input(format!("{file}: not a CSV file: {e}")))?
        .clone();
    let mut cols = [(0usize, 1.0f64); 2];
    for (k, name) in names.iter().enumerate() {
        let rad = format!("q_{name}");
        let deg = format!("q_{name}_deg");
        cols[k] = if let Some(c) = header.iter().position(|h| h == rad) {
            (c, 1.0)
        } else if let Some(c) = header.iter().position(|h| h == deg) {
            (c, 1f64.to_radians())
        } else {
            return Err(CliError::Input(format!(
                "{file}: no column `{rad}` (rad) or `{deg}` (degrees) for the mapped joint {name}"
            )));
        };
    }
    let mut points = Vec::new();
    for (row, rec) in reader.records().enumerate() {
        let line = row + 2;
        let rec = rec.map_err(|e| CliError::Input(format!("{file}:{line}: {e}")))?;
        let mut p = [0.0; 2];
        for k in 0..2 {
            let (c, factor) = cols[k];
            let cell = rec.get(c).unwrap_or("");
            let v: f64 = cell.parse().map_err(|_| {
                CliError::Input(format!(
                    "{file}:{line}: column `{}`: \"{cell}\" is not a number",
                    &header[c]
                ))
            })?;
            if !v.is_finite() {
                return Err(CliError::Input(format!(
                    "{file}:{line}: column `{}` is not finite",
                    &header[c]
                )));
            }
            p[k] = v * factor;
        }
        points.push(p);
    }
    if points.is_empty() {
        return Err(CliError::Input(format!("{file}: the path has no rows")));
    }
    // A trajectory file is usually `<run>/trajectory.csv`: name it by its run directory.
    let stem = path
        .file_stem()
        .map_or_else(|| "path".to_owned(), |s| s.to_string_lossy().into_owned());
    let label = match path.parent().and_then(|p| p.file_name()) {
        Some(dir) => format!("{}/{stem}", dir.to_string_lossy()),
        None => stem,
    };
    Ok(DrawnPath { label, points })
}

pub fn run(args: Args) -> CliResult {
    let input = load_input(&args.input)?;
    let desc = &input.desc;
    let joints = parse_joints(&args.joints, desc)?;
    let names = joints.map(|j| desc.joints[j].name.as_str());
    let ranges = parse_ranges(args.range.as_deref(), joints, desc)?;
    let grid = parse_grid(&args.grid)?;
    let base = base_angles(args.at.as_deref(), joints, &input)?;
    if !(args.epsilon.is_finite() && args.epsilon >= 0.0) {
        return Err(CliError::Input(format!(
            "--epsilon: must be a finite number ≥ 0, got {}",
            args.epsilon
        )));
    }
    let smoothing = args
        .smoothing
        .map_or(PlanOptions::default().smoothing, f64::to_radians);
    if !(smoothing.is_finite() && smoothing >= 0.0) {
        return Err(CliError::Input(format!(
            "--smoothing: must be a finite number of degrees ≥ 0, got {}",
            smoothing.to_degrees()
        )));
    }
    if !(args.corner_angle.is_finite() && args.corner_angle > 0.0) {
        return Err(CliError::Input(format!(
            "--corner-angle: must be a finite number of degrees > 0, got {}",
            args.corner_angle
        )));
    }
    let in_range = |q: [f64; 2]| (0..2).all(|k| q[k] >= ranges[k].0 && q[k] <= ranges[k].1);
    let ends = input.task.as_ref().map(|t| {
        (
            [t.start[joints[0]], t.start[joints[1]]],
            [t.goal[joints[0]], t.goal[joints[1]]],
        )
    });
    if args.plan {
        let Some(task) = &input.task else {
            return Err(CliError::Input(format!(
                "--plan needs a task file (start and goal), but {} is a model file",
                args.input.display()
            )));
        };
        if let Some(&j) = joints.iter().find(|&&j| task.locked[j]) {
            return Err(CliError::Input(format!(
                "--plan: joint {} is locked in the task, so there is no path to plan over it",
                desc.joints[j].name
            )));
        }
        let (s, g) = ends.unwrap_or_default();
        for (what, p) in [("start", s), ("goal", g)] {
            if !in_range(p) {
                return Err(CliError::Input(format!(
                    "--plan: the task's {what} ({:.3}°, {:.3}°) lies outside the map's range",
                    p[0].to_degrees(),
                    p[1].to_degrees()
                )));
            }
        }
    }
    let drawn: Vec<DrawnPath> = args
        .paths
        .iter()
        .map(|p| read_path(p, names))
        .collect::<CliResult<_>>()?;
    if let Some(task) = &input.task {
        let moving_elsewhere: Vec<&str> = (0..desc.joints.len())
            .filter(|i| !joints.contains(i) && task.start[*i] != task.goal[*i])
            .map(|i| desc.joints[i].name.as_str())
            .collect();
        if !moving_elsewhere.is_empty() {
            eprintln!(
                "note: the task also moves {} (not mapped); the map holds {} at the task's start",
                moving_elsewhere.join(", "),
                if moving_elsewhere.len() == 1 {
                    "it"
                } else {
                    "them"
                }
            );
        }
    }

    let model = Model::new(desc.clone());
    let spec = MapSpec {
        joints,
        ranges,
        grid,
        base,
    };
    let started = Instant::now();
    let map = CouplingMap::compute(&model, spec)
        .map_err(|e| CliError::Failed(format!("{}: {e}", args.input.display())))?;
    let map_seconds = started.elapsed().as_secs_f64();

    ensure_dir(&args.out)?;
    coupling_table(&map, names).write(&args.out.join("coupling.csv"))?;

    let planned = if args.plan {
        let task = input
            .task
            .as_ref()
            .ok_or_else(|| CliError::Failed("--plan without a task".into()))?;
        let (s, g) = ends.unwrap_or_default();
        let options = PlanOptions {
            metric: match args.metric {
                MetricArg::LambdaMax => Metric::LambdaMax,
                MetricArg::Directional => Metric::Directional,
            },
            epsilon: args.epsilon,
            smoothing,
            // One quintic cannot pass a sharp corner, so with it the corners are smoothed over.
            corner_angle: match args.speed {
                SpeedArg::RestAtCorners => args.corner_angle.to_radians(),
                SpeedArg::Quintic => std::f64::consts::PI,
            },
            ..PlanOptions::default()
        };
        let speed = match args.speed {
            SpeedArg::RestAtCorners => Speed::RestAtCorners,
            SpeedArg::Quintic => Speed::Quintic,
        };
        let path =
            plan(&map, s, g, &options).map_err(|e| CliError::Failed(format!("planner: {e}")))?;
        write_plan(&args.out, &path, speed, task, names)?;
        eprintln!(
            "planned path: length {:.2}°, {} corner(s), coupling cost {:.4e} (grid path {:.4e}) against {:.4e} along the straight line ({:.1} %)",
            flex_coupling::plan::arc_length(&path.points).to_degrees(),
            path.corners.len(),
            path.cost,
            path.graph_cost,
            path.straight_cost,
            100.0 * path.cost / path.straight_cost
        );
        Some(path)
    } else {
        None
    };

    let figure = Figure {
        map: &map,
        model_name: &desc.name,
        names,
        scale: args.scale,
        ends,
        planned: planned.as_ref(),
        drawn: &drawn,
    };
    figure::draw(&args.out.join("coupling_map.svg"), &figure)?;
    let (imax, _) =
        map.lambda_max()
            .iter()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |best, (i, &v)| {
                if v > best.1 {
                    (i, v)
                } else {
                    best
                }
            });
    let at = map.coord(imax % grid[0], imax / grid[0]);
    eprintln!(
        "{}: {}×{} map of ({}, {}) in {:.3} s; max λ_max {:.6e} at ({:.2}°, {:.2}°); wrote {}",
        desc.name,
        grid[0],
        grid[1],
        names[0],
        names[1],
        map_seconds,
        map.max_lambda(),
        at[0].to_degrees(),
        at[1].to_degrees(),
        args.out.display()
    );
    Ok(())
}

/// coupling.csv: one row per grid point, q_i fastest.
fn coupling_table(map: &CouplingMap, names: [&str; 2]) -> Table {
    let [a, b] = names;
    let mut table = Table::new(vec![
        format!("q_{a}_deg"),
        format!("q_{b}_deg"),
        "lambda_max".into(),
        "lambda_min".into(),
        "direction_deg".into(),
        format!("dir_{a}"),
        format!("dir_{b}"),
        "direction_defined".into(),
        format!("Q_{a}_{a}"),
        format!("Q_{a}_{b}"),
        format!("Q_{b}_{b}"),
    ]);
    let [ni, nj] = map.grid();
    for bj in 0..nj {
        for ai in 0..ni {
            let idx = map.index(ai, bj);
            let q = map.coord(ai, bj);
            let d = map.directions()[idx];
            let m = map.matrices()[idx];
            table.push(vec![
                q[0].to_degrees(),
                q[1].to_degrees(),
                map.lambda_max()[idx],
                map.lambda_min()[idx],
                d[1].atan2(d[0]).to_degrees(),
                d[0],
                d[1],
                if map.direction_defined(idx) { 1.0 } else { 0.0 },
                m[0],
                m[1],
                m[2],
            ]);
        }
    }
    table
}

/// planned_path.csv (s, q_i, q_j in degrees, corner flag) and planned_knots.csv (the task's
/// moving joints' accelerations at its interior knots, rad/s², along the path with `speed`).
fn write_plan(
    dir: &Path,
    path: &PlannedPath,
    speed: Speed,
    task: &Task,
    names: [&str; 2],
) -> CliResult {
    let mut table = Table::new(vec![
        "s_deg".into(),
        format!("q_{}_deg", names[0]),
        format!("q_{}_deg", names[1]),
        "corner".into(),
    ]);
    let mut s = 0.0;
    for (k, p) in path.points.iter().enumerate() {
        if k > 0 {
            let r = path.points[k - 1];
            s += (p[0] - r[0]).hypot(p[1] - r[1]);
        }
        let corner = if path.corners.contains(&k) { 1.0 } else { 0.0 };
        table.push(vec![
            s.to_degrees(),
            p[0].to_degrees(),
            p[1].to_degrees(),
            corner,
        ]);
    }
    table.write(&dir.join("planned_path.csv"))?;

    let history = PathTrajectory::from_plan(path, speed, &task.start, &task.goal, task.duration)
        .map_err(|e| CliError::Failed(format!("planned path: {e}")))?;
    let moving = task.moving_joints();
    let n = task.knots;
    let times: Vec<f64> = (1..=n)
        .map(|k| task.duration * k as f64 / (n + 1) as f64)
        .collect();
    let values = history
        .accelerations_of(&times, &moving)
        .map_err(|e| CliError::Failed(format!("planned path: {e}")))?;
    let mut header = vec!["t".to_owned()];
    header.extend(moving.iter().map(|&i| task.model.joints[i].name.clone()));
    let mut knots = Table::new(header);
    for (k, &t) in times.iter().enumerate() {
        let mut row = vec![t];
        row.extend_from_slice(&values[k * moving.len()..(k + 1) * moving.len()]);
        knots.push(row);
    }
    knots.write(&dir.join("planned_knots.csv"))
}

/// Everything the figure shows.
struct Figure<'a> {
    map: &'a CouplingMap,
    model_name: &'a str,
    names: [&'a str; 2],
    scale: Scale,
    ends: Option<([f64; 2], [f64; 2])>,
    planned: Option<&'a PlannedPath>,
    drawn: &'a [DrawnPath],
}

/// The SVG figure: shading, colour bar, least-coupling segments, start/goal, paths.
mod figure {
    use super::{Figure, Scale};
    use crate::error::{CliError, CliResult};
    use plotters::prelude::*;
    use std::path::Path;

    /// Colour levels of the shading: enough for a smooth-looking bar, few enough that runs of
    /// equal colour merge into one rectangle (keeping a 201 × 201 map well under 5 MB).
    const LEVELS: usize = 64;
    /// Decades shown by the log scale.
    const LOG_DECADES: f64 = 6.0;
    /// Stops of the white-to-dark-blue shading (darker = more coupling, as in the thesis).
    const STOPS: [(u8, u8, u8); 5] = [
        (255, 255, 255),
        (198, 219, 239),
        (107, 174, 214),
        (33, 113, 181),
        (8, 48, 107),
    ];
    /// Path colours, chosen to stand out on blue: the planned path first.
    const PATH_COLOURS: [RGBColor; 6] = [
        RGBColor(214, 39, 40),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(227, 119, 194),
        RGBColor(140, 86, 75),
    ];
    /// Least-coupling segments per axis (about).
    const ARROWS: usize = 24;

    fn colour(t: f64) -> RGBColor {
        let x = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
        let k = (x.floor() as usize).min(STOPS.len() - 2);
        let f = x - k as f64;
        let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * f).round() as u8;
        let (a, b) = (STOPS[k], STOPS[k + 1]);
        RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
    }

    /// Shade fraction t ∈ [0, 1] of a λ_max value on the figure's scale.
    fn shade(v: f64, top: f64, scale: Scale) -> f64 {
        if top <= 0.0 {
            return 0.0;
        }
        match scale {
            Scale::Linear => v / top,
            Scale::Log => {
                let floor = top * 10f64.powf(-LOG_DECADES);
                ((v.max(floor) / floor).log10() / LOG_DECADES).clamp(0.0, 1.0)
            }
        }
    }

    fn level(t: f64) -> usize {
        ((t * (LEVELS - 1) as f64).round() as usize).min(LEVELS - 1)
    }

    pub(super) fn draw(path: &Path, fig: &Figure) -> CliResult {
        let fail =
            |e: String| CliError::Failed(format!("{}: cannot draw figure: {e}", path.display()));
        let map = fig.map;
        let spec = map.spec();
        let deg = |r: (f64, f64)| (r.0.to_degrees(), r.1.to_degrees());
        let (xr, yr) = (deg(spec.ranges[0]), deg(spec.ranges[1]));
        let root = SVGBackend::new(path, (1000, 820)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
        let (left, right) = root.split_horizontally(870);
        let mut chart = ChartBuilder::on(&left)
            .caption(
                format!(
                    "Coupling Map of {}: largest eigenvalue of Q̃ and least-coupling lines",
                    fig.model_name
                ),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(64)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(|e| fail(e.to_string()))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_desc(format!("{} (deg)", fig.names[0]))
            .y_desc(format!("{} (deg)", fig.names[1]))
            .draw()
            .map_err(|e| fail(e.to_string()))?;

        // Shading: node-centred cells, each row's runs of equal colour merged.
        let [ni, nj] = map.grid();
        let h = spec.spacing().map(f64::to_degrees);
        let top = map.max_lambda();
        let cell = |k: usize, a: usize| {
            let c = spec.axis_value(k, a).to_degrees();
            let (lo, hi) = if k == 0 { xr } else { yr };
            ((c - 0.5 * h[k]).max(lo), (c + 0.5 * h[k]).min(hi))
        };
        let mut rects = Vec::new();
        for b in 0..nj {
            let (y0, y1) = cell(1, b);
            let mut a = 0;
            while a < ni {
                let lv = level(shade(map.lambda_max()[map.index(a, b)], top, fig.scale));
                let mut end = a;
                while end + 1 < ni
                    && level(shade(
                        map.lambda_max()[map.index(end + 1, b)],
                        top,
                        fig.scale,
                    )) == lv
                {
                    end += 1;
                }
                let (x0, _) = cell(0, a);
                let (_, x1) = cell(0, end);
                let c = colour(lv as f64 / (LEVELS - 1) as f64);
                rects.push(Rectangle::new([(x0, y0), (x1, y1)], c.filled()));
                a = end + 1;
            }
        }
        chart.draw_series(rects).map_err(|e| fail(e.to_string()))?;

        // Least-coupling segments on a coarser lattice, of constant length on screen.
        let (px, py) = chart.plotting_area().get_pixel_range();
        let sx = (px.end - px.start) as f64 / (xr.1 - xr.0);
        let sy = (py.end - py.start) as f64 / (yr.1 - yr.0);
        let step = [ni, nj].map(|n| (n / ARROWS).max(1));
        let half_px = 0.35 * ((step[0] as f64 * h[0] * sx).min(step[1] as f64 * h[1] * sy));
        let mut segs = Vec::new();
        for b in (step[1] / 2..nj).step_by(step[1]) {
            for a in (step[0] / 2..ni).step_by(step[0]) {
                let idx = map.index(a, b);
                if !map.direction_defined(idx) {
                    continue;
                }
                let d = map.directions()[idx];
                let (dx, dy) = (d[0] * sx, d[1] * sy);
                let norm = dx.hypot(dy);
                if norm == 0.0 {
                    continue;
                }
                let (ex, ey) = (half_px * dx / norm / sx, half_px * dy / norm / sy);
                let c = map.coord(a, b).map(f64::to_degrees);
                let t = shade(map.lambda_max()[idx], top, fig.scale);
                let ink = if t > 0.55 { WHITE } else { BLACK };
                segs.push(PathElement::new(
                    vec![(c[0] - ex, c[1] - ey), (c[0] + ex, c[1] + ey)],
                    ink.stroke_width(1),
                ));
            }
        }
        chart
            .draw_series(segs)
            .map_err(|e| fail(e.to_string()))?
            .label("least-coupling direction")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(1)));

        // Paths: the planned one first, then the files in the order given.
        let mut colours = PATH_COLOURS.iter().cycle();
        let deg_pts = |pts: &[[f64; 2]]| {
            pts.iter()
                .map(|p| (p[0].to_degrees(), p[1].to_degrees()))
                .collect::<Vec<_>>()
        };
        let mut series: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
        if let Some(p) = fig.planned {
            let metric = match p.metric {
                flex_coupling::Metric::LambdaMax => "λ_max metric",
                flex_coupling::Metric::Directional => "directional metric",
            };
            series.push((format!("planned path ({metric})"), deg_pts(&p.points)));
        }
        for d in fig.drawn {
            series.push((d.label.clone(), deg_pts(&d.points)));
        }
        for (label, pts) in series {
            let c = *colours.next().unwrap_or(&PATH_COLOURS[0]);
            chart
                .draw_series(std::iter::once(PathElement::new(pts, c.stroke_width(3))))
                .map_err(|e| fail(e.to_string()))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3))
                });
        }
        if let Some(p) = fig.planned.filter(|p| !p.corners.is_empty()) {
            let corners: Vec<(f64, f64)> = p
                .corners
                .iter()
                .map(|&k| (p.points[k][0].to_degrees(), p.points[k][1].to_degrees()))
                .collect();
            let square = |c: (f64, f64)| {
                EmptyElement::at(c)
                    + Rectangle::new([(-5, -5), (5, 5)], WHITE.filled())
                    + Rectangle::new([(-5, -5), (5, 5)], PATH_COLOURS[0].stroke_width(2))
            };
            chart
                .draw_series(corners.into_iter().map(square))
                .map_err(|e| fail(e.to_string()))?
                .label("planned path's corners (rest points)")
                .legend(|(x, y)| {
                    EmptyElement::at((x + 9, y))
                        + Rectangle::new([(-5, -5), (5, 5)], WHITE.filled())
                        + Rectangle::new([(-5, -5), (5, 5)], PATH_COLOURS[0].stroke_width(2))
                });
        }
        if let Some((s, g)) = fig.ends {
            let s = (s[0].to_degrees(), s[1].to_degrees());
            let g = (g[0].to_degrees(), g[1].to_degrees());
            let ring = |c: (f64, f64)| {
                EmptyElement::at(c)
                    + Circle::new((0, 0), 7, WHITE.filled())
                    + Circle::new((0, 0), 7, BLACK.stroke_width(2))
            };
            let dot = |c: (f64, f64)| {
                EmptyElement::at(c)
                    + Circle::new((0, 0), 7, BLACK.filled())
                    + Circle::new((0, 0), 3, WHITE.filled())
            };
            chart
                .draw_series(std::iter::once(ring(s)))
                .map_err(|e| fail(e.to_string()))?
                .label("start")
                .legend(|(x, y)| {
                    EmptyElement::at((x + 9, y))
                        + Circle::new((0, 0), 6, WHITE.filled())
                        + Circle::new((0, 0), 6, BLACK.stroke_width(2))
                });
            chart
                .draw_series(std::iter::once(dot(g)))
                .map_err(|e| fail(e.to_string()))?
                .label("goal")
                .legend(|(x, y)| {
                    EmptyElement::at((x + 9, y))
                        + Circle::new((0, 0), 6, BLACK.filled())
                        + Circle::new((0, 0), 2, WHITE.filled())
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| fail(e.to_string()))?;

        colour_bar(&right, fig, top).map_err(fail)?;
        root.present().map_err(|e| fail(e.to_string()))?;
        Ok(())
    }

    /// The colour bar: λ_max on the figure's scale (log: the axis is log10 λ_max).
    fn colour_bar(
        area: &DrawingArea<SVGBackend, plotters::coord::Shift>,
        fig: &Figure,
        top: f64,
    ) -> Result<(), String> {
        let (lo, hi, desc) = match fig.scale {
            Scale::Linear => (0.0, if top > 0.0 { top } else { 1.0 }, "λ_max".to_owned()),
            Scale::Log => {
                let t = if top > 0.0 { top.log10() } else { 0.0 };
                (t - LOG_DECADES, t, "λ_max (log scale)".to_owned())
            }
        };
        let mut bar = ChartBuilder::on(area)
            .margin_top(46)
            .margin_bottom(60)
            .margin_right(30)
            .y_label_area_size(84)
            .set_label_area_size(LabelAreaPosition::Bottom, 0)
            .build_cartesian_2d(0.0..1.0, lo..hi)
            .map_err(|e| e.to_string())?;
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .set_tick_mark_size(LabelAreaPosition::Left, 6)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .y_desc(desc)
            .y_label_formatter(&|v| match fig.scale {
                Scale::Linear => format!("{v:.2e}"),
                Scale::Log => format!("{:.1e}", 10f64.powf(*v)),
            })
            .draw()
            .map_err(|e| e.to_string())?;
        let rects = (0..LEVELS).map(|k| {
            let (a, b) = (k as f64 / LEVELS as f64, (k + 1) as f64 / LEVELS as f64);
            Rectangle::new(
                [(0.0, lo + (hi - lo) * a), (1.0, lo + (hi - lo) * b)],
                colour(k as f64 / (LEVELS - 1) as f64).filled(),
            )
        });
        bar.draw_series(rects).map_err(|e| e.to_string())?;
        bar.draw_series(std::iter::once(Rectangle::new(
            [(0.0, lo), (1.0, hi)],
            BLACK.stroke_width(1),
        )))
        .map_err(|e| e.to_string())?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::has_top_level_model_key;

    /// A task's `model = ...` before any table marks a task; a model file's keys (and a `model`
    /// key inside a table) do not.
    #[test]
    fn detects_task_files_by_their_model_key() {
        assert!(has_top_level_model_key(
            "# c\nmodel = \"../models/a.toml\"\nduration = 1\n"
        ));
        assert!(has_top_level_model_key("\"model\"=\"x\""));
        assert!(!has_top_level_model_key(
            "name = \"a\"\ngravity = false\n[[joint]]\nmodel = 1\n"
        ));
        assert!(!has_top_level_model_key("modelling = 1\n"));
    }
}
