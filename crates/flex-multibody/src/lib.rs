//! Nonlinear dynamics of fixed-base flexible serial manipulators (thesis §2.3.1, eq. 2.13–2.17).
//!
//! The one source of physics for `flex`: the optimiser, the Coupling Map and the experiment plant
//! all call this crate. A [`Model`] is built once from a validated [`desc::ChainDesc`] (usually
//! read by [`file::load_model`]) and is immutable; every evaluation writes into a [`Workspace`]
//! so that evaluations allocate nothing and can run in parallel, one workspace per thread.
//!
//! The testbed arm: its state equation (eq. 2.15–2.16) and its locked-arm natural frequencies.
//!
//! ```
//! use flex_multibody::{file::load_model, GravityStiffness, Model};
//! use std::path::Path;
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/testbed.toml");
//! let model = Model::new(load_model(Path::new(path)).unwrap());
//! let mut ws = model.workspace();
//!
//! // x = (q_r, q_e, q̇_r, q̇_e) at rest, u = q̈_r: accelerate the shoulder at 1 rad/s².
//! let (m, n) = (model.n_rigid(), model.n_coords());
//! let x = vec![0.0; model.n_state()];
//! let mut xdot = vec![0.0; model.n_state()];
//! model.state_derivative(&mut ws, &x, &[1.0, 0.0], &mut xdot).unwrap();
//! assert_eq!(&xdot[n..n + m], &[1.0, 0.0]);
//! // The beam lags behind the shoulder's rotation: its elastic coordinates accelerate.
//! assert!(xdot[n + m..].iter().any(|a| a.abs() > 0.1));
//!
//! // Joints locked, gravity's stiffness included: the first frequency is that of the
//! // independent reference (tests/reference/reference.json, "TESTBED gravity, hinge").
//! let modes = model.natural_modes(&mut ws, &[0.0, 0.0], GravityStiffness::Include).unwrap();
//! assert!((modes.frequencies_hz[0] - 2.2390977).abs() < 1e-6);
//! ```

// Index loops mirror the indices of the equations (M_ij, h_i, x_e = x − x_d) and are kept
// for that reason rather than rewritten as iterator chains.
#![allow(clippy::needless_range_loop)]

mod adjoint;
pub mod desc;
mod dynamics;
mod equilibrium;
pub mod file;
mod kinematics;
mod model;
mod modes;
pub mod params;
mod reduction;
mod workspace;

pub use dynamics::DynamicsError;
pub use model::{BeamInfo, Model};
pub use modes::{GravityStiffness, Modes, ShapeSample};
pub use workspace::{Energy, Workspace};
