//! The public evaluation interface: a [`Workspace`] (per-thread scratch, Pinocchio's `Data`)
//! and the dynamics queries on [`Model`].

use crate::adjoint;
use crate::dynamics::{self, check_len, mass_and_bias, DynamicsError};
use crate::kinematics::{self, frames, Data};
use crate::model::Model;
use nalgebra::{DMatrix, DVector, RealField, Vector3};
use num_dual::Dual64;

/// Scratch space for evaluating one [`Model`]: one `f64` workspace and one dual-number workspace
/// for exact forward-mode Jacobians. Create it once per thread with [`Model::workspace`]; no
/// evaluation allocates.
#[derive(Debug, Clone)]
pub struct Workspace {
    pub(crate) f: Data<f64>,
    pub(crate) ad: Data<Dual64>,
    xd: Vec<Dual64>,
    ud: Vec<Dual64>,
    forces: Vec<f64>,
    /// q̈ and the virtual velocity (0, M_ee⁻¹ p_q̇e) of [`Model::state_jacobian_transpose_product`].
    qdd: Vec<f64>,
    w_virt: Vec<f64>,
    /// The same and the costate, on dual numbers, for the directional derivatives of
    /// [`Model::costate_products_tangent`].
    qdd_ad: Vec<Dual64>,
    w_virt_ad: Vec<Dual64>,
    pd: Vec<Dual64>,
    out_ad: Vec<Dual64>,
    /// Scratch of [`Model::hamiltonian_hessian`].
    hess: HessianScratch,
    /// Scratch of the static-equilibrium Newton iteration (`equilibrium`).
    pub(crate) eq: crate::equilibrium::Scratch,
    /// The joint torques on dual numbers ([`Model::inverse_dynamics_jacobian`]).
    pub(crate) tau_ad: Vec<Dual64>,
    /// Hyper-dual scratch of [`Model::inverse_dynamics_hessian`], made at its first call.
    pub(crate) hyper: Option<Box<crate::torque::HyperScratch>>,
}

/// Unit directions and the columns they give, for [`Model::hamiltonian_hessian`].
#[derive(Debug, Clone, Default)]
struct HessianScratch {
    dx: Vec<f64>,
    du: Vec<f64>,
    dp: Vec<f64>,
    out: Vec<f64>,
    col: Vec<f64>,
    out_u: Vec<f64>,
    col_u: Vec<f64>,
}

/// The energies of a configuration and motion, J.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Energy {
    /// Kinetic energy ½ q̇ᵀ M(q) q̇.
    pub kinetic: f64,
    /// Strain energy of the beams ½ q_eᵀ K_s q_e (the vibration measure of the objective).
    pub strain: f64,
    /// Energy stored in virtual-hinge springs.
    pub hinge: f64,
    /// Gravitational potential −Σ m g·r (zero at the inertial origin).
    pub gravity: f64,
}

impl Energy {
    /// Kinetic + strain + hinge + gravity, J.
    pub fn total(&self) -> f64 {
        self.kinetic + self.strain + self.hinge + self.gravity
    }
}

