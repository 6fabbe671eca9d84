//! A finished solve: every internal step with dense output between steps.

/// Counters of one solve, read from CVODE after it finished.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Internal steps taken (accepted).
    pub steps: usize,
    /// Right-hand-side evaluations, including those inside the Newton or fixed-point iteration
    /// and the initial step-size estimate.
    pub rhs_evals: usize,
    /// Jacobian evaluations (always 0 for [`crate::Method::Adams`]).
    pub jac_evals: usize,
    /// Steps rejected by the local error test.
    pub error_test_failures: usize,
    /// Step attempts whose nonlinear iteration failed, from non-convergence or a recoverable
    /// callback error (each causes a retry with a smaller step).
    pub nonlinear_failures: usize,
}

/// The solution of one solve: the state y and its derivatives at the initial time and after
/// every internal step, with Hermite interpolation in between.
///
/// Times are stored in the order of integration, so for a backward solve (`t_end < t_start`)
/// they decrease. ẏ and ÿ at each step come from CVODE's own interpolating polynomial
/// (`CVodeGetDky(t, 1)` and `(t, 2)`), and ẏ at the start from CVODE's first right-hand-side
/// evaluation, so recording costs no extra evaluation.
///
/// # Dense output
/// On a step whose both ends have ÿ (CVODE used order q ≥ 2 for the steps ending there) the
/// interpolant is the quintic Hermite polynomial matching y, ẏ, ÿ at both ends, with error at
/// most `h⁶/46080 · max|y⁽⁶⁾|` for a step of size h, on top of the integration error at the
/// nodes. Elsewhere (the first few, tiny, order-1 steps) it is the cubic Hermite polynomial
/// matching y and ẏ, error at most `h⁴/384 · max|y⁗|`. A cubic alone is not enough: with
/// Adams steps of h ≈ 0.05 on a 2 rad/s oscillator its error is ~4e-7 where the nodes are
/// accurate to 1e-9.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    dim: usize,
    times: Vec<f64>,
    states: Vec<f64>,
    derivatives: Vec<f64>,
    /// ÿ per point, zeros where `has_second` is false.
    second: Vec<f64>,
    has_second: Vec<bool>,
    stats: Stats,
}

impl Solution {
    /// An empty solution with room for `points` stored points, so that recording them never
    /// reallocates (each reallocation copies everything stored so far).
    pub(crate) fn with_capacity(dim: usize, points: usize) -> Self {
        Solution {
            dim,
            times: Vec::with_capacity(points),
            states: Vec::with_capacity(points * dim),
            derivatives: Vec::with_capacity(points * dim),
            second: Vec::with_capacity(points * dim),
            has_second: Vec::with_capacity(points),
            stats: Stats::default(),
        }
    }

    pub(crate) fn push(&mut self, t: f64, y: &[f64], ydot: &[f64], yddot: Option<&[f64]>) {
        self.times.push(t);
        self.states.extend_from_slice(y);
        self.derivatives.extend_from_slice(ydot);
        match yddot {
            Some(a) => self.second.extend_from_slice(a),
            None => self.second.resize(self.second.len() + self.dim, 0.0),
        }
        self.has_second.push(yddot.is_some());
    }

    pub(crate) fn set_stats(&mut self, stats: Stats) {
        self.stats = stats;
    }

    /// Number of state components n.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of stored points: internal steps + 1, less any steps too small to change t.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Always false: a solution holds at least its initial and final points.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// The initial time t0.
    pub fn t_start(&self) -> f64 {
        self.times[0]
    }

    /// The final time, equal to the requested `t_end`.
    pub fn t_end(&self) -> f64 {
        self.times[self.times.len() - 1]
    }

    /// The stored times, in integration order.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// y at stored point `k` (length n).
    ///
    /// # Panics
    /// If `k >= self.len()`.
    pub fn state(&self, k: usize) -> &[f64] {
        &self.states[k * self.dim..(k + 1) * self.dim]
    }

    /// ẏ at stored point `k` (length n).
    ///
    /// # Panics
    /// If `k >= self.len()`.
    pub fn derivative(&self, k: usize) -> &[f64] {
        &self.derivatives[k * self.dim..(k + 1) * self.dim]
    }

    /// ÿ at stored point `k` (length n), if CVODE's polynomial had order ≥ 2 there.
    ///
    /// # Panics
    /// If `k >= self.len()`.
    pub fn second_derivative(&self, k: usize) -> Option<&[f64]> {
        self.has_second[k].then(|| &self.second[k * self.dim..(k + 1) * self.dim])
    }

    /// y at the final time.
    pub fn final_state(&self) -> &[f64] {
        self.state(self.len() - 1)
    }

