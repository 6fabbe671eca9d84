//! Forward sensitivities of the state with respect to the knot values, and from them the
//! gradient and the exact Hessian of J.
//!
//! With u(t) = Σ_k U_k ∂u/∂U_k(t) linear in the knot values, S_k(t) = ∂x(t)/∂U_k solves the
//! linearised state equation along the trajectory,
//!
//! Ṡ_k = (∂f/∂x) S_k + (∂f/∂u) δu_k(t),  S_k(0) = 0,  δu_k = ∂u/∂U_k,
//!
//! one n-vector per unknown, all sharing the matrix ∂f/∂x: CVODE integrates them as one system
//! of dimension n·K whose Newton matrix is block diagonal with one repeated block
//! ([`flex_cvode::LinearSolver::BlockDiagonal`]). With L = ½xᵀQx + ½uᵀRu, Φ = ½x_eᵀPx_e and
//! H = L + pᵀf the Hamiltonian (p the costate of thesis eq. 3.5–3.6), J's derivatives are
//!
//! ∂J/∂U_k = ∫ (S_kᵀ Q x + δu_kᵀ R u) dt + S_k(T)ᵀ P x_e,
//! ∂²J/∂U_k∂U_l = ∫ z_kᵀ ∇²H z_l dt + S_k(T)ᵀ P S_l(T),  z_k = (S_k, δu_k),
//!
//! with ∇²H = diag(Q, R) + ∇²(pᵀf) (the second-order sensitivity formula of optimal control;
//! the second derivatives of the trajectory drop out through the costate). Without the pᵀf
//! term this is the Gauss–Newton matrix of J's sums of squares (strain, final state) plus the
//! exact, constant Hessian of the Inputs term; the term is the curvature the residuals' own
//! nonlinearity adds, which on these problems is what bends the low-cost valley (it is
//! proportional to the costate, i.e. to how much vibration is left, but the Inputs term's
//! curvature γT³ ∫φ² is smaller still).

use crate::input::{JointInput, KnotInput};
use crate::problem::Problem;
use crate::simulate::SimError;
use crate::spline::{Spline, SplineBasis, SplineError};
use flex_cvode::{CallbackError, LinearSolver, OdeSolver, OdeSystem, Options, Solution};
use flex_multibody::Workspace;
use nalgebra::DMatrix;

/// The input directions δu_k = ∂u/∂U_k of every unknown k (knot-major: k = knot·channels + c),
/// from the cardinal splines of the knot grid.
#[derive(Debug, Clone)]
pub struct UnitDirections {
    cardinals: Vec<Spline>,
    /// ∂u_j/∂(channel c), row-major channels × joints.
    weights: Vec<f64>,
    channels: usize,
    joints: usize,
}

impl UnitDirections {
    /// The unit directions of `input`'s parameterisation on `basis`.
    pub fn new(
        problem: &Problem,
        input: &KnotInput,
        basis: &SplineBasis,
    ) -> Result<Self, SplineError> {
        let channels = KnotInput::channels_of(problem, input.mode());
        let joints = problem.model.n_rigid();
        let cardinals = (0..basis.knot_count())
            .map(|k| basis.cardinal_spline(k))
            .collect::<Result<Vec<_>, _>>()?;
        let mut weights = vec![0.0; channels * joints];
        for c in 0..channels {
            for j in 0..joints {
                weights[c * joints + j] = input.joint_weight(j, c);
            }
        }
        Ok(UnitDirections {
            cardinals,
            weights,
            channels,
            joints,
        })
    }

    /// The number of unknowns K.
    pub fn count(&self) -> usize {
        self.cardinals.len() * self.channels
    }

    /// The number of knots N (the cardinal splines).
    pub fn knots(&self) -> usize {
        self.cardinals.len()
    }

    /// δu_k(t) for every k into `out[k·m + j]` (m joints; rad/s² per unit of U_k); `phi` is
    /// scratch of length [`UnitDirections::knots`].
    pub fn eval(&self, t: f64, phi: &mut [f64], out: &mut [f64]) {
        let (ch, m) = (self.channels, self.joints);
        for (p, s) in phi.iter_mut().zip(&self.cardinals) {
            *p = s.eval(t).u;
        }
        for (knot, &p) in phi.iter().enumerate() {
            for c in 0..ch {
                let k = knot * ch + c;
                for j in 0..m {
                    out[k * m + j] = p * self.weights[c * m + j];
                }
            }
        }
    }
}

