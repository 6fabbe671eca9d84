//! Experiments on a flexible manipulator (thesis chapter 4): the plant interface and an emulated
//! testbed, the PD joint controller, the strain-gauge estimate of the beam coordinates and
//! strain energy (eq. 4.2–4.5), free-vibration tests, spectra and damping fits, and the
//! identification of a model's free parameters from vibration records.
//!
//! Identification of the testbed's hinge from a free-vibration record of the independent truth
//! testbed (`tests/reference/vibration/`: its hinge is 610 N·m/rad, the model's 672):
//!
//! ```
//! use flex_experiment::gauges::GaugeEstimator;
//! use flex_experiment::identify::{analyse_record, identify, FreeParam};
//! use flex_multibody::params::Param;
//! use flex_experiment::records::read_gauge_record;
//! use flex_multibody::{file::load_model, Model};
//! use std::path::Path;
//!
//! let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
//! let desc = load_model(&Path::new(root).join("models/testbed.toml")).unwrap();
//! let estimator = GaugeEstimator::thirds(Model::new(desc.clone()).beams()[0].fem).unwrap();
//! let record = read_gauge_record(&Path::new(root).join("tests/reference/vibration/pluck.csv"))
//!     .unwrap();
//! let analysis = analyse_record(&record, &estimator).unwrap();
//! let hinge = Param::parse(&desc, "hinge.stiffness").unwrap();
//! let free = [FreeParam::with_default_bounds(&desc, hinge).unwrap()];
//! let id = identify(&desc, &[analysis], &free, &[0.0, 0.0]).unwrap();
//! let stiffness = id.parameters[0].2;
//! assert!((stiffness / 610.0 - 1.0).abs() < 0.02, "{stiffness}");
//! ```
//!
//! Everything here is library code without terminal output: the `flex` binary's
//! `run-experiment` and `identify` commands parse arguments, call these functions and write
//! the files.

// Index loops over several parallel arrays (joints, coordinates) read better than zipped
// iterators in the numerical code here.
#![allow(clippy::needless_range_loop)]

pub mod controller;
pub mod emulated;
pub mod error;
pub mod fit;
pub mod gauges;
pub mod identify;
pub mod model_toml;
pub mod motion;
pub mod plant;
pub mod plant_file;
pub mod records;
pub mod replay;
pub mod rng;
pub mod run;
pub mod spectrum;
pub mod trajectory;
pub mod vibration;

pub use error::ExperimentError;
