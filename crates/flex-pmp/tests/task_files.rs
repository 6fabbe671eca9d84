//! Task files: the six benchmark tasks load with the angles, times and weights of
//! docs/benchmarks.md (in radians), and every broken file under `tests/broken/tasks`
//! fails with the file, line and key its `.expected` sibling names.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use flex_multibody::file::overrides::Override;
use flex_multibody::file::{load_model, FileError};
use flex_pmp::task::{load_task, load_task_with, parse_task, IntegratorSettings, Task};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn task(name: &str) -> Task {
    load_task(&root().join("tasks").join(format!("{name}.toml"))).unwrap_or_else(|e| panic!("{e}"))
}

/// Degrees to radians round-off: one ulp of π.
const TOL: f64 = 1e-15;

fn assert_angles(got: &[f64], want_deg: &[f64]) {
    assert_eq!(got.len(), want_deg.len());
    for (g, w) in got.iter().zip(want_deg) {
        assert!(
            (g - w * PI / 180.0).abs() <= TOL,
            "{got:?} vs {want_deg:?}°"
        );
    }
}

/// (task, model, T s, N, α, β, γ, start°, goal°)
type Spec = (
    &'static str,
    &'static str,
    f64,
    usize,
    f64,
    f64,
    f64,
    &'static [f64],
    &'static [f64],
);

#[test]
fn benchmark_tasks_match_benchmarks() {
    let specs: [Spec; 5] = [
        (
            "remspatial",
            "remspatial",
            5.0,
            500,
            0.1,
            10.0,
            1e-10,
            &[-90.0, 0.0],
            &[90.0, 0.0],
        ),
        (
            "remgravity-slow",
            "remgravity",
            5.0,
            500,
            0.1,
            10.0,
            1e-10,
            &[-90.0, 0.0],
            &[90.0, 0.0],
        ),
        (
            "remgravity-fast",
            "remgravity",
            1.0,
            250,
            0.1,
            10.0,
            1e-10,
            &[-90.0, 0.0],
            &[90.0, 0.0],
        ),
        (
            "testbed-task1",
            "testbed",
            4.0,
            400,
            0.1,
            10.0,
            1e-10,
            &[0.0, 0.0],
            &[120.0, 0.0],
        ),
        (
            "testbed-task2",
            "testbed",
            4.0,
            400,
            0.1,
            10.0,
            1e-10,
            &[0.0, 90.0],
            &[120.0, 90.0],
        ),
    ];
    for (name, model, t, n, a, b, g, start, goal) in specs {
        let task = task(name);
        assert_eq!(task.name, name);
        assert_eq!((task.duration, task.knots), (t, n), "{name}");
        assert_eq!((task.alpha, task.beta, task.gamma), (a, b, g), "{name}");
        assert_angles(&task.start, start);
        assert_angles(&task.goal, goal);
        assert_eq!(task.locked, [false, false], "{name}");
        assert_eq!(task.moving_joints(), [0, 1], "{name}");
        assert_eq!(task.integrator, IntegratorSettings::default());
        let expected_model =
            load_model(&root().join("models").join(format!("{model}.toml"))).unwrap();
        assert_eq!(task.model, expected_model, "{name}");
        assert_eq!(
            task.model_path.file_name().unwrap(),
            format!("{model}.toml").as_str()
        );
    }
}

#[test]
fn laura_sara_locks_laura_and_the_wrist() {
    let t = task("laura-sara");
    assert_eq!((t.duration, t.knots), (1.0, 250));
    assert_eq!((t.alpha, t.beta, t.gamma), (0.1, 100.0, 1e-10));
    assert_eq!(t.locked, [true, true, false, false, true]);
    assert_eq!(t.moving_joints(), [2, 3]);
    assert_angles(&t.start, &[0.0, 0.0, -180.0, 0.0, 0.0]);
    assert_angles(&t.goal, &[0.0; 5]);
    assert_eq!(t.start[2], -PI);
}

