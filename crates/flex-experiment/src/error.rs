//! Errors of experiments and identification.

use flex_multibody::file::FileError;
use flex_multibody::params::ParamError;
use flex_multibody::DynamicsError;

/// Why an experiment, a data file or an identification failed.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The user's input is wrong (a file, a parameter name, too few samples): the binary exits 2.
    #[error("{0}")]
    Input(String),
    /// A model, task or plant file is invalid (its message names the file, line and key).
    #[error(transparent)]
    File(#[from] FileError),
    /// The dynamics failed during a computation (a non-finite state, a singular mass matrix).
    #[error("dynamics: {0}")]
    Dynamics(#[from] DynamicsError),
    /// A numerical procedure did not succeed (a fit that diverged, no bracket for a root).
    #[error("{0}")]
    Numerical(String),
}

impl From<ParamError> for ExperimentError {
    /// A parameter name or value is the user's input.
    fn from(e: ParamError) -> Self {
        ExperimentError::Input(e.0)
    }
}

impl ExperimentError {
    /// Whether the error is the user's input (exit code 2) rather than a failed computation.
    pub fn is_input(&self) -> bool {
        matches!(self, ExperimentError::Input(_) | ExperimentError::File(_))
    }
}

/// Shorthand for results of this crate.
pub type Result<T, E = ExperimentError> = std::result::Result<T, E>;

/// An input error from a message.
pub(crate) fn input(msg: impl Into<String>) -> ExperimentError {
    ExperimentError::Input(msg.into())
}
