//! One knot grid's objective: J(U) by a forward solve and the cost quadrature, ∂J/∂U from the
//! costate (thesis eq. 3.17, projected on the spline basis) or the forward sensitivities, and
//! ∂²J/∂U² from the sensitivities ([`crate::sensitivity`]) — what the optimisers of
//! [`crate::optimize`] minimise.

use crate::bfgs::{KnownCurvature, Objective};
use crate::costate::{costate, Hamiltonian};
use crate::input::{KnotInput, Mode};
use crate::problem::{Costs, Problem};
use crate::sensitivity::{
    derivatives, sensitivities, sensitivity_options, Derivatives, UnitDirections,
};
use crate::simulate::{costs, integrator_options, simulate, SimError};
use crate::spline::{SplineBasis, SplineError};
use crate::terms::{KnotTerm, Term};
use flex_cvode::{Integrator, Solution};
use flex_multibody::GravityStiffness;
use nalgebra::DMatrix;

/// Gauss points per panel of the exact gradient's quadrature.
const GAUSS_POINTS: usize = 4;

/// Periods of the highest natural frequency per 4-point panel of the coarser Hessian
/// quadrature a level tries at its first Hessian (at least one panel per knot interval, which
/// the Inputs term's piecewise-cubic products need). The sensitivities that the Hessian's
/// integrands contract are driven by the smooth inputs and hardly excite the highest modes:
/// on testbed task 2 from the quintic, 15 to 127 knots, the Hessian on these nodes agreed with
/// the one-panel-per-period quadrature to 5e-9–1.5e-8 of its largest entry, at a third less
/// cost per Hessian on the coarse levels (docs/performance.md).
pub const HESSIAN_COARSE_PERIODS: f64 = 4.0;

/// The agreement (of the largest entry) the two quadratures must reach at a level's first
/// Hessian for the coarser one to be kept: 1e-7, well below the sensitivities' own integration
/// error at the task's tolerances (~1e-6 of the largest entry), so that no Newton step can
/// tell them apart.
pub const HESSIAN_NODE_TOL: f64 = 1e-7;

/// How ∂J/∂U is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum GradientKind {
    /// ∂J/∂U_k = ∫ ∂H/∂u φ_k dt by Gauss quadrature on every knot interval: the gradient of the
    /// discretised objective, exact up to the integration tolerance.
    Exact,
    /// The thesis's approximation (eq. 3.24): ∂J/∂U_k ≈ Δt ∂H/∂u(t_k).
    Thesis,
}

