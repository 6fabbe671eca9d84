//! Models from URDF files: the testbed as `models/testbed.urdf` with its overlay
//! `models/testbed-urdf.toml` is the model of `models/testbed.toml` (the same natural frequencies
//! to 1e-9 at several configurations, the same mass matrix), and every broken URDF model under
//! `tests/broken/urdf` fails naming the file, the line and the element its `.expected` sibling
//! gives.

use std::path::{Path, PathBuf};

use flex_multibody::desc::LinkDesc;
use flex_multibody::file::load_model;
use flex_multibody::{GravityStiffness, Model};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn testbeds() -> (Model, Model) {
    let toml = load_model(&root().join("models/testbed.toml")).unwrap_or_else(|e| panic!("{e}"));
    let urdf =
        load_model(&root().join("models/testbed-urdf.toml")).unwrap_or_else(|e| panic!("{e}"));
    (Model::new(toml), Model::new(urdf))
}

#[test]
fn urdf_testbed_has_the_toml_testbeds_frequencies() {
    let (toml, urdf) = testbeds();
    assert_eq!(urdf.desc().name, "testbed", "the URDF robot's name");
    assert_eq!(
        urdf.joint_names().collect::<Vec<_>>(),
        toml.joint_names().collect::<Vec<_>>()
    );
    assert!(matches!(urdf.desc().joints[0].link, LinkDesc::Rigid(_)));
    assert!(matches!(urdf.desc().joints[1].link, LinkDesc::Flexible(_)));
    for q in [[0.0, 0.0], [0.3, 1.2], [-2.0, 2.5]] {
        for gravity in [GravityStiffness::Include, GravityStiffness::Exclude] {
            let f_toml = toml
                .natural_modes(&mut toml.workspace(), &q, gravity)
                .unwrap()
                .frequencies_hz;
            let f_urdf = urdf
                .natural_modes(&mut urdf.workspace(), &q, gravity)
                .unwrap()
                .frequencies_hz;
            assert_eq!(f_toml.len(), 3);
            assert_eq!(f_toml.len(), f_urdf.len());
            for (a, b) in f_toml.iter().zip(&f_urdf) {
                let rel = (a - b).abs() / a;
                assert!(rel < 1e-9, "q = {q:?}: {f_toml:?} vs {f_urdf:?} ({rel:e})");
            }
        }
    }
}

/// Not only the locked-arm modes: the whole mass matrix and the gravity forces agree, so the
/// joints' inertias (which locked modes do not see) came through too.
#[test]
fn urdf_testbed_has_the_toml_testbeds_mass_matrix_and_gravity() {
    let (toml, urdf) = testbeds();
    let n = toml.n_coords();
    assert_eq!(n, urdf.n_coords());
    let q: Vec<f64> = (0..n).map(|i| 0.2 + 0.3 * i as f64).collect();
    let qd: Vec<f64> = (0..n).map(|i| 0.5 - 0.2 * i as f64).collect();
    let (mut wt, mut wu) = (toml.workspace(), urdf.workspace());
    let (mt, ht) = toml.mass_and_nonlinear(&mut wt, &q, &qd).unwrap();
    let (mu, hu) = urdf.mass_and_nonlinear(&mut wu, &q, &qd).unwrap();
    let scale = mt.amax();
    assert!((mt - mu).amax() < 1e-12 * scale, "{mt} vs {mu}");
    let scale = ht.amax();
    assert!((ht - hu).amax() < 1e-12 * scale, "{ht} vs {hu}");
}

/// Each non-empty line of `<name>.expected` must occur in the one-line message.
#[test]
fn broken_urdf_models_name_the_file_and_the_element() {
    let dir = root().join("tests/broken/urdf");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 8, "only {} broken URDF models", files.len());
    for file in &files {
        let expected = std::fs::read_to_string(file.with_extension("expected"))
            .unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        let err = match load_model(file) {
            Ok(_) => panic!("{} loaded without error", file.display()),
            Err(e) => e,
        };
        let msg = err.to_string();
        assert!(!msg.contains('\n'), "message spans lines: {msg}");
        for line in expected.lines().filter(|l| !l.trim().is_empty()) {
            assert!(msg.contains(line), "\n  got:  {msg}\n  want: {line}");
        }
    }
}
