//! Property tests of every input parser and of model building: whatever a file holds, reading
//! it returns a value or a located error, never a panic. Cases are the project's own files
//! mutated at random (numbers replaced by extreme ones, lines deleted, duplicated or swapped,
//! TOML and CSV fragments inserted, text truncated), so most of them get deep into the checks.
//!
//! Each property runs [`DEFAULT_CASES`] cases (the CI count); set `FLEX_FUZZ_CASES` for more,
//! e.g. the 100 000 per property the issue asks of a release run:
//!
//! ```sh
//! FLEX_FUZZ_CASES=100000 cargo test --release -p flex-experiment --test parsers_never_panic
//! ```

use flex_experiment::gauges::GaugeEstimator;
use flex_experiment::identify::analyse_record;
use flex_experiment::motion::MotionExperiment;
use flex_experiment::plant_file::{ideal_plant, parse_plant};
use flex_experiment::records::gauge_record;
use flex_experiment::trajectory::DesiredTrajectory;
use flex_multibody::file::{parse_model, FileError};
use flex_multibody::{GravityStiffness, Model};
use flex_pmp::formats::knots::{knots_csv, parse_knots};
use flex_pmp::formats::trajectory::joint_history;
use flex_pmp::formats::Table;
use flex_pmp::task::{parse_task, Task, MAX_KNOTS};
use proptest::prelude::*;
use proptest::test_runner::Config;
use std::path::{Path, PathBuf};

/// Cases per property when `FLEX_FUZZ_CASES` is not set.
const DEFAULT_CASES: u32 = 2000;

fn config() -> Config {
    let cases = std::env::var("FLEX_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(DEFAULT_CASES);
    Config {
        cases,
        // A failure is reported (and shrunk) here, not stored in the source tree.
        failure_persistence: None,
        ..Config::default()
    }
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap()
}

/// Numbers that probe the checks: zero, signs, the edges of f64, just over the ceilings.
const NUMBERS: [&str; 24] = [
    "0",
    "-0.0",
    "-1",
    "1",
    "2",
    "0.5",
    "1e-320",
    "1e308",
    "-1e308",
    "1e300",
    "nan",
    "inf",
    "-inf",
    "16",
    "17",
    "50",
    "51",
    "200",
    "2001",
    "1e9",
    "18446744073709551615",
    "-9223372036854775808",
    "3.0e-7",
    "90",
];

/// Fragments of TOML and CSV that open tables, break syntax or add keys.
const FRAGMENTS: [&str; 20] = [
    "[[joint]]\n",
    "[joint.link]\n",
    "[joint.link.hinge]\n",
    "[[joint.link.attachment]]\n",
    "type = \"flexible\"\n",
    "type = \"rigid\"\n",
    "elements = 50\n",
    "[integrator]\nrtol = 1e-3\n",
    "[controller]\n",
    "[sensors]\n",
    "[truth]\n\"elbow.elements\" = 50\n",
    "=",
    "\"",
    "[",
    ",",
    "\n",
    ",,\n",
    "t,t\n",
    "0,1,2,3,4,5,6,7\n",
    "\u{feff}",
];

/// One random edit of a text: (kind, position, choice).
type Edit = (u8, u32, u32);

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop::collection::vec((any::<u8>(), any::<u32>(), any::<u32>()), 1..6)
}

/// Byte ranges of the number-like tokens of `text`.
fn numbers_in(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit)) {
            let start = i;
            i += 1;
            while i < b.len() && matches!(b[i], b'0'..=b'9' | b'.' | b'e' | b'E' | b'+' | b'-') {
                i += 1;
            }
            out.push((start, i));
        } else {
            i += 1;
        }
    }
    out
}

