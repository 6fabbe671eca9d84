//! Point-to-point tasks, input splines, the objective and the PMP optimiser (thesis ch. 2–3).

pub mod quintic;
pub mod spline;
pub mod task;
pub mod input;
pub mod problem;
pub mod simulate;
pub mod costate;
pub mod bfgs;
pub mod optimize;
