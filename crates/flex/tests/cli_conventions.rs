//! Conventions every command shares, as a user meets them: `--set KEY=VALUE` overrides of
//! task and model values (a bad key or a wrong type exits 2 naming the key), `flex simulate
//! --knots` for a knot file of another knot count, `flex identify` without `--free`, comma
//! lists, shell completions and man pages, and `flex animate`.

use std::path::Path;

mod common;
use common::{flex, root, stderr, temp_dir};

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn ok(args: &[&str]) -> std::process::Output {
    let o = flex(args);
    assert_eq!(o.status.code(), Some(0), "flex {args:?}: {}", stderr(&o));
    o
}

/// Every command that reads a task or model takes `--set`; an unknown key or a value of the
/// wrong type exits 2 before any computation, naming the key and the `--set` it came from.
#[test]
fn bad_overrides_exit_2_naming_the_key_on_every_command() {
    let dir = temp_dir("set-bad");
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let task = "tasks/testbed-task1.toml";
    let model = "models/testbed.toml";
    let data = ["data/pluck.csv"];
    // (command and its arguments, task-or-model: the override key to break)
    let commands: Vec<(Vec<&str>, bool)> = vec![
        (vec!["modes", model], false),
        (
            vec!["simulate", task, "--trajectory", "polynomial", "--out", out],
            true,
        ),
        (vec!["optimize", task, "--out", out], true),
        (vec!["compare", task, "--out", out], true),
        (
            vec!["coupling-map", task, "--joints", "1,2", "--out", out],
            true,
        ),
        (
            vec!["run-experiment", task, "--test", "pluck", "--out", out],
            true,
        ),
        (
            vec!["identify", data[0], "--model", model, "--out", out],
            false,
        ),
        (vec!["animate", out, "--task", task], true),
    ];
    for (args, is_task) in &commands {
        let cases: Vec<(&str, &str)> = if *is_task {
            vec![
                ("durration=3", "durration"),
                ("knots=many", "knots"),
                ("model.joint[1].link.ei=stiff", "joint[1].link.ei"),
            ]
        } else {
            vec![("gravty=true", "gravty"), ("gravity=3", "gravity")]
        };
        for (set, key) in cases {
            let mut a = args.clone();
            a.extend(["--set", set]);
            let o = flex(&a);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "flex {a:?}: {err}");
            assert!(
                err.contains(&format!("{key}: --set {set}")),
                "flex {a:?}: the message names the key and the --set: {err}"
            );
        }
    }
    // Not KEY=VALUE at all: clap refuses it, also with exit 2.
    let o = flex(&["modes", model, "--set", "gravity"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("KEY=VALUE"), "{}", stderr(&o));
    assert!(!dir.join("out").exists(), "nothing is written");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Overrides change what is computed, and the result records them.
#[test]
fn overrides_change_the_task_and_the_model() {
    let dir = temp_dir("set-good");
    let out = dir.join("sim");
    ok(&[
        "simulate",
        "tasks/testbed-task1.toml",
        "--trajectory",
        "polynomial",
        "--samples",
        "11",
        "--set",
        "duration=2",
        "--set",
        "model.joint[1].link.elements=2",
        "--out",
        out.to_str().unwrap(),
    ]);
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.contains("qe_elbow_w2"), "two elements: {header}");
    let last = csv.lines().last().unwrap();
    assert!(
        last.starts_with("2,") || last.starts_with("2.0"),
        "T = 2 s: {last}"
    );
    let s = json(&out.join("summary.json"));
    assert_eq!(s["task_file"], "tasks/testbed-task1.toml");
    assert_eq!(
        s["set"],
        serde_json::json!(["duration=2", "model.joint[1].link.elements=2"])
    );
    // The same on a model file: more elements, more modes.
    let o = ok(&[
        "modes",
        "models/testbed.toml",
        "--set",
        "joint[1].link.elements=2",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["frequencies_hz"].as_array().unwrap().len(), 5);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `flex optimize --knots 15` writes a knot file for 15 knots; `flex simulate --knots 15`
/// reads it back (and reproduces the optimiser's costs), while without `--knots` it is refused
/// against the task's 400.
#[test]
fn simulate_takes_the_knot_count_of_the_knot_file() {
    let dir = temp_dir("knots");
    let opt = dir.join("opt");
    let sim = dir.join("sim");
    ok(&[
        "optimize",
        "tasks/testbed-task1.toml",
        "--knots",
        "15",
        "--max-iters",
        "3",
        "--out",
        opt.to_str().unwrap(),
    ]);
    let knots = opt.join("knots.csv");
    let o = flex(&[
        "simulate",
        "tasks/testbed-task1.toml",
        "--trajectory",
        knots.to_str().unwrap(),
        "--out",
        sim.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("N = 400"), "{}", stderr(&o));
    ok(&[
        "simulate",
        "tasks/testbed-task1.toml",
        "--trajectory",
        knots.to_str().unwrap(),
        "--knots",
        "15",
        "--out",
        sim.to_str().unwrap(),
    ]);
    let (a, b) = (
        json(&opt.join("summary.json")),
        json(&sim.join("summary.json")),
    );
    for term in ["final", "strain", "inputs", "total"] {
        let (x, y) = (
            a["cost"][term].as_f64().unwrap(),
            b["cost"][term].as_f64().unwrap(),
        );
        // The same splines integrated again: equal to the integrator's tolerance.
        assert!(
            (x - y).abs() <= 1e-6 * x.abs().max(1e-12),
            "{term}: {x} vs {y}"
        );
    }
    assert_eq!(b["knots"], 15);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Without `--free`, identify measures: the same frequencies and damping as with a fit, the
/// model's frequencies beside them, and no identified model.
#[test]
fn identify_measures_without_free_parameters() {
    let dir = temp_dir("identify");
    let (plain, fitted) = (dir.join("measure"), dir.join("fit"));
    let records = ["data/pluck.csv", "data/strike.csv", "data/slap.csv"];
    let mut a = vec!["identify"];
    a.extend(records);
    a.extend([
        "--model",
        "models/testbed.toml",
        "--gauges",
        "0.3333333333333333,0.6666666666666666",
    ]);
    let mut measure = a.clone();
    measure.extend(["--out", plain.to_str().unwrap()]);
    ok(&measure);
    let mut fit = a.clone();
    fit.extend([
        "--free",
        "hinge.stiffness",
        "--out",
        fitted.to_str().unwrap(),
    ]);
    ok(&fit);
    let (m, f) = (
        json(&plain.join("summary.json")),
        json(&fitted.join("summary.json")),
    );
    assert_eq!(m["measured_frequencies_hz"], f["measured_frequencies_hz"]);
    assert_eq!(m["damping_ratio"], f["damping_ratio"]);
    assert_eq!(
        m["model_frequencies_hz_before"],
        f["model_frequencies_hz_before"]
    );
    assert!(m["measured_frequencies_hz"][0].as_f64().unwrap() > 1.0);
    assert_eq!(m["parameters"], serde_json::json!({}));
    assert!(!plain.join("identified.toml").exists());
    assert!(fitted.join("identified.toml").exists());
    assert!(plain.join("psd.svg").exists() && plain.join("psd.png").exists());
    // --gauges is a comma list of two; one value is refused.
    let mut one = a[..4].to_vec();
    one.extend([
        "--model",
        "models/testbed.toml",
        "--gauges",
        "0.5",
        "--out",
        plain.to_str().unwrap(),
    ]);
    let o = flex(&one);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--gauges"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn completions_and_man_pages() {
    let o = ok(&["completions", "bash"]);
    let script = String::from_utf8_lossy(&o.stdout);
    for sub in ["optimize", "reproduce", "animate", "coupling-map"] {
        assert!(script.contains(sub), "bash completion lists {sub}");
    }
    assert!(script.contains("--set"), "and the options");
    let o = ok(&["completions", "zsh"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("#compdef flex"));
    let dir = temp_dir("man");
    ok(&["man", "--out", dir.to_str().unwrap()]);
    let top = std::fs::read_to_string(dir.join("flex.1")).unwrap();
    assert!(
        top.starts_with(".ie") || top.contains(".TH flex"),
        "{}",
        &top[..200]
    );
    let opt = std::fs::read_to_string(dir.join("flex-optimize.1")).unwrap();
    assert!(
        opt.contains(".TH flex-optimize") && opt.contains("max\\-iters"),
        "{opt}"
    );
    let o = flex(&["completions", "tcsh"]);
    assert_eq!(o.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `flex animate` draws the arm from the model's kinematics: on LAURA-SARA (planar, so seen
/// from above, drawn coordinates = world x, y) the last link's tip in every frame is the
/// model's tip at that row of trajectory.csv with the elastic coordinates scaled by the stated
/// exaggeration; the page is self-contained.
#[test]
fn animate_draws_the_model_at_every_frame() {
    use flex_multibody::Model;
    let dir = temp_dir("animate");
    let sim = dir.join("sim");
    ok(&[
        "simulate",
        "tasks/laura-sara.toml",
        "--trajectory",
        "polynomial",
        "--out",
        sim.to_str().unwrap(),
    ]);
    ok(&[
        "animate",
        sim.to_str().unwrap(),
        "--exaggeration",
        "10",
        "--snapshots",
        "5",
    ]);
    let html = std::fs::read_to_string(sim.join("animation.html")).unwrap();
    assert!(
        html.contains("beam deflection drawn ×10"),
        "the factor is stated"
    );
    assert!(html.contains("seen from above"));
    for external in ["http:", "https:", "src=", "href="] {
        assert!(!html.contains(external), "no external resource: {external}");
    }
    for f in ["arm_snapshots.svg", "arm_snapshots.png"] {
        assert!(sim.join(f).exists(), "{f}");
    }
    // The frames and their times, as the page's script holds them.
    let between = |a: &str, b: &str| {
        let s = html.find(a).unwrap() + a.len();
        html[s..s + html[s..].find(b).unwrap()].to_owned()
    };
    let times: Vec<f64> = between("const TIMES = [", "];")
        .split(',')
        .map(|t| t.parse().unwrap())
        .collect();
    let frames: Vec<Vec<String>> = serde_json::from_str(&format!(
        "[{}]",
        between("const FRAMES = [", "];\nconst TIMES")
    ))
    .unwrap();
    assert_eq!(frames.len(), times.len());
    assert_eq!(frames.len(), 31, "30 frames per second over 1 s, both ends");
    let task = flex_pmp::task::load_task(&root().join("tasks/laura-sara.toml")).unwrap();
    let model = Model::new(task.model.clone());
    let mut ws = model.workspace();
    let table = flex_pmp::formats::Table::read(&sim.join("trajectory.csv")).unwrap();
    let conf = flex_pmp::formats::trajectory::configurations(&table, &task.model).unwrap();
    let m = model.n_rigid();
    for (frame, &t) in frames.iter().zip(&times) {
        let row = conf
            .t
            .iter()
            .position(|&r| (r - t).abs() < 1e-4)
            .unwrap_or_else(|| panic!("a row at t = {t}"));
        let q: Vec<f64> = conf.q[row]
            .iter()
            .enumerate()
            .map(|(i, &v)| if i < m { v } else { 10.0 * v })
            .collect();
        let tip = model.link_tip_position(&mut ws, &q, m - 1).unwrap();
        let drawn = frame
            .last()
            .unwrap()
            .split(' ')
            .next_back()
            .unwrap()
            .to_owned();
        let (x, y) = drawn.split_once(',').unwrap();
        let (x, y): (f64, f64) = (x.parse().unwrap(), y.parse().unwrap());
        // Six decimals in the page (1 µm); y is flipped for SVG.
        assert!(
            (x - tip.x).abs() < 2e-6 && (-y - tip.y).abs() < 2e-6,
            "t = {t}: drawn ({x}, {}) against the model's tip {tip}",
            -y
        );
    }
    let o = flex(&["animate", sim.to_str().unwrap(), "--exaggeration", "-1"]);
    assert_eq!(o.status.code(), Some(2));
    let o = flex(&["animate", dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "no result there: {}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Lists are comma-separated: `--path a.csv,b.csv` draws both paths on the Coupling Map, as two
/// `--path`s do.
#[test]
fn coupling_map_paths_are_a_comma_list() {
    let dir = temp_dir("paths");
    let mut paths = Vec::new();
    for (name, samples) in [("a", "11"), ("b", "21")] {
        let out = dir.join(name);
        ok(&[
            "simulate",
            "tasks/testbed-task1.toml",
            "--trajectory",
            "polynomial",
            "--samples",
            samples,
            "--out",
            out.to_str().unwrap(),
        ]);
        paths.push(out.join("trajectory.csv").to_str().unwrap().to_owned());
    }
    let legend = |args: &[&str]| -> usize {
        let out = dir.join("map");
        let mut a = vec![
            "coupling-map",
            "tasks/testbed-task1.toml",
            "--joints",
            "1,2",
            "--grid",
            "21",
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend(args);
        ok(&a);
        let svg = std::fs::read_to_string(out.join("coupling_map.svg")).unwrap();
        assert!(out.join("coupling_map.png").exists());
        svg.matches("/trajectory").count()
    };
    let joined = paths.join(",");
    let comma = legend(&["--path", &joined]);
    let repeated = legend(&["--path", &paths[0], "--path", &paths[1]]);
    assert_eq!(comma, 2, "two paths in the legend");
    assert_eq!(comma, repeated);
    let _ = std::fs::remove_dir_all(&dir);
}