/// `seed` with `edits` applied.
fn mutate(seed: &str, edits: &[Edit]) -> String {
    let mut text = seed.to_owned();
    for &(kind, pos, choice) in edits {
        let (pos, choice) = (pos as usize, choice as usize);
        let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
        match kind % 7 {
            0 | 1 => {
                let nums = numbers_in(&text);
                if !nums.is_empty() {
                    let (a, b) = nums[pos % nums.len()];
                    text.replace_range(a..b, NUMBERS[choice % NUMBERS.len()]);
                }
                continue;
            }
            2 if !lines.is_empty() => {
                lines.remove(pos % lines.len());
            }
            3 if !lines.is_empty() => {
                let l = lines[pos % lines.len()].clone();
                lines.insert(choice % (lines.len() + 1), l);
            }
            4 if !lines.is_empty() => {
                let n = lines.len();
                lines.swap(pos % n, choice % n);
            }
            5 => {
                let mut at = pos % (text.len() + 1);
                while !text.is_char_boundary(at) {
                    at -= 1;
                }
                text.insert_str(at, FRAGMENTS[choice % FRAGMENTS.len()]);
                continue;
            }
            _ => {
                let mut at = pos % (text.len() + 1);
                while !text.is_char_boundary(at) {
                    at -= 1;
                }
                text.truncate(at);
                continue;
            }
        }
        text = lines.join("\n");
        text.push('\n');
    }
    text
}

/// An error must name its file (its one-line form starts with the path).
fn check_error(e: &FileError, path: &Path) {
    let shown = e.to_string();
    assert!(
        shown.starts_with(&path.display().to_string()) && !e.message.is_empty(),
        "{shown}"
    );
}

/// A valid task with `n` interior knots (testbed task 1 with its knot count changed).
fn small_task(n: usize) -> Task {
    let text = read("tasks/testbed-task1.toml").replace("knots = 400", &format!("knots = {n}"));
    parse_task(&text, &root().join("tasks/small.toml")).unwrap()
}

/// The quintic of testbed task 1 as a trajectory file of 41 rows.
fn quintic_csv() -> String {
    let task = small_task(5);
    let d = DesiredTrajectory::quintic(&task.start, &task.goal, task.duration, 41);
    let mut text = String::from("t,q_shoulder,q_elbow,qd_shoulder,qd_elbow,u_shoulder,u_elbow\n");
    let u = d.u.as_ref().unwrap();
    for (k, t) in d.t.iter().enumerate() {
        text.push_str(&format!(
            "{t},{},{},{},{},{},{}\n",
            d.q[0][k], d.q[1][k], d.qd[0][k], d.qd[1][k], u[0][k], u[1][k]
        ));
    }
    text
}

/// Builds the model and evaluates what every command needs of it: the mass matrix at rest and
/// the natural modes (finite, positive and ascending when they exist).
fn build_and_check(desc: flex_multibody::desc::ChainDesc) {
    let joints = desc.joints.len();
    let model = Model::new(desc);
    assert_eq!(model.n_rigid(), joints);
    assert_eq!(model.n_coords(), model.n_rigid() + model.n_elastic());
    let mut ws = model.workspace();
    let zeros = vec![0.0; model.n_coords()];
    if let Ok((mass, _)) = model.mass_and_nonlinear(&mut ws, &zeros, &zeros) {
        assert_eq!(mass.nrows(), model.n_coords());
    }
    let q = vec![0.0; joints];
    if let Ok(modes) = model.natural_modes(&mut ws, &q, GravityStiffness::Include) {
        assert!(modes.frequencies_hz.windows(2).all(|w| w[0] <= w[1]));
        assert!(modes
            .frequencies_hz
            .iter()
            .all(|f| f.is_finite() && *f > 0.0));
    }
}

