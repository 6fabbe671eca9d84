//! Safe CVODE(S) integration over `sundials-sys`: forward and backward solves of ẏ = f(t, y)
//! with dense output.
//!
//! Build an [`Integrator`] for a dimension and [`Options`], then call [`Integrator::solve`] with
//! an [`OdeSystem`]. The returned [`Solution`] stores every internal step and interpolates
//! between them. The crate knows ODEs only; it has no notion of robots.
//!
//! SUNDIALS (7.1.1) is compiled from the sources bundled with `sundials-sys`, which needs
//! `cmake` and `clang` on the build machine (`scripts/setup.sh`); see `docs/cvode.md`.

mod callbacks;
mod dense_inverse;
mod error;
mod integrator;
mod options;
mod solution;
mod system;
mod vector_ops;

pub use error::{flag_name, ls_flag_name, CallbackError, CvodeError};
pub use integrator::Integrator;
pub use options::{AbsTol, LinearSolver, Method, Options};
pub use solution::{Solution, Stats};
pub use system::OdeSystem;