impl Workspace {
    /// The dual-number state, input, torque and kinematic scratch, borrowed together.
    pub(crate) fn dual_parts(
        &mut self,
    ) -> (
        &mut [Dual64],
        &mut [Dual64],
        &mut [Dual64],
        &mut Data<Dual64>,
    ) {
        (&mut self.xd, &mut self.ud, &mut self.tau_ad, &mut self.ad)
    }
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl Model {
    /// A workspace sized for this model.
    pub fn workspace(&self) -> Workspace {
        Workspace {
            f: Data::new(self),
            ad: Data::new(self),
            xd: vec![Dual64::from(0.0); self.n_state()],
            ud: vec![Dual64::from(0.0); self.n_rigid()],
            forces: vec![0.0; self.n_coords()],
            qdd: vec![0.0; self.n_coords()],
            w_virt: vec![0.0; self.n_coords()],
            qdd_ad: vec![Dual64::from(0.0); self.n_coords()],
            w_virt_ad: vec![Dual64::from(0.0); self.n_coords()],
            pd: vec![Dual64::from(0.0); self.n_state()],
            out_ad: vec![Dual64::from(0.0); self.n_state()],
            hess: HessianScratch {
                dx: vec![0.0; self.n_state()],
                du: vec![0.0; self.n_rigid()],
                dp: vec![0.0; self.n_state()],
                out: vec![0.0; self.n_state()],
                col: vec![0.0; self.n_state()],
                out_u: vec![0.0; self.n_rigid()],
                col_u: vec![0.0; self.n_rigid()],
            },
            eq: crate::equilibrium::Scratch::new(self),
            tau_ad: vec![Dual64::from(0.0); self.n_rigid()],
            hyper: None,
        }
    }

    fn check_state(&self, x: &[f64], u: &[f64]) -> Result<(), DynamicsError> {
        check_len("state", x.len(), self.n_state())?;
        check_len("input", u.len(), self.n_rigid())?;
        if !all_finite(x) {
            return Err(DynamicsError::NonFinite("state"));
        }
        if !all_finite(u) {
            return Err(DynamicsError::NonFinite("input"));
        }
        Ok(())
    }

    fn check_coords(&self, q: &[f64], qd: &[f64]) -> Result<(), DynamicsError> {
        check_len("q", q.len(), self.n_coords())?;
        check_len("q̇", qd.len(), self.n_coords())?;
        if !all_finite(q) || !all_finite(qd) {
            return Err(DynamicsError::NonFinite("coordinates"));
        }
        Ok(())
    }

    /// Mass matrix M(q) and nonlinear terms h(q, q̇) (Coriolis, centrifugal and gravity; the
    /// elastic force K q_e is not part of h), partitioned as in eq. (2.13–2.14) with the m joint
    /// coordinates first. Units: kg, kg·m, kg·m² entries; h in N, N·m.
    pub fn mass_and_nonlinear<'w>(
        &self,
        ws: &'w mut Workspace,
        q: &[f64],
        qd: &[f64],
    ) -> Result<(&'w DMatrix<f64>, &'w DVector<f64>), DynamicsError> {
        self.check_coords(q, qd)?;
        ws.f.set_coords(q, qd);
        mass_and_bias(self, &mut ws.f);
        Ok((&ws.f.mass, &ws.f.h))
    }

    /// The state derivative ẋ = f(x, u) of eq. (2.15–2.16): x = (q_r, q_e, q̇_r, q̇_e), u = q̈_r
    /// (rad/s², one per joint; a locked joint has u = 0 and q̇ = 0).
    pub fn state_derivative(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
    ) -> Result<(), DynamicsError> {
        self.check_state(x, u)?;
        check_len("ẋ", xdot.len(), self.n_state())?;
        // Only M's and h's elastic rows enter f: about a third less work than the full pass.
        dynamics::elastic_state_derivative(self, &mut ws.f, x, u)?;
        xdot.copy_from_slice(&ws.f.xdot);
        if !all_finite(xdot) {
            return Err(DynamicsError::NonFinite("state derivative"));
        }
        Ok(())
    }

    /// Exact Jacobians ∂f/∂x (n × n) and ∂f/∂u (n × m) by forward-mode automatic
    /// differentiation (one dual-number pass per column), also writing f into `xdot`.
    pub fn state_jacobians(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        fx: &mut DMatrix<f64>,
        fu: &mut DMatrix<f64>,
    ) -> Result<(), DynamicsError> {
        check_len("∂f/∂u rows", fu.nrows(), self.n_state())?;
        check_len("∂f/∂u columns", fu.ncols(), self.n_rigid())?;
        self.jacobian_columns(ws, x, u, xdot, fx, Some(fu))
    }

    /// ∂f/∂x alone (n × n), exact as in [`Model::state_jacobians`] but without the m passes for
    /// ∂f/∂u: what the Newton iterations of the forward solve and of the costate (eq. 3.10)
    /// need.
    pub fn state_jacobian_x(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        fx: &mut DMatrix<f64>,
    ) -> Result<(), DynamicsError> {
        self.jacobian_columns(ws, x, u, xdot, fx, None)
    }

