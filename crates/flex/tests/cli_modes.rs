//! `flex modes` as a user runs it: the built binary on the benchmark models and on broken ones.

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::{flex, root, stderr, temp_dir};

fn frequencies(o: &Output) -> Vec<f64> {
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not JSON ({e}): {}",
            String::from_utf8_lossy(&o.stdout)
        )
    });
    v["frequencies_hz"]
        .as_array()
        .expect("frequencies_hz array")
        .iter()
        .map(|f| f.as_f64().expect("a number"))
        .collect()
}

/// Each benchmark model has one mode per elastic coordinate (1 element = 2 per beam, +1 per
/// hinge), all finite, positive and strictly ascending.
#[test]
fn benchmark_models_have_finite_positive_ascending_frequencies() {
    for (model, count) in [
        ("remspatial", 2),
        ("remgravity", 2),
        ("laura-sara", 4),
        ("testbed", 3),
    ] {
        let o = flex(&["modes", &format!("models/{model}.toml"), "--json"]);
        assert_eq!(o.status.code(), Some(0), "{model}: {}", stderr(&o));
        let f = frequencies(&o);
        assert_eq!(f.len(), count, "{model}: {f:?}");
        assert!(
            f.iter().all(|x| x.is_finite() && *x > 0.0),
            "{model}: {f:?}"
        );
        assert!(f.windows(2).all(|w| w[0] < w[1]), "{model}: {f:?}");
    }
}

/// The testbed's beam stands vertically under its payload: gravity's linearised stiffness is a
/// compressive load that softens the first (bending) mode. REMSPATIAL has no gravity, so the
/// flag changes nothing there.
#[test]
fn gravity_stiffness_softens_the_testbed_and_leaves_remspatial_alone() {
    let with = frequencies(&flex(&["modes", "models/testbed.toml", "--json"]));
    let without = frequencies(&flex(&[
        "modes",
        "models/testbed.toml",
        "--json",
        "--no-gravity-stiffness",
    ]));
    assert!(with[0] < without[0], "{with:?} vs {without:?}");
    let with = frequencies(&flex(&["modes", "models/remspatial.toml", "--json"]));
    let without = frequencies(&flex(&[
        "modes",
        "models/remspatial.toml",
        "--json",
        "--no-gravity-stiffness",
    ]));
    assert_eq!(with, without);
}

