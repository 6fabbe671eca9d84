//! Closed-form eigen-decomposition of the symmetric 2 × 2 coupling matrices of a map.

/// Eigenvalues and the least-coupling direction of a symmetric positive semi-definite 2 × 2
/// matrix [a b; b c].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eigen2 {
    /// The largest eigenvalue (the map's shading), in the matrix's units.
    pub max: f64,
    /// The least eigenvalue, clamped at 0 (Q̃ is positive semi-definite; a negative value can only
    /// be round-off of order 1e-16 · `max`).
    pub min: f64,
    /// Unit eigenvector of the least eigenvalue (dq_i, dq_j), sign chosen so that it points into
    /// the half-plane dq_i > 0 (or along +dq_j when dq_i = 0): a line has no sign. Arbitrary (but
    /// still a unit vector) when the two eigenvalues are equal.
    pub least: [f64; 2],
}

/// The eigen-decomposition of [a b; b c]: λ = (a + c)/2 ± hypot((a − c)/2, b); the largest
/// eigenvalue's eigenvector lies at the angle φ = ½ atan2(2b, a − c) from the first axis, the
/// least's at φ + 90°.
pub fn sym2_eigen(a: f64, b: f64, c: f64) -> Eigen2 {
    let mean = 0.5 * (a + c);
    let r = (0.5 * (a - c)).hypot(b);
    let phi = 0.5 * b.atan2(0.5 * (a - c));
    let mut least = [-phi.sin(), phi.cos()];
    if least[0] < 0.0 || (least[0] == 0.0 && least[1] < 0.0) {
        least = [-least[0], -least[1]];
    }
    // −0.0 would print as "-0"; a line direction has no sign to keep.
    least = least.map(|v| if v == 0.0 { 0.0 } else { v });
    Eigen2 {
        max: mean + r,
        min: (mean - r).max(0.0),
        least,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Checks A v = λ v for both eigenpairs of random-looking matrices, to 1e-13 relative
    /// (a few ulps of the entries, accumulated over the trigonometric construction).
    #[test]
    fn eigenpairs_satisfy_definition() {
        for &(a, b, c) in &[
            (2.0, 0.5, 1.0),
            (1.0, -3.0, 9.5),
            (4.0, 0.0, 1.0),
            (1.0, 0.0, 4.0),
            (0.3, 0.3, 0.3),
        ] {
            let e = sym2_eigen(a, b, c);
            let v = e.least;
            let av = [a * v[0] + b * v[1], b * v[0] + c * v[1]];
            let scale = e.max.abs();
            assert!((av[0] - e.min * v[0]).abs() < 1e-13 * scale, "{a} {b} {c}");
            assert!((av[1] - e.min * v[1]).abs() < 1e-13 * scale, "{a} {b} {c}");
            assert!((v[0].hypot(v[1]) - 1.0).abs() < 1e-15);
            let w = [-v[1], v[0]];
            let aw = [a * w[0] + b * w[1], b * w[0] + c * w[1]];
            assert!((aw[0] - e.max * w[0]).abs() < 1e-13 * scale);
            assert!((aw[1] - e.max * w[1]).abs() < 1e-13 * scale);
            // Trace and determinant are invariants.
            assert!((e.max + e.min - (a + c)).abs() < 1e-13 * scale);
            assert!((e.max * e.min - (a * c - b * b)).abs() < 1e-12 * scale * scale);
            assert!(v[0] >= 0.0);
        }
    }

    /// A diagonal matrix with the larger entry first: the least direction is the second axis
    /// exactly (no round-off: φ = 0).
    #[test]
    fn diagonal_least_direction_is_exact() {
        let e = sym2_eigen(5.0, 0.0, 0.0);
        assert_eq!(e.least, [0.0, 1.0]);
        assert_eq!((e.max, e.min), (5.0, 0.0));
        let e = sym2_eigen(0.0, 0.0, 5.0);
        assert!((e.least[0] - 1.0).abs() < 1e-16 && e.least[1].abs() < 1e-16);
    }
}
