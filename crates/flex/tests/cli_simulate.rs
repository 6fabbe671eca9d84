//! `flex simulate` as a user runs it: the built binary on `testbed-task1` along the quintic and
//! along a knot file, and on malformed knot files and failing integrations.

use flex_multibody::file::load_model;
use flex_multibody::Model;
use flex_pmp::quintic::{quintic, quintic_knot_accelerations};
use flex_pmp::spline::SplineBasis;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Output;

mod common;
use common::{flex, root, stderr, temp_dir};

const TASK: &str = "tasks/testbed-task1.toml";
/// testbed-task1: T = 4 s, N = 400 knots, shoulder 0° → 120°, elbow at 0°, γ = 1e-10.
const T: f64 = 4.0;
const KNOTS: usize = 400;
const GAMMA: f64 = 1e-10;

fn simulate(trajectory: &str, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "simulate",
        TASK,
        "--trajectory",
        trajectory,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    flex(&args)
}

struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Csv {
    fn read(path: &Path) -> Csv {
        let mut r = csv::Reader::from_path(path).unwrap();
        let header = r.headers().unwrap().iter().map(str::to_owned).collect();
        let rows = r
            .records()
            .map(|rec| rec.unwrap().iter().map(|f| f.parse().unwrap()).collect())
            .collect();
        Csv { header, rows }
    }

    fn col(&self, name: &str) -> Vec<f64> {
        let i = self
            .header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header));
        self.rows.iter().map(|r| r[i]).collect()
    }
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

fn costs(dir: &Path) -> BTreeMap<String, f64> {
    let s = summary(dir);
    s["cost"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, v)| (k.clone(), v.as_f64().unwrap()))
        .collect()
}

fn goal() -> f64 {
    120f64.to_radians()
}

/// The knot file of the quintic's accelerations at the task's knots, in the documented format.
fn quintic_knots_csv() -> String {
    let basis = SplineBasis::new(T, KNOTS).unwrap();
    let values = quintic_knot_accelerations(&basis, &[0.0, 0.0], &[goal(), 0.0]).unwrap();
    let mut text = String::from("t,shoulder,elbow\n");
    for k in 0..KNOTS {
        text.push_str(&format!(
            "{},{},{}\n",
            basis.knot_time(k + 1),
            values[2 * k],
            values[2 * k + 1]
        ));
    }
    text
}

