//! A flexible link's inertia against independent derivations: the whole mass matrix of a
//! two-link arm (rigid shoulder link, one-element flexible forearm with a tip body) derived by
//! hand, and the locked-arm frequencies of a finely meshed beam with a tip body against the
//! continuous beam's frequency equation (`flex_fem::exact`). Neither uses this crate's
//! kinematics or its quadrature of the beam mass.

use flex_multibody::desc::{
    BodyDesc, ChainDesc, FlexLinkDesc, JointDesc, LinkDesc, RigidLinkDesc, Site,
};
use flex_multibody::{GravityStiffness, Model};
use nalgebra::Matrix4;

/// The arm's numbers: deliberately unequal, non-round values so that a swapped or dropped
/// factor changes the result.
struct Arm {
    /// Rigid shoulder link: length a (m), mass m₁ (kg), a uniform rod.
    a: f64,
    m1: f64,
    /// Flexible forearm: length L (m), ρA (kg/m), EI (N·m²).
    l: f64,
    rho_a: f64,
    ei: f64,
    /// Tip body at the beam tip: mass m_t (kg), inertia J_t about the joint axis z (kg·m²).
    mt: f64,
    jt: f64,
}

const ARM: Arm = Arm {
    a: 0.45,
    m1: 2.3,
    l: 0.7,
    rho_a: 1.3,
    ei: 20.0,
    mt: 0.9,
    jt: 0.03,
};

fn body(name: &str, site: Site, mass: f64, inertia: [[f64; 3]; 3]) -> BodyDesc {
    BodyDesc {
        name: name.into(),
        site,
        mass,
        com: [0.0; 3],
        inertia,
    }
}

/// A forearm of `elements` elements along x, bending along y, carrying the tip body; its
/// inertia about x and y (which planar motion about z must not feel) is non-zero on purpose.
fn forearm(arm: &Arm, elements: usize) -> JointDesc {
    JointDesc {
        name: "elbow".into(),
        origin: [0.0; 3],
        axis: [0.0, 0.0, 1.0],
        limits: None,
        link: LinkDesc::Flexible(FlexLinkDesc {
            length: arm.l,
            direction: [1.0, 0.0, 0.0],
            bending: [0.0, 1.0, 0.0],
            ei: arm.ei,
            mass_per_length: arm.rho_a,
            elements,
            hinge: None,
            modes: None,
            damping_ratio: 0.0,
            bodies: vec![body(
                "tip",
                Site::Tip,
                arm.mt,
                [[0.011, 0.0, 0.0], [0.0, 0.017, 0.0], [0.0, 0.0, arm.jt]],
            )],
        }),
    }
}

fn two_link(arm: &Arm) -> Model {
    let rod = arm.m1 * arm.a * arm.a / 12.0;
    let shoulder = JointDesc {
        name: "shoulder".into(),
        origin: [0.0; 3],
        axis: [0.0, 0.0, 1.0],
        limits: None,
        link: LinkDesc::Rigid(RigidLinkDesc {
            length: arm.a,
            direction: [1.0, 0.0, 0.0],
            mass: arm.m1,
            com: [0.5 * arm.a, 0.0, 0.0],
            inertia: [[0.0; 3], [0.0, rod, 0.0], [0.0, 0.0, rod]],
            bodies: Vec::new(),
        }),
    };
    Model::new(ChainDesc {
        name: "hand-derived arm".into(),
        gravity: [0.0; 3],
        joints: vec![shoulder, forearm(arm, 1)],
    })
}

