//! `flex run-experiment` and `flex identify` as a user runs them: the built binary on the
//! testbed task and the emulated plant, and on broken inputs (exit code 2, one-line errors).

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::{flex, root, stderr, temp_dir};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The quintic of eq. 4.1 for testbed task 1 (0° → 120° shoulder, elbow at 0°, 4 s) as a
/// trajectory CSV, 401 rows.
fn polynomial_csv(dir: &Path) -> PathBuf {
    let mut text = String::from("t,q_shoulder,q_elbow,qd_shoulder,qd_elbow,u_shoulder,u_elbow\n");
    for k in 0..=400 {
        let t = k as f64 * 0.01;
        let tau = t / 4.0;
        let span = 120f64.to_radians();
        let q = span * tau.powi(3) * (10.0 - 15.0 * tau + 6.0 * tau * tau);
        let qd = span * 30.0 * tau * tau * (1.0 - tau).powi(2) / 4.0;
        let u = span * 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / 16.0;
        text.push_str(&format!("{t},{q},0,{qd},0,{u},0\n"));
    }
    let p = dir.join("polynomial.csv");
    std::fs::write(&p, text).unwrap();
    p
}

/// The polynomial on the emulated testbed: log.csv has 401 rows of the documented columns,
/// summary.json has table 4.4's errors (below 1°, as the thesis's) and table 4.6's costs
/// (the measured strain close to the model's), and both figures are written.
#[test]
fn run_experiment_polynomial() {
    let dir = temp_dir("run");
    let traj = polynomial_csv(&dir);
    let out = dir.join("out");
    let o = flex(&[
        "run-experiment",
        "tasks/testbed-task1.toml",
        "--trajectory",
        s(&traj),
        "--plant",
        "plants/testbed.toml",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    let mut lines = log.lines();
    let header = lines.next().unwrap();
    assert!(
        header.starts_with("t,q_cmd_shoulder,q_cmd_elbow,qd_cmd_shoulder"),
        "{header}"
    );
    assert!(header.ends_with("tau_shoulder,tau_elbow,M1,M2"), "{header}");
    assert_eq!(lines.count(), 401);
    let sum = json(&out.join("summary.json"));
    let angle = numbers(&sum["tracking_error"]["angle_deg"]);
    assert_eq!(angle.len(), 2);
    assert!(angle.iter().all(|&a| a < 1.0), "{angle:?}");
    assert_eq!(numbers(&sum["tracking_error"]["rate_rad_s"]).len(), 2);
    // The measured strain cost (table 4.6) against the model's for the same motion, the
    // independent reference's Strain of the quintic on testbed-task1 (6.515e-4,
    // tests/reference/reference.json). The plant is not the model (two elements, a 5 % softer
    // hinge, 0.5 % damping, noisy gauges read through the one-element estimator), and the PD
    // lags the set points: measured 0.7 % below. 3 % still catches a wrong scale of the gauge
    // estimate or of Q, or the hinge's spring energy counted as strain.
    let reference = json(&root().join("tests/reference/reference.json"));
    let model_strain = reference["polynomial"]["testbed-task1"]["costs"]["Strain"]
        .as_f64()
        .unwrap();
    let strain = sum["cost"]["strain"].as_f64().unwrap();
    assert!(
        (strain - model_strain).abs() <= 0.03 * model_strain,
        "measured strain {strain} vs model {model_strain}"
    );
    // The summary's cost is `Costs` itself, and the names are those of the other commands'
    // summaries for the same quantities.
    let mut keys: Vec<&str> = sum["cost"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    keys.sort_unstable();
    assert_eq!(keys, ["final", "inputs", "strain", "total"]);
    assert!(sum["wall_s"].as_f64().unwrap() > 0.0, "{sum}");
    assert!(sum["max_strain_energy"].as_f64().unwrap() > 0.0, "{sum}");
    let at = sum["max_strain_energy_at_s"].as_f64().unwrap();
    assert!((0.0..=4.0).contains(&at), "{sum}");
    for fig in ["rates.svg", "strain_energy.svg"] {
        assert!(
            std::fs::read_to_string(out.join(fig))
                .unwrap()
                .contains("<svg"),
            "{fig}"
        );
    }
}

/// A pluck test writes t, M1, M2 at 100 Hz; identification on it recovers the plant's first
/// frequency (within 2 %) and writes an identified.toml that `flex modes` reads back with the
/// reported frequencies and the measured first-mode damping.
#[test]
fn vibration_test_and_identify() {
    let dir = temp_dir("identify");
    let vib = dir.join("vib");
    let o = flex(&[
        "run-experiment",
        "--test",
        "pluck",
        "--plant",
        "plants/testbed.toml",
        "--out",
        s(&vib),
        "--duration",
        "15",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let data = vib.join("pluck.csv");
    let text = std::fs::read_to_string(&data).unwrap();
    assert!(text.starts_with("t,M1,M2\n"));
    assert_eq!(text.lines().count(), 1 + 1501);
    let out = dir.join("id");
    let o = flex(&[
        "identify",
        s(&data),
        "--model",
        "models/testbed.toml",
        "--out",
        s(&out),
        "--free",
        "hinge.stiffness",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let sum = json(&out.join("summary.json"));
    let after = numbers(&sum["model_frequencies_hz_after"]);
    let measured = numbers(&sum["measured_frequencies_hz"]);
    // Truth: the locked first frequency of the plant file's truth model (its two-element beam
    // on a 640 N·m/rad hinge, gravity included), 2.2143 Hz. `natural_modes` itself is checked
    // against the independent reference in flex-multibody's `reference_modes` test.
    let truth = plant_first_frequency("plants/testbed.toml");
    assert!((measured[0] - truth).abs() < 0.02 * truth, "{measured:?}");
    assert!((after[0] - measured[0]).abs() < 1e-6 * measured[0]);
    assert!(sum["damping_ratio"].as_f64().unwrap() > 0.0);
    assert!(sum["parameters"]["elbow.hinge.stiffness"]["after"]
        .as_f64()
        .is_some());
    assert!(std::fs::read_to_string(out.join("psd.svg"))
        .unwrap()
        .contains("<svg"));
    let o = flex(&["modes", s(&out.join("identified.toml")), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let back = numbers(&v["frequencies_hz"]);
    for (a, b) in back.iter().zip(&after) {
        assert!((a - b).abs() < 1e-9 * b, "{back:?} vs {after:?}");
    }
    // The measured damping is written as the link's structural damping, chosen so that the
    // identified model's first mode has the measured ratio.
    let toml = std::fs::read_to_string(out.join("identified.toml")).unwrap();
    assert!(toml.contains("damping_ratio = "), "{toml}");
    let zeta = sum["damping_ratio"].as_f64().unwrap();
    let first = numbers(&v["damping_ratios"])[0];
    assert!(
        (first - zeta).abs() < 1e-9 * zeta,
        "{first} vs measured {zeta}"
    );
    assert!(sum["link_damping_ratio"].as_f64().unwrap() > 0.0);
}

/// The first natural frequency (Hz) of a plant file's truth model with the joints locked at 0.
fn plant_first_frequency(plant: &str) -> f64 {
    let config = flex_experiment::plant_file::load_plant(&root().join(plant)).unwrap();
    let model = flex_multibody::Model::new(config.truth);
    let mut ws = model.workspace();
    let q_r = vec![0.0; model.n_rigid()];
    model
        .natural_modes(&mut ws, &q_r, flex_multibody::GravityStiffness::Include)
        .unwrap()
        .frequencies_hz[0]
}

/// `flex identify` on the records of the independent truth testbed (`tests/reference/vibration`:
/// 4 elements, 610 N·m/rad, ζ = 1.2 %, 2 % gauge noise; its `truth.json`): the first measured
/// frequency is the truth's first mode within 1 % (not a noise peak), the fitted hinge
/// stiffness within 2 % and the damping ratio within 15 %.
#[test]
fn identify_independent_reference_records() {
    let dir = temp_dir("identify-reference");
    let out = dir.join("id");
    let o = flex(&[
        "identify",
        "tests/reference/vibration/pluck.csv",
        "tests/reference/vibration/strike.csv",
        "tests/reference/vibration/slap.csv",
        "--model",
        "models/testbed.toml",
        "--out",
        s(&out),
        "--free",
        "hinge.stiffness",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let truth = json(&root().join("tests/reference/vibration/truth.json"));
    let f1 = truth["f1_hz"].as_f64().unwrap();
    let sum = json(&out.join("summary.json"));
    let measured = numbers(&sum["measured_frequencies_hz"]);
    assert!(
        (measured[0] - f1).abs() <= 0.01 * f1,
        "{measured:?} vs {f1}"
    );
    let stiffness = sum["parameters"]["elbow.hinge.stiffness"]["after"]
        .as_f64()
        .unwrap();
    let k = truth["hinge_stiffness"].as_f64().unwrap();
    assert!((stiffness - k).abs() <= 0.02 * k, "{stiffness} vs {k}");
    let zeta = sum["damping_ratio"].as_f64().unwrap();
    let zeta_truth = truth["damping_ratio"].as_f64().unwrap();
    assert!((zeta - zeta_truth).abs() <= 0.15 * zeta_truth, "{zeta}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Bad input exits 2 with a message saying what is wrong, and writes nothing.
#[test]
fn bad_inputs_exit_2() {
    let dir = temp_dir("bad");
    let write = |name: &str, text: String| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let rows = |n: usize, f: &dyn Fn(usize) -> String| -> String {
        let mut t = String::from("t,M1,M2\n");
        for i in 0..n {
            t.push_str(&f(i));
        }
        t
    };
    let good_row = |i: usize| {
        format!(
            "{},{},{}\n",
            i as f64 * 0.01,
            (i as f64 * 0.15).sin(),
            (i as f64 * 0.15).cos()
        )
    };
    let short = write("short.csv", rows(100, &good_row));
    let uneven = write(
        "uneven.csv",
        rows(400, &|i| {
            if i == 200 {
                "2.005,0,0\n".into()
            } else {
                good_row(i)
            }
        }),
    );
    let nan = write(
        "nan.csv",
        rows(400, &|i| {
            if i == 7 {
                "0.07,NaN,0\n".into()
            } else {
                good_row(i)
            }
        }),
    );
    let good = write("good.csv", rows(400, &good_row));
    let out = dir.join("out");
    let id = |data: &Path, extra: &[&str]| {
        let mut a = vec![
            "identify",
            s(data),
            "--model",
            "models/testbed.toml",
            "--out",
            s(&out),
        ];
        a.extend_from_slice(extra);
        flex(&a)
    };
    let cases: Vec<(Output, &str)> = vec![
        (
            id(&short, &["--free", "hinge.stiffness"]),
            "too few samples",
        ),
        (
            id(&uneven, &["--free", "hinge.stiffness"]),
            "not uniformly spaced",
        ),
        (
            id(&nan, &["--free", "hinge.stiffness"]),
            "not a finite number",
        ),
        // Without --free identify only measures (tests/cli_conventions.rs); bounds then
        // have nothing to bound.
        (
            id(&good, &["--bounds", "hinge.stiffness=1:2"]),
            "--bounds: only with --free",
        ),
        (
            id(&good, &["--free", "hinge.stifness"]),
            "unknown parameter",
        ),
        (
            id(
                &good,
                &[
                    "--free",
                    "hinge.stiffness",
                    "--bounds",
                    "hinge.stiffness=5:1",
                ],
            ),
            "bounds",
        ),
        (
            // remspatial's task has no [controller] table, and no plant file is given.
            flex(&[
                "run-experiment",
                "tasks/remspatial.toml",
                "--trajectory",
                s(&good),
                "--out",
                s(&out),
            ]),
            "no PD gains",
        ),
        (
            flex(&[
                "run-experiment",
                "tasks/testbed-task1.toml",
                "--trajectory",
                s(&good),
                "--plant",
                "plants/testbed.toml",
                "--out",
                s(&out),
            ]),
            "q_shoulder",
        ),
        (
            flex(&[
                "run-experiment",
                "--test",
                "wiggle",
                "--plant",
                "plants/testbed.toml",
                "--out",
                s(&out),
            ]),
            "unknown vibration test",
        ),
        (
            flex(&["run-experiment", "--test", "pluck", "--out", s(&out)]),
            "--plant",
        ),
    ];
    for (o, fragment) in cases {
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{fragment}: {e}");
        assert!(e.contains(fragment), "expected `{fragment}` in: {e}");
        assert_eq!(e.trim().lines().count(), 1, "one-line error: {e}");
    }
    assert!(!out.exists(), "a failed command wrote output");
}