/// The K forward sensitivities as one ODE of dimension n·K (block k = S_k) along a stored
/// forward solution.
pub struct SensitivityOde<'a, I: JointInput> {
    problem: &'a Problem,
    input: &'a I,
    directions: &'a UnitDirections,
    forward: &'a Solution,
    ws: Workspace,
    x: Vec<f64>,
    u: Vec<f64>,
    f: Vec<f64>,
    fx: DMatrix<f64>,
    fu: DMatrix<f64>,
    du: Vec<f64>,
    phi: Vec<f64>,
    /// The time `fx`, `fu` were linearised at, and the time of `du`: the Newton iterations of
    /// one step call the right-hand side again at the same t (1.2–1.3 calls per step on the
    /// testbed), where A(t), B(t) and δu(t), which depend on t alone, are those of the last call.
    linearised_at: Option<f64>,
    directions_at: Option<f64>,
}

impl<'a, I: JointInput> SensitivityOde<'a, I> {
    /// The sensitivities of `problem`'s state along `forward` (driven by `input`) to the
    /// unknowns of `directions`.
    pub fn new(
        problem: &'a Problem,
        input: &'a I,
        directions: &'a UnitDirections,
        forward: &'a Solution,
    ) -> Self {
        let (n, m) = (problem.model.n_state(), problem.model.n_rigid());
        SensitivityOde {
            problem,
            input,
            directions,
            forward,
            ws: problem.workspace(),
            x: vec![0.0; n],
            u: vec![0.0; m],
            f: vec![0.0; n],
            fx: DMatrix::zeros(n, n),
            fu: DMatrix::zeros(n, m),
            du: vec![0.0; m * directions.count()],
            phi: vec![0.0; directions.knots()],
            linearised_at: None,
            directions_at: None,
        }
    }

    fn linearise(&mut self, t: f64) -> Result<(), CallbackError> {
        if self.linearised_at == Some(t) {
            return Ok(());
        }
        self.linearised_at = None;
        self.forward.eval(t, &mut self.x);
        self.input.accel(t, &mut self.u);
        self.problem
            .model
            .state_jacobians_elastic(
                &mut self.ws,
                &self.x,
                &self.u,
                &mut self.f,
                &mut self.fx,
                &mut self.fu,
            )
            .map_err(|e| CallbackError::Fatal(e.to_string()))?;
        self.linearised_at = Some(t);
        Ok(())
    }
}

impl<I: JointInput> OdeSystem for SensitivityOde<'_, I> {
    fn dim(&self) -> usize {
        self.problem.model.n_state() * self.directions.count()
    }

    fn rhs(&mut self, t: f64, y: &[f64], ydot: &mut [f64]) -> Result<(), CallbackError> {
        self.linearise(t)?;
        if self.directions_at != Some(t) {
            self.directions.eval(t, &mut self.phi, &mut self.du);
            self.directions_at = Some(t);
        }
        let (n, m) = (self.fx.nrows(), self.fu.ncols());
        let nc = n / 2;
        for (k, (s, sd)) in y.chunks_exact(n).zip(ydot.chunks_exact_mut(n)).enumerate() {
            let du = &self.du[k * m..(k + 1) * m];
            // The kinematic rows are exact copies: q̇ rows take the rate entries, the joint
            // acceleration rows the input direction; only the elastic rows need ∂f/∂x.
            sd[..nc].copy_from_slice(&s[nc..]);
            sd[nc..nc + m].copy_from_slice(du);
            for r in nc + m..n {
                let mut v = 0.0;
                for c in 0..n {
                    v += self.fx[(r, c)] * s[c];
                }
                for c in 0..m {
                    v += self.fu[(r, c)] * du[c];
                }
                sd[r] = v;
            }
        }
        Ok(())
    }

    /// The block ∂f/∂x (the system is block diagonal with it).
    fn jacobian(
        &mut self,
        t: f64,
        _y: &[f64],
        _fy: &[f64],
        jac: &mut [f64],
    ) -> Result<(), CallbackError> {
        self.linearise(t)?;
        jac.copy_from_slice(self.fx.as_slice());
        Ok(())
    }
}

/// CVODE settings for the sensitivities of `problem` with `count` unknowns: the forward
/// simulation's method settings and tolerances (the sensitivities have the state's units per
/// unit of U, of the same order on these problems), Adams–Newton, and the block-diagonal
/// solver.
pub fn sensitivity_options(problem: &Problem) -> Options {
    let mut o = crate::simulate::method_options(problem, flex_cvode::Method::AdamsNewton);
    o.linear_solver = LinearSolver::BlockDiagonal {
        block: problem.model.n_state(),
    };
    o
}

