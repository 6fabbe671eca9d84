//! `flex compare` as a user runs it, kept quick: testbed-task1 with 15 knots and a few
//! iterations per optimisation. The files it writes, the order of its rows, and its costs
//! against the independent reference (the Polynomial) and against `flex simulate` of the
//! trajectories it wrote (the shaped quintics, the Constrained and the Optimal); the
//! robustness table of `--perturb`, and its bad values.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::{flex, root, stderr, temp_dir};

const ROWS: [&str; 6] = ["Polynomial", "ZV", "ZVD", "EI", "Constrained", "Optimal"];

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn costs(v: &serde_json::Value) -> BTreeMap<String, f64> {
    v.as_object()
        .unwrap()
        .iter()
        .map(|(k, x)| (k.clone(), x.as_f64().unwrap()))
        .collect()
}

/// testbed-task1 with 15 interior knots instead of 400, as a task file in `dir` (the model
/// named by its absolute path): `flex simulate` reads the knot files `compare` writes against
/// the task's knot count.
fn quick_task(dir: &Path) -> PathBuf {
    quick_task_in(dir, 4.0)
}

/// [`quick_task`] with the duration `duration` s.
fn quick_task_in(dir: &Path, duration: f64) -> PathBuf {
    let text = std::fs::read_to_string(root().join("tasks/testbed-task1.toml")).unwrap();
    let model = root().join("models/testbed.toml").canonicalize().unwrap();
    let text = text
        .replace(
            "model = \"../models/testbed.toml\"",
            &format!("model = {:?}", model.to_str().unwrap()),
        )
        .replace("knots = 400", "knots = 15")
        .replace("duration = 4.0", &format!("duration = {duration:?}"));
    assert!(
        text.contains("knots = 15") && !text.contains("../models"),
        "{text}"
    );
    let path = dir.join("testbed-task1-quick.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// `flex compare TASK --out OUT` with `extra` options.
fn compare(task: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "compare",
        task.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    flex(&args)
}

/// `flex simulate TASK --trajectory TRAJECTORY --out OUT`, which must succeed; its costs.
fn simulate(task: &Path, trajectory: &str, out: &Path) -> BTreeMap<String, f64> {
    let o = flex(&[
        "simulate",
        task.to_str().unwrap(),
        "--trajectory",
        trajectory,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{trajectory}: {}", stderr(&o));
    costs(&json(&out.join("summary.json"))["cost"])
}

#[test]
fn compare_writes_six_rows_whose_costs_are_reproducible() {
    let dir = temp_dir("compare");
    let task = quick_task(&dir);
    let out = dir.join("out");
    let o = compare(
        &task,
        &out,
        &[
            "--max-iters",
            "5",
            "--perturb",
            "elbow.hinge.stiffness=±20%",
        ],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for f in [
        "compare.md",
        "compare.json",
        "strain_energy.svg",
        "polynomial/trajectory.csv",
        "zv/trajectory.csv",
        "zvd/trajectory.csv",
        "ei/trajectory.csv",
        "constrained/trajectory.csv",
        "constrained/knots.csv",
        "optimal/trajectory.csv",
        "optimal/knots.csv",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }

    // Rows in the thesis's order (tables 4.5/4.7), the shaped baselines after the Polynomial,
    // in both files.
    let summary = json(&out.join("compare.json"));
    let rows = summary["trajectories"].as_array().unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(names, ROWS);
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    let at: Vec<usize> = ROWS
        .iter()
        .map(|n| {
            md.find(&format!("| {n} |"))
                .unwrap_or_else(|| panic!("{n} in {md}"))
        })
        .collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "{md}");

    // The Polynomial does not depend on the knots: its costs are the independent reference's
    // (tests/reference/reference.json), to the integration error of the task's rtol 1e-8
    // (Final, the smallest, 4.5e-7 relative; see cli_simulate.rs).
    let reference = json(&root().join("tests/reference/reference.json"));
    let r = &reference["polynomial"]["testbed-task1"]["costs"];
    let poly = costs(&rows[0]["cost"]);
    for (key, ref_key) in [("final", "Final"), ("strain", "Strain"), ("total", "Total")] {
        let e = r[ref_key].as_f64().unwrap();
        let rel = (poly[key] - e).abs() / e;
        assert!(
            rel <= 1e-5,
            "Polynomial {key}: {} vs {e} ({rel:.1e})",
            poly[key]
        );
    }

    // The shaped rows are `flex simulate --trajectory zv|zvd|ei`'s runs: the same computation.
    for (row, kind) in rows[1..4].iter().zip(["zv", "zvd", "ei"]) {
        let sim = dir.join(format!("sim-{kind}"));
        assert_eq!(simulate(&task, kind, &sim), costs(&row["cost"]));
    }

    // Simulating the written knot files reproduces each optimised row's costs.
    for (row, sub) in rows[4..].iter().zip(["constrained", "optimal"]) {
        let sim = dir.join(format!("sim-{sub}"));
        let knots = out.join(sub).join("knots.csv");
        let simulated = simulate(&task, knots.to_str().unwrap(), &sim);
        let reported = costs(&row["cost"]);
        // The same spline integrated again. The Optimal's knot file holds the optimiser's own
        // joint knots, so the run repeats it to round-off (measured 1e-15). The Constrained
        // optimises the path parameter s̈ on the line and writes the joint accelerations Δq·s̈:
        // the same u(t) up to rounding, which steers CVODE's adaptive steps differently, so
        // the results differ by the integration error at rtol 1e-8 (measured 2.4e-9 of the
        // Total, all in Final). Each term is compared relative to the Total it adds to.
        let total = reported["total"];
        for key in ["final", "strain", "inputs", "total"] {
            let diff = (simulated[key] - reported[key]).abs() / total;
            assert!(
                diff <= 1e-6,
                "{sub} {key}: compare {} vs simulate {} ({diff:.1e} of the total)",
                reported[key],
                simulated[key]
            );
        }
        assert!(row["iterations"].as_u64().unwrap() >= 1, "{sub}: {row}");
        // Whether it converged, and why its last level stopped.
        assert!(row["converged"].is_boolean(), "{sub}: {row}");
        assert!(
            row["stop"].as_str().is_some_and(|s| !s.is_empty()),
            "{sub}: {row}"
        );
    }
    assert!(
        rows[..4].iter().all(|r| r.get("converged").is_none()),
        "the Polynomial and the shaped rows are not optimised"
    );
    assert!(
        md.contains("Converged: Constrained ")
            && md.contains("; Optimal ")
            && md.contains("(last level: "),
        "{md}"
    );

    // The robustness table: every row on the five models, the nominal one repeating the
    // row's costs (the same simulation; the quadrature of the main table also splits at its
    // 1001 sample times, which moves the sums by round-off only).
    let table = &summary["robustness"][0];
    assert_eq!(table["parameter"], "elbow.hinge.stiffness");
    assert_eq!(table["nominal"].as_f64(), Some(672.0));
    let relative: Vec<f64> = table["relative"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(relative, [-0.2, -0.1, 0.0, 0.1, 0.2]);
    let trajectories = table["trajectories"].as_array().unwrap();
    let names: Vec<&str> = trajectories
        .iter()
        .map(|r| r["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ROWS);
    for (t, row) in trajectories.iter().zip(rows) {
        let c = t["costs"].as_array().unwrap();
        assert_eq!(c.len(), 5);
        let (nominal, reported) = (costs(&c[2]), costs(&row["cost"]));
        for key in ["final", "strain", "inputs", "total"] {
            let diff = (nominal[key] - reported[key]).abs() / reported["total"];
            assert!(
                diff < 1e-9,
                "{}: {key} {} vs {}",
                t["name"],
                nominal[key],
                reported[key]
            );
        }
        let worst = c
            .iter()
            .map(|x| x["strain"].as_f64().unwrap())
            .fold(0.0, f64::max);
        assert_eq!(t["worst_strain"].as_f64(), Some(worst));
        // The variants are different models: a softer hinge bends the beam more.
        assert!(c[0]["strain"].as_f64() > c[2]["strain"].as_f64(), "{t}");
    }
    assert!(
        md.contains("## Robustness: elbow.hinge.stiffness (nominal 672 N·m/rad)"),
        "{md}"
    );
    assert!(md.contains("| -20 % (537.6) | -10 % (604.8) | 0 (672) | +10 % (739.2) | +20 % (806.4) | worst strain |"), "{md}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A malformed or unknown `--perturb` exits 2 naming the option before any optimisation, and
/// writes nothing.
#[test]
fn bad_perturb_exits_2() {
    let dir = temp_dir("compare-perturb");
    let task = quick_task(&dir);
    let out = dir.join("out");
    for (spec, says) in [
        ("elbow.hinge.stiffnes=±20%", "unknown parameter"),
        ("wrist.hinge.stiffness=±20%", "no joint"),
        ("elbow.hinge.stiffness=20%", "±"),
        ("elbow.hinge.stiffness=±20", "%"),
        ("elbow.hinge.stiffness=±120%", "(0, 100)"),
        ("elbow.hinge.stiffness", "="),
        ("elbow.elements=±10%", "count"),
    ] {
        let o = compare(&task, &out, &["--perturb", spec]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{spec}: {err}");
        assert!(
            err.contains("--perturb") && err.contains(says),
            "{spec}: {err}"
        );
        assert!(!out.exists(), "{spec}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// In 0.3 s the ZVD and EI shapers (0.45 s) do not fit: compare leaves their rows out and
/// says why in both files; ZV (0.22 s) stays.
#[test]
fn shapers_longer_than_the_task_are_left_out() {
    let dir = temp_dir("compare-short");
    let task = quick_task_in(&dir, 0.3);
    let out = dir.join("out");
    let o = compare(&task, &out, &["--max-iters", "2"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let summary = json(&out.join("compare.json"));
    let names: Vec<&str> = summary["trajectories"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["Polynomial", "ZV", "Constrained", "Optimal"]);
    let left_out: Vec<&str> = summary["shaping"]["not_applicable"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["name"].as_str().unwrap())
        .collect();
    assert_eq!(left_out, ["ZVD", "EI"]);
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    // So fast a move bends the second mode enough for it to be shaped too: the shaper is the
    // convolution of both modes' (ZVD: one period of each, 0.4466 + 0.0436 s).
    assert_eq!(
        summary["shaping"]["design"]["modes"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    assert!(
        md.contains("ZVD: not applicable, the ZVD shaper lasts 0.4902 s"),
        "{md}"
    );
    assert!(!out.join("zvd").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Reproduces: `flex compare` interrupted during its optimisations suggested a `--resume` that
/// it did not have, and lost the rows it had optimised. Now, interrupted as soon as its
/// Constrained row has finished, it exits 130 and keeps that row's record
/// (`partial/constrained/finished.json`); a resume with other options, or from a directory
/// without a `partial/`, exits 2 and leaves the record alone; `--resume OUT` takes the
/// finished row as it is (its J to the bit, its iterations not run again) and completes the
/// comparison, after which no `partial/` is left.
#[test]
fn an_interrupted_compare_resumes_from_its_finished_rows() {
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};
    let dir = temp_dir("compare-resume");
    let task = quick_task(&dir);
    let out = dir.join("out");
    let args = |extra: &[&str]| {
        let mut a = vec![
            "compare".to_string(),
            task.to_str().unwrap().into(),
            "--out".into(),
            out.to_str().unwrap().into(),
            "--max-iters".into(),
            "5".into(),
        ];
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let record = out.join("partial/constrained/finished.json");
    let mut child = Command::new(env!("CARGO_BIN_EXE_flex"))
        .args(args(&[]))
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !record.exists() {
        assert!(child.try_wait().unwrap().is_none(), "compare ended first");
        assert!(started.elapsed() < Duration::from_secs(600));
        std::thread::sleep(Duration::from_millis(2));
    }
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("--resume"), "{err}");
    assert!(!out.join("compare.json").exists());
    let kept = json(&record);
    // Another knot budget is another comparison; a directory without partial/ has nothing.
    let o = flex(
        &args(&["--resume", out.to_str().unwrap()])
            .iter()
            .map(|s| if s == "5" { "6" } else { s.as_str() })
            .collect::<Vec<_>>(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("options"), "{}", stderr(&o));
    let o = flex(
        &args(&["--resume", dir.to_str().unwrap()])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no interrupted comparison"),
        "{}",
        stderr(&o)
    );
    assert_eq!(json(&record), kept);
    // The resume.
    let o = flex(
        &args(&["--resume", out.to_str().unwrap()])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&out.join("compare.json"));
    let rows = v["trajectories"].as_array().unwrap();
    let row = |name: &str| rows.iter().find(|r| r["name"] == name).unwrap().clone();
    let c = row("Constrained");
    assert_eq!(
        c["cost"]["total"].as_f64(),
        kept["result"]["cost"]["total"].as_f64()
    );
    assert_eq!(c["iterations"], kept["result"]["iterations"]);
    assert!(row("Optimal")["cost"]["total"].as_f64().unwrap() > 0.0);
    assert!(!out.join("partial").exists(), "{:?}", common::entries(&out));
    std::fs::remove_dir_all(&dir).unwrap();
}
