//! Errors of the coupling computations.

use flex_multibody::DynamicsError;

/// A coupling computation that cannot be carried out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CouplingError {
    /// The model has no elastic coordinates, so nothing couples to the joints.
    #[error("the model has no elastic coordinates: there is no vibration to couple to")]
    NoElasticCoordinates,
    /// K or M_ee is not positive definite.
    #[error("{0} is not positive definite")]
    NotPositiveDefinite(&'static str),
    /// A joint index (0-based) the model lacks.
    #[error("joint index {index} is out of range: the model has {joints} joints")]
    JointIndex { index: usize, joints: usize },
    /// The two joints of a map are the same joint.
    #[error("the two joints of a map must differ (both are joint index {0})")]
    SameJoint(usize),
    /// A range whose minimum is not below its maximum (rad), or not finite.
    #[error("the range of joint index {joint} is [{min}, {max}] rad: it needs finite min < max")]
    Range { joint: usize, min: f64, max: f64 },
    /// A grid with fewer than two points along a joint.
    #[error("a grid needs at least 2 points along each joint, got {0}")]
    Grid(usize),
    /// An argument of the wrong length.
    #[error("{what} has length {got}, expected {expected}")]
    Dimension {
        what: &'static str,
        got: usize,
        expected: usize,
    },
    /// A non-finite input.
    #[error("{0} is not finite")]
    NonFinite(&'static str),
    /// A point (rad) outside the map's ranges.
    #[error("the {what} ({:.6}, {:.6}) rad lies outside the map", point[0], point[1])]
    OutsideMap { what: &'static str, point: [f64; 2] },
    /// A mapped joint (0-based) is locked, so no path can be planned over it.
    #[error("joint index {0} is locked, so there is no path to plan over it")]
    LockedJoint(usize),
    /// An invalid planner or trajectory option.
    #[error("{0}")]
    Invalid(String),
    /// The caller's watch stopped the computation.
    #[error("stopped by the caller")]
    Stopped,
    /// The dynamics could not be evaluated.
    #[error("dynamics: {0}")]
    Dynamics(#[from] DynamicsError),
}