    /// One dual-number pass per column of ∂f/∂x, and of ∂f/∂u when `fu` is given.
    fn jacobian_columns(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        fx: &mut DMatrix<f64>,
        mut fu: Option<&mut DMatrix<f64>>,
    ) -> Result<(), DynamicsError> {
        self.check_state(x, u)?;
        let (n, m) = (self.n_state(), self.n_rigid());
        check_len("ẋ", xdot.len(), n)?;
        check_len("∂f/∂x rows", fx.nrows(), n)?;
        check_len("∂f/∂x columns", fx.ncols(), n)?;
        for i in 0..n {
            ws.xd[i] = Dual64::from(x[i]);
        }
        for i in 0..m {
            ws.ud[i] = Dual64::from(u[i]);
        }
        let columns = if fu.is_some() { n + m } else { n };
        for col in 0..columns {
            if col < n {
                ws.xd[col].eps = 1.0;
            } else {
                ws.ud[col - n].eps = 1.0;
            }
            dynamics::state_derivative(self, &mut ws.ad, &ws.xd, &ws.ud)?;
            for r in 0..n {
                let v = ws.ad.xdot[r];
                if col < n {
                    fx[(r, col)] = v.eps;
                } else if let Some(fu) = fu.as_deref_mut() {
                    fu[(r, col - n)] = v.eps;
                }
                if col == 0 {
                    xdot[r] = v.re;
                }
            }
            if col < n {
                ws.xd[col].eps = 0.0;
            } else {
                ws.ud[col - n].eps = 0.0;
            }
        }
        let fu_finite = fu.is_none_or(|fu| fu.iter().all(|v| v.is_finite()));
        if !all_finite(xdot) || !fx.iter().all(|v| v.is_finite()) || !fu_finite {
            return Err(DynamicsError::NonFinite("Jacobian"));
        }
        Ok(())
    }

    /// (∂f/∂x)ᵀ p for a costate p (length n) at state x and input u, into `out` (length n),
    /// exactly and without forming ∂f/∂x; also writes f(x, u) into `xdot`. The kinematic rows
    /// contribute p_q to the rate entries; the elastic rows g = q̈_e contribute
    /// −∇ₓ[wᵀ r_e(q, q̇, q̈)] with w = M_ee⁻¹ p_q̇e (see the `adjoint` module), by one
    /// hand-written reverse-mode sweep of that scalar: about the cost of a few evaluations of f,
    /// where ∂f/∂x costs 2n dual-number passes of f.
    pub fn state_jacobian_transpose_product(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        xdot: &mut [f64],
        out: &mut [f64],
    ) -> Result<(), DynamicsError> {
        self.check_state(x, u)?;
        let (m, s) = (self.n_rigid(), self.n_elastic());
        let nc = m + s;
        check_len("costate", p.len(), 2 * nc)?;
        check_len("ẋ", xdot.len(), 2 * nc)?;
        check_len("output", out.len(), 2 * nc)?;
        if !all_finite(p) {
            return Err(DynamicsError::NonFinite("costate"));
        }
        state_costate_product(self, &mut ws.f, x, u, p, &mut ws.qdd, &mut ws.w_virt, out)?;
        xdot.copy_from_slice(&ws.f.xdot);
        if !all_finite(xdot) || !all_finite(out) {
            return Err(DynamicsError::NonFinite("costate derivative"));
        }
        Ok(())
    }

    /// (∂f/∂u)ᵀ p for a costate p (length n) at state x, into `out` (length m), analytically:
    /// f's joint-acceleration rows are u itself and its elastic rows are
    /// −M_ee⁻¹(M_reᵀ u + h_e + K q_e), so (∂f/∂u)ᵀ p = p_q̇r − M_re M_ee⁻¹ p_q̇e: M_ee from the
    /// elastic partial velocities, and M_re w as the joint torques of the accelerations w by one
    /// recursive Newton–Euler pass (`dynamics::joint_coupling`), instead of m dual-number passes
    /// or the M_er block.
    pub fn input_jacobian_transpose_product(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        p: &[f64],
        out: &mut [f64],
    ) -> Result<(), DynamicsError> {
        let (m, s) = (self.n_rigid(), self.n_elastic());
        let nc = m + s;
        check_len("state", x.len(), 2 * nc)?;
        check_len("costate", p.len(), 2 * nc)?;
        check_len("output", out.len(), m)?;
        if !all_finite(x) || !all_finite(p) {
            return Err(DynamicsError::NonFinite("state or costate"));
        }
        input_costate_product(self, &mut ws.f, x, p, out)
    }

