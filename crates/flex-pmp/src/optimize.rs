//! The PMP trajectory optimiser (thesis ch. 3): J(U) over the knot values of the input splines,
//! its gradient from the costate and the Hamiltonian, BFGS with restart, and knot refinement.

use crate::bfgs::{self, KnownCurvature, Objective, Stop};
use crate::costate::{costate, Hamiltonian};
use crate::input::KnotInput;
pub use crate::input::Mode;
use crate::problem::{Costs, Problem};
use crate::quintic::quintic_knot_accelerations;
use crate::sensitivity::{
    derivatives, sensitivities, sensitivity_options, Derivatives, UnitDirections,
};
use crate::simulate::{costs, integrator_options, simulate, SimError};
use crate::spline::{SplineBasis, SplineError};

/// Gauss points per panel of the exact gradient's quadrature.
const GAUSS_POINTS: usize = 4;
use flex_cvode::{Integrator, Solution};
use flex_multibody::GravityStiffness;
use nalgebra::{DMatrix, DVector};

/// How ∂J/∂U is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum GradientKind {
    /// ∂J/∂U_k = ∫ ∂H/∂u φ_k dt by Gauss quadrature on every knot interval: the gradient of the
    /// discretised objective, exact up to the integration tolerance.
    Exact,
    /// The thesis's approximation (eq. 3.24): ∂J/∂U_k ≈ Δt ∂H/∂u(t_k).
    Thesis,
}

/// The default function tolerance of the last level: stop when 50 iterations ([`FINAL_TOL_WINDOW`])
/// together lowered J by less than 0.1 % (50 · 2e-5). On the benchmark tasks the last level
/// otherwise runs to MAXITERS (300 iterations, 4–5 s) for a further 1–2 % in J, less than the
/// spread of the optimum over round-off-sized changes of the start (docs/performance.md);
/// `flex optimize --tol 1e-6 --tol-window 10` (the BFGS defaults) asks for that polish.
pub const FINAL_TOL: f64 = 2e-5;

/// The window of [`FINAL_TOL`].
pub const FINAL_TOL_WINDOW: usize = 50;

/// The default function tolerance of the coarse levels: stop when 50 iterations
/// ([`COARSE_TOL_WINDOW`]) together lowered J by less than 1 % (50 · 2e-4). Measured on the
/// three benchmark tasks with round-off-sized perturbations of the start, before the last
/// level got [`FINAL_TOL`] (docs/performance.md): median wall times 11.5 → 9.8 s (REMSPATIAL
/// from the Coupling Map), 9.6 → 8.4 s and 12.3 → 9.1 s (testbed tasks 1 and 2), final J
/// within the spread of the strict schedule.
pub const COARSE_TOL: f64 = 2e-4;

/// The window of [`COARSE_TOL`]: long enough that a level is not stopped by the few small
/// steps BFGS often takes before a large one.
pub const COARSE_TOL_WINDOW: usize = 50;

/// Settings of [`optimize`].
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Interior knots of the final solution.
    pub knots: usize,
    pub mode: Mode,
    pub gradient: GradientKind,
    /// BFGS settings for each refinement level.
    pub bfgs: bfgs::Settings,
    /// Solve first with few knots and prolong (thesis §3.2.4); the levels are
    /// `coarse_knots`, r·(N+1) − 1, … below `knots` (r = `refine_ratio`), then `knots`.
    pub refine: bool,
    /// Knots of the first refinement level.
    pub coarse_knots: usize,
    /// Knot intervals multiply by this from one level to the next (≥ 2): N + 1 → r·(N + 1),
    /// so that each level's knots include the previous level's and the prolongation is exact.
    pub refine_ratio: usize,
    /// Iteration limit of every level but the last: a coarse level only has to bring the
    /// solution near the optimum for the next one.
    pub coarse_max_iters: usize,
    /// The function tolerance ([`bfgs::Settings::tol`]) of every level but the last; `None`: the
    /// last level's. A coarse level only has to bring the solution near the next level's
    /// optimum, and on these problems the last hundreds of iterations of a level gain a few per
    /// cent at most (docs/performance.md). Not applied when [`optimize`] starts from the
    /// polynomial on a mirror-symmetric task ([`symmetric_joints`]): there the slow first
    /// progress *is* the escape from the symmetric plateau, and a loose test stops on it.
    pub coarse_tol: Option<f64>,
    /// The window of `coarse_tol` ([`bfgs::Settings::tol_window`]) on every level but the last;
    /// `None`: the last level's.
    pub coarse_tol_window: Option<usize>,
    /// Start each level's dense BFGS from the previous level's inverse Hessian, prolonged
    /// ([`transfer_inverse_hessian`]), instead of afresh: lower optima, more forward solves
    /// (docs/performance.md). Off by default.
    pub transfer_hessian: bool,
}

