//! Static equilibrium under gravity: the deflection an arm rests in at given joint angles.
//!
//! At rest (q̇ = 0, q̈ = 0) the elastic rows of the equations of motion (thesis eq. 2.14) reduce
//! to G(q_e) = K q_e + h_e(q_r, q_e, 0) = 0, h_e the generalised gravity force. Newton's method
//! solves it with the exact Jacobian K + ∂h_e/∂q_e, one dual-number pass of the elastic rows per
//! elastic coordinate (the same passes `natural_modes` uses for gravity's stiffness).

use crate::dynamics::{
    check_len, cholesky_solve_in_place, elastic_mass_and_residual, DynamicsError,
};
use crate::kinematics::elastic_frames;
use crate::model::Model;
use crate::workspace::Workspace;
use nalgebra::{DMatrix, DVector};
use num_dual::Dual64;

/// Newton stops once a step changes q_e by at most this fraction of its largest entry: with
/// quadratic convergence the step before was ≲ 1e-6, so the result is accurate to rounding.
const NEWTON_TOL: f64 = 1e-12;

/// Newton steps before giving up: a converging iteration from q_e = 0 takes 3–6 on the
/// benchmark arms; more means the sag is beyond the iteration's reach (or there is none).
const MAX_NEWTON: usize = 50;

/// Preallocated scratch of the iteration (one per workspace).
#[derive(Debug, Clone)]
pub(crate) struct Scratch {
    q: Vec<Dual64>,
    qd: Vec<Dual64>,
    u: Vec<Dual64>,
    jac: DMatrix<f64>,
    rhs: DVector<f64>,
    dr: DMatrix<f64>,
    col: DVector<f64>,
}

impl Scratch {
    pub(crate) fn new(model: &Model) -> Self {
        let (m, s) = (model.n_rigid(), model.n_elastic());
        let zero = Dual64::from(0.0);
        Scratch {
            q: vec![zero; m + s],
            qd: vec![zero; m + s],
            u: vec![zero; m],
            jac: DMatrix::zeros(s, s),
            rhs: DVector::zeros(s),
            dr: DMatrix::zeros(s, m),
            col: DVector::zeros(s),
        }
    }
}

/// h_e(q_r, q_e, 0) with the dual part seeded on coordinate `seed` (None: no seed) into
/// `ws.ad.rhs_e`.
fn gravity_force(model: &Model, ws: &mut Workspace, seed: Option<usize>) {
    let e = &mut ws.eq;
    if let Some(i) = seed {
        e.q[i].eps = 1.0;
    }
    ws.ad.set_coords(&e.q, &e.qd);
    elastic_frames(model, &mut ws.ad, Some(&e.u));
    elastic_mass_and_residual(model, &mut ws.ad, true);
    if let Some(i) = seed {
        e.q[i].eps = 0.0;
    }
}

/// G = K q_e + h_e into `ws.eq.rhs` and its Jacobian ∂G/∂q_e into `ws.eq.jac`, at the
/// coordinates in `ws.eq.q`.
fn residual_and_jacobian(model: &Model, ws: &mut Workspace) {
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let k = model.stiffness();
    for b in 0..s {
        gravity_force(model, ws, Some(m + b));
        for a in 0..s {
            ws.eq.jac[(a, b)] = k[(a, b)] + ws.ad.rhs_e[a].eps;
            if b == 0 {
                let mut g = ws.ad.rhs_e[a].re;
                for c in 0..s {
                    g += k[(a, c)] * ws.eq.q[m + c].re;
                }
                ws.eq.rhs[a] = g;
            }
        }
    }
}