    /// The state equation and its directional derivative (the tangent of a forward
    /// sensitivity): f(x, u) into `xdot` and ∂f/∂x δx + ∂f/∂u δu into `dxdot` (both length n),
    /// by one dual-number pass of the state equation carrying the direction (`dx`, length n;
    /// `du`, length m, rad/s²). Exact; about the cost of two evaluations of f.
    #[allow(clippy::too_many_arguments)]
    pub fn state_tangent(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        dx: &[f64],
        du: &[f64],
        xdot: &mut [f64],
        dxdot: &mut [f64],
    ) -> Result<(), DynamicsError> {
        self.check_state(x, u)?;
        let n = self.n_state();
        check_len("δx", dx.len(), n)?;
        check_len("δu", du.len(), self.n_rigid())?;
        check_len("ẋ", xdot.len(), n)?;
        check_len("δẋ", dxdot.len(), n)?;
        if !all_finite(dx) || !all_finite(du) {
            return Err(DynamicsError::NonFinite("direction"));
        }
        for i in 0..n {
            ws.xd[i] = Dual64::new(x[i], dx[i]);
        }
        for (j, (&a, &b)) in u.iter().zip(du).enumerate() {
            ws.ud[j] = Dual64::new(a, b);
        }
        dynamics::elastic_state_derivative(self, &mut ws.ad, &ws.xd, &ws.ud)?;
        for i in 0..n {
            xdot[i] = ws.ad.xdot[i].re;
            dxdot[i] = ws.ad.xdot[i].eps;
        }
        if !all_finite(xdot) || !all_finite(dxdot) {
            return Err(DynamicsError::NonFinite("state tangent"));
        }
        Ok(())
    }

    /// (∂f/∂x)ᵀ p into `out` and its directional derivative along (δx, δu, δp) into `dout`:
    /// (∂f/∂x)ᵀ δp + ∂/∂(x, u)[(∂f/∂x)ᵀ p]·(δx, δu) — the right-hand side of the second-order
    /// adjoint (the costate's tangent) that Hessian-vector products of J need. The reverse
    /// sweep of [`Model::state_jacobian_transpose_product`] run once on dual numbers (forward
    /// over reverse): exact, about three of its f64 cost. Lengths: x, p, δx, δp, out, dout n;
    /// u, δu m.
    #[allow(clippy::too_many_arguments)]
    pub fn state_jacobian_transpose_product_tangent(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        dx: &[f64],
        du: &[f64],
        dp: &[f64],
        out: &mut [f64],
        dout: &mut [f64],
    ) -> Result<(), DynamicsError> {
        self.check_state(x, u)?;
        let n = self.n_state();
        for (what, v) in [("costate", p), ("δx", dx), ("δp", dp)] {
            check_len(what, v.len(), n)?;
            if !all_finite(v) {
                return Err(DynamicsError::NonFinite(what));
            }
        }
        check_len("δu", du.len(), self.n_rigid())?;
        check_len("output", out.len(), n)?;
        check_len("output tangent", dout.len(), n)?;
        if !all_finite(du) {
            return Err(DynamicsError::NonFinite("δu"));
        }
        for i in 0..n {
            ws.xd[i] = Dual64::new(x[i], dx[i]);
            ws.pd[i] = Dual64::new(p[i], dp[i]);
        }
        for (j, (&a, &b)) in u.iter().zip(du).enumerate() {
            ws.ud[j] = Dual64::new(a, b);
        }
        state_costate_product(
            self,
            &mut ws.ad,
            &ws.xd,
            &ws.ud,
            &ws.pd,
            &mut ws.qdd_ad,
            &mut ws.w_virt_ad,
            &mut ws.out_ad,
        )?;
        for i in 0..n {
            out[i] = ws.out_ad[i].re;
            dout[i] = ws.out_ad[i].eps;
        }
        if !all_finite(out) || !all_finite(dout) {
            return Err(DynamicsError::NonFinite("costate tangent"));
        }
        Ok(())
    }