/// The table prints the same frequencies as the JSON, to its 6 decimals.
#[test]
fn table_output_matches_json() {
    let json = frequencies(&flex(&["modes", "models/laura-sara.toml", "--json"]));
    let o = flex(&["modes", "models/laura-sara.toml"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    let table: Vec<f64> = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("mode"))
        .map(|l| l.split_whitespace().nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(table.len(), json.len(), "{text}");
    for (t, j) in table.iter().zip(&json) {
        assert!((t - j).abs() <= 5e-7, "{t} vs {j}");
    }
}

/// Every broken model exits 2 with its `.expected` message (a first line starting with ':' must
/// directly follow the path, pinning the line and key).
#[test]
fn broken_models_exit_2_naming_path_and_line() {
    let dir = root().join("tests/broken/models");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "only {} broken models", files.len());
    for file in &files {
        let rel = Path::new("tests/broken/models").join(file.file_name().unwrap());
        let rel = rel.to_str().unwrap();
        let expected = std::fs::read_to_string(file.with_extension("expected")).unwrap();
        let o = flex(&["modes", rel]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{rel}: {err}");
        assert!(o.stdout.is_empty(), "{rel}: printed {:?}", o.stdout);
        for (i, line) in expected
            .lines()
            .filter(|l| !l.trim().is_empty())
            .enumerate()
        {
            let want = if i == 0 && line.starts_with(':') {
                format!("{rel}{line}")
            } else {
                line.to_owned()
            };
            assert!(err.contains(&want), "{rel}:\n  got:  {err}\n  want: {want}");
        }
    }
}

#[test]
fn missing_model_file_exits_2_naming_it() {
    let o = flex(&["modes", "models/no-such-model.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("models/no-such-model.toml"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn at_with_the_wrong_count_exits_2() {
    for at in ["10", "10,20,30"] {
        let o = flex(&["modes", "models/testbed.toml", "--at", at]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("has 2 joints (shoulder, elbow)"), "{err}");
    }
}

/// A copy of REMSPATIAL with shoulder limits [−100°, 100°]: 90° is accepted; ±120° and NaN are
/// refused with exit 2.
#[test]
fn at_outside_the_joint_limits_exits_2() {
    let dir = temp_dir("limits");
    let text = std::fs::read_to_string(root().join("models/remspatial.toml")).unwrap();
    let needle = "axis = [0, 0, 1]";
    assert_eq!(text.matches(needle).count(), 1);
    let text = text.replace(needle, &format!("{needle}\nlimits = [-100, 100]"));
    let model = dir.join("limited.toml");
    std::fs::write(&model, text).unwrap();
    let model = model.to_str().unwrap();

    let o = flex(&["modes", model, "--at", "90,0", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(frequencies(&o).len(), 2);

    let o = flex(&["modes", model, "--at", "120,0"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("joint shoulder at 120° is outside its limits [-100°, 100°]"),
        "{err}"
    );

    let o = flex(&["modes", model, "--at", "-120,0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));

    let o = flex(&["modes", model, "--at", "NaN,0"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("not finite"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The testbed meshed with 8 elements, 2 modes kept and damping 0.02, written to `dir`.
fn damped_modal_testbed(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(root().join("models/testbed.toml")).unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with("elements = 1"))
        .expect("the testbed's elements line");
    let text = text.replace(line, "elements = 8\nmodes = 2\ndamping_ratio = 0.02");
    let model = dir.join("testbed-modal.toml");
    std::fs::write(&model, text).unwrap();
    model
}

/// `--out` writes modes.csv (21 samples per beam and mode, the frequencies and damping ratios
/// of the JSON, shapes normalised to a largest displacement of 1) and modes.svg; `--json` has
/// the damping ratios: 0.02 for every mode of the damped link alone (no gravity stiffness).
#[test]
fn out_writes_mode_shapes_and_json_has_damping_ratios() {
    let dir = temp_dir("modes-out");
    let model = damped_modal_testbed(&dir);
    let out = dir.join("out");
    let o = flex(&[
        "modes",
        model.to_str().unwrap(),
        "--json",
        "--no-gravity-stiffness",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let f = frequencies(&o);
    let z: Vec<f64> = v["damping_ratios"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!((f.len(), z.len()), (3, 3), "hinge and two modes");
    for zi in &z {
        assert!((zi - 0.02).abs() < 1e-10, "{z:?}");
    }
    let csv = std::fs::read_to_string(out.join("modes.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "mode,frequency_hz,damping_ratio,joint,x_m,displacement,deflection"
    );
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    assert_eq!(rows.len(), 3 * 21);
    for mode in 1..=3 {
        let r: Vec<&Vec<String>> = rows.iter().filter(|r| r[0] == mode.to_string()).collect();
        assert_eq!(r.len(), 21);
        let num = |s: &str| s.parse::<f64>().unwrap();
        assert!((num(&r[0][1]) - f[mode - 1]).abs() <= 1e-9 * f[mode - 1]);
        assert!((num(&r[0][2]) - z[mode - 1]).abs() <= 1e-12);
        assert!(r.iter().all(|row| row[3] == "elbow"));
        assert_eq!((num(&r[0][4]), num(&r[20][4])), (0.0, 0.5));
        let big = r.iter().map(|row| num(&row[5])).fold(0.0_f64, f64::max);
        assert!(
            (big - 1.0).abs() < 1e-12,
            "mode {mode}: largest displacement {big}"
        );
        assert_eq!(num(&r[0][5]), 0.0, "the clamped root does not move");
    }
    let svg = std::fs::read_to_string(out.join("modes.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("mode 1"),
        "{}",
        &svg[..100]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The testbed from its URDF (`models/testbed.urdf` under `models/testbed-urdf.toml`) has the
/// TOML testbed's frequencies; a broken URDF exits 2 naming the URDF file, line and element.
#[test]
fn urdf_models_load_and_broken_urdf_exits_2_naming_file_and_element() {
    let toml = frequencies(&flex(&["modes", "models/testbed.toml", "--json"]));
    let o = flex(&["modes", "models/testbed-urdf.toml", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let urdf = frequencies(&o);
    assert_eq!(toml.len(), urdf.len());
    for (a, b) in toml.iter().zip(&urdf) {
        assert!((a - b).abs() <= 1e-9 * a, "{toml:?} vs {urdf:?}");
    }
    for (file, want) in [
        (
            "missing-parent",
            "tests/broken/urdf/missing-parent.urdf:16: <joint name=\"elbow\">: parent link \"upper\" is not defined",
        ),
        ("truncated", "tests/broken/urdf/truncated.urdf: not a valid URDF"),
    ] {
        let o = flex(&["modes", &format!("tests/broken/urdf/{file}.toml")]);
        assert_eq!(o.status.code(), Some(2), "{file}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(err.contains(want), "{file}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
}
