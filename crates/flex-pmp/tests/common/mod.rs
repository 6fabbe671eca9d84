//! What the integration tests share: the repository root, the six benchmark tasks, and the
//! check of an exact Hessian against differences of the gradient.
#![allow(dead_code)]

use flex_pmp::optimize::Evaluator;
use flex_pmp::problem::Problem;
use flex_pmp::task::load_task;
use std::path::{Path, PathBuf};

/// The six benchmark tasks of `tasks/`.
pub const TASKS: [&str; 6] = [
    "remspatial",
    "remgravity-slow",
    "remgravity-fast",
    "laura-sara",
    "testbed-task1",
    "testbed-task2",
];

/// The repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The problem of task `tasks/<name>.toml`.
pub fn problem(name: &str) -> Problem {
    let path = root().join("tasks").join(format!("{name}.toml"));
    Problem::new(load_task(&path).unwrap_or_else(|e| panic!("{e}"))).unwrap()
}

/// Asserts every entry of `hessian`, the exact Hessian at `x`, against central differences
/// (step `h` in every knot value) of the sensitivities' gradient at x ± h·e_k, to `tol` of the
/// largest entry.
pub fn assert_hessian_matches_differences(
    ev: &mut Evaluator,
    x: &[f64],
    hessian: &nalgebra::DMatrix<f64>,
    h: f64,
    tol: f64,
) {
    let hmax = hessian.amax();
    let n = x.len();
    for k in 0..n {
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[k] += h;
        xm[k] -= h;
        let gp = ev.derivatives_at(&xp, false).unwrap().1.gradient;
        let gm = ev.derivatives_at(&xm, false).unwrap().1.gradient;
        for r in 0..n {
            let fd = (gp[r] - gm[r]) / (2.0 * h);
            let err = (hessian[(r, k)] - fd).abs() / hmax;
            assert!(
                err <= tol,
                "H[{r},{k}]: {} vs FD {fd} (rel {err:.2e})",
                hessian[(r, k)]
            );
        }
    }
}