impl Settings {
    /// Defaults for a task: its knot count, free mode, the exact gradient, dense BFGS stopping at
    /// [`FINAL_TOL`] over [`FINAL_TOL_WINDOW`] iterations, refinement with the coarse levels at
    /// [`COARSE_TOL`].
    pub fn for_problem(problem: &Problem) -> Self {
        Settings {
            knots: problem.task.knots,
            mode: Mode::Free,
            gradient: GradientKind::Exact,
            bfgs: bfgs::Settings {
                tol: FINAL_TOL,
                tol_window: FINAL_TOL_WINDOW,
                ..bfgs::Settings::default()
            },
            refine: true,
            coarse_knots: 15,
            refine_ratio: 2,
            coarse_max_iters: 300,
            coarse_tol: Some(COARSE_TOL),
            coarse_tol_window: Some(COARSE_TOL_WINDOW),
            transfer_hessian: false,
        }
    }

    /// The knot counts of the refinement levels, coarse to fine.
    pub fn levels(&self) -> Vec<usize> {
        let mut levels = Vec::new();
        if self.refine {
            let mut n = self.coarse_knots.max(1);
            let r = self.refine_ratio.max(2);
            while n < self.knots {
                levels.push(n);
                n = r * (n + 1) - 1;
            }
        }
        levels.push(self.knots);
        levels
    }
}

/// A failure of the optimiser.
#[derive(Debug, thiserror::Error)]
pub enum OptimizeError {
    #[error("{0}")]
    Spline(#[from] SplineError),
    #[error("{0}")]
    Sim(#[from] SimError),
    #[error("{0}")]
    Bfgs(String),
}

/// J(U) and ∂J/∂U for one knot grid: a forward solve, the cost quadrature, a backward costate
/// solve and the projection of ∂H/∂u on the spline basis.
pub struct Evaluator<'a> {
    problem: &'a Problem,
    basis: SplineBasis,
    gradient: GradientKind,
    param: KnotInput,
    channels: usize,
    integrator: Integrator,
    costate_integrator: Integrator,
    /// Gauss panels per knot interval for the exact gradient (4 points each).
    panels: usize,
    nodes: Vec<(f64, f64)>,
    samples: Vec<f64>,
    cached: Option<(Vec<f64>, Solution, Costs)>,
    /// The forward sensitivities' integrator and unit directions, made at the first Hessian.
    sens: Option<(Integrator, UnitDirections)>,
    /// The point, sensitivities and derivatives of the last [`Evaluator::derivatives_at`], for
    /// second-order corrections.
    last_derivatives: Option<(Vec<f64>, Solution, Derivatives)>,
    /// Forward solves done so far.
    pub evaluations: usize,
    /// Forward + backward solves with a gradient.
    pub gradients: usize,
}

impl<'a> Evaluator<'a> {
    /// An evaluator with `knots` interior knots.
    pub fn new(
        problem: &'a Problem,
        knots: usize,
        mode: Mode,
        gradient: GradientKind,
    ) -> Result<Self, OptimizeError> {
        let basis = SplineBasis::new(problem.task.duration, knots)?;
        let param = KnotInput::zeros(problem, mode, basis.clone())?;
        let channels = KnotInput::channels_of(problem, mode);
        // ∂H/∂u oscillates with the arm's natural frequencies: panels of 4 Gauss points no
        // longer than a third of the highest one's period keep the projection accurate to
        // ~1e-7 even on coarse grids (4-point Gauss error ~ (ωh)⁸/10⁶ per panel).
        let f_max = highest_frequency(problem);
        let panels = (3.0 * basis.spacing() * f_max).ceil().max(1.0) as usize;
        let nodes = basis.composite_nodes(panels, GAUSS_POINTS)?;
        let integrator = Integrator::new(problem.model.n_state(), integrator_options(problem))
            .map_err(SimError::from)?;
        let costate_integrator = Integrator::new(problem.model.n_state(), costate_options(problem))
            .map_err(SimError::from)?;
        Ok(Evaluator {
            problem,
            samples: vec![0.0; nodes.len() * channels],
            nodes,
            basis,
            gradient,
            param,
            channels,
            integrator,
            costate_integrator,
            panels,
            cached: None,
            sens: None,
            last_derivatives: None,
            evaluations: 0,
            gradients: 0,
        })
    }

    /// The knot grid.
    pub fn basis(&self) -> &SplineBasis {
        &self.basis
    }

    fn set(&mut self, x: &[f64]) -> Result<(), OptimizeError> {
        Ok(self.param.set_values(x)?)
    }

