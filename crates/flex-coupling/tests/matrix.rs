//! Q̃ = M_re M_ee⁻¹ K⁻¹ M_ee⁻¹ M_reᵀ (eq. 3.34): structure and agreement with a brute-force
//! dense-inverse evaluation, on every benchmark model.

mod common;

use common::{benchmark, full_spec};
use flex_coupling::{
    coupling_matrix, restricted_coupling_matrix, CouplingError, CouplingEvaluator, CouplingMap,
};
use flex_multibody::file::parse_model;
use flex_multibody::Model;
use nalgebra::DMatrix;
use std::path::Path;

const MODELS: [&str; 4] = ["remspatial", "remgravity", "laura-sara", "testbed"];

/// Deterministic configurations spread over ±π (a fixed linear congruential sequence).
fn configurations(m: usize, count: usize) -> Vec<Vec<f64>> {
    let mut state: u64 = 0x2545F4914F6CDD1D;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * std::f64::consts::PI
    };
    (0..count)
        .map(|_| (0..m).map(|_| next()).collect())
        .collect()
}

/// Q̃ by explicit dense inverses, the formula exactly as written.
fn brute_force(model: &Model, q_r: &[f64]) -> DMatrix<f64> {
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let mut q = q_r.to_vec();
    q.resize(m + s, 0.0);
    let mut ws = model.workspace();
    let (mass, _) = model
        .mass_and_nonlinear(&mut ws, &q, &vec![0.0; m + s])
        .unwrap();
    let mre = mass.view((0, m), (m, s)).into_owned();
    let mee_inv = mass
        .view((m, m), (s, s))
        .into_owned()
        .try_inverse()
        .unwrap();
    let k_inv = model.stiffness().clone().try_inverse().unwrap();
    &mre * &mee_inv * k_inv * &mee_inv * mre.transpose()
}

/// Q̃ is exactly symmetric (it is formed as ZᵀZ) and positive semi-definite: its least
/// eigenvalue is ≥ −1e-14 of its largest (round-off of the eigen-solver).
#[test]
fn coupling_matrix_is_symmetric_positive_semidefinite() {
    for name in MODELS {
        let model = benchmark(name);
        let mut ws = model.workspace();
        for q in configurations(model.n_rigid(), 8) {
            let qt = coupling_matrix(&model, &mut ws, &q).unwrap();
            assert_eq!(qt, qt.transpose(), "{name}");
            let eig = qt.clone().symmetric_eigenvalues();
            let top = eig.max();
            assert!(top > 0.0, "{name}: Q̃ vanishes at {q:?}");
            assert!(eig.min() >= -1e-14 * top, "{name}: eigenvalues {eig:?}");
        }
    }
}

/// The Cholesky evaluation equals the dense-inverse formula to 1e-11 of the largest entry.
/// Measured: ≤ 2e-13 (LAURA-SARA, the largest s); the bound leaves room for the explicit
/// inverses' round-off, which grows with cond(M_ee)·cond(K).
#[test]
fn coupling_matrix_matches_dense_inverse_formula() {
    for name in MODELS {
        let model = benchmark(name);
        let mut ws = model.workspace();
        let mut worst = 0.0f64;
        for q in configurations(model.n_rigid(), 6) {
            let fast = coupling_matrix(&model, &mut ws, &q).unwrap();
            let slow = brute_force(&model, &q);
            let scale = slow.amax();
            let err = (&fast - &slow).amax() / scale;
            worst = worst.max(err);
            assert!(err < 1e-11, "{name} at {q:?}: relative error {err:e}");
        }
        eprintln!("{name}: worst relative difference to the dense-inverse formula {worst:e}");
    }
}

/// The restricted matrix is the corresponding block of the full one (to 1e-14 relative: the
/// columns of Z are the same solves), in the order the joints are given; the allocation-free
/// pair evaluation agrees with it.
#[test]
fn restricted_matrix_is_block_of_full_matrix() {
    let model = benchmark("laura-sara");
    let mut ws = model.workspace();
    let ev = CouplingEvaluator::new(&model).unwrap();
    let mut sc = ev.scratch();
    for q in configurations(5, 4) {
        let full = coupling_matrix(&model, &mut ws, &q).unwrap();
        let scale = full.amax();
        let r = restricted_coupling_matrix(&model, &mut ws, &q, &[3, 2]).unwrap();
        let p = ev.pair(&mut sc, &q, [3, 2]).unwrap();
        for (rc, fc) in [((0, 0), (3, 3)), ((0, 1), (3, 2)), ((1, 1), (2, 2))] {
            assert!((r[rc] - full[fc]).abs() <= 1e-14 * scale);
        }
        assert!((p[0] - full[(3, 3)]).abs() <= 1e-14 * scale);
        assert!((p[1] - full[(3, 2)]).abs() <= 1e-14 * scale);
        assert!((p[2] - full[(2, 2)]).abs() <= 1e-14 * scale);
    }
}

/// Bad requests fail with the error naming what is wrong, never a panic.
#[test]
fn bad_requests_are_errors() {
    let model = benchmark("remspatial");
    let mut ws = model.workspace();
    assert_eq!(
        restricted_coupling_matrix(&model, &mut ws, &[0.0, 0.0], &[0, 2]),
        Err(CouplingError::JointIndex {
            index: 2,
            joints: 2
        })
    );
    assert!(matches!(
        coupling_matrix(&model, &mut ws, &[0.0]),
        Err(CouplingError::Dimension { .. })
    ));
    assert_eq!(
        coupling_matrix(&model, &mut ws, &[f64::NAN, 0.0]),
        Err(CouplingError::NonFinite("joint angles q_r"))
    );
    let mut spec = full_spec([0, 2], 11, vec![0.0, 0.0]);
    assert_eq!(
        CouplingMap::compute(&model, spec.clone()),
        Err(CouplingError::JointIndex {
            index: 2,
            joints: 2
        })
    );
    spec.joints = [1, 1];
    assert_eq!(
        CouplingMap::compute(&model, spec.clone()),
        Err(CouplingError::SameJoint(1))
    );
    spec.joints = [0, 1];
    spec.ranges[1] = (1.0, 1.0);
    assert!(matches!(
        CouplingMap::compute(&model, spec.clone()),
        Err(CouplingError::Range { joint: 1, .. })
    ));
    spec.ranges[1] = (-1.0, 1.0);
    for n in [0, 1] {
        spec.grid = [11, n];
        assert_eq!(
            CouplingMap::compute(&model, spec.clone()),
            Err(CouplingError::Grid(n))
        );
    }

    let rigid = parse_model(
        "name = \"rigid\"\ngravity = false\n[[joint]]\nname = \"a\"\naxis = [0, 0, 1]\n[joint.link]\ntype = \"rigid\"\nlength = 1.0\ndirection = [1, 0, 0]\nmass = 1.0\n",
        Path::new("rigid.toml"),
    )
    .unwrap();
    let rigid = Model::new(rigid);
    let mut ws = rigid.workspace();
    assert_eq!(
        coupling_matrix(&rigid, &mut ws, &[0.0]),
        Err(CouplingError::NoElasticCoordinates)
    );
}
