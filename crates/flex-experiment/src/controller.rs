//! The independent-joint PD controller of the testbed (thesis §4.2.4): set points of desired
//! angles and rates, linearly interpolated at the control rate, with an optional computed-torque
//! feed-forward from the planning model (beyond the thesis).
//!
//! τ_j = Kp_j (q_d,j − q_j) + Kd_j (q̇_d,j − q̇_j) [+ τ_ff,j], with q and q̇ the measured
//! (encoder) angle and rate.

use crate::error::{input, Result};
use crate::plant::Measurement;
use crate::trajectory::{bracket, DesiredTrajectory};
use flex_multibody::Model;

/// The thesis's number of set points per trajectory (§4.2.4).
pub const THESIS_SET_POINTS: usize = 100;

/// PD gains per joint, chain order.
#[derive(Debug, Clone, PartialEq)]
pub struct PdGains {
    /// Proportional gains, N·m/rad.
    pub kp: Vec<f64>,
    /// Derivative gains, N·m·s/rad.
    pub kd: Vec<f64>,
}

impl PdGains {
    /// The gains as `kp = [..] N·m/rad, kd = [..] N·m·s/rad` for messages.
    pub fn describe(&self) -> String {
        format!("kp = {:?} N·m/rad, kd = {:?} N·m·s/rad", self.kp, self.kd)
    }

    /// Table 4.3: shoulder Kp = 6400, Kd = 150; elbow Kp = 500, Kd = 12.
    pub fn testbed() -> Self {
        PdGains {
            kp: vec![6400.0, 500.0],
            kd: vec![150.0, 12.0],
        }
    }
}

/// Desired angles and rates at set points, linearly interpolated between them.
#[derive(Debug, Clone, PartialEq)]
pub struct SetPoints {
    /// Set-point times, s.
    pub t: Vec<f64>,
    /// Angles (rad), `q[j][k]`.
    pub q: Vec<Vec<f64>>,
    /// Rates (rad/s), `qd[j][k]`.
    pub qd: Vec<Vec<f64>>,
}

impl SetPoints {
    /// `count` (≥ 2) set points at uniform times over the trajectory's span, ends included.
    pub fn sample(traj: &DesiredTrajectory, count: usize) -> Result<Self> {
        if count < 2 {
            return Err(input(format!("need at least 2 set points, got {count}")));
        }
        let (t0, t1) = traj.span();
        let m = traj.joints();
        let t: Vec<f64> = (0..count)
            .map(|k| t0 + (t1 - t0) * k as f64 / (count - 1) as f64)
            .collect();
        let mut q = vec![vec![0.0; count]; m];
        let mut qd = q.clone();
        let (mut a, mut b) = (vec![0.0; m], vec![0.0; m]);
        for (k, &tk) in t.iter().enumerate() {
            traj.eval(tk, &mut a, &mut b);
            for j in 0..m {
                q[j][k] = a[j];
                qd[j][k] = b[j];
            }
        }
        Ok(SetPoints { t, q, qd })
    }

    /// Interpolated desired angles (rad) and rates (rad/s) at `t` (held outside the span).
    pub fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64]) {
        let (i, w) = bracket(&self.t, t);
        for j in 0..self.q.len() {
            q[j] = (1.0 - w) * self.q[j][i] + w * self.q[j][i + 1];
            qd[j] = (1.0 - w) * self.qd[j][i] + w * self.qd[j][i + 1];
        }
    }
}

/// Computed-torque feed-forward: the planning model's inverse dynamics τ = M_rr u + M_re q̈_e +
/// h_r along the desired motion, with the beams taken at rest (q_e = q̇_e = 0: the planner's
/// elastic state is not in the trajectory file), at the set-point times and interpolated.
#[derive(Debug, Clone, PartialEq)]
pub struct FeedForward {
    t: Vec<f64>,
    tau: Vec<Vec<f64>>,
}

impl FeedForward {
    /// Feed-forward torques from `model` along `traj` at the times of `points`.
    pub fn new(model: &Model, traj: &DesiredTrajectory, points: &SetPoints) -> Result<Self> {
        let m = model.n_rigid();
        if traj.joints() != m {
            return Err(input(format!(
                "the trajectory has {} joints, the model {m}",
                traj.joints()
            )));
        }
        let n = model.n_coords();
        let mut ws = model.workspace();
        let mut x = vec![0.0; 2 * n];
        let (mut q, mut qd, mut u) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
        let mut tau = vec![vec![0.0; points.t.len()]; m];
        let mut out = vec![0.0; m];
        for (k, &tk) in points.t.iter().enumerate() {
            traj.eval(tk, &mut q, &mut qd);
            traj.accel(tk, &mut u);
            x[..m].copy_from_slice(&q);
            x[n..n + m].copy_from_slice(&qd);
            model.inverse_dynamics(&mut ws, &x, &u, &mut out)?;
            for j in 0..m {
                tau[j][k] = out[j];
            }
        }
        Ok(FeedForward {
            t: points.t.clone(),
            tau,
        })
    }