#[test]
fn polynomial_writes_trajectory_summary_and_figures() {
    let dir = temp_dir("poly").join("nested/out");
    let o = simulate("polynomial", &dir, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("total"), "{}", stderr(&o));
    for f in [
        "trajectory.csv",
        "summary.json",
        "strain_energy.svg",
        "joints.svg",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let svg = std::fs::read_to_string(dir.join("joints.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("shoulder"),
        "joints.svg"
    );
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp."))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    let csv = Csv::read(&dir.join("trajectory.csv"));
    let expected_header = [
        "t",
        "q_shoulder",
        "q_elbow",
        "qd_shoulder",
        "qd_elbow",
        "u_shoulder",
        "u_elbow",
        "qe_elbow_hinge",
        "qe_elbow_w1",
        "qe_elbow_theta1",
        "qed_elbow_hinge",
        "qed_elbow_w1",
        "qed_elbow_theta1",
        "strain_energy",
        "tau_shoulder",
        "tau_elbow",
        "energy_residual",
    ];
    assert_eq!(csv.header, expected_header);
    assert_eq!(csv.rows.len(), 1001);
    assert!(csv.rows.iter().flatten().all(|v| v.is_finite()));
    let t = csv.col("t");
    assert_eq!(t[0], 0.0);
    assert_eq!(t[1000], T);
    // Uniform to the 13 significant digits the file keeps.
    for (k, tk) in t.iter().enumerate() {
        assert!(
            (tk - T * k as f64 / 1000.0).abs() <= 1e-12,
            "row {k}: t = {tk}"
        );
    }

    // The joints follow the quintic. The state q_r is integrated by CVODE (u = q̈_r), so it
    // carries the integration error: rtol = 1e-8 relative to |q| ≈ 2.1 rad allows ~2e-8 rad per
    // step; the task's settings give 1.3e-9 rad at T. u is evaluated in closed form, so it
    // matches eq. (4.1) to the 13 digits printed.
    let q = csv.col("q_shoulder");
    let qd = csv.col("qd_shoulder");
    let u = csv.col("u_shoulder");
    assert_eq!(q[0], 0.0);
    assert!((q[1000] - goal()).abs() <= 1e-8, "q(T) = {}", q[1000]);
    assert!(qd[1000].abs() <= 1e-8, "q̇(T) = {}", qd[1000]);
    for k in 0..=1000 {
        let (qe, qde, ue) = quintic(0.0, goal(), T, t[k]);
        assert!((q[k] - qe).abs() <= 2e-8, "row {k}: q {} vs {qe}", q[k]);
        assert!((qd[k] - qde).abs() <= 2e-8, "row {k}: q̇ {} vs {qde}", qd[k]);
        assert!(
            (u[k] - ue).abs() <= 1e-12 * (1.0 + ue.abs()),
            "row {k}: u {} vs {ue}",
            u[k]
        );
    }
    assert!(csv.col("q_elbow").iter().all(|&v| v.abs() <= 1e-12));

    // strain_energy = ½ q_eᵀ K_s q_e from the q_e columns: pins the column layout. 1e-10
    // relative: the file's 13 digits, squared.
    let model = Model::new(load_model(&root().join("models/testbed.toml")).unwrap());
    let ks = model.strain_stiffness();
    let qe: Vec<Vec<f64>> = ["qe_elbow_hinge", "qe_elbow_w1", "qe_elbow_theta1"]
        .iter()
        .map(|c| csv.col(c))
        .collect();
    let se = csv.col("strain_energy");
    for k in (0..=1000).step_by(50) {
        let e: f64 = (0..3)
            .flat_map(|a| (0..3).map(move |b| (a, b)))
            .map(|(a, b)| 0.5 * qe[a][k] * ks[(a, b)] * qe[b][k])
            .sum();
        assert!(
            (se[k] - e).abs() <= 1e-10 * e.abs() + 1e-300,
            "row {k}: {} vs {e}",
            se[k]
        );
    }

    let s = summary(&dir);
    let c = costs(&dir);
    let keys: Vec<&str> = c.keys().map(String::as_str).collect();
    assert_eq!(keys, ["final", "inputs", "strain", "total"]);
    assert!(c.values().all(|v| v.is_finite() && *v >= 0.0), "{c:?}");
    // The costs as the independent reference has them (tests/reference/reference.json, the
    // quintic on testbed-task1): this run integrates at the task's rtol 1e-8, which leaves the
    // small Final (9.3e-6) 4.5e-7 relative off the reference and the others below 1e-8
    // (crates/flex-pmp/tests/reference_quintic.rs compares at the reference's tolerances).
    let reference: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("tests/reference/reference.json")).unwrap(),
    )
    .unwrap();
    let r = &reference["polynomial"]["testbed-task1"]["costs"];
    for (key, ref_key, tol) in [
        ("final", "Final", 1e-5),
        ("strain", "Strain", 1e-6),
        ("inputs", "Inputs", 1e-6),
        ("total", "Total", 1e-6),
    ] {
        let e = r[ref_key].as_f64().unwrap();
        let rel = (c[key] - e).abs() / e;
        assert!(
            rel <= tol,
            "{key}: {} vs reference {e} (rel {rel:.1e})",
            c[key]
        );
    }
    // Inputs = ½ γ T³ ∫ q̈² dt = ½ γ Δ² ∫₀¹ σ''² dτ = ½ γ Δ² · 120/7 for the quintic, ≈ 3.76e-9
    // (docs/benchmarks.md). The quadrature integrates u², a polynomial of degree 6 per interval,
    // exactly, so only rounding remains.
    let inputs = 0.5 * GAMMA * goal().powi(2) * 120.0 / 7.0;
    assert!(
        (c["inputs"] - inputs).abs() <= 1e-10 * inputs,
        "{} vs {inputs}",
        c["inputs"]
    );
    assert!((c["inputs"] - 3.76e-9).abs() <= 0.005e-9);
    let check = s["energy_check_max_rel_error"].as_f64().unwrap();
    assert!((0.0..=1e-6).contains(&check), "energy check {check}");
    // The sampled peak cannot exceed the peak over CVODE's finer steps, and at 4 ms spacing it
    // comes within a few % of it (the fastest mode has a 43 ms period).
    let max_se = s["max_strain_energy"].as_f64().unwrap();
    let sampled = se.iter().copied().fold(0.0, f64::max);
    assert!(
        sampled <= max_se * (1.0 + 1e-12) && sampled >= 0.9 * max_se,
        "{sampled} vs {max_se}"
    );
    let residual = csv.col("energy_residual");
    assert!(residual
        .iter()
        .all(|r| (0.0..=check * (1.0 + 1e-12)).contains(r)));
    let _ = std::fs::remove_dir_all(dir.parent().unwrap().parent().unwrap());
}

