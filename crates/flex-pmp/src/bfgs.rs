//! Quasi-Newton minimisation with a line search and restart (thesis fig. 3.1, §3.2.3).
//!
//! Hand-written rather than taken from argmin because (a) argmin 0.11's math backends stop at
//! nalgebra 0.34 (we use 0.35) and (b) its line searches abort the whole run when a cost
//! evaluation fails, whereas here a trial point whose simulation fails must simply be rejected
//! (the step is shortened), and a failed line search must restart BFGS along −∇J before the
//! method gives up, as the thesis prescribes. The line search is the strong-Wolfe bracketing
//! and zoom of Nocedal & Wright (2006), Algorithms 3.5–3.6; the BFGS inverse update and the
//! L-BFGS two-loop recursion are their eq. (6.17) and Algorithm 7.4. The tests check them on
//! quadratics (closed-form minimiser, finite termination) and the Rosenbrock function.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};
use std::collections::VecDeque;

/// An objective for [`minimize`]. Evaluations may fail (a simulation that cannot be carried
/// out); the optimiser then treats the trial point as rejected.
pub trait Objective {
    /// Why an evaluation failed.
    type Error: std::error::Error + 'static;
    /// The number of unknowns.
    fn dim(&self) -> usize;
    /// J(x).
    fn value(&mut self, x: &[f64]) -> Result<f64, Self::Error>;
    /// J(x) and ∇J(x) into `grad`.
    fn value_and_gradient(&mut self, x: &[f64], grad: &mut [f64]) -> Result<f64, Self::Error>;
    /// A part of ∇²J known in closed form, for preconditioning (see [`KnownCurvature`]); `None`
    /// (the default): plain BFGS from a scaled identity.
    fn known_curvature(&self) -> Option<KnownCurvature> {
        None
    }
}

/// A positive semi-definite part C = Eᵀ W E of the Hessian known in closed form, of low rank r
/// (E: r × n, W: r × r symmetric positive definite) — for the trajectory problem, the final
/// joint angles and rates, which are linear in the knot values.
///
/// Why: the first BFGS update scales the identity by yᵀs/yᵀy, the curvature along the first
/// step, which C's few stiff directions dominate; every other direction then starts with a
/// curvature estimate many orders of magnitude too large (on the testbed, ~40 against ~3e-4 for
/// the strain directions), and BFGS spends hundreds of iterations correcting it. Starting instead
/// from (C + μI)⁻¹, with μ the curvature left after removing C along the first step, removes
/// that disparity (measured: the preconditioned Hessian's spread falls from ~4e6 to ~500 plus
/// two outliers that BFGS learns in a couple of updates).
#[derive(Debug, Clone, PartialEq)]
pub struct KnownCurvature {
    /// The r rows of E, each of length n.
    pub rows: Vec<Vec<f64>>,
    /// W, r × r, row-major.
    pub weight: Vec<f64>,
}

/// (C + μI)⁻¹ by the Woodbury identity, (1/μ)(I − Eᵀ(μW⁻¹ + EEᵀ)⁻¹E): O(n·r) per product.
struct Preconditioner {
    rows: Vec<Vec<f64>>,
    weight: DMatrix<f64>,
    w_inv: DMatrix<f64>,
    mu: f64,
    /// Cholesky factor of μW⁻¹ + EEᵀ.
    factor: Option<Cholesky<f64, Dyn>>,
}

impl Preconditioner {
    /// None if W is not symmetric positive definite or E's rows have the wrong length.
    fn new(known: KnownCurvature, n: usize) -> Option<Self> {
        let r = known.rows.len();
        if r == 0 || known.weight.len() != r * r || known.rows.iter().any(|e| e.len() != n) {
            return None;
        }
        let weight = DMatrix::from_row_slice(r, r, &known.weight);
        let w_inv = weight.clone().cholesky()?.inverse();
        // A start for μ far below C's eigenvalues (≤ its trace), so that the first step avoids
        // C's stiff directions; the first curvature pair then sets it (`set_mu`).
        let trace: f64 = (0..r)
            .map(|i| {
                (0..r)
                    .map(|j| weight[(i, j)] * dot(&known.rows[i], &known.rows[j]))
                    .sum::<f64>()
            })
            .sum::<f64>()
            .abs();
        let mut p = Preconditioner {
            rows: known.rows,
            weight,
            w_inv,
            mu: 1e-6 * trace.max(1e-300),
            factor: None,
        };
        if p.set_mu(p.mu) {
            Some(p)
        } else {
            None
        }
    }

    fn set_mu(&mut self, mu: f64) -> bool {
        let r = self.rows.len();
        let mut m = &self.w_inv * mu;
        for i in 0..r {
            for j in 0..r {
                m[(i, j)] += dot(&self.rows[i], &self.rows[j]);
            }
        }
        match m.cholesky() {
            Some(f) if mu.is_finite() && mu > 0.0 => {
                self.mu = mu;
                self.factor = Some(f);
                true
            }
            _ => false,
        }
    }

    /// sᵀ C s.
    fn curvature(&self, s: &[f64]) -> f64 {
        let es = DVector::from_iterator(self.rows.len(), self.rows.iter().map(|e| dot(e, s)));
        es.dot(&(&self.weight * &es))
    }

    /// out = (C + μI)⁻¹ g.
    fn apply(&self, g: &[f64], out: &mut [f64]) {
        let r = self.rows.len();
        let mut eg = DVector::from_iterator(r, self.rows.iter().map(|e| dot(e, g)));
        if let Some(f) = &self.factor {
            f.solve_mut(&mut eg);
        }
        for (i, o) in out.iter_mut().enumerate() {
            let mut v = g[i];
            for k in 0..r {
                v -= self.rows[k][i] * eg[k];
            }
            *o = v / self.mu;
        }
    }

