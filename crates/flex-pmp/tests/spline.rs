//! Checks of the clamped cubic input splines (thesis §3.2.1): interpolation, end conditions,
//! continuity, the tridiagonal solve, the closed-form integrals, convergence order, the adjoint
//! used for the exact gradient, cardinal functions and knot refinement.

use flex_pmp::spline::{
    gauss_legendre, InputSplines, Spline, SplineBasis, SplineError, SymmetricTridiagonal,
};
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

/// SplitMix64: deterministic pseudo-random numbers without a dev-dependency.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [−1, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }

    fn vec(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.uniform()).collect()
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// ∫ₐᵇ f by `points`-point Gauss–Legendre on `pieces` equal sub-intervals.
fn gauss_integral(f: impl Fn(f64) -> f64, a: f64, b: f64, pieces: usize, points: usize) -> f64 {
    let rule = gauss_legendre(points).unwrap();
    let width = (b - a) / pieces as f64;
    let mut sum = 0.0;
    for p in 0..pieces {
        let left = a + p as f64 * width;
        for &(x, w) in &rule {
            sum += 0.5 * width * w * f(left + 0.5 * width * (1.0 + x));
        }
    }
    sum
}

/// ∫₀ᵗ f with the sub-intervals aligned to the knots of `basis` (so a per-interval polynomial is
/// integrated exactly).
fn knot_aligned_integral(
    basis: &SplineBasis,
    f: impl Fn(f64) -> f64,
    t: f64,
    points: usize,
) -> f64 {
    let rule = gauss_legendre(points).unwrap();
    let mut sum = 0.0;
    for j in 0..=basis.knot_count() {
        let a = basis.knot_time(j);
        if a >= t {
            break;
        }
        let b = basis.knot_time(j + 1).min(t);
        for &(x, w) in &rule {
            sum += 0.5 * (b - a) * w * f(a + 0.5 * (b - a) * (1.0 + x));
        }
    }
    sum
}

/// A smooth acceleration profile meeting all four boundary conditions u = u̇ = 0 at 0 and T.
fn smooth_profile(t: f64, t_final: f64) -> f64 {
    let s = (PI * t / t_final).sin();
    s * s * (2.0 * PI * t / t_final).sin()
}

#[test]
fn knots_are_interpolated_exactly() {
    // Tolerance 1e-13 absolute for values of order 1: the moment solve and the cubic
    // evaluation at s = 0 or s = h leave only a few ulps.
    let mut rng = Rng(1);
    for &(t_final, n) in &[(2.3, 37), (0.7, 1), (5.0, 500)] {
        let basis = SplineBasis::new(t_final, n).unwrap();
        let values = rng.vec(n);
        let spline = basis.spline(&values).unwrap();
        for (k, &v) in values.iter().enumerate() {
            let t = basis.knot_time(k + 1);
            let err = (spline.eval(t).u - v).abs();
            assert!(err < 1e-13, "N={n} knot {k}: error {err:e}");
        }
        assert!(spline.eval(0.0).u.abs() < 1e-13);
        assert!(spline.eval(t_final).u.abs() < 1e-13);
    }
}

#[test]
fn end_conditions_are_clamped() {
    // u and u̇ at both ends from the end intervals' own cubics (not the zero continuation).
    // Scales: u ~ max|U|, u̇ ~ max|U|/h; 1e-12 of those covers the rounding of b + 2ch + 3dh².
    let mut rng = Rng(2);
    let basis = SplineBasis::new(2.3, 37).unwrap();
    let values = rng.vec(37);
    let spline = basis.spline(&values).unwrap();
    let scale_u = max_abs(&values);
    let scale_du = scale_u / basis.spacing();
    let start = spline.eval_on_interval(0, 0.0).unwrap();
    let end = spline.eval_on_interval(37, basis.t_final()).unwrap();
    for (name, v) in [("start", start), ("end", end)] {
        assert!(v.u.abs() < 1e-12 * scale_u, "{name}: u = {:e}", v.u);
        assert!(v.du.abs() < 1e-12 * scale_du, "{name}: du = {:e}", v.du);
    }
    // A non-trivial spline really has non-zero slope elsewhere, so the test can fail.
    assert!(spline.eval(0.5 * basis.spacing()).du.abs() > 1e-3);
}