    /// The solver's counters for this solve.
    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    /// Writes y(t) into `y` by Hermite interpolation (see [the type's docs](Solution)) between
    /// the two stored points that bracket `t`; exact stored values at stored times.
    ///
    /// `t` outside the solved interval is **clamped** to it (the end value is returned, not an
    /// extrapolation); a NaN `t` gives NaN values.
    ///
    /// # Panics
    /// If `y.len() != self.dim()` (a caller bug, like `copy_from_slice`).
    pub fn eval(&self, t: f64, y: &mut [f64]) {
        assert_eq!(y.len(), self.dim, "Solution::eval: output length");
        self.interpolate(t, Some(y), None);
    }

    /// Writes y(t) into `y` and the derivative of the interpolant, ≈ ẏ(t), into `ydot`;
    /// clamping as in [`Solution::eval`] (at a clamped t, `ydot` is the end point's ẏ).
    ///
    /// # Panics
    /// If `y` or `ydot` does not have length `self.dim()`.
    pub fn eval_with_derivative(&self, t: f64, y: &mut [f64], ydot: &mut [f64]) {
        assert_eq!(
            y.len(),
            self.dim,
            "Solution::eval_with_derivative: y length"
        );
        assert_eq!(
            ydot.len(),
            self.dim,
            "Solution::eval_with_derivative: ydot length"
        );
        self.interpolate(t, Some(y), Some(ydot));
    }

    /// Index k of the step [t_k, t_{k+1}] containing `t` (already clamped), for either direction.
    fn segment(&self, t: f64) -> usize {
        let last = self.times.len() - 1;
        let forward = self.t_end() >= self.t_start();
        // Number of stored times at or before t in integration order; the step starts one earlier.
        let after = if forward {
            self.times.partition_point(|&tk| tk <= t)
        } else {
            self.times.partition_point(|&tk| tk >= t)
        };
        after.saturating_sub(1).min(last.saturating_sub(1))
    }

    fn interpolate(&self, t: f64, y: Option<&mut [f64]>, ydot: Option<&mut [f64]>) {
        let n = self.dim;
        if t.is_nan() {
            y.into_iter().chain(ydot).for_each(|v| v.fill(f64::NAN));
            return;
        }
        let (lo, hi) = if self.t_end() >= self.t_start() {
            (self.t_start(), self.t_end())
        } else {
            (self.t_end(), self.t_start())
        };
        let t = t.clamp(lo, hi);
        if self.times.len() == 1 {
            if let Some(y) = y {
                y.copy_from_slice(self.state(0));
            }
            if let Some(d) = ydot {
                d.copy_from_slice(self.derivative(0));
            }
            return;
        }
        let k = self.segment(t);
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let h = t1 - t0;
        let s = (t - t0) / h;
        let (y0, y1) = (self.state(k), self.state(k + 1));
        let (d0, d1) = (self.derivative(k), self.derivative(k + 1));
        let quintic = self.has_second[k] && self.has_second[k + 1];
        let (a0, a1) = (
            &self.second[k * n..(k + 1) * n],
            &self.second[(k + 1) * n..(k + 2) * n],
        );
        // Basis weights for (y0, ẏ0, ÿ0, y1, ẏ1, ÿ1), with the powers of h folded in.
        let (w, dw) = if quintic {
            quintic_weights(s, h)
        } else {
            cubic_weights(s, h)
        };
        if let Some(y) = y {
            for i in 0..n {
                y[i] = w[0] * y0[i]
                    + w[1] * d0[i]
                    + w[2] * a0[i]
                    + w[3] * y1[i]
                    + w[4] * d1[i]
                    + w[5] * a1[i];
            }
        }
        if let Some(d) = ydot {
            for i in 0..n {
                d[i] = dw[0] * y0[i]
                    + dw[1] * d0[i]
                    + dw[2] * a0[i]
                    + dw[3] * y1[i]
                    + dw[4] * d1[i]
                    + dw[5] * a1[i];
            }
        }
    }
}

/// Cubic Hermite weights at s = (t − t0)/h for the values and their t-derivatives; the ÿ
/// weights are zero.
fn cubic_weights(s: f64, h: f64) -> ([f64; 6], [f64; 6]) {
    let s2 = s * s;
    let s3 = s2 * s;
    let w = [
        2.0 * s3 - 3.0 * s2 + 1.0,
        (s3 - 2.0 * s2 + s) * h,
        0.0,
        -2.0 * s3 + 3.0 * s2,
        (s3 - s2) * h,
        0.0,
    ];
    // d/dt = (1/h) d/ds.
    let g0 = (6.0 * s2 - 6.0 * s) / h;
    let dw = [
        g0,
        3.0 * s2 - 4.0 * s + 1.0,
        0.0,
        -g0,
        3.0 * s2 - 2.0 * s,
        0.0,
    ];
    (w, dw)
}