    /// h = (C + μI)⁻¹ as a dense row-major n × n matrix.
    fn dense(&self, h: &mut [f64], n: usize) {
        let mut col = vec![0.0; n];
        let mut e = vec![0.0; n];
        for j in 0..n {
            e[j] = 1.0;
            self.apply(&e, &mut col);
            e[j] = 0.0;
            for i in 0..n {
                h[i * n + j] = col[i];
            }
        }
    }

    /// μ from a curvature pair: what yᵀs/sᵀs leaves after C's share, if that is positive, but
    /// at least 1e-6·yᵀs/sᵀs — when s lies almost in C's range the difference is dominated by
    /// round-off, and a μ near zero would make the next step in C's null space huge.
    fn fit(&mut self, s: &[f64], y: &[f64]) {
        let ss = dot(s, s);
        let total = dot(y, s) / ss;
        let mu = (total - self.curvature(s) / ss).max(1e-6 * total);
        if mu.is_finite() && mu > 0.0 {
            self.set_mu(mu);
        }
    }
}

/// Settings of [`minimize`].
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Iteration limit (MAXITERS).
    pub max_iters: usize,
    /// Stop when the last `tol_window` iterations together lowered J by less than
    /// `tol_window·tol·|J|` (mean relative decrease per iteration below `tol`). A window rather
    /// than one iteration, because on these problems BFGS often makes a few small steps before
    /// a large one (leaving a saddle, turning a corner of the path).
    pub tol: f64,
    /// Iterations over which [`Settings::tol`] measures the decrease (default [`TOL_WINDOW`]).
    pub tol_window: usize,
    /// Stop when ‖∇J‖ ≤ `gtol·‖∇J(x₀)‖` (relative gradient reduction).
    pub gtol: f64,
    /// Stop when the quasi-Newton step's predicted decrease ½ gᵀHg (H the current inverse-
    /// Hessian approximation, once it is more than the start's scaled identity or
    /// preconditioner) falls below `decrease_tol·|J|`: the Newton-decrement test of
    /// [`crate::trust_region`] with BFGS's curvature; 0: off.
    pub decrease_tol: f64,
    /// `None`: dense BFGS; `Some(k)`: L-BFGS keeping k correction pairs.
    pub memory: Option<usize>,
    /// Size (max-norm, units of x) of the first step and of the step after a restart.
    pub initial_step: f64,
    /// Start from the objective's [`Objective::known_curvature`], if it has one, rather than
    /// from a scaled identity.
    pub precondition: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            max_iters: 300,
            tol: 1e-6,
            tol_window: TOL_WINDOW,
            gtol: 1e-6,
            decrease_tol: 0.0,
            memory: None,
            initial_step: 0.1,
            precondition: true,
        }
    }
}

/// Why [`minimize`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Stop {
    /// The relative decrease of J fell below `tol`.
    FunctionTolerance,
    /// The gradient norm fell below `gtol` relative to its start.
    GradientTolerance,
    /// The predicted decrease ½ gᵀHg fell below `decrease_tol` relative to J.
    DecreaseTolerance,
    /// `max_iters` iterations were done.
    MaxIterations,
    /// A line search failed right after a restart along −∇J.
    LineSearchFailed,
    /// The callback asked to stop.
    Interrupted,
}

impl Stop {
    /// Whether the stop is a convergence test being met.
    pub fn converged(self) -> bool {
        matches!(
            self,
            Stop::FunctionTolerance | Stop::GradientTolerance | Stop::DecreaseTolerance
        )
    }
}

/// What the callback sees after each iteration.
#[derive(Debug, Clone, Copy)]
pub struct Report<'a> {
    pub iteration: usize,
    pub evaluations: usize,
    pub value: f64,
    pub gradient_norm: f64,
    pub x: &'a [f64],
    pub restarted: bool,
}

/// The outcome of [`minimize`].
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The final dense inverse-Hessian approximation (row-major n × n); `None` for L-BFGS.
    pub inverse_hessian: Option<Vec<f64>>,
    pub x: Vec<f64>,
    pub value: f64,
    pub gradient: Vec<f64>,
    pub iterations: usize,
    pub evaluations: usize,
    pub stop: Stop,
}

/// aᵀb with eight partial sums: a single running sum is a dependency chain the compiler may not
/// reorder (floating-point addition is not associative), which leaves the dense BFGS's
/// O(n²) products (n up to ~1000) one scalar add at a time; eight independent ones vectorise.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    acc.iter().sum::<f64>() + tail
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

