//! The Coupling Map (thesis §3.3, after Torres and Dubowsky 1993) for general flexible
//! manipulators, and an automatic planner that uses it.
//!
//! The generalised coupling matrix (thesis eq. 3.34) is
//!
//! Q̃(q_r) = M_re M_ee⁻¹ K⁻¹ M_ee⁻¹ M_reᵀ   (m × m),
//!
//! from the partitioned mass matrix M = [M_rr M_re; M_reᵀ M_ee] at q_e = 0 and the stiffness K of
//! the elastic coordinates. For a small joint motion δq_r from rest, momentum conservation gives
//! the elastic displacement δq_e = −M_ee⁻¹ M_reᵀ δq_r, and δq_rᵀ Q̃ δq_r measures the strain it
//! induces; the largest eigenvalue of Q̃ is the shading of the map and the eigenvector of the least
//! eigenvalue the direction of least coupling. [`matrix`] evaluates Q̃ (Cholesky solves only),
//! [`map`] evaluates it over a grid of two joints in parallel, [`plan`] finds the joint path of
//! least integrated coupling, and [`trajectory`] turns such a path into a joint-angle history with
//! the quintic's speed profile (an initial guess for the optimiser).
//!
//! REMSPATIAL's forearm rolls about its own axis, so its shoulder coupling scales as cos² of
//! the elbow angle (and the elbow's own coupling vanishes):
//!
//! ```
//! use flex_coupling::coupling_matrix;
//! use flex_multibody::{file::load_model, Model};
//! use std::path::Path;
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/remspatial.toml");
//! let model = Model::new(load_model(Path::new(path)).unwrap());
//! let mut ws = model.workspace();
//! let level = coupling_matrix(&model, &mut ws, &[0.0, 0.0]).unwrap();
//! let rolled = coupling_matrix(&model, &mut ws, &[0.0, 60f64.to_radians()]).unwrap();
//! assert!(level[(0, 0)] > 0.0);
//! assert!((rolled[(0, 0)] / level[(0, 0)] - 0.25).abs() < 1e-12);
//! assert!(rolled[(1, 1)].abs() < 1e-12 * level[(0, 0)]);
//! ```
//!
//! Q̃'s units are those of (M_ee⁻¹ M_reᵀ)ᵀ K⁻¹ (M_ee⁻¹ M_reᵀ) per rad² of joint motion: mixed
//! (m/N, rad/(N·m)) because q_e mixes deflections and rotations. Only relative values (shading,
//! directions, path costs) carry meaning.

pub mod eigen;
mod error;
pub mod map;
pub mod matrix;
pub mod plan;
mod spline;
pub mod start;
pub mod trajectory;

pub use eigen::{sym2_eigen, Eigen2};
pub use error::CouplingError;
pub use map::{CouplingMap, MapSpec};
pub use matrix::{coupling_matrix, restricted_coupling_matrix, CouplingEvaluator, Scratch};
pub use plan::{check_ends, path_cost, plan, Connectivity, Metric, PlanOptions, PlannedPath};
pub use start::least_coupling_start;
pub use trajectory::{PathTrajectory, Speed};