    /// Simulates at knot values `x` (cached), returning the costs.
    pub fn costs_at(&mut self, x: &[f64]) -> Result<Costs, OptimizeError> {
        if let Some((cx, _, c)) = &self.cached {
            if cx == x {
                return Ok(*c);
            }
        }
        self.set(x)?;
        let sol = simulate(self.problem, &self.param, &mut self.integrator)?;
        self.evaluations += 1;
        let c = costs(self.problem, &sol, &self.param);
        self.cached = Some((x.to_vec(), sol, c));
        Ok(c)
    }

    /// J and ∂J/∂U at `x` into `grad` (knot-major, N × channels).
    pub fn gradient_at(&mut self, x: &[f64], grad: &mut [f64]) -> Result<Costs, OptimizeError> {
        let c = self.costs_at(x)?;
        self.set(x)?;
        let (_, fwd, _) = self.cached.as_ref().expect("costs_at caches the solution");
        let bwd = costate(self.problem, &self.param, fwd, &mut self.costate_integrator)?;
        self.gradients += 1;
        let mut ham = Hamiltonian::new(self.problem, &self.param, fwd, &bwd);
        let m = self.problem.model.n_rigid();
        let mut dh = vec![0.0; m];
        let project = |dh: &[f64], out: &mut [f64], param: &KnotInput, moving: &[usize]| match param
        {
            KnotInput::Free(_) => {
                for (c, &j) in moving.iter().enumerate() {
                    out[c] = dh[j];
                }
            }
            KnotInput::Line(p) => {
                out[0] = dh.iter().zip(p.direction()).map(|(a, b)| a * b).sum();
            }
        };
        let ch = self.channels;
        match self.gradient {
            GradientKind::Exact => {
                for (k, &(t, _)) in self.nodes.iter().enumerate() {
                    ham.input_gradient(t, &mut dh)?;
                    project(
                        &dh,
                        &mut self.samples[k * ch..(k + 1) * ch],
                        &self.param,
                        &self.problem.moving,
                    );
                }
                self.basis.adjoint_from_composite_samples(
                    ch,
                    self.panels,
                    GAUSS_POINTS,
                    &self.samples,
                    grad,
                )?;
            }
            GradientKind::Thesis => {
                let dt = self.basis.spacing();
                for k in 0..self.basis.knot_count() {
                    let t = self.basis.knot_time(k + 1);
                    ham.input_gradient(t, &mut dh)?;
                    project(
                        &dh,
                        &mut grad[k * ch..(k + 1) * ch],
                        &self.param,
                        &self.problem.moving,
                    );
                    grad[k * ch..(k + 1) * ch].iter_mut().for_each(|g| *g *= dt);
                }
            }
        }
        Ok(c)
    }

    /// J, ∂J/∂U and ∂²J/∂U² at `x` from the forward sensitivities (crate::sensitivity): the
    /// exact Hessian if `exact` (one costate solve more), the Gauss–Newton matrix plus the
    /// Inputs term's exact Hessian otherwise. One forward solve (cached), one sensitivity solve
    /// of dimension n·K for the K unknowns, and the quadrature.
    pub fn derivatives_at(
        &mut self,
        x: &[f64],
        exact: bool,
    ) -> Result<(Costs, Derivatives), OptimizeError> {
        let c = self.costs_at(x)?;
        self.set(x)?;
        if self.sens.is_none() {
            let dirs = UnitDirections::new(self.problem, &self.param, &self.basis)?;
            let dim = self.problem.model.n_state() * dirs.count();
            let integ =
                Integrator::new(dim, sensitivity_options(self.problem)).map_err(SimError::from)?;
            self.sens = Some((integ, dirs));
        }
        let (_, fwd, _) = self.cached.as_ref().expect("costs_at caches the solution");
        let (integ, dirs) = self.sens.as_mut().expect("made above");
        let sens = sensitivities(self.problem, &self.param, dirs, fwd, integ)?;
        let bwd = if exact {
            self.gradients += 1;
            Some(costate(
                self.problem,
                &self.param,
                fwd,
                &mut self.costate_integrator,
            )?)
        } else {
            None
        };
        let d = derivatives(
            self.problem,
            &self.param,
            dirs,
            fwd,
            &sens,
            bwd.as_ref(),
            &self.nodes,
        )?;
        self.last_derivatives = Some((x.to_vec(), sens, d.clone()));
        Ok((c, d))
    }

