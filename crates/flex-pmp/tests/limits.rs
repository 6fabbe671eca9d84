//! The limits' penalty (flex_pmp::limits): its gradients and Hessians against finite
//! differences, the task file's `[limits]` table, the feasibility checks and the report.

mod common;

use common::assert_hessian_matches_differences;
use flex_cvode::Integrator;
use flex_pmp::input::{Mode, QuinticInput};
use flex_pmp::limits::{self, check_feasible, knot_terms, Limit, LimitKind};
use flex_pmp::optimize::{initial_guess, Evaluator, GradientKind};
use flex_pmp::problem::Problem;
use flex_pmp::simulate::{integrator_options, simulate};
use flex_pmp::spline::SplineBasis;
use flex_pmp::task::{load_task, parse_task, Task};
use std::path::PathBuf;

fn task_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tasks")
        .join(format!("{name}.toml"))
}

fn limit(kind: LimitKind, joint: usize, lo: f64, hi: f64) -> Limit {
    Limit {
        kind,
        joint,
        joint_name: ["shoulder", "elbow"][joint].into(),
        lo,
        hi,
    }
}

/// The quintic's extreme torque, rate and acceleration of the shoulder of testbed task 1.
fn quintic_peaks(task: &Task) -> (f64, f64, f64) {
    let mut t = task.clone();
    t.limits = vec![
        limit(LimitKind::Torque, 0, -1e9, 1e9),
        limit(LimitKind::Rate, 0, -1e9, 1e9),
        limit(LimitKind::Acceleration, 0, -1e9, 1e9),
    ];
    let p = Problem::new(t).unwrap();
    let input = QuinticInput::new(&p).unwrap();
    let mut integ = Integrator::new(p.model.n_state(), integrator_options(&p)).unwrap();
    let sol = simulate(&p, &input, &mut integ).unwrap();
    let r = limits::check(&p, &sol, &input, 0.0).unwrap();
    let peak = |i: usize| r.limits[i].max.abs().max(r.limits[i].min.abs());
    (peak(0), peak(1), peak(2))
}

/// Testbed task 1 at 5 knots with every kind of limit active somewhere along a perturbed
/// quintic, integrated tightly (differences of J divide the integration error by the step).
fn limited_problem() -> (Problem, Vec<f64>) {
    let mut task = load_task(&task_path("testbed-task1")).unwrap();
    task.integrator.rtol = 1e-11;
    task.integrator.atol = 1e-13;
    task.integrator.max_steps = 2_000_000;
    let (tau, rate, acc) = quintic_peaks(&task);
    task.limits = vec![
        limit(LimitKind::Torque, 0, -0.7 * tau, 0.7 * tau),
        limit(LimitKind::Torque, 1, -0.5, 0.5),
        limit(LimitKind::Rate, 0, -0.8 * rate, 0.8 * rate),
        limit(LimitKind::Acceleration, 0, -0.8 * acc, 0.8 * acc),
        limit(
            LimitKind::Angle,
            1,
            (-1.0f64).to_radians(),
            1.0f64.to_radians(),
        ),
    ];
    let p = Problem::new(task).unwrap().with_limit_weight(1e-2);
    let knots = 5;
    let mut x = initial_guess(&p, knots, Mode::Free).unwrap();
    for (k, v) in x.iter_mut().enumerate() {
        *v += 0.05 * ((k as f64) * 1.3).sin();
    }
    (p, x)
}

/// The penalty is active at the test point, and ∂J/∂U from the costate and from the
/// sensitivities both match central differences of J.
#[test]
fn limit_penalty_gradients_match_finite_differences() {
    let (p, x) = limited_problem();
    let mut ev = Evaluator::new(&p, 5, Mode::Free, GradientKind::Exact).unwrap();
    let mut g = vec![0.0; x.len()];
    let c = ev.gradient_at(&x, &mut g).unwrap();
    assert!(
        c.limits > 0.1 * c.physical(),
        "the penalty is not active enough to test: {c:?}"
    );
    let (_, d) = ev.derivatives_at(&x, true).unwrap();
    let gmax = g.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
    for k in 0..x.len() {
        let h = 1e-4;
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[k] += h;
        xm[k] -= h;
        let fd = (ev.costs_at(&xp).unwrap().total - ev.costs_at(&xm).unwrap().total) / (2.0 * h);
        let err = (g[k] - fd).abs() / gmax;
        let err_sens = (d.gradient[k] - fd).abs() / gmax;
        eprintln!(
            "k={k}: costate {:.9e} sensitivities {:.9e} FD {fd:.9e} rel {err:.1e} {err_sens:.1e}",
            g[k], d.gradient[k]
        );
        assert!(err <= 1e-5, "component {k}: costate {} vs FD {fd}", g[k]);
        assert!(
            err_sens <= 1e-5,
            "component {k}: sensitivities {} vs FD {fd}",
            d.gradient[k]
        );
    }
}

