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

use crate::cancel::Cancel;
use crate::commands::SetArgs;
use crate::error::{CliError, CliResult};
use crate::output::{write_knots, ResultDir, WriteTable};
use crate::plot::coupling_map::{Figure, OverlayPath, Scale};
use crate::progress::Progress;
use flex_coupling::{
    check_ends, plan, CouplingError, CouplingMap, MapSpec, Metric, PathTrajectory, PlanOptions,
    PlannedPath, Speed,
};
use flex_multibody::desc::ChainDesc;
use flex_multibody::Model;
use flex_pmp::formats::trajectory::angle_column;
use flex_pmp::formats::Table;
use flex_pmp::spline::SplineBasis;
use flex_pmp::task::{load_model_or_task_with, Task};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The largest grid accepted along one joint: 2001² points take about a minute and 0.5 GB.
const MAX_GRID: usize = 2001;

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
    /// Joint paths to draw over the map (comma-separated or repeated): each a CSV with columns `q_<joint>` (rad; the
    /// trajectory.csv of `flex simulate` and `flex optimize`) or `q_<joint>_deg` (degrees; the
    /// planned_path.csv of this command) for both mapped joints.
    #[arg(long = "path", value_delimiter = ',')]
    pub paths: Vec<PathBuf>,
    /// Output directory (created if needed; replaced as a whole).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing --out that is not a flex result.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub overrides: SetArgs,
}

/// A model or a task, as the input file turned out to be.
struct Input {
    desc: ChainDesc,
    task: Option<Task>,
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

/// Reads the two mapped joints' columns of a path file: `q_<name>` (rad, a trajectory file)
/// or `q_<name>_deg` (degrees, planned_path.csv).
fn read_path(path: &Path, names: [&str; 2]) -> CliResult<OverlayPath> {
    let table = Table::read(path)?;
    let mut points = vec![[0.0; 2]; table.len()];
    for (k, name) in names.iter().enumerate() {
        let rad = angle_column(name);
        let deg = format!("{rad}_deg");
        let (column, factor) = match (table.column(&rad), table.column(&deg)) {
            (Some(c), _) => (c, 1.0),
            (None, Some(c)) => (c, 1f64.to_radians()),
            (None, None) => {
                return Err(table
                    .header_error(format!(
                        "no column `{rad}` (rad) or `{deg}` (degrees) for the mapped joint {name}"
                    ))
                    .into())
            }
        };
        for (p, v) in points.iter_mut().zip(column) {
            p[k] = v * factor;
        }
    }
    if points.is_empty() {
        return Err(table.file_error("the path has no rows").into());
    }
    // A trajectory file is usually `<run>/trajectory.csv`: name it by its run directory.
    let stem = path
        .file_stem()
        .map_or_else(|| "path".to_owned(), |s| s.to_string_lossy().into_owned());
    let label = match path.parent().and_then(|p| p.file_name()) {
        Some(dir) => format!("{}/{stem}", dir.to_string_lossy()),
        None => stem,
    };
    Ok(OverlayPath { label, points })
}

/// The planner's options from the command line (degrees converted to radians), checked.
fn plan_options(args: &Args) -> CliResult<PlanOptions> {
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
    Ok(PlanOptions {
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
    })
}

pub fn run(args: Args, cancel: &Cancel) -> CliResult {
    let (desc, task) = load_model_or_task_with(&args.input, &args.overrides.set)?;
    let input = Input { desc, task };
    let desc = &input.desc;
    let joints = parse_joints(&args.joints, desc)?;
    let names = joints.map(|j| desc.joints[j].name.as_str());
    let spec = MapSpec {
        joints,
        ranges: parse_ranges(args.range.as_deref(), joints, desc)?,
        grid: parse_grid(&args.grid)?,
        base: base_angles(args.at.as_deref(), joints, &input)?,
    };
    let options = plan_options(&args)?;
    let ends = input
        .task
        .as_ref()
        .map(|t| (spec.plane_point(&t.start), spec.plane_point(&t.goal)));
    let plan_task = if args.plan {
        let Some(task) = &input.task else {
            return Err(CliError::Input(format!(
                "--plan needs a task file (start and goal), but {} is a model file",
                args.input.display()
            )));
        };
        check_ends(&spec, &task.locked, &task.start, &task.goal).map_err(|e| match e {
            CouplingError::LockedJoint(j) => CliError::Input(format!(
                "--plan: joint {} is locked in the task, so there is no path to plan over it",
                desc.joints[j].name
            )),
            CouplingError::OutsideMap { what, point } => CliError::Input(format!(
                "--plan: the task's {what} ({:.3}°, {:.3}°) lies outside the map's range",
                point[0].to_degrees(),
                point[1].to_degrees()
            )),
            e => CliError::Input(format!("--plan: {e}")),
        })?;
        Some(task)
    } else {
        None
    };
    let drawn: Vec<OverlayPath> = args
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

    let grid = spec.grid;
    let out = ResultDir::create(&args.out, args.force, "coupling-map")?;
    let started = Instant::now();
    let progress = Progress::new("Coupling Map");
    let map =
        CouplingMap::compute_watched(&Model::new(desc.clone()), spec, &cancel.watch(&progress))
            .map_err(|e| CliError::Failed(format!("{}: {e}", args.input.display())))?;
    drop(progress);
    cancel.check()?;
    let map_seconds = started.elapsed().as_secs_f64();

    coupling_table(&map, names).write(&out.join("coupling.csv"))?;

    let planned = match (plan_task, ends) {
        (Some(task), Some((s, g))) => {
            let speed = match args.speed {
                SpeedArg::RestAtCorners => Speed::RestAtCorners,
                SpeedArg::Quintic => Speed::Quintic,
            };
            let path = plan(&map, s, g, &options)
                .map_err(|e| CliError::Failed(format!("planner: {e}")))?;
            cancel.check()?;
            write_plan(out.path(), &path, speed, task, names)?;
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
        }
        _ => None,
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
    crate::plot::save(&out.join("coupling_map.svg"), &figure)?;
    out.commit(cancel)?;
    let at = map.max_lambda_point();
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
    let basis = SplineBasis::new(task.duration, task.knots)
        .map_err(|e| CliError::Failed(format!("{}: {e}", task.path.display())))?;
    let values = history
        .accelerations_of(&basis.interior_knot_times(), &task.moving_joints())
        .map_err(|e| CliError::Failed(format!("planned path: {e}")))?;
    write_knots(&dir.join("planned_knots.csv"), task, &values)
}
