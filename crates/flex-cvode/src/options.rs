//! Solver settings: method, tolerances and step limits.

use crate::CvodeError;

/// The linear multistep method and the nonlinear iteration that goes with it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// BDF of orders 1–5 with Newton iteration, a dense direct linear solver
    /// ([`Options::linear_solver`]) and the system's exact Jacobian ([`crate::OdeSystem::jacobian`]). For stiff systems.
    Bdf,
    /// Adams–Moulton of orders 1–12 with fixed-point (functional) iteration; no Jacobian. For
    /// non-stiff systems, where it needs fewer right-hand-side evaluations than BDF.
    Adams,
    /// Adams–Moulton of orders 1–12 with Newton iteration and the dense direct linear solver
    /// with the system's exact Jacobian, as for [`Method::Bdf`]. For oscillatory, mildly stiff
    /// systems, where fixed-point iteration would limit the step to h·‖∂f/∂y‖ ≲ 1 and the high
    /// orders of Adams then take longer steps than BDF's at most fifth order.
    AdamsNewton,
}

impl Method {
    /// The highest order CVODE implements for this method: 5 for BDF, 12 for Adams–Moulton.
    pub fn max_order(self) -> usize {
        match self {
            Method::Bdf => 5,
            Method::Adams | Method::AdamsNewton => 12,
        }
    }
}

/// How the Newton methods solve their linear systems (I − γJ) x = b.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LinearSolver {
    /// The explicit inverse of I − γJ, formed at each setup (Gauss–Jordan with partial
    /// pivoting) and applied as one matrix–vector product per solve: for small systems the
    /// cheapest solve, since CVODE solves once per Newton iteration but sets up only every tens
    /// of steps.
    #[default]
    DenseInverse,
    /// SUNDIALS' dense LU (`SUNLinSol_Dense`: LU with partial pivoting at setup, two triangular
    /// solves per solve).
    DenseLu,
    /// For systems whose Jacobian is block diagonal with one repeated `block` × `block` block
    /// (`block` divides the dimension): the explicit inverse of I − γJ_block, applied to each
    /// block of the right-hand side. [`crate::OdeSystem::jacobian`] then writes only that
    /// block (its `jac` has length `block`²). For batches of linear systems sharing one matrix,
    /// such as the forward sensitivities ẏ_k = A(t) y_k + b_k(t), k = 1..K, where a dense
    /// (nK)² matrix would cost (nK)³ per setup instead of n³.
    BlockDiagonal {
        /// The block's size (≥ 1).
        block: usize,
    },
}

impl LinearSolver {
    /// The size of the matrix CVODE forms for a system of dimension `dim`.
    pub(crate) fn matrix_size(self, dim: usize) -> usize {
        match self {
            LinearSolver::DenseInverse | LinearSolver::DenseLu => dim,
            LinearSolver::BlockDiagonal { block } => block,
        }
    }
}

/// The absolute tolerance: one value for all components or one per component.
#[derive(Debug, Clone, PartialEq)]
pub enum AbsTol {
    /// The same absolute tolerance for every component, in the units of y.
    Scalar(f64),
    /// One absolute tolerance per component (length n), each in the units of its component.
    PerComponent(Vec<f64>),
}

/// Settings for an [`crate::Integrator`].
///
/// # Tolerances
///
/// CVODE controls the *local* error of each step. With the error weights
/// `w_i = 1 / (rtol·|y_i| + atol_i)` it accepts a step only if the weighted RMS norm of its
/// local error estimate e satisfies `sqrt((1/n) Σ_i (w_i e_i)²) ≤ 1`: roughly, each component's
/// local error is below `rtol·|y_i| + atol_i`. `rtol` is relative (dimensionless, e.g. 1e-6 asks
/// for about six correct digits); `atol_i` is in the units of `y_i` and is the error accepted
/// where `y_i` is near zero. The *global* error at the end of a long solve accumulates these
/// local errors and may be larger by a factor that depends on the system's stability.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Method and nonlinear iteration.
    pub method: Method,
    /// Relative tolerance (dimensionless, > 0).
    pub rtol: f64,
    /// Absolute tolerance(s) in the units of y (each > 0: a zero would give an infinite error
    /// weight when a component passes through 0).
    pub atol: AbsTol,
    /// The most internal steps one solve may take before failing with `CV_TOO_MUCH_WORK` (≥ 1).
    pub max_steps: usize,
    /// Upper bound on |h|, the step size, in time units (> 0); `None`: unbounded.
    pub max_step: Option<f64>,
    /// |h| of the first step, in time units (> 0; its sign follows the direction of the solve);
    /// `None`: CVODE estimates it.
    pub init_step: Option<f64>,
    /// Highest order the method may use: 1–5 for [`Method::Bdf`], 1–12 for the Adams methods;
    /// `None`: the method's maximum. A lower cap can pay on small systems: CVODE's predictor
    /// costs q(q+1)/2 vector operations per step at order q, which at n = 8 and q = 12 is as
    /// much as a cheap right-hand side.
    pub max_order: Option<usize>,
    /// Most steps between Jacobian evaluations (CVODE's `msbj`, ≥ 1; only for the Newton
    /// methods); `None`: CVODE's default, 51. CVODE also re-evaluates the Jacobian whenever the
    /// Newton iteration fails to converge with a stale one, so a larger value only saves
    /// Jacobians where the old one still converges.
    pub jac_eval_frequency: Option<usize>,
    /// Most steps between linear-solver setups, i.e. refactorisations of I − γJ (CVODE's
    /// `msbp`, ≥ 1; only for the Newton methods); `None`: CVODE's default, 20.
    pub lsetup_frequency: Option<usize>,
    /// The linear solver of the Newton methods (default [`LinearSolver::DenseInverse`]).
    pub linear_solver: LinearSolver,
}

