//! Newton's method with a trust region, for objectives whose exact Hessian is affordable (a few
//! hundred unknowns at most): each iteration minimises the quadratic model
//! m(s) = gᵀs + ½ sᵀHs over ‖s‖ ≤ Δ exactly, through the eigendecomposition of H (Moré and
//! Sorensen's characterisation, Nocedal & Wright 2006, §4.3: s = −(H + μI)⁻¹g with μ ≥ max(0,
//! −λ_min) and μ(Δ − ‖s‖) = 0, the "hard case" completed along the lowest eigenvector), and
//! accepts the step if J fell by a fair share of the predicted decrease.
//!
//! Why exact rather than Steihaug's truncated CG: the trajectory problem's Hessian is indefinite
//! away from its minima (the valley of low vibration curves, and the curvature of the
//! residuals' nonlinearity exceeds that of the Inputs term there), and its eigenvalues span ten
//! decades; the eigendecomposition moves along negative curvature and sees every direction at
//! once, at O(K³) — negligible next to one simulation for K ≤ ~300. Hand-written around
//! nalgebra's symmetric eigensolver because argmin's trust-region solvers are not available for
//! nalgebra 0.35 (see `bfgs`); tested on quadratics and the Rosenbrock function.

use nalgebra::{DMatrix, DVector};

/// An objective with its exact Hessian. Evaluations may fail (a simulation that cannot be
/// carried out); the step is then rejected and the region shrunk.
pub trait SecondOrderObjective {
    /// Why an evaluation failed.
    type Error: std::error::Error + 'static;
    /// The number of unknowns.
    fn dim(&self) -> usize;
    /// J(x).
    fn value(&mut self, x: &[f64]) -> Result<f64, Self::Error>;
    /// J(x) and ∇J(x), for the quasi-Newton updates between exact Hessians.
    fn value_and_gradient(&mut self, x: &[f64]) -> Result<(f64, Vec<f64>), Self::Error>;
    /// J(x), ∇J(x) and ∇²J(x).
    #[allow(clippy::type_complexity)]
    fn derivatives(&mut self, x: &[f64]) -> Result<(f64, Vec<f64>, DMatrix<f64>), Self::Error>;
    /// A second-order correction d for the step s from x (the point of the last
    /// [`Self::derivatives`]): a cheap step from x + s back towards where the quadratic model
    /// expected to land, e.g. onto the curved valley of a least-squares term (Nocedal & Wright,
    /// §18.3). `None` (the default): no correction.
    fn correction(&mut self, x: &[f64], s: &[f64]) -> Option<Vec<f64>> {
        let _ = (x, s);
        None
    }
}

/// Settings of [`minimize`].
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Iteration (accepted step) limit.
    pub max_iters: usize,
    /// Converged when the model's predicted decrease of a full Newton step, ½ gᵀH⁻¹g (H
    /// positive definite), is below `decrease_tol`·|J|: J cannot fall by more than that
    /// fraction to second order. Dimensionless; a scale-free first-order test.
    pub decrease_tol: f64,
    /// Also converged when ‖∇J‖ ≤ `gtol` (units of J per unit of x; 0: off).
    pub gtol: f64,
    /// The first trust radius (units of x, > 0); `None`: the Newton step's length, or 1 when H
    /// is not positive definite.
    pub initial_radius: Option<f64>,
    /// Give up when the radius falls below this fraction of ‖x‖ (plus 1e-12): steps that short
    /// change J by less than the integration error.
    pub min_radius: f64,
    /// The exact Hessian every `refresh` accepted steps (1: Newton's method); in between, the
    /// last one updated by symmetric rank-one (SR1) updates from gradient differences, which
    /// may stay indefinite (Nocedal & Wright, §6.2). Convergence is always declared on an
    /// exact Hessian.
    pub refresh: usize,
    /// Second-order corrections tried on a step the model mispredicted (ρ < 0.75), each from
    /// the corrected point, while they lower J ([`SecondOrderObjective::correction`]).
    pub corrections: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            max_iters: 100,
            decrease_tol: 1e-9,
            gtol: 0.0,
            initial_radius: None,
            min_radius: 1e-10,
            refresh: 1,
            corrections: 3,
        }
    }
}

