//! What a flexible link's finite-element model becomes before it enters the chain: its modal
//! reduction basis, the few mass points that carry its inertia exactly in modal coordinates,
//! and its structural damping matrix.
//!
//! All three are computed from the link *alone*: its joint locked, gravity off, zero
//! deformation, clamped at the joint — the link's own hinge, beam and attachments, built as a
//! one-link model by this crate so that the tip bodies' inertia (mass, offset, rotary inertia)
//! enters exactly as the chain's dynamics see it.

use crate::desc::{ChainDesc, FlexLinkDesc, JointDesc, LinkDesc};
use crate::model::Model;
use flex_fem::beam::Beam;
use flex_fem::hermite::{shape, GAUSS4};
use flex_fem::{modal_basis, FemError, ModalBasis};
use nalgebra::{DMatrix, DVector, SymmetricEigen};

/// The beam of a flexible link as a finite-element model.
pub(crate) fn fem_beam(f: &FlexLinkDesc) -> Beam {
    Beam {
        length: f.length,
        ei: f.ei,
        mass_per_length: f.mass_per_length,
        elements: f.elements,
    }
}

/// M_ee of the link alone at zero deformation, over its full finite-element coordinates
/// (the hinge's first when it has one): the link as a one-joint chain, joint locked.
pub(crate) fn link_alone_mass(f: &FlexLinkDesc) -> DMatrix<f64> {
    let alone = Model::new(ChainDesc {
        name: String::new(),
        gravity: [0.0; 3],
        joints: vec![JointDesc {
            name: "link".into(),
            origin: [0.0; 3],
            axis: [0.0, 0.0, 1.0],
            limits: None,
            link: LinkDesc::Flexible(FlexLinkDesc {
                modes: None,
                damping_ratio: 0.0,
                ..f.clone()
            }),
        }],
    });
    let mut ws = alone.workspace();
    let zeros = vec![0.0; alone.n_coords()];
    let s = alone.n_elastic();
    let (mass, _) = alone
        .mass_and_nonlinear(&mut ws, &zeros, &zeros)
        .expect("zero coordinates of the model's own size are valid");
    mass.view((1, 1), (s, s)).clone_owned()
}

/// A beam's modal reduction: q_nodal = Φ η.
#[derive(Debug, Clone)]
pub(crate) struct Reduction {
    /// The kept modes (clamped in the beam's root frame, with the tip bodies).
    pub basis: ModalBasis,
    /// The M-weighted least-squares projection (ΦᵀMΦ)⁻¹ΦᵀM of nodal coordinates onto η
    /// (K × 2·elements): the modal coordinates closest in kinetic energy.
    pub to_modal: DMatrix<f64>,
}

/// The first `count` modes of the link's beam, clamped at its root in the hinge frame (the joint
/// frame without a hinge), carrying the link's tip attachments.
pub(crate) fn beam_reduction(f: &FlexLinkDesc, count: usize) -> Result<Reduction, FemError> {
    let mass = link_alone_mass(f);
    let h = usize::from(f.hinge.is_some());
    let nb = 2 * f.elements;
    let mbb = mass.view((h, h), (nb, nb)).clone_owned();
    let basis = modal_basis(&fem_beam(f), &mbb, count)?;
    let phi = &basis.shapes;
    // ΦᵀMΦ = diag(μ) up to rounding.
    let mu = DMatrix::from_diagonal(&DVector::from_iterator(
        count,
        basis.modal_masses.iter().map(|m| 1.0 / m),
    ));
    let to_modal = mu * phi.transpose() * &mbb;
    Ok(Reduction { basis, to_modal })
}

/// A point mass of the beam in its root frame: position `x` along the beam axis (m), mass (kg),
/// and the deflection per unit of each of the beam's coordinates (w = Σ coef·q).
pub(crate) struct BeamMassPoint {
    pub x: f64,
    pub mass: f64,
    pub coefs: Vec<f64>,
}