/// A failure of the optimiser.
#[derive(Debug, thiserror::Error)]
pub enum OptimizeError {
    #[error("{0}")]
    Spline(#[from] SplineError),
    #[error("{0}")]
    Sim(#[from] SimError),
    /// BFGS could not run (its start could not be evaluated, ...).
    #[error("{0}")]
    Bfgs(#[from] Box<crate::bfgs::BfgsError<OptimizeError>>),
    /// Trust-region Newton was given a start of the wrong size (its evaluations' errors are
    /// returned as they are).
    #[error("start has {got} unknowns, the objective {expected}")]
    StartSize { got: usize, expected: usize },
    /// The threads of the starts could not be made.
    #[error("thread pool: {0}")]
    ThreadPool(#[from] rayon::ThreadPoolBuildError),
    /// No start of the first level finished: all failed, or the run was stopped first.
    #[error("no start finished the first level (all failed or the run was stopped first)")]
    NoStart,
    /// A run of a search over runs (`min_time`) ended outside the optimiser: interrupted, or
    /// its driver refused (a checkpoint of another run).
    #[error("{0}")]
    Run(String),
    /// The task's limits cannot be met (a start or goal outside an angle limit, ...).
    #[error("{0}")]
    Infeasible(#[from] crate::limits::Infeasible),
}

impl From<crate::trust_region::TrustRegionError<OptimizeError>> for OptimizeError {
    fn from(e: crate::trust_region::TrustRegionError<OptimizeError>) -> Self {
        match e {
            crate::trust_region::TrustRegionError::Objective(e) => e,
            crate::trust_region::TrustRegionError::Dimension { got, expected } => {
                OptimizeError::StartSize { got, expected }
            }
        }
    }
}

/// J(U) and its derivatives on one model for one knot grid: a forward solve, the cost
/// quadrature, a backward costate solve and the projection of ∂H/∂u on the spline basis, or
/// the forward sensitivities.
struct Single<'a> {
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
    /// The Hessian's quadrature nodes: one panel of 4 Gauss points per period of the highest
    /// frequency (within the knot intervals) — measured against six panels per period on the
    /// testbed at 15 and 63 knots, the Hessian agrees to 2e-11 of its largest entry: its
    /// integrands are smoother than the gradient's ∂H/∂u, which keeps three — or, once the
    /// first Hessian has shown them equivalent, `coarse_candidate`'s.
    hessian_nodes: Vec<(f64, f64)>,
    /// The coarser Hessian quadrature ([`HESSIAN_COARSE_PERIODS`]) that the first Hessian
    /// compares with `hessian_nodes` (then `None`); `None` from the start when it would not
    /// be coarser, or when running costs (the limits' penalties, which need not be smooth) are
    /// part of J.
    coarse_candidate: Option<Vec<(f64, f64)>>,
    samples: Vec<f64>,
    cached: Option<(Vec<f64>, Solution, Costs)>,
    /// The forward sensitivities' integrator, unit directions and the Inputs term's (constant)
    /// Hessian, made at the first Hessian.
    sens: Option<(Integrator, UnitDirections, DMatrix<f64>)>,
    /// The point, sensitivities and derivatives of the last [`Evaluator::derivatives_at`], for
    /// second-order corrections.
    last_derivatives: Option<(Vec<f64>, Solution, Derivatives)>,

    /// Forward solves done so far.
    evaluations: usize,
    /// Forward + backward solves with a gradient.
    gradients: usize,
}

impl<'a> Single<'a> {
    /// An evaluator with `knots` interior knots.
    fn new(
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
        let hessian_panels = (basis.spacing() * f_max).ceil().max(1.0) as usize;
        let hessian_nodes = basis.composite_nodes(hessian_panels, GAUSS_POINTS)?;
        let coarse_panels = (basis.spacing() * f_max / HESSIAN_COARSE_PERIODS)
            .ceil()
            .max(1.0) as usize;
        let coarse_candidate = (coarse_panels < hessian_panels && problem.path_terms().is_empty())
            .then(|| basis.composite_nodes(coarse_panels, GAUSS_POINTS))
            .transpose()?;
        let integrator = Integrator::new(problem.model.n_state(), integrator_options(problem))
            .map_err(SimError::from)?;
        let costate_integrator = Integrator::new(problem.model.n_state(), costate_options(problem))
            .map_err(SimError::from)?;
        Ok(Single {
            problem,
            samples: vec![0.0; nodes.len() * channels],
            nodes,
            hessian_nodes,
            coarse_candidate,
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

    /// Integrates the costate at `factor` times the state's tolerances instead of the default
    /// 100 ([`costate_options`]): 1 for gradients as accurate as J, where an optimiser converges.
    fn set_costate_tolerance_factor(&mut self, factor: f64) -> Result<(), OptimizeError> {
        let mut o = costate_options(self.problem);
        let s = &self.problem.task.integrator;
        o.rtol = s.rtol * factor;
        o.atol = flex_cvode::AbsTol::Scalar(s.atol * factor);
        self.costate_integrator =
            Integrator::new(self.problem.model.n_state(), o).map_err(SimError::from)?;
        Ok(())
    }

    fn set(&mut self, x: &[f64]) -> Result<(), OptimizeError> {
        Ok(self.param.set_values(x)?)
    }

    /// Simulates at knot values `x` (cached), returning the costs.
    fn costs_at(&mut self, x: &[f64]) -> Result<Costs, OptimizeError> {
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
    fn gradient_at(&mut self, x: &[f64], grad: &mut [f64]) -> Result<Costs, OptimizeError> {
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
    fn derivatives_at(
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
            let inputs =
                crate::sensitivity::inputs_hessian(self.problem, &dirs, &self.hessian_nodes);
            self.sens = Some((integ, dirs, inputs));
        }
        let (_, fwd, _) = self.cached.as_ref().expect("costs_at caches the solution");
        let (integ, dirs, inputs) = self.sens.as_mut().expect("made above");
        if let Some((_, old, _)) = self.last_derivatives.take() {
            integ.recycle(old);
        }
        let (problem, param) = (self.problem, &self.param);
        let costate_integrator = &mut self.costate_integrator;
        // The sensitivities and the costate both only read the forward solution: two threads.
        let (sens, bwd) = rayon::join(
            || sensitivities(problem, param, dirs, fwd, integ),
            || exact.then(|| costate(problem, param, fwd, costate_integrator)),
        );
        let sens = sens?;
        let bwd = bwd.transpose()?;
        if exact {
            self.gradients += 1;
        }
        let d = derivatives(
            self.problem,
            &self.param,
            fwd,
            &sens,
            bwd.as_ref(),
            &self.hessian_nodes,
            &self.nodes,
            inputs,
            x,
            dirs,
        )?;
        // The first Hessian decides the quadrature of the later ones: the coarser nodes if
        // they give this Hessian to HESSIAN_NODE_TOL (this evaluation keeps the finer one's).
        if let Some(coarse) = self.coarse_candidate.take() {
            let coarse_inputs = crate::sensitivity::inputs_hessian(self.problem, dirs, &coarse);
            let dc = derivatives(
                self.problem,
                &self.param,
                fwd,
                &sens,
                bwd.as_ref(),
                &coarse,
                &self.nodes,
                &coarse_inputs,
                x,
                dirs,
            )?;
            if (&d.hessian - &dc.hessian).amax() <= HESSIAN_NODE_TOL * d.hessian.amax() {
                self.hessian_nodes = coarse;
                *inputs = coarse_inputs;
            }
        }
        self.last_derivatives = Some((x.to_vec(), sens, d.clone()));
        Ok((c, d))
    }

    /// The part of the residuals' gradient at the trial point x + s that the linearisation at
    /// x (the point of the last [`Single::derivatives_at`]) missed, e = J_rᵀ(r(x + s) − r(x) −
    /// J_r s), and the Gauss–Newton matrix plus the other terms' Hessians there: the parts of
    /// a second-order correction (see [`Evaluator::correction_at`]). One quadrature along the
    /// trial's (cached) trajectory with the sensitivities at x; no new solve but the trial's.
    fn correction_parts(
        &mut self,
        x: &[f64],
        s: &[f64],
    ) -> Option<(nalgebra::DVector<f64>, DMatrix<f64>)> {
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
        Some((e, &d.gauss_newton + &d.inputs + &d.others))
    }

    /// The forward solution at the last evaluated point.
    fn last_solution(&self) -> Option<&Solution> {
        self.cached.as_ref().map(|(_, s, _)| s)
    }
}

/// J(U), ∂J/∂U and ∂²J/∂U² for one knot grid — what the optimisers of [`crate::optimize`]
/// minimise: the mean over the problem's members ([`Problem::members`]: the problem itself, or
/// its robust variants, evaluated in parallel and summed in order) of each one's J from a
/// simulation, plus the knot-space terms ([`crate::terms::KnotTerm`]: the knot-based limits).
pub struct Evaluator<'a> {
    problem: &'a Problem,
    basis: SplineBasis,
    param: KnotInput,
    channels: usize,
    members: Vec<Single<'a>>,
    knot_terms: Vec<Box<dyn KnotTerm>>,
    /// The last point's costs.
    cached: Option<(Vec<f64>, Costs)>,
    /// Forward solves done so far (every member's).
    pub evaluations: usize,
    /// Forward + backward solves with a gradient (every member's).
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
        let members = problem
            .members()
            .iter()
            .map(|p| Single::new(p, knots, mode, gradient))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Evaluator {
            problem,
            knot_terms: crate::limits::knot_terms(problem, &basis, mode)?,
            channels: KnotInput::channels_of(problem, mode),
            basis,
            param,
            members,
            cached: None,
            evaluations: 0,
            gradients: 0,
        })
    }

    /// The Hessian quadrature's node count (of the first member): one panel per period of the
    /// highest frequency, or fewer once the first Hessian has shown the coarser quadrature
    /// equivalent ([`HESSIAN_COARSE_PERIODS`]).
    pub fn hessian_node_count(&self) -> usize {
        self.members.first().map_or(0, |m| m.hessian_nodes.len())
    }

    /// Integrates the costate at `factor` times the state's tolerances instead of the default
    /// 100 ([`costate_options`]): 1 for gradients as accurate as J, where an optimiser converges.
    pub fn set_costate_tolerance_factor(&mut self, factor: f64) -> Result<(), OptimizeError> {
        for m in &mut self.members {
            m.set_costate_tolerance_factor(factor)?;
        }
        Ok(())
    }

    /// The knot grid.
    pub fn basis(&self) -> &SplineBasis {
        &self.basis
    }

    /// The number of models J averages (1 without `[robust]`).
    pub fn members(&self) -> usize {
        self.members.len()
    }

    /// Runs `f` on every member (in parallel when there are several), results in order.
    fn each<T: Send>(
        &mut self,
        f: impl Fn(&mut Single<'a>) -> Result<T, OptimizeError> + Sync + Send,
    ) -> Result<Vec<T>, OptimizeError> {
        use rayon::prelude::*;
        let out = if self.members.len() == 1 {
            vec![f(&mut self.members[0])]
        } else {
            self.members.par_iter_mut().map(f).collect()
        };
        self.evaluations = self.members.iter().map(|m| m.evaluations).sum();
        self.gradients = self.members.iter().map(|m| m.gradients).sum();
        out.into_iter().collect()
    }

    /// The mean of the members' costs (the one member's unchanged).
    fn mean_costs(costs: &[Costs]) -> Costs {
        if let [c] = costs {
            return *c;
        }
        let v = costs.len() as f64;
        let mut out = Costs::default();
        for c in costs {
            for t in Term::ALL {
                *t.slot(&mut out) += t.of(c);
            }
            out.total += c.total;
        }
        for t in Term::ALL {
            *t.slot(&mut out) /= v;
        }
        out.total /= v;
        out
    }

    /// Adds the knot terms' values at `x` to `c`, their gradients into `grad` and Hessians
    /// into `hess` (when given).
    fn add_knot_terms(
        &self,
        x: &[f64],
        c: &mut Costs,
        mut grad: Option<&mut [f64]>,
        mut hess: Option<&mut DMatrix<f64>>,
    ) {
        for t in &self.knot_terms {
            let v = t.evaluate(x, grad.as_deref_mut(), hess.as_deref_mut());
            c.add(t.term(), v);
        }
    }

    /// Simulates at knot values `x` (cached), returning the costs.
    pub fn costs_at(&mut self, x: &[f64]) -> Result<Costs, OptimizeError> {
        if let Some((cx, c)) = &self.cached {
            if cx == x {
                return Ok(*c);
            }
        }
        let costs = self.each(|m| m.costs_at(x))?;
        let mut c = Self::mean_costs(&costs);
        self.add_knot_terms(x, &mut c, None, None);
        self.cached = Some((x.to_vec(), c));
        Ok(c)
    }

    /// J and ∂J/∂U at `x` into `grad` (knot-major, N × channels).
    pub fn gradient_at(&mut self, x: &[f64], grad: &mut [f64]) -> Result<Costs, OptimizeError> {
        let len = grad.len();
        let parts = self.each(|m| {
            let mut g = vec![0.0; len];
            let c = m.gradient_at(x, &mut g)?;
            Ok((c, g))
        })?;
        let costs: Vec<Costs> = parts.iter().map(|(c, _)| *c).collect();
        let mut c = Self::mean_costs(&costs);
        if let [(_, g)] = &parts[..] {
            grad.copy_from_slice(g);
        } else {
            let v = parts.len() as f64;
            grad.fill(0.0);
            for (_, g) in &parts {
                for (a, b) in grad.iter_mut().zip(g) {
                    *a += b;
                }
            }
            grad.iter_mut().for_each(|a| *a /= v);
        }
        self.add_knot_terms(x, &mut c, Some(grad), None);
        self.cached = Some((x.to_vec(), c));
        Ok(c)
    }

    /// J, ∂J/∂U and ∂²J/∂U² at `x` from the forward sensitivities ([`crate::sensitivity`]):
    /// the exact Hessian if `exact` (one costate solve more), the Gauss–Newton matrix plus the
    /// exact Hessians of the Inputs and the other terms otherwise. Per member one forward
    /// solve (cached), one sensitivity solve of dimension n·K for the K unknowns, and the
    /// quadrature; the members' derivatives are averaged.
    pub fn derivatives_at(
        &mut self,
        x: &[f64],
        exact: bool,
    ) -> Result<(Costs, Derivatives), OptimizeError> {
        let mut parts = self.each(|m| m.derivatives_at(x, exact))?;
        let costs: Vec<Costs> = parts.iter().map(|(c, _)| *c).collect();
        let mut c = Self::mean_costs(&costs);
        let mut d = if parts.len() == 1 {
            parts.pop().expect("one member").1
        } else {
            let v = parts.len() as f64;
            let mut it = parts.into_iter().map(|(_, d)| d);
            let mut acc = it.next().expect("at least one member");
            for d in it {
                for (a, b) in acc.gradient.iter_mut().zip(&d.gradient) {
                    *a += b;
                }
                for (a, b) in acc.residual_gradient.iter_mut().zip(&d.residual_gradient) {
                    *a += b;
                }
                acc.hessian += &d.hessian;
                acc.gauss_newton += &d.gauss_newton;
                acc.inputs += &d.inputs;
                acc.others += &d.others;
            }
            acc.gradient.iter_mut().for_each(|a| *a /= v);
            acc.residual_gradient.iter_mut().for_each(|a| *a /= v);
            acc.hessian /= v;
            acc.gauss_newton /= v;
            acc.inputs /= v;
            acc.others /= v;
            acc
        };
        if !self.knot_terms.is_empty() {
            let k = d.gradient.len();
            let mut h = DMatrix::zeros(k, k);
            self.add_knot_terms(x, &mut c, Some(&mut d.gradient), Some(&mut h));
            d.hessian += &h;
            d.others += &h;
        }
        self.cached = Some((x.to_vec(), c));
        Ok((c, d))
    }

    /// The second-order correction of a step `s` from `x` (the point of the last
    /// [`Evaluator::derivatives_at`]): with J = ½|r|² + the rest, the part of r(x + s) that its
    /// linearisation at x missed, e = r(x + s) − r(x) − J_r s, pulled back by a Gauss–Newton
    /// step d = −(J_rᵀJ_r + ∇²Inputs + ∇²others)⁻¹ J_rᵀe (all averaged over the members). One
    /// quadrature along each member's trial trajectory with its sensitivities at x; no new
    /// solve but the trial's own.
    pub fn correction_at(&mut self, x: &[f64], s: &[f64]) -> Option<Vec<f64>> {
        let parts = self
            .each(|m| {
                m.correction_parts(x, s)
                    .ok_or(OptimizeError::Run("no second-order correction".into()))
            })
            .ok()?;
        let v = parts.len() as f64;
        let mut it = parts.into_iter();
        let (mut e, mut a) = it.next()?;
        for (e2, a2) in it {
            e += e2;
            a += a2;
        }
        if v > 1.0 {
            e /= v;
            a /= v;
        }
        if !self.knot_terms.is_empty() {
            let k = e.len();
            let mut h = DMatrix::zeros(k, k);
            let mut c = Costs::default();
            self.add_knot_terms(x, &mut c, None, Some(&mut h));
            a += h;
        }
        let chol = a.cholesky()?;
        Some((-chol.solve(&e)).as_slice().to_vec())
    }

    /// The forward solution at the last evaluated point (the first member's).
    pub fn last_solution(&self) -> Option<&Solution> {
        self.members.first().and_then(|m| m.last_solution())
    }
}

impl crate::trust_region::SecondOrderObjective for Evaluator<'_> {
    type Error = OptimizeError;
    fn dim(&self) -> usize {
        self.basis.knot_count() * self.channels
    }
    fn value(&mut self, x: &[f64]) -> Result<f64, OptimizeError> {
        self.costs_at(x).map(|c| c.total)
    }
    fn value_and_gradient(&mut self, x: &[f64]) -> Result<(f64, Vec<f64>), OptimizeError> {
        let mut g = vec![0.0; x.len()];
        let c = self.gradient_at(x, &mut g)?;
        Ok((c.total, g))
    }
    fn derivatives(&mut self, x: &[f64]) -> Result<(f64, Vec<f64>, DMatrix<f64>), OptimizeError> {
        let (c, d) = self.derivatives_at(x, true)?;
        Ok((c.total, d.gradient, d.hessian))
    }
    fn correction(&mut self, x: &[f64], s: &[f64]) -> Option<Vec<f64>> {
        self.correction_at(x, s)
    }
}

impl Objective for Evaluator<'_> {
    type Error = OptimizeError;
    fn dim(&self) -> usize {
        self.basis.knot_count() * self.channels
    }
    fn value(&mut self, x: &[f64]) -> Result<f64, OptimizeError> {
        self.costs_at(x).map(|c| c.total)
    }
    fn value_and_gradient(&mut self, x: &[f64], grad: &mut [f64]) -> Result<f64, OptimizeError> {
        self.gradient_at(x, grad).map(|c| c.total)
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
            .map(|(i, j)| {
                let members = self.problem.members();
                members.iter().map(|p| p.p[(i, j)]).sum::<f64>() / members.len() as f64
            })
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
