//! A finished solve: every internal step with dense output between steps.

use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};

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
///
/// # Cost of an evaluation
/// The callers sweep t monotonically (the costate reads the forward solution backward, the
/// quadratures forward), so the step found last is remembered and the next lookup starts
/// there: O(1) for such sweeps, O(log distance) for a jump, where a binary search over all
/// steps cost ~12 unpredictable branches per call. The memory is an [`AtomicUsize`] so that a
/// `Solution` stays `Send + Sync`; threads sharing one only spoil each other's starting guess,
/// never a result.
#[derive(Debug)]
pub struct Solution {
    dim: usize,
    times: Vec<f64>,
    /// Point k's y, ẏ, ÿ back to back in `points[3nk..3n(k+1)]`, ÿ zeros where `has_second`
    /// is false: the six vectors one step's interpolant reads are one contiguous run.
    points: Vec<f64>,
    has_second: Vec<bool>,
    stats: Stats,
    /// The step index of the last lookup: where the next one starts.
    hint: AtomicUsize,
}

impl Clone for Solution {
    fn clone(&self) -> Self {
        Solution {
            dim: self.dim,
            times: self.times.clone(),
            points: self.points.clone(),
            has_second: self.has_second.clone(),
            stats: self.stats,
            hint: AtomicUsize::new(self.hint.load(Ordering::Relaxed)),
        }
    }
}

/// Equal stored data and counters; the lookup hint is not part of the value.
impl PartialEq for Solution {
    fn eq(&self, other: &Self) -> bool {
        self.dim == other.dim
            && self.times == other.times
            && self.points == other.points
            && self.has_second == other.has_second
            && self.stats == other.stats
    }
}

impl Solution {
    /// An empty solution of dimension `dim` for a solver other than CVODE to record its steps
    /// into ([`Solution::push`]), with room for `points` points.
    pub fn new(dim: usize, points: usize) -> Self {
        Self::with_capacity(dim, points)
    }

    /// An empty solution with room for `points` stored points, so that recording them never
    /// reallocates (each reallocation copies everything stored so far).
    pub(crate) fn with_capacity(dim: usize, points: usize) -> Self {
        Solution {
            dim,
            times: Vec::with_capacity(points),
            points: Vec::with_capacity(points * 3 * dim),
            has_second: Vec::with_capacity(points),
            stats: Stats::default(),
            hint: AtomicUsize::new(0),
        }
    }

    /// Empties the solution for a new solve of dimension `dim` with room for `points` points,
    /// keeping its allocations where they suffice.
    pub(crate) fn reset(&mut self, dim: usize, points: usize) {
        self.dim = dim;
        self.times.clear();
        self.points.clear();
        self.has_second.clear();
        self.times.reserve(points);
        self.points.reserve(points * 3 * dim);
        self.has_second.reserve(points);
        self.stats = Stats::default();
        self.hint.store(0, Ordering::Relaxed);
    }

    /// Records the point (t, y, ẏ) and, where the solver knows it, ÿ (then the steps between
    /// two points with ÿ interpolate by quintic Hermite polynomials, else by cubic ones: the
    /// type's docs). Times must follow the direction of integration, strictly.
    ///
    /// # Panics
    /// If a vector's length is not [`Solution::dim`] (a solver bug).
    pub fn push(&mut self, t: f64, y: &[f64], ydot: &[f64], yddot: Option<&[f64]>) {
        assert!(
            y.len() == self.dim
                && ydot.len() == self.dim
                && yddot.is_none_or(|a| a.len() == self.dim),
            "Solution::push: vector lengths must equal the dimension {}",
            self.dim
        );
        self.times.push(t);
        self.points.extend_from_slice(y);
        self.points.extend_from_slice(ydot);
        match yddot {
            Some(a) => self.points.extend_from_slice(a),
            None => self.points.resize(self.points.len() + self.dim, 0.0),
        }
        self.has_second.push(yddot.is_some());
    }

