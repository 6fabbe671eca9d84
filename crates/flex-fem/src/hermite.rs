//! Cubic Hermite shape functions of one beam element.
//!
//! On an element of length `le` (m) with local coordinate ξ = x/le ∈ [0, 1], the transverse
//! deflection is w(x) = N₁ w_a + N₂ θ_a + N₃ w_b + N₄ θ_b, where (w_a, θ_a) and (w_b, θ_b) are the
//! deflection (m) and slope (rad) of the element's two nodes.

/// Shape functions N(ξ) for an element of length `le` (m); dimensionless for the deflection
/// entries (0, 2) and in m for the slope entries (1, 3).
pub fn shape(xi: f64, le: f64) -> [f64; 4] {
    let xi2 = xi * xi;
    let xi3 = xi2 * xi;
    [
        1.0 - 3.0 * xi2 + 2.0 * xi3,
        le * (xi - 2.0 * xi2 + xi3),
        3.0 * xi2 - 2.0 * xi3,
        le * (xi3 - xi2),
    ]
}

/// First derivatives dN/dx (1/m for deflection entries, dimensionless for slope entries).
pub fn shape_dx(xi: f64, le: f64) -> [f64; 4] {
    let xi2 = xi * xi;
    [
        (-6.0 * xi + 6.0 * xi2) / le,
        1.0 - 4.0 * xi + 3.0 * xi2,
        (6.0 * xi - 6.0 * xi2) / le,
        3.0 * xi2 - 2.0 * xi,
    ]
}

/// Second derivatives d²N/dx² (1/m² for deflection entries, 1/m for slope entries); the
/// bending moment is EI·w''(x).
pub fn shape_dxx(xi: f64, le: f64) -> [f64; 4] {
    let l2 = le * le;
    [
        (-6.0 + 12.0 * xi) / l2,
        (-4.0 + 6.0 * xi) / le,
        (6.0 - 12.0 * xi) / l2,
        (6.0 * xi - 2.0) / le,
    ]
}

/// Gauss–Legendre points on [0, 1] and weights (summing to 1) that integrate polynomials of
/// degree ≤ 7 exactly. The beam's kinetic-energy integrands are products of two cubics in x
/// (degree 6), so four points reproduce the consistent mass matrix exactly.
pub const GAUSS4: [(f64, f64); 4] = [
    (0.069_431_844_202_973_71, 0.173_927_422_568_726_93),
    (0.330_009_478_207_571_87, 0.326_072_577_431_273_07),
    (0.669_990_521_792_428_1, 0.326_072_577_431_273_07),
    (0.930_568_155_797_026_3, 0.173_927_422_568_726_93),
];

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn nodal_values_interpolate() {
        let le = 0.7;
        let n0 = shape(0.0, le);
        let n1 = shape(1.0, le);
        let d0 = shape_dx(0.0, le);
        let d1 = shape_dx(1.0, le);
        assert_eq!(n0, [1.0, 0.0, 0.0, 0.0]);
        assert_eq!(n1, [0.0, 0.0, 1.0, 0.0]);
        assert_relative_eq!(d0[1], 1.0);
        assert_relative_eq!(d1[3], 1.0);
        assert_relative_eq!(d0[0], 0.0);
        assert_relative_eq!(d1[2], 0.0);
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let le = 1.3;
        let h = 1e-6;
        for &xi in &[0.1, 0.45, 0.8] {
            let (p, m) = (shape(xi + h, le), shape(xi - h, le));
            let d = shape_dx(xi, le);
            let (dp, dm) = (shape_dx(xi + h, le), shape_dx(xi - h, le));
            let dd = shape_dxx(xi, le);
            for k in 0..4 {
                assert_relative_eq!((p[k] - m[k]) / (2.0 * h * le), d[k], epsilon = 1e-8);
                assert_relative_eq!((dp[k] - dm[k]) / (2.0 * h * le), dd[k], epsilon = 1e-6);
            }
        }
    }

    #[test]
    fn gauss4_is_exact_to_degree_seven() {
        for deg in 0..=7 {
            let q: f64 = GAUSS4.iter().map(|&(x, w)| w * x.powi(deg)).sum();
            assert_relative_eq!(q, 1.0 / (deg as f64 + 1.0), epsilon = 1e-14);
        }
    }
}
