//! A rigid planar double pendulum against the textbook M(q) and h(q, q̇) (e.g. Spong, Hutchinson
//! & Vidyasagar, *Robot Modeling and Control*, §7.3): two uniform rods about parallel z axes,
//! gravity in the plane of motion along −y.

use approx::assert_relative_eq;
use flex_multibody::desc::{ChainDesc, JointDesc, LinkDesc, RigidLinkDesc};
use flex_multibody::Model;

const G: f64 = 9.81;

fn rod(length: f64, mass: f64) -> LinkDesc {
    let i = mass * length * length / 12.0;
    LinkDesc::Rigid(RigidLinkDesc {
        length,
        direction: [1.0, 0.0, 0.0],
        mass,
        com: [length / 2.0, 0.0, 0.0],
        inertia: [[0.0, 0.0, 0.0], [0.0, i, 0.0], [0.0, 0.0, i]],
        bodies: vec![],
    })
}

fn pendulum(l1: f64, m1: f64, l2: f64, m2: f64) -> Model {
    let joint = |name: &str, link| JointDesc {
        name: name.into(),
        origin: [0.0; 3],
        axis: [0.0, 0.0, 1.0],
        limits: None,
        link,
    };
    Model::new(ChainDesc {
        name: "double pendulum".into(),
        gravity: [0.0, -G, 0.0],
        joints: vec![joint("j1", rod(l1, m1)), joint("j2", rod(l2, m2))],
    })
}

#[test]
fn mass_matrix_and_nonlinear_terms_match_the_textbook() {
    let (l1, m1, l2, m2) = (0.7, 1.3, 0.45, 0.8);
    let (lc1, lc2) = (l1 / 2.0, l2 / 2.0);
    let (i1, i2) = (m1 * l1 * l1 / 12.0, m2 * l2 * l2 / 12.0);
    let model = pendulum(l1, m1, l2, m2);
    let mut ws = model.workspace();
    for &(q1, q2, w1, w2) in &[
        (0.0, 0.0, 0.0, 0.0),
        (0.3, -1.1, 0.7, -2.0),
        (-2.0, 2.5, -1.5, 0.4),
        (1.2, 0.9, 3.0, 1.0),
    ] {
        let (mm, h) = model
            .mass_and_nonlinear(&mut ws, &[q1, q2], &[w1, w2])
            .unwrap();
        let c2 = f64::cos(q2);
        let m11 = m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2) + i1 + i2;
        let m12 = m2 * (lc2 * lc2 + l1 * lc2 * c2) + i2;
        let m22 = m2 * lc2 * lc2 + i2;
        // Round-off only: every term is a handful of products of O(1) numbers.
        let tol = 1e-12;
        assert_relative_eq!(mm[(0, 0)], m11, max_relative = tol);
        assert_relative_eq!(mm[(0, 1)], m12, max_relative = tol);
        assert_relative_eq!(mm[(1, 0)], m12, max_relative = tol);
        assert_relative_eq!(mm[(1, 1)], m22, max_relative = tol);
        let hh = m2 * l1 * lc2 * f64::sin(q2);
        let g1 = (m1 * lc1 + m2 * l1) * G * f64::cos(q1) + m2 * lc2 * G * f64::cos(q1 + q2);
        let g2 = m2 * lc2 * G * f64::cos(q1 + q2);
        let h1 = -hh * (2.0 * w1 * w2 + w2 * w2) + g1;
        let h2 = hh * w1 * w1 + g2;
        assert_relative_eq!(h[0], h1, epsilon = 1e-12, max_relative = tol);
        assert_relative_eq!(h[1], h2, epsilon = 1e-12, max_relative = tol);
    }
}

#[test]
fn inverse_and_forward_dynamics_are_inverse_of_each_other() {
    let model = pendulum(0.5, 1.0, 0.4, 0.6);
    let mut ws = model.workspace();
    let x = [0.4, -0.7, 1.1, -0.3];
    let u = [2.0, -1.5];
    let mut tau = [0.0; 2];
    model.inverse_dynamics(&mut ws, &x, &u, &mut tau).unwrap();
    let mut qdd = [0.0; 2];
    model
        .forward_dynamics(&mut ws, &x[..2], &x[2..], &tau, &mut qdd)
        .unwrap();
    assert_relative_eq!(qdd[0], u[0], max_relative = 1e-12);
    assert_relative_eq!(qdd[1], u[1], max_relative = 1e-12);
}

#[test]
fn positions_of_tips_and_bad_indices() {
    let model = pendulum(0.5, 1.0, 0.4, 0.6);
    let mut ws = model.workspace();
    let q = [std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2];
    let p = model.link_tip_position(&mut ws, &q, 1).unwrap();
    // Up 0.5 along y, then 0.4 along x.
    assert!(
        (p.x - 0.4).abs() < 1e-12 && (p.y - 0.5).abs() < 1e-12 && p.z.abs() < 1e-12,
        "{p}"
    );
    assert!(matches!(
        model.link_tip_position(&mut ws, &q, 2),
        Err(flex_multibody::DynamicsError::Index { .. })
    ));
    // Joint 1 sits at the origin, joint 2 at link 1's tip (0.5 up y).
    let j0 = model.joint_position(&mut ws, &q, 0).unwrap();
    let j1 = model.joint_position(&mut ws, &q, 1).unwrap();
    assert!(j0.norm() < 1e-15, "{j0}");
    assert!(
        (j1 - nalgebra::Vector3::new(0.0, 0.5, 0.0)).norm() < 1e-12,
        "{j1}"
    );
    let shape = model.link_polyline(&mut ws, &q, 1, 5).unwrap();
    assert_eq!(shape.len(), 2, "a rigid link is its joint and its tip");
    assert!((shape[0] - j1).norm() < 1e-15 && (shape[1] - p).norm() < 1e-15);
    assert!(matches!(
        model.joint_position(&mut ws, &q, 2),
        Err(flex_multibody::DynamicsError::Index { .. })
    ));
    assert!(matches!(
        model.beam_point_position(&mut ws, &q, 0, 0.1),
        Err(flex_multibody::DynamicsError::Index { .. })
    ));
}
