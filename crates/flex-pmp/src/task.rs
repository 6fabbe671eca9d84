//! Task files (TOML): a point-to-point maneuver of a model — start and goal joint angles,
//! duration, spline knots, objective weights and integrator tolerances (thesis §2.4, §3.2).
//!
//! Angles are written in degrees and held in radians. Errors are
//! [`FileError`]s naming the file, line and key; an error in the model file the task names
//! passes through unchanged, naming the model file. The format is documented in
//! `docs/model-format.md`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use flex_cvode::Method;
use flex_multibody::desc::ChainDesc;
use flex_multibody::file::limits::{read_input, MAX_TOML_BYTES};
use flex_multibody::file::overrides::{self, Override};
use flex_multibody::file::source::{KeyPath, Source};
use flex_multibody::file::{load_referenced_model_with, FileError};
use serde::Deserialize;

/// Default relative tolerance of the integrator.
pub const DEFAULT_RTOL: f64 = 1e-8;
/// Default absolute tolerance of the integrator.
pub const DEFAULT_ATOL: f64 = 1e-10;
/// Default limit on integrator steps per integration.
pub const DEFAULT_MAX_STEPS: usize = 200_000;
/// Default method of the forward simulation: Adams–Moulton with Newton iteration and the exact
/// Jacobian, the fastest of the three on every benchmark task at the default tolerances
/// (docs/performance.md, "Simulation").
pub const DEFAULT_METHOD: Method = Method::AdamsNewton;

/// Most interior knots of a task (`knots`, `--knots`): the optimiser's unknowns are knots ×
/// moving joints, and its dense quasi-Newton matrix grows as their square (2000 knots of three
/// joints: 290 MB).
pub const MAX_KNOTS: usize = 2000;
/// Longest maneuver, s (`duration`): the thesis's take 1–4 s; every sample, knot and control
/// period of a run scales with it.
pub const MAX_DURATION: f64 = 1000.0;
/// Loosest relative tolerance of the integrator: beyond 1 % the step-size control no longer
/// resolves the vibration the costs measure (at rtol = 1e10 the energy check fails by 100 %).
pub const MAX_RTOL: f64 = 1e-2;
/// Loosest absolute tolerance of the integrator (rad, m, and their rates).
pub const MAX_ATOL: f64 = 1e-2;
/// Most integrator steps per integration (`max_steps`).
pub const MAX_MAX_STEPS: usize = 10_000_000;

/// A knot count out of range ([`check_knots`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum KnotCountError {
    #[error("must be an integer ≥ 1 (interior spline knots), got {got}")]
    TooFew { got: usize },
    #[error("at most {max} interior spline knots, got {got}", max = MAX_KNOTS)]
    TooMany { got: usize },
}

/// Checks a knot count: between 1 and [`MAX_KNOTS`]; the error says what is wrong.
pub fn check_knots(knots: usize) -> Result<usize, KnotCountError> {
    if knots < 1 {
        Err(KnotCountError::TooFew { got: knots })
    } else if knots > MAX_KNOTS {
        Err(KnotCountError::TooMany { got: knots })
    } else {
        Ok(knots)
    }
}

/// The task-file spellings of the methods, in the order the error message lists them.
const METHOD_NAMES: [(&str, Method); 3] = [
    ("bdf", Method::Bdf),
    ("adams", Method::Adams),
    ("adams-newton", Method::AdamsNewton),
];

/// The elastic state a maneuver starts in and is asked to end in (task key `rest`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Rest {
    /// The static equilibrium under gravity at the start and goal joint angles (the beams'
    /// sag); the undeformed state where gravity does not load them.
    #[default]
    Equilibrium,
    /// q_e = 0 at both ends, whatever gravity does (the thesis's and benchmarks' convention,
    /// identical to `Equilibrium` on every benchmark task).
    Undeformed,
}

