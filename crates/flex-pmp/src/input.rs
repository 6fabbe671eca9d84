//! Joint-acceleration histories u(t) that drive the state equation: the thesis's quintic
//! (eq. 4.1) and the optimiser's cubic splines through knots (§3.2.1).

use crate::problem::Problem;
use crate::quintic::Quintic;
use crate::spline::{InputSplines, SplineBasis, SplineError};

/// A joint-acceleration history u(t) on [0, T] for every joint of a model.
pub trait JointInput {
    /// u(t), rad/s², one entry per joint in chain order (a locked joint's entry is 0).
    fn accel(&self, t: f64, u: &mut [f64]);
    /// Times (s) where u is not smooth (spline knots), so that quadratures can split there.
    fn breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }
    /// `Some(d)` if every component of u is a polynomial in t of degree ≤ d on each interval
    /// between consecutive [`JointInput::breakpoints`] within [0, T] (on all of [0, T] if there
    /// are none), so that a Gauss rule on those intervals alone integrates u² exactly when it
    /// has more than d points. `None` (the default) promises nothing.
    fn polynomial_degree(&self) -> Option<usize> {
        None
    }
}

/// The fifth-order polynomial of eq. (4.1) on every moving joint, rest to rest.
#[derive(Debug, Clone)]
pub struct QuinticInput {
    profiles: Vec<Quintic>,
}

impl QuinticInput {
    /// The quintic from the task's start to its goal on every joint (locked joints stay put).
    pub fn new(problem: &Problem) -> Result<Self, SplineError> {
        let t = problem.task.duration;
        let profiles = problem
            .task
            .start
            .iter()
            .zip(&problem.task.goal)
            .map(|(&a, &b)| Quintic::new(a, b, t))
            .collect::<Result<_, _>>()?;
        Ok(QuinticInput { profiles })
    }
}

impl JointInput for QuinticInput {
    fn accel(&self, t: f64, u: &mut [f64]) {
        for (slot, p) in u.iter_mut().zip(&self.profiles) {
            *slot = p.eval(t).qdd;
        }
    }

    /// q̈ of a quintic is a cubic on all of [0, T].
    fn polynomial_degree(&self) -> Option<usize> {
        Some(3)
    }
}

/// Clamped cubic splines through N uniform interior knots on the moving joints, zero on the
/// locked ones.
#[derive(Debug, Clone)]
pub struct SplineInput {
    splines: InputSplines,
    moving: Vec<usize>,
    joints: usize,
}

impl SplineInput {
    /// Splines through knot-major `values` (`values[k·m + c]` = moving joint c at knot k+1,
    /// rad/s²) for the moving joints of `problem`.
    pub fn new(problem: &Problem, basis: SplineBasis, values: &[f64]) -> Result<Self, SplineError> {
        Ok(SplineInput {
            splines: InputSplines::from_values(basis, values)?,
            moving: problem.moving.clone(),
            joints: problem.model.n_rigid(),
        })
    }

    /// Replaces the knot values (same layout as [`SplineInput::new`]) without allocating.
    pub fn set_values(&mut self, values: &[f64]) -> Result<(), SplineError> {
        self.splines.set_values(values)
    }

    /// The splines of the moving joints.
    pub fn splines(&self) -> &InputSplines {
        &self.splines
    }

    /// Indices of the joints the channels drive.
    pub fn moving(&self) -> &[usize] {
        &self.moving
    }
}

impl JointInput for SplineInput {
    fn accel(&self, t: f64, u: &mut [f64]) {
        debug_assert_eq!(u.len(), self.joints);
        u.fill(0.0);
        for (c, &j) in self.moving.iter().enumerate() {
            if let Some(s) = self.splines.channel(c) {
                u[j] = s.eval(t).u;
            }
        }
    }

    fn breakpoints(&self) -> Vec<f64> {
        let b = self.splines.basis();
        (0..=b.knot_count() + 1).map(|k| b.knot_time(k)).collect()
    }

    /// A cubic spline: a cubic between knots.
    fn polynomial_degree(&self) -> Option<usize> {
        Some(3)
    }
}

/// Motion along the straight joint-space line q_r(t) = q₀ + s(t)(q_d − q₀) (thesis §4.3.2,
/// "Constrained"): one spline for the path acceleration s̈ (1/s²), u = s̈ (q_d − q₀).
#[derive(Debug, Clone)]
pub struct LineInput {
    splines: InputSplines,
    direction: Vec<f64>,
}

