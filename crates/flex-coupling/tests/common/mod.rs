//! Shared test helpers: the benchmark models and tasks of the repository.
#![allow(dead_code)]

use flex_multibody::file::load_model;
use flex_multibody::Model;
use std::path::PathBuf;

pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A benchmark model from models/<name>.toml.
pub fn benchmark(name: &str) -> Model {
    let path = repo_root().join("models").join(format!("{name}.toml"));
    Model::new(load_model(&path).unwrap_or_else(|e| panic!("{e}")))
}

/// A benchmark task from tasks/<name>.toml.
pub fn task(name: &str) -> flex_pmp::task::Task {
    let path = repo_root().join("tasks").join(format!("{name}.toml"));
    flex_pmp::task::load_task(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Grid of `n` points over ±180° on both axes.
pub fn full_spec(joints: [usize; 2], n: usize, base: Vec<f64>) -> flex_coupling::MapSpec {
    let pi = std::f64::consts::PI;
    flex_coupling::MapSpec {
        joints,
        ranges: [(-pi, pi), (-pi, pi)],
        grid: [n, n],
        base,
    }
}
