//! Forward simulation of the state equation ẋ = f(x, u(t)) with CVODE (thesis §3.2.2), and the
//! analysis of a simulated trajectory: the costs of J, joint torques, strain energy and the
//! energy check of thesis §3.2.4 (work done by the joint torques = change of total energy +
//! work dissipated by structural damping).

use crate::input::JointInput;
use crate::problem::{Costs, Problem};
use crate::spline::gauss_legendre;
/// The integrator's counters of a simulation (steps, right-hand sides, Jacobians).
pub use flex_cvode::Stats;
use flex_cvode::{
    CallbackError, CvodeError, Integrator, Method, OdeSolver, OdeSystem, Options, Solution,
};
use flex_multibody::desc::LinkDesc;
use flex_multibody::{DynamicsError, GravityStiffness, Workspace};
use nalgebra::DMatrix;

/// A simulation or analysis that failed.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("integration failed: {0}")]
    Cvode(#[from] CvodeError),
    #[error("dynamics: {0}")]
    Dynamics(#[from] DynamicsError),
}

/// CVODE settings for the forward simulation of a problem: the task's method (default
/// [`Method::AdamsNewton`]), tolerances and step limit, with the solver settings of
/// [`method_options`].
pub fn integrator_options(problem: &Problem) -> Options {
    method_options(problem, problem.task.integrator.method)
}

/// Highest Adams order of the forward simulation. The state equation's 8–14 components make
/// CVODE's own work per step (a predictor of q(q+1)/2 vector sums, the order-q corrector
/// coefficients) comparable to a right-hand side, so order 12 costs more per step than it saves
/// in steps; 7 was the fastest cap on remspatial and testbed-task1 (8 on remgravity-fast, by
/// 7 %), measured in docs/performance.md.
pub const ADAMS_MAX_ORDER: usize = 7;

/// Most steps between Jacobian evaluations of the forward simulation's Newton methods (CVODE's
/// default is 51). ∂f/∂x of the state equation changes only with the configuration, slowly
/// compared with the step size, and CVODE re-evaluates it anyway whenever Newton fails to
/// converge with the old one, so a stale Jacobian costs at most a few extra iterations, not
/// accuracy (the error test is on the converged corrector).
pub const JAC_EVAL_FREQUENCY: usize = 1000;

/// Most steps between refactorisations of I − γJ (CVODE's default is 20); CVODE still
/// refactorises whenever γ = h·β₀ has changed by more than 30 %.
pub const LSETUP_FREQUENCY: usize = 100;

/// The forward simulation's CVODE settings with `method` in place of the task's: the task's
/// tolerances and step limit, and for the Newton methods the Jacobian and setup frequencies
/// [`JAC_EVAL_FREQUENCY`], [`LSETUP_FREQUENCY`]; Adams orders are capped at
/// [`ADAMS_MAX_ORDER`].
pub fn method_options(problem: &Problem, method: Method) -> Options {
    let s = &problem.task.integrator;
    let mut o = Options::new(method, s.rtol, s.atol);
    o.max_steps = s.max_steps;
    match method {
        Method::Bdf => {
            o.jac_eval_frequency = Some(JAC_EVAL_FREQUENCY);
            o.lsetup_frequency = Some(LSETUP_FREQUENCY);
        }
        Method::AdamsNewton => {
            o.max_order = Some(ADAMS_MAX_ORDER);
            o.jac_eval_frequency = Some(JAC_EVAL_FREQUENCY);
            o.lsetup_frequency = Some(LSETUP_FREQUENCY);
        }
        Method::Adams => o.max_order = Some(ADAMS_MAX_ORDER),
    }
    o
}

/// The state equation as an ODE for CVODE, with ∂f/∂x from the multibody crate's exact
/// (dual-number) Jacobian for the Newton iteration (∂f/∂u is not needed: u is a given function
/// of t).
pub struct StateOde<'a, I: JointInput> {
    problem: &'a Problem,
    input: &'a I,
    ws: Workspace,
    u: Vec<f64>,
    xdot: Vec<f64>,
    fx: DMatrix<f64>,
    watch: Option<&'a Watch<'a>>,
    calls: usize,
}

/// A caller's watch over a long computation: called now and then with the fraction done (in
/// [0, 1]), it returns whether to go on; `false` stops the computation with an error. It is how
/// a command shows progress and honours Ctrl-C without the library knowing either.
pub type Watch<'a> = dyn Fn(f64) -> bool + Sync + 'a;

