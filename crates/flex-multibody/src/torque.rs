//! Derivatives of the joint torques of inverse dynamics (eq. 2.13) with respect to the state
//! and the joint accelerations: what a torque limit of the optimiser needs for its exact
//! gradient (first derivatives, forward mode on dual numbers) and its exact Hessian (second
//! derivatives, forward over forward on hyper-dual numbers).

use crate::dynamics::{self, check_len, DynamicsError};
use crate::kinematics::Data;
use crate::model::Model;
use crate::workspace::Workspace;
use nalgebra::{DMatrix, RealField};
use num_dual::{Dual64, HyperDual64};

/// Scratch of [`Model::inverse_dynamics_hessian`]: a hyper-dual copy of the kinematic data,
/// made at the first call.
#[derive(Debug, Clone)]
pub(crate) struct HyperScratch {
    data: Data<HyperDual64>,
    x: Vec<HyperDual64>,
    u: Vec<HyperDual64>,
    tau: Vec<HyperDual64>,
}

/// τ = M_rr u + M_re q̈_e + h_r on any scalar type, into `tau` (length m): the one formula
/// of inverse dynamics ([`Model::inverse_dynamics`] on f64, the derivatives below on duals).
pub(crate) fn torques<S: RealField + Copy>(
    model: &Model,
    d: &mut Data<S>,
    x: &[S],
    u: &[S],
    tau: &mut [S],
) -> Result<(), DynamicsError> {
    let (m, n) = (model.n_rigid(), model.n_coords());
    dynamics::state_derivative(model, d, x, u)?;
    for i in 0..m {
        let mut t = d.h[i];
        for j in 0..m {
            t += d.mass[(i, j)] * u[j];
        }
        for a in m..n {
            t += d.mass[(i, a)] * d.xdot[n + a];
        }
        tau[i] = t;
    }
    Ok(())
}

impl Model {
    /// The joint torques τ (N·m, into `tau`, length m) of [`Model::inverse_dynamics`] and their
    /// exact Jacobian ∂τ/∂(x, u) (into `jac`, m × (n + m), the state's n columns first; N·m per
    /// unit of each state component, N·m·s²/rad for u), by one dual-number pass per column.
    pub fn inverse_dynamics_jacobian(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        tau: &mut [f64],
        jac: &mut DMatrix<f64>,
    ) -> Result<(), DynamicsError> {
        let (n, m) = (self.n_state(), self.n_rigid());
        check_len("state", x.len(), n)?;
        check_len("input", u.len(), m)?;
        check_len("τ", tau.len(), m)?;
        check_len("∂τ rows", jac.nrows(), m)?;
        check_len("∂τ columns", jac.ncols(), n + m)?;
        if !x.iter().chain(u).all(|v| v.is_finite()) {
            return Err(DynamicsError::NonFinite("state or input"));
        }
        let (xd, ud, out, ad) = ws.dual_parts();
        for i in 0..n {
            xd[i] = Dual64::from(x[i]);
        }
        for j in 0..m {
            ud[j] = Dual64::from(u[j]);
        }
        for col in 0..n + m {
            if col < n {
                xd[col].eps = 1.0;
            } else {
                ud[col - n].eps = 1.0;
            }
            torques(self, ad, xd, ud, out)?;
            for i in 0..m {
                jac[(i, col)] = out[i].eps;
                if col == 0 {
                    tau[i] = out[i].re;
                }
            }
            if col < n {
                xd[col].eps = 0.0;
            } else {
                ud[col - n].eps = 0.0;
            }
        }
        if !tau.iter().chain(jac.iter()).all(|v| v.is_finite()) {
            return Err(DynamicsError::NonFinite("torque Jacobian"));
        }
        Ok(())
    }

