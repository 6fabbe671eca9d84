//! Point-to-point tasks, input splines, the objective and the PMP optimiser (thesis ch. 2–3).
//!
//! A task file becomes a [`problem::Problem`] (model, boundary states, weights of J); an input
//! such as the quintic of eq. 4.1 is simulated and its costs evaluated:
//!
//! ```
//! use flex_cvode::Integrator;
//! use flex_pmp::input::QuinticInput;
//! use flex_pmp::problem::Problem;
//! use flex_pmp::simulate::{costs, integrator_options, simulate};
//! use flex_pmp::task::load_task;
//! use std::path::Path;
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tasks/testbed-task1.toml");
//! let problem = Problem::new(load_task(Path::new(path)).unwrap()).unwrap();
//! let input = QuinticInput::new(&problem).unwrap();
//! let mut integ = Integrator::new(problem.model.n_state(), integrator_options(&problem)).unwrap();
//! let solution = simulate(&problem, &input, &mut integ).unwrap();
//! let c = costs(&problem, &solution, &input);
//! // The independent reference's Strain for this task (tests/reference/reference.json).
//! assert!((c.strain / 6.514590231851e-4 - 1.0).abs() < 1e-6);
//! ```
//!
//! The examples (`cargo run --release -p flex-pmp --example NAME`): `simulate_task` (a task
//! file simulated and its result read), `optimize_task` (the optimiser through
//! [`driver::Driver`] with a progress observer, from [`options::OptimizeOptions`]) and
//! `model_in_code` (a model and a task built without files).

// Index loops mirror the indices of the equations (M_ij, h_i, x_e = x − x_d) and are kept
// for that reason rather than rewritten as iterator chains.
#![allow(clippy::needless_range_loop)]

pub mod bfgs;
pub mod costate;
pub mod driver;
pub mod evaluator;
pub mod formats;
pub mod input;
pub mod limits;
pub mod min_time;
pub mod optimize;
pub mod options;
pub mod problem;
pub mod quintic;
pub mod robust;
pub mod robustness;
pub mod sensitivity;
pub mod shaping;
pub mod simulate;
pub mod spline;
pub mod starts;
pub mod task;
pub mod terms;
pub mod trust_region;