/// Right-hand sides between calls of a [`Watch`] during an integration: a watch costs a call
/// and an atomic load, small against 64 evaluations of the dynamics.
const WATCH_EVERY: usize = 64;

impl<'a, I: JointInput> StateOde<'a, I> {
    /// The state equation of `problem` driven by `input`.
    pub fn new(problem: &'a Problem, input: &'a I) -> Self {
        let (n, m) = (problem.model.n_state(), problem.model.n_rigid());
        StateOde {
            problem,
            input,
            ws: problem.workspace(),
            u: vec![0.0; m],
            xdot: vec![0.0; n],
            fx: DMatrix::zeros(n, n),
            watch: None,
            calls: 0,
        }
    }

    /// The same, calling `watch` with the fraction t/T of the integration done every
    /// [`WATCH_EVERY`] right-hand sides; when it returns false the integration stops with a
    /// fatal callback error.
    pub fn watched(problem: &'a Problem, input: &'a I, watch: &'a Watch<'a>) -> Self {
        StateOde {
            watch: Some(watch),
            ..StateOde::new(problem, input)
        }
    }
}

/// A failed dynamics evaluation at a trial point is recoverable: CVODE retries with a smaller
/// step, and gives up with a typed error if that keeps failing.
fn recoverable(e: DynamicsError) -> CallbackError {
    CallbackError::Recoverable(e.to_string())
}

impl<I: JointInput> OdeSystem for StateOde<'_, I> {
    fn dim(&self) -> usize {
        self.problem.model.n_state()
    }

    fn rhs(&mut self, t: f64, y: &[f64], ydot: &mut [f64]) -> Result<(), CallbackError> {
        if let Some(watch) = self.watch {
            self.calls += 1;
            if self.calls.is_multiple_of(WATCH_EVERY) && !watch(t / self.problem.task.duration) {
                return Err(CallbackError::Fatal("stopped by the caller".into()));
            }
        }
        self.input.accel(t, &mut self.u);
        self.problem
            .model
            .state_derivative(&mut self.ws, y, &self.u, ydot)
            .map_err(recoverable)
    }

    fn jacobian(
        &mut self,
        t: f64,
        y: &[f64],
        _fy: &[f64],
        jac: &mut [f64],
    ) -> Result<(), CallbackError> {
        self.input.accel(t, &mut self.u);
        self.problem
            .model
            .state_jacobian_x(&mut self.ws, y, &self.u, &mut self.xdot, &mut self.fx)
            .map_err(recoverable)?;
        // Both are column-major.
        jac.copy_from_slice(self.fx.as_slice());
        Ok(())
    }
}

/// Integrator steps per period of the model's highest natural frequency that the forward
/// simulation takes once that mode sets the step (Adams–Newton at rtol 1e-8 on the testbed
/// meshed with 4 elements: 116 459 steps over 4 s at 3.7 kHz, 7.9 per period).
pub const STEPS_PER_PERIOD: f64 = 8.0;

/// Estimated steps above which [`integration_warning`] warns: the one-element benchmarks take
/// 700–3 500, a 2-element testbed 17 000 (0.3 s), a 4-element one 116 000 (4 s).
pub const WARN_STEPS: f64 = 50_000.0;

/// A warning when the model's highest natural frequency (joints locked at the task's start,
/// gravity's stiffness included) would make the forward simulation take more than
/// [`WARN_STEPS`] steps ([`STEPS_PER_PERIOD`] per period over T), naming the flexible links
/// whose `modes` key would remove the frequencies that carry no energy; None otherwise.
pub fn integration_warning(problem: &Problem) -> Option<String> {
    let model = &problem.model;
    if model.n_elastic() == 0 {
        return None;
    }
    let mut ws = problem.workspace();
    let modes = model
        .natural_modes(&mut ws, &problem.task.start, GravityStiffness::Include)
        .or_else(|_| model.natural_modes(&mut ws, &problem.task.start, GravityStiffness::Exclude))
        .ok()?;
    let f_max = modes.frequencies_hz.last().copied()?;
    let steps = STEPS_PER_PERIOD * f_max * problem.task.duration;
    if steps <= WARN_STEPS {
        return None;
    }
    let links: Vec<String> = model
        .desc()
        .joints
        .iter()
        .filter_map(|j| match &j.link {
            LinkDesc::Flexible(f) if f.modes.is_none() && f.elements > 1 => Some(format!(
                "\"{}\" ({} elements, {} coordinates)",
                j.name,
                f.elements,
                2 * f.elements
            )),
            _ => None,
        })
        .collect();
    let remedy = if links.is_empty() {
        "fewer `modes` on the flexible links keep only their lowest frequencies".to_owned()
    } else {
        format!(
            "`modes = 2` (or a few more) on the flexible link of {} keeps only its lowest modes, which carry the energy",
            links.join(", ")
        )
    };
    Some(format!(
        "the model's highest natural frequency is {:.0} Hz: integrating {} s will take about {:.0} steps (the task allows {} per integration); {remedy}",
        f_max,
        problem.task.duration,
        steps,
        problem.task.integrator.max_steps
    ))
}