/// Why [`minimize`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Stop {
    /// The predicted decrease (or ‖∇J‖) met its tolerance at a positive-definite exact
    /// Hessian.
    Converged,
    /// `max_iters` steps were taken.
    MaxIterations,
    /// The trust region shrank below `min_radius` without an acceptable step.
    RadiusCollapsed,
    /// The callback asked to stop.
    Interrupted,
}

/// What the callback sees after each accepted step (and at the start, iteration 0).
#[derive(Debug, Clone, Copy)]
pub struct Report<'a> {
    pub iteration: usize,
    /// Simulations so far (trial points and gradients).
    pub evaluations: usize,
    /// Exact Hessians so far.
    pub hessians: usize,
    pub value: f64,
    pub gradient_norm: f64,
    /// The trust radius for the next step.
    pub radius: f64,
    /// The smallest eigenvalue of the current (exact or updated) Hessian.
    pub min_eigenvalue: f64,
    pub x: &'a [f64],
}

/// The outcome of [`minimize`].
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub x: Vec<f64>,
    pub value: f64,
    pub gradient: Vec<f64>,
    /// The (last exact, possibly updated) Hessian at `x`.
    pub hessian: DMatrix<f64>,
    /// Accepted steps.
    pub iterations: usize,
    /// Values and gradients computed (each a simulation), including rejected trials.
    pub evaluations: usize,
    /// Exact Hessians computed.
    pub hessians: usize,
    pub stop: Stop,
}

