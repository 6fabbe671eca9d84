//! Cubic Hermite Euler–Bernoulli beam finite elements.
//!
//! Knows nothing of robots: a beam here is a straight, uniform, planar-bending beam clamped at
//! its root. The multibody crate places such beams in moving frames.
//!
//! The natural frequencies of the testbed's beam (0.5 m, EI = 74.8 N·m², 0.871 kg/m) carrying
//! its 4.4 kg payload as a tip mass, from eight elements, against the continuous beam's
//! frequency equation:
//!
//! ```
//! use flex_fem::{cantilever_modes, exact, Beam, TipBody};
//!
//! let beam = Beam::new(0.5, 74.8, 0.871, 8).unwrap();
//! let tip = TipBody { mass: 4.4, rotary_inertia: 0.0 };
//! let modes = cantilever_modes(&beam, &tip).unwrap();
//!
//! let mu = tip.mass / (beam.mass_per_length * beam.length);
//! let lambda = exact::tip_body_roots(mu, 0.0, 1)[0];
//! let omega = exact::angular_frequency(lambda, beam.length, beam.ei, beam.mass_per_length);
//! // Eight cubic elements: the first frequency is exact to well below 1e-6 (and above it).
//! let rel = modes.angular_frequencies[0] / omega - 1.0;
//! assert!(rel > 0.0 && rel < 1e-6, "{rel}");
//! ```

pub mod beam;
pub mod cantilever;
pub mod element;
pub mod error;
pub mod exact;
pub mod hermite;
pub mod modal;

pub use beam::{Beam, Location};
pub use cantilever::{cantilever_modes, generalized_eigen, mass_matrix_with_tip, Modes, TipBody};
pub use error::FemError;
pub use modal::{generalized_eigen_faer, modal_basis, ModalBasis};