    /// The second-order correction of a step `s` from `x` (the point of the last
    /// [`Evaluator::derivatives_at`]): with J = ½|r|² + Inputs, the part of r(x + s) that its
    /// linearisation at x missed, e = r(x + s) − r(x) − J_r s, pulled back by a Gauss–Newton
    /// step d = −(J_rᵀJ_r + ∇²Inputs)⁻¹ J_rᵀe. One quadrature along the trial's (cached)
    /// trajectory with the sensitivities at x; no new solve but the trial's own.
    pub fn correction_at(&mut self, x: &[f64], s: &[f64]) -> Option<Vec<f64>> {
        let trial: Vec<f64> = x.iter().zip(s).map(|(a, b)| a + b).collect();
        self.costs_at(&trial).ok()?;
        let (lx, sens, d) = self.last_derivatives.as_ref()?;
        if lx.as_slice() != x {
            return None;
        }
        let (cx, fwd, _) = self.cached.as_ref()?;
        if cx != &trial {
            return None;
        }
        let k = d.gradient.len();
        let g_trial =
            crate::sensitivity::residual_gradient(self.problem, sens, fwd, k, &self.nodes);
        let sv = nalgebra::DVector::from_column_slice(s);
        let gs = &d.gauss_newton * &sv;
        let e = nalgebra::DVector::from_iterator(
            k,
            (0..k).map(|i| g_trial[i] - d.residual_gradient[i] - gs[i]),
        );
        let chol = (&d.gauss_newton + &d.inputs).cholesky()?;
        Some((-chol.solve(&e)).as_slice().to_vec())
    }

    /// The forward solution at the last evaluated point.
    pub fn last_solution(&self) -> Option<&Solution> {
        self.cached.as_ref().map(|(_, s, _)| s)
    }
}

impl crate::trust_region::SecondOrderObjective for Evaluator<'_> {
    fn dim(&self) -> usize {
        self.basis.knot_count() * self.channels
    }
    fn value(&mut self, x: &[f64]) -> Result<f64, String> {
        self.costs_at(x).map(|c| c.total).map_err(|e| e.to_string())
    }
    fn value_and_gradient(&mut self, x: &[f64]) -> Result<(f64, Vec<f64>), String> {
        let mut g = vec![0.0; x.len()];
        let c = self.gradient_at(x, &mut g).map_err(|e| e.to_string())?;
        Ok((c.total, g))
    }
    fn derivatives(&mut self, x: &[f64]) -> Result<(f64, Vec<f64>, DMatrix<f64>), String> {
        let (c, d) = self.derivatives_at(x, true).map_err(|e| e.to_string())?;
        Ok((c.total, d.gradient, d.hessian))
    }
    fn correction(&mut self, x: &[f64], s: &[f64]) -> Option<Vec<f64>> {
        if std::env::var("NO_SOC").is_ok() {
            return None;
        }
        self.correction_at(x, s)
    }
}

impl Objective for Evaluator<'_> {
    fn dim(&self) -> usize {
        self.basis.knot_count() * self.channels
    }
    fn value(&mut self, x: &[f64]) -> Result<f64, String> {
        self.costs_at(x).map(|c| c.total).map_err(|e| e.to_string())
    }
    fn value_and_gradient(&mut self, x: &[f64], grad: &mut [f64]) -> Result<f64, String> {
        self.gradient_at(x, grad)
            .map(|c| c.total)
            .map_err(|e| e.to_string())
    }

    /// The final-joint-state part of J: from rest, q_j(T) = q_j(0) + ∫(T − t) u_j dt and
    /// q̇_j(T) = ∫ u_j dt are linear in the knot values, so ½ x_eᵀ P x_e restricted to them has
    /// the Hessian Eᵀ W E with E's rows ∂q_j(T)/∂U and ∂q̇_j(T)/∂U, and W the joint rows and
    /// columns of P. (The elastic final state and the strain depend nonlinearly on U and are
    /// left to BFGS.)
    fn known_curvature(&self) -> Option<KnownCurvature> {
        let t_end = self.problem.task.duration;
        let nk = self.basis.knot_count();
        // ∫(T − t) φ_k and ∫ φ_k: exact with 4 Gauss points (cubic × linear).
        let (mut a, mut b) = (vec![0.0; nk], vec![0.0; nk]);
        self.basis.adjoint(|t| t_end - t, 4, &mut a).ok()?;
        self.basis.adjoint(|_| 1.0, 4, &mut b).ok()?;
        let (m, nc) = (self.problem.model.n_rigid(), self.problem.model.n_coords());
        let ch = self.channels;
        // ∂u_j/∂(channel c): 1 for the joint a free channel drives, the line's direction.
        let du = |j: usize, c: usize| self.param.joint_weight(j, c);
        let mut rows = Vec::with_capacity(2 * m);
        for w in [&a, &b] {
            for j in 0..m {
                let mut e = vec![0.0; nk * ch];
                for k in 0..nk {
                    for c in 0..ch {
                        e[k * ch + c] = w[k] * du(j, c);
                    }
                }
                rows.push(e);
            }
        }
        let idx: Vec<usize> = (0..m).chain(nc..nc + m).collect();
        let weight = idx
            .iter()
            .flat_map(|&i| idx.iter().map(move |&j| (i, j)))
            .map(|(i, j)| self.problem.p[(i, j)])
            .collect();
        Some(KnownCurvature { rows, weight })
    }
}