#[test]
fn spline_is_c2_at_every_knot() {
    // One-sided limits at tⱼ from intervals j−1 and j. Tolerances relative to each quantity's
    // scale (u: max|U|, u̇: /h, ü: /h², integrals: ·T, ·T²), 1e-12 for accumulated rounding.
    let mut rng = Rng(3);
    let n = 41;
    let basis = SplineBasis::new(1.7, n).unwrap();
    let values = rng.vec(n);
    let spline = basis.spline(&values).unwrap();
    let h = basis.spacing();
    let su = max_abs(&values);
    let t_f = basis.t_final();
    for j in 1..=n {
        let t = basis.knot_time(j);
        let l = spline.eval_on_interval(j - 1, t).unwrap();
        let r = spline.eval_on_interval(j, t).unwrap();
        assert!((l.u - r.u).abs() < 1e-12 * su, "u jump at knot {j}");
        assert!((l.du - r.du).abs() < 1e-12 * su / h, "du jump at knot {j}");
        assert!(
            (l.ddu - r.ddu).abs() < 1e-12 * su / (h * h),
            "ddu jump at knot {j}"
        );
        assert!(
            (l.int1 - r.int1).abs() < 1e-12 * su * t_f,
            "int1 jump at knot {j}"
        );
        assert!(
            (l.int2 - r.int2).abs() < 1e-12 * su * t_f * t_f,
            "int2 jump at knot {j}"
        );
        // The moments are the second derivatives at the knots.
        assert!((r.ddu - spline.moments()[j]).abs() < 1e-12 * su / (h * h));
    }
    // u''' really jumps (a cubic spline is not C³), so these one-sided checks are meaningful.
    let l = spline.eval_on_interval(0, basis.knot_time(1)).unwrap();
    let r = spline.eval_on_interval(1, basis.knot_time(1) + h).unwrap();
    assert!((l.ddu - r.ddu).abs() > 1e-6);
}

fn dense_solve(diag: &[f64], off: &[f64], rhs: &[f64]) -> Vec<f64> {
    let n = diag.len();
    let a = DMatrix::from_fn(n, n, |i, j| {
        if i == j {
            diag[i]
        } else if i + 1 == j {
            off[i]
        } else if j + 1 == i {
            off[j]
        } else {
            0.0
        }
    });
    let x = a.lu().solve(&DVector::from_column_slice(rhs)).unwrap();
    x.iter().copied().collect()
}

#[test]
fn thomas_solve_matches_dense_lu() {
    // Tolerance 1e-12 relative to max|x|: both solvers are backward stable and these matrices
    // have condition numbers ≤ ~10, so they agree to a few ulps times n.
    let mut rng = Rng(4);
    // The clamped-spline moment matrix at several sizes, through the basis.
    for &n in &[1usize, 2, 10, 200] {
        let basis = SplineBasis::new(1.0, n).unwrap();
        let order = n + 2;
        let mut diag = vec![4.0; order];
        diag[0] = 2.0;
        diag[order - 1] = 2.0;
        let off = vec![1.0; order - 1];
        let rhs = rng.vec(order);
        let expected = dense_solve(&diag, &off, &rhs);
        let mut x = rhs.clone();
        basis.solve_moments(&mut x).unwrap();
        let err = x
            .iter()
            .zip(&expected)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(err < 1e-12 * max_abs(&expected), "N={n}: {err:e}");
    }
    // Random symmetric strictly diagonally dominant matrices, including negative diagonals.
    for trial in 0..20usize {
        let n = 1 + trial * 7;
        let off = rng.vec(n.saturating_sub(1));
        let diag: Vec<f64> = (0..n)
            .map(|i| {
                let l = if i > 0 { off[i - 1].abs() } else { 0.0 };
                let r = if i + 1 < n { off[i].abs() } else { 0.0 };
                let sign = if i % 3 == 0 { -1.0 } else { 1.0 };
                sign * (l + r + 0.1 + rng.uniform().abs())
            })
            .collect();
        let rhs = rng.vec(n);
        let factor = SymmetricTridiagonal::new(&diag, &off).unwrap();
        let mut x = rhs.clone();
        factor.solve_in_place(&mut x).unwrap();
        let expected = dense_solve(&diag, &off, &rhs);
        let err = x
            .iter()
            .zip(&expected)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(err < 1e-12 * max_abs(&expected), "trial {trial}: {err:e}");
    }
    // Not diagonally dominant, wrong lengths: refused rather than solved badly.
    assert_eq!(
        SymmetricTridiagonal::new(&[1.0, 1.0], &[1.0]),
        Err(SplineError::NotDiagonallyDominant(0))
    );
    let factor = SymmetricTridiagonal::new(&[3.0, 3.0], &[1.0]).unwrap();
    assert!(factor.solve_in_place(&mut [1.0]).is_err());
}