fn max_abs(a: &[f64]) -> f64 {
    a.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// The inverse-Hessian approximation: dense or limited-memory, started from a scaled identity
/// or from a [`Preconditioner`].
struct InverseHessian {
    kind: Kind,
    pre: Option<Preconditioner>,
    /// −H g for the gradient passed to the last [`InverseHessian::update`], formed there from
    /// the same pass over H (dense only); taken by the next [`InverseHessian::direction`] for
    /// that gradient, dropped by any other change of H.
    next_direction: Option<(Vec<f64>, Vec<f64>)>,
    /// No update since the last reset: H is the start matrix.
    fresh: bool,
}

enum Kind {
    Dense {
        h: Vec<f64>,
        n: usize,
    },
    Limited {
        pairs: VecDeque<(Vec<f64>, Vec<f64>, f64)>,
        memory: usize,
    },
}

impl InverseHessian {
    fn new(n: usize, memory: Option<usize>, pre: Option<Preconditioner>) -> Self {
        let kind = match memory {
            None => Kind::Dense {
                h: vec![0.0; n * n],
                n,
            },
            Some(k) => Kind::Limited {
                pairs: VecDeque::new(),
                memory: k.max(1),
            },
        };
        let mut ih = InverseHessian {
            kind,
            pre,
            next_direction: None,
            fresh: true,
        };
        ih.reset();
        ih
    }

    /// Back to the start matrix: the identity, or (C + μI)⁻¹ with the current μ.
    fn reset(&mut self) {
        self.next_direction = None;
        match &mut self.kind {
            Kind::Dense { h, n } => match &self.pre {
                Some(p) => p.dense(h, *n),
                None => {
                    h.fill(0.0);
                    for i in 0..*n {
                        h[i * *n + i] = 1.0;
                    }
                }
            },
            Kind::Limited { pairs, .. } => pairs.clear(),
        }
        self.fresh = true;
    }

    /// Starts dense BFGS from `h` (already scaled: the first update does no rescaling).
    fn start_from(&mut self, h: Vec<f64>) {
        self.next_direction = None;
        if let Kind::Dense { h: hd, .. } = &mut self.kind {
            *hd = h;
            self.fresh = false;
        }
    }

    fn is_fresh(&self) -> bool {
        self.fresh
    }

    /// d = −H g.
    fn direction(&mut self, g: &[f64], d: &mut [f64]) {
        if let Some((for_g, dir)) = self.next_direction.take() {
            if for_g == g {
                d.copy_from_slice(&dir);
                return;
            }
        }
        match &self.kind {
            Kind::Dense { h, n } => {
                for i in 0..*n {
                    d[i] = -dot(&h[i * n..(i + 1) * n], g);
                }
            }
            Kind::Limited { pairs, .. } => {
                let mut q: Vec<f64> = g.to_vec();
                let mut alpha = Vec::with_capacity(pairs.len());
                for (s, y, rho) in pairs.iter().rev() {
                    let a = rho * dot(s, &q);
                    for (qi, yi) in q.iter_mut().zip(y) {
                        *qi -= a * yi;
                    }
                    alpha.push(a);
                }
                match (&self.pre, pairs.back()) {
                    (Some(p), _) => {
                        let mut r = vec![0.0; q.len()];
                        p.apply(&q, &mut r);
                        q = r;
                    }
                    (None, Some((s, y, _))) => {
                        let gamma = dot(s, y) / dot(y, y);
                        q.iter_mut().for_each(|v| *v *= gamma);
                    }
                    (None, None) => {}
                }
                for ((s, y, rho), a) in pairs.iter().zip(alpha.iter().rev()) {
                    let b = rho * dot(y, &q);
                    for (qi, si) in q.iter_mut().zip(s) {
                        *qi += (a - b) * si;
                    }
                }
                for (di, qi) in d.iter_mut().zip(&q) {
                    *di = -qi;
                }
            }
        }
    }

    /// The BFGS update with step s and gradient change y (skipped unless yᵀs > 0, which keeps
    /// H positive definite).
    /// The BFGS update with the pair (s, y); `g_next` is the gradient the next direction will be
    /// asked for (dense BFGS forms −H⁺g_next in the same pass over H as H y).
    fn update(&mut self, s: &[f64], y: &[f64], g_next: &[f64]) {
        self.next_direction = None;
        let ys = dot(y, s);
        if ys.is_nan() || ys <= 1e-300 * norm(s) * norm(y) {
            return;
        }
        let rho = 1.0 / ys;
        let fresh = std::mem::replace(&mut self.fresh, false);
        match &mut self.kind {
            Kind::Dense { h, n } => {
                let n = *n;
                if fresh {
                    match &mut self.pre {
                        // Fit μ to the curvature seen along the first step, then restart
                        // from (C + μI)⁻¹.
                        Some(p) => {
                            p.fit(s, y);
                            p.dense(h, n);
                        }
                        // Scale the identity before the first update (N&W eq. 6.20) so that
                        // the next step has the right length.
                        None => {
                            let gamma = ys / dot(y, y);
                            h.iter_mut().for_each(|v| *v *= gamma);
                        }
                    }
                }
                // H⁺ = (I − ρ s yᵀ) H (I − ρ y sᵀ) + ρ s sᵀ, expanded with hy = H y: row i gains
                // (c sᵢ − ρ hyᵢ) sᵀ − ρ sᵢ hyᵀ, two fused multiply-adds per entry. The next
                // direction −H⁺g follows from hg = H g of the same pass: H⁺g = hg + (c sᵀg) s −
                // ρ (sᵀg) hy − ρ (hyᵀg) s, so H is read twice per iteration, not three times (it
                // is 8 MB at 500 knots on two joints: the traffic is the cost).
                let (mut hy, mut hg) = (vec![0.0; n], vec![0.0; n]);
                for i in 0..n {
                    let row = &h[i * n..(i + 1) * n];
                    hy[i] = dot(row, y);
                    hg[i] = dot(row, g_next);
                }
                let yhy = dot(y, &hy);
                let c = rho * rho * yhy + rho;
                for i in 0..n {
                    let (a, b) = (c * s[i] - rho * hy[i], -rho * s[i]);
                    for ((hij, sj), hyj) in h[i * n..(i + 1) * n].iter_mut().zip(s).zip(&hy) {
                        *hij += a * sj + b * hyj;
                    }
                }
                let (sg, hyg) = (dot(s, g_next), dot(&hy, g_next));
                let dir: Vec<f64> = (0..n)
                    .map(|i| -(hg[i] + (c * sg - rho * hyg) * s[i] - rho * sg * hy[i]))
                    .collect();
                self.next_direction = Some((g_next.to_vec(), dir));
            }
            Kind::Limited { pairs, memory } => {
                // μ follows the newest pair, as the identity's scale does in plain L-BFGS.
                if let Some(p) = &mut self.pre {
                    p.fit(s, y);
                }
                if pairs.len() == *memory {
                    pairs.pop_front();
                }
                pairs.push_back((s.to_vec(), y.to_vec(), rho));
            }
        }
    }
}

/// Default iterations over which the decrease of J is measured for [`Settings::tol`].
pub const TOL_WINDOW: usize = 10;

/// Strong-Wolfe constants: sufficient decrease c₁ and curvature c₂ (the usual quasi-Newton
/// values, N&W §3.1).
const C1: f64 = 1e-4;
const C2: f64 = 0.9;
/// Trial points per line search before it is declared failed.
const MAX_TRIALS: usize = 25;

struct Trial {
    alpha: f64,
    value: f64,
    slope: f64,
}

/// Evaluates φ(α) = J(x + α d) and, if it passes the sufficient-decrease test, φ'(α).
struct Line<'a, O: Objective> {
    obj: &'a mut O,
    x: &'a [f64],
    d: &'a [f64],
    f0: f64,
    slope0: f64,
    xt: Vec<f64>,
    gt: Vec<f64>,
    evaluations: usize,
}