/// CVODE settings for the costate: Adams–Moulton (order ≤ 7) with Newton iteration and the
/// exact costate Jacobian, tolerances 100× looser than the state's. The costate oscillates with
/// the arm's modes as the state does, and Adams takes longer steps there than BDF (testbed task
/// 1 at 400 knots: ~17 ms per costate against ~45 ms with BDF and CVODE's defaults). The
/// gradient only steers the search (BFGS tolerates relative gradient errors far above 1e-6),
/// while J itself, which decides acceptance, keeps the task's tolerance; with the default rtol
/// 1e-8 the costate's 1e-6 still gives gradients that agree with finite differences of J to
/// ~1e-9 (crates/flex-pmp/tests/gradient.rs).
pub fn costate_options(problem: &Problem) -> flex_cvode::Options {
    // Adams–Newton with the forward solve's order cap and Jacobian reuse (they pay here too:
    // 27 ms against 34 ms per gradient on testbed task 1 at 400 knots with CVODE's defaults),
    // whatever method the task chose for the state equation.
    let mut o = crate::simulate::method_options(problem, flex_cvode::Method::AdamsNewton);
    let s = &problem.task.integrator;
    o.rtol = s.rtol * 100.0;
    o.atol = flex_cvode::AbsTol::Scalar(s.atol * 100.0);
    o
}

/// Highest natural frequency (Hz) at the start configuration with the joints locked; 1 Hz if
/// the model has no elastic coordinates.
fn highest_frequency(problem: &Problem) -> f64 {
    let mut ws = problem.workspace();
    problem
        .model
        .natural_modes(&mut ws, &problem.task.start, GravityStiffness::Exclude)
        .ok()
        .and_then(|m| m.frequencies_hz.last().copied())
        .unwrap_or(1.0)
}

/// The initial guess at `knots` knots: the quintic's accelerations on the moving joints (or
/// s̈ of the quintic from 0 to 1 on the line), plus, on every moving joint whose start equals
/// its goal, a small acceleration 0.02·a_max·sin(2πt/T) (a_max the largest quintic
/// acceleration) that breaks the symmetry which would otherwise keep such a joint still
/// (docs/benchmarks.md, REMSPATIAL note).
pub fn initial_guess(
    problem: &Problem,
    knots: usize,
    mode: Mode,
) -> Result<Vec<f64>, OptimizeError> {
    let basis = SplineBasis::new(problem.task.duration, knots)?;
    match mode {
        Mode::Line => Ok(quintic_knot_accelerations(&basis, &[0.0], &[1.0])?),
        Mode::Free => {
            let mut values = quintic_knots(problem, &basis)?;
            let m = problem.moving.len();
            let a_max = values.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            let t_final = problem.task.duration;
            for (c, &j) in problem.moving.iter().enumerate() {
                if problem.task.start[j] == problem.task.goal[j] {
                    for k in 0..knots {
                        let t = basis.knot_time(k + 1);
                        values[k * m + c] =
                            0.02 * a_max * (2.0 * std::f64::consts::PI * t / t_final).sin();
                    }
                }
            }
            Ok(values)
        }
    }
}

/// The quintic's accelerations at `basis`'s knots on every moving joint (knot-major), unperturbed.
fn quintic_knots(problem: &Problem, basis: &SplineBasis) -> Result<Vec<f64>, OptimizeError> {
    let q0: Vec<f64> = problem
        .moving
        .iter()
        .map(|&j| problem.task.start[j])
        .collect();
    let qd: Vec<f64> = problem
        .moving
        .iter()
        .map(|&j| problem.task.goal[j])
        .collect();
    Ok(quintic_knot_accelerations(basis, &q0, &qd)?)
}

/// The moving joints about which the task is mirror-symmetric (docs/benchmarks.md, the
/// REMSPATIAL note): joints that end where they start and along which J does not change to
/// first order at the unperturbed quintic, i.e. whose block of ∂J/∂U there is zero (below
/// 1e-9 of the whole gradient; by symmetry it is zero up to round-off, ~1e-16). The straight
/// line is then a stationary point that a gradient method leaves only through the perturbation
/// of [`initial_guess`]. A joint that merely ends where it starts, in an arm without the mirror
/// symmetry (the testbed's elbow, whose shoulder slews one way), has a gradient there and is not
/// listed. One gradient evaluation at `knots` knots.
pub fn symmetric_joints(problem: &Problem, knots: usize) -> Result<Vec<usize>, OptimizeError> {
    let candidates: Vec<usize> = (0..problem.moving.len())
        .filter(|&c| {
            let j = problem.moving[c];
            problem.task.start[j] == problem.task.goal[j]
        })
        .collect();
    if candidates.is_empty() {
        return Ok(Vec::new());
    }
    let basis = SplineBasis::new(problem.task.duration, knots)?;
    let values = quintic_knots(problem, &basis)?;
    let mut ev = Evaluator::new(problem, knots, Mode::Free, GradientKind::Exact)?;
    let mut g = vec![0.0; values.len()];
    ev.gradient_at(&values, &mut g)?;
    let m = problem.moving.len();
    let whole = g.iter().map(|v| v * v).sum::<f64>().sqrt();
    Ok(candidates
        .into_iter()
        .filter(|&c| {
            let block = (0..knots).map(|k| g[k * m + c].powi(2)).sum::<f64>().sqrt();
            block <= 1e-9 * whole
        })
        .map(|c| problem.moving[c])
        .collect())
}