/// Integrates the sensitivities from S(0) = 0 along `forward`, by `integrator` (CVODE with
/// [`sensitivity_options`] in the optimiser; any [`OdeSolver`]).
pub fn sensitivities<I: JointInput, O: OdeSolver>(
    problem: &Problem,
    input: &I,
    directions: &UnitDirections,
    forward: &Solution,
    integrator: &mut O,
) -> Result<Solution, SimError> {
    let mut ode = SensitivityOde::new(problem, input, directions, forward);
    let y0 = vec![0.0; ode.dim()];
    Ok(integrator.solve(&mut ode, 0.0, &y0, problem.task.duration)?)
}

/// J's gradient and Hessian at one point, from the forward sensitivities (module docs), and
/// their parts: J = ½|r|² + Inputs with the residuals r of the Strain and Final terms.
#[derive(Debug, Clone)]
pub struct Derivatives {
    /// ∂J/∂U (length K).
    pub gradient: Vec<f64>,
    /// ∂²J/∂U² (K × K, symmetric): exact with the costate term, Gauss–Newton without it.
    pub hessian: DMatrix<f64>,
    /// The residuals' part of the gradient, J_rᵀ r = ∫ S_eᵀ Q x_e dt + S(T)ᵀ P x_e.
    pub residual_gradient: Vec<f64>,
    /// The Gauss–Newton matrix of the residuals, J_rᵀ J_r = ∫ S_eᵀ Q S_e dt + S(T)ᵀ P S(T).
    pub gauss_newton: DMatrix<f64>,
    /// The Inputs term's Hessian, γT³ ∫ δu_kᵀ δu_l dt (constant for a knot grid).
    pub inputs: DMatrix<f64>,
    /// The Hessian of the other terms (the limits' penalty: running costs and knot terms),
    /// included in `hessian`.
    pub others: DMatrix<f64>,
}

/// Per-node accumulation shared by [`derivatives`] and [`residual_gradient`]: S_k's elastic
/// rows at t into `sv` and Q S_k into `qs`.
struct NodeScratch {
    x: Vec<f64>,
    sv: Vec<f64>,
    qs: DMatrix<f64>,
}

impl NodeScratch {
    fn new(problem: &Problem, k: usize) -> Self {
        let (n, s) = (problem.model.n_state(), problem.model.n_elastic());
        NodeScratch {
            x: vec![0.0; n],
            sv: vec![0.0; n * k],
            qs: DMatrix::zeros(s, k),
        }
    }

    /// x(t) and S(t) from the solutions, Q S_k into `qs`; returns ∫-weight-free J_rᵀ r at t
    /// added into `g` with weight `wt`.
    fn residual_at(
        &mut self,
        problem: &Problem,
        forward: &Solution,
        sens: &Solution,
        t: f64,
        wt: f64,
        g: &mut [f64],
    ) {
        let n = problem.model.n_state();
        let el = problem.elastic_range();
        let s = el.len();
        let q = &problem.q_strain;
        forward.eval(t, &mut self.x);
        sens.eval(t, &mut self.sv);
        for (k, gk) in g.iter_mut().enumerate() {
            let sk = &self.sv[k * n..(k + 1) * n];
            let mut v = 0.0;
            for a in 0..s {
                let mut qa = 0.0;
                for b in 0..s {
                    qa += q[(a, b)] * sk[el.start + b];
                }
                self.qs[(a, k)] = qa;
                v += qa * self.x[el.start + a];
            }
            *gk += wt * v;
        }
    }
}

/// S(T)ᵀ P x_e(T) added into `g`, for the final state `xt` and sensitivities `st` (n·K).
fn add_final_residual(problem: &Problem, st: &[f64], xt: &[f64], g: &mut [f64]) {
    let n = problem.model.n_state();
    let mut pxe = vec![0.0; n];
    problem.final_cost_gradient(xt, &mut pxe);
    for (k, gk) in g.iter_mut().enumerate() {
        *gk += st[k * n..(k + 1) * n]
            .iter()
            .zip(&pxe)
            .map(|(a, b)| a * b)
            .sum::<f64>();
    }
}

