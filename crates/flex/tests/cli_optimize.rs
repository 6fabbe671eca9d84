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
    let base = [
        "optimize",
        "tasks/testbed-task1.toml",
        "--knots",
        "7",
        "--no-refine",
        // One start (the family's screening would run several) and BFGS (Newton converges in
        // 3 iterations here): the iteration count below.
        "--init",
        "polynomial",
        "--method",
        "bfgs",
        "--out",
        s(&out),
    ];
    let mut args = base.to_vec();
    // tol = gtol = 0: run all 5 iterations (the preconditioned BFGS meets its decrease test on
    // 6 unknowns after 3, on 14 not within 5), so that the checkpoint of iteration 5 is written.
    args.extend(["--max-iters", "5", "--tol", "0", "--gtol", "0"]);
    let o = flex(&args);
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
    let sum = c["final"].as_f64().unwrap()
        + c["strain"].as_f64().unwrap()
        + c["inputs"].as_f64().unwrap();
    assert!(
        (total - sum).abs() <= 1e-15 * total.abs().max(1e-300) + 1e-18,
        "{total} vs {sum}"
    );
    assert_eq!(summary["knots"], 7);
    assert_eq!(summary["iterations"], 5);
    // The checkpoint of iteration 5 holds the final point: the same J.
    let ck = json(&out.join("checkpoint.json"));
    let ck_value = ck["value"].as_f64().unwrap();
    assert!(
        (ck_value - total).abs() <= 1e-9 * total,
        "checkpoint J {ck_value} vs summary {total}"
    );
    let values = &ck["resume"]["state"]["values"];
    assert_eq!(values.as_array().unwrap().len(), 7 * 2, "{ck}");

    // The same options (a checkpoint resumes only its own run): the budget is spent, so the
    // resumed run ends at once, at the checkpoint's J or below.
    let mut resume = args.clone();
    resume.extend(["--resume", s(&out)]);
    let o = flex(&resume);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let resumed = json(&out.join("summary.json"))["cost"]["total"]
        .as_f64()
        .unwrap();
    assert!(
        resumed <= total,
        "resumed J {resumed} above the checkpoint's {total}"
    );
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

/// `--init auto` (the thesis-method default before the family of starts) starts the mirror-symmetric REMSPATIAL from the Coupling Map and
/// the testbed (whose elbow also ends where it starts, without the symmetry) from the
/// polynomial; `--init polynomial` overrides it. The summary says which start was used.
#[test]
fn auto_init_uses_the_coupling_map_only_for_symmetric_tasks() {
    let out = temp_dir("optimize-init");
    for (task, extra, init) in [
        ("tasks/remspatial.toml", vec![], "coupling-map"),
        (
            "tasks/remspatial.toml",
            vec!["--init", "polynomial"],
            "polynomial",
        ),
        ("tasks/testbed-task1.toml", vec![], "polynomial"),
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
        if extra.is_empty() {
            args.extend(["--init", "auto"]);
        }
        let o = flex(&args);
        assert_eq!(o.status.code(), Some(0), "{task} {extra:?}: {}", stderr(&o));
        assert_eq!(
            json(&out.join("summary.json"))["init"],
            init,
            "{task} {extra:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