/// Whether the polynomial start of `problem` in `mode` sits on a symmetric plateau: free mode
/// and a mirror-symmetric joint ([`symmetric_joints`] at `knots` knots). [`optimize`] then keeps
/// the strict tolerance on the coarse levels, and `flex optimize --init auto` starts elsewhere.
pub fn polynomial_start_on_plateau(
    problem: &Problem,
    mode: Mode,
    knots: usize,
) -> Result<bool, OptimizeError> {
    Ok(mode == Mode::Free && !symmetric_joints(problem, knots)?.is_empty())
}

/// Progress of [`optimize`], passed to its callback after every iteration.
#[derive(Debug, Clone, Copy)]
pub struct Progress<'a> {
    /// Refinement level (0-based) and its knot count.
    pub level: usize,
    pub knots: usize,
    pub levels: usize,
    /// Iteration within the level, and across all levels.
    pub iteration: usize,
    pub total_iterations: usize,
    /// Forward solves across all levels.
    pub evaluations: usize,
    pub value: f64,
    pub gradient_norm: f64,
    /// Current knot values (knot-major).
    pub x: &'a [f64],
}

/// One refinement level's result.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LevelResult {
    pub knots: usize,
    pub cost: Costs,
    pub iterations: usize,
    pub evaluations: usize,
    pub stop: Stop,
    pub gradient_norm: f64,
}

/// The optimiser's result.
#[derive(Debug, Clone, PartialEq)]
pub struct OptimizeResult {
    /// Final knot values (knot-major, N × channels), rad/s² (1/s² for the line mode).
    pub values: Vec<f64>,
    pub knots: usize,
    pub mode: Mode,
    pub cost: Costs,
    pub levels: Vec<LevelResult>,
    pub iterations: usize,
    pub evaluations: usize,
    pub gradient_norm: f64,
    pub converged: bool,
}

/// Where to start [`optimize`]: a level's knot count and knot values (a checkpoint, or a
/// user's initial guess).
#[derive(Debug, Clone, PartialEq)]
pub struct Start {
    pub knots: usize,
    pub values: Vec<f64>,
}

/// Minimises J for `problem`: for each refinement level, BFGS from the previous level's
/// solution prolonged to the new knots (the first level from `start` or [`initial_guess`]).
/// `callback` sees every iteration and may stop the run by returning `false`; the result then
/// holds the current point with `converged = false`.
pub fn optimize(
    problem: &Problem,
    settings: &Settings,
    start: Option<Start>,
    mut callback: impl FnMut(&Progress) -> bool,
) -> Result<OptimizeResult, OptimizeError> {
    let mut levels = settings.levels();
    let start_is_polynomial = start.is_none();
    let (mut x, first) = match start {
        Some(s) => {
            levels.retain(|&n| n >= s.knots);
            if levels.first() != Some(&s.knots) {
                levels.insert(0, s.knots);
            }
            (s.values, s.knots)
        }
        None => (initial_guess(problem, levels[0], settings.mode)?, levels[0]),
    };
    // From the polynomial on a mirror-symmetric task the coarse levels keep the final level's
    // tolerance (see `Settings::coarse_tol`).
    let on_plateau = settings.coarse_tol.is_some()
        && start_is_polynomial
        && polynomial_start_on_plateau(problem, settings.mode, first)?;
    let mut current_knots = first;
    let mut results = Vec::new();
    let mut hinv: Option<Vec<f64>> = None;
    let (mut total_iters, mut total_evals) = (0, 0);
    let channels = match settings.mode {
        Mode::Free => problem.moving.len(),
        Mode::Line => 1,
    };
    let nlevels = levels.len();
    for (li, &knots) in levels.iter().enumerate() {
        if knots != current_knots {
            hinv = match (settings.transfer_hessian, hinv.take()) {
                (true, Some(h)) => {
                    transfer_inverse_hessian(problem, current_knots, &h, channels, knots)?
                }
                _ => None,
            };
            x = prolong(problem, current_knots, &x, channels, knots)?;
            current_knots = knots;
        }
        let mut ev = Evaluator::new(problem, knots, settings.mode, settings.gradient)?;
        let mut stopped = false;
        let mut level_settings = settings.bfgs.clone();
        if li + 1 < nlevels {
            level_settings.max_iters = level_settings.max_iters.min(settings.coarse_max_iters);
            if !on_plateau {
                if let Some(t) = settings.coarse_tol {
                    level_settings.tol = t;
                }
                if let Some(w) = settings.coarse_tol_window {
                    level_settings.tol_window = w;
                }
            }
        }
        let outcome = bfgs::minimize_from(&mut ev, &x, hinv.take(), &level_settings, |r| {
            let go = callback(&Progress {
                level: li,
                knots,
                levels: nlevels,
                iteration: r.iteration,
                total_iterations: total_iters + r.iteration,
                evaluations: total_evals + r.evaluations,
                value: r.value,
                gradient_norm: r.gradient_norm,
                x: r.x,
            });
            stopped |= !go;
            go
        })
        .map_err(OptimizeError::Bfgs)?;
        total_iters += outcome.iterations;
        total_evals += ev.evaluations;
        let cost = ev.costs_at(&outcome.x)?;
        let gnorm = outcome.gradient.iter().map(|g| g * g).sum::<f64>().sqrt();
        results.push(LevelResult {
            knots,
            cost,
            iterations: outcome.iterations,
            evaluations: ev.evaluations,
            stop: outcome.stop,
            gradient_norm: gnorm,
        });
        x = outcome.x;
        hinv = outcome.inverse_hessian;
        if stopped {
            break;
        }
    }
    let last = results.last().expect("at least one level ran").clone();
    Ok(OptimizeResult {
        values: x,
        knots: current_knots,
        mode: settings.mode,
        cost: last.cost,
        converged: last.stop.converged() && current_knots == settings.knots,
        gradient_norm: last.gradient_norm,
        levels: results,
        iterations: total_iters,
        evaluations: total_evals,
    })
}