#[test]
fn closed_form_integrals_match_quadrature() {
    // ∫₀ᵗ u and ∫₀ᵗ∫₀ˢ u = ∫₀ᵗ (t − r) u(r) dr against 6-point Gauss on knot-aligned pieces, which
    // is exact for these piecewise cubics/quartics; 1e-12 relative to the integrals' scales
    // (max|U|·T and max|U|·T²).
    let mut rng = Rng(5);
    let n = 23;
    let basis = SplineBasis::new(3.1, n).unwrap();
    let values = rng.vec(n);
    let spline = basis.spline(&values).unwrap();
    let su = max_abs(&values);
    let t_f = basis.t_final();
    let u = |r: f64| spline.eval(r).u;
    for i in 0..=40 {
        // Includes knots (i multiples landing on them), off-knot times and T itself.
        let t = t_f * i as f64 / 40.0;
        let v = spline.eval(t);
        let int1 = knot_aligned_integral(&basis, u, t, 6);
        let int2 = knot_aligned_integral(&basis, |r| (t - r) * u(r), t, 6);
        assert!(
            (v.int1 - int1).abs() < 1e-12 * su * t_f,
            "int1 at t={t}: {}",
            v.int1 - int1
        );
        assert!(
            (v.int2 - int2).abs() < 1e-12 * su * t_f * t_f,
            "int2 at t={t}: {}",
            v.int2 - int2
        );
    }
    // The zero continuation outside [0, T].
    let before = spline.eval(-0.5);
    assert_eq!((before.u, before.int1, before.int2), (0.0, 0.0, 0.0));
    let at_end = spline.eval(t_f);
    let after = spline.eval(t_f + 0.4);
    assert_eq!((after.u, after.du), (0.0, 0.0));
    assert!((after.int1 - at_end.int1).abs() < 1e-14 * su * t_f);
    assert!((after.int2 - (at_end.int2 + 0.4 * at_end.int1)).abs() < 1e-13 * su * t_f * t_f);
    assert!(spline.eval(f64::NAN).u.is_nan());
}

#[test]
fn interpolation_error_is_fourth_order() {
    // Clamped spline of a smooth function with matching end slopes: error O(h⁴), so halving h
    // divides the max error by ~16. Measured 16.95, 16.28, 16.10, …: accept 15..17.5.
    let t_final = 2.0;
    let mut errors = Vec::new();
    for intervals in [16usize, 32, 64, 128, 256] {
        let n = intervals - 1;
        let basis = SplineBasis::new(t_final, n).unwrap();
        let values: Vec<f64> = (1..=n)
            .map(|k| smooth_profile(basis.knot_time(k), t_final))
            .collect();
        let spline = basis.spline(&values).unwrap();
        let err = (0..=4000)
            .map(|i| {
                let t = t_final * i as f64 / 4000.0;
                (spline.eval(t).u - smooth_profile(t, t_final)).abs()
            })
            .fold(0.0f64, f64::max);
        errors.push(err);
    }
    let ratios: Vec<f64> = errors.windows(2).map(|w| w[0] / w[1]).collect();
    eprintln!("interpolation errors {errors:?}, ratios {ratios:.2?}");
    for r in &ratios {
        assert!((15.0..17.5).contains(r), "ratio {r} (errors {errors:?})");
    }
}

