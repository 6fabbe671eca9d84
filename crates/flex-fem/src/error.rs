//! The error type of this crate.

use thiserror::Error;

/// What can go wrong when building or evaluating a beam model.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FemError {
    /// A physical parameter is non-finite or outside its admissible range.
    #[error("invalid {name} = {value}: {requirement}")]
    InvalidParameter {
        /// Parameter name as it appears in the API.
        name: &'static str,
        /// The rejected value (in the parameter's own units).
        value: f64,
        /// What the value must satisfy.
        requirement: &'static str,
    },
    /// A beam must have at least one element.
    #[error("a beam needs at least one element")]
    NoElements,
    /// An axial position lies outside the beam.
    #[error("position x = {x} m is outside the beam [0, {length}] m")]
    PositionOutOfRange {
        /// Requested position (m).
        x: f64,
        /// Beam length (m).
        length: f64,
    },
    /// A coordinate vector or matrix has the wrong number of entries.
    #[error("expected {expected} degrees of freedom, got {found}")]
    WrongDofCount {
        /// Number of degrees of freedom required.
        expected: usize,
        /// Number supplied.
        found: usize,
    },
    /// A matrix that must be square is not.
    #[error("{name} must be square, but is {rows}×{cols}")]
    NotSquare {
        /// Which matrix.
        name: &'static str,
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
    },
    /// A matrix has NaN or infinite entries.
    #[error("{name} has non-finite entries")]
    NonFinite {
        /// Which matrix.
        name: &'static str,
    },
    /// A matrix that must be symmetric is not, beyond rounding.
    #[error(
        "{name} is not symmetric (largest asymmetry {asymmetry:e} relative to its largest entry)"
    )]
    NotSymmetric {
        /// Which matrix.
        name: &'static str,
        /// max |A_ij − A_ji| / max |A_ij|.
        asymmetry: f64,
    },
    /// The mass matrix of a generalized eigenproblem has no Cholesky factor.
    #[error("mass matrix is not positive definite")]
    MassNotPositiveDefinite,
    /// A modal basis asked for no modes, or for more than the model has coordinates.
    #[error("cannot keep {count} modes of a model with {dofs} coordinates (need 1 to {dofs})")]
    ModeCount {
        /// Modes asked for.
        count: usize,
        /// Coordinates of the finite-element model.
        dofs: usize,
    },
    /// The symmetric eigensolver did not converge.
    #[error("symmetric eigen-decomposition did not converge")]
    EigenNoConvergence,
}