/// The beam's mass as points carrying, *exactly*, every inertial term of the chain's dynamics
/// in the modal coordinates Φ η, with only K + 2 points however fine the mesh.
///
/// Every quantity the dynamics form from a beam point (its mass-weighted position, velocity,
/// acceleration, the mass matrix, the energies) is linear in the point's features
/// f(x) = (1, x, ψ₁(x), …, ψ_K(x)), ψ_k the deflection of mode k, and is summed with weights
/// ρA dx: so it depends on the beam's mass distribution only through the Gram matrix
/// G = ∫ ρA f fᵀ dx (the floating-frame-of-reference "inertia invariants"). G is integrated
/// exactly by 4-point Gauss per element (degree-6 integrands), then written as G = Σ m_i f_i fᵀ_i
/// with K + 2 points of equal mass: G = A Aᵀ by its eigen-decomposition, then a Householder
/// reflection H with (first row of A)·H constant, so that every column g_i of A H has the same
/// first entry b; point i has mass b² and features g_i/b. The points need not lie on the beam
/// (their x may be anywhere); only G matters, and it is reproduced to rounding (tested).
pub(crate) fn modal_mass_points(fem: &Beam, phi: &DMatrix<f64>) -> Vec<BeamMassPoint> {
    let k = phi.ncols();
    let p = k + 2;
    let le = fem.element_length();
    let mut g = DMatrix::<f64>::zeros(p, p);
    let mut feat = DVector::<f64>::zeros(p);
    for el in 0..fem.elements {
        for &(xi, wgt) in GAUSS4.iter() {
            let n = shape(xi, le);
            feat.fill(0.0);
            feat[0] = 1.0;
            feat[1] = (el as f64 + xi) * le;
            for (a, &na) in n.iter().enumerate() {
                // Local function a of element el acts on node el + a/2 (node 0 is clamped).
                let node = el + a / 2;
                if node > 0 {
                    let dof = 2 * (node - 1) + a % 2;
                    for c in 0..k {
                        feat[2 + c] += na * phi[(dof, c)];
                    }
                }
            }
            g.ger(fem.mass_per_length * le * wgt, &feat, &feat, 1.0);
        }
    }
    let g = (&g + g.transpose()) * 0.5;
    let eig = SymmetricEigen::new(g);
    // G is positive definite (1, x and the clamped modes are independent functions); a rounding
    // -level negative eigenvalue is taken as zero.
    let mut a = eig.eigenvectors;
    for (c, &lam) in eig.eigenvalues.iter().enumerate() {
        a.column_mut(c).scale_mut(lam.max(0.0).sqrt());
    }
    let row0 = a.row(0).transpose();
    let b = row0.norm() / (p as f64).sqrt();
    let v = &row0 - DVector::from_element(p, b);
    let vv = v.dot(&v);
    if vv > 0.0 {
        // A ← A (I − 2 v vᵀ/vᵀv): maps the first row onto (b, …, b).
        let av = &a * &v;
        a.ger(-2.0 / vv, &av, &v, 1.0);
    }
    (0..p)
        .map(|i| {
            let col = a.column(i);
            // col[0] = b up to rounding; dividing by the computed entry keeps f_i[0] = 1.
            let bi = col[0];
            BeamMassPoint {
                x: col[1] / bi,
                mass: bi * bi,
                coefs: (0..k).map(|c| col[2 + c] / bi).collect(),
            }
        })
        .collect()
}

/// The map from the coordinates a link keeps (its hinge's, then its beam's: nodal, or modal
/// with `basis`) to its full finite-element coordinates.
pub(crate) fn link_transform(f: &FlexLinkDesc, basis: Option<&DMatrix<f64>>) -> DMatrix<f64> {
    let h = usize::from(f.hinge.is_some());
    let nodal = 2 * f.elements;
    let coords = basis.map_or(nodal, |b| b.ncols());
    let mut t = DMatrix::zeros(h + nodal, h + coords);
    if h == 1 {
        t[(0, 0)] = 1.0;
    }
    match basis {
        None => t.view_mut((h, h), (nodal, nodal)).fill_with_identity(),
        Some(phi) => t.view_mut((h, h), (nodal, coords)).copy_from(phi),
    }
    t
}