/// The inverse-Hessian approximation of a level at `from` knots carried to `to` knots. With P
/// the (linear) prolongation, fine = P·coarse, it is P H_c Pᵀ + τ(I − Π): the first term makes
/// the fine level's first step the coarse quasi-Newton step prolonged (for a gradient Pᵀ-
/// consistent with the coarse one), and the directions P cannot produce get τ(I − Π), Π the
/// orthogonal projector on range(P) and τ the mean of P H_c Pᵀ's non-zero eigenvalues (its
/// trace over the coarse dimension) — a guess that BFGS then corrects. `None` if PᵀP is
/// singular. O(n_f² n_c) once per level.
fn transfer_inverse_hessian(
    problem: &Problem,
    from: usize,
    h_coarse: &[f64],
    channels: usize,
    to: usize,
) -> Result<Option<Vec<f64>>, OptimizeError> {
    let (nc, nf) = (from * channels, to * channels);
    let p = prolongation_matrix(problem, from, channels, to)?;
    let hc = DMatrix::from_row_slice(nc, nc, h_coarse);
    let a = &p * hc * p.transpose();
    let Some(ptp_inv) = (p.transpose() * &p).cholesky().map(|c| c.inverse()) else {
        return Ok(None);
    };
    let proj = &p * ptp_inv * p.transpose();
    let tau = a.trace() / nc as f64;
    let mut h = a - proj * tau;
    for i in 0..nf {
        h[(i, i)] += tau;
    }
    // Row-major, symmetrised against round-off.
    let mut out = vec![0.0; nf * nf];
    for i in 0..nf {
        for j in 0..nf {
            out[i * nf + j] = 0.5 * (h[(i, j)] + h[(j, i)]);
        }
    }
    Ok(Some(out))
}

/// The matrix P (to·channels × from·channels) of the linear map [`prolong`]: column j is the
/// prolongation of the j-th coarse unit vector.
fn prolongation_matrix(
    problem: &Problem,
    from: usize,
    channels: usize,
    to: usize,
) -> Result<DMatrix<f64>, OptimizeError> {
    let (nc, nf) = (from * channels, to * channels);
    let mut p = DMatrix::<f64>::zeros(nf, nc);
    let mut unit = vec![0.0; nc];
    for j in 0..nc {
        unit[j] = 1.0;
        let col = prolong(problem, from, &unit, channels, to)?;
        unit[j] = 0.0;
        p.set_column(j, &DVector::from_vec(col));
    }
    Ok(p)
}

