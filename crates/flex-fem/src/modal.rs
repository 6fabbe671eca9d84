//! Eigenproblems of assembled finite-element models, solved with faer, and the modal reduction
//! basis of a beam (component mode synthesis: the first K modes of a link's finite-element
//! model as its elastic coordinates).
//!
//! The assembled matrices grow with the mesh (2·elements coordinates per beam), so they go to
//! faer, whose blocked Cholesky and symmetric tridiagonal eigensolver scale; nalgebra stays for
//! the small per-step matrices of the multibody dynamics.

use faer::{Mat, Side};
use nalgebra::DMatrix;

use crate::beam::Beam;
use crate::cantilever::symmetric_pencil;
use crate::error::FemError;

fn to_faer(a: &DMatrix<f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)])
}

/// Solves the generalized symmetric eigenproblem K φ = ω² M φ with faer, for the same inputs
/// and with the same result as [`crate::cantilever::generalized_eigen`]: eigenvalues ω²
/// ascending, eigenvectors as columns, M-orthonormal (Φᵀ M Φ = I), each signed so that its
/// largest-magnitude entry is positive.
///
/// When K is positive definite (a clamped beam's always is), the pencil is reduced with its
/// Cholesky factor K = L Lᵀ to the standard problem B y = ω⁻² y, B = L⁻¹ M L⁻ᵀ: a symmetric
/// eigensolver is accurate to ε relative to the *largest* eigenvalue, and the lowest modes —
/// the ones a modal reduction keeps — are then B's largest (reducing with M's factor instead
/// leaves the fundamental of a fine mesh with a relative error of ε·(ω_max/ω₁)², 4e-10 at 16
/// elements). A semi-definite K (a free body) is reduced with M's factor, A = L⁻¹ K L⁻ᵀ.
pub fn generalized_eigen_faer(
    k: &DMatrix<f64>,
    m: &DMatrix<f64>,
) -> Result<(Vec<f64>, DMatrix<f64>), FemError> {
    let Some((k_sym, m_sym)) = symmetric_pencil(k, m)? else {
        return Ok((Vec::new(), DMatrix::zeros(0, 0)));
    };
    let n = m.nrows();
    let (k_sym, m_sym) = (to_faer(&k_sym), to_faer(&m_sym));
    // M must be positive definite in either reduction.
    m_sym
        .llt(Side::Lower)
        .map_err(|_| FemError::MassNotPositiveDefinite)?;
    let (values, mut phi) = match k_sym.llt(Side::Lower) {
        Ok(llt) => {
            let (mu, phi) = reduced_eigen(llt.L(), &m_sym)?;
            // B's eigenvalues μ = 1/ω² in nondecreasing order: the highest modes first.
            let order: Vec<usize> = (0..n).rev().collect();
            let values = order.iter().map(|&i| 1.0 / mu[i]).collect();
            (values, DMatrix::from_fn(n, n, |r, c| phi[(r, order[c])]))
        }
        Err(_) => {
            let llt = m_sym
                .llt(Side::Lower)
                .map_err(|_| FemError::MassNotPositiveDefinite)?;
            let (values, phi) = reduced_eigen(llt.L(), &k_sym)?;
            (values, phi)
        }
    };
    // Scale to Φᵀ M Φ = I (the K reduction gives Φᵀ K Φ = I).
    let mf = m_sym;
    for c in 0..n {
        let col = phi.column(c);
        let mut mu = 0.0;
        for i in 0..n {
            let mut row = 0.0;
            for j in 0..n {
                row += mf[(i, j)] * col[j];
            }
            mu += col[i] * row;
        }
        if !(mu.is_finite() && mu > 0.0) {
            return Err(FemError::EigenNoConvergence);
        }
        phi.column_mut(c).scale_mut(1.0 / mu.sqrt());
    }
    if phi.iter().any(|v| !v.is_finite()) || values.iter().any(|v: &f64| !v.is_finite()) {
        return Err(FemError::EigenNoConvergence);
    }
    for mut col in phi.column_iter_mut() {
        let imax = col.iamax();
        if col[imax] < 0.0 {
            col.neg_mut();
        }
    }
    Ok((values, phi))
}