    /// (∂f/∂u)ᵀ p into `out` (length m) and its directional derivative along (δx, δp) into
    /// `dout`: (∂f/∂u)ᵀ δp + ∂/∂x[(∂f/∂u)ᵀ p]·δx (f is affine in u, so there is no δu term).
    /// [`Model::input_jacobian_transpose_product`] on dual numbers; exact.
    #[allow(clippy::too_many_arguments)]
    pub fn input_jacobian_transpose_product_tangent(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        p: &[f64],
        dx: &[f64],
        dp: &[f64],
        out: &mut [f64],
        dout: &mut [f64],
    ) -> Result<(), DynamicsError> {
        let (n, m) = (self.n_state(), self.n_rigid());
        for (what, v) in [("state", x), ("costate", p), ("δx", dx), ("δp", dp)] {
            check_len(what, v.len(), n)?;
            if !all_finite(v) {
                return Err(DynamicsError::NonFinite(what));
            }
        }
        check_len("output", out.len(), m)?;
        check_len("output tangent", dout.len(), m)?;
        for i in 0..n {
            ws.xd[i] = Dual64::new(x[i], dx[i]);
            ws.pd[i] = Dual64::new(p[i], dp[i]);
        }
        input_costate_product(self, &mut ws.ad, &ws.xd, &ws.pd, &mut ws.out_ad[..m])?;
        for j in 0..m {
            out[j] = ws.out_ad[j].re;
            dout[j] = ws.out_ad[j].eps;
        }
        if !all_finite(out) || !all_finite(dout) {
            return Err(DynamicsError::NonFinite("input costate tangent"));
        }
        Ok(())
    }

    /// ∂f/∂x (n × n) and ∂f/∂u (n × m) from n + m tangents of the elastic rows
    /// ([`Model::state_tangent`]), also writing f into `xdot`: the same exact Jacobians as
    /// [`Model::state_jacobians`] up to rounding, about 2.5 times cheaper (the elastic rows alone
    /// instead of the whole mass matrix in every pass). For the forward sensitivities, which
    /// need both at every right-hand side; the state's Newton iteration keeps
    /// [`Model::state_jacobian_x`], whose rounding its tuned step counts were measured with.
    pub fn state_jacobians_elastic(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        fx: &mut DMatrix<f64>,
        fu: &mut DMatrix<f64>,
    ) -> Result<(), DynamicsError> {
        self.check_state(x, u)?;
        let (n, m) = (self.n_state(), self.n_rigid());
        check_len("ẋ", xdot.len(), n)?;
        check_len("∂f/∂x rows", fx.nrows(), n)?;
        check_len("∂f/∂x columns", fx.ncols(), n)?;
        check_len("∂f/∂u rows", fu.nrows(), n)?;
        check_len("∂f/∂u columns", fu.ncols(), m)?;
        for i in 0..n {
            ws.xd[i] = Dual64::from(x[i]);
        }
        for j in 0..m {
            ws.ud[j] = Dual64::from(u[j]);
        }
        for col in 0..n + m {
            if col < n {
                ws.xd[col].eps = 1.0;
            } else {
                ws.ud[col - n].eps = 1.0;
            }
            dynamics::elastic_state_derivative(self, &mut ws.ad, &ws.xd, &ws.ud)?;
            for r in 0..n {
                let v = ws.ad.xdot[r];
                if col < n {
                    fx[(r, col)] = v.eps;
                } else {
                    fu[(r, col - n)] = v.eps;
                }
                if col == 0 {
                    xdot[r] = v.re;
                }
            }
            if col < n {
                ws.xd[col].eps = 0.0;
            } else {
                ws.ud[col - n].eps = 0.0;
            }
        }
        if !all_finite(xdot)
            || !fx.iter().all(|v| v.is_finite())
            || !fu.iter().all(|v| v.is_finite())
        {
            return Err(DynamicsError::NonFinite("Jacobian"));
        }
        Ok(())
    }