/// The exact Hessian with the penalty (its running cost's ∫zᵀ∇²L z and the knot terms'
/// active rows) against central differences of the sensitivities' gradient.
#[test]
fn limit_penalty_hessian_matches_finite_differences() {
    let (p, x) = limited_problem();
    let mut ev = Evaluator::new(&p, 5, Mode::Free, GradientKind::Exact).unwrap();
    let (_, d) = ev.derivatives_at(&x, true).unwrap();
    assert!(
        d.others.amax() > 0.0,
        "no penalty curvature at the test point"
    );
    assert_hessian_matches_differences(&mut ev, &x, &d.hessian, 1e-5, 1e-4);
}

/// A knot term's value, gradient and Hessian are those of a piecewise quadratic in U: central
/// differences of the value and the gradient agree to rounding.
#[test]
fn knot_terms_are_exact_in_knot_space() {
    let (p, x) = limited_problem();
    let basis = SplineBasis::new(p.task.duration, 5).unwrap();
    let terms = knot_terms(&p, &basis, Mode::Free).unwrap();
    assert_eq!(terms.len(), 3, "rate, acceleration and angle");
    let n = x.len();
    for t in &terms {
        let mut g = vec![0.0; n];
        let mut h = nalgebra::DMatrix::zeros(n, n);
        let v = t.evaluate(&x, Some(&mut g), Some(&mut h));
        assert!(v > 0.0, "{t:?} is not active");
        let gmax = g.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
        for k in 0..n {
            let step = 1e-6;
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[k] += step;
            xm[k] -= step;
            let fd = (t.evaluate(&xp, None, None) - t.evaluate(&xm, None, None)) / (2.0 * step);
            assert!(
                (g[k] - fd).abs() <= 1e-6 * gmax,
                "∂/∂U{k}: {} vs {fd}",
                g[k]
            );
            let (mut gp, mut gm) = (vec![0.0; n], vec![0.0; n]);
            t.evaluate(&xp, Some(&mut gp), None);
            t.evaluate(&xm, Some(&mut gm), None);
            for r in 0..n {
                let fd = (gp[r] - gm[r]) / (2.0 * step);
                assert!(
                    (h[(r, k)] - fd).abs() <= 1e-5 * h.amax(),
                    "H[{r},{k}]: {} vs {fd}",
                    h[(r, k)]
                );
            }
        }
    }
}

/// Without limits, or at weight 0 (a fresh problem), J is the thesis's three terms exactly.
#[test]
fn limits_are_off_until_weighted() {
    let (p, x) = limited_problem();
    let fresh = Problem::new(p.task.clone()).unwrap();
    assert_eq!(fresh.limit_weight, 0.0);
    let mut ev = Evaluator::new(&fresh, 5, Mode::Free, GradientKind::Exact).unwrap();
    let c = ev.costs_at(&x).unwrap();
    assert_eq!(c.limits, 0.0);
    assert_eq!(c.total, c.final_ + c.strain + c.inputs);
}

fn with_limits(table: &str) -> Result<Task, String> {
    let path = task_path("testbed-task1");
    let text = std::fs::read_to_string(&path).unwrap() + "\n[limits]\n" + table;
    parse_task(&text, &path).map_err(|e| e.to_string())
}

/// `[limits]` reads into SI units; the quintic of testbed task 1 respects generous limits and
/// the report says where the signals peak.
#[test]
fn limits_table_reads_and_reports() {
    let task = with_limits(
        "rate = { shoulder = 2.0 }\nacceleration = { shoulder = 3.0 }\ntorque = { shoulder = 400.0, elbow = 100.0 }\nangle = { elbow = [-170.0, 170.0] }\n",
    )
    .unwrap();
    assert_eq!(task.limits.len(), 5);
    let angle = task
        .limits
        .iter()
        .find(|l| l.kind == LimitKind::Angle)
        .unwrap();
    assert!((angle.hi - 170f64.to_radians()).abs() < 1e-15);
    assert_eq!(angle.joint, 1);
    let p = Problem::new(task).unwrap();
    check_feasible(&p).unwrap();
    let input = QuinticInput::new(&p).unwrap();
    let mut integ = Integrator::new(p.model.n_state(), integrator_options(&p)).unwrap();
    let sol = simulate(&p, &input, &mut integ).unwrap();
    let r = limits::check(&p, &sol, &input, 0.0).unwrap();
    assert!(r.satisfied, "{r:?}");
    // The quintic's peak rate is 15/8 Δ/T (Δ = 120°, T = 4 s).
    let rate = &r.limits[0];
    assert_eq!(
        (rate.kind, rate.joint.as_str()),
        (LimitKind::Rate, "shoulder")
    );
    let expected = 15.0 / 8.0 * 120f64.to_radians() / 4.0;
    assert!((rate.max - expected).abs() < 1e-6 * expected, "{rate:?}");
    assert!((rate.time_s - 2.0).abs() < 0.01, "{rate:?}");
    // A limit below the quintic's peak is reported violated, by the difference.
    let tight = with_limits("rate = { shoulder = 0.9 }\n").unwrap();
    let p = Problem::new(tight).unwrap();
    let r = limits::check(&p, &sol, &input, 0.0).unwrap();
    assert!(!r.satisfied);
    let c = r.binding().unwrap();
    assert!((c.violation - (expected - 0.9)).abs() < 1e-6, "{c:?}");
    assert!(
        c.describe().contains("rate limit of shoulder"),
        "{}",
        c.describe()
    );
}