    /// Interpolated feed-forward torques (N·m) at `t`, added into `tau`.
    pub fn add(&self, t: f64, tau: &mut [f64]) {
        let (i, w) = bracket(&self.t, t);
        for (j, slot) in tau.iter_mut().enumerate() {
            *slot += (1.0 - w) * self.tau[j][i] + w * self.tau[j][i + 1];
        }
    }
}

/// The PD controller with its set points and optional feed-forward.
#[derive(Debug, Clone)]
pub struct PdController {
    gains: PdGains,
    points: SetPoints,
    feedforward: Option<FeedForward>,
    qd_buf: Vec<f64>,
    rd_buf: Vec<f64>,
}

impl PdController {
    /// A controller tracking `points` with `gains` (each finite and ≥ 0, one per joint).
    pub fn new(
        gains: PdGains,
        points: SetPoints,
        feedforward: Option<FeedForward>,
    ) -> Result<Self> {
        let m = points.q.len();
        if gains.kp.len() != m || gains.kd.len() != m {
            return Err(input(format!(
                "PD gains: need {m} proportional and {m} derivative gains, got {} and {}",
                gains.kp.len(),
                gains.kd.len()
            )));
        }
        if gains
            .kp
            .iter()
            .chain(&gains.kd)
            .any(|g| !(g.is_finite() && *g >= 0.0))
        {
            return Err(input("PD gains must be finite and non-negative"));
        }
        Ok(PdController {
            gains,
            points,
            feedforward,
            qd_buf: vec![0.0; m],
            rd_buf: vec![0.0; m],
        })
    }

    /// The gains.
    pub fn gains(&self) -> &PdGains {
        &self.gains
    }

    /// The set points.
    pub fn set_points(&self) -> &SetPoints {
        &self.points
    }

    /// Desired angles (rad) and rates (rad/s) at `t`.
    pub fn desired(&self, t: f64, q: &mut [f64], qd: &mut [f64]) {
        self.points.eval(t, q, qd);
    }

    /// The torque command (N·m) for the reading `meas`, into `tau`.
    pub fn torque(&mut self, meas: &Measurement, tau: &mut [f64]) {
        self.points.eval(meas.t, &mut self.qd_buf, &mut self.rd_buf);
        for j in 0..tau.len() {
            tau[j] = self.gains.kp[j] * (self.qd_buf[j] - meas.angles[j])
                + self.gains.kd[j] * (self.rd_buf[j] - meas.rates[j]);
        }
        if let Some(ff) = &self.feedforward {
            ff.add(meas.t, tau);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pd_law_and_interpolation() {
        let traj = DesiredTrajectory::quintic(&[0.0, 0.0], &[1.0, -1.0], 2.0, 201);
        let points = SetPoints::sample(&traj, 5).unwrap();
        assert_eq!(points.t, [0.0, 0.5, 1.0, 1.5, 2.0]);
        let mut c = PdController::new(
            PdGains {
                kp: vec![10.0, 2.0],
                kd: vec![1.0, 0.5],
            },
            points.clone(),
            None,
        )
        .unwrap();
        let meas = Measurement {
            t: 0.75,
            angles: vec![0.1, 0.0],
            rates: vec![0.2, 0.0],
            moments: vec![],
            torques: vec![0.0; 2],
        };
        let mut tau = [0.0; 2];
        c.torque(&meas, &mut tau);
        // Halfway between set points 1 and 2.
        let qd0 = 0.5 * (points.q[0][1] + points.q[0][2]);
        let rd0 = 0.5 * (points.qd[0][1] + points.qd[0][2]);
        assert!((tau[0] - (10.0 * (qd0 - 0.1) + (rd0 - 0.2))).abs() < 1e-12);
        assert!(PdController::new(
            PdGains {
                kp: vec![1.0],
                kd: vec![1.0]
            },
            points,
            None
        )
        .is_err());
    }
}
