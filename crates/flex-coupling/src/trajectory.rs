//! From a planned path to a joint-angle history: the optimiser's initial guess.
//!
//! The two path joints follow the path with the quintic's speed profile along it: on a piece of
//! length L traversed in time T_k, u(t) = L σ((t − t_k)/T_k), σ(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (thesis
//! eq. 4.1 applied to the path parameter), so each piece starts and ends at rest with zero
//! acceleration. With [`Speed::Quintic`] the whole path is one piece (T_k = T, a
//! quintic from 0 to the path length); with [`Speed::RestAtCorners`] the path is split at its
//! corners ([`crate::PlannedPath::corners`]) and the arm stops at each, as on the thesis's
//! optimal REMSPATIAL path (§3.4.1: "each joint moves while the other remains fixed, giving zero
//! speed at the sharp corners"); the pieces' durations are T_k ∝ √L_k, which gives every piece
//! the same peak path acceleration 5.77 L_k/T_k². Passing a sharp corner at speed would need an
//! unbounded acceleration, and a rounded one a large acceleration of the other joint wherever the
//! rounding is.
//!
//! Each piece p(u) is the natural cubic spline through the path's points parametrised by chord
//! length u (rad of joint-space arc length; for the densely resampled paths of [`crate::plan`]
//! the speed |ṗ| differs from u̇ by under 0.2 % even where the default smoothing rounds a
//! corner), so it is C² and the joint accelerations
//! q̈ = p''(u) u̇² + p'(u) ü are continuous. Every joint not on the path follows its own quintic
//! (eq. 4.1) over [0, T] from its start to its goal angle — constant when they are equal, as for
//! locked joints.

use crate::error::CouplingError;
use crate::plan::PlannedPath;
use crate::spline::CubicSpline;

/// Points of a path closer than this (rad) are merged, and a path's ends must match the start
/// and goal to this: well below any grid spacing, well above round-off of angles of order π.
pub const POINT_TOLERANCE: f64 = 1e-9;

/// The speed profile along a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Speed {
    /// One quintic in arc length over the whole path and duration. For a path without sharp
    /// corners (plan with [`crate::PlanOptions::corner_angle`] ≥ π to have them rounded): the
    /// spline through a sharp corner overshoots it, and passing it at speed takes a large
    /// acceleration.
    Quintic,
    /// A quintic per piece between the path's corners, at rest at each corner.
    #[default]
    RestAtCorners,
}

/// One piece of the path between stops: its time interval (s), length (rad) and curve.
#[derive(Debug, Clone, PartialEq)]
struct Piece {
    t0: f64,
    t1: f64,
    length: f64,
    /// p_i(u), p_j(u); None for a piece of zero length.
    curve: Option<[CubicSpline; 2]>,
    /// Where the piece starts (used when it has zero length).
    at: [f64; 2],
}

/// A joint-angle history following a path in the plane of two joints with quintic speed.
#[derive(Debug, Clone, PartialEq)]
pub struct PathTrajectory {
    joints: [usize; 2],
    start: Vec<f64>,
    goal: Vec<f64>,
    duration: f64,
    length: f64,
    pieces: Vec<Piece>,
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

/// The chord-length spline through `pts` (no repeated points), and its length.
fn piece_curve(pts: &[[f64; 2]]) -> (f64, Option<[CubicSpline; 2]>) {
    let mut u = vec![0.0; pts.len()];
    for k in 1..pts.len() {
        u[k] = u[k - 1] + (pts[k][0] - pts[k - 1][0]).hypot(pts[k][1] - pts[k - 1][1]);
    }
    let length = u[u.len() - 1];
    if pts.len() < 2 || length <= POINT_TOLERANCE {
        return (0.0, None);
    }
    let xi: Vec<f64> = pts.iter().map(|p| p[0]).collect();
    let xj: Vec<f64> = pts.iter().map(|p| p[1]).collect();
    (
        length,
        Some([CubicSpline::natural(&u, &xi), CubicSpline::natural(&u, &xj)]),
    )
}

impl PathTrajectory {
    /// The history following `points` ((q_i, q_j) rad, from the start's pair to the goal's) for
    /// joints `joints` (0-based) with one quintic in arc length ([`Speed::Quintic`]), every
    /// joint going from `start` to `goal` (rad, all m joints) in `duration` s. The path's first
    /// and last points must equal the start's and goal's angles of the two joints to
    /// [`POINT_TOLERANCE`].
    pub fn new(
        points: &[[f64; 2]],
        joints: [usize; 2],
        start: &[f64],
        goal: &[f64],
        duration: f64,
    ) -> Result<Self, CouplingError> {
        Self::with_stops(points, &[], joints, start, goal, duration)
    }

