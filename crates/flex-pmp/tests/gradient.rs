//! The optimiser's gradients against central finite differences of J(U).

use flex_pmp::optimize::{initial_guess, Evaluator, GradientKind, Mode};
use flex_pmp::problem::Problem;
use flex_pmp::task::load_task;
use std::path::PathBuf;

fn problem(name: &str) -> Problem {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tasks")
        .join(format!("{name}.toml"));
    let mut task = load_task(&path).unwrap();
    // Differences of J divide the integration error by the step: integrate far tighter than
    // the tasks' default so that it stays below the 1e-5 asserted.
    task.integrator.rtol = 1e-11;
    task.integrator.atol = 1e-13;
    task.integrator.max_steps = 2_000_000;
    Problem::new(task).unwrap()
}

fn check(name: &str, mode: Mode, knots: usize) {
    let p = problem(name);
    let mut x = initial_guess(&p, knots, mode).unwrap();
    // Move off the quintic so that every component of the gradient is O(1) relative.
    for (k, v) in x.iter_mut().enumerate() {
        *v += 0.05 * ((k as f64) * 1.3).sin();
    }
    let mut ev = Evaluator::new(&p, knots, mode, GradientKind::Exact).unwrap();
    let mut g = vec![0.0; x.len()];
    ev.gradient_at(&x, &mut g).unwrap();
    let gmax = g.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
    for k in 0..x.len() {
        let h = 1e-4;
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[k] += h;
        xm[k] -= h;
        let fd = (ev.costs_at(&xp).unwrap().total - ev.costs_at(&xm).unwrap().total) / (2.0 * h);
        let err = (g[k] - fd).abs() / gmax;
        eprintln!(
            "{name} {mode:?} k={k}: exact {:.9e} FD {fd:.9e} rel {err:.1e}",
            g[k]
        );
        assert!(
            err <= 1e-5,
            "{name} {mode:?} component {k}: exact {} vs FD {fd} (rel {err:.2e})",
            g[k]
        );
    }
    // The thesis's gradient approximates the same vector: on a coarse grid only roughly.
    let mut ev = Evaluator::new(&p, knots, mode, GradientKind::Thesis).unwrap();
    let mut gt = vec![0.0; x.len()];
    ev.gradient_at(&x, &mut gt).unwrap();
    let cos = g.iter().zip(&gt).map(|(a, b)| a * b).sum::<f64>()
        / (g.iter().map(|a| a * a).sum::<f64>().sqrt()
            * gt.iter().map(|a| a * a).sum::<f64>().sqrt());
    eprintln!("{name} {mode:?}: cosine(exact, thesis) = {cos:.4}");
    assert!(
        cos > 0.5,
        "{name}: the thesis gradient points elsewhere (cos {cos})"
    );
}

#[test]
fn exact_gradient_matches_finite_differences_free() {
    check("testbed-task1", Mode::Free, 5);
}

#[test]
fn exact_gradient_matches_finite_differences_line() {
    check("testbed-task1", Mode::Line, 7);
}

#[test]
fn exact_gradient_matches_finite_differences_remspatial() {
    check("remspatial", Mode::Free, 3);
}

/// REMSPATIAL is mirror-symmetric in its elbow (a roll about link 1 without gravity): the
/// elbow's gradient block vanishes at the unperturbed quintic. The testbed's elbow also ends
/// where it starts, but the shoulder's slew breaks the mirror: not symmetric; nor are
/// LAURA-SARA's joints that end where they start.
#[test]
fn symmetric_joints_are_the_stationary_ones() {
    use flex_pmp::optimize::symmetric_joints;
    let load = |name: &str| {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join(format!("../../tasks/{name}.toml"));
        flex_pmp::problem::Problem::new(flex_pmp::task::load_task(&path).unwrap()).unwrap()
    };
    assert_eq!(symmetric_joints(&load("remspatial"), 15).unwrap(), vec![1]);
    assert_eq!(
        symmetric_joints(&load("testbed-task1"), 15).unwrap(),
        Vec::<usize>::new()
    );
    assert_eq!(
        symmetric_joints(&load("testbed-task2"), 15).unwrap(),
        Vec::<usize>::new()
    );
    // A planar arm: its joints that end where they start are coupled to the slew.
    assert_eq!(
        symmetric_joints(&load("laura-sara"), 15).unwrap(),
        Vec::<usize>::new()
    );
}