/// Bad `[limits]` tables are the task file's errors, naming the line and key.
#[test]
fn bad_limits_name_the_key() {
    for (table, needles) in [
        (
            "angle = { elbow = [10.0, -10.0] }\n",
            &["limits.angle.elbow", "lower bound 10° must be below"][..],
        ),
        (
            "angle = { elbow = [5.0, 170.0] }\n",
            &["limits.angle.elbow", "start angle 0°", "outside"],
        ),
        (
            "angle = { shoulder = [-10.0, 100.0] }\n",
            &["goal angle 120°", "outside"],
        ),
        (
            "torque = { shoulder = -40.0 }\n",
            &["limits.torque.shoulder", "positive", "N·m"],
        ),
        (
            "rate = { wrist = 1.0 }\n",
            &["limits.rate.wrist", "no joint \"wrist\""],
        ),
        ("angle = { elbow = [1.0] }\n", &["[lower, upper]"]),
        ("speed = { elbow = 1.0 }\n", &["unknown key `speed`"]),
    ] {
        let e = with_limits(table).expect_err(table);
        for n in needles {
            assert!(e.contains(n), "{table}: no `{n}` in {e}");
        }
        assert!(e.contains("testbed-task1.toml:"), "{e}");
    }
}

/// Rate and acceleration limits a rest-to-rest move cannot meet in its duration fail before
/// any optimisation, naming the limit.
#[test]
fn impossible_limits_are_caught_at_once() {
    for (table, needle) in [
        ("rate = { shoulder = 0.5 }\n", "rate limit of shoulder"),
        (
            "acceleration = { shoulder = 0.5 }\n",
            "acceleration limit of shoulder",
        ),
        (
            "rate = { shoulder = 0.53 }\nacceleration = { shoulder = 0.6 }\n",
            "bind together",
        ),
    ] {
        let p = Problem::new(with_limits(table).unwrap()).unwrap();
        let e = check_feasible(&p).expect_err(table).to_string();
        assert!(e.contains(needle), "{table}: {e}");
    }
    // Just feasible: Δ/T = 0.5236 rad/s, 4Δ/T² = 0.5236 rad/s².
    let p = Problem::new(
        with_limits("rate = { shoulder = 0.8 }\nacceleration = { shoulder = 1.0 }\n").unwrap(),
    )
    .unwrap();
    check_feasible(&p).unwrap();
}

/// A checkpoint resumes only the run with the same objective: limits and a robust objective
/// (which `--robust` sets without the task file) change the options' fingerprint.
#[test]
fn fingerprints_tell_limits_and_robust_objectives_apart() {
    use flex_pmp::driver::Fingerprint;
    use flex_pmp::optimize::Settings;
    let task = load_task(&task_path("testbed-task1")).unwrap();
    let plain = Problem::new(task.clone()).unwrap();
    let s = Settings::for_problem(&plain);
    let base = Fingerprint::new(&plain, &s);
    let mut limited = task.clone();
    limited.limits = vec![limit(LimitKind::Torque, 0, -8.0, 8.0)];
    let fl = Fingerprint::new(&Problem::new(limited.clone()).unwrap(), &s);
    let mut tighter = limited.clone();
    tighter.limits[0].hi = 7.0;
    let ft = Fingerprint::new(&Problem::new(tighter).unwrap(), &s);
    let mut robust = task.clone();
    robust.robust = Some(
        flex_pmp::robust::Robust::new(&task.model, &["elbow.hinge.stiffness=±20%".into()]).unwrap(),
    );
    let fr = Fingerprint::new(&Problem::new(robust).unwrap(), &s);
    for (what, f) in [("limits", &fl), ("tighter", &ft), ("robust", &fr)] {
        assert_eq!(
            f.difference(&base),
            Some("the optimiser's options"),
            "{what}"
        );
    }
    assert_ne!(fl.options, ft.options);
    assert_eq!(base.difference(&Fingerprint::new(&plain, &s)), None);
}