impl<O: Objective> Line<'_, O> {
    fn point(&mut self, alpha: f64) {
        for i in 0..self.x.len() {
            self.xt[i] = self.x[i] + alpha * self.d[i];
        }
    }

    /// φ(α), +∞ when the evaluation fails (a rejected trial point).
    fn value(&mut self, alpha: f64) -> f64 {
        self.point(alpha);
        self.evaluations += 1;
        match self.obj.value(&self.xt) {
            Ok(v) if v.is_finite() => v,
            _ => f64::INFINITY,
        }
    }

    fn slope(&mut self, alpha: f64) -> Option<(f64, f64)> {
        self.point(alpha);
        self.evaluations += 1;
        match self.obj.value_and_gradient(&self.xt, &mut self.gt) {
            Ok(v) if v.is_finite() && self.gt.iter().all(|g| g.is_finite()) => {
                Some((v, dot(&self.gt, self.d)))
            }
            _ => None,
        }
    }

    /// φ and φ' at α, and whether the strong curvature condition |φ'(α)| ≤ −c₂ φ'(0) holds;
    /// None if the gradient evaluation fails.
    fn curvature_trial(&mut self, alpha: f64) -> Option<(Trial, bool)> {
        let (value, slope) = self.slope(alpha)?;
        let wolfe = slope.abs() <= -C2 * self.slope0;
        Some((
            Trial {
                alpha,
                value,
                slope,
            },
            wolfe,
        ))
    }

    fn armijo(&self, alpha: f64, v: f64) -> bool {
        v <= self.f0 + C1 * alpha * self.slope0
    }

    /// N&W Algorithm 3.5: a step satisfying the strong Wolfe conditions, or None.
    fn search(&mut self, alpha0: f64) -> Option<Trial> {
        let mut lo = Trial {
            alpha: 0.0,
            value: self.f0,
            slope: self.slope0,
        };
        let mut alpha = alpha0;
        for i in 0..MAX_TRIALS {
            let v = self.value(alpha);
            if !v.is_finite() {
                // Rejected: the step went where the dynamics cannot be simulated; come back.
                alpha = lo.alpha + 0.2 * (alpha - lo.alpha);
                continue;
            }
            if !self.armijo(alpha, v) || (i > 0 && v >= lo.value) {
                return self.zoom(lo, alpha, v, MAX_TRIALS - i);
            }
            let (here, wolfe) = self.curvature_trial(alpha)?;
            if wolfe {
                return Some(here);
            }
            let s = here.slope;
            if s >= 0.0 {
                return self.zoom_ordered(here, lo, MAX_TRIALS - i);
            }
            lo = here;
            alpha *= 2.0;
        }
        None
    }

    /// Zoom between `lo` (Armijo holds) and a point `hi_alpha` where it fails.
    fn zoom(&mut self, lo: Trial, hi_alpha: f64, hi_value: f64, budget: usize) -> Option<Trial> {
        let hi = Trial {
            alpha: hi_alpha,
            value: hi_value,
            slope: f64::NAN,
        };
        self.zoom_ordered(lo, hi, budget)
    }

    /// N&W Algorithm 3.6 with a safeguarded quadratic interpolation step.
    fn zoom_ordered(&mut self, mut lo: Trial, mut hi: Trial, budget: usize) -> Option<Trial> {
        for _ in 0..budget {
            let (a, b) = (lo.alpha, hi.alpha);
            // Minimiser of the quadratic through (a, φ_lo, φ'_lo) and (b, φ_hi), kept inside
            // the middle 80 % of the bracket; bisection when it cannot be formed.
            let width = b - a;
            let mut alpha = 0.5 * (a + b);
            if hi.value.is_finite() {
                let denom = 2.0 * (hi.value - lo.value - lo.slope * width);
                if denom > 0.0 {
                    let step = -lo.slope * width * width / denom;
                    alpha = a + step;
                }
            }
            let (l, r) = (a + 0.1 * width, b - 0.1 * width);
            let (l, r) = if l <= r { (l, r) } else { (r, l) };
            alpha = alpha.clamp(l, r);
            let v = self.value(alpha);
            if !v.is_finite() || !self.armijo(alpha, v) || v >= lo.value {
                hi = Trial {
                    alpha,
                    value: v,
                    slope: f64::NAN,
                };
                continue;
            }
            let (here, wolfe) = self.curvature_trial(alpha)?;
            if wolfe {
                return Some(here);
            }
            let s = here.slope;
            if s * (hi.alpha - lo.alpha) >= 0.0 {
                hi = std::mem::replace(&mut lo, here);
            } else {
                lo = here;
            }
        }
        // The bracket is exhausted: accept the best point with sufficient decrease, if any.
        if lo.alpha > 0.0 {
            Some(lo)
        } else {
            None
        }
    }
}