/// A polynomial g of degree 5 on [0, T], the "∂H/∂u" stand-in for the adjoint tests.
fn poly_g(t: f64) -> f64 {
    0.3 - 1.2 * t + 0.8 * t * t - 0.25 * t.powi(3) + 0.07 * t.powi(4) - 0.01 * t.powi(5)
}

#[test]
fn adjoint_dot_product_identity() {
    // ⟨G(g), U⟩ = ∫ g u_U dt. g (degree 5) times a cubic is degree 8: 5 Gauss points per interval
    // are exact for both sides, so they differ only by rounding: 1e-12 relative to ∫|g u|.
    let mut rng = Rng(6);
    let ppi = 5;
    for &(t_final, n) in &[(2.5, 30usize), (1.0, 1), (4.0, 257)] {
        let basis = SplineBasis::new(t_final, n).unwrap();
        let mut grad = vec![0.0; n];
        basis.adjoint(poly_g, ppi, &mut grad).unwrap();
        for _ in 0..3 {
            let values = rng.vec(n);
            let spline = basis.spline(&values).unwrap();
            let lhs: f64 = grad.iter().zip(&values).map(|(g, u)| g * u).sum();
            let rhs = knot_aligned_integral(&basis, |t| poly_g(t) * spline.eval(t).u, t_final, 6);
            let scale =
                knot_aligned_integral(&basis, |t| (poly_g(t) * spline.eval(t).u).abs(), t_final, 6);
            assert!((lhs - rhs).abs() < 1e-12 * scale, "N={n}: {lhs} vs {rhs}");
        }
        // The sample form at the exposed nodes gives the same G as the closure form.
        let nodes = basis.quadrature_nodes(ppi).unwrap();
        assert_eq!(nodes.len(), basis.quadrature_node_count(ppi));
        let samples: Vec<f64> = nodes.iter().map(|&(t, _)| poly_g(t)).collect();
        let mut from_samples = vec![0.0; n];
        basis
            .adjoint_from_samples(ppi, &samples, &mut from_samples)
            .unwrap();
        for (a, b) in grad.iter().zip(&from_samples) {
            assert!((a - b).abs() <= 1e-15 * max_abs(&grad));
        }
        // The weights integrate polynomials exactly over [0, T].
        let w_sum: f64 = nodes.iter().map(|&(_, w)| w).sum();
        assert!((w_sum - t_final).abs() < 1e-13 * t_final);
    }
}

#[test]
fn adjoint_matches_finite_differences() {
    // U ↦ ∫ g u_U is linear, so a central difference with step 1e-3 is exact up to rounding of
    // the two integrals (~1e-16 · ∫|g u| / 1e-3): 1e-10 absolute is a comfortable margin for
    // integrals of order 1.
    let mut rng = Rng(7);
    let n = 19;
    let basis = SplineBasis::new(1.9, n).unwrap();
    let g = |t: f64| (3.0 * t).sin() + 0.5 * t;
    let functional = |values: &[f64]| {
        let s = basis.spline(values).unwrap();
        // The same 8-point rule the adjoint uses, but applied to the forward spline.
        knot_aligned_integral(&basis, |t| g(t) * s.eval(t).u, basis.t_final(), 8)
    };
    let mut grad = vec![0.0; n];
    basis.adjoint(g, 8, &mut grad).unwrap();
    let values = rng.vec(n);
    let step = 1e-3;
    for k in 0..n {
        let mut plus = values.clone();
        let mut minus = values.clone();
        plus[k] += step;
        minus[k] -= step;
        let fd = (functional(&plus) - functional(&minus)) / (2.0 * step);
        assert!(
            (fd - grad[k]).abs() < 1e-10,
            "knot {k}: fd {fd} adjoint {}",
            grad[k]
        );
    }
    assert!(
        max_abs(&grad) > 1e-3,
        "a zero gradient would pass trivially"
    );
}

