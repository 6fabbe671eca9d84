//! Bounded resources and sane values: absurd counts, sizes, rates and tolerances exit 2 naming
//! the option or key and its ceiling before anything is allocated; special files are refused;
//! and the messages of a buckling arm, a negative option, bad bounds and a constant record say
//! what is wrong. Each test names the failure it reproduces.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::{Duration, Instant};

mod common;
use common::{flex, simulate_quintic, stderr, temp_dir};

/// A scratch copy of the project's models/, tasks/, plants/ and data/, so that edited copies
/// of a file resolve their relative paths as the originals do.
fn project_copy(tag: &str) -> PathBuf {
    let dir = temp_dir(tag);
    for sub in ["models", "tasks", "plants", "data"] {
        let to = dir.join(sub);
        std::fs::create_dir_all(&to).unwrap();
        for e in std::fs::read_dir(common::root().join(sub)).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, to.join(p.file_name().unwrap())).unwrap();
        }
    }
    dir
}

/// Writes `dir/sub/name` as the project file `sub/from` with `edits` (old → new) applied.
fn edited(dir: &Path, sub: &str, from: &str, name: &str, edits: &[(&str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(dir.join(sub).join(from)).unwrap();
    for (old, new) in edits {
        assert!(text.contains(old), "{from} has no `{old}`");
        text = text.replacen(old, new, 1);
    }
    let p = dir.join(sub).join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `flex args` exits 2 within a few seconds, with every `needles` in its one-line message,
/// and (if `out` is given) writes nothing there.
fn refused(args: &[&str], needles: &[&str], out: Option<&Path>) -> Output {
    let started = Instant::now();
    let o = flex(args);
    let took = started.elapsed();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: no `{n}` in: {err}");
    }
    assert!(took < Duration::from_secs(10), "{args:?}: took {took:?}");
    if let Some(out) = out {
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
    o
}

/// Reproduces: `elements = 10000000000` panicked ("capacity overflow", exit 101) and
/// `elements = 100000` aborted on a 320 GB allocation (exit 134) in `flex modes`; 5 000 rigid
/// joints took over 4 GB, 1 000 elements over 60 s. Now each exits 2 at once naming the key
/// and the ceiling.
#[test]
fn model_sizes_have_ceilings() {
    let dir = project_copy("limits-model");
    for (elements, needle) in [
        ("10000000000", "at most 50 beam elements per link"),
        ("100000", "at most 50 beam elements per link"),
        ("1000", "at most 50 beam elements per link"),
    ] {
        let m = edited(
            &dir,
            "models",
            "testbed.toml",
            "many.toml",
            &[("elements = 1 ", &format!("elements = {elements} "))],
        );
        refused(
            &["modes", s(&m)],
            &["many.toml:", "joint[1].link.elements", needle],
            None,
        );
    }
    let mut text = String::from("name = \"chain\"\n");
    for i in 0..5000 {
        text.push_str(&format!(
            "[[joint]]\nname = \"j{i}\"\naxis = [0, 0, 1]\n[joint.link]\ntype = \"rigid\"\nlength = 0.1\nmass = 1.0\n"
        ));
    }
    let m = dir.join("models/chain.toml");
    std::fs::write(&m, text).unwrap();
    refused(
        &["modes", s(&m)],
        &["chain.toml:", "joint[16]", "at most 16 joints"],
        None,
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Reproduces: `/dev/zero` as a trajectory or model file was read without end (24 GB, then
/// the OOM killer). Now a device, a directory or a FIFO is refused as not a regular file.
#[test]
fn special_files_are_refused() {
    let dir = temp_dir("limits-special");
    let out = dir.join("x");
    refused(
        &[
            "simulate",
            "tasks/testbed-task1.toml",
            "--trajectory",
            "/dev/zero",
            "--out",
            s(&out),
        ],
        &["/dev/zero", "not a regular file"],
        Some(&out),
    );
    refused(&["modes", "/dev/zero"], &["not a regular file"], None);
    refused(&["modes", "models"], &["not a regular file"], None);
    let fifo = dir.join("pipe.csv");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    refused(
        &[
            "identify",
            s(&fifo),
            "--model",
            "models/testbed.toml",
            "--free",
            "ei",
            "--out",
            s(&out),
        ],
        &["pipe.csv", "not a regular file"],
        Some(&out),
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Reproduces: huge counts aborted (exit 134) instead of exit 2: run-experiment `--settle 1e9`,
/// `--test pluck --duration 1e9`, simulate `--samples 1000000000`, optimize `--knots 10000000`;
/// a plant with `control_rate = 1e9` ran without end. Now each exits 2 at once naming the
/// option or key and its ceiling, and writes nothing.
#[test]
fn counts_times_and_rates_have_ceilings() {
    let dir = project_copy("limits-counts");
    let out = dir.join("x");
    let o = simulate_quintic("tasks/testbed-task1.toml", 101, &dir.join("sim"));
    assert!(o.status.success(), "{}", stderr(&o));
    let traj = dir.join("sim/trajectory.csv");
    refused(
        &[
            "run-experiment",
            "tasks/testbed-task1.toml",
            "--trajectory",
            s(&traj),
            "--settle",
            "1e9",
            "--out",
            s(&out),
        ],
        &["control periods", "ceiling of 4e6"],
        Some(&out),
    );
    refused(
        &[
            "run-experiment",
            "tasks/testbed-task1.toml",
            "--trajectory",
            s(&traj),
            "--rate",
            "4000",
            "--settle",
            "400",
            "--out",
            s(&out),
        ],
        &["log rows", "ceiling of 1e6"],
        Some(&out),
    );
    refused(
        &[
            "run-experiment",
            "--plant",
            "plants/testbed.toml",
            "--test",
            "pluck",
            "--duration",
            "1e9",
            "--out",
            s(&out),
        ],
        &["--duration", "at most 1000 s"],
        Some(&out),
    );
    refused(
        &[
            "simulate",
            "tasks/testbed-task1.toml",
            "--trajectory",
            "polynomial",
            "--samples",
            "1000000000",
            "--out",
            s(&out),
        ],
        &["--samples", "at most 100000 rows"],
        Some(&out),
    );
    refused(
        &[
            "optimize",
            "tasks/testbed-task1.toml",
            "--knots",
            "10000000",
            "--out",
            s(&out),
        ],
        &["--knots", "at most 2000"],
        Some(&out),
    );
    let plant = edited(
        &dir,
        "plants",
        "testbed.toml",
        "fast.toml",
        &[("control_rate = 4000.0", "control_rate = 1e9")],
    );
    refused(
        &[
            "run-experiment",
            "tasks/testbed-task1.toml",
            "--trajectory",
            s(&traj),
            "--plant",
            s(&plant),
            "--out",
            s(&out),
        ],
        &["fast.toml:", "control_rate", "[1, 100000] Hz"],
        Some(&out),
    );
    let task = edited(
        &dir,
        "tasks",
        "testbed-task1.toml",
        "long.toml",
        &[("duration = 4.0", "duration = 1e7")],
    );
    refused(
        &[
            "simulate",
            s(&task),
            "--trajectory",
            "polynomial",
            "--out",
            s(&out),
        ],
        &["long.toml:", "duration", "at most 1000 s"],
        Some(&out),
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Reproduces: a plant with `gauge_noise = 1e300` failed after the run, left a partial
/// log.csv, and blamed the output writer ("refusing to write a non-finite value"). Now the
/// plant file is refused naming the key, and nothing is written.
#[test]
fn absurd_sensor_noise_is_the_plant_files_error() {
    let dir = project_copy("limits-noise");
    let out = dir.join("x");
    let plant = edited(
        &dir,
        "plants",
        "testbed.toml",
        "noisy.toml",
        &[("gauge_noise = 0.003", "gauge_noise = 1e300")],
    );
    let o = simulate_quintic("tasks/testbed-task1.toml", 101, &dir.join("sim"));
    assert!(o.status.success());
    refused(
        &[
            "run-experiment",
            "tasks/testbed-task1.toml",
            "--trajectory",
            s(&dir.join("sim/trajectory.csv")),
            "--plant",
            s(&plant),
            "--out",
            s(&out),
        ],
        &["noisy.toml:", "sensors.gauge_noise", "at most 1000"],
        Some(&out),
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Reproduces: `[integrator] rtol = 1e10` was accepted and the run exited 0 with an energy
/// check of 1.04 (a 104 % error). Now the tolerances must lie in (0, 1e-2].
#[test]
fn integrator_tolerances_must_be_sane() {
    let dir = project_copy("limits-tol");
    let out = dir.join("x");
    for (key, value) in [
        ("rtol", "1e10"),
        ("atol", "5.0"),
        ("max_steps", "100000000000"),
    ] {
        let task = edited(
            &dir,
            "tasks",
            "testbed-task1.toml",
            "loose.toml",
            &[(
                "locked = []",
                &format!("locked = []\n\n[integrator]\n{key} = {value}"),
            )],
        );
        refused(
            &[
                "simulate",
                s(&task),
                "--trajectory",
                "polynomial",
                "--out",
                s(&out),
            ],
            &["loose.toml:", &format!("integrator.{key}")],
            Some(&out),
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Reproduces: a testbed copy with goal `shoulder = 1e-20` made the planner's lattice grow as
/// 1/Δ² and panic (and `coupling-map --plan` left a coupling.csv behind). Now the tiny move is
/// planned at once and the whole result is written.
#[test]
fn a_tiny_move_is_planned_at_once() {
    let dir = project_copy("limits-plan");
    let out = dir.join("map");
    let task = edited(
        &dir,
        "tasks",
        "testbed-task1.toml",
        "tiny.toml",
        &[("shoulder = 120.0", "shoulder = 1e-20")],
    );
    let started = Instant::now();
    let o = flex(&[
        "coupling-map",
        s(&task),
        "--joints",
        "1,2",
        "--grid",
        "41",
        "--plan",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(started.elapsed() < Duration::from_secs(20));
    for f in [
        "coupling.csv",
        "coupling_map.svg",
        "planned_path.csv",
        "planned_knots.csv",
    ] {
        assert!(out.join(f).exists(), "no {f}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Reproduces: a soft hinge (`stiffness = 1.0`) that gravity buckles was reported as "the
/// mass matrix is not positive definite". Now the message says that the linearised stiffness
/// K + K_g is not positive definite and that the arm buckles; without gravity's stiffness the
/// structural frequencies are still given.
#[test]
fn a_buckling_arm_is_reported_as_buckling() {
    let dir = project_copy("limits-buckle");
    let m = edited(
        &dir,
        "models",
        "testbed.toml",
        "soft.toml",
        &[("stiffness = 672.0", "stiffness = 1.0")],
    );
    let o = flex(&["modes", s(&m)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("K + K_g") && err.contains("buckles") && !err.contains("mass matrix"),
        "{err}"
    );
    let o = flex(&["modes", s(&m), "--no-gravity-stiffness"]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Reproduces the small ones: `--tol -1` was read as an unknown flag; the bounds error read
/// "need 0 ‹ ≤ lo < hi"; a constant record reported a "first frequency 0.1944 Hz"; a CSV
/// file's own errors (a broken quote, bad UTF-8) had no line. Now each says what is wrong.
#[test]
fn small_messages_say_what_is_wrong() {
    let dir = temp_dir("limits-small");
    let out = dir.join("x");
    refused(
        &[
            "optimize",
            "tasks/testbed-task1.toml",
            "--tol",
            "-1",
            "--out",
            s(&out),
        ],
        &["--tol: must be a finite number ≥ 0, got -1"],
        Some(&out),
    );
    refused(
        &[
            "identify",
            "data/pluck.csv",
            "--model",
            "models/testbed.toml",
            "--free",
            "elbow.hinge.stiffness",
            "--bounds",
            "elbow.hinge.stiffness=-1:5",
            "--out",
            s(&out),
        ],
        &["need 0 < lo < hi (positive bounds), got [-1, 5]"],
        Some(&out),
    );
    let mut constant = String::from("t,M1,M2\n");
    for k in 0..2000 {
        constant.push_str(&format!("{},0.5,0.25\n", k as f64 * 0.01));
    }
    let rec = dir.join("constant.csv");
    std::fs::write(&rec, constant).unwrap();
    refused(
        &[
            "identify",
            s(&rec),
            "--model",
            "models/testbed.toml",
            "--free",
            "elbow.hinge.stiffness",
            "--out",
            s(&out),
        ],
        &["constant.csv: the gauge readings are constant"],
        Some(&out),
    );
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, b"t,M1,M2\n0,1,1\n0.01,1,\xff\n").unwrap();
    refused(
        &[
            "identify",
            s(&bad),
            "--model",
            "models/testbed.toml",
            "--free",
            "elbow.hinge.stiffness",
            "--out",
            s(&out),
        ],
        &["bad.csv:3:", "not UTF-8"],
        Some(&out),
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
