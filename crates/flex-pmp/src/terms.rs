//! The terms of the objective J and the two seams through which a term enters the optimiser.
//!
//! J is a sum of terms ([`Term`]): the thesis's Final, Strain and Inputs (eq. 2.22–2.26,
//! [`crate::problem`]) and the penalty of the task's `[limits]` ([`crate::limits`]). Reports
//! list them in [`Term::ALL`]'s order under [`Term::key`]; [`Costs`] holds one value per term
//! and their total.
//!
//! A new term implements one of two traits and is registered in one place:
//!
//! - a [`KnotTerm`] is a function of the knot values alone (no simulation): it gives its value,
//!   gradient and Hessian in knot space exactly, and the evaluator
//!   ([`crate::evaluator::Evaluator`]) adds them to J, to ∂J/∂U for both optimisers and to
//!   ∂²J/∂U² for the Newton levels. Registered in `Evaluator::new` (the knot grid's terms come
//!   from [`crate::limits::knot_terms`]).
//! - a [`PathTerm`] is a running cost ∫₀ᵀ L(x, u) dt along the simulated trajectory: its
//!   integrand and the integrand's first and second derivatives in (x, u). The cost quadrature
//!   ([`crate::simulate::costs`]) integrates L, the costate equation gets −∂L/∂x as a source
//!   and the Hamiltonian's input gradient ∂L/∂u (thesis eq. 3.5–3.17 with H = L + pᵀf), and
//!   the exact Hessian of the Newton levels adds ∫ zᵀ ∇²L z dt with z = (S_k, δu_k)
//!   ([`crate::sensitivity`]). Registered in [`crate::problem::Problem::new`] (from
//!   [`crate::limits::path_terms`]).
//!
//! The thesis's three terms keep their own hand-tuned code paths (the eigen-factored strain
//! Gauss–Newton matrix, the cached Inputs Hessian, the final-state Hessian of BFGS's
//! preconditioner), whose numbers the independent reference (tests/reference) pins.

use crate::problem::Costs;
use flex_multibody::{DynamicsError, Model, Workspace};
use nalgebra::DMatrix;

/// A term of J.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Term {
    /// ½ x_eᵀ P x_e: the state left at T against the goal (eq. 2.26).
    Final,
    /// ½ ∫ xᵀ Q x dt: the beams' strain energy over the move (eq. 2.25).
    Strain,
    /// ½ ∫ uᵀ R u dt: the joint accelerations' effort.
    Inputs,
    /// The exterior penalty of the task's `[limits]` (docs/method.md §8).
    Limits,
}

impl Term {
    /// Every term, in the order reports list them.
    pub const ALL: [Term; 4] = [Term::Final, Term::Strain, Term::Inputs, Term::Limits];

    /// The key of the term in summary.json and compare.json's cost objects.
    pub fn key(self) -> &'static str {
        match self {
            Term::Final => "final",
            Term::Strain => "strain",
            Term::Inputs => "inputs",
            Term::Limits => "limits",
        }
    }

    /// The term's column heading in Markdown tables.
    pub fn label(self) -> &'static str {
        match self {
            Term::Final => "Final",
            Term::Strain => "Strain",
            Term::Inputs => "Inputs",
            Term::Limits => "Limits",
        }
    }

    /// Whether reports list the term even where it is zero (the thesis's three always are).
    pub fn always_reported(self) -> bool {
        !matches!(self, Term::Limits)
    }

    /// The term's value in `c` (dimensionless, as J).
    pub fn of(self, c: &Costs) -> f64 {
        match self {
            Term::Final => c.final_,
            Term::Strain => c.strain,
            Term::Inputs => c.inputs,
            Term::Limits => c.limits,
        }
    }

    /// The term's slot in `c` (the total is not updated).
    pub fn slot(self, c: &mut Costs) -> &mut f64 {
        match self {
            Term::Final => &mut c.final_,
            Term::Strain => &mut c.strain,
            Term::Inputs => &mut c.inputs,
            Term::Limits => &mut c.limits,
        }
    }
}

impl Costs {
    /// The costs as a JSON object: every reported term under its [`Term::key`] (the optional
    /// ones where non-zero) and `total`.
    pub fn to_json(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        for t in Term::ALL {
            let v = t.of(self);
            if t.always_reported() || v != 0.0 {
                m.insert(t.key().into(), v.into());
            }
        }
        m.insert("total".into(), self.total.into());
        serde_json::Value::Object(m)
    }

    /// Adds `value` to term `term` and to the total.
    pub fn add(&mut self, term: Term, value: f64) {
        *term.slot(self) += value;
        self.total += value;
    }

    /// The thesis's J without the limits' penalty: Final + Strain + Inputs.
    pub fn physical(&self) -> f64 {
        self.total - self.limits
    }
}

/// A term of J that depends on the knot values U alone: exact value, gradient and Hessian in
/// knot space (see the module docs).
pub trait KnotTerm: std::fmt::Debug + Send + Sync {
    /// The term of J it adds to.
    fn term(&self) -> Term;

    /// Its value at knot values `values` (knot-major, N × channels); adds its gradient into
    /// `gradient` and its Hessian into `hessian` when they are given.
    fn evaluate(
        &self,
        values: &[f64],
        gradient: Option<&mut [f64]>,
        hessian: Option<&mut DMatrix<f64>>,
    ) -> f64;
}

/// A running cost ∫₀ᵀ L(x, u) dt along the trajectory (see the module docs). L is in 1/s so
/// that its integral is dimensionless, as J.
pub trait PathTerm: std::fmt::Debug + Send + Sync {
    /// The term of J it adds to.
    fn term(&self) -> Term;

    /// L(x, u) at state `x` (length n) and joint accelerations `u` (length m), reading the
    /// model through `ws`.
    fn rate(
        &self,
        model: &Model,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
    ) -> Result<f64, DynamicsError>;

    /// Adds ∂L/∂x into `gx` (length n) and ∂L/∂u into `gu` (length m); false if L and its
    /// derivatives vanish at (x, u) (nothing was added).
    fn gradient(
        &self,
        model: &Model,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        gx: &mut [f64],
        gu: &mut [f64],
    ) -> Result<bool, DynamicsError>;

    /// Adds ∇²L in (x, u) ((n + m) × (n + m), the state first) into `w`; false if it vanishes
    /// at (x, u) (nothing was added).
    fn hessian(
        &self,
        model: &Model,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        w: &mut DMatrix<f64>,
    ) -> Result<bool, DynamicsError>;
}
