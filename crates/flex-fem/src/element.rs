//! Consistent mass and stiffness matrices of one cubic Hermite beam element.
//!
//! Degrees of freedom are ordered (w_a, θ_a, w_b, θ_b) as in [`crate::hermite`]: deflections in m,
//! slopes in rad. Both matrices are the exact integrals over the element of the Hermite shape
//! functions, so they agree with quadrature of [`crate::hermite::shape`] and
//! [`crate::hermite::shape_dxx`] to rounding.

use nalgebra::Matrix4;

/// Consistent mass matrix ∫ ρA N Nᵀ dx of an element of length `le` (m) with mass per length
/// `rho_a` (kg/m). Entries are in kg (w–w), kg·m (w–θ) and kg·m² (θ–θ).
pub fn mass_matrix(rho_a: f64, le: f64) -> Matrix4<f64> {
    let l = le;
    let l2 = le * le;
    #[rustfmt::skip]
    let m = Matrix4::new(
        156.0,     22.0 * l,  54.0,      -13.0 * l,
        22.0 * l,  4.0 * l2,  13.0 * l,  -3.0 * l2,
        54.0,      13.0 * l,  156.0,     -22.0 * l,
        -13.0 * l, -3.0 * l2, -22.0 * l, 4.0 * l2,
    );
    m * (rho_a * le / 420.0)
}

/// Bending stiffness matrix ∫ EI N'' N''ᵀ dx of an element of length `le` (m) with flexural
/// rigidity `ei` (N·m²). Entries are in N/m (w–w), N (w–θ) and N·m (θ–θ).
pub fn stiffness_matrix(ei: f64, le: f64) -> Matrix4<f64> {
    let l = le;
    let l2 = le * le;
    #[rustfmt::skip]
    let k = Matrix4::new(
        12.0,     6.0 * l,  -12.0,    6.0 * l,
        6.0 * l,  4.0 * l2, -6.0 * l, 2.0 * l2,
        -12.0,    -6.0 * l, 12.0,     -6.0 * l,
        6.0 * l,  2.0 * l2, -6.0 * l, 4.0 * l2,
    );
    k * (ei / (le * le * le))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hermite::{shape, shape_dxx, GAUSS4};
    use approx::assert_relative_eq;
    use nalgebra::Vector4;

    // Deliberately not 1 so that wrong powers of le show up.
    const LE: f64 = 0.37;
    const RHO_A: f64 = 2.7;
    const EI: f64 = 13.5;

    fn max_abs(m: &Matrix4<f64>) -> f64 {
        m.iter().fold(0.0_f64, |a, &b| a.max(b.abs()))
    }

    /// Nodal vectors of the rigid motions w = 1 and w = x of the free element.
    fn rigid_modes() -> [Vector4<f64>; 2] {
        [
            Vector4::new(1.0, 0.0, 1.0, 0.0),
            Vector4::new(0.0, 1.0, LE, 1.0),
        ]
    }

    #[test]
    fn element_matrices_are_symmetric() {
        let m = mass_matrix(RHO_A, LE);
        let k = stiffness_matrix(EI, LE);
        // The matrices are built from literal entries, so symmetry must hold exactly.
        assert_eq!(m, m.transpose());
        assert_eq!(k, k.transpose());
    }

    #[test]
    fn stiffness_annihilates_rigid_modes_only() {
        let k = stiffness_matrix(EI, LE);
        let scale = max_abs(&k);
        for u in rigid_modes() {
            // Rounding of entries of size `scale` times O(1) components.
            assert!((k * u).amax() <= 1e-13 * scale, "K u = {}", k * u);
        }
        // Rank exactly 2: the two non-zero eigenvalues are well away from zero.
        let eig = k.symmetric_eigen();
        let mut ev: Vec<f64> = eig.eigenvalues.iter().copied().collect();
        ev.sort_by(f64::total_cmp);
        assert!(ev[0].abs() < 1e-12 * scale && ev[1].abs() < 1e-12 * scale);
        assert!(ev[2] > 1e-2 * scale);
    }

    #[test]
    fn mass_matrix_reproduces_rigid_body_inertia() {
        let m = mass_matrix(RHO_A, LE);
        let [translation, rotation] = rigid_modes();
        // Total mass ρA·le and second moment ρA·le³/3 about node a: exact up to rounding.
        assert_relative_eq!(
            translation.dot(&(m * translation)),
            RHO_A * LE,
            max_relative = 1e-14
        );
        assert_relative_eq!(
            rotation.dot(&(m * rotation)),
            RHO_A * LE.powi(3) / 3.0,
            max_relative = 1e-14
        );
    }

    #[test]
    fn mass_matrix_equals_gauss_quadrature() {
        // Integrand N Nᵀ has degree 6 ≤ 7, so 4-point Gauss is exact; only rounding remains.
        let mut q = Matrix4::zeros();
        for &(xi, w) in &GAUSS4 {
            let n = Vector4::from(shape(xi, LE));
            q += n * n.transpose() * (w * RHO_A * LE);
        }
        let m = mass_matrix(RHO_A, LE);
        assert!(
            (m - q).amax() <= 1e-12 * max_abs(&m),
            "M - quad = {}",
            m - q
        );
    }

    #[test]
    fn stiffness_matrix_equals_gauss_quadrature() {
        // Integrand N'' N''ᵀ has degree 2: exact with 4 points up to rounding.
        let mut q = Matrix4::zeros();
        for &(xi, w) in &GAUSS4 {
            let b = Vector4::from(shape_dxx(xi, LE));
            q += b * b.transpose() * (w * EI * LE);
        }
        let k = stiffness_matrix(EI, LE);
        assert!(
            (k - q).amax() <= 1e-12 * max_abs(&k),
            "K - quad = {}",
            k - q
        );
    }
}
