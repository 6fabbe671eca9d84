//! Natural vibration of a clamped beam, optionally carrying a rigid tip body, and the
//! generalized symmetric eigensolver behind it.

use std::f64::consts::PI;

use nalgebra::{DMatrix, SymmetricEigen};

use crate::beam::Beam;
use crate::error::FemError;
use crate::modal::generalized_eigen_faer;

/// A rigid body attached at the beam tip, with its centre of mass on the tip node.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TipBody {
    /// Mass (kg), loading the tip deflection.
    pub mass: f64,
    /// Rotary inertia about the axis normal to the bending plane through the tip (kg·m²),
    /// loading the tip slope.
    pub rotary_inertia: f64,
}

/// Free vibration modes, lowest first.
#[derive(Debug, Clone, PartialEq)]
pub struct Modes {
    /// Angular natural frequencies ω (rad/s), ascending.
    pub angular_frequencies: Vec<f64>,
    /// Natural frequencies f = ω / 2π (Hz), ascending.
    pub frequencies: Vec<f64>,
    /// Mode shapes as columns (same order as the frequencies), M-orthonormal:
    /// Φᵀ M Φ = I. With q = Φ η the modal coordinate η is in √kg·m, so deflection entries are in
    /// 1/√kg and slope entries in 1/(√kg·m). Each column is signed so that its tip deflection is
    /// non-negative.
    pub shapes: DMatrix<f64>,
}

fn non_negative(name: &'static str, value: f64) -> Result<(), FemError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(FemError::InvalidParameter {
            name,
            value,
            requirement: "must be finite and non-negative",
        })
    }
}

/// Mass matrix of the beam with the tip body's mass added to the tip deflection and its rotary
/// inertia to the tip slope (kg, kg·m, kg·m²).
pub fn mass_matrix_with_tip(beam: &Beam, tip: &TipBody) -> Result<DMatrix<f64>, FemError> {
    beam.validate()?;
    non_negative("tip mass", tip.mass)?;
    non_negative("tip rotary inertia", tip.rotary_inertia)?;
    let mut m = beam.mass_matrix();
    let (w, t) = beam.tip_dofs()?;
    m[(w, w)] += tip.mass;
    m[(t, t)] += tip.rotary_inertia;
    Ok(m)
}

/// Natural frequencies and mode shapes of the clamped beam carrying `tip`, from K φ = ω² M φ
/// (the assembled finite-element eigenproblem, solved by faer: [`generalized_eigen_faer`]).
pub fn cantilever_modes(beam: &Beam, tip: &TipBody) -> Result<Modes, FemError> {
    let m = mass_matrix_with_tip(beam, tip)?;
    let k = beam.stiffness_matrix();
    let (omega2, mut shapes) = generalized_eigen_faer(&k, &m)?;
    let (w, _) = beam.tip_dofs()?;
    for mut col in shapes.column_iter_mut() {
        if col[w] < 0.0 {
            col.neg_mut();
        }
    }
    // K of a clamped beam is positive definite, so ω² > 0 up to rounding; the clamp only keeps
    // a rounding-level negative from becoming NaN.
    let angular_frequencies: Vec<f64> = omega2.iter().map(|&o| o.max(0.0).sqrt()).collect();
    let frequencies = angular_frequencies.iter().map(|o| o / (2.0 * PI)).collect();
    Ok(Modes {
        angular_frequencies,
        frequencies,
        shapes,
    })
}

/// Relative asymmetry max |A_ij − A_ji| / max |A_ij| accepted as rounding: matrices assembled by
/// quadrature or from products of transforms differ from symmetric by ~1e-15 relative.
const SYMMETRY_TOLERANCE: f64 = 1e-9;

fn check_square_symmetric(name: &'static str, a: &DMatrix<f64>) -> Result<(), FemError> {
    if !a.is_square() {
        return Err(FemError::NotSquare {
            name,
            rows: a.nrows(),
            cols: a.ncols(),
        });
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(FemError::NonFinite { name });
    }
    let scale = a.amax();
    let asym = (a - a.transpose()).amax();
    if asym > SYMMETRY_TOLERANCE * scale {
        return Err(FemError::NotSymmetric {
            name,
            asymmetry: asym / scale,
        });
    }
    Ok(())
}

