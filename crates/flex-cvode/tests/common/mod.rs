//! Test systems shared by the integration tests.
#![allow(dead_code, clippy::needless_range_loop)] // each test binary uses a subset; index loops mirror matrix notation

use flex_cvode::{CallbackError, OdeSystem};

/// x'' = −ω² x as y = (x, v): y' = (v, −ω² x). With y(0) = (1, 0): x = cos ωt, v = −ω sin ωt.
pub struct Harmonic {
    pub omega: f64,
}

impl Harmonic {
    pub fn exact(&self, t: f64) -> [f64; 2] {
        let w = self.omega;
        [(w * t).cos(), -w * (w * t).sin()]
    }
}

impl OdeSystem for Harmonic {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&mut self, _t: f64, y: &[f64], ydot: &mut [f64]) -> Result<(), CallbackError> {
        ydot[0] = y[1];
        ydot[1] = -self.omega * self.omega * y[0];
        Ok(())
    }
    fn jacobian(
        &mut self,
        _t: f64,
        _y: &[f64],
        _fy: &[f64],
        jac: &mut [f64],
    ) -> Result<(), CallbackError> {
        // Column-major: jac[i + 2 j] = ∂f_i/∂y_j.
        jac[0] = 0.0;
        jac[1] = -self.omega * self.omega;
        jac[2] = 1.0;
        jac[3] = 0.0;
        Ok(())
    }
}

/// ẏ = M y for a fixed n×n matrix M (row-major `m[i][j]`).
pub struct Linear<const N: usize> {
    pub m: [[f64; N]; N],
}

impl<const N: usize> OdeSystem for Linear<N> {
    fn dim(&self) -> usize {
        N
    }
    fn rhs(&mut self, _t: f64, y: &[f64], ydot: &mut [f64]) -> Result<(), CallbackError> {
        for i in 0..N {
            ydot[i] = (0..N).map(|j| self.m[i][j] * y[j]).sum();
        }
        Ok(())
    }
    fn jacobian(
        &mut self,
        _t: f64,
        _y: &[f64],
        _fy: &[f64],
        jac: &mut [f64],
    ) -> Result<(), CallbackError> {
        for i in 0..N {
            for j in 0..N {
                jac[i + j * N] = self.m[i][j];
            }
        }
        Ok(())
    }
}

/// Robertson's chemical kinetics, the classic stiff test problem.
pub struct Robertson;

impl OdeSystem for Robertson {
    fn dim(&self) -> usize {
        3
    }
    fn rhs(&mut self, _t: f64, y: &[f64], ydot: &mut [f64]) -> Result<(), CallbackError> {
        ydot[0] = -0.04 * y[0] + 1e4 * y[1] * y[2];
        ydot[2] = 3e7 * y[1] * y[1];
        ydot[1] = -ydot[0] - ydot[2];
        Ok(())
    }
    fn jacobian(
        &mut self,
        _t: f64,
        y: &[f64],
        _fy: &[f64],
        jac: &mut [f64],
    ) -> Result<(), CallbackError> {
        // Column j holds ∂f/∂y_j.
        jac[0] = -0.04;
        jac[1] = 0.04;
        jac[2] = 0.0;
        jac[3] = 1e4 * y[2];
        jac[4] = -1e4 * y[2] - 6e7 * y[1];
        jac[5] = 6e7 * y[1];
        jac[6] = 1e4 * y[1];
        jac[7] = -1e4 * y[1];
        jac[8] = 0.0;
        Ok(())
    }
}

/// Max-norm distance.
pub fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}