    /// Sets the solver's counters ([`Solution::stats`]).
    pub fn set_stats(&mut self, stats: Stats) {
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

    /// Point k's stored (y, ẏ, ÿ), 3n values.
    fn point(&self, k: usize) -> &[f64] {
        let n3 = 3 * self.dim;
        &self.points[k * n3..(k + 1) * n3]
    }

    /// y at stored point `k` (length n).
    ///
    /// # Panics
    /// If `k >= self.len()`.
    pub fn state(&self, k: usize) -> &[f64] {
        &self.point(k)[..self.dim]
    }

    /// ẏ at stored point `k` (length n).
    ///
    /// # Panics
    /// If `k >= self.len()`.
    pub fn derivative(&self, k: usize) -> &[f64] {
        &self.point(k)[self.dim..2 * self.dim]
    }

    /// ÿ at stored point `k` (length n), if CVODE's polynomial had order ≥ 2 there.
    ///
    /// # Panics
    /// If `k >= self.len()`.
    pub fn second_derivative(&self, k: usize) -> Option<&[f64]> {
        self.has_second[k].then(|| &self.point(k)[2 * self.dim..])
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
        self.interpolate(t, 0..self.dim, Some(y), None);
    }

    /// Writes components `range` of y(t) into `out`: `out` equals `y[range]` after
    /// [`Solution::eval`]`(t, y)`, bit for bit, at the cost of those components only (e.g. the
    /// elastic coordinates of a state, for a strain integral).
    ///
    /// # Panics
    /// If `range` is not within `0..self.dim()` or `out.len() != range.len()`.
    pub fn eval_range(&self, t: f64, range: Range<usize>, out: &mut [f64]) {
        assert!(
            range.start <= range.end && range.end <= self.dim,
            "Solution::eval_range: range {range:?} outside 0..{}",
            self.dim
        );
        assert_eq!(
            out.len(),
            range.len(),
            "Solution::eval_range: output length"
        );
        self.interpolate(t, range, Some(out), None);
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
        self.interpolate(t, 0..self.dim, Some(y), Some(ydot));
    }

    /// Index k of the step [t_k, t_{k+1}] containing `t` (already clamped, not NaN), for either
    /// direction: the step starting at the last stored time at or before t in integration
    /// order, the last step for t = t_end.
    ///
    /// Searches outward from the remembered step by doubling distances (1, 2, 4, … steps),
    /// then bisects the last bracket, so the answer equals a binary search over all times.
    fn segment(&self, t: f64) -> usize {
        let times = &self.times[..];
        let len = times.len();
        let last = len - 1;
        let forward = times[last] >= times[0];
        // True for a prefix of the stored times; the step index is the prefix length − 1.
        let reached = |k: usize| {
            if forward {
                times[k] <= t
            } else {
                times[k] >= t
            }
        };
        let k = self.hint.load(Ordering::Relaxed).min(last - 1);
        let (lo, hi) = if reached(k) {
            if k + 1 == last || !reached(k + 1) {
                return k;
            }
            // Prefix length in [lo, hi].
            let (mut lo, mut d) = (k + 2, 2);
            loop {
                let j = k + d;
                if j >= len {
                    break (lo, len);
                }
                if !reached(j) {
                    break (lo, j);
                }
                lo = j + 1;
                d *= 2;
            }
        } else {
            // t is clamped, so times[0] is always reached.
            let (mut hi, mut d) = (k, 1);
            loop {
                let j = k.saturating_sub(d);
                if reached(j) {
                    break (j + 1, hi);
                }
                if j == 0 {
                    break (0, hi);
                }
                hi = j;
                d *= 2;
            }
        };
        let after = lo
            + if forward {
                times[lo..hi].partition_point(|&tk| tk <= t)
            } else {
                times[lo..hi].partition_point(|&tk| tk >= t)
            };
        let k = after.saturating_sub(1).min(last - 1);
        self.hint.store(k, Ordering::Relaxed);
        k
    }

    /// Components `range` of y(t) into `y` and of its derivative into `ydot` (each of length
    /// `range.len()`, either may be omitted).
    fn interpolate(
        &self,
        t: f64,
        range: Range<usize>,
        y: Option<&mut [f64]>,
        ydot: Option<&mut [f64]>,
    ) {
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
                y.copy_from_slice(&self.state(0)[range.clone()]);
            }
            if let Some(d) = ydot {
                d.copy_from_slice(&self.derivative(0)[range]);
            }
            return;
        }
        let k = self.segment(t);
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let h = t1 - t0;
        let s = (t - t0) / h;
        let quintic = self.has_second[k] && self.has_second[k + 1];
        // (y0, ẏ0, ÿ0, y1, ẏ1, ÿ1), 6n values.
        let step = &self.points[3 * n * k..3 * n * (k + 2)];
        if let Some(y) = y {
            let w = if quintic {
                quintic_weights(s, h)
            } else {
                cubic_weights(s, h)
            };
            combine(&w, step, n, range.clone(), y);
        }
        if let Some(d) = ydot {
            let dw = if quintic {
                quintic_slope_weights(s, h)
            } else {
                cubic_slope_weights(s, h)
            };
            combine(&dw, step, n, range, d);
        }
    }
}

