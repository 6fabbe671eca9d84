//! Diagnostic: the spectrum of ∇²J (central differences of the exact gradient) at the initial
//! guess, and of the exactly known quadratic part (rigid final state + inputs).
//! `cargo run --release -p flex-pmp --example hessian_spectrum -- TASK [KNOTS]`

use flex_pmp::optimize::{initial_guess, Evaluator, GradientKind, Mode};
use flex_pmp::problem::Problem;
use flex_pmp::spline::{gauss_legendre, SplineBasis};
use flex_pmp::task::load_task;
use nalgebra::DMatrix;

/// Prints the eigenvalues of the symmetric `m`, largest first.
fn print_spectrum(label: &str, m: DMatrix<f64>) {
    let mut e: Vec<f64> = m.symmetric_eigen().eigenvalues.iter().copied().collect();
    e.sort_by(|a, b| b.total_cmp(a));
    println!(
        "{label}: {:?}",
        e.iter().map(|v| format!("{v:.2e}")).collect::<Vec<_>>()
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let task = load_task(std::path::Path::new(&args[1])).expect("task");
    let p = Problem::new(task).expect("problem");
    let knots: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(15);
    let x = initial_guess(&p, knots, Mode::Free).expect("guess");
    let mut ev = Evaluator::new(&p, knots, Mode::Free, GradientKind::Exact).expect("evaluator");
    let n = x.len();
    let mut h = DMatrix::<f64>::zeros(n, n);
    let (mut gp, mut gm) = (vec![0.0; n], vec![0.0; n]);
    let step = 1e-4 * x.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    for i in 0..n {
        let mut xp = x.clone();
        xp[i] += step;
        ev.gradient_at(&xp, &mut gp).unwrap();
        let mut xm = x.clone();
        xm[i] -= step;
        ev.gradient_at(&xm, &mut gm).unwrap();
        for r in 0..n {
            h[(r, i)] = (gp[r] - gm[r]) / (2.0 * step);
        }
    }
    let h = (&h + h.transpose()) * 0.5;
    print_spectrum("Hessian eigenvalues", h.clone());
    // Known part.
    let basis = SplineBasis::new(p.task.duration, knots).unwrap();
    let t_end = p.task.duration;
    let rule = gauss_legendre(4).unwrap();
    let mut a = vec![0.0; knots];
    let mut b = vec![0.0; knots];
    let mut g = DMatrix::<f64>::zeros(knots, knots);
    for j in 0..=knots {
        let (t0, t1) = (basis.knot_time(j), basis.knot_time(j + 1));
        let half = 0.5 * (t1 - t0);
        for &(xi, w) in &rule {
            let t = t0 + half * (1.0 + xi);
            let phi: Vec<f64> = (0..knots).map(|k| basis.cardinal(k, t).unwrap()).collect();
            for k in 0..knots {
                a[k] += half * w * (t_end - t) * phi[k];
                b[k] += half * w * phi[k];
                for l in 0..knots {
                    g[(k, l)] += half * w * phi[k] * phi[l];
                }
            }
        }
    }
    let m = p.moving.len();
    let nc = p.model.n_coords();
    let mut c = DMatrix::<f64>::zeros(n, n);
    for (ci, &ji) in p.moving.iter().enumerate() {
        for (cj, &jj) in p.moving.iter().enumerate() {
            let (pp, pv) = (p.p[(ji, jj)], p.p[(nc + ji, nc + jj)]);
            for k in 0..knots {
                for l in 0..knots {
                    c[(k * m + ci, l * m + cj)] += pp * a[k] * a[l] + pv * b[k] * b[l];
                    if ci == cj {
                        c[(k * m + ci, l * m + cj)] += p.r_weight * g[(k, l)];
                    }
                }
            }
        }
    }
    print_spectrum("known-part eigenvalues", c.clone());
    print_spectrum("Hessian − known", &h - &c);
    for mu in [1e-5, 1e-4, 3e-4, 1e-3] {
        let mut cm = c.clone();
        for i in 0..n {
            cm[(i, i)] += mu;
        }
        let chol = cm.cholesky().unwrap();
        let l = chol.l();
        let li = l.clone().try_inverse().unwrap();
        print_spectrum(
            &format!("preconditioned, mu {mu:e}"),
            &li * &h * li.transpose(),
        );
    }
}