/// J_r(U)ᵀ r(U') — the residuals of the trajectory `trial` (at other knot values U') against
/// the sensitivities `sens` at U: for a second-order correction, which needs how far r(U') is
/// from its linearisation at U along the directions the Jacobian spans.
pub fn residual_gradient(
    problem: &Problem,
    sens: &Solution,
    trial: &Solution,
    count: usize,
    nodes: &[(f64, f64)],
) -> Vec<f64> {
    let mut g = vec![0.0; count];
    let mut sc = NodeScratch::new(problem, count);
    for &(t, wt) in nodes {
        sc.residual_at(problem, trial, sens, t, wt, &mut g);
    }
    add_final_residual(problem, sens.final_state(), trial.final_state(), &mut g);
    g
}

/// The Inputs term's Hessian γT³ ∫ δu_kᵀ δu_l dt (K × K) for `directions`: constant for a
/// knot grid and mode (u is linear in U), exact with Gauss nodes within the knot intervals.
pub fn inputs_hessian(
    problem: &Problem,
    directions: &UnitDirections,
    nodes: &[(f64, f64)],
) -> DMatrix<f64> {
    let m = problem.model.n_rigid();
    let kk = directions.count();
    let mut du = vec![0.0; m * kk];
    let mut phi = vec![0.0; directions.knots()];
    // Rows √w δu_k(t)ᵀ for every node and joint: the Hessian is r·AᵀA.
    let mut a = DMatrix::<f64>::zeros(nodes.len() * m, kk);
    for (i, &(t, wt)) in nodes.iter().enumerate() {
        directions.eval(t, &mut phi, &mut du);
        let sw = wt.sqrt();
        for k in 0..kk {
            for j in 0..m {
                a[(i * m + j, k)] = sw * du[k * m + j];
            }
        }
    }
    let mut h = a.transpose() * a;
    h *= problem.r_weight;
    h
}

/// Node chunks of [`derivatives`]' quadrature, processed in parallel.
const DERIVATIVE_CHUNKS: usize = 8;

/// One chunk's share of [`derivatives`]' integrals.
struct NodeTerms {
    gauss_newton: DMatrix<f64>,
    second: Option<DMatrix<f64>>,
}

/// The integrals of [`derivatives`] over the nodes `nodes`: with Q = V Λ Vᵀ (Q is only
/// semi-definite: the hinges carry no strain), the rows √(w_t λ_a) v_aᵀ S_e(t) make a matrix A
/// whose AᵀA is ∫ S_eᵀ Q S_e dt; the second-order term is Zᵀ Y with the stacked z_k(t) in Z and
/// w_t W(t) z_k(t) in Y.
fn node_terms<I: JointInput>(
    problem: &Problem,
    input: &I,
    forward: &Solution,
    sens: &Solution,
    backward: Option<&Solution>,
    nodes: &[(f64, f64)],
    directions: &UnitDirections,
) -> Result<NodeTerms, SimError> {
    let model = &problem.model;
    let (n, m) = (model.n_state(), model.n_rigid());
    let kk = directions.count();
    let el = problem.elastic_range();
    let eig = problem.q_strain.clone().symmetric_eigen();
    // The strain directions with their weights (zero eigenvalues dropped).
    let qdirs: Vec<(f64, Vec<f64>)> = (0..el.len())
        .filter(|&a| eig.eigenvalues[a] > 0.0)
        .map(|a| {
            (
                eig.eigenvalues[a],
                eig.eigenvectors.column(a).iter().copied().collect(),
            )
        })
        .collect();
    let nq = qdirs.len();
    let nn = nodes.len();
    let mut ws = problem.workspace();
    let mut a = DMatrix::<f64>::zeros(nn * nq, kk);
    let nz = n + m;
    let (mut z, mut y) = match backward {
        Some(_) => (
            DMatrix::<f64>::zeros(nn * nz, kk),
            DMatrix::<f64>::zeros(nn * nz, kk),
        ),
        None => (DMatrix::zeros(0, 0), DMatrix::zeros(0, 0)),
    };
    let (mut x, mut p, mut u) = (vec![0.0; n], vec![0.0; n], vec![0.0; m]);
    let mut sv = vec![0.0; n * kk];
    let mut du = vec![0.0; m * kk];
    let mut phi = vec![0.0; directions.knots()];
    let mut w = DMatrix::<f64>::zeros(nz, nz);
    let mut wz = vec![0.0; nz];
    for (i, &(t, wt)) in nodes.iter().enumerate() {
        forward.eval(t, &mut x);
        sens.eval(t, &mut sv);
        for (qi, (lam, v)) in qdirs.iter().enumerate() {
            let scale = (wt * lam).sqrt();
            for k in 0..kk {
                let sk = &sv[k * n + el.start..k * n + el.end];
                let vs: f64 = v.iter().zip(sk).map(|(a, b)| a * b).sum();
                a[(i * nq + qi, k)] = scale * vs;
            }
        }
        if let Some(bwd) = backward {
            bwd.eval(t, &mut p);
            input.accel(t, &mut u);
            directions.eval(t, &mut phi, &mut du);
            model.hamiltonian_hessian(&mut ws, &x, &u, &p, &mut w)?;
            for k in 0..kk {
                for r in 0..n {
                    z[(i * nz + r, k)] = sv[k * n + r];
                }
                for j in 0..m {
                    z[(i * nz + n + j, k)] = du[k * m + j];
                }
                for r in 0..nz {
                    let mut v = 0.0;
                    for c in 0..nz {
                        v += w[(r, c)] * z[(i * nz + c, k)];
                    }
                    wz[r] = v;
                }
                for r in 0..nz {
                    y[(i * nz + r, k)] = wt * wz[r];
                }
            }
        }
    }
    Ok(NodeTerms {
        gauss_newton: a.transpose() * &a,
        second: backward.map(|_| z.transpose() * y),
    })
}