proptest! {
    #![proptest_config(config())]

    /// Model files, and building and evaluating the models they describe.
    #[test]
    fn model_files(seed in 0usize..3, e in edits()) {
        let name = ["models/testbed.toml", "models/remspatial.toml", "models/laura-sara.toml"][seed];
        let text = mutate(&read(name), &e);
        let path = root().join(name);
        match parse_model(&text, &path) {
            Ok(desc) => build_and_check(desc),
            Err(err) => check_error(&err, &path),
        }
    }

    /// Task files (their model is the project's).
    #[test]
    fn task_files(seed in 0usize..2, e in edits()) {
        let name = ["tasks/testbed-task1.toml", "tasks/remspatial.toml"][seed];
        let text = mutate(&read(name), &e);
        let path = root().join(name);
        match parse_task(&text, &path) {
            Ok(task) => {
                let m = task.model.joints.len();
                prop_assert!(task.start.len() == m && task.goal.len() == m);
                prop_assert!(task.knots >= 1 && task.knots <= MAX_KNOTS);
                prop_assert!(task.duration > 0.0 && task.duration.is_finite());
            }
            Err(err) => {
                // An error in the model file names the model file.
                if !err.path.ends_with("testbed.toml") && !err.path.ends_with("remspatial.toml") {
                    check_error(&err, &path);
                }
            }
        }
    }

    /// Plant files (their base model is the project's).
    #[test]
    fn plant_files(e in edits()) {
        let text = mutate(&read("plants/testbed.toml"), &e);
        let path = root().join("plants/testbed.toml");
        match parse_plant(&text, &path) {
            Ok(config) => {
                prop_assert!(config.period > 0.0 && config.period.is_finite());
                build_and_check(config.truth);
            }
            Err(err) => prop_assert!(!err.message.is_empty()),
        }
    }

    /// Knot files of a task with five interior knots.
    #[test]
    fn knot_files(e in edits()) {
        let task = small_task(5);
        let values: Vec<f64> = (0..10).map(|i| (i as f64 - 4.5) * 0.3).collect();
        let seed = knots_csv(&task, &values).unwrap();
        let text = mutate(&seed, &e);
        let path = root().join("knots.csv");
        match parse_knots(&text, &path, &task) {
            Ok(v) => prop_assert_eq!(v.len(), 10),
            Err(err) => check_error(&err, &path),
        }
    }

    /// Trajectory files, read as run-experiment reads them and checked against the task.
    #[test]
    fn trajectory_files(e in edits()) {
        let text = mutate(&quintic_csv(), &e);
        let path = root().join("trajectory.csv");
        let history = Table::parse(&text, &path)
            .and_then(|t| joint_history(&t, &["shoulder", "elbow"]));
        match history {
            Ok(h) => {
                prop_assert!(h.t.windows(2).all(|w| w[0] < w[1]));
                let desired = DesiredTrajectory::from_history(h);
                let task = small_task(5);
                let experiment = MotionExperiment::new(task.clone(), ideal_plant(&task.model)).unwrap();
                let _ = experiment.check_trajectory(&desired);
                let (mut q, mut qd) = ([0.0; 2], [0.0; 2]);
                desired.eval(1.3, &mut q, &mut qd);
            }
            Err(err) => check_error(&err, &path),
        }
    }

    /// Gauge-data records, read and analysed as identify does.
    #[test]
    fn gauge_records(e in edits()) {
        let seed: String = read("data/pluck.csv").lines().take(400).collect::<Vec<_>>().join("\n");
        let text = mutate(&seed, &e);
        let path = root().join("record.csv");
        match Table::parse(&text, &path) {
            Ok(table) => {
                if let Ok(rec) = gauge_record(table) {
                    let desc = flex_multibody::file::load_model(&root().join("models/testbed.toml")).unwrap();
                    let beam = Model::new(desc).beams()[0].fem;
                    let est = GaugeEstimator::new(beam, beam.length / 3.0, 2.0 * beam.length / 3.0).unwrap();
                    if let Ok(a) = analyse_record(&rec, &est) {
                        prop_assert!(a.peaks_hz.iter().all(|f| f.is_finite() && *f > 0.0));
                    }
                }
            }
            Err(err) => check_error(&err, &path),
        }
    }
}