impl Default for Options {
    /// BDF, rtol = 1e-6, atol = 1e-9, at most 100 000 steps, no step-size bounds, CVODE's
    /// defaults for the maximum order and the Jacobian and setup frequencies, the dense
    /// inverse as linear solver.
    fn default() -> Self {
        Options {
            method: Method::Bdf,
            rtol: 1e-6,
            atol: AbsTol::Scalar(1e-9),
            max_steps: 100_000,
            max_step: None,
            init_step: None,
            max_order: None,
            jac_eval_frequency: None,
            lsetup_frequency: None,
            linear_solver: LinearSolver::default(),
        }
    }
}

impl Options {
    /// Default options (see [`Options::default`]) with the given method and tolerances.
    pub fn new(method: Method, rtol: f64, atol: f64) -> Self {
        Options {
            method,
            rtol,
            atol: AbsTol::Scalar(atol),
            ..Options::default()
        }
    }

    /// Checks every field against a system of dimension `dim`.
    pub(crate) fn validate(&self, dim: usize) -> Result<(), CvodeError> {
        let bad = |m: String| Err(CvodeError::InvalidInput(m));
        if !(self.rtol.is_finite() && self.rtol > 0.0) {
            return bad(format!("rtol must be finite and > 0, got {}", self.rtol));
        }
        match &self.atol {
            AbsTol::Scalar(a) => {
                if !(a.is_finite() && *a > 0.0) {
                    return bad(format!("atol must be finite and > 0, got {a}"));
                }
            }
            AbsTol::PerComponent(v) => {
                if v.len() != dim {
                    return bad(format!(
                        "per-component atol has length {}, the system has dimension {dim}",
                        v.len()
                    ));
                }
                if let Some((i, a)) = v
                    .iter()
                    .enumerate()
                    .find(|(_, a)| !(a.is_finite() && **a > 0.0))
                {
                    return bad(format!("atol[{i}] must be finite and > 0, got {a}"));
                }
            }
        }
        if self.max_steps == 0 {
            return bad("max_steps must be at least 1".to_string());
        }
        if let LinearSolver::BlockDiagonal { block } = self.linear_solver {
            if block == 0 || !dim.is_multiple_of(block) {
                return bad(format!(
                    "block-diagonal linear solver: block {block} does not divide the dimension {dim}"
                ));
            }
        }
        for (name, v) in [("max_step", self.max_step), ("init_step", self.init_step)] {
            if let Some(h) = v {
                if !(h.is_finite() && h > 0.0) {
                    return bad(format!("{name} must be finite and > 0, got {h}"));
                }
            }
        }
        if let Some(q) = self.max_order {
            let top = self.method.max_order();
            if !(1..=top).contains(&q) {
                return bad(format!(
                    "max_order must be in 1..={top} for {:?}, got {q}",
                    self.method
                ));
            }
        }
        for (name, v) in [
            ("jac_eval_frequency", self.jac_eval_frequency),
            ("lsetup_frequency", self.lsetup_frequency),
        ] {
            match v {
                Some(0) => return bad(format!("{name} must be at least 1 step, got 0")),
                // CVODE takes a C long; anything near that is a caller bug, not a setting.
                Some(k) if k > i32::MAX as usize => {
                    return bad(format!("{name} must be at most {}, got {k}", i32::MAX))
                }
                Some(_) if self.method == Method::Adams => {
                    return bad(format!(
                        "{name} applies only to the Newton methods (Bdf, AdamsNewton), not Adams"
                    ))
                }
                _ => {}
            }
        }
        Ok(())
    }
}
