//! From a planned path to a joint-angle history: the optimiser's initial guess.
//!
//! The two path joints follow the path p(u) with the quintic's speed profile along it,
//! u(t) = L σ(t/T), σ(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (thesis eq. 4.1 applied to the path parameter,
//! L the path length), so the motion starts and ends at rest with zero acceleration. p is the
//! natural cubic spline through the path's points parametrised by chord length u (rad of
//! joint-space arc length; for the densely resampled paths of [`crate::plan`] chord length equals
//! arc length to well under 0.1 %), so it is C² and the joint accelerations
//! q̈ = p''(u) u̇² + p'(u) ü are continuous. Every joint not on the path follows its own quintic
//! (eq. 4.1) from its start to its goal angle — constant when they are equal, as for locked
//! joints.

use crate::error::CouplingError;
use crate::plan::PlannedPath;
use crate::spline::CubicSpline;

/// Points of a path closer than this (rad) are merged, and a path's ends must match the start
/// and goal to this: well below any grid spacing, well above round-off of angles of order π.
pub const POINT_TOLERANCE: f64 = 1e-9;

/// A joint-angle history following a path in the plane of two joints with the quintic speed.
#[derive(Debug, Clone, PartialEq)]
pub struct PathTrajectory {
    joints: [usize; 2],
    start: Vec<f64>,
    goal: Vec<f64>,
    duration: f64,
    length: f64,
    /// p_i(u), p_j(u); None for a path of zero length.
    curve: Option<[CubicSpline; 2]>,
}

/// σ, σ', σ'' of the quintic at τ ∈ [0, 1] (clamped): factored so that the end values are exact.
fn sigma(tau: f64) -> (f64, f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let om = 1.0 - t;
    (
        t * t * t * (10.0 + t * (-15.0 + 6.0 * t)),
        30.0 * t * t * om * om,
        60.0 * t * om * (1.0 - 2.0 * t),
    )
}

impl PathTrajectory {
    /// The history following `points` ((q_i, q_j) rad, from the start's pair to the goal's) for
    /// joints `joints` (0-based), with every joint going from `start` to `goal` (rad, all m joints)
    /// in `duration` s. The path's first and last points must equal the start's and goal's angles
    /// of the two joints to [`POINT_TOLERANCE`].
    pub fn new(
        points: &[[f64; 2]],
        joints: [usize; 2],
        start: &[f64],
        goal: &[f64],
        duration: f64,
    ) -> Result<Self, CouplingError> {
        let m = start.len();
        if goal.len() != m {
            return Err(CouplingError::Dimension {
                what: "goal joint angles",
                got: goal.len(),
                expected: m,
            });
        }
        for &j in &joints {
            if j >= m {
                return Err(CouplingError::JointIndex {
                    index: j,
                    joints: m,
                });
            }
        }
        if joints[0] == joints[1] {
            return Err(CouplingError::SameJoint(joints[0]));
        }
        if !(duration.is_finite() && duration > 0.0) {
            return Err(CouplingError::Invalid(format!(
                "the duration must be a positive number of seconds, got {duration}"
            )));
        }
        if !start.iter().chain(goal).all(|v| v.is_finite()) {
            return Err(CouplingError::NonFinite("start or goal joint angles"));
        }
        if points.len() < 2 {
            return Err(CouplingError::Invalid(
                "a path needs at least two points".into(),
            ));
        }
        if !points.iter().flatten().all(|v| v.is_finite()) {
            return Err(CouplingError::NonFinite("path point"));
        }
        let pair = |q: &[f64]| [q[joints[0]], q[joints[1]]];
        let close = |a: [f64; 2], b: [f64; 2]| {
            (a[0] - b[0]).abs() <= POINT_TOLERANCE && (a[1] - b[1]).abs() <= POINT_TOLERANCE
        };
        if !close(points[0], pair(start)) || !close(points[points.len() - 1], pair(goal)) {
            return Err(CouplingError::Invalid(format!(
                "the path runs from ({:.6}, {:.6}) to ({:.6}, {:.6}) rad, but the start and goal are ({:.6}, {:.6}) and ({:.6}, {:.6}) rad",
                points[0][0],
                points[0][1],
                points[points.len() - 1][0],
                points[points.len() - 1][1],
                start[joints[0]],
                start[joints[1]],
                goal[joints[0]],
                goal[joints[1]]
            )));
        }
        // Exact ends, and no zero-length chords (the spline parameter must increase strictly).
        let mut pts = vec![pair(start)];
        for &p in &points[1..points.len() - 1] {
            let last = pts[pts.len() - 1];
            if (p[0] - last[0]).hypot(p[1] - last[1]) > POINT_TOLERANCE {
                pts.push(p);
            }
        }
        let end = pair(goal);
        let last = pts[pts.len() - 1];
        if (end[0] - last[0]).hypot(end[1] - last[1]) > POINT_TOLERANCE || pts.len() == 1 {
            pts.push(end);
        } else {
            let n = pts.len();
            pts[n - 1] = end;
        }
        let mut u = vec![0.0; pts.len()];
        for k in 1..pts.len() {
            u[k] = u[k - 1] + (pts[k][0] - pts[k - 1][0]).hypot(pts[k][1] - pts[k - 1][1]);
        }
        let length = u[u.len() - 1];
        let curve = if length > POINT_TOLERANCE {
            let xi: Vec<f64> = pts.iter().map(|p| p[0]).collect();
            let xj: Vec<f64> = pts.iter().map(|p| p[1]).collect();
            Some([CubicSpline::natural(&u, &xi), CubicSpline::natural(&u, &xj)])
        } else {
            None
        };
        Ok(Self {
            joints,
            start: start.to_vec(),
            goal: goal.to_vec(),
            duration,
            length,
            curve,
        })
    }