    /// The Hessian W = ∇²_{(x,u)} (pᵀ f) ((n + m) × (n + m), x first) of the costate-weighted
    /// state equation at (x, u, p), into `w`: the second-order part of the Hamiltonian's
    /// Hessian, which the exact Hessian of J contracts with the forward sensitivities. Column j
    /// is the tangent of ((∂f/∂x)ᵀp, (∂f/∂u)ᵀp) along the j-th unit vector
    /// ([`Model::state_jacobian_transpose_product_tangent`] and
    /// [`Model::input_jacobian_transpose_product_tangent`]); the u–u block is zero since f is
    /// affine in u. Exact (forward over reverse).
    pub fn hamiltonian_hessian(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        w: &mut DMatrix<f64>,
    ) -> Result<(), DynamicsError> {
        let (n, m) = (self.n_state(), self.n_rigid());
        check_len("W rows", w.nrows(), n + m)?;
        check_len("W columns", w.ncols(), n + m)?;
        // The scratch vectors leave the workspace for the calls that borrow it.
        let mut sc = std::mem::take(&mut ws.hess);
        let result = (|| {
            sc.dx.fill(0.0);
            sc.du.fill(0.0);
            sc.dp.fill(0.0);
            for j in 0..n + m {
                if j < n {
                    sc.dx[j] = 1.0;
                } else {
                    sc.du[j - n] = 1.0;
                }
                self.state_jacobian_transpose_product_tangent(
                    ws,
                    x,
                    u,
                    p,
                    &sc.dx,
                    &sc.du,
                    &sc.dp,
                    &mut sc.out,
                    &mut sc.col,
                )?;
                for i in 0..n {
                    w[(i, j)] = sc.col[i];
                }
                if j < n {
                    self.input_jacobian_transpose_product_tangent(
                        ws,
                        x,
                        p,
                        &sc.dx,
                        &sc.dp,
                        &mut sc.out_u,
                        &mut sc.col_u,
                    )?;
                    sc.dx[j] = 0.0;
                } else {
                    sc.col_u.fill(0.0);
                    sc.du[j - n] = 0.0;
                }
                for i in 0..m {
                    w[(n + i, j)] = sc.col_u[i];
                }
            }
            Ok(())
        })();
        ws.hess = sc;
        result
    }

    /// Torque-driven forward dynamics: q̈ (length m + s) from joint torques τ (N·m, length m),
    /// solving the full system M q̈ = [τ; 0] − h − [0; K q_e + D q̇_e] (for the experiment
    /// plant).
    pub fn forward_dynamics(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
        qdd: &mut [f64],
    ) -> Result<(), DynamicsError> {
        check_len("τ", tau.len(), self.n_rigid())?;
        let mut forces = std::mem::take(&mut ws.forces);
        forces.fill(0.0);
        forces[..tau.len()].copy_from_slice(tau);
        let r = self.forward_dynamics_with_forces(ws, q, qd, &forces, qdd);
        ws.forces = forces;
        r
    }

    /// Forward dynamics under generalised forces Q (length m + s): joint torques (N·m) first,
    /// then forces on the elastic coordinates (N on deflections, N·m on slopes and hinges), e.g.
    /// a plant's own structural damping −C q̇_e on top of the model's. Solves
    /// M q̈ = Q − h − [0; K q_e + D q̇_e].
    pub fn forward_dynamics_with_forces(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        qd: &[f64],
        forces: &[f64],
        qdd: &mut [f64],
    ) -> Result<(), DynamicsError> {
        self.check_coords(q, qd)?;
        check_len("generalised forces", forces.len(), self.n_coords())?;
        check_len("q̈", qdd.len(), self.n_coords())?;
        if !all_finite(forces) {
            return Err(DynamicsError::NonFinite("forces"));
        }
        dynamics::forward_dynamics(self, &mut ws.f, q, qd, forces)?;
        qdd.copy_from_slice(ws.f.rhs_full.as_slice());
        if !all_finite(qdd) {
            return Err(DynamicsError::NonFinite("accelerations"));
        }
        Ok(())
    }

    /// Inverse dynamics, eq. (2.13): the joint torques τ = M_rr u + M_re q̈_e + h_r (N·m) that
    /// produce joint accelerations u in state x, with q̈_e from eq. (2.16).
    pub fn inverse_dynamics(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        tau: &mut [f64],
    ) -> Result<(), DynamicsError> {
        self.check_state(x, u)?;
        check_len("τ", tau.len(), self.n_rigid())?;
        // The one formula of τ (crate::torque), on f64 here, on dual numbers for its derivatives.
        crate::torque::torques(self, &mut ws.f, x, u, tau)?;
        if !all_finite(tau) {
            return Err(DynamicsError::NonFinite("torque"));
        }
        Ok(())
    }