    /// As [`PathTrajectory::new`], but stopping at the points of index `stops` (interior,
    /// increasing): a quintic per piece, durations ∝ √(piece length).
    pub fn with_stops(
        points: &[[f64; 2]],
        stops: &[usize],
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
        let n = points.len();
        if stops.windows(2).any(|w| w[0] >= w[1]) || stops.iter().any(|&s| s == 0 || s >= n - 1) {
            return Err(CouplingError::Invalid(format!(
                "stops must be increasing indices of interior path points (1 to {}), got {stops:?}",
                n - 2
            )));
        }
        let pair = |q: &[f64]| [q[joints[0]], q[joints[1]]];
        let close = |a: [f64; 2], b: [f64; 2]| {
            (a[0] - b[0]).abs() <= POINT_TOLERANCE && (a[1] - b[1]).abs() <= POINT_TOLERANCE
        };
        if !close(points[0], pair(start)) || !close(points[n - 1], pair(goal)) {
            return Err(CouplingError::Invalid(format!(
                "the path runs from ({:.6}, {:.6}) to ({:.6}, {:.6}) rad, but the start and goal are ({:.6}, {:.6}) and ({:.6}, {:.6}) rad",
                points[0][0],
                points[0][1],
                points[n - 1][0],
                points[n - 1][1],
                start[joints[0]],
                start[joints[1]],
                goal[joints[0]],
                goal[joints[1]]
            )));
        }
        // Exact ends; pieces split at the stops; no zero-length chords within a piece (the
        // spline parameter must increase strictly).
        let mut pts = points.to_vec();
        pts[0] = pair(start);
        pts[n - 1] = pair(goal);
        let bounds: Vec<usize> = std::iter::once(0)
            .chain(stops.iter().copied())
            .chain(std::iter::once(n - 1))
            .collect();
        let mut shapes = Vec::new();
        for b in bounds.windows(2) {
            let mut piece = vec![pts[b[0]]];
            for &p in &pts[b[0] + 1..b[1]] {
                let last = piece[piece.len() - 1];
                if (p[0] - last[0]).hypot(p[1] - last[1]) > POINT_TOLERANCE {
                    piece.push(p);
                }
            }
            let end = pts[b[1]];
            let last = piece[piece.len() - 1];
            if (end[0] - last[0]).hypot(end[1] - last[1]) > POINT_TOLERANCE || piece.len() == 1 {
                piece.push(end);
            } else {
                let k = piece.len() - 1;
                piece[k] = end;
            }
            let (length, curve) = piece_curve(&piece);
            shapes.push((length, curve, pts[b[0]]));
        }
        // T_k ∝ √L_k; a path of zero length (or zero-length pieces only) takes the whole T.
        let weight: f64 = shapes.iter().map(|s| s.0.sqrt()).sum();
        let mut t = 0.0;
        let count = shapes.len();
        let mut pieces = Vec::with_capacity(count);
        for (k, (length, curve, at)) in shapes.into_iter().enumerate() {
            let span = if weight > 0.0 {
                duration * length.sqrt() / weight
            } else {
                duration / count as f64
            };
            let t1 = if k + 1 == count { duration } else { t + span };
            pieces.push(Piece {
                t0: t,
                t1,
                length,
                curve,
                at,
            });
            t = t1;
        }
        Ok(Self {
            joints,
            start: start.to_vec(),
            goal: goal.to_vec(),
            duration,
            length: pieces.iter().map(|p| p.length).sum(),
            pieces,
        })
    }

    /// The history along a planned path with the given speed profile ([`Speed::RestAtCorners`]
    /// stops at the path's corners).
    pub fn from_plan(
        path: &PlannedPath,
        speed: Speed,
        start: &[f64],
        goal: &[f64],
        duration: f64,
    ) -> Result<Self, CouplingError> {
        let stops: &[usize] = match speed {
            Speed::Quintic => &[],
            Speed::RestAtCorners => &path.corners,
        };
        Self::with_stops(&path.points, stops, path.joints, start, goal, duration)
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
    /// Times (s) at which the arm is at rest on the path: 0, each stop, T.
    pub fn rest_times(&self) -> Vec<f64> {
        std::iter::once(0.0)
            .chain(self.pieces.iter().map(|p| p.t1))
            .collect()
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
        let k = self
            .pieces
            .partition_point(|p| p.t1 < t)
            .min(self.pieces.len() - 1);
        let piece = &self.pieces[k];
        match &piece.curve {
            Some(curve) => {
                let tk = piece.t1 - piece.t0;
                let (s, ds, dds) = sigma((t - piece.t0) / tk);
                let l = piece.length;
                let (u, ud, udd) = (l * s, l * ds / tk, l * dds / (tk * tk));
                for (i, &c) in self.joints.iter().enumerate() {
                    let (p, dp, ddp) = curve[i].eval(u);
                    q[c] = p;
                    qd[c] = dp * ud;
                    qdd[c] = ddp * ud * ud + dp * udd;
                }
            }
            None => {
                for (i, &c) in self.joints.iter().enumerate() {
                    q[c] = piece.at[i];
                    qd[c] = 0.0;
                    qdd[c] = 0.0;
                }
            }
        }
        Ok(())
    }

    /// Joint accelerations (rad/s²) at each of `times` (s), time-major: `out[k * m + c]` is joint
    /// c at `times[k]` — the layout of `flex_pmp::quintic::quintic_knot_accelerations`, so with
    /// the knot times t_1 … t_N of the input splines this is the optimiser's initial guess U
    /// when every joint moves (see [`PathTrajectory::accelerations_of`] for a subset).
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
        let all = &all;
        Ok((0..times.len())
            .flat_map(|k| joints.iter().map(move |&c| all[k * m + c]))
            .collect())
    }
}
