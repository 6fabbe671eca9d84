//! The seam between the equations and the integrator that solves them.
//!
//! The physics (flex-pmp's state, costate and sensitivity equations) is written as
//! [`OdeSystem`]s and solved through [`OdeSolver`]; [`crate::Integrator`] (CVODE) is the
//! implementation every command uses. Another solver — a fixed-step method for a real-time
//! plant, a GPU batch, a solver under test — implements the trait and records its steps into a
//! [`Solution`] ([`Solution::new`], [`Solution::push`]), whose Hermite dense output then serves
//! the quadratures and the backward solves exactly as CVODE's does.

use crate::{CvodeError, OdeSystem, Solution};

/// A solver of ẏ = f(t, y) from (t0, y0) to `t_end` (forward, or backward for `t_end < t0`)
/// that records its steps with dense output.
pub trait OdeSolver {
    /// The dimension of the systems it solves.
    fn dim(&self) -> usize;

    /// Integrates `sys` from (t0, y0) to `t_end`; the solution's first stored time is `t0`
    /// and its last exactly `t_end`. Errors as [`crate::Integrator::solve`]'s (the type is
    /// CVODE's, whose variants cover any solver's: invalid input, a failed callback, a failed
    /// step).
    fn solve<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t0: f64,
        y0: &[f64],
        t_end: f64,
    ) -> Result<Solution, CvodeError>;

    /// Hands back a solution no longer needed, for the next solve to record into (a solver
    /// without such reuse ignores it).
    fn recycle(&mut self, solution: Solution) {
        let _ = solution;
    }
}

impl OdeSolver for crate::Integrator {
    fn dim(&self) -> usize {
        crate::Integrator::dim(self)
    }

    fn solve<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t0: f64,
        y0: &[f64],
        t_end: f64,
    ) -> Result<Solution, CvodeError> {
        crate::Integrator::solve(self, sys, t0, y0, t_end)
    }

    fn recycle(&mut self, solution: Solution) {
        crate::Integrator::recycle(self, solution)
    }
}
