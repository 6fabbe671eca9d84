//! Locked-arm natural frequencies of the benchmark models against the independent reference
//! (`tests/reference/reference.json`: the same arms' Lagrange equations built symbolically by
//! another implementation, see `tests/reference/README.md`). A wrong mass matrix, stiffness or
//! gravity term in this crate moves these frequencies; the reference does not share any code
//! with it.

mod common;

use common::{benchmark, repo_root};
use flex_multibody::desc::LinkDesc;
use flex_multibody::{GravityStiffness, Model};
use std::f64::consts::FRAC_PI_2;

/// Relative agreement required: 1e-4, the agreement asked of an independent implementation. Both sides solve the same linear eigenproblem
/// of the same discretisation, so they agree to round-off (measured ≤ 5e-14, see the printout).
const TOL: f64 = 1e-4;

fn reference() -> serde_json::Value {
    let path = repo_root().join("tests/reference/reference.json");
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

fn without_hinge(model: &Model) -> Model {
    let mut desc = model.desc().clone();
    for j in &mut desc.joints {
        if let LinkDesc::Flexible(f) = &mut j.link {
            f.hinge = None;
        }
    }
    Model::new(desc)
}

#[test]
fn locked_frequencies_match_the_reference() {
    let reference = reference();
    let cases: Vec<(&str, Model, Vec<f64>, GravityStiffness)> = vec![
        (
            "REMSPATIAL (0,0)",
            benchmark("remspatial"),
            vec![0.0, 0.0],
            GravityStiffness::Include,
        ),
        (
            "REMSPATIAL (0,90deg)",
            benchmark("remspatial"),
            vec![0.0, FRAC_PI_2],
            GravityStiffness::Include,
        ),
        (
            "REMGRAVITY (0,0)",
            benchmark("remgravity"),
            vec![0.0, 0.0],
            GravityStiffness::Include,
        ),
        (
            "LAURA-SARA all-zero",
            benchmark("laura-sara"),
            vec![0.0; 5],
            GravityStiffness::Include,
        ),
        (
            "TESTBED gravity, hinge",
            benchmark("testbed"),
            vec![0.0; 2],
            GravityStiffness::Include,
        ),
        (
            "TESTBED no gravity, hinge",
            benchmark("testbed"),
            vec![0.0; 2],
            GravityStiffness::Exclude,
        ),
        (
            "TESTBED gravity, no hinge",
            without_hinge(&benchmark("testbed")),
            vec![0.0; 2],
            GravityStiffness::Include,
        ),
        (
            "TESTBED no gravity, no hinge",
            without_hinge(&benchmark("testbed")),
            vec![0.0; 2],
            GravityStiffness::Exclude,
        ),
    ];
    let table = &reference["frequencies_hz"];
    assert_eq!(
        table.as_object().unwrap().len(),
        cases.len(),
        "every reference case is tested"
    );
    let mut worst: f64 = 0.0;
    for (key, model, q_r, gravity) in cases {
        let expected: Vec<f64> = table[key]
            .as_array()
            .unwrap_or_else(|| panic!("no reference for {key}"))
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let mut ws = model.workspace();
        let got = model
            .natural_modes(&mut ws, &q_r, gravity)
            .unwrap()
            .frequencies_hz;
        assert_eq!(got.len(), expected.len(), "{key}: {got:?} vs {expected:?}");
        for (i, (g, e)) in got.iter().zip(&expected).enumerate() {
            let rel = (g - e).abs() / e;
            worst = worst.max(rel);
            eprintln!(
                "{key} mode {}: {g:.10} Hz vs {e:.10} Hz (rel {rel:.1e})",
                i + 1
            );
            assert!(
                rel <= TOL,
                "{key} mode {}: {g} Hz vs {e} Hz (rel {rel:.2e})",
                i + 1
            );
        }
    }
    eprintln!("largest relative difference {worst:.1e}");
}