/// A symmetric pencil (K, M).
pub(crate) type Pencil = (DMatrix<f64>, DMatrix<f64>);

/// The pencil (K, M) of a generalized symmetric eigenproblem, checked square, finite, symmetric
/// to rounding and of equal size, and symmetrised exactly; None for an empty one.
pub(crate) fn symmetric_pencil(
    k: &DMatrix<f64>,
    m: &DMatrix<f64>,
) -> Result<Option<Pencil>, FemError> {
    check_square_symmetric("stiffness matrix", k)?;
    check_square_symmetric("mass matrix", m)?;
    let n = m.nrows();
    if k.nrows() != n {
        return Err(FemError::WrongDofCount {
            expected: n,
            found: k.nrows(),
        });
    }
    if n == 0 {
        return Ok(None);
    }
    Ok(Some(((k + k.transpose()) * 0.5, (m + m.transpose()) * 0.5)))
}

/// Solves the generalized symmetric eigenproblem K φ = ω² M φ.
///
/// `k` (stiffness) must be symmetric; `m` (mass) symmetric positive definite, else
/// [`FemError::MassNotPositiveDefinite`]. Both are symmetrised before use, so asymmetry at
/// rounding level is harmless. With M = L Lᵀ (Cholesky), the problem becomes the standard
/// symmetric one A y = ω² y, A = L⁻¹ K L⁻ᵀ, and φ = L⁻ᵀ y.
///
/// Returns the eigenvalues ω² (rad²/s² when K, M are in SI units) ascending — possibly zero or
/// slightly negative for rigid-body modes of a semi-definite K — and the eigenvectors as
/// columns, M-orthonormal (Φᵀ M Φ = I), each signed so that its largest-magnitude entry is
/// positive.
pub fn generalized_eigen(
    k: &DMatrix<f64>,
    m: &DMatrix<f64>,
) -> Result<(Vec<f64>, DMatrix<f64>), FemError> {
    let Some((k_sym, m_sym)) = symmetric_pencil(k, m)? else {
        return Ok((Vec::new(), DMatrix::zeros(0, 0)));
    };
    let n = m.nrows();
    let chol = m_sym.cholesky().ok_or(FemError::MassNotPositiveDefinite)?;
    let l = chol.l();
    let lt = l.transpose();
    // L⁻¹ K, then L⁻¹ (L⁻¹ K)ᵀ = L⁻¹ K L⁻ᵀ because K is symmetric.
    let lik = l
        .solve_lower_triangular(&k_sym)
        .ok_or(FemError::MassNotPositiveDefinite)?;
    let a = l
        .solve_lower_triangular(&lik.transpose())
        .ok_or(FemError::MassNotPositiveDefinite)?;
    let a = (&a + a.transpose()) * 0.5;
    // Implicit QR converges in a few sweeps per eigenvalue; the cap only guards against a
    // pathological input looping forever.
    let eig = SymmetricEigen::try_new(a, f64::EPSILON, 1000 * n.max(10))
        .ok_or(FemError::EigenNoConvergence)?;
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    let values = order.iter().map(|&i| eig.eigenvalues[i]).collect();
    let y = DMatrix::from_fn(n, n, |r, c| eig.eigenvectors[(r, order[c])]);
    let mut phi = lt
        .solve_upper_triangular(&y)
        .ok_or(FemError::MassNotPositiveDefinite)?;
    for mut col in phi.column_iter_mut() {
        let imax = col.iamax();
        if col[imax] < 0.0 {
            col.neg_mut();
        }
    }
    Ok((values, phi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exact::{angular_frequency, tip_body_roots};
    use approx::assert_relative_eq;

    // Deliberately non-unit properties so that wrong scalings show up.
    fn beam(elements: usize) -> Beam {
        Beam::new(1.3, 27.0, 0.8, elements).unwrap()
    }

    /// ω = λ² √(EI / (ρA L⁴)) for the dimensionless root λ = βL.
    fn omega_of(b: &Beam, lambda: f64) -> f64 {
        angular_frequency(lambda, b.length, b.ei, b.mass_per_length)
    }

    /// βL of a FE angular frequency ω (inverse of `omega_of`).
    fn lambda_of(b: &Beam, omega: f64) -> f64 {
        (omega / (b.ei / (b.mass_per_length * b.length.powi(4))).sqrt()).sqrt()
    }

    #[test]
    fn frequencies_converge_to_euler_bernoulli_closed_form() {
        let exact = tip_body_roots(0.0, 0.0, 3);
        let mut previous = f64::INFINITY;
        let mut report = Vec::new();
        for elements in [1, 2, 4, 8, 16] {
            let b = beam(elements);
            let modes = cantilever_modes(&b, &TipBody::default()).unwrap();
            let err = modes.angular_frequencies[0] / omega_of(&b, exact[0]) - 1.0;
            report.push((elements, lambda_of(&b, modes.angular_frequencies[0]), err));
            // Rayleigh–Ritz: conforming elements bound the frequency from above, and the bound
            // improves under mesh refinement because the trial spaces are nested.
            assert!(err > 0.0 && err < previous, "{report:?}");
            previous = err;
        }
        eprintln!("(elements, βL of mode 1, relative ω error): {report:?}");
        // Eigenvalue error of cubic elements is O(h⁴) (twice the O(h²) energy-norm rate of
        // the curvature): halving h divides it by ≈ 16 once in the asymptotic range.
        let ratio = report[3].2 / report[4].2;
        assert!(
            (15.0..17.0).contains(&ratio),
            "8→16 elements error ratio {ratio}"
        );
        // One element: βL₁ = 1.879556 (ω₁ = 3.53273 √(EI/ρAL⁴), 0.475 % high), the root of the
        // 2×2 problem; checked to its 7 quoted digits.
        assert!((report[0].1 - 1.879556).abs() < 1e-6, "{report:?}");

        let b = beam(16);
        let modes = cantilever_modes(&b, &TipBody::default()).unwrap();
        let errs: Vec<f64> = (0..3)
            .map(|i| modes.angular_frequencies[i] / omega_of(&b, exact[i]) - 1.0)
            .collect();
        eprintln!("16 elements, relative errors of modes 1-3: {errs:?}");
        // Measured with 16 elements: 1.31e-7, 5.11e-6, 3.98e-5. Each bound sits just above the
        // measurement. Mode 3 misses 1e-5: the error behaves like (βL/n)⁴/1440, and βL/n ≈ 0.49
        // for mode 3 at n = 16; about 24 elements would be needed for 1e-5.
        const BOUNDS: [f64; 3] = [1.5e-7, 5.5e-6, 4.2e-5];
        for i in 0..3 {
            assert!(errs[i] > 0.0 && errs[i] < BOUNDS[i], "{errs:?}");
        }
    }

    #[test]
    fn tip_body_frequencies_match_frequency_equation() {
        // μ = 25 is REMSPATIAL's 10 kg payload on a 0.4 kg link.
        for &(mu, j) in &[(25.0, 0.0), (25.0, 0.05), (1.0, 0.1), (0.0, 0.02)] {
            let b = beam(24);
            let beam_mass = b.mass_per_length * b.length;
            let tip = TipBody {
                mass: mu * beam_mass,
                rotary_inertia: j * beam_mass * b.length * b.length,
            };
            let modes = cantilever_modes(&b, &tip).unwrap();
            let exact = tip_body_roots(mu, j, 2);
            // Measured with 24 elements: worst 4.97e-7 (μ = 25, j = 0, mode 2, λ = 3.93); the
            // others are 3e-10 … 8e-8. The FE value must also lie above the exact one
            // (Rayleigh–Ritz, the tip body being represented exactly).
            for (i, &lambda) in exact.iter().enumerate() {
                let rel = modes.angular_frequencies[i] / omega_of(&b, lambda) - 1.0;
                eprintln!("μ={mu} j={j} mode {}: λ={lambda} rel err {rel:e}", i + 1);
                assert!(
                    rel > 0.0 && rel < 1e-6,
                    "μ={mu} j={j} mode {}: {rel:e}",
                    i + 1
                );
            }
        }
    }

    #[test]
    fn modes_are_mass_orthonormal_eigenvectors() {
        let b = beam(6);
        let tip = TipBody {
            mass: 2.0,
            rotary_inertia: 0.05,
        };
        let m = mass_matrix_with_tip(&b, &tip).unwrap();
        let k = b.stiffness_matrix();
        let modes = cantilever_modes(&b, &tip).unwrap();
        let phi = &modes.shapes;
        let n = b.dofs();
        // Cholesky + symmetric QR are backward stable; Φ has condition ~√cond(M) ≈ 1e3 here.
        let orth = phi.transpose() * &m * phi - DMatrix::identity(n, n);
        assert!(orth.amax() < 1e-10, "ΦᵀMΦ − I = {orth}");
        let w2 = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
            n,
            modes.angular_frequencies.iter().map(|w| w * w),
        ));
        let residual = &k * phi - &m * phi * &w2;
        // Relative to the largest term ‖K Φ‖.
        assert!(
            residual.amax() < 1e-9 * (&k * phi).amax(),
            "KΦ − MΦΩ² = {residual}"
        );
        assert!(modes.angular_frequencies.windows(2).all(|w| w[0] < w[1]));
        let (tw, _) = b.tip_dofs().unwrap();
        assert!(phi.column_iter().all(|c| c[tw] >= 0.0));
        for (f, w) in modes.frequencies.iter().zip(&modes.angular_frequencies) {
            assert_relative_eq!(*f, w / (2.0 * PI), max_relative = 1e-15);
        }
    }

    #[test]
    fn generalized_eigen_solves_a_known_problem() {
        // K = diag(8, 3), M = diag(2, 3): ω² = {1, 4}, φ = e₂/√3, e₁/√2.
        let k = DMatrix::from_row_slice(2, 2, &[8.0, 0.0, 0.0, 3.0]);
        let m = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 3.0]);
        let (w2, phi) = generalized_eigen(&k, &m).unwrap();
        assert_relative_eq!(w2[0], 1.0, max_relative = 1e-14);
        assert_relative_eq!(w2[1], 4.0, max_relative = 1e-14);
        assert_relative_eq!(phi[(1, 0)], 1.0 / 3f64.sqrt(), max_relative = 1e-14);
        assert_relative_eq!(phi[(0, 1)], 1.0 / 2f64.sqrt(), max_relative = 1e-14);
        assert!(phi[(0, 0)].abs() < 1e-14 && phi[(1, 1)].abs() < 1e-14);
    }

    #[test]
    fn generalized_eigen_rejects_bad_matrices() {
        let k = DMatrix::identity(2, 2);
        let indefinite = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert_eq!(
            generalized_eigen(&k, &indefinite),
            Err(FemError::MassNotPositiveDefinite)
        );
        let asym = DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 1.0]);
        assert!(matches!(
            generalized_eigen(&asym, &k),
            Err(FemError::NotSymmetric { .. })
        ));
        assert!(matches!(
            generalized_eigen(&DMatrix::identity(3, 3), &k),
            Err(FemError::WrongDofCount { .. })
        ));
        assert!(matches!(
            generalized_eigen(&DMatrix::zeros(2, 3), &k),
            Err(FemError::NotSquare { .. })
        ));
        let mut nan = k.clone();
        nan[(0, 0)] = f64::NAN;
        assert!(matches!(
            generalized_eigen(&k, &nan),
            Err(FemError::NonFinite { .. })
        ));
        let b = beam(2);
        let negative = TipBody {
            mass: -1.0,
            rotary_inertia: 0.0,
        };
        assert!(matches!(
            cantilever_modes(&b, &negative),
            Err(FemError::InvalidParameter { .. })
        ));
    }
}