    /// Σ_j `weights[j]` ∇²τ_j, the weighted Hessians of the joint torques with respect to
    /// (x, u) ((n + m) × (n + m), the state first), added into `h`; exact, by one hyper-dual
    /// pass per pair of components (the upper triangle, mirrored). Units: N·m per product of
    /// the two components' units, times the weights' units.
    pub fn inverse_dynamics_hessian(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        weights: &[f64],
        h: &mut DMatrix<f64>,
    ) -> Result<(), DynamicsError> {
        let (n, m) = (self.n_state(), self.n_rigid());
        check_len("state", x.len(), n)?;
        check_len("input", u.len(), m)?;
        check_len("weights", weights.len(), m)?;
        check_len("Hessian rows", h.nrows(), n + m)?;
        check_len("Hessian columns", h.ncols(), n + m)?;
        if !x.iter().chain(u).chain(weights).all(|v| v.is_finite()) {
            return Err(DynamicsError::NonFinite("state, input or weights"));
        }
        let sc = ws.hyper.get_or_insert_with(|| {
            Box::new(HyperScratch {
                data: Data::new(self),
                x: vec![HyperDual64::from(0.0); n],
                u: vec![HyperDual64::from(0.0); m],
                tau: vec![HyperDual64::from(0.0); m],
            })
        });
        let HyperScratch {
            data,
            x: xh,
            u: uh,
            tau,
        } = &mut **sc;
        let set = |xh: &mut [HyperDual64], uh: &mut [HyperDual64]| {
            for i in 0..n {
                xh[i] = HyperDual64::from(x[i]);
            }
            for j in 0..m {
                uh[j] = HyperDual64::from(u[j]);
            }
        };
        let dim = n + m;
        for a in 0..dim {
            for b in a..dim {
                set(xh, uh);
                {
                    let ea = if a < n { &mut xh[a] } else { &mut uh[a - n] };
                    ea.eps1 = 1.0;
                }
                {
                    let eb = if b < n { &mut xh[b] } else { &mut uh[b - n] };
                    eb.eps2 = 1.0;
                }
                torques(self, data, xh, uh, tau)?;
                let v: f64 = (0..m).map(|j| weights[j] * tau[j].eps1eps2).sum();
                if !v.is_finite() {
                    return Err(DynamicsError::NonFinite("torque Hessian"));
                }
                h[(a, b)] += v;
                if a != b {
                    h[(b, a)] += v;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::file::load_model;
    use crate::Model;
    use nalgebra::DMatrix;
    use std::path::Path;

    /// The testbed at a moving, deflected state with gravity: the torque Jacobian against
    /// central differences of the torques, and the weighted Hessian against central
    /// differences of the Jacobian.
    #[test]
    fn torque_derivatives_match_finite_differences() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/testbed.toml");
        let model = Model::new(load_model(&path).unwrap());
        let mut ws = model.workspace();
        let (n, m) = (model.n_state(), model.n_rigid());
        let x: Vec<f64> = (0..n).map(|i| 0.3 * (1.7 * i as f64 + 0.4).sin()).collect();
        let u: Vec<f64> = (0..m).map(|j| 0.8 * (j as f64 + 1.0)).collect();
        let mut tau = vec![0.0; m];
        let mut jac = DMatrix::zeros(m, n + m);
        model
            .inverse_dynamics_jacobian(&mut ws, &x, &u, &mut tau, &mut jac)
            .unwrap();
        let mut plain = vec![0.0; m];
        model.inverse_dynamics(&mut ws, &x, &u, &mut plain).unwrap();
        for j in 0..m {
            assert!((tau[j] - plain[j]).abs() <= 1e-12 * (1.0 + plain[j].abs()));
        }
        let shifted = |c: usize, h: f64| {
            let (mut xs, mut us) = (x.clone(), u.clone());
            if c < n {
                xs[c] += h;
            } else {
                us[c - n] += h;
            }
            (xs, us)
        };
        let scale = jac.amax();
        for c in 0..n + m {
            let h = 1e-6;
            let (xp, up) = shifted(c, h);
            let (xm, um) = shifted(c, -h);
            let (mut tp, mut tm) = (vec![0.0; m], vec![0.0; m]);
            let mut ws2 = model.workspace();
            model.inverse_dynamics(&mut ws2, &xp, &up, &mut tp).unwrap();
            model.inverse_dynamics(&mut ws2, &xm, &um, &mut tm).unwrap();
            for j in 0..m {
                let fd = (tp[j] - tm[j]) / (2.0 * h);
                assert!(
                    (jac[(j, c)] - fd).abs() <= 1e-6 * scale,
                    "∂τ_{j}/∂{c}: {} vs {fd}",
                    jac[(j, c)]
                );
            }
        }
        let weights = [0.7, -1.3];
        let mut hess = DMatrix::zeros(n + m, n + m);
        model
            .inverse_dynamics_hessian(&mut ws, &x, &u, &weights, &mut hess)
            .unwrap();
        let hscale = hess.amax();
        assert!(hscale > 0.0);
        for c in 0..n + m {
            let h = 1e-5;
            let (xp, up) = shifted(c, h);
            let (xm, um) = shifted(c, -h);
            let (mut jp, mut jm) = (DMatrix::zeros(m, n + m), DMatrix::zeros(m, n + m));
            let mut t = vec![0.0; m];
            model
                .inverse_dynamics_jacobian(&mut ws, &xp, &up, &mut t, &mut jp)
                .unwrap();
            model
                .inverse_dynamics_jacobian(&mut ws, &xm, &um, &mut t, &mut jm)
                .unwrap();
            for r in 0..n + m {
                let fd: f64 = (0..m)
                    .map(|j| weights[j] * (jp[(j, r)] - jm[(j, r)]) / (2.0 * h))
                    .sum();
                assert!(
                    (hess[(r, c)] - fd).abs() <= 1e-5 * hscale,
                    "H[{r},{c}]: {} vs {fd}",
                    hess[(r, c)]
                );
            }
        }
    }
}