#[test]
fn multichannel_adjoint_matches_single_channel() {
    // Knot-major output, node-major samples: each channel must equal its single-channel
    // adjoint exactly (same arithmetic in the same order).
    let basis = SplineBasis::new(1.3, 11).unwrap();
    let ppi = 4;
    let nodes = basis.quadrature_nodes(ppi).unwrap();
    let gs = [|t: f64| t.cos(), |t: f64| t * t - 0.3];
    let m = gs.len();
    let mut samples = vec![0.0; nodes.len() * m];
    for (i, &(t, _)) in nodes.iter().enumerate() {
        for (c, g) in gs.iter().enumerate() {
            samples[i * m + c] = g(t);
        }
    }
    let mut out = vec![0.0; 11 * m];
    basis
        .adjoint_from_samples_multi(m, ppi, &samples, &mut out)
        .unwrap();
    for (c, g) in gs.iter().enumerate() {
        let mut single = vec![0.0; 11];
        basis.adjoint(g, ppi, &mut single).unwrap();
        for k in 0..11 {
            assert_eq!(out[k * m + c], single[k], "channel {c} knot {k}");
        }
    }
    assert!(basis
        .adjoint_from_samples_multi(m, ppi, &samples[1..], &mut out)
        .is_err());
    assert!(basis.quadrature_nodes(0).is_err());
}

#[test]
fn cardinal_functions_are_a_lagrange_basis() {
    // φ_k(t_j) = δ_kj to 1e-13; Σ U_k φ_k = u_U at off-knot times to 1e-12; G(g = 1)_k = ∫ φ_k.
    let mut rng = Rng(8);
    let n = 15;
    let basis = SplineBasis::new(2.0, n).unwrap();
    let cardinals: Vec<Spline> = (0..n).map(|k| basis.cardinal_spline(k).unwrap()).collect();
    for (k, phi) in cardinals.iter().enumerate() {
        for j in 0..=n + 1 {
            let expected = if j == k + 1 { 1.0 } else { 0.0 };
            assert!((phi.eval(basis.knot_time(j)).u - expected).abs() < 1e-13);
        }
        assert_eq!(
            basis.cardinal(k, 0.37).unwrap(),
            phi.eval(0.37).u,
            "cardinal() and cardinal_spline() agree"
        );
    }
    let values = rng.vec(n);
    let spline = basis.spline(&values).unwrap();
    for i in 0..50 {
        let t = 2.0 * (i as f64 + 0.31) / 50.0;
        let sum: f64 = cardinals
            .iter()
            .zip(&values)
            .map(|(phi, u)| u * phi.eval(t).u)
            .sum();
        assert!((sum - spline.eval(t).u).abs() < 1e-12);
    }
    let mut ones = vec![0.0; n];
    basis.adjoint(|_| 1.0, 2, &mut ones).unwrap();
    for (k, phi) in cardinals.iter().enumerate() {
        assert!((ones[k] - phi.eval(2.0).int1).abs() < 1e-13, "∫φ_{k}");
    }
    // A cardinal spline decays geometrically (ratio 2 − √3 per knot) away from its knot: three
    // knots away the interval-midpoint value is below 0.27³·(a safety factor 2).
    let phi = &cardinals[7];
    let far = phi.eval(basis.knot_time(8) + 3.5 * basis.spacing()).u.abs();
    let near = phi.eval(basis.knot_time(8) + 0.5 * basis.spacing()).u.abs();
    assert!(far < 2.0 * 0.27f64.powi(3) * near, "far {far} near {near}");
    assert!(basis.cardinal(n, 0.1).is_err());
}