/// What the Strain term of J measures (task key `strain`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StrainMeasure {
    /// ½ q_eᵀ K_s q_e: the beams' whole strain energy, static sag included (thesis eq. 2.25).
    #[default]
    Total,
    /// ½ (q_e − q_e*)ᵀ K_s (q_e − q_e*), q_e* the static equilibrium at the current joint
    /// angles: the strain of the vibration about the quasi-static deflection only.
    Dynamic,
}

/// The task-file spellings of [`Rest`] and [`StrainMeasure`].
const REST_NAMES: [(&str, Rest); 2] = [
    ("equilibrium", Rest::Equilibrium),
    ("undeformed", Rest::Undeformed),
];
const STRAIN_NAMES: [(&str, StrainMeasure); 2] = [
    ("total", StrainMeasure::Total),
    ("dynamic", StrainMeasure::Dynamic),
];

/// A validated task.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// Task name: the task file's stem.
    pub name: String,
    /// The task file.
    pub path: PathBuf,
    /// The model file, resolved relative to the task file's directory.
    pub model_path: PathBuf,
    /// The validated model.
    pub model: ChainDesc,
    /// Start joint angles, rad, one per joint in chain order.
    pub start: Vec<f64>,
    /// Goal joint angles, rad, one per joint in chain order.
    pub goal: Vec<f64>,
    /// `locked[i]`: joint i is held at its start angle (= its goal angle) throughout.
    pub locked: Vec<bool>,
    /// Maneuver duration T, s (> 0).
    pub duration: f64,
    /// Number N of interior spline knots (≥ 1).
    pub knots: usize,
    /// Weight α of the final rigid-position error in P (thesis eq. 2.26), dimensionless (> 0).
    pub alpha: f64,
    /// Weight β of the final-state penalty P, dimensionless (> 0).
    pub beta: f64,
    /// Weight γ of the input cost R = γ T³ I, dimensionless (> 0).
    pub gamma: f64,
    /// The elastic start state and the elastic goal of the Final cost.
    pub rest: Rest,
    /// What the Strain cost measures.
    pub strain: StrainMeasure,
    /// Integrator tolerances and step limit.
    pub integrator: IntegratorSettings,
    /// PD joint-controller gains for experiments (optional `[controller]` table).
    pub controller: Option<ControllerGains>,
    /// Hard limits on joint rates, accelerations, torques and angles (optional `[limits]`
    /// table; empty without it), enforced by the optimiser ([`crate::limits`]).
    pub limits: Vec<crate::limits::Limit>,
    /// The model variants whose mean J the optimiser minimises (optional `[robust]` table,
    /// or `--robust`; [`crate::robust`]).
    pub robust: Option<crate::robust::Robust>,
}

/// PD gains of the joint controller (thesis §4.2.4, table 4.3), one per joint in chain order.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerGains {
    /// Proportional gains, N·m/rad (> 0).
    pub kp: Vec<f64>,
    /// Derivative gains, N·m·s/rad (≥ 0).
    pub kd: Vec<f64>,
}

/// Integrator settings of a task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegratorSettings {
    /// CVODE method of the forward simulation (task key `method`: "bdf", "adams" or
    /// "adams-newton"); the costate has its own (`optimize::costate_options`).
    pub method: Method,
    /// Relative tolerance (> 0).
    pub rtol: f64,
    /// Absolute tolerance, in the units of each state component (> 0).
    pub atol: f64,
    /// Maximum number of internal steps per integration (≥ 1).
    pub max_steps: usize,
}

impl Default for IntegratorSettings {
    fn default() -> Self {
        Self {
            method: DEFAULT_METHOD,
            rtol: DEFAULT_RTOL,
            atol: DEFAULT_ATOL,
            max_steps: DEFAULT_MAX_STEPS,
        }
    }
}