impl LineInput {
    /// The line from the task's start to its goal with s̈ through knot `values` (length N).
    pub fn new(problem: &Problem, basis: SplineBasis, values: &[f64]) -> Result<Self, SplineError> {
        Ok(LineInput {
            splines: InputSplines::from_values(basis, values)?,
            direction: problem
                .task
                .goal
                .iter()
                .zip(&problem.task.start)
                .map(|(g, s)| g - s)
                .collect(),
        })
    }

    /// Replaces the knot values of s̈ without allocating.
    pub fn set_values(&mut self, values: &[f64]) -> Result<(), SplineError> {
        self.splines.set_values(values)
    }

    /// q_d − q₀, rad per joint.
    pub fn direction(&self) -> &[f64] {
        &self.direction
    }

    /// The s̈ spline.
    pub fn splines(&self) -> &InputSplines {
        &self.splines
    }
}

impl JointInput for LineInput {
    fn accel(&self, t: f64, u: &mut [f64]) {
        let s = self.splines.channel(0).map_or(0.0, |c| c.eval(t).u);
        for (slot, d) in u.iter_mut().zip(&self.direction) {
            *slot = s * d;
        }
    }

    fn breakpoints(&self) -> Vec<f64> {
        let b = self.splines.basis();
        (0..=b.knot_count() + 1).map(|k| b.knot_time(k)).collect()
    }

    /// A cubic spline: a cubic between knots.
    fn polynomial_degree(&self) -> Option<usize> {
        Some(3)
    }
}

/// What the optimiser varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Mode {
    /// Path and speed: one spline per moving joint ("Optimal").
    Free,
    /// Speed along the straight joint-space line only ("Constrained", thesis §4.3.2).
    Line,
}

/// The optimiser's input parameterisation: the splines of [`Mode::Free`] or the line of
/// [`Mode::Line`], with knot values U (knot-major, N × channels). u(t) is linear in U.
#[derive(Debug, Clone)]
pub enum KnotInput {
    Free(SplineInput),
    Line(LineInput),
}

impl KnotInput {
    /// The parameterisation of `mode` on `basis` with knot values `values` (N × channels).
    pub fn new(
        problem: &Problem,
        mode: Mode,
        basis: SplineBasis,
        values: &[f64],
    ) -> Result<Self, SplineError> {
        Ok(match mode {
            Mode::Free => KnotInput::Free(SplineInput::new(problem, basis, values)?),
            Mode::Line => KnotInput::Line(LineInput::new(problem, basis, values)?),
        })
    }

    /// Zero knot values on `basis`.
    pub fn zeros(problem: &Problem, mode: Mode, basis: SplineBasis) -> Result<Self, SplineError> {
        let values = vec![0.0; basis.knot_count() * Self::channels_of(problem, mode)];
        Self::new(problem, mode, basis, &values)
    }

    /// Spline channels of `mode`: one per moving joint, or one for the line.
    pub fn channels_of(problem: &Problem, mode: Mode) -> usize {
        match mode {
            Mode::Free => problem.moving.len(),
            Mode::Line => 1,
        }
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        match self {
            KnotInput::Free(_) => Mode::Free,
            KnotInput::Line(_) => Mode::Line,
        }
    }

    /// Replaces the knot values without allocating.
    pub fn set_values(&mut self, values: &[f64]) -> Result<(), SplineError> {
        match self {
            KnotInput::Free(p) => p.set_values(values),
            KnotInput::Line(p) => p.set_values(values),
        }
    }

    /// ∂u_j/∂(channel c) for joint `j`: 1 for the joint a free channel drives (0 for the
    /// others), the line's direction q_d − q₀ (rad) for the line's channel.
    pub fn joint_weight(&self, j: usize, c: usize) -> f64 {
        match self {
            KnotInput::Free(p) => f64::from(u8::from(p.moving()[c] == j)),
            KnotInput::Line(p) => p.direction()[j],
        }
    }
}

impl JointInput for KnotInput {
    fn accel(&self, t: f64, u: &mut [f64]) {
        match self {
            KnotInput::Free(p) => p.accel(t, u),
            KnotInput::Line(p) => p.accel(t, u),
        }
    }
    fn breakpoints(&self) -> Vec<f64> {
        match self {
            KnotInput::Free(p) => p.breakpoints(),
            KnotInput::Line(p) => p.breakpoints(),
        }
    }
    fn polynomial_degree(&self) -> Option<usize> {
        match self {
            KnotInput::Free(p) => p.polynomial_degree(),
            KnotInput::Line(p) => p.polynomial_degree(),
        }
    }
}
