//! Modal reduction, structural damping and the static equilibrium under gravity: the reduced
//! models keep the fine meshes' low frequencies, damping gives every mode of a link its ratio,
//! and the equilibrium solves the elastic rows at rest (with the closed form of a small sag).

mod common;

use common::{benchmark, variant_desc, Rng};
use flex_multibody::desc::LinkDesc;
use flex_multibody::{DynamicsError, GravityStiffness, Model};
use nalgebra::DMatrix;

fn first_frequency(model: &Model, q_r: &[f64]) -> f64 {
    let mut ws = model.workspace();
    model
        .natural_modes(&mut ws, q_r, GravityStiffness::Include)
        .unwrap()
        .frequencies_hz[0]
}

/// The testbed beam meshed with 8 and 16 elements, 2 modes kept: its first frequency (hinge,
/// beam, payload and gravity together) within 0.1 % of the full 8-element model's, and the
/// highest frequency that of the second mode, not the mesh's.
#[test]
fn two_modes_keep_the_fine_meshs_first_frequency() {
    let full = Model::new(variant_desc("testbed", 8, None, 0.0));
    let f_full = first_frequency(&full, &[0.0, 0.0]);
    for elements in [8, 16] {
        let reduced = Model::new(variant_desc("testbed", elements, Some(2), 0.0));
        assert_eq!(reduced.n_elastic(), 3, "hinge and two modes");
        let f = first_frequency(&reduced, &[0.0, 0.0]);
        let rel = f / f_full - 1.0;
        eprintln!("testbed {elements} elements, 2 modes: f1 = {f:.9} Hz, full 8: {f_full:.9} Hz, rel {rel:e}");
        // Measured: 1.6e-7 at both meshes (the hinge mode is almost rigid-body rotation of the
        // beam, which the hinge coordinate represents exactly).
        assert!(rel.abs() < 1e-3, "{elements} elements: {rel:e}");
        let mut ws = reduced.workspace();
        let modes = reduced
            .natural_modes(&mut ws, &[0.0, 0.0], GravityStiffness::Include)
            .unwrap();
        assert!(
            *modes.frequencies_hz.last().unwrap() < 100.0,
            "{elements} elements: {:?}",
            modes.frequencies_hz
        );
    }
}

/// Keeping every mode is a change of coordinates of the full model: the same frequencies.
#[test]
fn all_modes_reproduce_the_finite_element_model() {
    for base in ["testbed", "laura-sara", "remgravity"] {
        let full = Model::new(variant_desc(base, 3, None, 0.0));
        let modal = Model::new(variant_desc(base, 3, Some(6), 0.0));
        let m = full.n_rigid();
        let q = vec![0.4; m];
        let mut ws = full.workspace();
        let a = full
            .natural_modes(&mut ws, &q, GravityStiffness::Include)
            .unwrap()
            .frequencies_hz;
        let mut ws = modal.workspace();
        let b = modal
            .natural_modes(&mut ws, &q, GravityStiffness::Include)
            .unwrap()
            .frequencies_hz;
        for (x, y) in a.iter().zip(&b) {
            // Two eigen-solves of congruent pencils: agreement to the conditioning of the
            // basis (columns scaled to unit deflection), 1e-9 relative.
            assert!((x / y - 1.0).abs() < 1e-9, "{base}: {a:?} vs {b:?}");
        }
    }
}

/// Damping: every mode of a single damped link (the testbed's beam, clamped with the joints
/// locked, gravity's stiffness left out) decays with the ratio set, exactly; gravity's stiffness
/// shifts the frequencies and with them the ratios, slightly.
#[test]
fn every_mode_of_a_damped_link_has_its_ratio() {
    for (elements, modes) in [(1, None), (4, None), (8, Some(3))] {
        let model = Model::new(variant_desc("testbed", elements, modes, 0.015));
        assert!(model.is_damped());
        let mut ws = model.workspace();
        let m = model
            .natural_modes(&mut ws, &[0.3, 0.7], GravityStiffness::Exclude)
            .unwrap();
        for z in &m.damping_ratios {
            assert!(
                (z - 0.015).abs() < 1e-12,
                "{elements}/{modes:?}: {:?}",
                m.damping_ratios
            );
        }
        let d = model.damping();
        assert_eq!(d, &d.transpose(), "D symmetric");
        assert!(d.clone().symmetric_eigen().eigenvalues.min() > -1e-12 * d.amax());
    }
    let undamped = benchmark("testbed");
    assert!(!undamped.is_damped());
    assert_eq!(undamped.damping().amax(), 0.0);
}

