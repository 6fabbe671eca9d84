//! What the integration tests share: the repository root and the six benchmark tasks.
#![allow(dead_code)]

use flex_pmp::problem::Problem;
use flex_pmp::task::load_task;
use std::path::{Path, PathBuf};

/// The six benchmark tasks of `tasks/`.
pub const TASKS: [&str; 6] = [
    "remspatial",
    "remgravity-slow",
    "remgravity-fast",
    "laura-sara",
    "testbed-task1",
    "testbed-task2",
];

/// The repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The problem of task `tasks/<name>.toml`.
pub fn problem(name: &str) -> Problem {
    let path = root().join("tasks").join(format!("{name}.toml"));
    Problem::new(load_task(&path).unwrap_or_else(|e| panic!("{e}"))).unwrap()
}
