//! The fifth-order polynomial rest-to-rest joint profile (thesis eq. 4.1): the baseline the
//! optimised motions are compared with, and the optimiser's initial guess.
//!
//! q(t) = q₀ + (q_T − q₀)·σ(τ), τ = t/T, σ(τ) = 10τ³ − 15τ⁴ + 6τ⁵, the unique quintic with the
//! given end angles and zero rate and acceleration at both ends. It moves every joint along the
//! straight line in joint space.

use crate::spline::{SplineBasis, SplineError};

/// Joint angle (rad), rate (rad/s) and acceleration (rad/s²) at one time.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointState {
    /// Angle q (rad).
    pub q: f64,
    /// Rate q̇ (rad/s).
    pub qd: f64,
    /// Acceleration q̈ (rad/s²).
    pub qdd: f64,
}

/// The quintic profile of one joint from `q_start` to `q_end` (rad) over `t_final` (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    q_start: f64,
    q_end: f64,
    t_final: f64,
}

impl Quintic {
    /// The profile from `q_start` to `q_end` (rad) in `t_final` s (positive, finite).
    pub fn new(q_start: f64, q_end: f64, t_final: f64) -> Result<Self, SplineError> {
        if !(t_final.is_finite() && t_final > 0.0) {
            return Err(SplineError::InvalidDuration(t_final));
        }
        Ok(Self {
            q_start,
            q_end,
            t_final,
        })
    }

    /// Duration T (s).
    pub fn t_final(&self) -> f64 {
        self.t_final
    }

    /// Angle, rate and acceleration at `t` (s). Outside [0, T] the joint is at rest at the
    /// nearer end, which is exact because q̇ and q̈ vanish there.
    pub fn eval(&self, t: f64) -> JointState {
        let tau = (t / self.t_final).clamp(0.0, 1.0);
        let span = self.q_end - self.q_start;
        let one_minus = 1.0 - tau;
        // σ = τ³(10 − 15τ + 6τ²), σ' = 30τ²(1−τ)², σ'' = 60τ(1−τ)(1−2τ): the factored forms
        // make the end values exactly zero rather than a cancellation residue.
        let sigma = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
        let dsigma = 30.0 * tau * tau * one_minus * one_minus;
        let ddsigma = 60.0 * tau * one_minus * (1.0 - 2.0 * tau);
        JointState {
            q: self.q_start + span * sigma,
            qd: span * dsigma / self.t_final,
            qdd: span * ddsigma / (self.t_final * self.t_final),
        }
    }
}

/// Angle (rad), rate (rad/s) and acceleration (rad/s²) of eq. (4.1) at `t` (s) for a joint going
/// from `q_start` to `q_end` (rad) in `t_final` s. A non-positive or non-finite `t_final` gives
/// non-finite values; use [`Quintic::new`] to have it checked.
pub fn quintic(q_start: f64, q_end: f64, t_final: f64, t: f64) -> (f64, f64, f64) {
    let state = Quintic {
        q_start,
        q_end,
        t_final,
    }
    .eval(t);
    (state.q, state.qd, state.qdd)
}

/// The quintic's accelerations (rad/s²) at the basis's N interior knots for every joint,
/// knot-major (`out[k * m + c]` = joint c at knot t_{k+1}, m = q_start.len()): the initial guess U
/// of the optimiser. The spline through these values is not exactly the quintic's q̈ (the
/// quintic's jerk is not zero at the ends, while the spline is clamped), so its end state misses
/// q_end by O(h²) — the terminal cost absorbs it.
pub fn quintic_knot_accelerations(
    basis: &SplineBasis,
    q_start: &[f64],
    q_end: &[f64],
) -> Result<Vec<f64>, SplineError> {
    let m = q_start.len();
    if q_end.len() != m {
        return Err(SplineError::Length {
            what: "final joint angles",
            expected: m,
            got: q_end.len(),
        });
    }
    let n = basis.knot_count();
    let mut out = vec![0.0; n * m];
    for c in 0..m {
        let profile = Quintic::new(q_start[c], q_end[c], basis.t_final())?;
        for k in 0..n {
            out[k * m + c] = profile.eval(basis.knot_time(k + 1)).qdd;
        }
    }
    Ok(out)
}