    /// The history along a planned path: [`PathTrajectory::new`] with the path's points and joints.
    pub fn from_plan(
        path: &PlannedPath,
        start: &[f64],
        goal: &[f64],
        duration: f64,
    ) -> Result<Self, CouplingError> {
        Self::new(&path.points, path.joints, start, goal, duration)
    }

    /// Path length L (chord length of the path's points), rad.
    pub fn length(&self) -> f64 {
        self.length
    }
    /// Duration T, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }
    /// Number of joints m.
    pub fn n_joints(&self) -> usize {
        self.start.len()
    }
    /// The two path joints (0-based).
    pub fn joints(&self) -> [usize; 2] {
        self.joints
    }

    /// Angles (rad), rates (rad/s) and accelerations (rad/s²) of all m joints at `t` (s; outside
    /// [0, T] the arm is at rest at the nearer end). Each slice has length m.
    pub fn state(
        &self,
        t: f64,
        q: &mut [f64],
        qd: &mut [f64],
        qdd: &mut [f64],
    ) -> Result<(), CouplingError> {
        let m = self.start.len();
        for (what, len) in [("q", q.len()), ("q̇", qd.len()), ("q̈", qdd.len())] {
            if len != m {
                return Err(CouplingError::Dimension {
                    what,
                    got: len,
                    expected: m,
                });
            }
        }
        let big_t = self.duration;
        let (s, ds, dds) = sigma(t / big_t);
        let (rate, acc) = (ds / big_t, dds / (big_t * big_t));
        for c in 0..m {
            let span = self.goal[c] - self.start[c];
            q[c] = self.start[c] + span * s;
            qd[c] = span * rate;
            qdd[c] = span * acc;
        }
        match &self.curve {
            Some(curve) => {
                let l = self.length;
                let (u, ud, udd) = (l * s, l * rate, l * acc);
                for (k, &c) in self.joints.iter().enumerate() {
                    let (p, dp, ddp) = curve[k].eval(u);
                    q[c] = p;
                    qd[c] = dp * ud;
                    qdd[c] = ddp * ud * ud + dp * udd;
                }
            }
            None => {
                for &c in &self.joints {
                    q[c] = self.start[c];
                    qd[c] = 0.0;
                    qdd[c] = 0.0;
                }
            }
        }
        Ok(())
    }

    /// Joint accelerations (rad/s²) at each of `times` (s), time-major: `out[k * m + c]` is joint
    /// c at `times[k]` — the layout of `flex_pmp::quintic::quintic_knot_accelerations`, so with
    /// the knot times t_1 … t_N of the input splines this is the optimiser's initial guess U.
    pub fn accelerations(&self, times: &[f64]) -> Vec<f64> {
        let m = self.start.len();
        let mut out = vec![0.0; times.len() * m];
        let (mut q, mut qd) = (vec![0.0; m], vec![0.0; m]);
        for (k, &t) in times.iter().enumerate() {
            // Lengths are right by construction, so this cannot fail.
            let _ = self.state(t, &mut q, &mut qd, &mut out[k * m..(k + 1) * m]);
        }
        out
    }

    /// Joint accelerations (rad/s²) of the joints `joints` (0-based, e.g. a task's moving
    /// joints in chain order) at each of `times` (s), time-major: `out[k * joints.len() + c]` is
    /// joint `joints[c]` at `times[k]`.
    pub fn accelerations_of(
        &self,
        times: &[f64],
        joints: &[usize],
    ) -> Result<Vec<f64>, CouplingError> {
        let m = self.start.len();
        if let Some(&bad) = joints.iter().find(|&&j| j >= m) {
            return Err(CouplingError::JointIndex {
                index: bad,
                joints: m,
            });
        }
        let all = self.accelerations(times);
        Ok(times
            .iter()
            .enumerate()
            .flat_map(|(k, _)| joints.iter().map(move |&c| (k, c)))
            .map(|(k, c)| all[k * m + c])
            .collect())
    }
}