#[test]
fn integrator_defaults_and_overrides() {
    let d = IntegratorSettings::default();
    assert_eq!((d.rtol, d.atol, d.max_steps), (1e-8, 1e-10, 200_000));
    assert_eq!(d.method, flex_cvode::Method::AdamsNewton);
    // parse_task resolves the model relative to the path it is given.
    let path = root().join("tasks/inline.toml");
    let text = r#"
model = "../models/remspatial.toml"
duration = 2
knots = 10
alpha = 1
beta = 1
gamma = 1
[start]
[goal]
elbow = 45
[integrator]
atol = 1e-6
"#;
    let t = parse_task(text, &path).unwrap();
    assert_eq!(t.name, "inline");
    assert_eq!(t.integrator.atol, 1e-6);
    assert_eq!((t.integrator.rtol, t.integrator.max_steps), (1e-8, 200_000));
    // Joints a table does not name are at 0.
    assert_angles(&t.start, &[0.0, 0.0]);
    assert_angles(&t.goal, &[0.0, 45.0]);
    assert_eq!(t.duration, 2.0);
    assert_eq!(t.integrator.method, flex_cvode::Method::AdamsNewton);
    // Each method's spelling; the other keys keep their defaults.
    for (name, method) in [
        ("bdf", flex_cvode::Method::Bdf),
        ("adams", flex_cvode::Method::Adams),
        ("adams-newton", flex_cvode::Method::AdamsNewton),
    ] {
        let text = text.replace("atol = 1e-6", &format!("method = \"{name}\""));
        let t = parse_task(&text, &path).unwrap();
        assert_eq!(t.integrator.method, method, "{name}");
        assert_eq!(t.integrator.atol, 1e-10, "{name}");
    }
}

/// `rest` defaults to the static equilibrium and `strain` to the total strain energy; both
/// spellings of each parse.
#[test]
fn rest_and_strain_defaults_and_choices() {
    use flex_pmp::task::{Rest, StrainMeasure};
    let path = root().join("tasks/inline.toml");
    let text = r#"
model = "../models/remgravity.toml"
duration = 2
knots = 10
alpha = 1
beta = 1
gamma = 1
[start]
[goal]
shoulder = 45
"#;
    let t = parse_task(text, &path).unwrap();
    assert_eq!(
        (t.rest, t.strain),
        (Rest::Equilibrium, StrainMeasure::Total)
    );
    for (rest, r) in [
        ("equilibrium", Rest::Equilibrium),
        ("undeformed", Rest::Undeformed),
    ] {
        for (strain, st) in [
            ("total", StrainMeasure::Total),
            ("dynamic", StrainMeasure::Dynamic),
        ] {
            let text = text.replace(
                "gamma = 1\n",
                &format!("gamma = 1\nrest = \"{rest}\"\nstrain = \"{strain}\"\n"),
            );
            let t = parse_task(&text, &path).unwrap();
            assert_eq!((t.rest, t.strain), (r, st), "{rest} {strain}");
        }
    }
}

/// Each non-empty line of `<name>.expected` must occur in the message; a first line starting
/// with ':' must directly follow the task file's path (so it pins the line and the key). An
/// expected text naming another file (an error in the model the task names) checks that file.
fn assert_expected(err: &FileError, file: &Path, expected_file: &Path) {
    let msg = err.to_string();
    let expected = std::fs::read_to_string(expected_file)
        .unwrap_or_else(|e| panic!("{}: {e}", expected_file.display()));
    let lines: Vec<&str> = expected.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(!lines.is_empty(), "{} is empty", expected_file.display());
    for (i, line) in lines.iter().enumerate() {
        let want = if i == 0 && line.starts_with(':') {
            assert_eq!(err.path, file);
            format!("{}{line}", file.display())
        } else {
            (*line).to_owned()
        };
        assert!(msg.contains(&want), "\n  got:  {msg}\n  want: {want}");
    }
    assert!(!msg.contains('\n'), "message spans lines: {msg}");
}

#[test]
fn broken_tasks_name_file_line_and_key() {
    let dir = root().join("tests/broken/tasks");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 15, "only {} broken tasks", files.len());
    for file in &files {
        let expected = file.with_extension("expected");
        assert!(
            expected.exists(),
            "{} has no .expected sibling",
            file.display()
        );
        match load_task(file) {
            Ok(_) => panic!("{} loaded without error", file.display()),
            Err(e) => assert_expected(&e, file, &expected),
        }
    }
}

#[test]
fn the_model_of_the_broken_tasks_is_valid() {
    // Otherwise every broken task would fail for the model's reason, not its own.
    let t = load_task(&root().join("tests/broken/tasks/models/limited.toml"));
    assert!(t.is_err(), "a model file is not a task file");
    let m = load_model(&root().join("tests/broken/tasks/models/limited.toml")).unwrap();
    assert_eq!(
        m.joints[0].limits,
        Some((-120f64.to_radians(), 120f64.to_radians()))
    );
}