/// M(q) of the two-link arm in closed form, q = (θ₁, θ₂, w, s) with (w, s) the beam's tip
/// deflection (m) and slope (rad).
///
/// Derivation. In the forearm's frame (turned by θ₁ + θ₂) a beam point at x ∈ [0, L] sits at
/// p = (x, w(x)), w(x) = N_w(x) w + N_s(x) s with the Hermite functions of the tip node,
/// N_w = 3ξ² − 2ξ³, N_s = L(ξ³ − ξ²), ξ = x/L (the root is clamped). Its world position is
/// r = a e₁(θ₁) + R(θ₁ + θ₂) p, so, written in the forearm's frame (c = cos θ₂, σ = sin θ₂;
/// e₂(θ₁) there is (σ, c)):
///   ∂r/∂θ₁ = z × r = (a σ − w, a c + x),  ∂r/∂θ₂ = (−w, x),  ∂r/∂w = (0, N_w),  ∂r/∂s = (0, N_s).
/// M_ij = ∫ ρA ∂r/∂q_i · ∂r/∂q_j dx, plus the same products times m_t at x = L (N_w = 1, N_s = 0,
/// w(L) = w), plus J_t for every pair of θ₁, θ₂, s (the tip body turns at θ̇₁ + θ̇₂ + ṡ), plus
/// the shoulder rod's m₁a²/3 in M₁₁. With the integrals
///   ∫N_w = L/2, ∫N_s = −L²/12, ∫x N_w = 7L²/20, ∫x N_s = −L³/20,
///   ∫N_w² = 13L/35, ∫N_w N_s = −11L²/210, ∫N_s² = L³/105 (over [0, L])
/// and W₁ = ∫ρA w = ρA(w L/2 − s L²/12), W₂ = ∫ρA w² (the beam's mass quadratic form):
///   M₁₁ = m₁a²/3 + ρA(a²L + a c L² + L³/3) − 2aσ W₁ + W₂ + m_t((aσ − w)² + (a c + L)²) + J_t
///   M₁₂ = ρA(a c L²/2 + L³/3) − aσ W₁ + W₂ + m_t(w² − aσ w + a c L + L²) + J_t
///   M₂₂ = ρA L³/3 + W₂ + m_t(w² + L²) + J_t
///   M₁w = ρA(a c L/2 + 7L²/20) + m_t(a c + L),  M₁s = ρA(−a c L²/12 − L³/20) + J_t
///   M₂w = ρA 7L²/20 + m_t L,  M₂s = −ρA L³/20 + J_t
///   M_ww = 13ρA L/35 + m_t,  M_ws = −11ρA L²/210,  M_ss = ρA L³/105 + J_t.
fn hand_derived_mass(arm: &Arm, q: [f64; 4]) -> Matrix4<f64> {
    let Arm {
        a,
        m1,
        l,
        rho_a: r,
        mt,
        jt,
        ..
    } = *arm;
    let (sg, c) = q[1].sin_cos();
    let (w, s) = (q[2], q[3]);
    let w1 = r * (w * l / 2.0 - s * l * l / 12.0);
    let w2 = r
        * (13.0 * l / 35.0 * w * w - 2.0 * 11.0 * l * l / 210.0 * w * s
            + l.powi(3) / 105.0 * s * s);
    let m11 = m1 * a * a / 3.0 + r * (a * a * l + a * c * l * l + l.powi(3) / 3.0)
        - 2.0 * a * sg * w1
        + w2
        + mt * ((a * sg - w).powi(2) + (a * c + l).powi(2))
        + jt;
    let m12 = r * (a * c * l * l / 2.0 + l.powi(3) / 3.0) - a * sg * w1
        + w2
        + mt * (w * w - a * sg * w + a * c * l + l * l)
        + jt;
    let m22 = r * l.powi(3) / 3.0 + w2 + mt * (w * w + l * l) + jt;
    let m1w = r * (a * c * l / 2.0 + 7.0 * l * l / 20.0) + mt * (a * c + l);
    let m1s = r * (-a * c * l * l / 12.0 - l.powi(3) / 20.0) + jt;
    let m2w = r * 7.0 * l * l / 20.0 + mt * l;
    let m2s = -r * l.powi(3) / 20.0 + jt;
    let mww = 13.0 * r * l / 35.0 + mt;
    let mws = -11.0 * r * l * l / 210.0;
    let mss = r * l.powi(3) / 105.0 + jt;
    Matrix4::new(
        m11, m12, m1w, m1s, //
        m12, m22, m2w, m2s, //
        m1w, m2w, mww, mws, //
        m1s, m2s, mws, mss,
    )
}

/// Every entry of flex's M(q), rigid–elastic coupling included, equals the hand derivation at
/// configurations with the elbow bent both ways and the beam deflected, to round-off (1e-13 of
/// the largest entry: flex integrates the beam by exact Gauss quadrature, in another order).
#[test]
fn two_link_mass_matrix_matches_the_hand_derivation() {
    let model = two_link(&ARM);
    assert_eq!((model.n_rigid(), model.n_elastic()), (2, 2));
    let mut ws = model.workspace();
    let mut worst: f64 = 0.0;
    for q in [
        [0.0, 0.0, 0.0, 0.0],
        [0.3, 1.1, 0.0, 0.0],
        [-2.0, -0.7, 0.04, -0.09],
        [1.4, 2.6, -0.03, 0.05],
    ] {
        let (mass, _) = model.mass_and_nonlinear(&mut ws, &q, &[0.0; 4]).unwrap();
        let expected = hand_derived_mass(&ARM, q);
        let scale = expected.amax();
        for i in 0..4 {
            for j in 0..4 {
                let err = (mass[(i, j)] - expected[(i, j)]).abs() / scale;
                worst = worst.max(err);
                assert!(
                    err <= 1e-13,
                    "q = {q:?}: M[{i},{j}] = {} vs hand-derived {} (rel {err:.1e})",
                    mass[(i, j)],
                    expected[(i, j)]
                );
            }
        }
    }
    eprintln!("largest difference from the hand derivation: {worst:.1e} of the largest entry");
}

/// A single flexible link of 24 elements carrying a tip body, its joint locked: the multibody
/// model's first two natural frequencies (M_ee and K assembled through the chain) equal the
/// roots of the continuous beam's frequency equation to the discretisation error, which
/// flex-fem's own test measures below 5e-7 for 24 elements (here 2e-8 and below); and, the tip
/// body being represented exactly, they lie above the exact ones (Rayleigh–Ritz). The third
/// mode's discretisation error is already 1.1e-6, growing as (βL/n)⁴.
#[test]
fn locked_tip_body_frequencies_match_the_frequency_equation() {
    let arm = ARM;
    let model = Model::new(ChainDesc {
        name: "beam with tip body".into(),
        gravity: [0.0; 3],
        joints: vec![forearm(&arm, 24)],
    });
    let mut ws = model.workspace();
    let modes = model
        .natural_modes(&mut ws, &[0.4], GravityStiffness::Exclude)
        .unwrap();
    let beam_mass = arm.rho_a * arm.l;
    let (mu, j) = (arm.mt / beam_mass, arm.jt / (beam_mass * arm.l * arm.l));
    let exact = flex_fem::exact::tip_body_roots(mu, j, 2);
    for (k, &lambda) in exact.iter().enumerate() {
        let f_exact = flex_fem::exact::angular_frequency(lambda, arm.l, arm.ei, arm.rho_a)
            / (2.0 * std::f64::consts::PI);
        let rel = modes.frequencies_hz[k] / f_exact - 1.0;
        eprintln!(
            "mode {}: {:.9} Hz vs exact {f_exact:.9} Hz (rel {rel:.1e})",
            k + 1,
            modes.frequencies_hz[k]
        );
        assert!(rel > 0.0 && rel < 1e-6, "mode {}: rel {rel:.2e}", k + 1);
    }
}
