//! Cubic Hermite Euler–Bernoulli beam finite elements.
//!
//! Knows nothing of robots: a beam here is a straight, uniform, planar-bending beam clamped at
//! its root. The multibody crate places such beams in moving frames.

pub mod hermite;