    /// Kinetic, strain, hinge and gravitational energy at (q, q̇), J.
    pub fn energy(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        qd: &[f64],
    ) -> Result<Energy, DynamicsError> {
        self.check_coords(q, qd)?;
        let n = self.n_coords();
        let m = self.n_rigid();
        ws.f.set_coords(q, qd);
        mass_and_bias(self, &mut ws.f);
        let d = &ws.f;
        let mut kinetic = 0.0;
        for i in 0..n {
            for j in 0..n {
                kinetic += 0.5 * qd[i] * d.mass[(i, j)] * qd[j];
            }
        }
        let qe = &q[m..];
        let quad = |k: &DMatrix<f64>| {
            let mut e = 0.0;
            for a in 0..qe.len() {
                for b in 0..qe.len() {
                    e += 0.5 * qe[a] * k[(a, b)] * qe[b];
                }
            }
            e
        };
        let strain = quad(self.strain_stiffness());
        let hinge = quad(self.stiffness()) - strain;
        let g = self.gravity;
        let mut gravity = 0.0;
        if g.norm() > 0.0 {
            for b in &self.bodies {
                let p = d.pos[b.frame] + d.rot[b.frame] * b.com;
                gravity -= b.mass * g.dot(&p);
            }
            for p in &self.points {
                let w: f64 = p.shape.iter().map(|&(i, cf)| q[i] * cf).sum();
                let r = d.pos[p.frame] + d.rot[p.frame] * (p.axial + p.bend * w);
                gravity -= p.mass * g.dot(&r);
            }
        }
        Ok(Energy {
            kinetic,
            strain,
            hinge,
            gravity,
        })
    }

    /// World position (m) of the tip of link `link` (the deflected beam tip for a flexible link).
    pub fn link_tip_position(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        link: usize,
    ) -> Result<Vector3<f64>, DynamicsError> {
        if link >= self.n_rigid() {
            return Err(DynamicsError::Index {
                what: "link",
                index: link,
                len: self.n_rigid(),
            });
        }
        self.pose_frames(ws, q)?;
        let (frame, off) = self.link_tip[link];
        Ok(dynamics::point_in_frame(&ws.f, frame, &off))
    }

    /// World position (m) of joint `joint`'s origin: the point its axis passes through, the
    /// root of its link.
    pub fn joint_position(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        joint: usize,
    ) -> Result<Vector3<f64>, DynamicsError> {
        let frame = self
            .frames
            .iter()
            .position(|f| matches!(f.motion, crate::model::Motion::Revolute { coord, .. } if coord == joint))
            .filter(|_| joint < self.n_rigid())
            .ok_or(DynamicsError::Index {
                what: "joint",
                index: joint,
                len: self.n_rigid(),
            })?;
        self.pose_frames(ws, q)?;
        Ok(ws.f.pos[frame])
    }

    /// The shape of link `link` at configuration q as world points (m), for drawing: its
    /// joint's origin, then for a rigid link its tip, for a flexible link `beam_points` (≥ 2)
    /// points of the deflected beam axis from root to tip (the root is off the joint when a
    /// hinge has a radius).
    pub fn link_polyline(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        link: usize,
        beam_points: usize,
    ) -> Result<Vec<Vector3<f64>>, DynamicsError> {
        let mut out = vec![self.joint_position(ws, q, link)?];
        match self.beams.iter().position(|b| b.link == link) {
            Some(beam) => {
                let length = self.beams[beam].fem.length;
                let n = beam_points.max(2);
                for k in 0..n {
                    let x = length * k as f64 / (n - 1) as f64;
                    out.push(self.beam_point_position(ws, q, beam, x)?);
                }
            }
            None => out.push(self.link_tip_position(ws, q, link)?),
        }
        Ok(out)
    }

    /// World position (m) of the point at distance `x` (m) along beam `beam`'s (deflected) axis.
    pub fn beam_point_position(
        &self,
        ws: &mut Workspace,
        q: &[f64],
        beam: usize,
        x: f64,
    ) -> Result<Vector3<f64>, DynamicsError> {
        check_len("q", q.len(), self.n_coords())?;
        let b = self.beams.get(beam).ok_or(DynamicsError::Index {
            what: "beam",
            index: beam,
            len: self.beams.len(),
        })?;
        let first = b.first_coord;
        let qb = &q[first..first + b.n_coords()];
        if !(0.0..=b.fem.length).contains(&x) {
            return Err(DynamicsError::OutOfRange {
                what: "position along the beam (m)",
                value: x,
                min: 0.0,
                max: b.fem.length,
            });
        }
        self.pose_frames(ws, q)?;
        let w = b.deflection(x, qb)?;
        Ok(dynamics::point_in_frame(
            &ws.f,
            b.root_frame,
            &(b.dir * x + b.bend * w),
        ))
    }