#[test]
fn documented_task_example_loads() {
    let doc = std::fs::read_to_string(root().join("docs/model-format.md")).unwrap();
    // The task example is the first ```toml block of the task-file section.
    let block = doc
        .split("\n## Task file")
        .nth(1)
        .and_then(|section| section.split("```toml\n").nth(1))
        .and_then(|b| b.split("```").next())
        .unwrap();
    let t = parse_task(block, &root().join("tasks/example.toml")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(t.moving_joints(), [2, 3]);
    assert_angles(&t.start, &[0.0, 0.0, -180.0, 0.0, 0.0]);
    assert_eq!(t.integrator, IntegratorSettings::default());
}

/// Every prefix of a real task file (cut mid-key, mid-string, mid-table) gives a one-line error
/// naming the file, or a valid task — never a panic.
#[test]
fn truncated_task_files_never_panic() {
    let path = root().join("tasks/laura-sara.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut errors = 0;
    for cut in (0..text.len()).filter(|&i| text.is_char_boundary(i)) {
        if let Err(e) = parse_task(&text[..cut], &path) {
            errors += 1;
            let msg = e.to_string();
            assert!(msg.starts_with(&path.display().to_string()), "{msg}");
            assert!(!msg.contains('\n'), "{msg}");
        }
    }
    // Only prefixes that already hold every required key and table can load.
    assert!(errors > text.len() / 2, "{errors} errors of {}", text.len());
    assert!(parse_task(&text, &path).is_ok());
}

fn set(list: &[&str]) -> Vec<Override> {
    list.iter().map(|s| s.parse().unwrap()).collect()
}

/// `--set` overrides reach the task and, under `model.`, the model it names; everything else is
/// as loaded from the file.
#[test]
fn overrides_change_task_and_model_values() {
    let path = root().join("tasks/testbed-task1.toml");
    let plain = load_task(&path).unwrap();
    let t = load_task_with(
        &path,
        &set(&[
            "duration=3",
            "knots=31",
            "gamma=1e-9",
            "goal.shoulder=90",
            "integrator.rtol=1e-7",
            "model.joint[1].link.elements=2",
            "model.joint[1].link.hinge.stiffness=640",
        ]),
    )
    .unwrap();
    assert_eq!((t.duration, t.knots, t.gamma), (3.0, 31, 1e-9));
    assert!((t.goal[0] - PI / 2.0).abs() < TOL);
    assert_eq!(t.integrator.rtol, 1e-7);
    let (a, b) = (&plain.model.joints[1].link, &t.model.joints[1].link);
    match (a, b) {
        (
            flex_multibody::desc::LinkDesc::Flexible(a),
            flex_multibody::desc::LinkDesc::Flexible(b),
        ) => {
            assert_eq!((a.elements, b.elements), (1, 2));
            assert_eq!(b.hinge.as_ref().unwrap().stiffness, 640.0);
            assert_eq!(a.ei, b.ei);
        }
        _ => panic!("the testbed's elbow link is flexible"),
    }
    assert_eq!(
        (t.alpha, t.beta, &t.start),
        (plain.alpha, plain.beta, &plain.start)
    );
}

/// A bad override is an error naming its key and the `--set` it came from, with no line (the
/// value is not in the file).
#[test]
fn bad_overrides_name_the_key() {
    let path = root().join("tasks/testbed-task1.toml");
    for (o, key, what) in [
        ("durration=3", "durration", "unknown key"),
        ("knots=abc", "knots", "invalid type"),
        ("knots=-3", "knots", "invalid value"),
        ("duration=-1", "duration", "positive"),
        ("start.wrist=3", "start.wrist", "no joint"),
        (
            "model.joint[1].link.ei=x",
            "joint[1].link.ei",
            "invalid type",
        ),
        ("model.joint[5].name=x", "joint[5].name", "beyond"),
        (
            "integrator.method=rk4",
            "integrator.method",
            "must be one of",
        ),
    ] {
        let e = load_task_with(&path, &set(&[o])).unwrap_err();
        assert_eq!(e.key, key, "{o}: {e}");
        assert!(e.message.contains(&format!("--set {o}")), "{o}: {e}");
        assert!(e.message.contains(what), "{o}: {e}");
        assert_eq!(e.line, None, "{o}: {e}");
    }
}
