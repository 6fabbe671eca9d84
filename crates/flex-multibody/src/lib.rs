//! Nonlinear dynamics of fixed-base flexible serial manipulators (thesis §2.3.1, eq. 2.13–2.17).
//!
//! The one source of physics for `flex`: the optimiser, the Coupling Map and the experiment plant
//! all call this crate. A [`Model`] is built once from a validated [`desc::ChainDesc`] (usually
//! read by [`file::load_model`]) and is immutable; every evaluation writes into a [`Workspace`]
//! so that evaluations allocate nothing and can run in parallel, one workspace per thread.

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
mod reduction;
mod workspace;

pub use dynamics::DynamicsError;
pub use model::{BeamInfo, Model};
pub use modes::{GravityStiffness, Modes, ShapeSample};
pub use workspace::{Energy, Workspace};