/// Integrates the state from x(0) over [0, T] under `input`, with dense output, by `integrator`
/// (CVODE's [`Integrator`] with [`integrator_options`] in every command; any
/// [`OdeSolver`]).
pub fn simulate<I: JointInput, O: OdeSolver>(
    problem: &Problem,
    input: &I,
    integrator: &mut O,
) -> Result<Solution, SimError> {
    let mut ode = StateOde::new(problem, input);
    Ok(integrator.solve(&mut ode, 0.0, &problem.x0, problem.task.duration)?)
}

/// Simulates `input` over [0, T] with the task's integrator settings ([`integrator_options`])
/// and analyses the result at `sample_times` ([`analyse`]): the analysis and the integrator's
/// counters.
pub fn simulate_and_analyse<I: JointInput>(
    problem: &Problem,
    input: &I,
    sample_times: &[f64],
) -> Result<(Analysis, Stats), SimError> {
    simulate_and_analyse_watched(problem, input, sample_times, &|_| true)
}

/// [`simulate_and_analyse`] under a caller's [`Watch`] (progress, and a way to stop it).
pub fn simulate_and_analyse_watched<I: JointInput>(
    problem: &Problem,
    input: &I,
    sample_times: &[f64],
    watch: &Watch,
) -> Result<(Analysis, Stats), SimError> {
    let mut integrator = Integrator::new(problem.model.n_state(), integrator_options(problem))?;
    let mut ode = StateOde::watched(problem, input, watch);
    let solution = integrator.solve(&mut ode, 0.0, &problem.x0, problem.task.duration)?;
    let analysis = analyse(problem, &solution, input, sample_times)?;
    Ok((analysis, *solution.stats()))
}

/// Gauss–Legendre points per interval of the cost quadratures: exact for polynomials of degree
/// ≤ 7, which covers u² for the piecewise-cubic inputs (degree 6).
const GAUSS_POINTS: usize = 4;

/// The sorted, de-duplicated interval ends for quadratures over [0, T]: `times` within [0, T],
/// and 0 and T.
fn quadrature_breaks(times: impl IntoIterator<Item = f64>, t_end: f64) -> Vec<f64> {
    let mut breaks: Vec<f64> = times.into_iter().collect();
    breaks.retain(|t| (0.0..=t_end).contains(t));
    breaks.push(0.0);
    breaks.push(t_end);
    breaks.sort_by(|a, b| a.total_cmp(b));
    breaks.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * t_end);
    breaks
}

/// The interval ends of the strain quadrature: CVODE's steps (the dense output is one
/// polynomial on each), the input's breakpoints and `extra` times, and 0 and T.
fn trajectory_breaks<I: JointInput>(
    solution: &Solution,
    input: &I,
    extra: &[f64],
    t_end: f64,
) -> Vec<f64> {
    let times = solution.times().iter().copied();
    quadrature_breaks(
        times
            .chain(input.breakpoints())
            .chain(extra.iter().copied()),
        t_end,
    )
}

/// ½ ∫₀ᵀ uᵀ R u dt by the Gauss rule on the input's own breakpoints, if u is a polynomial of
/// degree ≤ 3 between them ([`JointInput::polynomial_degree`]): then u² has degree ≤ 6 and the
/// rule is exact, so splitting also at CVODE's steps (thousands of intervals instead of the
/// knots' tens) would only add rounding. None for other inputs, which must be integrated on a
/// finer grid.
fn exact_input_cost<I: JointInput>(
    problem: &Problem,
    input: &I,
    rule: &[(f64, f64)],
) -> Option<f64> {
    // An n-point Gauss rule is exact up to degree 2n − 1.
    let degree = input.polynomial_degree()?;
    if 2 * degree > 2 * rule.len() - 1 {
        return None;
    }
    let mut u = vec![0.0; problem.model.n_rigid()];
    let mut inputs = 0.0;
    for w in quadrature_breaks(input.breakpoints(), problem.task.duration).windows(2) {
        let half = 0.5 * (w[1] - w[0]);
        for &(xi, wt) in rule {
            let t = w[0] + half * (1.0 + xi);
            input.accel(t, &mut u);
            inputs += half * wt * problem.input_rate(&u);
        }
    }
    Some(inputs)
}