impl Task {
    /// Indices (chain order) of the joints that are not locked.
    pub fn moving_joints(&self) -> Vec<usize> {
        (0..self.locked.len())
            .filter(|&i| !self.locked[i])
            .collect()
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTask {
    model: Option<String>,
    duration: Option<f64>,
    knots: Option<usize>,
    alpha: Option<f64>,
    beta: Option<f64>,
    gamma: Option<f64>,
    rest: Option<String>,
    strain: Option<String>,
    locked: Option<Vec<String>>,
    start: Option<BTreeMap<String, f64>>,
    goal: Option<BTreeMap<String, f64>>,
    integrator: Option<RawIntegrator>,
    controller: Option<RawController>,
    limits: Option<crate::limits::RawLimits>,
    robust: Option<crate::robust::RawRobust>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawController {
    kp: Option<BTreeMap<String, f64>>,
    kd: Option<BTreeMap<String, f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawIntegrator {
    method: Option<String>,
    rtol: Option<f64>,
    atol: Option<f64>,
    max_steps: Option<usize>,
}

/// Reads and validates the task file at `path` and the model file it names.
pub fn load_task(path: &Path) -> Result<Task, FileError> {
    load_task_with(path, &[])
}

/// [`load_task`] with `overrides` applied: keys under `model.` to the model file the task
/// names, the others to the task file ([`flex_multibody::file::overrides`]). An error about an
/// overridden value names its `--set`.
pub fn load_task_with(path: &Path, overrides: &[Override]) -> Result<Task, FileError> {
    let text = read_input(path, MAX_TOML_BYTES, "task file")?;
    parse_task_with(&text, path, overrides)
}

/// Reads the file at `path` as a task file if it has a top-level `model` key (the model file a
/// task names), else as a model file: the model, and the task when it is one. Model files have
/// no such key, so this decides which loader's messages the user sees.
pub fn load_model_or_task(path: &Path) -> Result<(ChainDesc, Option<Task>), FileError> {
    load_model_or_task_with(path, &[])
}

/// [`load_model_or_task`] with `overrides`: for a task as [`load_task_with`], for a model file
/// every override applies to the model (with or without the `model.` prefix).
pub fn load_model_or_task_with(
    path: &Path,
    overrides: &[Override],
) -> Result<(ChainDesc, Option<Task>), FileError> {
    let text = read_input(path, MAX_TOML_BYTES, "model or task file")?;
    if has_top_level_model_key(&text) {
        let task = parse_task_with(&text, path, overrides)?;
        Ok((task.model.clone(), Some(task)))
    } else {
        let model = flex_multibody::file::parse_model_with(
            &text,
            path,
            &Override::for_model_file(overrides),
        )?;
        Ok((model, None))
    }
}

/// [`parse_task`] with `overrides` ([`load_task_with`]).
pub fn parse_task_with(text: &str, path: &Path, overrides: &[Override]) -> Result<Task, FileError> {
    let (own, model) = Override::split_model(overrides);
    let changed = overrides::apply(text, path, &own)?;
    parse_task_inner(&changed, path, &model).map_err(|e| {
        if e.path == path {
            overrides::attribute(e, &own)
        } else {
            e
        }
    })
}

/// Whether TOML text has a top-level `model` key: a key assignment before the first table
/// header.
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

/// Parses and validates task-file text; `path` locates the model file (relative paths are
/// relative to its directory) and names the task.
pub fn parse_task(text: &str, path: &Path) -> Result<Task, FileError> {
    parse_task_inner(text, path, &[])
}

fn parse_task_inner(
    text: &str,
    path: &Path,
    model_overrides: &[Override],
) -> Result<Task, FileError> {
    let src = Source::new(text, path);
    let raw: RawTask = src.deserialize()?;
    let root = KeyPath::root();

    let positive = |name: &str, v: Option<f64>, what: &str| -> Result<f64, FileError> {
        let k = root.key(name);
        let v = src.required(v, &k, what)?;
        src.positive(&k, v, "")
    };
    let duration = {
        let k = root.key("duration");
        let v = src.required(raw.duration, &k, "maneuver duration T, s > 0")?;
        let v = src.positive(&k, v, "s")?;
        if v > MAX_DURATION {
            return Err(src.error(
                &k,
                format!("at most {MAX_DURATION} s (the ceiling of a task), got {v} s"),
            ));
        }
        v
    };
    let knots = src.required(
        raw.knots,
        &root.key("knots"),
        "number of interior spline knots, integer ≥ 1",
    )?;
    check_knots(knots).map_err(|m| src.error(&root.key("knots"), m.to_string()))?;
    let alpha = positive(
        "alpha",
        raw.alpha,
        "weight α of the final position error, > 0",
    )?;
    let beta = positive("beta", raw.beta, "weight β of the final-state penalty, > 0")?;
    let gamma = positive("gamma", raw.gamma, "weight γ of the input cost, > 0")?;
    let rest = choice(&src, &root.key("rest"), raw.rest, &REST_NAMES)?.unwrap_or_default();
    let strain = choice(&src, &root.key("strain"), raw.strain, &STRAIN_NAMES)?.unwrap_or_default();
    let integrator = match raw.integrator {
        None => IntegratorSettings::default(),
        Some(ri) => {
            let k = root.key("integrator");
            let method =
                choice(&src, &k.key("method"), ri.method, &METHOD_NAMES)?.unwrap_or(DEFAULT_METHOD);
            let tolerance = |name: &str, v: f64, max: f64| -> Result<f64, FileError> {
                let v = src.positive(&k.key(name), v, "")?;
                if v > max {
                    return Err(src.error(
                        &k.key(name),
                        format!("must lie in (0, {max:e}], got {v:e}: a looser tolerance does not resolve the vibration"),
                    ));
                }
                Ok(v)
            };
            let rtol = tolerance("rtol", ri.rtol.unwrap_or(DEFAULT_RTOL), MAX_RTOL)?;
            let atol = tolerance("atol", ri.atol.unwrap_or(DEFAULT_ATOL), MAX_ATOL)?;
            let max_steps = ri.max_steps.unwrap_or(DEFAULT_MAX_STEPS);
            if !(1..=MAX_MAX_STEPS).contains(&max_steps) {
                return Err(src.error(
                    &k.key("max_steps"),
                    format!("must be an integer in [1, {MAX_MAX_STEPS}], got {max_steps}"),
                ));
            }
            IntegratorSettings {
                method,
                rtol,
                atol,
                max_steps,
            }
        }
    };

    let model_key = root.key("model");
    let model_name = src.required(
        raw.model,
        &model_key,
        "path of the model file, relative to this task file",
    )?;
    let (model_path, model) =
        load_referenced_model_with(&src, &model_key, &model_name, model_overrides)?;

    let names: Vec<&str> = model.joints.iter().map(|j| j.name.as_str()).collect();
    let joint_index = |key: &KeyPath, name: &str| -> Result<usize, FileError> {
        names.iter().position(|n| *n == name).ok_or_else(|| {
            src.error(
                key,
                format!(
                    "the model {} has no joint \"{name}\"; its joints are: {}",
                    model_path.display(),
                    names.join(", ")
                ),
            )
        })
    };

    let n = names.len();
    let mut locked = vec![false; n];
    for (i, name) in raw.locked.unwrap_or_default().iter().enumerate() {
        locked[joint_index(&root.key("locked").index(i), name)?] = true;
    }
    if locked.iter().all(|&l| l) {
        return Err(src.error(
            &root.key("locked"),
            "every joint is locked; at least one joint must move",
        ));
    }

    // Angles in degrees as written (0 for joints not named), to compare and report exactly.
    let angles =
        |table: &str, given: Option<BTreeMap<String, f64>>| -> Result<Vec<f64>, FileError> {
            let tk = root.key(table);
            let given = src.required(
                given,
                &tk,
                "table of joint angles in degrees by joint name; joints not named are at 0",
            )?;
            let mut deg = vec![0.0; n];
            for (name, &value) in &given {
                let k = tk.key(name);
                let i = joint_index(&k, name)?;
                deg[i] = src.finite(&k, value, "degrees")?;
                if let Some((lo, hi)) = model.joints[i].limits {
                    let rad = deg[i].to_radians();
                    if rad < lo || rad > hi {
                        return Err(src.error(
                            &k,
                            format!(
                                "{value}° is outside the limits [{}°, {}°] of joint \"{name}\"",
                                tidy_degrees(lo),
                                tidy_degrees(hi)
                            ),
                        ));
                    }
                }
            }
            Ok(deg)
        };
    let start_deg = angles("start", raw.start)?;
    let goal_deg = angles("goal", raw.goal)?;

    for i in (0..n).filter(|&i| locked[i]) {
        if start_deg[i] != goal_deg[i] {
            return Err(src.error(
                &root.key("goal").key(names[i]),
                format!(
                    "joint \"{}\" is locked, so its goal must equal its start ({}°), got {}°",
                    names[i], start_deg[i], goal_deg[i]
                ),
            ));
        }
    }
    if (0..n)
        .filter(|&i| !locked[i])
        .all(|i| start_deg[i] == goal_deg[i])
    {
        return Err(src.error(
            &root.key("goal"),
            "the goal equals the start on every moving joint: there is no maneuver to plan",
        ));
    }

    let limits = match raw.limits {
        Some(r) => crate::limits::parse_limits(
            &src,
            &root.key("limits"),
            r,
            &joint_index,
            &start_deg,
            &goal_deg,
        )?,
        None => Vec::new(),
    };
    let robust = raw
        .robust
        .map(|r| crate::robust::parse_robust(&src, &root.key("robust"), r, &model))
        .transpose()?;

    // Every joint needs both gains: on a real arm a locked joint is still held by its servo.
    let controller = match raw.controller {
        None => None,
        Some(rc) => {
            let ck = root.key("controller");
            let gains = |table: &str, given: Option<BTreeMap<String, f64>>, unit: &str| {
                let tk = ck.key(table);
                let given = src.required(
                    given,
                    &tk,
                    &format!("table of gains in {unit} by joint name"),
                )?;
                let mut out = vec![f64::NAN; n];
                for (name, &value) in &given {
                    let k = tk.key(name);
                    let i = joint_index(&k, name)?;
                    out[i] = if table == "kp" {
                        src.positive(&k, value, unit)?
                    } else {
                        src.non_negative(&k, value, unit)?
                    };
                }
                match out.iter().position(|v| v.is_nan()) {
                    Some(i) => Err(src.missing(
                        &tk.key(names[i]),
                        &format!("gain of joint \"{}\" in {unit}", names[i]),
                    )),
                    None => Ok(out),
                }
            };
            let kp = gains("kp", rc.kp, "N·m/rad")?;
            let kd = gains("kd", rc.kd, "N·m·s/rad")?;
            Some(ControllerGains { kp, kd })
        }
    };

    let name = path
        .file_stem()
        .map_or_else(|| "task".to_owned(), |s| s.to_string_lossy().into_owned());
    Ok(Task {
        name,
        path: path.to_owned(),
        model_path,
        model,
        start: start_deg.iter().map(|d| d.to_radians()).collect(),
        goal: goal_deg.iter().map(|d| d.to_radians()).collect(),
        locked,
        duration,
        knots,
        alpha,
        beta,
        gamma,
        rest,
        strain,
        integrator,
        controller,
        limits,
        robust,
    })
}

/// The value `names` gives the string at `key`, None if the key is absent; an error listing
/// the names for any other string.
fn choice<T: Copy>(
    src: &Source,
    key: &KeyPath,
    given: Option<String>,
    names: &[(&str, T)],
) -> Result<Option<T>, FileError> {
    let Some(name) = given else {
        return Ok(None);
    };
    match names.iter().find(|(n, _)| *n == name) {
        Some(&(_, v)) => Ok(Some(v)),
        None => {
            let list: Vec<String> = names.iter().map(|(n, _)| format!("\"{n}\"")).collect();
            Err(src.error(
                key,
                format!("must be one of {}, got \"{name}\"", list.join(", ")),
            ))
        }
    }
}

/// A limit, stored in radians, back in degrees without the round-off of the two conversions.
fn tidy_degrees(rad: f64) -> f64 {
    (rad.to_degrees() * 1e9).round() / 1e9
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
