//! Checks of the fifth-order polynomial baseline (thesis eq. 4.1) and of the initial guess it
//! gives the spline parameterisation.

use flex_pmp::quintic::{quintic, quintic_knot_accelerations, Quintic};
use flex_pmp::spline::{InputSplines, SplineBasis};

#[test]
fn quintic_meets_rest_to_rest_boundary_conditions() {
    // Factored forms make the end rates and accelerations exactly zero; angles to 1e-15 rel.
    let p = Quintic::new(-1.2, 0.9, 2.5).unwrap();
    let start = p.eval(0.0);
    let end = p.eval(2.5);
    assert_eq!(start.q, -1.2);
    assert!((end.q - 0.9).abs() < 1e-15);
    for s in [start, end] {
        assert_eq!(s.qd, 0.0);
        assert_eq!(s.qdd, 0.0);
    }
    // At rest outside [0, T].
    assert_eq!(p.eval(-1.0), start);
    assert_eq!(p.eval(4.0), end);
}

#[test]
fn quintic_closed_form_values() {
    // Midpoint angle, peak rate 15/8·Δ/T at τ = ½, peak acceleration (10/√3)·Δ/T² at
    // τ = (3 − √3)/6: textbook values of eq. (4.1), to 1e-14 relative.
    let (q0, qt, t_f) = (0.4, 2.0, 1.6);
    let delta = qt - q0;
    let (q, qd, _) = quintic(q0, qt, t_f, 0.5 * t_f);
    assert!((q - 0.5 * (q0 + qt)).abs() < 1e-14);
    assert!((qd - 1.875 * delta / t_f).abs() < 1e-14 * qd);
    let tau = (3.0 - 3f64.sqrt()) / 6.0;
    let (_, _, qdd) = quintic(q0, qt, t_f, tau * t_f);
    let expected = 10.0 / 3f64.sqrt() * delta / (t_f * t_f);
    assert!((qdd - expected).abs() < 1e-14 * expected);
}

#[test]
fn quintic_derivatives_match_finite_differences() {
    // Central differences with step 1e-5 s: truncation ~h²·q⁽³⁾ ~ 1e-10, rounding ~1e-16/1e-5;
    // 1e-8 absolute for quantities of order 1–10.
    let p = Quintic::new(0.3, -1.1, 1.3).unwrap();
    let step = 1e-5;
    for i in 1..40 {
        let t = 1.3 * i as f64 / 40.0;
        let (a, b) = (p.eval(t - step), p.eval(t + step));
        let s = p.eval(t);
        assert!(
            ((b.q - a.q) / (2.0 * step) - s.qd).abs() < 1e-8,
            "qd at t={t}"
        );
        assert!(
            ((b.qd - a.qd) / (2.0 * step) - s.qdd).abs() < 1e-8,
            "qdd at t={t}"
        );
    }
}

#[test]
fn quintic_knot_accelerations_seed_a_nearly_exact_spline() {
    // The knot values are the quintic's q̈ at the knots (knot-major). Driving the splines through
    // them reproduces the quintic's motion up to the clamped-end mismatch, which is O(h²): the
    // final-angle error falls ~4× per halving of h.
    let q_start = [-1.5, 0.2];
    let q_end = [1.5, -0.4];
    let t_f = 5.0;
    let mut end_errors = Vec::new();
    for n in [124usize, 249, 499] {
        let basis = SplineBasis::new(t_f, n).unwrap();
        let values = quintic_knot_accelerations(&basis, &q_start, &q_end).unwrap();
        assert_eq!(values.len(), 2 * n);
        let k = n / 3;
        let (_, _, qdd1) = quintic(q_start[1], q_end[1], t_f, basis.knot_time(k + 1));
        assert_eq!(values[k * 2 + 1], qdd1);
        let inputs = InputSplines::from_values(basis, &values).unwrap();
        let (mut q, mut qd, mut qdd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        inputs
            .joint_motion_into(t_f, &q_start, &mut q, &mut qd, &mut qdd)
            .unwrap();
        let err = (0..2)
            .map(|c| (q[c] - q_end[c]).abs().max(qd[c].abs() * t_f))
            .fold(0.0f64, f64::max);
        end_errors.push(err);
    }
    let ratios: Vec<f64> = end_errors.windows(2).map(|w| w[0] / w[1]).collect();
    eprintln!("quintic seed end-state errors {end_errors:?}, ratios {ratios:.2?}");
    assert!(end_errors[0] < 2e-3, "{end_errors:?}");
    for r in &ratios {
        assert!((3.0..5.0).contains(r), "ratio {r}");
    }
    assert!(quintic_knot_accelerations(&SplineBasis::new(1.0, 3).unwrap(), &[0.0], &[]).is_err());
}

#[test]
fn quintic_rejects_bad_duration() {
    assert!(Quintic::new(0.0, 1.0, 0.0).is_err());
    assert!(Quintic::new(0.0, 1.0, -2.0).is_err());
    assert!(Quintic::new(0.0, 1.0, f64::NAN).is_err());
}