/// Solves what [`crate::Model::new`] will solve for a link with `modes` or a `damping_ratio`:
/// the error, if any, with the key it concerns (for the file loader).
pub(crate) fn check_link(f: &FlexLinkDesc) -> Result<(), (&'static str, FemError)> {
    let basis = match f.modes {
        Some(k) => Some(beam_reduction(f, k).map_err(|e| ("modes", e))?.basis.shapes),
        None => None,
    };
    if f.damping_ratio > 0.0 {
        link_damping(f, &link_transform(f, basis.as_ref())).map_err(|e| ("damping_ratio", e))?;
    }
    Ok(())
}

/// The structural damping matrix of a link over the coordinates it keeps (its hinge's first):
/// D = M Ψ diag(2ζω) Ψᵀ M for the M-orthonormal modes Ψ, ω of the link alone in those
/// coordinates (`transform` maps them to the full finite-element coordinates), so that
/// ΨᵀDΨ = diag(2ζω): every mode of the link alone decays with ratio ζ.
pub(crate) fn link_damping(
    f: &FlexLinkDesc,
    transform: &DMatrix<f64>,
) -> Result<DMatrix<f64>, FemError> {
    let mass = link_alone_mass(f);
    let n = mass.nrows();
    let h = usize::from(f.hinge.is_some());
    let mut k = DMatrix::zeros(n, n);
    if let Some(hinge) = &f.hinge {
        k[(0, 0)] = hinge.stiffness;
    }
    k.view_mut((h, h), (n - h, n - h))
        .copy_from(&fem_beam(f).stiffness_matrix());
    let mr = transform.transpose() * &mass * transform;
    let kr = transform.transpose() * &k * transform;
    let (omega2, psi) = flex_fem::generalized_eigen_faer(&kr, &mr)?;
    let mp = &mr * &psi;
    let diag = DMatrix::from_diagonal(&DVector::from_iterator(
        omega2.len(),
        omega2
            .iter()
            .map(|w2| 2.0 * f.damping_ratio * w2.max(0.0).sqrt()),
    ));
    let d = &mp * diag * mp.transpose();
    Ok((&d + d.transpose()) * 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Lumping;

    /// The K + 2 compressed points and the mesh's Gauss points (dense modal coefficients) give
    /// the same dynamics: M, h, f, the reverse sweep and the energies at random states of
    /// reduced, damped variants of three benchmark arms, to rounding (1e-12 of each quantity's
    /// largest entry).
    #[test]
    fn compressed_points_give_the_gauss_points_dynamics() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
        let mut seed = 12345_u64;
        let mut rnd = |scale: f64| {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            scale * ((seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0)
        };
        for (base, elements, modes) in [
            ("testbed", 6, 3),
            ("laura-sara", 4, 2),
            ("remgravity", 3, 4),
        ] {
            let mut desc = crate::file::load_model(&root.join(format!("{base}.toml"))).unwrap();
            for j in &mut desc.joints {
                if let LinkDesc::Flexible(f) = &mut j.link {
                    f.elements = elements;
                    f.modes = Some(modes);
                    f.damping_ratio = 0.01;
                }
            }
            let a = Model::build(desc.clone(), Lumping::Compressed);
            let b = Model::build(desc, Lumping::Gauss);
            assert!(a.points.len() < b.points.len());
            let (m, nc) = (a.n_rigid(), a.n_coords());
            let n = 2 * nc;
            let (mut wa, mut wb) = (a.workspace(), b.workspace());
            let close = |x: &[f64], y: &[f64], what: &str| {
                let scale = y.iter().fold(0.0_f64, |s, v| s.max(v.abs()));
                for (p, q) in x.iter().zip(y) {
                    assert!(
                        (p - q).abs() <= 1e-12 * scale,
                        "{base} {what}: {x:?} vs {y:?}"
                    );
                }
            };
            for _ in 0..5 {
                let x: Vec<f64> = (0..n)
                    .map(|i| {
                        if i < m {
                            rnd(3.0)
                        } else if i < nc {
                            rnd(0.01)
                        } else {
                            rnd(1.0)
                        }
                    })
                    .collect();
                let u: Vec<f64> = (0..m).map(|_| rnd(2.0)).collect();
                let p: Vec<f64> = (0..n).map(|_| rnd(1.0)).collect();
                let (ma, ha) = a.mass_and_nonlinear(&mut wa, &x[..nc], &x[nc..]).unwrap();
                let (ma, ha) = (ma.clone(), ha.clone());
                let (mb, hb) = b.mass_and_nonlinear(&mut wb, &x[..nc], &x[nc..]).unwrap();
                close(ma.as_slice(), mb.as_slice(), "M");
                close(ha.as_slice(), hb.as_slice(), "h");
                let (mut fa, mut fb) = (vec![0.0; n], vec![0.0; n]);
                let (mut ga, mut gb) = (vec![0.0; n], vec![0.0; n]);
                a.state_jacobian_transpose_product(&mut wa, &x, &u, &p, &mut fa, &mut ga)
                    .unwrap();
                b.state_jacobian_transpose_product(&mut wb, &x, &u, &p, &mut fb, &mut gb)
                    .unwrap();
                close(&fa, &fb, "f");
                close(&ga, &gb, "(∂f/∂x)ᵀp");
                let ea = a.energy(&mut wa, &x[..nc], &x[nc..]).unwrap();
                let eb = b.energy(&mut wb, &x[..nc], &x[nc..]).unwrap();
                close(
                    &[ea.kinetic, ea.gravity],
                    &[eb.kinetic, eb.gravity],
                    "energy",
                );
            }
        }
    }

    /// The K + 2 points reproduce the Gram matrix of the Gauss points they replace.
    #[test]
    fn modal_points_reproduce_the_gram_matrix() {
        let fem = Beam::new(0.5, 74.8, 0.87, 8).unwrap();
        let mass = fem.mass_matrix();
        for count in [1, 2, 5, 16] {
            let basis = modal_basis(&fem, &mass, count).unwrap();
            let phi = &basis.shapes;
            let pts = modal_mass_points(&fem, phi);
            assert_eq!(pts.len(), count + 2);
            let p = count + 2;
            let le = fem.element_length();
            let mut gauss = DMatrix::<f64>::zeros(p, p);
            let mut virt = DMatrix::<f64>::zeros(p, p);
            for el in 0..fem.elements {
                for &(xi, w) in GAUSS4.iter() {
                    let x = (el as f64 + xi) * le;
                    let mut f = DVector::zeros(p);
                    f[0] = 1.0;
                    f[1] = x;
                    // Deflection of each mode from the finite-element interpolation.
                    for c in 0..count {
                        let q = phi.column(c).clone_owned();
                        f[2 + c] = fem.deflection(x, &q).unwrap();
                    }
                    gauss.ger(fem.mass_per_length * le * w, &f, &f, 1.0);
                }
            }
            for pt in &pts {
                let mut f = DVector::zeros(p);
                f[0] = 1.0;
                f[1] = pt.x;
                for c in 0..count {
                    f[2 + c] = pt.coefs[c];
                }
                virt.ger(pt.mass, &f, &f, 1.0);
                assert!(pt.mass > 0.0);
            }
            let err = (&virt - &gauss).amax() / gauss.amax();
            // Eigen-decomposition and one reflection: backward stable, ~p·ε.
            assert!(err < 1e-13, "{count} modes: relative error {err:e}");
            assert!((pts.iter().map(|p| p.mass).sum::<f64>() - 0.87 * 0.5).abs() < 1e-14);
        }
    }
}
