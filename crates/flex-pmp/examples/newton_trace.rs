//! Traces trust-region Newton on one knot grid from the polynomial start, one line per accepted
//! step (J, ‖∇J‖, the trust radius, the exact Hessian's smallest eigenvalue, simulations and
//! time): the diagnosis of a level that needs many steps (docs/performance.md).
//! `cargo run --release -p flex-pmp --example newton_trace -- TASK KNOTS [ITERS]` (ITERS: the
//! step limit, default 200).

use flex_pmp::optimize::{initial_guess, Evaluator, GradientKind, Mode};
use flex_pmp::problem::Problem;
use flex_pmp::task::load_task;
use flex_pmp::trust_region::{minimize, Settings};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let usage = "usage: newton_trace TASK KNOTS [ITERS]";
    let args: Vec<String> = std::env::args().collect();
    let task = load_task(std::path::Path::new(args.get(1).ok_or(usage)?))?;
    let p = Problem::new(task)?;
    let knots: usize = args.get(2).ok_or(usage)?.parse()?;
    let iters: usize = match args.get(3) {
        Some(s) => s.parse()?,
        None => 200,
    };
    let x = initial_guess(&p, knots, Mode::Free)?;
    let mut ev = Evaluator::new(&p, knots, Mode::Free, GradientKind::Exact)?;
    let settings = Settings {
        max_iters: iters,
        ..Settings::default()
    };
    let t0 = Instant::now();
    let out = minimize(&mut ev, &x, &settings, |r| {
        println!(
            "{:4} J {:.9e} |g| {:.3e} radius {:.3e} λmin {:.3e} evals {} t {:.1}s",
            r.iteration,
            r.value,
            r.gradient_norm,
            r.radius,
            r.min_eigenvalue,
            r.evaluations,
            t0.elapsed().as_secs_f64()
        );
        true
    })?;
    let xn = out.x.iter().map(|v| v * v).sum::<f64>().sqrt();
    println!("stop {:?}, |x| {xn:.3e}", out.stop);
    // Where the Newton decrement ½gᵀH⁻¹g of the last point comes from: the eigen-directions
    // of the exact Hessian that contribute most, with their curvature and gradient component.
    let e = out.hessian.clone().symmetric_eigen();
    let g = nalgebra::DVector::from_column_slice(&out.gradient);
    let gt = e.eigenvectors.transpose() * &g;
    let lmax = e.eigenvalues.amax();
    let mut parts: Vec<(f64, f64, f64)> = (0..gt.len())
        .map(|i| {
            (
                0.5 * gt[i] * gt[i] / e.eigenvalues[i],
                e.eigenvalues[i],
                gt[i],
            )
        })
        .collect();
    parts.sort_by(|a, b| b.0.abs().total_cmp(&a.0.abs()));
    let dec: f64 = parts.iter().map(|p| p.0).sum();
    println!(
        "J {:.6e}: decrement {dec:.3e} ({:.2e} of J), |λ|max {lmax:.3e}",
        out.value,
        dec / out.value.abs()
    );
    for (d, l, gi) in parts.iter().take(5) {
        println!(
            "  λ {l:.3e} ({:.1e} of |λ|max) g {gi:.3e} → {d:.3e}",
            l / lmax
        );
    }
    Ok(())
}