    /// Frame poses at configuration q (rates zero), for position queries; allocates nothing.
    fn pose_frames(&self, ws: &mut Workspace, q: &[f64]) -> Result<(), DynamicsError> {
        check_len("q", q.len(), self.n_coords())?;
        if !all_finite(q) {
            return Err(DynamicsError::NonFinite("coordinates"));
        }
        ws.f.q.copy_from_slice(q);
        ws.f.qd.fill(0.0);
        frames(self, &mut ws.f);
        Ok(())
    }
}

/// (∂f/∂x)ᵀ p into `out` and f into `d.xdot` (see [`Model::state_jacobian_transpose_product`]),
/// generic over the scalar so that dual numbers carrying a direction in x, u and p give its
/// directional derivative (forward over reverse). `qdd` and `w_virt` are scratch of length m + s.
#[allow(clippy::too_many_arguments)]
fn state_costate_product<S: RealField + Copy>(
    model: &Model,
    d: &mut Data<S>,
    x: &[S],
    u: &[S],
    p: &[S],
    qdd: &mut [S],
    w_virt: &mut [S],
    out: &mut [S],
) -> Result<(), DynamicsError> {
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let nc = m + s;
    // f, leaving M_ee's factor (all that w = M_ee⁻¹ p_q̇e needs) and the frames' motion under
    // q̈ = (u, 0) with the elastic partial velocities.
    dynamics::elastic_state_derivative(model, d, x, u)?;
    if s == 0 {
        // Only f_q = q̇ depends on x: its transpose moves p_q onto the rate entries.
        out[..nc].fill(S::zero());
        out[nc..].copy_from_slice(&p[..nc]);
        return Ok(());
    }
    for a in 0..s {
        d.rhs_e[a] = p[nc + m + a];
    }
    dynamics::solve_with_elastic_factor(d);
    qdd[..m].copy_from_slice(u);
    qdd[m..].copy_from_slice(&d.xdot[nc + m..]);
    w_virt[..m].fill(S::zero());
    for a in 0..s {
        w_virt[m + a] = d.rhs_e[a];
    }
    // The forward sweep of the virtual power: the frames' motion at the true q̈ and under the
    // virtual rates, by linearity from what f left (no second kinematic pass).
    kinematics::add_elastic_motion(model, d, &qdd[m..], &w_virt[m..]);
    let (q_bar, qd_bar) = out.split_at_mut(nc);
    adjoint::virtual_power_gradient(model, d, qdd, w_virt, q_bar, qd_bar);
    // (∂f/∂x)ᵀp = [−∇_q s; p_q − ∇_q̇ s]
    for i in 0..nc {
        q_bar[i] = -q_bar[i];
        qd_bar[i] = p[i] - qd_bar[i];
    }
    Ok(())
}

/// (∂f/∂u)ᵀ p into `out` (see [`Model::input_jacobian_transpose_product`]), generic over the
/// scalar as [`state_costate_product`].
fn input_costate_product<S: RealField + Copy>(
    model: &Model,
    d: &mut Data<S>,
    x: &[S],
    p: &[S],
    out: &mut [S],
) -> Result<(), DynamicsError> {
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let nc = m + s;
    if s == 0 {
        out.copy_from_slice(&p[nc..nc + m]);
        return Ok(());
    }
    d.set_coords(&x[..nc], &x[nc..]);
    // Only M_ee and M_re w enter, both from the poses and the elastic partial velocities.
    kinematics::elastic_frames(model, d, None);
    dynamics::elastic_mass_and_residual(model, d, false);
    for a in 0..s {
        d.rhs_e[a] = p[nc + m + a];
    }
    dynamics::cholesky_solve_in_place(&mut d.mee, &mut d.rhs_e)?;
    let w = std::mem::replace(&mut d.rhs_e, DVector::zeros(0));
    dynamics::joint_coupling(model, d, w.as_slice(), out);
    d.rhs_e = w;
    for j in 0..m {
        out[j] = p[nc + j] - out[j];
    }
    Ok(())
}