/// Eigenvalues (nondecreasing) and vectors φ = L⁻ᵀ y of L⁻¹ A L⁻ᵀ y = λ y for the lower
/// Cholesky factor `l` of one matrix of the pencil and the other, symmetric, `a`.
fn reduced_eigen(
    l: faer::MatRef<'_, f64>,
    a: &Mat<f64>,
) -> Result<(Vec<f64>, DMatrix<f64>), FemError> {
    let n = a.nrows();
    // L⁻¹ A, then L⁻¹ (L⁻¹ A)ᵀ = L⁻¹ A L⁻ᵀ because A is symmetric.
    let mut lia = a.clone();
    l.solve_lower_triangular_in_place(lia.as_mut());
    let mut b = lia.transpose().to_owned();
    l.solve_lower_triangular_in_place(b.as_mut());
    let b = Mat::from_fn(n, n, |i, j| 0.5 * (b[(i, j)] + b[(j, i)]));
    let eig = b
        .self_adjoint_eigen(Side::Lower)
        .map_err(|_| FemError::EigenNoConvergence)?;
    let s = eig.S().column_vector();
    let values: Vec<f64> = (0..n).map(|i| s[i]).collect();
    let mut y = eig.U().to_owned();
    l.transpose().solve_upper_triangular_in_place(y.as_mut());
    Ok((values, DMatrix::from_fn(n, n, |i, j| y[(i, j)])))
}

/// The first modes of a clamped beam's finite-element model: the basis q = Φ η of its modal
/// coordinates η.
#[derive(Debug, Clone, PartialEq)]
pub struct ModalBasis {
    /// Angular natural frequencies ω_k (rad/s) of the kept modes, ascending.
    pub angular_frequencies: Vec<f64>,
    /// The kept mode shapes as columns over the beam's coordinates (2·elements × K). Each column
    /// is scaled so that its largest nodal deflection has magnitude 1 and is positive: η_k is
    /// then the largest deflection (m) that mode k gives any node, deflection entries are
    /// dimensionless and slope entries in rad/m.
    pub shapes: DMatrix<f64>,
    /// Modal masses μ_k = φ_kᵀ M φ_k (kg); the modal stiffnesses are μ_k ω_k².
    pub modal_masses: Vec<f64>,
}

