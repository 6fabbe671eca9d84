//! The optimiser beyond the thesis as a user runs it, kept quick (testbed-task1 at a few knots
//! and iterations): `[limits]` in the task, `--robust`, `--min-time --budget`, their reports in
//! summary.json, and their bad input (exit 2 naming the file, line and key, or the option) and
//! infeasible limits (exit 1 naming the limit). The full optimisations that show what they
//! achieve are the `#[ignore]`d tests of crates/flex-pmp/tests/beyond.rs.

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::{flex, root, stderr, temp_dir};

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// testbed-task1 with `knots` knots and `extra` appended (tables), in `dir` (the model named by
/// its absolute path).
fn task_with(dir: &Path, name: &str, knots: usize, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(root().join("tasks/testbed-task1.toml")).unwrap();
    let model = root().join("models/testbed.toml").canonicalize().unwrap();
    let text = text
        .replace(
            "model = \"../models/testbed.toml\"",
            &format!("model = {:?}", model.to_str().unwrap()),
        )
        .replace("knots = 400", &format!("knots = {knots}"));
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text + "\n" + extra).unwrap();
    path
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `flex optimize TASK --out OUT` with `extra` options.
fn optimize(task: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["optimize", s(task), "--out", s(out)];
    args.extend_from_slice(extra);
    flex(&args)
}

/// A few cheap iterations from the quintic alone.
const QUICK: [&str; 4] = ["--max-iters", "4", "--init", "polynomial"];

#[test]
fn bad_limits_and_options_exit_2_naming_what_is_wrong() {
    let dir = temp_dir("beyond-bad");
    let out = dir.join("out");
    for (table, needles) in [
        (
            "[limits]\nangle = { elbow = [170.0, -170.0] }\n",
            &["limits.angle.elbow", "lower bound 170° must be below"][..],
        ),
        (
            "[limits]\nangle = { shoulder = [-90.0, 90.0] }\n",
            &["limits.angle.shoulder", "goal angle 120°", "outside"],
        ),
        (
            "[limits]\ntorque = { shoulder = -10.0 }\n",
            &["limits.torque.shoulder", "positive"],
        ),
        (
            "[limits]\nrate = { wrist = 1.0 }\n",
            &["limits.rate.wrist", "no joint \"wrist\""],
        ),
        (
            "[robust]\nperturb = [\"elbow.hinge.stiffness=20%\"]\n",
            &["robust.perturb[0]", "±"],
        ),
    ] {
        let task = task_with(&dir, "bad", 7, table);
        let o = optimize(&task, &out, &QUICK);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{table}: {e}");
        assert_eq!(e.trim_end().lines().count(), 1, "{table}: {e}");
        // file:line: key: message
        assert!(e.contains(&format!("{}:", task.display())), "{table}: {e}");
        let after = e
            .split(&format!("{}:", task.display()))
            .nth(1)
            .unwrap_or("");
        let line = after.split(':').next().unwrap_or("");
        assert!(line.parse::<usize>().is_ok(), "{table}: no line in {e}");
        for n in needles {
            assert!(e.contains(n), "{table}: no `{n}` in {e}");
        }
        assert!(!out.exists(), "{table}: wrote {}", out.display());
    }
    let task = task_with(&dir, "plain", 7, "");
    for (opts, needle) in [
        (
            &["--min-time", "--budget", "0"][..],
            "--budget: must be a positive number",
        ),
        (
            &["--min-time", "--budget=-1e-6"],
            "--budget: must be a positive number",
        ),
        (
            &["--min-time", "--budget", "nan"],
            "--budget: must be a positive number",
        ),
        (&["--min-time"], "--min-time: needs --budget"),
        (&["--budget", "1e-6"], "--budget: only with --min-time"),
        (&["--robust", "elbow.hinge.stiffness"], "--robust"),
        (&["--robust", "wrist.hinge.stiffness=±10%"], "--robust"),
    ] {
        let o = optimize(&task, &out, opts);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{opts:?}: {e}");
        assert!(e.contains(needle), "{opts:?}: no `{needle}` in {e}");
        assert!(!out.exists(), "{opts:?}: wrote {}", out.display());
    }
}