/// `out[i − range.start] = Σ_j w[j]·v_j[i]` for i in `range`, with v_0..v_5 the six length-n
/// vectors (y0, ẏ0, ÿ0, y1, ẏ1, ÿ1) back to back in `step`. The sum runs in that order, so
/// every component is the same whichever range it is evaluated in.
fn combine(w: &[f64; 6], step: &[f64], n: usize, range: Range<usize>, out: &mut [f64]) {
    let len = out.len();
    let part = |j: usize| &step[j * n + range.start..j * n + range.start + len];
    let (v0, v1, v2, v3, v4, v5) = (part(0), part(1), part(2), part(3), part(4), part(5));
    for (i, o) in out.iter_mut().enumerate() {
        *o =
            w[0] * v0[i] + w[1] * v1[i] + w[2] * v2[i] + w[3] * v3[i] + w[4] * v4[i] + w[5] * v5[i];
    }
}

/// Cubic Hermite weights at s = (t − t0)/h for (y0, ẏ0, ÿ0, y1, ẏ1, ÿ1); the ÿ weights are
/// zero.
fn cubic_weights(s: f64, h: f64) -> [f64; 6] {
    let s2 = s * s;
    let s3 = s2 * s;
    [
        2.0 * s3 - 3.0 * s2 + 1.0,
        (s3 - 2.0 * s2 + s) * h,
        0.0,
        -2.0 * s3 + 3.0 * s2,
        (s3 - s2) * h,
        0.0,
    ]
}

/// The t-derivatives of [`cubic_weights`]: d/dt = (1/h) d/ds.
fn cubic_slope_weights(s: f64, h: f64) -> [f64; 6] {
    let s2 = s * s;
    let g0 = (6.0 * s2 - 6.0 * s) / h;
    [
        g0,
        3.0 * s2 - 4.0 * s + 1.0,
        0.0,
        -g0,
        3.0 * s2 - 2.0 * s,
        0.0,
    ]
}

/// Quintic Hermite weights at s = (t − t0)/h matching values, first and second derivatives.
fn quintic_weights(s: f64, h: f64) -> [f64; 6] {
    let s2 = s * s;
    let s3 = s2 * s;
    let s4 = s3 * s;
    let s5 = s4 * s;
    let h2 = h * h;
    let h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
    [
        h0,
        (s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5) * h,
        (0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5) * h2,
        1.0 - h0,
        (-4.0 * s3 + 7.0 * s4 - 3.0 * s5) * h,
        (0.5 * s3 - s4 + 0.5 * s5) * h2,
    ]
}