/// The first `count` modes of `beam` clamped at its root, with the mass matrix `mass`
/// (2·elements square: the beam's consistent mass plus whatever rigid bodies its tip carries,
/// exactly linearised) and the beam's own stiffness, from K φ = ω² M φ
/// ([`generalized_eigen_faer`]). `count` must lie in 1..=2·elements.
pub fn modal_basis(beam: &Beam, mass: &DMatrix<f64>, count: usize) -> Result<ModalBasis, FemError> {
    beam.validate()?;
    let dofs = beam.dofs();
    if count == 0 || count > dofs {
        return Err(FemError::ModeCount { count, dofs });
    }
    let k = beam.stiffness_matrix();
    let (omega2, phi) = generalized_eigen_faer(&k, mass)?;
    let mut shapes = DMatrix::zeros(dofs, count);
    let mut modal_masses = Vec::with_capacity(count);
    for c in 0..count {
        let col = phi.column(c);
        // Deflections are the even entries (node k's w at 2(k − 1)).
        let (at, largest) =
            (0..dofs)
                .step_by(2)
                .map(|i| (i, col[i]))
                .fold((0, 0.0_f64), |best, (i, v)| {
                    if v.abs() > best.1.abs() {
                        (i, v)
                    } else {
                        best
                    }
                });
        debug_assert!(at % 2 == 0);
        if largest == 0.0 {
            // A mode that moves no node's deflection cannot occur for a clamped beam (its
            // slopes alone would imply deflections); guard against dividing by zero anyway.
            return Err(FemError::EigenNoConvergence);
        }
        // M-orthonormal columns have μ = 1 before the scaling by 1/largest.
        shapes.set_column(c, &(col / largest));
        modal_masses.push(1.0 / (largest * largest));
    }
    Ok(ModalBasis {
        angular_frequencies: omega2[..count].iter().map(|&w| w.max(0.0).sqrt()).collect(),
        shapes,
        modal_masses,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cantilever::{generalized_eigen, mass_matrix_with_tip, TipBody};
    use approx::assert_relative_eq;

    fn beam(elements: usize) -> Beam {
        Beam::new(0.5, 74.8, 0.8709, elements).unwrap()
    }

    /// faer and nalgebra solve the same 32 × 32 pencil (16 elements with a heavy tip body):
    /// their eigenvalues agree, and faer's vectors satisfy the eigen-equation and
    /// M-orthonormality on their own.
    #[test]
    fn faer_agrees_with_nalgebra_on_a_fine_mesh() {
        let b = beam(16);
        let tip = TipBody {
            mass: 4.4,
            rotary_inertia: 0.005,
        };
        let m = mass_matrix_with_tip(&b, &tip).unwrap();
        let k = b.stiffness_matrix();
        let (wf, pf) = generalized_eigen_faer(&k, &m).unwrap();
        let (wn, _) = generalized_eigen(&k, &m).unwrap();
        // The two reductions are accurate at opposite ends of the spectrum (faer's at the low
        // modes, nalgebra's at the high ones); they meet at ε·ω_max²/ω₁² ≈ 1e-9 relative.
        for (a, b) in wf.iter().zip(&wn) {
            assert_relative_eq!(*a, *b, max_relative = 1e-8);
        }
        assert!(wf.windows(2).all(|w| w[0] <= w[1]));
        let n = b.dofs();
        // The K reduction makes the vectors K-orthogonal to ε; M-orthogonality then holds to
        // ε·ω²/ω₁² for a pair involving mode ω (≤ 6e-9 here), and to rounding among the low
        // modes a reduction keeps.
        let orth = pf.transpose() * &m * &pf - DMatrix::identity(n, n);
        assert!(orth.amax() < 1e-8, "ΦᵀMΦ − I: {:e}", orth.amax());
        let low = orth.view((0, 0), (4, 4)).amax();
        assert!(low < 1e-13, "ΦᵀMΦ − I over modes 1-4: {low:e}");
        // Column by column, relative to |K||φ| (the size of the terms that cancel in Kφ):
        // ε-level for the low modes, growing like ε·ω²/ω₁² towards the top of the spectrum,
        // where the reduction gives up accuracy.
        for c in 0..n {
            let r = &k * pf.column(c) - &m * pf.column(c) * wf[c];
            let rel = r.amax() / (k.abs() * pf.column(c).abs()).amax();
            let bound = 1e-14 * (wf[c] / wf[0]).max(1.0);
            assert!(rel < bound, "mode {c}: KΦ − MΦΩ² {rel:e} > {bound:e}");
        }
    }

    /// The basis keeps the lowest modes: frequencies the lowest of the full problem, columns
    /// scaled to a unit largest deflection, K and M diagonal in them with μ_k ω_k² and μ_k.
    #[test]
    fn modal_basis_keeps_the_lowest_modes_normalised() {
        let b = beam(8);
        let tip = TipBody {
            mass: 2.0,
            rotary_inertia: 0.01,
        };
        let m = mass_matrix_with_tip(&b, &tip).unwrap();
        let basis = modal_basis(&b, &m, 3).unwrap();
        let (w2, _) = generalized_eigen(&b.stiffness_matrix(), &m).unwrap();
        for (c, w2c) in w2.iter().take(3).enumerate() {
            assert_relative_eq!(
                basis.angular_frequencies[c],
                w2c.sqrt(),
                max_relative = 1e-10
            );
            let col = basis.shapes.column(c);
            let big = (0..b.dofs())
                .step_by(2)
                .map(|i| col[i])
                .fold(0.0_f64, |a, v| if v.abs() > a.abs() { v } else { a });
            assert_eq!(big, 1.0, "mode {c}: largest deflection");
        }
        let phi = &basis.shapes;
        let mm = phi.transpose() * &m * phi;
        let kk = phi.transpose() * b.stiffness_matrix() * phi;
        for i in 0..3 {
            for j in 0..3 {
                let (em, ek) = if i == j {
                    let w = basis.angular_frequencies[i];
                    (basis.modal_masses[i], basis.modal_masses[i] * w * w)
                } else {
                    (0.0, 0.0)
                };
                assert!((mm[(i, j)] - em).abs() < 1e-10 * mm.amax(), "M[{i}{j}]");
                assert!((kk[(i, j)] - ek).abs() < 1e-9 * kk.amax(), "K[{i}{j}]");
            }
        }
        for bad in [0, 17] {
            assert_eq!(
                modal_basis(&b, &m, bad),
                Err(FemError::ModeCount {
                    count: bad,
                    dofs: 16
                })
            );
        }
    }
}