/// LAURA-SARA locks LAURA's joints and SARA's wrist: their angle, rate and acceleration stay
/// exactly 0 (the quintic of a zero span), while SARA's shoulder reaches its goal.
#[test]
fn locked_joints_are_held() {
    let dir = temp_dir("locked");
    let o = flex(&[
        "simulate",
        "tasks/laura-sara.toml",
        "--trajectory",
        "polynomial",
        "--out",
        dir.to_str().unwrap(),
        "--samples",
        "11",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let csv = Csv::read(&dir.join("trajectory.csv"));
    for joint in ["laura1", "laura2", "sara_wrist"] {
        for prefix in ["q", "qd", "u"] {
            let col = csv.col(&format!("{prefix}_{joint}"));
            assert!(col.iter().all(|&v| v == 0.0), "{prefix}_{joint}: {col:?}");
        }
    }
    let text = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    assert!(
        !text.contains("-0.000000000000e0"),
        "negative zeros written"
    );
    let shoulder = csv.col("q_sara_shoulder");
    // The file keeps 13 significant digits.
    assert!(
        (shoulder[0] + std::f64::consts::PI).abs() <= 1e-11,
        "{}",
        shoulder[0]
    );
    // Integration error, as for the testbed: rtol 1e-8 of |q| ≈ 3 rad.
    assert!(shoulder[10].abs() <= 1e-8, "q(T) = {}", shoulder[10]);
    assert_eq!(
        csv.header.iter().filter(|h| h.starts_with("qe_")).count(),
        4
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn samples_option_sets_the_row_count_and_needs_two() {
    let dir = temp_dir("samples");
    let o = simulate("polynomial", &dir, &["--samples", "5"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let csv = Csv::read(&dir.join("trajectory.csv"));
    assert_eq!(csv.col("t"), [0.0, 1.0, 2.0, 3.0, 4.0]);

    let fresh = dir.join("one");
    let o = simulate("polynomial", &fresh, &["--samples", "1"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--samples"), "{}", stderr(&o));
    assert!(!fresh.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The spline through the quintic's accelerations at the 400 knots drives the same motion up to
/// O(h²), h = 10 ms: its costs agree with the polynomial's to well within 1 %.
#[test]
fn knot_file_of_the_quintic_costs_what_the_polynomial_costs() {
    let dir = temp_dir("knots");
    let knots = dir.join("knots.csv");
    std::fs::write(&knots, quintic_knots_csv()).unwrap();
    let poly = dir.join("poly");
    let spline = dir.join("spline");
    let o = simulate("polynomial", &poly, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = simulate(knots.to_str().unwrap(), &spline, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let (p, s) = (costs(&poly), costs(&spline));
    eprintln!("polynomial {p:?}\nspline     {s:?}");
    for key in ["strain", "inputs", "total"] {
        let rel = (s[key] - p[key]).abs() / p[key];
        assert!(rel <= 0.01, "{key}: {} vs {} ({rel:.2e})", s[key], p[key]);
    }
    let q = Csv::read(&spline.join("trajectory.csv")).col("q_shoulder");
    assert!((q[1000] - goal()).abs() <= 1e-3, "q(T) = {}", q[1000]);
    let check = summary(&spline)["energy_check_max_rel_error"]
        .as_f64()
        .unwrap();
    assert!(check <= 1e-6, "energy check {check}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A malformed knot file exits 2 naming the file and the problem, and writes nothing.
#[test]
fn malformed_knot_files_exit_2_and_write_nothing() {
    let good = quintic_knots_csv();
    let lines: Vec<&str> = good.lines().collect();
    let with_line = |i: usize, new: &str| {
        let mut l = lines.clone();
        l[i] = new;
        l.join("\n") + "\n"
    };
    let swapped = {
        let mut l = lines.clone();
        l.swap(10, 11);
        l.join("\n") + "\n"
    };
    let nan_row = format!("{},NaN,0", SplineBasis::new(T, KNOTS).unwrap().knot_time(5));
    // Times of a 5 s task with the same N: a knot file made for another duration.
    let other_grid = {
        let b = SplineBasis::new(5.0, KNOTS).unwrap();
        let mut text = String::from("t,shoulder,elbow\n");
        for k in 1..=KNOTS {
            text.push_str(&format!("{},0,0\n", b.knot_time(k)));
        }
        text
    };
    // The shoulder column alone: the elbow (moving, though at rest) has no column.
    let shoulder_only: String = lines
        .iter()
        .map(|l| l.rsplit_once(',').unwrap().0.to_owned() + "\n")
        .collect();
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "missing-column",
            shoulder_only,
            vec![":1: no column for moving joint \"elbow\""],
        ),
        (
            "unknown-joint",
            with_line(0, "t,shoulder,elbow,wrist"),
            vec![":1: column 4 `wrist`: joint \"wrist\" is not a joint of the model"],
        ),
        (
            "non-monotonic",
            swapped,
            vec![":12: column 1 `t`: knot times must increase strictly"],
        ),
        (
            "nan",
            with_line(5, &nan_row),
            vec![":6: column 2 `shoulder`: `NaN` is not a finite number"],
        ),
        (
            "wrong-grid",
            other_grid,
            vec![
                ":2: column 1 `t`: knot 1 is at 0.01246882793",
                "expected t_1 = 1·T/(N+1) = 0.00997506234",
                "T = 4 s, N = 400 knots",
            ],
        ),
        (
            "too-few-rows",
            lines[..KNOTS].join("\n"),
            vec!["399 knot rows, but the task", "expected 400 rows"],
        ),
        ("empty", String::new(), vec![": empty knot file"]),
        (
            "header-only",
            "t,shoulder,elbow\n".to_owned(),
            vec!["0 knot rows"],
        ),
        (
            "not-a-number",
            with_line(3, "0.03,1e,0"),
            vec![":4: column 2 `shoulder`: `1e` is not a number"],
        ),
    ];
    let dir = temp_dir("malformed");
    for (name, text, want) in &cases {
        let file = dir.join(format!("{name}.csv"));
        std::fs::write(&file, text).unwrap();
        let out = dir.join(format!("out-{name}"));
        let o = simulate(file.to_str().unwrap(), &out, &[]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        for (i, piece) in want.iter().enumerate() {
            // A first piece starting with ':' must directly follow the file's path.
            let piece = if i == 0 && piece.starts_with(':') {
                format!("{}{piece}", file.display())
            } else {
                piece.to_string()
            };
            assert!(
                err.contains(&piece),
                "{name}:\n  got:  {err}\n  want: {piece}"
            );
        }
        assert!(err.contains(&*file.to_string_lossy()), "{name}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{name}: {err}");
        assert!(!out.exists(), "{name}: {} was created", out.display());
    }
    let o = simulate(
        dir.join("absent.csv").to_str().unwrap(),
        &dir.join("o"),
        &[],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("absent.csv: cannot read knot file"),
        "{}",
        stderr(&o)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// An existing output directory keeps its old results when a later run fails.
#[test]
fn failed_run_leaves_an_existing_directory_untouched() {
    let dir = temp_dir("keep");
    std::fs::write(dir.join("summary.json"), "old").unwrap();
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "t,shoulder\n").unwrap();
    let o = simulate(bad.to_str().unwrap(), &dir, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(dir.join("summary.json")).unwrap(),
        "old"
    );
    assert!(!dir.join("trajectory.csv").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A task whose integrator may take only 10 steps fails in CVODE: exit 1, the solver's message,
/// no output.
#[test]
fn integration_failure_exits_1_and_writes_nothing() {
    let dir = temp_dir("cvode");
    let text = std::fs::read_to_string(root().join(TASK)).unwrap();
    let model = root().join("models/testbed.toml");
    let text = text.replace(
        "model = \"../models/testbed.toml\"",
        &format!("model = {:?}", model.to_str().unwrap()),
    ) + "\n[integrator]\nmax_steps = 10\n";
    let task = dir.join("short.toml");
    std::fs::write(&task, text).unwrap();
    let out = dir.join("out");
    let o = flex(&[
        "simulate",
        task.to_str().unwrap(),
        "--trajectory",
        "polynomial",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("integration failed") && err.contains("CV_TOO_MUCH_WORK"),
        "{err}"
    );
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn broken_task_exits_2() {
    let dir = temp_dir("task");
    let o = flex(&[
        "simulate",
        "tasks/no-such-task.toml",
        "--trajectory",
        "polynomial",
        "--out",
        dir.join("o").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("tasks/no-such-task.toml"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.join("o").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// An unknown `[integrator] method` is a task-file error: exit 2, `file:line: key: message`,
/// nothing written.
#[test]
fn unknown_integration_method_exits_2() {
    let dir = temp_dir("method");
    let task = "tests/broken/tasks/integrator-method.toml";
    let o = flex(&[
        "simulate",
        task,
        "--trajectory",
        "polynomial",
        "--out",
        dir.join("o").to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!(
            "{task}:19: integrator.method: must be one of \"bdf\", \"adams\", \"adams-newton\""
        )),
        "{err}"
    );
    assert!(!dir.join("o").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--trajectory zv|zvd|ei`: the shaped quintic ends at the goal at rest at T, its costs are
/// the library's, and summary.json records the shaper (impulses summing to 1, the last at
/// T minus the base quintic's duration, designed for the first mode at the start).
#[test]
fn shaped_trajectories_end_at_the_goal_at_rest() {
    let dir = temp_dir("shaped");
    for (kind, impulses) in [("zv", 2), ("zvd", 3), ("ei", 3)] {
        let out = dir.join(kind);
        let o = simulate(kind, &out, &["--samples", "401"]);
        assert_eq!(o.status.code(), Some(0), "{kind}: {}", stderr(&o));
        let s = summary(&out);
        assert_eq!(s["trajectory"], kind);
        let shaping = &s["shaping"];
        let imp = shaping["impulses"].as_array().unwrap();
        assert_eq!(imp.len(), impulses, "{kind}: {shaping}");
        let sum: f64 = imp.iter().map(|i| i["amplitude"].as_f64().unwrap()).sum();
        assert!((sum - 1.0).abs() < 1e-14, "{kind}: {sum}");
        let last = imp.last().unwrap()["time"].as_f64().unwrap();
        let base = shaping["base_duration_s"].as_f64().unwrap();
        assert!((last + base - T).abs() < 1e-12, "{kind}: {last} + {base}");
        let f1 = shaping["design"]["modes"][0]["frequency_hz"]
            .as_f64()
            .unwrap();
        assert!((f1 - 2.2390977).abs() < 1e-6, "{f1}");
        // ZV's second impulse at half the first mode's period.
        if kind == "zv" {
            assert!((last - 0.5 / f1).abs() < 1e-12, "{last}");
        }
        let csv = Csv::read(&out.join("trajectory.csv"));
        let (q, qd) = (csv.col("q_shoulder"), csv.col("qd_shoulder"));
        assert_eq!(csv.rows.len(), 401);
        // The integrated joint angle and rate, to the integration error at rtol 1e-8 (CVODE
        // steps across the input's jerk steps; measured 3e-9 to 1.3e-8 rad).
        assert!(
            (q[400] - goal()).abs() <= 1e-7 && q[0] == 0.0,
            "{kind}: {}",
            q[400]
        );
        assert!(qd[400].abs() <= 1e-7, "{kind}: {}", qd[400]);
        // The shaper cancels the vibration the quintic leaves (Final 9.3e-6 for the quintic).
        let c = costs(&out);
        assert!(c["final"] < 1e-7, "{kind}: {c:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// An unknown `--trajectory` word, and a shaper longer than the task, exit 2 with a message
/// and write nothing.
#[test]
fn unknown_trajectory_and_too_long_shaper_exit_2() {
    let dir = temp_dir("shaped-bad");
    let o = simulate("zvdd", &dir.join("a"), &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("--trajectory") && err.contains("zvdd") && err.contains("zvd"),
        "{err}"
    );
    assert!(!dir.join("a").exists());
    // testbed-task1 in 0.3 s: ZV (0.22 s) fits, ZVD and EI (0.45 s) do not.
    let text = std::fs::read_to_string(root().join(TASK)).unwrap();
    let model = root().join("models/testbed.toml").canonicalize().unwrap();
    let text = text.replace("duration = 4.0", "duration = 0.3").replace(
        "\"../models/testbed.toml\"",
        &format!("{:?}", model.to_str().unwrap()),
    );
    let task = dir.join("short.toml");
    std::fs::write(&task, text).unwrap();
    for (kind, code) in [("zv", 0), ("zvd", 2), ("ei", 2)] {
        let out = dir.join(kind);
        let o = flex(&[
            "simulate",
            task.to_str().unwrap(),
            "--trajectory",
            kind,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(code), "{kind}: {}", stderr(&o));
        if code == 2 {
            let err = stderr(&o);
            assert!(
                err.contains(&format!("--trajectory {kind}")) && err.contains("0.3 s"),
                "{err}"
            );
            assert!(!out.exists());
        }
    }
}

/// Unknown `rest` and `strain` values are task-file errors: exit 2 naming file, line and key.
#[test]
fn unknown_rest_and_strain_exit_2() {
    for (task, want) in [
        (
            "tests/broken/tasks/unknown-rest.toml",
            ":8: rest: must be one of \"equilibrium\", \"undeformed\", got \"sagging\"",
        ),
        (
            "tests/broken/tasks/unknown-strain.toml",
            ":8: strain: must be one of \"total\", \"dynamic\", got \"elastic\"",
        ),
    ] {
        let dir = temp_dir("rest");
        let o = flex(&[
            "simulate",
            task,
            "--trajectory",
            "polynomial",
            "--out",
            dir.join("o").to_str().unwrap(),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(&format!("{task}{want}")), "{err}");
        assert!(!dir.join("o").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// testbed-task1 on the testbed meshed with 8 elements, 2 modes kept, damping 0.02: the
/// trajectory names the modal amplitudes, the summary reports the dissipated work, and the
/// energy check (which counts it) passes.
#[test]
fn a_damped_modal_model_reports_its_dissipated_work() {
    let dir = temp_dir("damped");
    let text = std::fs::read_to_string(root().join("models/testbed.toml")).unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with("elements = 1"))
        .expect("the testbed's elements line");
    std::fs::write(
        dir.join("testbed-modal.toml"),
        text.replace(line, "elements = 8\nmodes = 2\ndamping_ratio = 0.02"),
    )
    .unwrap();
    let task = std::fs::read_to_string(root().join(TASK))
        .unwrap()
        .replace("../models/testbed.toml", "testbed-modal.toml");
    std::fs::write(dir.join("task.toml"), task).unwrap();
    let out = dir.join("o");
    let o = flex(&[
        "simulate",
        dir.join("task.toml").to_str().unwrap(),
        "--trajectory",
        "polynomial",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(
        err.contains("work dissipated by structural damping"),
        "{err}"
    );
    assert!(!err.contains("warning"), "{err}");
    let s = summary(&out);
    let dissipated = s["dissipated_work"].as_f64().unwrap();
    assert!(dissipated > 0.0, "{s}");
    assert!(
        s["energy_check_max_rel_error"].as_f64().unwrap() < 1e-6,
        "{s}"
    );
    let csv = Csv::read(&out.join("trajectory.csv"));
    for name in [
        "qe_elbow_hinge",
        "qe_elbow_eta1",
        "qe_elbow_eta2",
        "qed_elbow_eta2",
    ] {
        assert!(csv.header.iter().any(|h| h == name), "{:?}", csv.header);
    }
    assert!(!csv.header.iter().any(|h| h.contains("theta")));
    let _ = std::fs::remove_dir_all(&dir);
}