#[test]
fn prolongation_onto_refined_knots() {
    let t_final = 1.5;
    let n = 20;
    let basis = SplineBasis::new(t_final, n).unwrap();
    let values: Vec<f64> = (1..=n)
        .map(|k| smooth_profile(basis.knot_time(k), t_final))
        .collect();
    let old = basis.spline(&values).unwrap();
    let new_n = 2 * n + 1;
    let refined_values = basis.prolong(&values, new_n).unwrap();
    let refined_basis = SplineBasis::new(t_final, new_n).unwrap();
    let refined = refined_basis.spline(&refined_values).unwrap();
    // The old knots are every other new knot: values kept (1e-13, a cubic evaluated at s = 0).
    for k in 0..n {
        assert!((refined_values[2 * k + 1] - values[k]).abs() < 1e-13);
    }
    // The new spline passes through the old spline at every new knot.
    for k in 1..=new_n {
        let t = refined_basis.knot_time(k);
        assert!((refined.eval(t).u - old.eval(t).u).abs() < 1e-13);
    }
    // The old knots are a subset of the new ones, so the old spline is itself a clamped C² cubic
    // spline on the new knots through the same values: by uniqueness the new spline IS the old
    // one. 1e-13 of max|u| allows rounding only.
    let max_diff = |a: &Spline, b: &Spline| {
        (0..=3000)
            .map(|i| {
                let t = t_final * i as f64 / 3000.0;
                (a.eval(t).u - b.eval(t).u).abs()
            })
            .fold(0.0f64, f64::max)
    };
    let nested = max_diff(&refined, &old);
    assert!(
        nested < 1e-13 * max_abs(&values),
        "nested refinement differs by {nested:e}"
    );
    // Non-nested knots (30 interior): not exact any more. With e = old − f (f the smooth profile
    // the old values sample), the new spline is the interpolant of f + e on the new knots, so
    // |new − old| ≤ |e| + |I_new f − f| + Λ|e|, Λ ≤ 2 the interpolation operator's max-norm
    // (Lebesgue) constant on uniform knots.
    let other_n = 30;
    let other_basis = SplineBasis::new(t_final, other_n).unwrap();
    let other = other_basis
        .spline(&basis.prolong(&values, other_n).unwrap())
        .unwrap();
    let profile_on = |b: &SplineBasis| {
        let v: Vec<f64> = (1..=b.knot_count())
            .map(|k| smooth_profile(b.knot_time(k), t_final))
            .collect();
        b.spline(&v).unwrap()
    };
    let error_to_profile = |s: &Spline| {
        (0..=3000)
            .map(|i| {
                let t = t_final * i as f64 / 3000.0;
                (s.eval(t).u - smooth_profile(t, t_final)).abs()
            })
            .fold(0.0f64, f64::max)
    };
    let e_old = error_to_profile(&old);
    let e_new = error_to_profile(&profile_on(&other_basis));
    let non_nested = max_diff(&other, &old);
    eprintln!(
        "prolong 20→41 knots: {nested:.3e}; 20→30 knots: {non_nested:.3e} \
         (old error {e_old:.3e}, 30-knot interpolation error {e_new:.3e})"
    );
    assert!(non_nested <= 3.0 * e_old + e_new, "diff {non_nested:e}");
    assert!(
        non_nested > 1e-9,
        "non-nested knots cannot reproduce the old spline exactly"
    );
    assert!(basis.prolong(&values, 0).is_err());
}

