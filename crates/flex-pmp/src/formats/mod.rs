//! The result and input files of tasks, one schema each, next to the types they hold:
//! [`table`], the CSV table of numbers every file is; [`knots`], the knot file of a spline
//! input (`knots.csv`: what `flex simulate --trajectory` reads and `flex optimize` writes);
//! [`trajectory`], the sampled trajectory of a simulation (`trajectory.csv`: what the
//! simulations write and the experiments read as their desired motion).
//!
//! Reading errors are [`flex_multibody::file::FileError`]s, `<file>:<line>: <key>: <message>`
//! as for model and task files; writing errors are [`WriteError`]s.

pub mod knots;
pub mod table;
pub mod trajectory;

pub use table::{Digits, Table};

/// Why a table cannot be written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WriteError {
    /// A value is not finite: a failed computation, which must not be written as a number.
    #[error("refusing to write the non-finite value {value} in column `{column}`")]
    NonFinite {
        /// The column it is in.
        column: String,
        /// The value.
        value: f64,
    },
    /// The values do not fit the file's columns.
    #[error("{what}: expected {expected} values, got {got}")]
    Shape {
        /// What the values are.
        what: String,
        /// How many the file needs.
        expected: usize,
        /// How many were given.
        got: usize,
    },
    /// The task's knots do not make a spline basis (no knots, a non-positive duration).
    #[error("{0}")]
    Spline(#[from] crate::spline::SplineError),
    /// The CSV writer failed.
    #[error("{0}")]
    Csv(String),
}