/// The step of the trust-region subproblem min gᵀs + ½sᵀHs, ‖s‖ ≤ Δ, from H's
/// eigendecomposition; returns the step and the model's decrease −m(s) (≥ 0).
fn subproblem(
    eigen: &nalgebra::SymmetricEigen<f64, nalgebra::Dyn>,
    g: &DVector<f64>,
    delta: f64,
) -> (DVector<f64>, f64) {
    let lam = &eigen.eigenvalues;
    let q = &eigen.eigenvectors;
    let gt = q.transpose() * g;
    let n = lam.len();
    let (imin, lmin) =
        lam.iter().enumerate().fold(
            (0, f64::INFINITY),
            |a, (i, &l)| if l < a.1 { (i, l) } else { a },
        );
    let lmax = lam.iter().fold(0.0_f64, |a, l| a.max(l.abs()));
    // Eigenvalues within round-off of λ_min count as its eigenspace (the hard case's test).
    let tiny = 1e-14 * lmax.max(1e-300);
    let norm_at = |mu: f64| -> f64 {
        (0..n)
            .map(|i| {
                let d = lam[i] + mu;
                if d.abs() <= tiny {
                    0.0
                } else {
                    (gt[i] / d).powi(2)
                }
            })
            .sum::<f64>()
            .sqrt()
    };
    let step_at = |mu: f64| -> DVector<f64> {
        let mut c = DVector::zeros(n);
        for i in 0..n {
            let d = lam[i] + mu;
            if d.abs() > tiny {
                c[i] = -gt[i] / d;
            }
        }
        q * c
    };
    let model_decrease = |s: &DVector<f64>| -> f64 {
        let st = q.transpose() * s;
        -(0..n)
            .map(|i| gt[i] * st[i] + 0.5 * lam[i] * st[i] * st[i])
            .sum::<f64>()
    };
    // Interior Newton step when H is positive definite and the step fits.
    if lmin > tiny && norm_at(0.0) <= delta {
        let s = step_at(0.0);
        let dec = model_decrease(&s);
        return (s, dec);
    }
    // Otherwise ‖s(μ)‖ = Δ for μ > max(0, −λ_min): ‖s(μ)‖ decreases monotonically in μ, so
    // bisect (on a log scale once bracketed) — 200 halvings reach machine precision.
    let mu_lo0 = (-lmin).max(0.0);
    if norm_at(mu_lo0 + tiny.max(1e-300)) < delta {
        // The hard case: g has (almost) no component along λ_min's eigenspace, so no μ on the
        // far side of −λ_min reaches the boundary. Take μ = −λ_min and go the rest of the way
        // along the lowest eigenvector.
        let mut s = step_at(mu_lo0);
        let sn = s.norm();
        let tau = (delta * delta - sn * sn).max(0.0).sqrt();
        s += q.column(imin) * tau;
        let dec = model_decrease(&s);
        return (s, dec);
    }
    let mut lo = mu_lo0;
    let mut hi = mu_lo0.max(1e-300) * 2.0 + g.norm() / delta;
    while norm_at(hi) > delta {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if norm_at(mid) > delta {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let s = step_at(hi);
    let dec = model_decrease(&s);
    (s, dec)
}

/// The state of one run: the iterate, its derivatives and the model's eigendecomposition.
struct Iterate {
    x: Vec<f64>,
    f: f64,
    g: DVector<f64>,
    h: DMatrix<f64>,
    eigen: nalgebra::SymmetricEigen<f64, nalgebra::Dyn>,
    /// Whether `h` is the exact Hessian at `x`.
    exact: bool,
}

impl Iterate {
    fn new(x: Vec<f64>, f: f64, g: Vec<f64>, h: DMatrix<f64>, exact: bool) -> Self {
        let eigen = h.clone().symmetric_eigen();
        Iterate {
            x,
            f,
            g: DVector::from_vec(g),
            h,
            eigen,
            exact,
        }
    }

    /// Converged: an exact, positive-definite Hessian whose Newton step would lower J by less
    /// than `decrease_tol`·|J| (or ‖g‖ ≤ gtol).
    fn converged(&self, settings: &Settings) -> bool {
        let e = &self.eigen;
        if !self.exact || e.eigenvalues.min() <= 0.0 {
            return false;
        }
        if settings.gtol > 0.0 && self.g.norm() <= settings.gtol {
            return true;
        }
        let gt = e.eigenvectors.transpose() * &self.g;
        let dec: f64 = (0..gt.len())
            .map(|i| 0.5 * gt[i] * gt[i] / e.eigenvalues[i])
            .sum();
        dec <= settings.decrease_tol * self.f.abs()
    }

    fn outcome(
        self,
        iterations: usize,
        evaluations: usize,
        hessians: usize,
        stop: Stop,
    ) -> Outcome {
        Outcome {
            x: self.x,
            value: self.f,
            gradient: self.g.as_slice().to_vec(),
            hessian: self.h,
            iterations,
            evaluations,
            hessians,
            stop,
        }
    }
}

/// The SR1 update of `h` for the step `s` and gradient change `y`, skipped when the
/// denominator is negligible (|(y − Hs)ᵀs| < 1e-8 ‖s‖ ‖y − Hs‖, Nocedal & Wright eq. 6.26).
fn sr1_update(h: &mut DMatrix<f64>, s: &DVector<f64>, y: &DVector<f64>) {
    let r = y - &*h * s;
    let den = r.dot(s);
    if den.abs() >= 1e-8 * s.norm() * r.norm() && den != 0.0 {
        h.ger(1.0 / den, &r, &r, 1.0);
    }
}

/// Why [`minimize`] failed: a start of the wrong size, or an evaluation it needs (at the start,
/// or of the derivatives at an accepted point) failed. `E`: the objective's error.
#[derive(Debug, thiserror::Error)]
pub enum TrustRegionError<E: std::error::Error + 'static> {
    #[error("start has {got} unknowns, the objective {expected}")]
    Dimension { got: usize, expected: usize },
    /// The objective's own error, unchanged.
    #[error("{0}")]
    Objective(#[source] E),
}

/// Minimises `obj` from `x0`. `callback` sees every accepted iterate and may stop the run by
/// returning `false` (the result then holds the current point, [`Stop::Interrupted`]).
pub fn minimize<O: SecondOrderObjective>(
    obj: &mut O,
    x0: &[f64],
    settings: &Settings,
    mut callback: impl FnMut(&Report) -> bool,
) -> Result<Outcome, TrustRegionError<O::Error>> {
    let n = obj.dim();
    if x0.len() != n {
        return Err(TrustRegionError::Dimension {
            got: x0.len(),
            expected: n,
        });
    }
    let (f0, g0, h0) = obj.derivatives(x0).map_err(TrustRegionError::Objective)?;
    let mut it = Iterate::new(x0.to_vec(), f0, g0, h0, true);
    let (mut iterations, mut evaluations, mut hessians) = (0, 1, 1);
    let mut since_exact = 0;
    let mut delta = match settings.initial_radius {
        Some(r) => r,
        None if it.eigen.eigenvalues.min() > 0.0 => {
            let gt = it.eigen.eigenvectors.transpose() * &it.g;
            (0..n)
                .map(|i| (gt[i] / it.eigen.eigenvalues[i]).powi(2))
                .sum::<f64>()
                .sqrt()
        }
        None => 1.0,
    };
    let rep = |it: &Iterate, delta, k, ev, hs| Report {
        iteration: k,
        evaluations: ev,
        hessians: hs,
        value: it.f,
        gradient_norm: it.g.norm(),
        radius: delta,
        min_eigenvalue: it.eigen.eigenvalues.min(),
        x: &[],
    };
    let mut report = |it: &Iterate, delta, k, ev, hs| {
        let mut r = rep(it, delta, k, ev, hs);
        r.x = &it.x;
        callback(&r)
    };
    if !report(&it, delta, 0, evaluations, hessians) {
        return Ok(it.outcome(iterations, evaluations, hessians, Stop::Interrupted));
    }
    loop {
        if it.converged(settings) {
            return Ok(it.outcome(iterations, evaluations, hessians, Stop::Converged));
        }
        if iterations >= settings.max_iters {
            return Ok(it.outcome(iterations, evaluations, hessians, Stop::MaxIterations));
        }
        // Trial steps until one is accepted.
        let xnorm = it.x.iter().map(|v| v * v).sum::<f64>().sqrt();
        let (trial, step) = loop {
            if delta < settings.min_radius * xnorm + 1e-12 {
                if !it.exact {
                    // Before giving up, the exact Hessian at the same point.
                    let (f, g, h) = obj
                        .derivatives(&it.x)
                        .map_err(TrustRegionError::Objective)?;
                    evaluations += 1;
                    hessians += 1;
                    it = Iterate::new(it.x.clone(), f, g, h, true);
                    since_exact = 0;
                    delta = 1.0_f64.max(xnorm * 1e-3);
                    continue;
                }
                return Ok(it.outcome(iterations, evaluations, hessians, Stop::RadiusCollapsed));
            }
            let (s, predicted) = subproblem(&it.eigen, &it.g, delta);
            let sn = s.norm();
            let mut trial: Vec<f64> = it.x.iter().zip(s.iter()).map(|(a, b)| a + b).collect();
            evaluations += 1;
            let mut ft = obj.value(&trial).unwrap_or(f64::INFINITY);
            // Never NaN: a failed or non-finite trial counts as no decrease at all.
            let ratio = |ft: f64| {
                let r = (it.f - ft) / predicted;
                if predicted > 0.0 && r.is_finite() {
                    r
                } else {
                    -1.0
                }
            };
            let mut rho = ratio(ft);
            // A step the model mispredicted may only have left a curved valley: try it with
            // the objective's second-order correction.
            // Corrections repeat (each from the step so far) while they lower J.
            let mut tries = 0;
            while rho < 0.75 && it.exact && tries < settings.corrections {
                tries += 1;
                let so_far: Vec<f64> = trial.iter().zip(&it.x).map(|(a, b)| a - b).collect();
                let Some(d) = obj.correction(&it.x, &so_far) else {
                    break;
                };
                let corrected: Vec<f64> = trial.iter().zip(&d).map(|(a, b)| a + b).collect();
                evaluations += 1;
                let fc = obj.value(&corrected).unwrap_or(f64::INFINITY);
                if fc >= ft {
                    break;
                }
                trial = corrected;
                ft = fc;
                rho = ratio(fc);
            }
            // The standard update (Nocedal & Wright, Algorithm 4.1); growing on ρ > 0.5 or
            // shrinking less took 84–152 steps against 71 on the testbed's first level.
            if rho < 0.25 {
                delta = 0.25 * sn.min(delta);
            } else if rho > 0.75 && sn > 0.99 * delta {
                delta *= 2.0;
            }
            // η = 1e-4: any fair decrease is taken.
            if rho > 1e-4 && ft < it.f {
                let step: Vec<f64> = trial.iter().zip(&it.x).map(|(a, b)| a - b).collect();
                break (trial, step);
            }
        };
        iterations += 1;
        since_exact += 1;
        if since_exact >= settings.refresh {
            let (f, g, h) = obj
                .derivatives(&trial)
                .map_err(TrustRegionError::Objective)?;
            evaluations += 1;
            hessians += 1;
            it = Iterate::new(trial, f, g, h, true);
            since_exact = 0;
        } else {
            let (f, g) = obj
                .value_and_gradient(&trial)
                .map_err(TrustRegionError::Objective)?;
            evaluations += 1;
            let g = DVector::from_vec(g);
            let mut h = it.h.clone();
            let sv = DVector::from_vec(step);
            sr1_update(&mut h, &sv, &(&g - &it.g));
            it = Iterate::new(trial, f, g.as_slice().to_vec(), h, false);
        }
        if !report(&it, delta, iterations, evaluations, hessians) {
            return Ok(it.outcome(iterations, evaluations, hessians, Stop::Interrupted));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Quadratic {
        a: DMatrix<f64>,
        b: DVector<f64>,
    }
    impl SecondOrderObjective for Quadratic {
        type Error = std::convert::Infallible;
        fn dim(&self) -> usize {
            self.b.len()
        }
        fn value(&mut self, x: &[f64]) -> Result<f64, Self::Error> {
            let x = DVector::from_column_slice(x);
            Ok(0.5 * x.dot(&(&self.a * &x)) - self.b.dot(&x))
        }
        fn value_and_gradient(&mut self, x: &[f64]) -> Result<(f64, Vec<f64>), Self::Error> {
            let (f, g, _) = self.derivatives(x)?;
            Ok((f, g))
        }
        fn derivatives(&mut self, x: &[f64]) -> Result<(f64, Vec<f64>, DMatrix<f64>), Self::Error> {
            let xv = DVector::from_column_slice(x);
            let g = &self.a * &xv - &self.b;
            Ok((self.value(x)?, g.as_slice().to_vec(), self.a.clone()))
        }
    }

    /// A positive-definite quadratic is solved by one Newton step once the region admits it.
    #[test]
    fn quadratic_in_one_step() {
        let a = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.0, 1.0, 3.0, 0.5, 0.0, 0.5, 2.0]);
        let b = DVector::from_vec(vec![1.0, -2.0, 0.5]);
        let xstar = a.clone().lu().solve(&b).unwrap();
        let mut q = Quadratic { a, b };
        let out = minimize(&mut q, &[0.0; 3], &Settings::default(), |_| true).unwrap();
        assert_eq!(out.stop, Stop::Converged);
        assert_eq!(
            out.iterations, 1,
            "one step, then the test at the minimiser"
        );
        for i in 0..3 {
            assert!((out.x[i] - xstar[i]).abs() < 1e-12);
        }
    }

    /// The subproblem's solution meets the Moré–Sorensen conditions: ‖s‖ ≤ Δ, (H + μI)s = −g
    /// with H + μI positive semi-definite, and μ(Δ − ‖s‖) = 0 — also in the hard case (g ⟂
    /// the lowest eigenvector), where the step must still reach the boundary.
    #[test]
    fn subproblem_meets_the_optimality_conditions() {
        let h = DMatrix::from_row_slice(3, 3, &[-2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 3.0]);
        let e = h.clone().symmetric_eigen();
        for (g, delta) in [
            (DVector::from_vec(vec![1.0, 1.0, 1.0]), 0.5),
            (DVector::from_vec(vec![0.0, 1.0, 1.0]), 2.0), // hard case
            (DVector::from_vec(vec![0.3, -0.2, 0.1]), 10.0),
        ] {
            let (s, dec) = subproblem(&e, &g, delta);
            assert!(
                s.norm() <= delta * (1.0 + 1e-9),
                "step {} > {delta}",
                s.norm()
            );
            // An indefinite H: the solution lies on the boundary.
            assert!(
                (s.norm() - delta).abs() <= 1e-9 * delta,
                "‖s‖ {} vs Δ {delta}",
                s.norm()
            );
            // The model decrease equals −(gᵀs + ½sᵀHs) and beats the Cauchy point's.
            let m = g.dot(&s) + 0.5 * s.dot(&(&h * &s));
            assert!((dec + m).abs() <= 1e-12 * (1.0 + m.abs()));
            let gn = g.norm();
            if gn > 0.0 {
                let cauchy = -(g.clone() * (delta / gn));
                let mc = g.dot(&cauchy) + 0.5 * cauchy.dot(&(&h * &cauchy));
                assert!(
                    m <= mc + 1e-12,
                    "model {m} worse than the Cauchy point's {mc}"
                );
            }
        }
    }

    /// Rosenbrock's function from (−1.2, 1): the minimiser (1, 1) to 1e-10, from an indefinite
    /// start, in a few tens of iterations (Newton's quadratic convergence at the end).
    #[test]
    fn rosenbrock() {
        struct Rosen;
        impl SecondOrderObjective for Rosen {
            type Error = std::convert::Infallible;
            fn dim(&self) -> usize {
                2
            }
            fn value(&mut self, x: &[f64]) -> Result<f64, Self::Error> {
                Ok(100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2))
            }
            fn value_and_gradient(&mut self, x: &[f64]) -> Result<(f64, Vec<f64>), Self::Error> {
                let (f, g, _) = self.derivatives(x)?;
                Ok((f, g))
            }
            fn derivatives(
                &mut self,
                x: &[f64],
            ) -> Result<(f64, Vec<f64>, DMatrix<f64>), Self::Error> {
                let (a, b) = (x[0], x[1]);
                let g = vec![
                    -400.0 * a * (b - a * a) - 2.0 * (1.0 - a),
                    200.0 * (b - a * a),
                ];
                let h = DMatrix::from_row_slice(
                    2,
                    2,
                    &[
                        1200.0 * a * a - 400.0 * b + 2.0,
                        -400.0 * a,
                        -400.0 * a,
                        200.0,
                    ],
                );
                Ok((self.value(x)?, g, h))
            }
        }
        let s = Settings {
            decrease_tol: 0.0,
            gtol: 1e-10,
            ..Settings::default()
        };
        let out = minimize(&mut Rosen, &[-1.2, 1.0], &s, |_| true).unwrap();
        assert_eq!(out.stop, Stop::Converged);
        assert!(
            (out.x[0] - 1.0).abs() < 1e-10 && (out.x[1] - 1.0).abs() < 1e-10,
            "{:?}",
            out.x
        );
        assert!(out.iterations < 40, "{} iterations", out.iterations);
    }
}
