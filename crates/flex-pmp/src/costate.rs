//! The costate of the PMP (thesis §2.3.4, eq. 3.5–3.6 and 3.10), integrated backward in time:
//!
//! ṗ = −∂H/∂x = −Q x − (∂f/∂x)ᵀ p,  p(T) = P x_e,
//!
//! with H = ½ xᵀQx + ½ uᵀRu + pᵀ f(x, u), plus the running costs of
//! [`crate::terms::PathTerm`]s in H (their ∂L/∂x in ṗ, their ∂L/∂u in ∂H/∂u). The state is
//! read from the forward solution's dense output; the Newton iteration gets the exact costate
//! Jacobian −(∂f/∂x)ᵀ.

use crate::input::JointInput;
use crate::problem::Problem;
use crate::simulate::SimError;
use flex_cvode::{CallbackError, OdeSolver, OdeSystem, Solution};
use flex_multibody::Workspace;
use nalgebra::DMatrix;

/// The costate equation along a stored forward trajectory.
pub struct CostateOde<'a, I: JointInput> {
    problem: &'a Problem,
    input: &'a I,
    forward: &'a Solution,
    ws: Workspace,
    x: Vec<f64>,
    u: Vec<f64>,
    xdot: Vec<f64>,
    qx: Vec<f64>,
    /// Scratch for the running costs' ∂L/∂u, not used here.
    gu: Vec<f64>,
    fx: DMatrix<f64>,
}

impl<'a, I: JointInput> CostateOde<'a, I> {
    /// The costate equation of `problem` along `forward` (the state under `input`).
    pub fn new(problem: &'a Problem, input: &'a I, forward: &'a Solution) -> Self {
        let (n, m) = (problem.model.n_state(), problem.model.n_rigid());
        CostateOde {
            problem,
            input,
            forward,
            ws: problem.workspace(),
            x: vec![0.0; n],
            u: vec![0.0; m],
            xdot: vec![0.0; n],
            qx: vec![0.0; n],
            gu: vec![0.0; m],
            fx: DMatrix::zeros(n, n),
        }
    }

    /// ∂f/∂x at time t along the forward trajectory.
    fn linearise(&mut self, t: f64) -> Result<(), CallbackError> {
        self.forward.eval(t, &mut self.x);
        self.input.accel(t, &mut self.u);
        self.problem
            .model
            .state_jacobian_x(&mut self.ws, &self.x, &self.u, &mut self.xdot, &mut self.fx)
            .map_err(|e| CallbackError::Fatal(e.to_string()))
    }
}

impl<I: JointInput> OdeSystem for CostateOde<'_, I> {
    fn dim(&self) -> usize {
        self.problem.model.n_state()
    }

    fn rhs(&mut self, t: f64, p: &[f64], pdot: &mut [f64]) -> Result<(), CallbackError> {
        self.forward.eval(t, &mut self.x);
        self.input.accel(t, &mut self.u);
        // (∂f/∂x)ᵀ p without forming ∂f/∂x: ~2n cheap dual passes instead of 2n passes of f.
        self.problem
            .model
            .state_jacobian_transpose_product(
                &mut self.ws,
                &self.x,
                &self.u,
                p,
                &mut self.xdot,
                pdot,
            )
            .map_err(|e| CallbackError::Fatal(e.to_string()))?;
        self.problem.strain_rate_gradient(&self.x, &mut self.qx);
        // The other running costs' −∂L/∂x (their ∂L/∂u goes to the Hamiltonian).
        for term in self.problem.path_terms() {
            term.gradient(
                &self.problem.model,
                &mut self.ws,
                &self.x,
                &self.u,
                &mut self.qx,
                &mut self.gu,
            )
            .map_err(|e| CallbackError::Fatal(e.to_string()))?;
        }
        for (pd, q) in pdot.iter_mut().zip(&self.qx) {
            *pd = -(*pd + q);
        }
        Ok(())
    }

    fn jacobian(
        &mut self,
        t: f64,
        _p: &[f64],
        _fp: &[f64],
        jac: &mut [f64],
    ) -> Result<(), CallbackError> {
        self.linearise(t)?;
        let n = self.fx.nrows();
        for j in 0..n {
            for i in 0..n {
                jac[i + j * n] = -self.fx[(j, i)];
            }
        }
        Ok(())
    }
}

/// Integrates the costate from p(T) = P x_e back to t = 0 along `forward`, by `integrator`
/// (CVODE with [`crate::evaluator::costate_options`] in the optimiser; any [`OdeSolver`]).
pub fn costate<I: JointInput, O: OdeSolver>(
    problem: &Problem,
    input: &I,
    forward: &Solution,
    integrator: &mut O,
) -> Result<Solution, SimError> {
    let mut p_t = vec![0.0; problem.model.n_state()];
    problem.final_cost_gradient(forward.final_state(), &mut p_t);
    let mut ode = CostateOde::new(problem, input, forward);
    Ok(integrator.solve(&mut ode, problem.task.duration, &p_t, 0.0)?)
}

/// The Hamiltonian's input gradient along a forward and a backward solution.
pub struct Hamiltonian<'a, I: JointInput> {
    problem: &'a Problem,
    input: &'a I,
    forward: &'a Solution,
    backward: &'a Solution,
    ws: Workspace,
    x: Vec<f64>,
    p: Vec<f64>,
    u: Vec<f64>,
    /// Scratch for the running costs' ∂L/∂x, not used here.
    gx: Vec<f64>,
}

impl<'a, I: JointInput> Hamiltonian<'a, I> {
    /// H along the state `forward` and costate `backward` of `problem` under `input`.
    pub fn new(
        problem: &'a Problem,
        input: &'a I,
        forward: &'a Solution,
        backward: &'a Solution,
    ) -> Self {
        let (n, m) = (problem.model.n_state(), problem.model.n_rigid());
        Hamiltonian {
            problem,
            input,
            forward,
            backward,
            ws: problem.workspace(),
            x: vec![0.0; n],
            p: vec![0.0; n],
            u: vec![0.0; m],
            gx: vec![0.0; n],
        }
    }

    /// ∂H/∂u = R u + (∂f/∂u)ᵀ p at time t (s), one entry per joint, into `out`: the functional
    /// gradient of J with respect to u(t) (thesis eq. 3.17).
    pub fn input_gradient(&mut self, t: f64, out: &mut [f64]) -> Result<(), SimError> {
        self.forward.eval(t, &mut self.x);
        self.backward.eval(t, &mut self.p);
        self.input.accel(t, &mut self.u);
        self.problem
            .model
            .input_jacobian_transpose_product(&mut self.ws, &self.x, &self.p, out)?;
        for (o, u) in out.iter_mut().zip(&self.u) {
            *o += self.problem.r_weight * u;
        }
        // The other running costs' ∂L/∂u.
        for term in self.problem.path_terms() {
            term.gradient(
                &self.problem.model,
                &mut self.ws,
                &self.x,
                &self.u,
                &mut self.gx,
                out,
            )?;
        }
        Ok(())
    }
}
