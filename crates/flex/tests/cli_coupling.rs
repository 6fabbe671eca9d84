//! `flex coupling-map` as a user runs it: the built binary on the benchmark tasks and models,
//! and on bad input.

use std::path::Path;

mod common;
use common::{flex, stderr, temp_dir};

/// A CSV file as (header, rows of numbers).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header = r.headers().unwrap().iter().map(str::to_owned).collect();
    let rows = r
        .records()
        .map(|rec| {
            rec.unwrap()
                .iter()
                .map(|v| v.parse::<f64>().unwrap())
                .collect()
        })
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

/// REMSPATIAL's task with `--plan`: coupling.csv has 101² rows whose λ_max vanishes (to 1e-12 of
/// the maximum: the values printed are round-off, ~1e-32 relative) on q2 = ±90° and whose
/// least-coupling direction at q2 = 0 is pure elbow (to 1e-12); the planned path runs from the
/// start to the goal and rolls the elbow to |q2| ≥ 80° before the shoulder covers 20 % of its
/// travel; planned_knots.csv has the task's 500 knots; the figure is an SVG naming the path.
#[test]
fn remspatial_task_map_and_plan() {
    let out = temp_dir("remspatial");
    let o = flex(&[
        "coupling-map",
        "tasks/remspatial.toml",
        "--joints",
        "1,2",
        "--plan",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));

    let (h, rows) = read_csv(&out.join("coupling.csv"));
    assert_eq!(rows.len(), 101 * 101);
    let (q2, lmax, di, dj) = (
        col(&h, "q_elbow_deg"),
        col(&h, "lambda_max"),
        col(&h, "dir_shoulder"),
        col(&h, "dir_elbow"),
    );
    let top = rows.iter().map(|r| r[lmax]).fold(0.0, f64::max);
    assert!(top > 0.0);
    let mut seen = [0, 0];
    for r in &rows {
        if (r[q2].abs() - 90.0).abs() < 1e-9 {
            assert!(r[lmax] <= 1e-12 * top, "{r:?}");
            seen[0] += 1;
        }
        if r[q2] == 0.0 {
            assert!(r[di].abs() < 1e-12 && (r[dj] - 1.0).abs() < 1e-12, "{r:?}");
            assert!((r[lmax] - top).abs() <= 1e-12 * top);
            seen[1] += 1;
        }
    }
    assert_eq!(seen, [202, 101]);

    let (h, path) = read_csv(&out.join("planned_path.csv"));
    assert_eq!(h, ["s_deg", "q_shoulder_deg", "q_elbow_deg", "corner"]);
    // Two corners (rest points), both with the elbow rolled past 80°.
    let corners: Vec<&Vec<f64>> = path.iter().filter(|r| r[3] == 1.0).collect();
    assert_eq!(corners.len(), 2);
    assert!(corners.iter().all(|r| r[2].abs() >= 80.0), "{corners:?}");
    let first = &path[0];
    let last = &path[path.len() - 1];
    assert!((first[1] + 90.0).abs() < 1e-9 && first[2].abs() < 1e-9);
    assert!((last[1] - 90.0).abs() < 1e-9 && last[2].abs() < 1e-9);
    let at80 = path
        .iter()
        .find(|r| r[2].abs() >= 80.0)
        .expect("the elbow never reaches 80°");
    assert!((at80[1] + 90.0) / 180.0 < 0.2, "shoulder at {}°", at80[1]);
    assert!(path.windows(2).all(|w| w[1][0] > w[0][0]));

    let (h, knots) = read_csv(&out.join("planned_knots.csv"));
    assert_eq!(h, ["t", "shoulder", "elbow"]);
    assert_eq!(knots.len(), 500);
    for (k, r) in knots.iter().enumerate() {
        assert!((r[0] - 5.0 * (k + 1) as f64 / 501.0).abs() < 1e-12);
    }

    let svg = std::fs::read_to_string(out.join("coupling_map.svg")).unwrap();
    assert!(svg.starts_with("<svg"));
    assert!(svg.contains("planned path") && svg.contains("start") && svg.contains("goal"));
    let _ = std::fs::remove_dir_all(&out);
}

