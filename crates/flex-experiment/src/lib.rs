//! Experiments on a flexible manipulator (thesis chapter 4): the plant interface and an emulated
//! testbed, the PD joint controller, the strain-gauge estimate of the beam coordinates and
//! strain energy (eq. 4.2–4.5), free-vibration tests, spectra and damping fits, and the
//! identification of a model's free parameters from vibration records.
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
pub mod params;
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
