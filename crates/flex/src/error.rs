//! Command errors and their exit codes: 2 for bad input (a broken file, an impossible request),
//! 1 for a failure of the computation itself, 130 for an interrupted run.

use std::fmt;

/// An error ending a command.
#[derive(Debug)]
pub enum CliError {
    /// The user's input is wrong: exit code 2.
    Input(String),
    /// The computation failed: exit code 1.
    Failed(String),
    /// Ctrl-C (or SIGTERM) stopped the run: exit code 130 ([`crate::cancel`]).
    Interrupted(String),
}

impl CliError {
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Input(_) => 2,
            CliError::Failed(_) => 1,
            CliError::Interrupted(_) => crate::cancel::EXIT_INTERRUPTED,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Input(m) | CliError::Failed(m) | CliError::Interrupted(m) => f.write_str(m),
        }
    }
}

impl From<flex_multibody::file::FileError> for CliError {
    fn from(e: flex_multibody::file::FileError) -> Self {
        CliError::Input(e.to_string())
    }
}

/// A bad parameter name or value is the user's input: exit 2.
impl From<flex_multibody::params::ParamError> for CliError {
    fn from(e: flex_multibody::params::ParamError) -> Self {
        CliError::Input(e.to_string())
    }
}

/// An experiment's bad input exits 2, a failed computation 1.
impl From<flex_experiment::ExperimentError> for CliError {
    fn from(e: flex_experiment::ExperimentError) -> Self {
        if e.is_input() {
            CliError::Input(e.to_string())
        } else {
            CliError::Failed(e.to_string())
        }
    }
}

pub type CliResult<T = ()> = Result<T, CliError>;