/// Knot values of the splines through `values` (at `from` knots) evaluated at `to` knots.
fn prolong(
    problem: &Problem,
    from: usize,
    values: &[f64],
    channels: usize,
    to: usize,
) -> Result<Vec<f64>, OptimizeError> {
    let basis = SplineBasis::new(problem.task.duration, from)?;
    let mut out = vec![0.0; to * channels];
    let mut channel = vec![0.0; from];
    for c in 0..channels {
        for k in 0..from {
            channel[k] = values[k * channels + c];
        }
        let p = basis.prolong(&channel, to)?;
        for k in 0..to {
            out[k * channels + c] = p[k];
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(knots: usize, refine_ratio: usize) -> Settings {
        Settings {
            knots,
            mode: Mode::Free,
            gradient: GradientKind::Exact,
            bfgs: bfgs::Settings::default(),
            refine: true,
            coarse_knots: 15,
            refine_ratio,
            coarse_max_iters: 300,
            coarse_tol: None,
            coarse_tol_window: None,
            transfer_hessian: false,
        }
    }

    #[test]
    fn transferred_inverse_hessian_prolongs_the_coarse_step() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tasks/testbed-task1.toml");
        let problem = Problem::new(crate::task::load_task(&path).unwrap()).unwrap();
        let (from, to, ch) = (3, 7, problem.moving.len());
        let nc = from * ch;
        // Any SPD coarse inverse Hessian.
        let hc: Vec<f64> = (0..nc * nc)
            .map(|k| {
                let (i, j) = (k / nc, k % nc);
                if i == j {
                    2.0 + i as f64
                } else {
                    0.1 / (1.0 + (i as f64 - j as f64).abs())
                }
            })
            .collect();
        let h = transfer_inverse_hessian(&problem, from, &hc, ch, to)
            .unwrap()
            .unwrap();
        let nf = to * ch;
        let hf = DMatrix::from_row_slice(nf, nf, &h);
        let p = prolongation_matrix(&problem, from, ch, to).unwrap();

        // A fine gradient that is Pᵀ-consistent, g_f = P (PᵀP)⁻¹ g_c, gives the coarse step
        // prolonged: H_f g_f = P H_c g_c.
        let gc = DVector::from_fn(nc, |i, _| (i as f64 * 0.9).sin());
        let ptp_inv = (p.transpose() * &p).try_inverse().unwrap();
        let gf = &p * &ptp_inv * &gc;
        let step_f = &hf * &gf;
        let step_c = &p * DMatrix::from_row_slice(nc, nc, &hc) * &gc;
        assert!(
            (&step_f - &step_c).amax() <= 1e-10 * step_c.amax(),
            "{step_f} vs {step_c}"
        );
        // Symmetric positive definite.
        assert!((&hf - hf.transpose()).amax() <= 1e-12 * hf.amax());
        assert!(hf.symmetric_eigen().eigenvalues.min() > 0.0);
    }

    /// The coarse levels' tolerance applies, except from the polynomial on a mirror-symmetric
    /// task: with an absurdly loose one (any decrease passes) a coarse level stops after its
    /// first iteration where it applies, and runs to its iteration limit on REMSPATIAL's
    /// plateau.
    #[test]
    fn coarse_tolerance_is_not_applied_on_the_symmetric_plateau() {
        let load = |name: &str| {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join(format!("../../tasks/{name}.toml"));
            Problem::new(crate::task::load_task(&path).unwrap()).unwrap()
        };
        let mut s = settings(15, 2);
        s.coarse_knots = 7;
        s.coarse_max_iters = 4;
        s.bfgs.max_iters = 4;
        s.coarse_tol = Some(1e9);
        s.coarse_tol_window = Some(1);
        let first_level = |p: &Problem, start: Option<Start>| {
            optimize(p, &s, start, |_| true).unwrap().levels[0].clone()
        };
        let testbed = first_level(&load("testbed-task1"), None);
        assert_eq!(
            (testbed.iterations, testbed.stop),
            (1, Stop::FunctionTolerance)
        );
        let rem = load("remspatial");
        let plateau = first_level(&rem, None);
        assert_eq!((plateau.iterations, plateau.stop), (4, Stop::MaxIterations));
        let given = Start {
            knots: 7,
            values: initial_guess(&rem, 7, Mode::Free).unwrap(),
        };
        let from_start = first_level(&rem, Some(given));
        assert_eq!(
            (from_start.iterations, from_start.stop),
            (1, Stop::FunctionTolerance)
        );
    }

    #[test]
    fn refinement_levels_nest_and_end_at_the_task_knots() {
        assert_eq!(settings(500, 2).levels(), vec![15, 31, 63, 127, 255, 500]);
        assert_eq!(settings(400, 4).levels(), vec![15, 63, 255, 400]);
        assert_eq!(settings(10, 2).levels(), vec![10]);
        let mut no_refine = settings(400, 2);
        no_refine.refine = false;
        assert_eq!(no_refine.levels(), vec![400]);
        // Every coarse level's knot times t_i = iT/(N+1) are knots of the next level, which
        // makes the prolongation exact.
        for r in [2, 3, 4] {
            let levels = settings(1000, r).levels();
            for w in levels[..levels.len() - 1].windows(2) {
                assert_eq!((w[1] + 1) % (w[0] + 1), 0, "ratio {r}: {w:?}");
            }
        }
    }
}
