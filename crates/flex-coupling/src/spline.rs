//! Natural cubic interpolating splines of one variable (for the smooth planned paths).

/// The natural cubic spline through (x_k, y_k), x strictly increasing: C², with zero second
/// derivative at both ends.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CubicSpline {
    x: Vec<f64>,
    y: Vec<f64>,
    /// Second derivatives at the knots.
    m: Vec<f64>,
}

impl CubicSpline {
    /// The spline through the points; `x` strictly increasing, at least two points (the caller
    /// guarantees both).
    pub(crate) fn natural(x: &[f64], y: &[f64]) -> Self {
        let n = x.len();
        debug_assert!(n >= 2 && y.len() == n);
        let mut m = vec![0.0; n];
        if n > 2 {
            // Tridiagonal system for the interior second derivatives, by the Thomas algorithm
            // (diagonally dominant, so no pivoting is needed).
            let k = n - 2;
            let mut diag = vec![0.0; k];
            let mut upper = vec![0.0; k];
            let mut rhs = vec![0.0; k];
            for i in 0..k {
                let (h0, h1) = (x[i + 1] - x[i], x[i + 2] - x[i + 1]);
                diag[i] = 2.0 * (h0 + h1);
                upper[i] = h1;
                rhs[i] = 6.0 * ((y[i + 2] - y[i + 1]) / h1 - (y[i + 1] - y[i]) / h0);
                if i > 0 {
                    let lower = h0;
                    let f = lower / diag[i - 1];
                    diag[i] -= f * upper[i - 1];
                    rhs[i] -= f * rhs[i - 1];
                }
            }
            m[k] = rhs[k - 1] / diag[k - 1];
            for i in (0..k - 1).rev() {
                m[i + 1] = (rhs[i] - upper[i] * m[i + 2]) / diag[i];
            }
        }
        Self {
            x: x.to_vec(),
            y: y.to_vec(),
            m,
        }
    }

    /// Value, first and second derivative at `t` (clamped to the spline's interval).
    pub(crate) fn eval(&self, t: f64) -> (f64, f64, f64) {
        let n = self.x.len();
        let t = t.clamp(self.x[0], self.x[n - 1]);
        let k = match self.x.partition_point(|&xk| xk <= t) {
            0 => 0,
            p => (p - 1).min(n - 2),
        };
        let (x0, x1) = (self.x[k], self.x[k + 1]);
        let h = x1 - x0;
        let (a, b) = ((x1 - t) / h, (t - x0) / h);
        let (m0, m1) = (self.m[k], self.m[k + 1]);
        let (y0, y1) = (self.y[k], self.y[k + 1]);
        let value = a * y0 + b * y1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
        let slope = (y1 - y0) / h + ((1.0 - 3.0 * a * a) * m0 + (3.0 * b * b - 1.0) * m1) * h / 6.0;
        let curv = a * m0 + b * m1;
        (value, slope, curv)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A natural spline reproduces a straight line exactly (its second derivatives are all zero)
    /// and interpolates its data; and its derivatives match central differences of its values
    /// (step 1e-5: truncation O(h²) ≈ 1e-10 times the third derivative, round-off 1e-11).
    #[test]
    fn interpolates_and_differentiates() {
        let x = [0.0, 0.3, 1.0, 1.5, 2.6, 3.0];
        let line: Vec<f64> = x.iter().map(|v| 2.0 - 0.5 * v).collect();
        let s = CubicSpline::natural(&x, &line);
        for t in [0.0, 0.1, 0.7, 2.0, 3.0] {
            let (v, d, c) = s.eval(t);
            assert!((v - (2.0 - 0.5 * t)).abs() < 1e-14);
            assert!((d + 0.5).abs() < 1e-14 && c.abs() < 1e-13);
        }
        let y: Vec<f64> = x.iter().map(|v| v.sin()).collect();
        let s = CubicSpline::natural(&x, &y);
        for (xk, yk) in x.iter().zip(&y) {
            assert!((s.eval(*xk).0 - yk).abs() < 1e-14);
        }
        assert!(s.eval(0.0).2.abs() < 1e-14 && s.eval(3.0).2.abs() < 1e-14);
        let h = 1e-5;
        for t in [0.2, 0.8, 1.2, 2.0, 2.9] {
            let (_, d, c) = s.eval(t);
            let fd = (s.eval(t + h).0 - s.eval(t - h).0) / (2.0 * h);
            let fdd = (s.eval(t + h).1 - s.eval(t - h).1) / (2.0 * h);
            assert!((d - fd).abs() < 1e-8, "{t}: {d} vs {fd}");
            assert!((c - fdd).abs() < 1e-7, "{t}: {c} vs {fdd}");
        }
    }
}
