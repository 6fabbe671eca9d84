//! Point-to-point tasks, input splines, the objective and the PMP optimiser (thesis ch. 2–3).

// Index loops mirror the indices of the equations (M_ij, h_i, x_e = x − x_d) and are kept
// for that reason rather than rewritten as iterator chains.
#![allow(clippy::needless_range_loop)]

pub mod bfgs;
pub mod costate;
pub mod formats;
pub mod input;
pub mod optimize;
pub mod problem;
pub mod quintic;
pub mod simulate;
pub mod spline;
pub mod task;
