//! Safe CVODE(S) integration over `sundials-sys`: forward and backward solves of ẏ = f(t, y)
//! with dense output.
//!
//! Build an [`Integrator`] for a dimension and [`Options`], then call [`Integrator::solve`] with
//! an [`OdeSystem`]. The returned [`Solution`] stores every internal step and interpolates
//! between them. The crate knows ODEs only; it has no notion of robots. [`OdeSolver`] is the
//! seam its callers solve through: [`Integrator`] implements it, and so can another solver.
//!
//! A harmonic oscillator ÿ = −y as y' = v, v' = −y, integrated to t = 3 and read back at
//! t = 1.5 from the dense output:
//!
//! ```
//! use flex_cvode::{CallbackError, Integrator, Method, OdeSystem, Options};
//!
//! struct Oscillator;
//! impl OdeSystem for Oscillator {
//!     fn dim(&self) -> usize {
//!         2
//!     }
//!     fn rhs(&mut self, _t: f64, y: &[f64], ydot: &mut [f64]) -> Result<(), CallbackError> {
//!         ydot[0] = y[1];
//!         ydot[1] = -y[0];
//!         Ok(())
//!     }
//! }
//!
//! let mut integ = Integrator::new(2, Options::new(Method::Adams, 1e-10, 1e-12)).unwrap();
//! let sol = integ.solve(&mut Oscillator, 0.0, &[1.0, 0.0], 3.0).unwrap();
//! let mut y = [0.0; 2];
//! sol.eval(1.5, &mut y);
//! // Exact: y = cos t, v = −sin t; the tolerances allow errors of ~1e-9.
//! assert!((y[0] - 1.5f64.cos()).abs() < 1e-8 && (y[1] + 1.5f64.sin()).abs() < 1e-8);
//! ```
//!
//! SUNDIALS (7.1.1) is compiled from the sources bundled with `sundials-sys`, which needs
//! `cmake` and `clang` on the build machine (`scripts/setup.sh`); see `docs/cvode.md`.

mod callbacks;
mod dense_inverse;
mod error;
mod integrator;
mod options;
mod solution;
mod solver;
mod system;
mod vector_ops;

pub use error::{flag_name, ls_flag_name, CallbackError, CvodeError};
pub use integrator::Integrator;
pub use options::{AbsTol, LinearSolver, Method, Options};
pub use solution::{Solution, Stats};
pub use solver::OdeSolver;
pub use system::OdeSystem;