/// The costs of J for a simulated trajectory (no torques or energies: the optimiser's inner
/// loop); equal to [`analyse`]'s without sample times.
///
/// The strain term reads only the elastic coordinates of the dense output; the input term is
/// integrated on the input's breakpoints where that is exact (see [`analyse`]).
pub fn costs<I: JointInput>(problem: &Problem, solution: &Solution, input: &I) -> Costs {
    let t_end = problem.task.duration;
    let rule = gauss_legendre(GAUSS_POINTS).expect("4 points is a valid rule");
    let exact_inputs = exact_input_cost(problem, input, &rule);
    let elastic = problem.elastic_range();
    let elastic_only = problem.strain_reads_elastic_only();
    let mut qe = vec![0.0; elastic.len()];
    let mut x = vec![0.0; problem.model.n_state()];
    let mut u = vec![0.0; problem.model.n_rigid()];
    let (mut strain, mut inputs) = (0.0, 0.0);
    let path = problem.path_terms();
    let mut ws = (!path.is_empty()).then(|| problem.workspace());
    let mut path_costs = vec![0.0; path.len()];
    for w in trajectory_breaks(solution, input, &[], t_end).windows(2) {
        let half = 0.5 * (w[1] - w[0]);
        for &(xi, wt) in &rule {
            let t = w[0] + half * (1.0 + xi);
            if let Some(ws) = ws.as_mut() {
                solution.eval(t, &mut x);
                input.accel(t, &mut u);
                for (term, acc) in path.iter().zip(&mut path_costs) {
                    // A failed evaluation makes the cost NaN, which fails the evaluation.
                    *acc += half * wt * term.rate(&problem.model, ws, &x, &u).unwrap_or(f64::NAN);
                }
            }
            strain += half
                * wt
                * if elastic_only {
                    solution.eval_range(t, elastic.clone(), &mut qe);
                    problem.strain_rate_elastic(&qe)
                } else {
                    // The dynamic measure also needs the joint angles.
                    solution.eval(t, &mut x);
                    problem.strain_rate(&x)
                };
            if exact_inputs.is_none() {
                input.accel(t, &mut u);
                inputs += half * wt * problem.input_rate(&u);
            }
        }
    }
    let inputs = exact_inputs.unwrap_or(inputs);
    let mut c = Costs::new(problem.final_cost(solution.final_state()), strain, inputs);
    for (term, v) in path.iter().zip(path_costs) {
        c.add(term.term(), v);
    }
    c
}

/// One output row of a simulated trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// State x = (q_r, q_e, q̇_r, q̇_e).
    pub x: Vec<f64>,
    /// Joint accelerations u, rad/s².
    pub u: Vec<f64>,
    /// Joint torques τ (eq. 2.13), N·m.
    pub tau: Vec<f64>,
    /// Strain energy of the beams ½ q_eᵀ K_s q_e, J.
    pub strain_energy: f64,
    /// |∫₀ᵗ τ·q̇_r dt − ∫₀ᵗ q̇_eᵀ D q̇_e dt − (E_total(t) − E_total(0))| relative to the
    /// trajectory's energy scale.
    pub energy_residual: f64,
}

/// What a trajectory costs and how well its integration conserves energy.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    /// Final, Strain, Inputs and Total of J.
    pub costs: Costs,
    /// Largest strain energy of the beams over the motion, J.
    pub max_strain_energy: f64,
    /// Largest relative energy-check residual (thesis §3.2.4) over the motion: the joint work
    /// against the change of total energy plus the work dissipated by structural damping.
    pub energy_check_max_rel_error: f64,
    /// Work dissipated by the structural damping over [0, T], ∫ q̇_eᵀ D q̇_e dt, J (0 for an
    /// undamped model).
    pub dissipated_work: f64,
    /// Rows at the requested sample times.
    pub samples: Vec<Sample>,
}