/// Assembles [`Derivatives`] by quadrature at `nodes` (t, weight; s) along the forward
/// solution, the sensitivities and, for the exact Hessian, the costate `backward`; `inputs` is
/// [`inputs_hessian`] on the same nodes and `values` the knot values U (the Inputs gradient is
/// exactly `inputs`·U). The nodes must integrate the piecewise-cubic inputs' products exactly
/// (Gauss nodes within the knot intervals, as [`SplineBasis::composite_nodes`] gives) and
/// resolve the arm's oscillations.
///
/// The integrals are formed as matrix products: with Q = V Λ Vᵀ (Q is only semi-definite: the
/// hinges carry no strain), the rows √(w_t λ_a) v_aᵀ S_e(t) of all nodes make a matrix A whose
/// AᵀA is ∫ S_eᵀ Q S_e dt; the second-order term is Zᵀ Y with the stacked z_k(t) in Z and
/// w_t W(t) z_k(t) in Y.
#[allow(clippy::too_many_arguments)]
pub fn derivatives<I: JointInput + Sync>(
    problem: &Problem,
    input: &I,
    forward: &Solution,
    sens: &Solution,
    backward: Option<&Solution>,
    nodes: &[(f64, f64)],
    gradient_nodes: &[(f64, f64)],
    inputs: &DMatrix<f64>,
    values: &[f64],
    directions: &UnitDirections,
) -> Result<Derivatives, SimError> {
    use rayon::prelude::*;
    let n = problem.model.n_state();
    let kk = directions.count();
    // A fixed partition of the nodes (not one per thread), summed in order: the same bits for
    // any number of threads.
    let chunk = nodes.len().div_ceil(DERIVATIVE_CHUNKS).max(1);
    let parts = nodes
        .par_chunks(chunk)
        .map(|c| node_terms(problem, input, forward, sens, backward, c, directions))
        .collect::<Result<Vec<_>, _>>()?;
    let mut gn = DMatrix::<f64>::zeros(kk, kk);
    let mut second = backward.map(|_| DMatrix::<f64>::zeros(kk, kk));
    for p in parts {
        gn += p.gauss_newton;
        if let (Some(s), Some(ps)) = (&mut second, p.second) {
            *s += ps;
        }
    }
    // The residuals' gradient on the finer gradient nodes: near a minimum it is the small
    // difference of J_rᵀr and the Inputs gradient, each much larger, so it needs the accuracy
    // of the costate's projection (three panels per period) rather than the Hessian's.
    let g_res = residual_gradient(problem, sens, forward, kk, gradient_nodes);
    // The final-state terms.
    let st = sens.final_state();
    let sm = DMatrix::from_column_slice(n, kk, st);
    gn += sm.transpose() * (&problem.p * &sm);
    let mut hessian = &gn + inputs;
    if let Some(second) = second {
        hessian += (&second + second.transpose()) * 0.5;
    }
    let uv = nalgebra::DVector::from_column_slice(values);
    let g_in = inputs * uv;
    let mut gradient: Vec<f64> = g_res.iter().zip(g_in.iter()).map(|(a, b)| a + b).collect();
    let mut others = DMatrix::zeros(kk, kk);
    if !problem.path_terms().is_empty() {
        let gp = path_gradient(problem, input, forward, sens, gradient_nodes, directions)?;
        for (g, p) in gradient.iter_mut().zip(gp) {
            *g += p;
        }
        let parts = nodes
            .par_chunks(chunk)
            .map(|c| path_hessian(problem, input, forward, sens, c, directions))
            .collect::<Result<Vec<_>, _>>()?;
        for p in parts {
            others += p;
        }
        hessian += &others;
    }
    Ok(Derivatives {
        gradient,
        hessian,
        residual_gradient: g_res,
        gauss_newton: gn,
        inputs: inputs.clone(),
        others,
    })
}