/// Why [`minimize`] could not run: a bad argument, or an evaluation it cannot do without (a
/// failed trial point is only rejected). `E`: the objective's error.
#[derive(Debug, thiserror::Error)]
pub enum BfgsError<E: std::error::Error + 'static> {
    #[error("initial point has {got} entries, expected {expected}")]
    Dimension { got: usize, expected: usize },
    #[error("the initial inverse Hessian must be {n} × {n} and finite")]
    InitialHessian { n: usize },
    #[error("the initial point cannot be evaluated: {0}")]
    Initial(#[source] E),
    #[error("the initial point gives a non-finite cost or gradient")]
    NonFiniteStart,
    #[error("re-evaluating an accepted point failed: {0}")]
    Reevaluation(#[source] E),
}

/// Minimises `obj` from `x0` by BFGS (or L-BFGS) with a strong-Wolfe line search, restarting
/// along −∇J when a line search fails and stopping when a restart's line search fails too.
/// `callback` runs after every iteration; returning `false` stops the run.
pub fn minimize<O: Objective>(
    obj: &mut O,
    x0: &[f64],
    settings: &Settings,
    callback: impl FnMut(&Report) -> bool,
) -> Result<Outcome, BfgsError<O::Error>> {
    minimize_from(obj, x0, None, settings, callback)
}

/// [`minimize`] with dense BFGS started from the inverse-Hessian approximation `h0` (row-major
/// n × n, symmetric positive definite; e.g. a coarser level's, transferred) instead of the
/// scaled identity or the preconditioner; a restart still goes back to those. Ignored for
/// L-BFGS.
pub fn minimize_from<O: Objective>(
    obj: &mut O,
    x0: &[f64],
    h0: Option<Vec<f64>>,
    settings: &Settings,
    mut callback: impl FnMut(&Report) -> bool,
) -> Result<Outcome, BfgsError<O::Error>> {
    let n = obj.dim();
    if x0.len() != n {
        return Err(BfgsError::Dimension {
            got: x0.len(),
            expected: n,
        });
    }
    let mut x = x0.to_vec();
    let mut g = vec![0.0; n];
    let mut f = obj
        .value_and_gradient(&x, &mut g)
        .map_err(BfgsError::Initial)?;
    if !f.is_finite() || g.iter().any(|v| !v.is_finite()) {
        return Err(BfgsError::NonFiniteStart);
    }
    let mut evaluations = 1;
    let h0_given = h0.is_some();
    let g0 = norm(&g).max(1e-300);
    let pre = if settings.precondition {
        obj.known_curvature()
            .and_then(|k| Preconditioner::new(k, n))
    } else {
        None
    };
    let mut hinv = InverseHessian::new(n, settings.memory, pre);
    if let Some(h) = h0 {
        if h.len() != n * n || h.iter().any(|v| !v.is_finite()) {
            return Err(BfgsError::InitialHessian { n });
        }
        hinv.start_from(h);
    }
    // A given start matrix is curvature already (a coarser level's exact or updated one).
    let mut curvature_known = h0_given;
    let mut d = vec![0.0; n];
    let mut iterations = 0;
    let mut restarted = false;
    let tol_window = settings.tol_window.max(1);
    let mut history: VecDeque<f64> = VecDeque::with_capacity(tol_window + 1);
    history.push_back(f);
    let stop = loop {
        if norm(&g) <= settings.gtol * g0 {
            break Stop::GradientTolerance;
        }
        if iterations >= settings.max_iters {
            break Stop::MaxIterations;
        }
        hinv.direction(&g, &mut d);
        let mut slope = dot(&g, &d);
        if slope.is_nan() || slope >= 0.0 {
            hinv.reset();
            curvature_known = false;
            hinv.direction(&g, &mut d);
            slope = dot(&g, &d);
        }
        curvature_known |= !hinv.is_fresh();
        if settings.decrease_tol > 0.0
            && curvature_known
            && -0.5 * slope <= settings.decrease_tol * f.abs()
        {
            break Stop::DecreaseTolerance;
        }
        let alpha0 = if hinv.is_fresh() {
            settings.initial_step / max_abs(&d).max(1e-300)
        } else {
            1.0
        };
        let mut line = Line {
            obj: &mut *obj,
            x: &x,
            d: &d,
            f0: f,
            slope0: slope,
            xt: vec![0.0; n],
            gt: vec![0.0; n],
            evaluations: 0,
        };
        let trial = line.search(alpha0);
        evaluations += line.evaluations;
        let (xt, gt) = (line.xt, line.gt);
        let Some(trial) = trial else {
            if hinv.is_fresh() {
                break Stop::LineSearchFailed;
            }
            hinv.reset();
            restarted = true;
            continue;
        };
        // The accepted point's gradient is in gt only if it was the last evaluated; recompute
        // otherwise (zoom may have moved on to other trial points).
        let mut s = vec![0.0; n];
        for i in 0..n {
            s[i] = trial.alpha * d[i];
        }
        let mut x_new = x.clone();
        for i in 0..n {
            x_new[i] += s[i];
        }
        let mut g_new = gt;
        if xt != x_new {
            g_new = vec![0.0; n];
            obj.value_and_gradient(&x_new, &mut g_new)
                .map_err(BfgsError::Reevaluation)?;
            evaluations += 1;
        }
        let y: Vec<f64> = g_new.iter().zip(&g).map(|(a, b)| a - b).collect();
        hinv.update(&s, &y, &g_new);
        x = x_new;
        g = g_new;
        f = trial.value;
        iterations += 1;
        let report = Report {
            iteration: iterations,
            evaluations,
            value: f,
            gradient_norm: norm(&g),
            x: &x,
            restarted,
        };
        restarted = false;
        if !callback(&report) {
            break Stop::Interrupted;
        }
        history.push_back(f);
        if history.len() > tol_window + 1 {
            history.pop_front();
        }
        let window = history.len() - 1;
        let decrease = history.front().copied().unwrap_or(f) - f;
        if (window == tol_window || decrease.is_nan() || decrease <= 0.0)
            && decrease <= window as f64 * settings.tol * f.abs()
        {
            break Stop::FunctionTolerance;
        }
    };
    let inverse_hessian = match hinv.kind {
        Kind::Dense { h, .. } => Some(h),
        Kind::Limited { .. } => None,
    };
    Ok(Outcome {
        inverse_hessian,
        x,
        value: f,
        gradient: g,
        iterations,
        evaluations,
        stop,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The test objectives' one failure: a point outside the region where they are defined.
    #[derive(Debug, thiserror::Error)]
    #[error("outside the simulable region")]
    struct Outside;

    /// J = ½ xᵀ A x − bᵀ x with a known SPD A.
    struct Quadratic {
        a: Vec<f64>,
        b: Vec<f64>,
        n: usize,
    }

    impl Objective for Quadratic {
        type Error = Outside;
        fn dim(&self) -> usize {
            self.n
        }
        fn value(&mut self, x: &[f64]) -> Result<f64, Outside> {
            let mut g = vec![0.0; self.n];
            self.value_and_gradient(x, &mut g)
        }
        fn value_and_gradient(&mut self, x: &[f64], g: &mut [f64]) -> Result<f64, Outside> {
            let n = self.n;
            let mut f = 0.0;
            for i in 0..n {
                let ax: f64 = (0..n).map(|j| self.a[i * n + j] * x[j]).sum();
                g[i] = ax - self.b[i];
                f += 0.5 * x[i] * ax - self.b[i] * x[i];
            }
            Ok(f)
        }
    }

    fn quadratic(n: usize) -> Quadratic {
        // A = tridiag(−1, 2 + i/n, −1): SPD, condition number ~ n².
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            a[i * n + i] = 2.0 + i as f64 / n as f64;
            if i + 1 < n {
                a[i * n + i + 1] = -1.0;
                a[(i + 1) * n + i] = -1.0;
            }
        }
        let b = (0..n).map(|i| (i as f64 * 0.7).sin()).collect();
        Quadratic { a, b, n }
    }

    fn solve_dense(q: &Quadratic) -> Vec<f64> {
        let a = nalgebra::DMatrix::from_row_slice(q.n, q.n, &q.a);
        let b = nalgebra::DVector::from_column_slice(&q.b);
        a.lu().solve(&b).unwrap().as_slice().to_vec()
    }

    #[test]
    fn bfgs_finds_the_minimiser_of_a_quadratic() {
        for memory in [None, Some(8)] {
            let mut q = quadratic(30);
            let exact = solve_dense(&q);
            let settings = Settings {
                max_iters: 500,
                tol: 0.0,
                // Far enough above the round-off floor of J's line searches (|g|² ~ ε|J|).
                gtol: 1e-7,
                decrease_tol: 0.0,
                memory,
                initial_step: 1.0,
                precondition: true,
                tol_window: TOL_WINDOW,
            };
            let out = minimize(&mut q, &vec![0.0; 30], &settings, |_| true).unwrap();
            // With tol = 0 the run may also end when J stops decreasing at round-off.
            assert!(
                out.stop.converged(),
                "{memory:?}: {:?} after {} iterations, |g| {:e}",
                out.stop,
                out.iterations,
                norm(&out.gradient)
            );
            let err = out
                .x
                .iter()
                .zip(&exact)
                .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
            // ‖x − x*‖ ≤ ‖A⁻¹‖·‖g‖ ≤ (1/λ_min ≈ 1e2)·1e-7·‖g₀‖ ≈ 4e-5.
            assert!(err <= 4e-5, "{memory:?}: max error {err:.2e}");
        }
    }

    #[test]
    fn starting_from_the_exact_inverse_hessian_takes_one_newton_step() {
        let mut q = quadratic(12);
        let exact = solve_dense(&q);
        let a = nalgebra::DMatrix::from_row_slice(12, 12, &q.a);
        let h0 = a.try_inverse().unwrap();
        let h0: Vec<f64> = (0..12)
            .flat_map(|i| (0..12).map(move |j| (i, j)))
            .map(|(i, j)| h0[(i, j)])
            .collect();
        let settings = Settings {
            max_iters: 5,
            tol: 0.0,
            gtol: 1e-10,
            decrease_tol: 0.0,
            memory: None,
            initial_step: 1.0,
            precondition: true,
            tol_window: TOL_WINDOW,
        };
        let out = minimize_from(&mut q, &[0.0; 12], Some(h0), &settings, |_| true).unwrap();
        // The first step is the Newton step x* − x₀ with α = 1, which Wolfe accepts at once.
        assert_eq!(out.iterations, 1, "{:?}", out.stop);
        let err = out
            .x
            .iter()
            .zip(&exact)
            .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(err <= 1e-12, "error {err:e}");
        assert!(out.inverse_hessian.is_some());
        // A wrong shape is an error, not a panic.
        assert!(
            minimize_from(&mut q, &[0.0; 12], Some(vec![1.0; 5]), &settings, |_| true).is_err()
        );
    }

    #[test]
    fn dense_bfgs_terminates_early_on_a_small_quadratic() {
        // With (nearly) exact line searches BFGS needs at most n iterations on a quadratic;
        // with Wolfe steps a few more.
        let mut q = quadratic(6);
        let settings = Settings {
            max_iters: 100,
            tol: 0.0,
            gtol: 1e-12,
            decrease_tol: 0.0,
            memory: None,
            initial_step: 1.0,
            precondition: true,
            tol_window: TOL_WINDOW,
        };
        let out = minimize(&mut q, &[0.0; 6], &settings, |_| true).unwrap();
        assert!(out.iterations <= 15, "{} iterations", out.iterations);
    }

    /// J = ½ xᵀ (EᵀWE + D) x − bᵀx: a stiff rank-2 part known in closed form on top of a
    /// spread diagonal, like the final-state penalty over the strain in the trajectory problem.
    struct StiffLowRank {
        q: Quadratic,
        known: KnownCurvature,
        report_known: bool,
    }

    impl Objective for StiffLowRank {
        type Error = Outside;
        fn dim(&self) -> usize {
            self.q.n
        }
        fn value(&mut self, x: &[f64]) -> Result<f64, Outside> {
            self.q.value(x)
        }
        fn value_and_gradient(&mut self, x: &[f64], g: &mut [f64]) -> Result<f64, Outside> {
            self.q.value_and_gradient(x, g)
        }
        fn known_curvature(&self) -> Option<KnownCurvature> {
            self.report_known.then(|| self.known.clone())
        }
    }

    fn stiff_low_rank(n: usize, report_known: bool) -> StiffLowRank {
        let rows: Vec<Vec<f64>> = vec![
            (0..n).map(|i| (n - i) as f64 / n as f64).collect(),
            vec![1.0; n],
        ];
        let weight = vec![4.0, 0.3, 0.3, 0.5];
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                for k in 0..2 {
                    for l in 0..2 {
                        a[i * n + j] += rows[k][i] * weight[k * 2 + l] * rows[l][j];
                    }
                }
            }
            // Curvatures 1e-2 … 1e-4 off the known part, whose own reach ~1e2.
            a[i * n + i] += 1e-2 * (1e-2_f64).powf(i as f64 / (n - 1) as f64);
        }
        let b = (0..n).map(|i| 1e-3 * (i as f64 * 0.7).sin()).collect();
        StiffLowRank {
            q: Quadratic { a, b, n },
            known: KnownCurvature { rows, weight },
            report_known,
        }
    }

    #[test]
    fn preconditioner_applies_the_inverse_of_c_plus_mu() {
        let n = 12;
        let obj = stiff_low_rank(n, true);
        let mut p = Preconditioner::new(obj.known.clone(), n).unwrap();
        assert!(p.set_mu(2.5e-4));
        let e = DMatrix::from_fn(2, n, |k, i| obj.known.rows[k][i]);
        let w = DMatrix::from_row_slice(2, 2, &obj.known.weight);
        let c = e.transpose() * w * e + DMatrix::identity(n, n) * 2.5e-4;
        let g: Vec<f64> = (0..n).map(|i| (i as f64).cos()).collect();
        let expected = c
            .clone()
            .lu()
            .solve(&DVector::from_column_slice(&g))
            .unwrap();
        let mut out = vec![0.0; n];
        p.apply(&g, &mut out);
        for i in 0..n {
            // Woodbury against LU of an SPD matrix with condition ~1e6: round-off ~1e-10.
            assert!(
                (out[i] - expected[i]).abs() <= 1e-9 * expected.amax(),
                "{i}: {} vs {}",
                out[i],
                expected[i]
            );
        }
        let s: Vec<f64> = (0..n).map(|i| 0.1 * i as f64).collect();
        let sv = DVector::from_column_slice(&s);
        let csv = (&c * &sv).dot(&sv) - 2.5e-4 * sv.dot(&sv);
        assert!((p.curvature(&s) - csv).abs() <= 1e-12 * csv.abs());
    }

    #[test]
    fn a_singular_or_misshapen_known_curvature_falls_back_to_plain_bfgs() {
        let n = 10;
        let good = stiff_low_rank(n, true).known;
        // W not positive definite (a task with α = 0 or β = 0 has a zero block in P).
        let singular = KnownCurvature {
            rows: good.rows.clone(),
            weight: vec![0.0; 4],
        };
        assert!(Preconditioner::new(singular.clone(), n).is_none());
        let short = KnownCurvature {
            rows: vec![vec![1.0; n - 1]],
            weight: vec![1.0],
        };
        assert!(Preconditioner::new(short, n).is_none());
        // minimize then runs as without one and still finds the minimiser.
        let mut obj = stiff_low_rank(n, true);
        obj.known = singular;
        let exact = solve_dense(&obj.q);
        let settings = Settings {
            max_iters: 2000,
            tol: 0.0,
            gtol: 1e-4,
            decrease_tol: 0.0,
            memory: None,
            initial_step: 1.0,
            precondition: true,
            tol_window: TOL_WINDOW,
        };
        let out = minimize(&mut obj, &vec![0.0; n], &settings, |_| true).unwrap();
        let err = out
            .x
            .iter()
            .zip(&exact)
            .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        let scale = exact.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        // As in the test below: ‖x − x*‖ ≤ 1e-4‖g₀‖/λ_min against |x*| ~ |b|/λ_min.
        assert!(
            out.stop.converged() && err <= 1e-3 * scale,
            "{:?}, error {err:e} of {scale:e}",
            out.stop
        );
    }

    #[test]
    fn known_curvature_cuts_iterations_on_a_stiff_quadratic() {
        let n = 40;
        let mut runs = Vec::new();
        for (memory, report) in [
            (None, false),
            (None, true),
            (Some(10), false),
            (Some(10), true),
        ] {
            let mut obj = stiff_low_rank(n, report);
            let exact = solve_dense(&obj.q);
            let settings = Settings {
                max_iters: 2000,
                tol: 0.0,
                // J's round-off (~|x|²‖A‖ε) stays below the decrease still needed at this
                // gradient (~(gtol·|g₀|)²/λ_min) only for gtol ≳ 1e-5.
                gtol: 1e-4,
                decrease_tol: 0.0,
                memory,
                initial_step: 1.0,
                precondition: true,
                tol_window: TOL_WINDOW,
            };
            let out = minimize(&mut obj, &vec![0.0; n], &settings, |_| true).unwrap();
            runs.push((out.stop, out.iterations));
            if !report {
                // The plain method may stall (a failed line search) on this problem.
                continue;
            }
            assert!(
                out.stop.converged(),
                "{memory:?}: {:?} after {} iterations, |g| {:e}",
                out.stop,
                out.iterations,
                norm(&out.gradient)
            );
            let err = out
                .x
                .iter()
                .zip(&exact)
                .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
            let scale = exact.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            // ‖x − x*‖ ≤ ‖A⁻¹‖‖g‖ ≤ 1e-4‖g₀‖/λ_min ≈ 5e-3, against |x*| ~ |b|/λ_min ~ 10.
            assert!(
                err <= 1e-3 * scale,
                "{memory:?}: error {err:e} of {scale:e}"
            );
        }
        println!(
            "(stop, iterations): dense plain, dense known, L-BFGS plain, L-BFGS known: {runs:?}"
        );
        for (plain, known) in [(runs[0], runs[1]), (runs[2], runs[3])] {
            assert!(
                !plain.0.converged() || known.1 < plain.1,
                "plain {plain:?}, with the known curvature {known:?}"
            );
        }
    }

    struct Rosenbrock {
        fail_beyond: f64,
        /// Added to J: with J → offset > 0 the relative decrease falls off before the gradient
        /// reaches zero.
        offset: f64,
    }

    impl Objective for Rosenbrock {
        type Error = Outside;
        fn dim(&self) -> usize {
            2
        }
        fn value(&mut self, x: &[f64]) -> Result<f64, Outside> {
            let mut g = [0.0; 2];
            self.value_and_gradient(x, &mut g)
        }
        fn value_and_gradient(&mut self, x: &[f64], g: &mut [f64]) -> Result<f64, Outside> {
            if x[0].abs() > self.fail_beyond || x[1].abs() > self.fail_beyond {
                return Err(Outside);
            }
            let (a, b) = (1.0 - x[0], x[1] - x[0] * x[0]);
            g[0] = -2.0 * a - 400.0 * x[0] * b;
            g[1] = 200.0 * b;
            Ok(a * a + 100.0 * b * b + self.offset)
        }
    }

    #[test]
    fn rosenbrock_converges_with_rejected_trial_points() {
        // Evaluations fail beyond |x| = 1.6, and the first trial step (initial_step = 5) lands
        // there: the search must shrink instead of aborting.
        for memory in [None, Some(5)] {
            let mut r = Rosenbrock {
                fail_beyond: 1.6,
                offset: 0.0,
            };
            let settings = Settings {
                max_iters: 500,
                tol: 0.0,
                gtol: 1e-10,
                decrease_tol: 0.0,
                memory,
                initial_step: 5.0,
                precondition: true,
                tol_window: TOL_WINDOW,
            };
            let out = minimize(&mut r, &[-1.2, 1.0], &settings, |_| true).unwrap();
            assert!(
                out.stop.converged(),
                "{memory:?}: {:?} after {} iterations, |g| {:e}",
                out.stop,
                out.iterations,
                norm(&out.gradient)
            );
            assert!(
                (out.x[0] - 1.0).abs() < 1e-6 && (out.x[1] - 1.0).abs() < 1e-6,
                "{:?}",
                out.x
            );
        }
    }

    /// The direction formed during the dense update, −H⁺g from H g and H y, equals −H⁺g
    /// computed from the updated matrix; any other gradient is computed afresh.
    #[test]
    fn direction_from_the_update_equals_the_updated_matrix_times_g() {
        let n = 7;
        let mut ih = InverseHessian::new(n, None, None);
        let h0: Vec<f64> = (0..n * n)
            .map(|k| {
                let (i, j) = (k / n, k % n);
                if i == j {
                    1.5 + 0.1 * i as f64
                } else {
                    0.05 / (1.0 + (i as f64 - j as f64).abs())
                }
            })
            .collect();
        ih.start_from(h0);
        let v = |a: f64| {
            (0..n)
                .map(|i| (a * (i as f64 + 1.0)).sin())
                .collect::<Vec<_>>()
        };
        let (s, y, g) = (v(0.7), v(1.3), v(2.1));
        let y: Vec<f64> = y.iter().zip(&s).map(|(a, b)| a + 2.0 * b).collect();
        ih.update(&s, &y, &g);
        let mut cached = vec![0.0; n];
        ih.direction(&g, &mut cached);
        let mut fresh = vec![0.0; n];
        ih.direction(&g, &mut fresh);
        let scale = fresh.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        for i in 0..n {
            assert!(
                (cached[i] - fresh[i]).abs() <= 1e-13 * scale,
                "{i}: {} vs {}",
                cached[i],
                fresh[i]
            );
        }
        // The secant equation H⁺y = s holds for the updated matrix.
        let mut hy = vec![0.0; n];
        ih.direction(&y, &mut hy);
        for i in 0..n {
            assert!((-hy[i] - s[i]).abs() <= 1e-12, "{i}");
        }
    }

    /// The function tolerance stops at the first iteration whose last `tol_window` iterations
    /// together lowered J by at most `tol_window·tol·|J|`, and not before; a longer window
    /// stops no earlier on the same path (the iterates do not depend on the window).
    #[test]
    fn function_tolerance_measures_the_decrease_over_its_window() {
        let tol = 1e-2;
        let mut stops = Vec::new();
        for window in [1, 4, 16] {
            let mut r = Rosenbrock {
                fail_beyond: 1e9,
                offset: 1.0,
            };
            let settings = Settings {
                max_iters: 500,
                tol,
                gtol: 0.0,
                decrease_tol: 0.0,
                memory: None,
                initial_step: 0.1,
                precondition: true,
                tol_window: window,
            };
            let mut values = Vec::new();
            let out = minimize(&mut r, &[-1.2, 1.0], &settings, |rep| {
                values.push(rep.value);
                true
            })
            .unwrap();
            assert_eq!(out.stop, Stop::FunctionTolerance, "window {window}");
            // values[k] is J after iteration k + 1; J before the first is Rosenbrock(−1.2, 1).
            let mut history = vec![25.2];
            history.extend(&values);
            let met = |k: usize| {
                let w = window.min(k);
                let decrease = history[k - w] - history[k];
                (w == window || decrease <= 0.0) && decrease <= w as f64 * tol * history[k].abs()
            };
            let last = history.len() - 1;
            assert!(met(last), "window {window}: stopped without the criterion");
            assert!(
                (1..last).all(|k| !met(k)),
                "window {window}: the criterion held before the stop"
            );
            stops.push(last);
        }
        // Measured: 4, 6 and 39 iterations.
        assert!(
            stops.windows(2).all(|w| w[0] <= w[1]) && stops[0] < stops[2],
            "{stops:?}"
        );
    }

    #[test]
    fn callback_can_interrupt() {
        let mut q = quadratic(10);
        let out = minimize(&mut q, &[0.0; 10], &Settings::default(), |r| {
            r.iteration < 3
        })
        .unwrap();
        assert_eq!(out.stop, Stop::Interrupted);
        assert_eq!(out.iterations, 3);
    }
}
