//! The optimiser's options as a user gives them (`flex optimize`'s flags, the Python
//! bindings' keywords), checked and turned into [`Settings`] in one place, so that every front
//! end runs the same optimisation for the same options (the Python bindings' J equals the
//! command line's bit for bit).

use crate::bfgs;
use crate::optimize::FINAL_TOL_WINDOW;
use crate::optimize::{
    GradientKind, Method, Mode, Settings, FINAL_DECREASE_TOL, FINAL_TOL, POLISH_ITERS,
};
use crate::problem::Problem;
use crate::starts::{StartChoice, StartSettings};

/// The BFGS levels' iteration limit when none is given.
pub const BFGS_MAX_ITERS: usize = 300;

/// The user-facing options of one optimisation (the defaults: `flex optimize`'s).
#[derive(Debug, Clone, PartialEq)]
pub struct OptimizeOptions {
    /// Interior knots of the final solution; `None`: the task's `knots`.
    pub knots: Option<usize>,
    /// Optimise only the speed along the straight joint-space line (thesis §4.3.2).
    pub constrained: bool,
    pub gradient: GradientKind,
    pub method: Method,
    /// Iteration limit of every level; `None`: [`crate::optimize::NEWTON_MAX_ITERS`] for Newton levels,
    /// [`BFGS_MAX_ITERS`] for BFGS levels.
    pub max_iters: Option<usize>,
    /// The last Newton level's predicted relative decrease of J at which it stops.
    pub decrease_tol: f64,
    /// Exact Newton steps at most after BFGS on a last level too large for Newton
    /// ([`Settings::polish_iters`]; 0: none, the run then ends on BFGS's own test).
    pub polish_iters: usize,
    /// Threads for the first level's starts; `None`: one per core (the result does not
    /// depend on it).
    pub threads: Option<usize>,
    /// The last level's relative decrease of J per iteration below which it stops, averaged
    /// over `tol_window` iterations.
    pub tol: f64,
    pub tol_window: usize,
    /// Stop a level when ‖∇J‖ falls below this fraction of its first value.
    pub gtol: f64,
    /// L-BFGS with this many correction pairs instead of dense BFGS.
    pub lbfgs: Option<usize>,
    /// Start BFGS from the exact curvature of the final joint state (else a scaled identity).
    pub precondition: bool,
    /// Start each refinement level's BFGS from the previous level's inverse Hessian.
    pub transfer_hessian: bool,
    /// Solve coarse to fine (else at the final knot count only).
    pub refine: bool,
    /// The initial guess.
    pub init: StartChoice,
}

impl Default for OptimizeOptions {
    fn default() -> Self {
        OptimizeOptions {
            knots: None,
            constrained: false,
            gradient: GradientKind::Exact,
            method: Method::Newton,
            max_iters: None,
            decrease_tol: FINAL_DECREASE_TOL,
            polish_iters: POLISH_ITERS,
            threads: None,
            tol: FINAL_TOL,
            tol_window: FINAL_TOL_WINDOW,
            gtol: 1e-6,
            lbfgs: None,
            precondition: true,
            transfer_hessian: false,
            refine: true,
            init: StartChoice::Family,
        }
    }
}

/// An option out of its range: the option's name (snake case, as the Python keyword; the
/// command line writes it `--kebab-case`) and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{option}: {message}")]
pub struct OptionError {
    pub option: &'static str,
    pub message: String,
}

fn bad(option: &'static str, message: impl Into<String>) -> OptionError {
    OptionError {
        option,
        message: message.into(),
    }
}

impl OptimizeOptions {
    /// Checks every option (before any computation, so a bad one costs nothing).
    pub fn check(&self) -> Result<(), OptionError> {
        if let Some(n) = self.knots {
            crate::task::check_knots(n).map_err(|m| bad("knots", m.to_string()))?;
        }
        if self.tol_window == 0 {
            return Err(bad("tol_window", "need at least 1 iteration"));
        }
        for (name, v) in [("tol", self.tol), ("gtol", self.gtol)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(name, format!("must be a finite number ≥ 0, got {v}")));
            }
        }
        if self.max_iters == Some(0) {
            return Err(bad("max_iters", "must be at least 1"));
        }
        if !(self.decrease_tol.is_finite() && self.decrease_tol >= 0.0) {
            return Err(bad(
                "decrease_tol",
                format!("must be a finite number ≥ 0, got {}", self.decrease_tol),
            ));
        }
        if self.threads == Some(0) {
            return Err(bad("threads", "need at least 1"));
        }
        if self.lbfgs == Some(0) {
            return Err(bad("lbfgs", "needs at least 1 correction pair"));
        }
        Ok(())
    }

    /// The optimiser's settings for `problem` (whose task already has [`Self::knots`]
    /// applied, as [`Self::apply_knots`] does).
    pub fn settings(&self, problem: &Problem) -> Result<Settings, OptionError> {
        self.check()?;
        let mut s = Settings::for_problem(problem);
        s.mode = if self.constrained {
            Mode::Line
        } else {
            Mode::Free
        };
        s.gradient = self.gradient;
        s.method = self.method;
        let bfgs_iters = self.max_iters.unwrap_or(BFGS_MAX_ITERS);
        s.bfgs = bfgs::Settings {
            max_iters: bfgs_iters,
            tol: self.tol,
            tol_window: self.tol_window,
            gtol: self.gtol,
            memory: self.lbfgs,
            precondition: self.precondition,
            ..bfgs::Settings::default()
        };
        s.refine = self.refine;
        s.transfer_hessian = self.transfer_hessian;
        s.coarse_max_iters = bfgs_iters;
        if let Some(n) = self.max_iters {
            s.newton.max_iters = n;
        }
        s.newton.decrease_tol = self.decrease_tol;
        s.polish_iters = self.polish_iters;
        s.threads = self.threads;
        if self.init != StartChoice::Family {
            // The narrowing `apply_choice` makes, here too, so that the settings a checkpoint
            // is fingerprinted with do not depend on whether a start was computed.
            s.starts = StartSettings::polynomial_only();
        }
        Ok(s)
    }

    /// Sets the task's knot count to [`Self::knots`], if given.
    pub fn apply_knots(&self, task: &mut crate::task::Task) -> Result<(), OptionError> {
        if let Some(n) = self.knots {
            task.knots = crate::task::check_knots(n).map_err(|m| bad("knots", m.to_string()))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_options_name_themselves() {
        let cases = [
            (
                OptimizeOptions {
                    tol_window: 0,
                    ..Default::default()
                },
                "tol_window",
            ),
            (
                OptimizeOptions {
                    gtol: f64::NAN,
                    ..Default::default()
                },
                "gtol",
            ),
            (
                OptimizeOptions {
                    max_iters: Some(0),
                    ..Default::default()
                },
                "max_iters",
            ),
            (
                OptimizeOptions {
                    knots: Some(0),
                    ..Default::default()
                },
                "knots",
            ),
            (
                OptimizeOptions {
                    lbfgs: Some(0),
                    ..Default::default()
                },
                "lbfgs",
            ),
        ];
        for (o, name) in cases {
            assert_eq!(o.check().unwrap_err().option, name);
        }
        assert!(OptimizeOptions::default().check().is_ok());
    }
}
