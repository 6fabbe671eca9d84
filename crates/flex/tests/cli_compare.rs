//! `flex compare` as a user runs it, kept quick: testbed-task1 with 15 knots and a few
//! iterations per optimisation. The files it writes, the order of its rows, and its costs
//! against the independent reference (the Polynomial) and against `flex simulate` of the
//! trajectories it wrote (the Constrained and the Optimal).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

mod common;
use common::{flex, root, stderr, temp_dir};

const ROWS: [&str; 3] = ["Polynomial", "Constrained", "Optimal"];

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
    let text = std::fs::read_to_string(root().join("tasks/testbed-task1.toml")).unwrap();
    let model = root().join("models/testbed.toml").canonicalize().unwrap();
    let text = text
        .replace(
            "model = \"../models/testbed.toml\"",
            &format!("model = {:?}", model.to_str().unwrap()),
        )
        .replace("knots = 400", "knots = 15");
    assert!(
        text.contains("knots = 15") && !text.contains("../models"),
        "{text}"
    );
    let path = dir.join("testbed-task1-quick.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn compare_writes_three_rows_whose_costs_are_reproducible() {
    let dir = temp_dir("compare");
    let task = quick_task(&dir);
    let out = dir.join("out");
    let o = flex(&[
        "compare",
        task.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--max-iters",
        "5",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for f in [
        "compare.md",
        "compare.json",
        "strain_energy.svg",
        "polynomial/trajectory.csv",
        "constrained/trajectory.csv",
        "constrained/knots.csv",
        "optimal/trajectory.csv",
        "optimal/knots.csv",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }

    // Rows in the thesis's order (tables 4.5/4.7), in both files.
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

    // Simulating the written knot files reproduces each optimised row's costs.
    for (row, sub) in rows[1..].iter().zip(["constrained", "optimal"]) {
        let sim = dir.join(format!("sim-{sub}"));
        let knots = out.join(sub).join("knots.csv");
        let o = flex(&[
            "simulate",
            task.to_str().unwrap(),
            "--trajectory",
            knots.to_str().unwrap(),
            "--out",
            sim.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(0), "{sub}: {}", stderr(&o));
        let simulated = costs(&json(&sim.join("summary.json"))["cost"]);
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
        // Whether it converged, and why its last level stopped (5 iterations: not converged).
        assert_eq!(row["converged"], false, "{sub}: {row}");
        assert!(
            row["stop"].as_str().is_some_and(|s| !s.is_empty()),
            "{sub}: {row}"
        );
    }
    assert!(
        rows[0].get("converged").is_none(),
        "the Polynomial is not optimised"
    );
    assert!(
        md.contains("Converged: Constrained no (last level: ") && md.contains("; Optimal no"),
        "{md}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