#[test]
fn input_splines_use_knot_major_layout() {
    let mut rng = Rng(9);
    let n = 12;
    let m = 3;
    let basis = SplineBasis::new(1.1, n).unwrap();
    let values = rng.vec(n * m);
    let inputs = InputSplines::from_values(basis.clone(), &values).unwrap();
    assert_eq!(inputs.channel_count(), m);
    let columns: Vec<Spline> = (0..m)
        .map(|c| {
            let column: Vec<f64> = (0..n).map(|k| values[k * m + c]).collect();
            basis.spline(&column).unwrap()
        })
        .collect();
    let mut u = vec![0.0; m];
    let (mut q, mut qd, mut qdd) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    let q_start = [0.1, -0.2, 0.3];
    for i in 0..=30 {
        let t = 1.1 * i as f64 / 30.0;
        inputs.eval_into(t, &mut u).unwrap();
        inputs
            .joint_motion_into(t, &q_start, &mut q, &mut qd, &mut qdd)
            .unwrap();
        for c in 0..m {
            let v = columns[c].eval(t);
            assert_eq!(u[c], v.u);
            assert_eq!(inputs.channel(c).unwrap().eval(t), v);
            assert_eq!((q[c], qd[c], qdd[c]), (q_start[c] + v.int2, v.int1, v.u));
        }
    }
    // Prolongation keeps the layout.
    let refined = inputs.prolong(2 * n + 1).unwrap();
    for c in 0..m {
        for k in 0..n {
            assert!((refined[(2 * k + 1) * m + c] - values[k * m + c]).abs() < 1e-13);
        }
    }
    // Rebuilding in place equals building afresh.
    let mut reused = InputSplines::zeros(basis.clone(), m).unwrap();
    reused.set_values(&values).unwrap();
    assert_eq!(reused, inputs);
    // Wrong lengths are errors, not panics.
    assert!(inputs.eval_into(0.5, &mut [0.0; 2]).is_err());
    assert!(InputSplines::from_values(basis.clone(), &values[1..]).is_err());
    assert!(InputSplines::from_values(basis.clone(), &[]).is_err());
    assert!(reused.set_values(&values[1..]).is_err());
    let other = SplineBasis::new(1.2, n).unwrap();
    let mut spline = basis.spline(&values[..n]).unwrap();
    assert_eq!(
        spline.set_values(&other, &values[..n]),
        Err(SplineError::BasisMismatch)
    );
}

#[test]
fn basis_rejects_bad_parameters() {
    assert!(SplineBasis::new(0.0, 5).is_err());
    assert!(SplineBasis::new(-1.0, 5).is_err());
    assert!(SplineBasis::new(f64::NAN, 5).is_err());
    assert!(SplineBasis::new(f64::INFINITY, 5).is_err());
    assert_eq!(SplineBasis::new(1.0, 0), Err(SplineError::NoKnots));
    let basis = SplineBasis::new(3.0, 5).unwrap();
    assert_eq!(basis.knot_time(6), 3.0);
    assert!((basis.spacing() - 0.5).abs() < 1e-15);
    assert_eq!(basis.interior_knot_times(), vec![0.5, 1.0, 1.5, 2.0, 2.5]);
    assert!(basis.spline(&[0.0; 4]).is_err());
}

#[test]
fn gauss_legendre_rules_are_exact() {
    // ∫₋₁¹ x^p = 2/(p+1) for even p, 0 for odd, exact for p ≤ 2n − 1: 1e-14 relative.
    for n in 1..=24 {
        let rule = gauss_legendre(n).unwrap();
        for p in 0..2 * n {
            let q: f64 = rule.iter().map(|&(x, w)| w * x.powi(p as i32)).sum();
            let exact = if p % 2 == 0 {
                2.0 / (p as f64 + 1.0)
            } else {
                0.0
            };
            assert!((q - exact).abs() < 1e-14, "n={n} p={p}: {q} vs {exact}");
        }
        // One degree higher the rule errs by exactly 2^{2n+1}(n!)⁴/((2n+1)((2n)!)²) (the
        // Gauss error term with f^{(2n)} = (2n)!), which pins down the nodes beyond exactness.
        // Checked to 1e-6 relative while that error is well above rounding (n ≤ 8).
        if n <= 8 {
            let q: f64 = rule.iter().map(|&(x, w)| w * x.powi(2 * n as i32)).sum();
            let fact = |k: usize| (1..=k).map(|i| i as f64).product::<f64>();
            let expected = 2f64.powi(2 * n as i32 + 1) * fact(n).powi(4)
                / ((2.0 * n as f64 + 1.0) * fact(2 * n).powi(2));
            let err = 2.0 / (2.0 * n as f64 + 1.0) - q;
            assert!(
                (err - expected).abs() < 1e-6 * expected,
                "n={n}: {err} vs {expected}"
            );
        }
    }
    assert!(gauss_legendre(0).is_err());
    assert!(gauss_legendre(65).is_err());
    // A Gauss sum over knot-unaligned pieces converges for smooth integrands (sanity of the
    // helper used above): ∫₀^π sin = 2.
    assert!((gauss_integral(f64::sin, 0.0, PI, 4, 8) - 2.0).abs() < 1e-12);
}