/// A model file (no start/goal), a rectangular grid and ranges: the table spans exactly the
/// ranges, q_i fastest; `--path` draws a trajectory CSV in radians and the planned path CSV in
/// degrees, each named in the legend; a path file lacking the joints' columns exits 2.
#[test]
fn model_map_with_ranges_grid_and_paths() {
    let out = temp_dir("paths");
    let traj = out.join("run").join("trajectory.csv");
    std::fs::create_dir_all(traj.parent().unwrap()).unwrap();
    std::fs::write(
        &traj,
        "t,q_shoulder,q_elbow,qd_shoulder\n0,-1.5,0,0\n1,0,1.5,0\n2,1.5,0,0\n",
    )
    .unwrap();
    let planned = out.join("planned.csv");
    std::fs::write(
        &planned,
        "s_deg,q_shoulder_deg,q_elbow_deg\n0,-90,0\n90,-90,90\n",
    )
    .unwrap();
    let o = flex(&[
        "coupling-map",
        "models/remspatial.toml",
        "--joints",
        "shoulder,elbow",
        "--range",
        "-90:90,0:180",
        "--grid",
        "11x21",
        "--scale",
        "log",
        "--path",
        traj.to_str().unwrap(),
        "--path",
        planned.to_str().unwrap(),
        "--out",
        out.join("map").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let (h, rows) = read_csv(&out.join("map").join("coupling.csv"));
    assert_eq!(rows.len(), 11 * 21);
    let (a, b) = (col(&h, "q_shoulder_deg"), col(&h, "q_elbow_deg"));
    assert_eq!((rows[0][a], rows[0][b]), (-90.0, 0.0));
    assert_eq!((rows[1][a], rows[1][b]), (-72.0, 0.0));
    assert_eq!((rows[11][a], rows[11][b]), (-90.0, 9.0));
    let lastrow = &rows[rows.len() - 1];
    assert!((lastrow[a] - 90.0).abs() < 1e-12 && (lastrow[b] - 180.0).abs() < 1e-12);
    let svg = std::fs::read_to_string(out.join("map").join("coupling_map.svg")).unwrap();
    assert!(svg.contains("run/trajectory") && svg.contains("planned") && svg.contains("log scale"));

    let bad = out.join("bad.csv");
    std::fs::write(&bad, "t,q_shoulder\n0,1\n").unwrap();
    let o = flex(&[
        "coupling-map",
        "models/remspatial.toml",
        "--joints",
        "1,2",
        "--path",
        bad.to_str().unwrap(),
        "--out",
        out.join("bad").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("q_elbow"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&out);
}

/// Bad input exits 2 with a message naming the problem, before anything is written: a joint
/// the model lacks (by number or name), the same joint twice, a range with min ≥ max, a grid of
/// 0 or 1, `--plan` without a task, `--at` with the wrong count.
#[test]
fn bad_input_exits_2() {
    let out = temp_dir("bad");
    let dir = out.join("never");
    let d = dir.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["models/remspatial.toml", "--joints", "1,3"], "no joint 3"),
        (&["models/remspatial.toml", "--joints", "0,1"], "no joint 0"),
        (
            &["models/remspatial.toml", "--joints", "shoulder,wrist"],
            "no joint \"wrist\"",
        ),
        (
            &["models/remspatial.toml", "--joints", "1"],
            "exactly two joints",
        ),
        (
            &["models/remspatial.toml", "--joints", "2,elbow"],
            "must differ",
        ),
        (
            &[
                "models/remspatial.toml",
                "--joints",
                "1,2",
                "--range",
                "10:10",
            ],
            "minimum must be below",
        ),
        (
            &[
                "models/remspatial.toml",
                "--joints",
                "1,2",
                "--range",
                "-90:90,20:-20",
            ],
            "minimum must be below",
        ),
        (
            &[
                "models/remspatial.toml",
                "--joints",
                "1,2",
                "--range",
                "-90",
            ],
            "MIN:MAX",
        ),
        (
            &["models/remspatial.toml", "--joints", "1,2", "--grid", "0"],
            "at least 2 grid points",
        ),
        (
            &["models/remspatial.toml", "--joints", "1,2", "--grid", "1"],
            "at least 2 grid points",
        ),
        (
            &[
                "models/remspatial.toml",
                "--joints",
                "1,2",
                "--grid",
                "31x1",
            ],
            "at least 2 grid points",
        ),
        (
            &["models/remspatial.toml", "--joints", "1,2", "--grid", "ten"],
            "N or NxM",
        ),
        (
            &["models/remspatial.toml", "--joints", "1,2", "--plan"],
            "needs a task file",
        ),
        (
            &["models/laura-sara.toml", "--joints", "3,4", "--at", "0,0"],
            "give 3 angles",
        ),
        (
            &[
                "tasks/remspatial.toml",
                "--joints",
                "1,2",
                "--plan",
                "--range",
                "0:90,-180:180",
            ],
            "outside the map",
        ),
        (
            &["models/no-such-model.toml", "--joints", "1,2"],
            "no-such-model.toml",
        ),
    ];
    for (args, expect) in cases {
        let mut all = vec!["coupling-map"];
        all.extend_from_slice(args);
        all.extend_from_slice(&["--out", d]);
        let o = flex(&all);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(expect),
            "{args:?}: expected \"{expect}\" in: {err}"
        );
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(!dir.exists(), "{args:?} wrote {d}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// A 201 × 201 map of the testbed (the benchmark size) writes a figure under 5 MB, and its
/// λ_max follows the testbed's λ₀ cos² q2 (the beam bends tangentially at q2 = 0 and radially
/// at ±90°, where the map cannot see radial accelerations) to 1e-9 relative (the CSV's 13
/// significant digits and the evaluation's round-off).
#[test]
fn testbed_201_map_is_small_and_cos_squared() {
    let out = temp_dir("testbed");
    let o = flex(&[
        "coupling-map",
        "tasks/testbed-task1.toml",
        "--joints",
        "1,2",
        "--grid",
        "201",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let size = std::fs::metadata(out.join("coupling_map.svg"))
        .unwrap()
        .len();
    assert!(size < 5_000_000, "{size} bytes");
    let (h, rows) = read_csv(&out.join("coupling.csv"));
    assert_eq!(rows.len(), 201 * 201);
    let (q2, lmax) = (col(&h, "q_elbow_deg"), col(&h, "lambda_max"));
    let top = rows.iter().map(|r| r[lmax]).fold(0.0, f64::max);
    for r in &rows {
        let c = r[q2].to_radians().cos();
        assert!((r[lmax] - top * c * c).abs() <= 1e-9 * top, "{r:?}");
    }
    let _ = std::fs::remove_dir_all(&out);
}
