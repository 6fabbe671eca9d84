//! The continuous Euler–Bernoulli beam in closed form: the frequency equation of a clamped
//! beam carrying a rigid tip body, and its roots. The oracle the finite elements (and the
//! multibody model's locked-arm modes) are tested against.

/// Frequency equation of a uniform clamped beam with a tip body of mass ratio μ = M_t/(ρA L)
/// and rotary-inertia ratio j = J_t/(ρA L³), in the dimensionless λ = βL, divided by cosh λ to
/// keep it O(1) for large λ. Its positive roots λ_k give ω_k = λ_k² √(EI/(ρA L⁴)).
///
/// Derivation: w = A(cosh βx − cos βx) + B(sinh βx − sin βx) satisfies the clamp; the
/// natural boundary conditions of T − V with the tip body are EI w''(L) = J_t ω² w'(L) and
/// EI w'''(L) = −M_t ω² w(L). With ω² = β⁴EI/(ρA) these read
/// [(C+c) − jλ³(S+s)] A + [(S+s) − jλ³(C−c)] B = 0 and
/// [(S−s) + μλ(C−c)] A + [(C+c) + μλ(S−s)] B = 0 (C = cosh λ, c = cos λ, S, s likewise);
/// half their determinant is the expression returned (checked by a unit test).
pub fn tip_body_frequency_equation(lambda: f64, mu: f64, j: f64) -> f64 {
    let (s, c) = lambda.sin_cos();
    let (sh, ch) = (lambda.sinh(), lambda.cosh());
    let l3 = lambda.powi(3);
    (1.0 + c * ch + lambda * mu * (c * sh - s * ch) - l3 * j * (ch * s + sh * c)
        + l3 * lambda * mu * j * (1.0 - c * ch))
        / ch
}

/// The first `count` roots λ = βL of [`tip_body_frequency_equation`] (mass ratio `mu`,
/// inertia ratio `j`), ascending: bracketed on a grid of step 0.01 and refined by bisection to
/// the limit of double precision. The step is below the spacing of the roots (≥ about 2.5
/// beyond the first for any μ, j ≥ 0).
pub fn tip_body_roots(mu: f64, j: f64, count: usize) -> Vec<f64> {
    roots(|l| tip_body_frequency_equation(l, mu, j), count, 0.01)
}

/// Angular frequency ω = λ² √(EI/(ρA L⁴)) (rad/s) of the root `lambda` for a beam of length
/// `length` (m), bending stiffness `ei` (N·m²) and mass per length `mass_per_length` (kg/m).
pub fn angular_frequency(lambda: f64, length: f64, ei: f64, mass_per_length: f64) -> f64 {
    lambda * lambda * (ei / (mass_per_length * length.powi(4))).sqrt()
}

/// The first `count` positive roots of `f`, bracketed by sign changes on a grid of step `step`
/// from `step` upward and refined by bisection until the bracket cannot shrink.
pub(crate) fn roots(f: impl Fn(f64) -> f64, count: usize, step: f64) -> Vec<f64> {
    let mut found = Vec::new();
    let mut a = step;
    while found.len() < count {
        let b = a + step;
        let (fa, fb) = (f(a), f(b));
        if fa == 0.0 {
            found.push(a);
        } else if fa * fb < 0.0 {
            let (mut lo, mut hi, flo) = (a, b, fa);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    break;
                }
                if f(mid) * flo > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            found.push(0.5 * (lo + hi));
        }
        a = b;
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frequency_equation_is_half_the_boundary_determinant() {
        for &(lambda, mu, j) in &[
            (0.7, 0.0, 0.0),
            (2.3, 25.0, 0.0),
            (4.1, 3.0, 0.02),
            (9.0, 0.5, 0.3),
        ] {
            let (s, c) = f64::sin_cos(lambda);
            let (sh, ch) = (lambda.sinh(), lambda.cosh());
            let l3 = lambda.powi(3);
            let a11 = (ch + c) - j * l3 * (sh + s);
            let a12 = (sh + s) - j * l3 * (ch - c);
            let a21 = (sh - s) + mu * lambda * (ch - c);
            let a22 = (ch + c) + mu * lambda * (sh - s);
            let det = a11 * a22 - a12 * a21;
            // Same quantity summed differently: rounding relative to the largest term, which is
            // up to λ⁴μj·cosh² λ.
            let scale = (1.0 + l3 * lambda * mu * j + lambda * mu + l3 * j) * ch * ch;
            assert!(
                (0.5 * det / ch - tip_body_frequency_equation(lambda, mu, j)).abs()
                    <= 1e-13 * scale / ch,
                "λ={lambda} μ={mu} j={j}"
            );
        }
    }

    #[test]
    fn bare_cantilever_roots_match_tabulated_values() {
        // βL of a clamped-free beam, tabulated to 6 decimals (e.g. Blevins, Formulas for
        // Natural Frequency and Mode Shape, table 8-1).
        let tabulated = [1.875104, 4.694091, 7.854757];
        let computed = tip_body_roots(0.0, 0.0, 3);
        for (t, c) in tabulated.iter().zip(&computed) {
            assert!((t - c).abs() < 6e-7, "{t} vs {c}");
        }
    }
}