/// REMGRAVITY with the elbow at 90° sags in its vertical bending plane. At the equilibrium the
/// state equation at rest gives no elastic acceleration; under a small gravity the sag is the
/// cantilever's closed form with the payload's force and moment and the beam's own weight.
#[test]
fn equilibrium_is_at_rest_and_matches_the_small_sag_closed_form() {
    let model = benchmark("remgravity");
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let q_r = [0.3, std::f64::consts::FRAC_PI_2];
    let mut ws = model.workspace();
    let mut qe = vec![0.0; s];
    model.static_equilibrium(&mut ws, &q_r, &mut qe).unwrap();
    assert!(qe[0].abs() > 0.01, "a visible sag: {qe:?}");
    let mut x = vec![0.0; model.n_state()];
    x[..m].copy_from_slice(&q_r);
    x[m..m + s].copy_from_slice(&qe);
    let mut xdot = vec![0.0; model.n_state()];
    model
        .state_derivative(&mut ws, &x, &[0.0, 0.0], &mut xdot)
        .unwrap();
    // Against the undeformed start's acceleration, the scale of the imbalance removed.
    x[m..m + s].fill(0.0);
    let mut xdot0 = vec![0.0; model.n_state()];
    model
        .state_derivative(&mut ws, &x, &[0.0, 0.0], &mut xdot0)
        .unwrap();
    let (rest, start) = (
        xdot[2 * m + s..]
            .iter()
            .fold(0.0_f64, |a, v| a.max(v.abs())),
        xdot0[2 * m + s..]
            .iter()
            .fold(0.0_f64, |a, v| a.max(v.abs())),
    );
    assert!(
        rest < 1e-12 * start,
        "q̈_e at equilibrium {rest:e} vs {start:e}"
    );

    // A gravity of 1e-4 g keeps the sag linear (relative geometric effects ~ slope² ~ 1e-9).
    let mut desc = variant_desc("remgravity", 8, None, 0.0);
    desc.gravity = [0.0, 0.0, -9.81e-4];
    let (ei, rho_a, l) = match &desc.joints[1].link {
        LinkDesc::Flexible(f) => (f.ei, f.mass_per_length, f.length),
        LinkDesc::Rigid(_) => unreachable!(),
    };
    let small = Model::new(desc);
    let mut ws = small.workspace();
    let mut qe = vec![0.0; small.n_elastic()];
    small.static_equilibrium(&mut ws, &q_r, &mut qe).unwrap();
    let g = 9.81e-4;
    let (p, moment) = (10.0 * g, 10.0 * g * 0.067);
    let exact = -(p * l.powi(3) / (3.0 * ei)
        + moment * l * l / (2.0 * ei)
        + rho_a * g * l.powi(4) / (8.0 * ei));
    let tip = qe[small.beams()[0].n_coords() - 2];
    // The tip force and moment are exact in cubic elements; the beam's own weight (a quartic
    // deflection) is not, by ~1e-6 of the sag at 8 elements; plus the rolled frame's
    // geometric nonlinearity, ~1e-8.
    assert!(
        (tip / exact - 1.0).abs() < 1e-5,
        "tip sag {tip:e} vs closed form {exact:e}"
    );
}

/// Where gravity does not load the beams — every benchmark task's start and goal — the
/// equilibrium is the undeformed state; the sensitivity matches finite differences; an arm too
/// heavy for its hinge has no equilibrium, and says so.
#[test]
fn equilibrium_edge_cases_and_sensitivity() {
    for (name, q_r) in [
        ("testbed", vec![0.0, 0.0]),
        (
            "testbed",
            vec![2.0943951023931953, std::f64::consts::FRAC_PI_2],
        ),
        ("remgravity", vec![-std::f64::consts::FRAC_PI_2, 0.0]),
        ("remspatial", vec![0.5, 1.0]),
    ] {
        let model = benchmark(name);
        let mut ws = model.workspace();
        let mut qe = vec![0.0; model.n_elastic()];
        model.static_equilibrium(&mut ws, &q_r, &mut qe).unwrap();
        assert!(qe.iter().all(|v| v.abs() < 1e-15), "{name} {q_r:?}: {qe:?}");
    }

    let model = Model::new(variant_desc("remgravity", 2, Some(3), 0.0));
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let mut ws = model.workspace();
    let mut rng = Rng::new(5);
    for _ in 0..3 {
        let q_r = [rng.uniform(-3.0, 3.0), rng.uniform(0.3, 1.3)];
        let mut qe = vec![0.0; s];
        model.static_equilibrium(&mut ws, &q_r, &mut qe).unwrap();
        let mut sens = DMatrix::zeros(s, m);
        model
            .equilibrium_sensitivity(&mut ws, &q_r, &qe, &mut sens)
            .unwrap();
        for j in 0..m {
            let h = 1e-6;
            let (mut qp, mut qm) = (q_r, q_r);
            qp[j] += h;
            qm[j] -= h;
            let (mut ep, mut em) = (qe.clone(), qe.clone());
            model.static_equilibrium(&mut ws, &qp, &mut ep).unwrap();
            model.static_equilibrium(&mut ws, &qm, &mut em).unwrap();
            for a in 0..s {
                let fd = (ep[a] - em[a]) / (2.0 * h);
                // Central differences: truncation ~h²·|q'''| and the Newton tolerance 1e-12
                // relative over 2h: 1e-6 of the sensitivity's scale (the shoulder's column is
                // zero by symmetry: gravity is along its axis).
                let scale = sens.amax();
                assert!(
                    (fd - sens[(a, j)]).abs() < 1e-6 * scale,
                    "∂q_e[{a}]/∂q_r[{j}]: {} vs FD {fd}",
                    sens[(a, j)]
                );
            }
        }
    }

    // The testbed's payload sits above its hinge: 60 g topples it.
    let mut desc = variant_desc("testbed", 1, None, 0.0);
    desc.gravity = [0.0, 0.0, -60.0 * 9.81];
    let heavy = Model::new(desc);
    let mut ws = heavy.workspace();
    let mut qe = vec![0.0; heavy.n_elastic()];
    // A slightly tilted shoulder, so that gravity loads the hinge at all.
    let r = heavy.static_equilibrium(&mut ws, &[0.0, 0.0], &mut qe);
    let err = r.and_then(|_| {
        qe[0] = 1e-3;
        heavy.static_equilibrium(&mut ws, &[0.0, 0.0], &mut qe)
    });
    assert!(
        matches!(err, Err(DynamicsError::NoEquilibrium(_))),
        "{err:?}: {qe:?}"
    );
}
