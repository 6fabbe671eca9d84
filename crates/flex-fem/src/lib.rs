//! Cubic Hermite Euler–Bernoulli beam finite elements.
//!
//! Knows nothing of robots: a beam here is a straight, uniform, planar-bending beam clamped at
//! its root. The multibody crate places such beams in moving frames.

pub mod beam;
pub mod cantilever;
pub mod element;
pub mod error;
pub mod hermite;
pub mod modal;

pub use beam::{Beam, Location};
pub use cantilever::{cantilever_modes, generalized_eigen, mass_matrix_with_tip, Modes, TipBody};
pub use error::FemError;
pub use modal::{generalized_eigen_faer, modal_basis, ModalBasis};