/// Analyses a simulated trajectory: the integrals of J, the joint work, and rows at
/// `sample_times` (s, ascending, within [0, T]).
///
/// The integrals use 4-point Gauss–Legendre quadrature on every interval between CVODE's steps,
/// the input's breakpoints and the sample times; on each such interval the dense output is one
/// Hermite polynomial (quintic, cubic on the first steps) and u is smooth, so the quadrature
/// adds an error far below the integration tolerance. The input term of a piecewise-cubic
/// input ([`JointInput::polynomial_degree`]) is instead integrated on the input's breakpoints
/// alone, where the rule is exact, as [`costs`] does.
pub fn analyse<I: JointInput>(
    problem: &Problem,
    solution: &Solution,
    input: &I,
    sample_times: &[f64],
) -> Result<Analysis, SimError> {
    let model = &problem.model;
    let (m, nc) = (model.n_rigid(), model.n_coords());
    let n = 2 * nc;
    let t_end = problem.task.duration;
    let breaks = trajectory_breaks(solution, input, sample_times, t_end);
    let rule = gauss_legendre(GAUSS_POINTS).expect("4 points is a valid rule");
    let exact_inputs = exact_input_cost(problem, input, &rule);
    let mut ws = problem.workspace();
    let mut x = vec![0.0; n];
    let mut u = vec![0.0; m];
    let mut tau = vec![0.0; m];
    let power =
        |t: f64, x: &mut Vec<f64>, u: &mut Vec<f64>, tau: &mut Vec<f64>, ws: &mut Workspace| {
            solution.eval(t, x);
            input.accel(t, u);
            model.inverse_dynamics(ws, x, u, tau)?;
            Ok::<f64, SimError>((0..m).map(|i| tau[i] * x[nc + i]).sum())
        };

    let (mut strain, mut inputs, mut work, mut dissipated) = (0.0, 0.0, 0.0, 0.0);
    let path = problem.path_terms();
    let mut path_costs = vec![0.0; path.len()];
    let mut residuals = Vec::with_capacity(breaks.len());
    let mut scale: f64 = 0.0;
    let mut max_strain_energy: f64 = 0.0;
    let e0 = model.energy(&mut ws, &problem.x0[..nc], &problem.x0[nc..])?;
    let mut samples = Vec::with_capacity(sample_times.len());
    let mut next_sample = 0;
    for (k, &tb) in breaks.iter().enumerate() {
        if k > 0 {
            let ta = breaks[k - 1];
            let half = 0.5 * (tb - ta);
            for &(xi, w) in &rule {
                let t = ta + half * (1.0 + xi);
                let p = power(t, &mut x, &mut u, &mut tau, &mut ws)?;
                for (term, acc) in path.iter().zip(&mut path_costs) {
                    *acc += half * w * term.rate(model, &mut ws, &x, &u)?;
                }
                work += half * w * p;
                dissipated += half * w * model.damping_power(&x[nc + m..]);
                strain += half * w * problem.strain_rate(&x);
                if exact_inputs.is_none() {
                    inputs += half * w * problem.input_rate(&u);
                }
            }
        }
        solution.eval(tb, &mut x);
        let e = model.energy(&mut ws, &x[..nc], &x[nc..])?;
        scale = scale.max(e.kinetic + e.strain + e.hinge + (e.gravity - e0.gravity).abs());
        max_strain_energy = max_strain_energy.max(e.strain);
        let residual = (work - dissipated - (e.total() - e0.total())).abs();
        residuals.push(residual);
        while next_sample < sample_times.len()
            && (sample_times[next_sample] - tb).abs() <= 1e-12 * t_end
        {
            power(tb, &mut x, &mut u, &mut tau, &mut ws)?;
            samples.push(Sample {
                t: tb,
                x: x.clone(),
                u: u.clone(),
                tau: tau.clone(),
                strain_energy: e.strain,
                energy_residual: residual,
            });
            next_sample += 1;
        }
    }
    let scale = if scale > 0.0 { scale } else { 1.0 };
    for s in &mut samples {
        s.energy_residual /= scale;
    }
    let energy_check_max_rel_error = residuals.iter().fold(0.0_f64, |a, r| a.max(r / scale));
    let final_ = problem.final_cost(solution.final_state());
    let inputs = exact_inputs.unwrap_or(inputs);
    let mut costs = Costs::new(final_, strain, inputs);
    for (term, v) in path.iter().zip(path_costs) {
        costs.add(term.term(), v);
    }
    Ok(Analysis {
        costs,
        max_strain_energy,
        energy_check_max_rel_error,
        dissipated_work: dissipated,
        samples,
    })
}