/// A rate limit below what the move needs in its duration fails at once, exit 1 naming it;
/// nothing is written.
#[test]
fn infeasible_limits_exit_1_naming_the_binding_limit() {
    let dir = temp_dir("beyond-infeasible");
    let out = dir.join("out");
    let task = task_with(&dir, "slow", 7, "[limits]\nrate = { shoulder = 0.1 }\n");
    let started = std::time::Instant::now();
    let o = optimize(&task, &out, &QUICK);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("the limits cannot be met") && e.contains("the rate limit of shoulder"),
        "{e}"
    );
    assert!(
        started.elapsed().as_secs() < 10,
        "took {:?}",
        started.elapsed()
    );
    assert!(!out.exists());
}

/// summary.json reports the limits (each with its extremes and violation, and the stages'
/// weights), the robust objective's models and the minimum-time search.
#[test]
fn summary_reports_limits_robust_models_and_the_min_time_search() {
    let dir = temp_dir("beyond-summary");
    // An angle limit the quintic's motion respects: satisfied at the first stage.
    let task = task_with(
        &dir,
        "limited",
        7,
        "[limits]\nangle = { elbow = [-170.0, 170.0] }\nrate = { shoulder = 2.0 }\n",
    );
    let out = dir.join("limits");
    let o = optimize(&task, &out, &QUICK);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("limits satisfied"), "{}", stderr(&o));
    let sum = json(&out.join("summary.json"));
    let l = &sum["limits"];
    assert_eq!(l["satisfied"], true, "{l}");
    let checks = l["limits"].as_array().unwrap();
    assert_eq!(checks.len(), 2);
    let angle = checks.iter().find(|c| c["kind"] == "angle").unwrap();
    assert_eq!(angle["joint"], "elbow");
    assert_eq!(angle["unit"], "°");
    assert!(angle["upper"].as_f64().unwrap() == 170.0);
    assert!(angle["max"].as_f64().unwrap() < 170.0);
    assert_eq!(angle["violation"].as_f64(), Some(0.0));
    let rate = checks.iter().find(|c| c["kind"] == "rate").unwrap();
    assert!(rate["max"].as_f64().unwrap() > 0.5 && rate["max"].as_f64().unwrap() <= 2.0);
    assert!(!l["stage_weights"].as_array().unwrap().is_empty());
    // The cost keeps the thesis's keys and adds the penalty's.
    let cost = sum["cost"].as_object().unwrap();
    for k in ["final", "strain", "inputs", "total"] {
        assert!(cost.contains_key(k), "{cost:?}");
    }

    // The robust objective: five models, the nominal first.
    let task = task_with(&dir, "plain", 7, "");
    let out = dir.join("robust");
    let o = optimize(
        &task,
        &out,
        &[&QUICK[..], &["--robust", "elbow.hinge.stiffness=±20%"]].concat(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let sum = json(&out.join("summary.json"));
    let v = sum["robust"]["variants"].as_array().unwrap();
    assert_eq!(v.len(), 5, "{}", sum["robust"]);
    assert_eq!(v[0]["label"], "nominal");
    let values: Vec<f64> = v.iter().map(|x| x["value"].as_f64().unwrap()).collect();
    for (v, e) in values.iter().zip([672.0, 537.6, 604.8, 739.2, 806.4]) {
        assert!((v - e).abs() < 1e-9, "{values:?}");
    }
    // The optimiser's J is the mean of the models' J.
    let mean = v
        .iter()
        .map(|x| x["cost"]["total"].as_f64().unwrap())
        .sum::<f64>()
        / 5.0;
    let total = sum["cost"]["total"].as_f64().unwrap();
    assert!((total - mean).abs() <= 1e-6 * mean, "{total} vs {mean}");

    // Minimum time with a generous budget: shorter than the task's 4 s, within the budget,
    // and the search's record.
    let out = dir.join("min-time");
    let o = optimize(
        &task,
        &out,
        &[&QUICK[..], &["--min-time", "--budget", "1e-3"]].concat(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let sum = json(&out.join("summary.json"));
    let mt = &sum["min_time"];
    let t = mt["duration_s"].as_f64().unwrap();
    assert!(t < 4.0, "{mt}");
    assert!(
        sum["cost"]["total"].as_f64().unwrap() <= 1e-3,
        "{}",
        sum["cost"]
    );
    let runs = mt["runs"].as_array().unwrap();
    assert!(runs.len() >= 3, "{mt}");
    assert_eq!(runs[0]["duration_s"].as_f64(), Some(4.0));
    let lo = mt["bracket_s"]["infeasible"].as_f64().unwrap();
    assert_eq!(mt["bracket_s"]["feasible"].as_f64(), Some(t));
    assert!(lo < t && t - lo <= 0.011 * t, "{mt}");
    assert!(runs.iter().any(|r| r["feasible"] == false), "{mt}");
}
