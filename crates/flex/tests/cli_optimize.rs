//! `flex optimize` as a user runs it, kept small (3 knots, a few iterations): result files,
//! the checkpoint, `--resume`, and bad options.

use std::path::Path;

mod common;
use common::{flex, stderr, temp_dir};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn optimize_writes_results_and_resumes_from_its_checkpoint() {
    let out = temp_dir("optimize");
    // One start, one level of 7 knots (14 unknowns), 8 Newton steps: `--decrease-tol 0` so
    // that the level runs all of them (on 3 knots it converges in 5); the checkpoint is
    // written every 5 iterations, so the one left in --out is iteration 5's.
    let base = [
        "optimize",
        "tasks/testbed-task1.toml",
        "--knots",
        "7",
        "--no-refine",
        "--init",
        "polynomial",
        "--decrease-tol",
        "0",
        "--max-iters",
        "8",
        "--out",
        s(&out),
    ];
    let o = flex(&base);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for f in [
        "trajectory.csv",
        "knots.csv",
        "summary.json",
        "checkpoint.json",
        "strain_energy.svg",
        "joint_path.svg",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let summary = json(&out.join("summary.json"));
    let c = &summary["cost"];
    let total = c["total"].as_f64().unwrap();
    assert_eq!(summary["knots"], 7);
    assert_eq!(summary["iterations"], 8);
    assert_eq!(summary["method"], "newton");
    assert_eq!(summary["init"], "polynomial");
    assert_eq!(summary["converged"], false);
    assert_eq!(summary["stop"], "MaxIterations");
    let ck = json(&out.join("checkpoint.json"));
    assert_eq!(ck["format"], 2);
    assert_eq!(ck["resume"]["iterations"], 5);
    let level = &ck["resume"]["state"];
    assert_eq!(level["phase"], "level");
    assert_eq!(level["iterations"], 5);
    assert_eq!(level["values"].as_array().unwrap().len(), 7 * 2);
    let ck_value = ck["value"].as_f64().unwrap();
    assert!(
        ck_value >= total,
        "checkpoint J {ck_value} below the end's {total}"
    );

    // Resumed with the same options: the level continues from iteration 5 with its budget of
    // 8 (3 more), and the run's counter continues.
    let mut resume = base.to_vec();
    resume.extend(["--resume", s(&out)]);
    let o = flex(&resume);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let resumed = json(&out.join("summary.json"));
    assert_eq!(resumed["init"], "checkpoint");
    assert_eq!(resumed["iterations"], 8, "5 before the checkpoint, 3 after");
    let rj = resumed["cost"]["total"].as_f64().unwrap();
    assert!(
        rj <= ck_value,
        "resumed J {rj} above the checkpoint's {ck_value}"
    );

    // Other options than the checkpoint's run: refused, naming what differs, nothing written.
    let before = std::fs::read(out.join("summary.json")).unwrap();
    let mut other: Vec<&str> = base
        .iter()
        .map(|a| if *a == "8" { "9" } else { a })
        .collect();
    other.extend(["--resume", s(&out)]);
    let o = flex(&other);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("the optimiser's options differs"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), before);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_options_exit_2_and_write_nothing() {
    let out = temp_dir("optimize-bad");
    let missing = out.join("nowhere");
    let target = out.join("result");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--knots", "0"], "--knots"),
        (vec!["--tol", "NaN"], "--tol"),
        (vec!["--tol-window", "0"], "--tol-window"),
        (vec!["--max-iters", "0"], "--max-iters"),
        (vec!["--polish-iters", "many"], "--polish-iters"),
        (vec!["--lbfgs", "0"], "--lbfgs"),
        (vec!["--resume", s(&missing)], "checkpoint"),
        (
            vec!["--constrained", "--init", "coupling-map"],
            "constrained",
        ),
    ];
    for (extra, fragment) in cases {
        let mut args = vec!["optimize", "tasks/testbed-task1.toml", "--out", s(&target)];
        args.extend(extra);
        let o = flex(&args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{fragment}: {e}");
        assert!(e.contains(fragment), "expected `{fragment}` in: {e}");
        assert!(
            !target.join("summary.json").exists(),
            "{fragment}: wrote a summary"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// `--init family` (the default) runs the family of starts and records each one's J and the
/// chosen one; `--init auto` starts the mirror-symmetric REMSPATIAL from the Coupling Map and
/// the testbed (whose elbow also ends where it starts, without the symmetry) from the
/// polynomial; `--init polynomial` runs the quintic alone. The summary says which start was
/// used.
#[test]
fn init_chooses_the_starts_and_the_summary_records_them() {
    let out = temp_dir("optimize-init");
    for (task, extra, init, starts) in [
        ("tasks/testbed-task1.toml", vec![], "family", 6),
        (
            "tasks/remspatial.toml",
            vec!["--init", "auto"],
            "coupling-map",
            1,
        ),
        (
            "tasks/remspatial.toml",
            vec!["--init", "polynomial"],
            "polynomial",
            1,
        ),
        (
            "tasks/testbed-task1.toml",
            vec!["--init", "auto"],
            "polynomial",
            1,
        ),
    ] {
        let mut args = vec![
            "optimize",
            task,
            "--knots",
            "7",
            "--no-refine",
            "--max-iters",
            "1",
            "--out",
            s(&out),
        ];
        args.extend(extra.iter().copied());
        let o = flex(&args);
        assert_eq!(o.status.code(), Some(0), "{task} {extra:?}: {}", stderr(&o));
        let summary = json(&out.join("summary.json"));
        assert_eq!(summary["init"], init, "{task} {extra:?}");
        let list = summary["starts"].as_array().unwrap();
        assert_eq!(list.len(), starts, "{task} {extra:?}: {list:?}");
        let chosen = summary["chosen_start"].as_str().unwrap();
        if starts > 1 {
            // The testbed's elbow ends where it starts: bumps of ±90° and ±180° on it.
            let names: Vec<&str> = list.iter().map(|s| s["start"].as_str().unwrap()).collect();
            assert_eq!(
                names,
                [
                    "polynomial",
                    "coupling-map",
                    "elbow+90",
                    "elbow-90",
                    "elbow+180",
                    "elbow-180"
                ]
            );
            assert!(names.contains(&chosen));
            for st in list {
                assert!(st["total"].as_f64().unwrap() <= st["initial_total"].as_f64().unwrap());
            }
        }
    }
    let _ = std::fs::remove_dir_all(&out);
}
