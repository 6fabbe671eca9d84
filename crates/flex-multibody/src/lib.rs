//! Nonlinear dynamics of fixed-base flexible serial manipulators (thesis §2.3.1, eq. 2.13–2.17).
//!
//! The one source of physics for `flex`: the optimiser, the Coupling Map and the experiment plant
//! all call this crate.

pub mod desc;
pub mod file;