/// The running costs' ([`crate::terms::PathTerm`]) part of ∂J/∂U, ∫ (∂L/∂x S_k + ∂L/∂u δu_k) dt,
/// by the quadrature `nodes`.
fn path_gradient<I: JointInput>(
    problem: &Problem,
    input: &I,
    forward: &Solution,
    sens: &Solution,
    nodes: &[(f64, f64)],
    directions: &UnitDirections,
) -> Result<Vec<f64>, SimError> {
    let model = &problem.model;
    let (n, m) = (model.n_state(), model.n_rigid());
    let kk = directions.count();
    let mut ws = problem.workspace();
    let (mut x, mut u) = (vec![0.0; n], vec![0.0; m]);
    let (mut gx, mut gu) = (vec![0.0; n], vec![0.0; m]);
    let mut sv = vec![0.0; n * kk];
    let mut du = vec![0.0; m * kk];
    let mut phi = vec![0.0; directions.knots()];
    let mut g = vec![0.0; kk];
    for &(t, wt) in nodes {
        forward.eval(t, &mut x);
        input.accel(t, &mut u);
        gx.fill(0.0);
        gu.fill(0.0);
        let mut any = false;
        for term in problem.path_terms() {
            any |= term.gradient(model, &mut ws, &x, &u, &mut gx, &mut gu)?;
        }
        if !any {
            continue;
        }
        sens.eval(t, &mut sv);
        directions.eval(t, &mut phi, &mut du);
        for k in 0..kk {
            let sx: f64 = (0..n).map(|r| gx[r] * sv[k * n + r]).sum();
            let su: f64 = (0..m).map(|j| gu[j] * du[k * m + j]).sum();
            g[k] += wt * (sx + su);
        }
    }
    Ok(g)
}

/// The running costs' part of ∂²J/∂U² over `nodes`: ∫ z_kᵀ ∇²L z_l dt, z_k = (S_k, δu_k).
fn path_hessian<I: JointInput>(
    problem: &Problem,
    input: &I,
    forward: &Solution,
    sens: &Solution,
    nodes: &[(f64, f64)],
    directions: &UnitDirections,
) -> Result<DMatrix<f64>, SimError> {
    let model = &problem.model;
    let (n, m) = (model.n_state(), model.n_rigid());
    let kk = directions.count();
    let nz = n + m;
    let mut ws = problem.workspace();
    let (mut x, mut u) = (vec![0.0; n], vec![0.0; m]);
    let mut sv = vec![0.0; n * kk];
    let mut du = vec![0.0; m * kk];
    let mut phi = vec![0.0; directions.knots()];
    let mut w = DMatrix::<f64>::zeros(nz, nz);
    let mut z = DMatrix::<f64>::zeros(nz, kk);
    let mut h = DMatrix::<f64>::zeros(kk, kk);
    for &(t, wt) in nodes {
        forward.eval(t, &mut x);
        input.accel(t, &mut u);
        w.fill(0.0);
        let mut any = false;
        for term in problem.path_terms() {
            any |= term.hessian(model, &mut ws, &x, &u, &mut w)?;
        }
        if !any {
            continue;
        }
        sens.eval(t, &mut sv);
        directions.eval(t, &mut phi, &mut du);
        for k in 0..kk {
            for r in 0..n {
                z[(r, k)] = sv[k * n + r];
            }
            for j in 0..m {
                z[(n + j, k)] = du[k * m + j];
            }
        }
        let wz = &w * &z;
        h.gemm_tr(wt, &z, &wz, 1.0);
    }
    // Symmetric up to rounding.
    Ok((&h + h.transpose()) * 0.5)
}