/// Quintic Hermite weights at s = (t − t0)/h matching values, first and second derivatives.
fn quintic_weights(s: f64, h: f64) -> ([f64; 6], [f64; 6]) {
    let s2 = s * s;
    let s3 = s2 * s;
    let s4 = s3 * s;
    let s5 = s4 * s;
    let h2 = h * h;
    let h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
    let w = [
        h0,
        (s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5) * h,
        (0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5) * h2,
        1.0 - h0,
        (-4.0 * s3 + 7.0 * s4 - 3.0 * s5) * h,
        (0.5 * s3 - s4 + 0.5 * s5) * h2,
    ];
    let g0 = (-30.0 * s2 + 60.0 * s3 - 30.0 * s4) / h;
    let dw = [
        g0,
        1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4,
        (s - 4.5 * s2 + 6.0 * s3 - 2.5 * s4) * h,
        -g0,
        -12.0 * s2 + 28.0 * s3 - 15.0 * s4,
        (1.5 * s2 - 4.0 * s3 + 2.5 * s4) * h,
    ];
    (w, dw)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cubic is reproduced exactly by the Hermite interpolant, forward and backward.
    #[test]
    fn hermite_reproduces_a_cubic_in_both_directions() {
        let p = |t: f64| 1.0 - 2.0 * t + 0.5 * t * t + 0.25 * t * t * t;
        let dp = |t: f64| -2.0 + t + 0.75 * t * t;
        for times in [vec![0.0, 0.3, 1.1, 2.0], vec![2.0, 1.1, 0.3, 0.0]] {
            let mut sol = Solution::with_capacity(1, 0);
            for &t in &times {
                sol.push(t, &[p(t)], &[dp(t)], None);
            }
            for i in 0..=40 {
                let t = 2.0 * i as f64 / 40.0;
                let (mut y, mut d) = ([0.0], [0.0]);
                sol.eval_with_derivative(t, &mut y, &mut d);
                // Only rounding error remains for an exactly representable cubic.
                assert!((y[0] - p(t)).abs() < 1e-13, "t={t}: {} vs {}", y[0], p(t));
                assert!((d[0] - dp(t)).abs() < 1e-12, "t={t}: {} vs {}", d[0], dp(t));
            }
            // Clamping outside the interval returns the end values.
            let mut y = [0.0];
            sol.eval(-1.0, &mut y);
            assert_eq!(y[0], p(0.0));
            sol.eval(5.0, &mut y);
            assert_eq!(y[0], p(2.0));
            sol.eval(f64::NAN, &mut y);
            assert!(y[0].is_nan());
        }
    }

    /// A quintic is reproduced exactly when ÿ is stored at both ends of every step, and a
    /// segment missing ÿ at one end falls back to the cubic (which then misses the quintic).
    #[test]
    fn hermite_reproduces_a_quintic_where_second_derivatives_exist() {
        let p = |t: f64| {
            0.3 - t + 0.2 * t.powi(2) - 0.7 * t.powi(3) + 0.1 * t.powi(4) + 0.05 * t.powi(5)
        };
        let dp = |t: f64| -1.0 + 0.4 * t - 2.1 * t.powi(2) + 0.4 * t.powi(3) + 0.25 * t.powi(4);
        let ddp = |t: f64| 0.4 - 4.2 * t + 1.2 * t.powi(2) + t.powi(3);
        let times = [0.0, 0.4, 1.0, 1.7];
        let mut sol = Solution::with_capacity(1, 0);
        for (k, &t) in times.iter().enumerate() {
            // No ÿ at the first point, as after CVODE's first (order-1) step.
            let a = [ddp(t)];
            sol.push(t, &[p(t)], &[dp(t)], (k > 0).then_some(&a[..]));
        }
        let (mut y, mut d) = ([0.0], [0.0]);
        for i in 0..=30 {
            let t = 0.4 + 1.3 * i as f64 / 30.0;
            sol.eval_with_derivative(t, &mut y, &mut d);
            assert!((y[0] - p(t)).abs() < 1e-13, "t={t}: {} vs {}", y[0], p(t));
            assert!((d[0] - dp(t)).abs() < 1e-12, "t={t}: {} vs {}", d[0], dp(t));
        }
        sol.eval(0.2, &mut y);
        let cubic_error = (y[0] - p(0.2)).abs();
        assert!(
            cubic_error > 1e-6,
            "first segment should be cubic, error {cubic_error}"
        );
        assert_eq!(sol.second_derivative(0), None);
        assert_eq!(sol.second_derivative(2), Some(&[ddp(1.0)][..]));
    }
}
