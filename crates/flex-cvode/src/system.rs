//! The ODE a solve integrates.

use crate::CallbackError;

/// An ODE ẏ = f(t, y) of fixed dimension.
///
/// The crate knows nothing about units: `t` and `y` are in whatever units the system uses, and
/// tolerances ([`crate::Options`]) are in the units of `y`.
pub trait OdeSystem {
    /// Number of state components n (≥ 1).
    fn dim(&self) -> usize;

    /// Writes f(t, y) into `ydot` (length n).
    ///
    /// Called many times per step, also at trial points that CVODE later rejects, so it must not
    /// assume that calls come in time order. `ydot`'s contents on entry are unspecified.
    fn rhs(&mut self, t: f64, y: &[f64], ydot: &mut [f64]) -> Result<(), CallbackError>;

    /// Writes the dense Jacobian ∂f/∂y at (t, y) into `jac`, column-major:
    /// `jac[i + j * n] = ∂f_i/∂y_j` (length n²). `fy` is f(t, y), already computed by CVODE.
    /// With [`crate::LinearSolver::BlockDiagonal`] the system promises that ∂f/∂y is block
    /// diagonal with one repeated b × b block, and `jac` is that block (length b²).
    ///
    /// Needed by [`crate::Method::Bdf`] (Newton iteration); never called by
    /// [`crate::Method::Adams`]. `jac` is zero-filled on entry (CVODE zeroes the matrix before each
    /// evaluation), so a sparse Jacobian need only write its non-zero entries. The default
    /// returns [`CallbackError::Fatal`], so a BDF solve of a system without a Jacobian fails
    /// with [`crate::CvodeError::Callback`] at its first Newton setup.
    fn jacobian(
        &mut self,
        t: f64,
        y: &[f64],
        fy: &[f64],
        jac: &mut [f64],
    ) -> Result<(), CallbackError> {
        let _ = (t, y, fy, jac);
        Err(CallbackError::Fatal("no Jacobian".to_string()))
    }
}

impl<S: OdeSystem + ?Sized> OdeSystem for &mut S {
    fn dim(&self) -> usize {
        (**self).dim()
    }
    fn rhs(&mut self, t: f64, y: &[f64], ydot: &mut [f64]) -> Result<(), CallbackError> {
        (**self).rhs(t, y, ydot)
    }
    fn jacobian(
        &mut self,
        t: f64,
        y: &[f64],
        fy: &[f64],
        jac: &mut [f64],
    ) -> Result<(), CallbackError> {
        (**self).jacobian(t, y, fy, jac)
    }
}
