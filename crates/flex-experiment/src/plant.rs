//! The plant interface: what a controller talks to, whether an emulated testbed, a replayed
//! log or (later) a real rig.

use crate::error::Result;

/// One reading of a plant's sensors and of the torques it applied.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Measurement {
    /// Time of the reading, s since the start.
    pub t: f64,
    /// Encoder joint angles, rad, one per joint in chain order.
    pub angles: Vec<f64>,
    /// Measured joint rates, rad/s.
    pub rates: Vec<f64>,
    /// Strain-gauge bending moments, N·m, one per gauge in [`Plant::gauges`] order.
    pub moments: Vec<f64>,
    /// Joint torques applied over the period that ended at `t` (after torque limits), N·m;
    /// zero at the start.
    pub torques: Vec<f64>,
}

impl Measurement {
    /// A zero reading at t = 0 for `joints` joints and `gauges` gauges.
    pub fn zeros(joints: usize, gauges: usize) -> Self {
        Measurement {
            t: 0.0,
            angles: vec![0.0; joints],
            rates: vec![0.0; joints],
            moments: vec![0.0; gauges],
            torques: vec![0.0; joints],
        }
    }
}

/// Where a strain gauge sits: on beam `beam` (index among the model's flexible links, chain
/// order) at `x` metres from the beam's clamped root.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaugeSite {
    /// Index of the beam among the model's beams.
    pub beam: usize,
    /// Distance from the beam root, m.
    pub x: f64,
}

/// A manipulator driven by joint torques at a fixed control period.
///
/// The controller reads [`Plant::measurement`], computes torques, and calls [`Plant::step`],
/// which holds them for one period (zero-order hold, as a digital controller's amplifier does)
/// and returns the reading at the end of the period.
pub trait Plant {
    /// Number of joints (length of the torque command).
    fn joints(&self) -> usize;
    /// The strain gauges, in the order of [`Measurement::moments`].
    fn gauges(&self) -> &[GaugeSite];
    /// Control period, s (the time one [`Plant::step`] advances).
    fn period(&self) -> f64;
    /// The latest reading.
    fn measurement(&self) -> &Measurement;
    /// Applies `torque` (N·m, one per joint) for one period and returns the new reading.
    fn step(&mut self, torque: &[f64]) -> Result<&Measurement>;
}