impl Model {
    /// The static equilibrium under gravity at joint angles `q_r` (rad): the elastic
    /// coordinates q_e (length s) with K q_e + h_e(q_r, q_e, 0) = 0, by Newton's method from the
    /// guess in `qe` (zeros, or a nearby equilibrium), written back into `qe`. Without gravity,
    /// or where gravity does not load the elastic coordinates (the benchmarks' start and goal
    /// configurations), it is q_e = 0 exactly.
    ///
    /// Fails with [`DynamicsError::NoEquilibrium`] when the linearised system is not positive
    /// definite on the way (the arm buckles) or the iteration does not converge.
    pub fn static_equilibrium(
        &self,
        ws: &mut Workspace,
        q_r: &[f64],
        qe: &mut [f64],
    ) -> Result<(), DynamicsError> {
        let (m, s) = (self.n_rigid(), self.n_elastic());
        check_len("joint angles", q_r.len(), m)?;
        check_len("elastic coordinates", qe.len(), s)?;
        if q_r.iter().chain(qe.iter()).any(|v| !v.is_finite()) {
            return Err(DynamicsError::NonFinite("equilibrium guess"));
        }
        if s == 0 {
            return Ok(());
        }
        if self.gravity.norm() == 0.0 {
            qe.fill(0.0);
            return Ok(());
        }
        for i in 0..m {
            ws.eq.q[i] = Dual64::from(q_r[i]);
        }
        for _ in 0..MAX_NEWTON {
            for a in 0..s {
                ws.eq.q[m + a] = Dual64::from(qe[a]);
            }
            residual_and_jacobian(self, ws);
            if ws.eq.rhs.iter().all(|&g| g == 0.0) {
                return Ok(());
            }
            ws.eq.rhs.neg_mut();
            let Scratch { jac, rhs, .. } = &mut ws.eq;
            cholesky_solve_in_place(jac, rhs).map_err(|_| {
                DynamicsError::NoEquilibrium(
                    "the stiffness with gravity's is not positive definite: the arm buckles".into(),
                )
            })?;
            let mut step: f64 = 0.0;
            for a in 0..s {
                qe[a] += rhs[a];
                step = step.max(rhs[a].abs());
            }
            let size = qe.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            if !size.is_finite() {
                break;
            }
            if step <= NEWTON_TOL * size {
                return Ok(());
            }
        }
        Err(DynamicsError::NoEquilibrium(format!(
            "Newton's iteration did not converge in {MAX_NEWTON} steps"
        )))
    }

    /// ∂q_e*/∂q_r (s × m, m/rad and rad/rad) of the static equilibrium q_e* = `qe` at joint
    /// angles `q_r`, into `out`: −(K + ∂h_e/∂q_e)⁻¹ ∂h_e/∂q_r, exactly (dual numbers).
    pub fn equilibrium_sensitivity(
        &self,
        ws: &mut Workspace,
        q_r: &[f64],
        qe: &[f64],
        out: &mut DMatrix<f64>,
    ) -> Result<(), DynamicsError> {
        let (m, s) = (self.n_rigid(), self.n_elastic());
        check_len("joint angles", q_r.len(), m)?;
        check_len("elastic coordinates", qe.len(), s)?;
        check_len("sensitivity rows", out.nrows(), s)?;
        check_len("sensitivity columns", out.ncols(), m)?;
        out.fill(0.0);
        if s == 0 || self.gravity.norm() == 0.0 {
            return Ok(());
        }
        for i in 0..m {
            ws.eq.q[i] = Dual64::from(q_r[i]);
        }
        for a in 0..s {
            ws.eq.q[m + a] = Dual64::from(qe[a]);
        }
        for j in 0..m {
            gravity_force(self, ws, Some(j));
            for a in 0..s {
                ws.eq.dr[(a, j)] = ws.ad.rhs_e[a].eps;
            }
        }
        residual_and_jacobian(self, ws);
        let Scratch { jac, dr, col, .. } = &mut ws.eq;
        // Factor once (the first solve), then reuse the factor for the other columns.
        for j in 0..m {
            for a in 0..s {
                col[a] = -dr[(a, j)];
            }
            if j == 0 {
                cholesky_solve_in_place(jac, col).map_err(|_| {
                    DynamicsError::NoEquilibrium(
                        "the stiffness with gravity's is not positive definite".into(),
                    )
                })?;
            } else {
                crate::dynamics::cholesky_substitute(jac, col);
            }
            for a in 0..s {
                out[(a, j)] = col[a];
            }
        }
        Ok(())
    }
}