/// The t-derivatives of [`quintic_weights`].
fn quintic_slope_weights(s: f64, h: f64) -> [f64; 6] {
    let s2 = s * s;
    let s3 = s2 * s;
    let s4 = s3 * s;
    let g0 = (-30.0 * s2 + 60.0 * s3 - 30.0 * s4) / h;
    [
        g0,
        1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4,
        (s - 4.5 * s2 + 6.0 * s3 - 2.5 * s4) * h,
        -g0,
        -12.0 * s2 + 28.0 * s3 - 15.0 * s4,
        (1.5 * s2 - 4.0 * s3 + 2.5 * s4) * h,
    ]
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

    /// The interpolation as it was before the lookup hint and the contiguous layout: a binary
    /// search over all times, then the same weights, in the same order, on the stored vectors.
    fn reference_eval(sol: &Solution, t: f64, y: &mut [f64], ydot: &mut [f64]) {
        if t.is_nan() {
            y.fill(f64::NAN);
            ydot.fill(f64::NAN);
            return;
        }
        let forward = sol.t_end() >= sol.t_start();
        let (lo, hi) = if forward {
            (sol.t_start(), sol.t_end())
        } else {
            (sol.t_end(), sol.t_start())
        };
        let t = t.clamp(lo, hi);
        if sol.len() == 1 {
            y.copy_from_slice(sol.state(0));
            ydot.copy_from_slice(sol.derivative(0));
            return;
        }
        let last = sol.len() - 1;
        let after = if forward {
            sol.times().partition_point(|&tk| tk <= t)
        } else {
            sol.times().partition_point(|&tk| tk >= t)
        };
        let k = after.saturating_sub(1).min(last - 1);
        let (t0, t1) = (sol.times()[k], sol.times()[k + 1]);
        let h = t1 - t0;
        let s = (t - t0) / h;
        let zeros = vec![0.0; sol.dim()];
        let second = |k: usize| sol.second_derivative(k).unwrap_or(&zeros);
        let v = [
            sol.state(k),
            sol.derivative(k),
            second(k),
            sol.state(k + 1),
            sol.derivative(k + 1),
            second(k + 1),
        ];
        let quintic = sol.second_derivative(k).is_some() && sol.second_derivative(k + 1).is_some();
        let (w, dw) = if quintic {
            reference_quintic_weights(s, h)
        } else {
            reference_cubic_weights(s, h)
        };
        let [y0, d0, a0, y1, d1, a1] = v;
        for i in 0..sol.dim() {
            y[i] = w[0] * y0[i]
                + w[1] * d0[i]
                + w[2] * a0[i]
                + w[3] * y1[i]
                + w[4] * d1[i]
                + w[5] * a1[i];
            ydot[i] = dw[0] * y0[i]
                + dw[1] * d0[i]
                + dw[2] * a0[i]
                + dw[3] * y1[i]
                + dw[4] * d1[i]
                + dw[5] * a1[i];
        }
    }

    /// The weights as they were computed before, values and slopes together.
    fn reference_cubic_weights(s: f64, h: f64) -> ([f64; 6], [f64; 6]) {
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

    fn reference_quintic_weights(s: f64, h: f64) -> ([f64; 6], [f64; 6]) {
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

    /// Uniform pseudo-random numbers in [0, 1), reproducible.
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// A solution of `points` points of dimension `dim` with random values and uneven steps
    /// from 0 to 3 (or back), ÿ missing at the first two points as after CVODE's order-1 start.
    fn random_solution(rng: &mut Lcg, dim: usize, points: usize, backward: bool) -> Solution {
        let mut steps: Vec<f64> = (1..points).map(|_| 0.01 + rng.next()).collect();
        let total: f64 = steps.iter().sum();
        steps.iter_mut().for_each(|h| *h *= 3.0 / total);
        let mut sol = Solution::with_capacity(dim, 0);
        let mut t: f64 = if backward { 3.0 } else { 0.0 };
        let direction = if backward { -1.0 } else { 1.0 };
        for k in 0..points {
            let mut v = || (0..dim).map(|_| 2.0 * rng.next() - 1.0).collect::<Vec<_>>();
            let (y, d, a) = (v(), v(), v());
            sol.push(t, &y, &d, (k >= 2).then_some(&a[..]));
            t += direction * steps.get(k).unwrap_or(&0.0);
        }
        sol
    }

    /// The remembered-step lookup and the contiguous layout change no result: bit for bit the
    /// binary-search formula, for sweeps in either direction, jumps, stored times, clamped and
    /// NaN t, forward and backward solutions, evaluated through `eval`, `eval_with_derivative`
    /// and every `eval_range`.
    #[test]
    fn interpolation_equals_the_binary_search_formula_bit_for_bit() {
        let mut rng = Lcg(7);
        for backward in [false, true] {
            for points in [2, 3, 5, 40, 300] {
                let dim = 5;
                let sol = random_solution(&mut rng, dim, points, backward);
                let mut ts: Vec<f64> = (0..=997).map(|i| -0.1 + 3.2 * i as f64 / 997.0).collect();
                let mut rev = ts.clone();
                rev.reverse();
                ts.extend(rev);
                ts.extend((0..500).map(|_| -0.5 + 4.0 * rng.next()));
                ts.extend_from_slice(sol.times());
                ts.extend(sol.times().iter().rev());
                ts.extend([
                    f64::NAN,
                    -1.0,
                    0.0,
                    3.0,
                    4.0,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                ]);
                let (mut y, mut d, mut yr, mut dr) = (
                    vec![0.0; dim],
                    vec![0.0; dim],
                    vec![0.0; dim],
                    vec![0.0; dim],
                );
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                for &t in &ts {
                    reference_eval(&sol, t, &mut yr, &mut dr);
                    sol.eval_with_derivative(t, &mut y, &mut d);
                    assert_eq!(bits(&y), bits(&yr), "y, t={t}, {points} points");
                    assert_eq!(bits(&d), bits(&dr), "ẏ, t={t}, {points} points");
                    sol.eval(t, &mut y);
                    assert_eq!(bits(&y), bits(&yr), "eval, t={t}, {points} points");
                    for start in 0..=dim {
                        for end in start..=dim {
                            let mut part = vec![0.0; end - start];
                            sol.eval_range(t, start..end, &mut part);
                            assert_eq!(bits(&part), bits(&yr[start..end]), "range {start}..{end}");
                        }
                    }
                }
            }
        }
    }

    /// Backward (decreasing times) with ÿ everywhere: a quintic is reproduced in every
    /// component, including through `eval_range`.
    #[test]
    fn backward_solution_reproduces_a_quintic() {
        let p =
            |c: f64, t: f64| c + t - 0.3 * c * t.powi(2) + 0.2 * t.powi(3) - c * 0.1 * t.powi(5);
        let dp = |c: f64, t: f64| 1.0 - 0.6 * c * t + 0.6 * t.powi(2) - c * 0.5 * t.powi(4);
        let ddp = |c: f64, t: f64| -0.6 * c + 1.2 * t - c * 2.0 * t.powi(3);
        let cs = [0.5, -1.0, 2.0];
        let mut sol = Solution::with_capacity(3, 0);
        for &t in &[2.0, 1.9, 1.4, 0.6, 0.25, 0.0] {
            let f = |g: &dyn Fn(f64, f64) -> f64| cs.map(|c| g(c, t));
            sol.push(t, &f(&p), &f(&dp), Some(&f(&ddp)));
        }
        let mut y = [0.0; 3];
        let mut tail = [0.0; 2];
        for i in (0..=50).rev() {
            let t = 2.0 * i as f64 / 50.0;
            sol.eval(t, &mut y);
            sol.eval_range(t, 1..3, &mut tail);
            for (c, &cc) in cs.iter().enumerate() {
                assert!(
                    (y[c] - p(cc, t)).abs() < 1e-13,
                    "t={t} c={c}: {} vs {}",
                    y[c],
                    p(cc, t)
                );
            }
            assert_eq!(tail, [y[1], y[2]]);
        }
    }

    /// A one-point solution (t_end = t_start) returns its stored values at every t, and NaN
    /// for a NaN t.
    #[test]
    fn one_point_solution_is_constant() {
        let mut sol = Solution::with_capacity(2, 1);
        sol.push(1.0, &[3.0, 4.0], &[5.0, 6.0], None);
        let (mut y, mut d, mut one) = ([0.0; 2], [0.0; 2], [0.0]);
        for t in [0.0, 1.0, 7.0] {
            sol.eval_with_derivative(t, &mut y, &mut d);
            assert_eq!((y, d), ([3.0, 4.0], [5.0, 6.0]));
            sol.eval_range(t, 1..2, &mut one);
            assert_eq!(one, [4.0]);
        }
        sol.eval_range(f64::NAN, 1..2, &mut one);
        assert!(one[0].is_nan());
        sol.eval_with_derivative(f64::NAN, &mut y, &mut d);
        assert!(y.iter().chain(&d).all(|v| v.is_nan()));
    }

    #[test]
    #[should_panic(expected = "outside")]
    fn eval_range_rejects_a_range_beyond_the_state() {
        let mut sol = Solution::with_capacity(2, 2);
        sol.push(0.0, &[0.0; 2], &[0.0; 2], None);
        sol.push(1.0, &[1.0; 2], &[0.0; 2], None);
        sol.eval_range(0.5, 1..3, &mut [0.0; 2]);
    }

    /// The lookup hint is interior state: it keeps the type shareable between threads and is
    /// no part of equality.
    #[test]
    fn solution_is_send_sync_and_the_hint_is_not_part_of_its_value() {
        fn shareable<T: Send + Sync>() {}
        shareable::<Solution>();
        let mut rng = Lcg(3);
        let a = random_solution(&mut rng, 2, 50, false);
        let b = a.clone();
        a.eval(2.9, &mut [0.0; 2]);
        b.eval(0.1, &mut [0.0; 2]);
        assert_ne!(
            a.hint.load(Ordering::Relaxed),
            b.hint.load(Ordering::Relaxed)
        );
        assert_eq!(a, b);
        // Evaluating from another thread and from this one gives the same values.
        let mut here = [0.0; 2];
        a.eval(1.3, &mut here);
        let there = std::thread::scope(|s| {
            s.spawn(|| {
                let mut y = [0.0; 2];
                a.eval(1.3, &mut y);
                y
            })
            .join()
            .unwrap()
        });
        assert_eq!(here, there);
    }
}
