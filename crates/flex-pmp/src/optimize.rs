//! The PMP trajectory optimiser (thesis ch. 3): J(U) over the knot values of the input splines,
//! its gradient from the costate and the Hamiltonian, BFGS with restart, and knot refinement.

use crate::bfgs::{self, Stop};
pub use crate::evaluator::{costate_options, Evaluator, GradientKind, OptimizeError};
pub use crate::input::Mode;
use crate::problem::{Costs, Problem};
use crate::quintic::quintic_knot_accelerations;
use crate::spline::SplineBasis;
use crate::starts::{InitialGuess, StartKind, StartSettings};
use crate::trust_region;
use nalgebra::{DMatrix, DVector};

/// The default function tolerance of the last level: stop when 50 iterations ([`FINAL_TOL_WINDOW`])
/// together lowered J by less than 0.1 % (50 · 2e-5). On the benchmark tasks the last level
/// otherwise runs to MAXITERS (300 iterations, 4–5 s) for a further 1–2 % in J, less than the
/// spread of the optimum over round-off-sized changes of the start (docs/performance.md);
/// `flex optimize --tol 1e-6 --tol-window 10` (the BFGS defaults) asks for that polish.
pub const FINAL_TOL: f64 = 2e-5;

/// The window of [`FINAL_TOL`].
pub const FINAL_TOL_WINDOW: usize = 50;

/// The Newton levels' iteration limit: on the benchmark tasks a level from a poor start takes
/// 50–120 accepted steps (the valleys of low vibration are long and curved, and the model's
/// region of validity is small), from the previous level's minimum 30–110.
pub const NEWTON_MAX_ITERS: usize = 200;

/// The last Newton level stops when a Newton step would lower J by less than 1e-9 of J (at a
/// positive-definite exact Hessian): below the integration's relative error of J (~1e-9 at the
/// default rtol 1e-8), a first-order condition in the Hessian's norm.
pub const FINAL_DECREASE_TOL: f64 = 1e-9;

/// A last level solved by BFGS has converged when its quasi-Newton model predicts that J
/// cannot fall by more than 1e-6 of J, ½gᵀHg ≤ 1e-6·J (H: the last Newton level's exact
/// Hessian, prolonged, and BFGS's updates). Looser than Newton's test because H is an
/// estimate: at the benchmark tasks' ends the gradient lies mostly along the final joint
/// state's stiff directions (curvature ~40 against ~1e-10 along the valley), where a step of
/// 1e-4 already raises J by 7 %, so BFGS's line searches end at J's noise with a predicted
/// decrease of 4e-8–5e-7 while the exact decrement there is ~1e-9.
pub const FINAL_BFGS_DECREASE_TOL: f64 = 1e-6;

/// The screening rounds of the starts (accepted steps each): after 30 steps a start from the
/// quintic or a swing has left its first, large vibration behind (J within a few times its
/// level's minimum on the testbed and REMSPATIAL), so the better half by J is worth pursuing;
/// after 30 more, the better two.
pub const SCREENING_ROUNDS: [usize; 2] = [30, 30];

/// The starts that finish the first level after the screening.
pub const SCREENING_KEEP: usize = 2;

/// Coarse Newton levels stop at a predicted decrease of 1e-6 of J: the next level moves the
/// minimum by per cent, so the last digits of a coarse minimum are wasted work.
pub const COARSE_DECREASE_TOL: f64 = 1e-6;

/// The most unknowns a level solves by Newton: 254, i.e. 127 knots of two joints (the exact
/// Hessian there costs ~10 gradients; at 255 knots it would cost ~40).
pub const NEWTON_MAX_UNKNOWNS: usize = 256;

/// [`Settings::polish_iters`]'s default: each step at the task's knots costs the exact Hessian of
/// 2N unknowns (3–4 s at N = 400, ~1 s for REMGRAVITY fast at N = 250); from where BFGS stops,
/// the testbed tasks and REMSPATIAL converge within 20–35 steps, 1.3–1.5 % lower, and
/// REMGRAVITY fast, whose valley is long, within ~170 (docs/results.md). A limit only costs
/// time on a run that has not converged by then; 40, the earlier default, left REMGRAVITY fast
/// 0.57 % above its minimum and not `converged`.
pub const POLISH_ITERS: usize = 300;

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
    /// (docs/performance.md). Off by default. (From a Newton level the exact Hessian at its
    /// minimum is always carried over.)
    pub transfer_hessian: bool,
    /// The local method of the levels.
    pub method: Method,
    /// Trust-region Newton settings of the Newton levels; the coarse levels stop at
    /// `coarse_decrease_tol` instead of its `decrease_tol`.
    pub newton: trust_region::Settings,
    /// The predicted relative decrease at which a coarse Newton level stops
    /// ([`trust_region::Settings::decrease_tol`]).
    pub coarse_decrease_tol: f64,
    /// The predicted relative decrease ½gᵀHg/J (H: BFGS's inverse-Hessian approximation) at
    /// which the last level stops when it is a BFGS level ([`bfgs::Settings::decrease_tol`]).
    pub bfgs_decrease_tol: f64,
    /// Levels with more unknowns than this use BFGS under [`Method::Newton`]: the exact
    /// Hessian's sensitivities cost one n-vector per unknown, its quadrature K² per node.
    pub newton_max_unknowns: usize,
    /// Exact Newton steps at most that the last level takes after BFGS, at any size, when it
    /// is a BFGS level under [`Method::Newton`]: the run ends on the exact Hessian's
    /// first-order test (and takes the decrease BFGS's model missed). 0: off.
    pub polish_iters: usize,
    /// The initial guesses of the first level (when no start is given).
    pub starts: StartSettings,
    /// Successive halving of the starts on the first level: every start runs the first
    /// round's iterations, the better half (by J; ties to the earlier start) the second's,
    /// and so on, halving down to [`Settings::screening_keep`]; those finish the level. Empty:
    /// every start runs to the level's end.
    pub screening: Vec<usize>,
    /// The starts that survive the last screening round (≥ 1).
    pub screening_keep: usize,
    /// Threads for the starts (one start per thread; results do not depend on the count);
    /// `None`: rayon's default, one per core.
    pub threads: Option<usize>,
}

/// The local method of a level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Method {
    /// Trust-region Newton with the exact Hessian ([`trust_region`], [`crate::sensitivity`])
    /// on levels of at most [`Settings::newton_max_unknowns`] unknowns, BFGS above.
    Newton,
    /// Preconditioned BFGS on every level (the thesis's quasi-Newton method, fig. 3.1).
    Bfgs,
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
            method: Method::Newton,
            newton: trust_region::Settings {
                max_iters: NEWTON_MAX_ITERS,
                decrease_tol: FINAL_DECREASE_TOL,
                ..trust_region::Settings::default()
            },
            coarse_decrease_tol: COARSE_DECREASE_TOL,
            bfgs_decrease_tol: FINAL_BFGS_DECREASE_TOL,
            newton_max_unknowns: NEWTON_MAX_UNKNOWNS,
            polish_iters: POLISH_ITERS,
            starts: StartSettings::default(),
            screening: SCREENING_ROUNDS.to_vec(),
            screening_keep: SCREENING_KEEP,
            threads: None,
        }
    }

    /// The thesis's method as it was before the Newton levels and the family of starts: BFGS
    /// on every level from the quintic alone.
    pub fn bfgs_from_polynomial(problem: &Problem) -> Self {
        Settings {
            method: Method::Bfgs,
            starts: StartSettings::polynomial_only(),
            ..Settings::for_problem(problem)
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
    /// On the first level, which of the starts (index into [`OptimizeResult::starts`]) and how
    /// many there are; later levels continue the best one (`start` is then its index).
    pub start: usize,
    pub starts: usize,
    /// Iteration within the level (and start), and the run's iterations so far (all starts).
    pub iteration: usize,
    pub total_iterations: usize,
    /// Simulations (forward solves) so far, the run's total (all starts).
    pub evaluations: usize,
    pub value: f64,
    pub gradient_norm: f64,
    /// Current knot values (knot-major).
    pub x: &'a [f64],
}

/// Why a level stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum LevelStop {
    /// Newton: the predicted decrease of a Newton step at a positive-definite exact Hessian
    /// met its tolerance (a first-order condition in the Hessian's norm).
    Converged,
    /// BFGS: the relative decrease of J over its window fell below the tolerance.
    FunctionTolerance,
    /// BFGS: ‖∇J‖ fell below its relative tolerance.
    GradientTolerance,
    /// The iteration limit.
    MaxIterations,
    /// BFGS: a line search failed right after a restart.
    LineSearchFailed,
    /// Newton: no step in a region shrunk to the integration's noise lowered J, and the
    /// predicted decrease had not met its tolerance.
    RadiusCollapsed,
    /// The callback asked to stop.
    Interrupted,
    /// A start the first level's screening dropped (others were better after a round).
    Screened,
}

impl LevelStop {
    /// Whether a convergence test was met.
    pub fn converged(self) -> bool {
        matches!(
            self,
            LevelStop::Converged | LevelStop::FunctionTolerance | LevelStop::GradientTolerance
        )
    }
}

impl From<Stop> for LevelStop {
    fn from(s: Stop) -> Self {
        match s {
            Stop::FunctionTolerance => LevelStop::FunctionTolerance,
            Stop::GradientTolerance => LevelStop::GradientTolerance,
            Stop::DecreaseTolerance => LevelStop::Converged,
            Stop::MaxIterations => LevelStop::MaxIterations,
            Stop::LineSearchFailed => LevelStop::LineSearchFailed,
            Stop::Interrupted => LevelStop::Interrupted,
        }
    }
}

impl From<trust_region::Stop> for LevelStop {
    fn from(s: trust_region::Stop) -> Self {
        match s {
            trust_region::Stop::Converged => LevelStop::Converged,
            trust_region::Stop::MaxIterations => LevelStop::MaxIterations,
            trust_region::Stop::RadiusCollapsed => LevelStop::RadiusCollapsed,
            trust_region::Stop::Interrupted => LevelStop::Interrupted,
        }
    }
}

/// One refinement level's result.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LevelResult {
    pub knots: usize,
    pub method: Method,
    pub cost: Costs,
    pub iterations: usize,
    /// Simulations (forward solves) of the level.
    pub evaluations: usize,
    pub stop: LevelStop,
    /// ‖∇J‖ at the level's end (J per unit of U).
    pub gradient_norm: f64,
    /// The predicted relative decrease of a Newton step, ½gᵀH⁻¹g/J, at the end (Newton levels
    /// with a positive-definite Hessian; `None` otherwise).
    pub predicted_decrease: Option<f64>,
}

/// One start of the first level and where it went.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StartResult {
    pub kind: StartKind,
    /// J at the start and at the end of the first level.
    pub initial_cost: f64,
    pub cost: Costs,
    pub iterations: usize,
    pub stop: LevelStop,
}

/// The optimiser's result.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OptimizeResult {
    /// Final knot values (knot-major, N × channels), rad/s² (1/s² for the line mode).
    pub values: Vec<f64>,
    pub knots: usize,
    pub mode: Mode,
    pub cost: Costs,
    /// The first level's starts (one entry when a start was given), and the index of the one
    /// the later levels continued.
    pub starts: Vec<StartResult>,
    pub chosen_start: usize,
    /// The levels the chosen start went through (its first level included).
    pub levels: Vec<LevelResult>,
    /// Iterations and simulations of the whole run, all starts.
    pub iterations: usize,
    pub evaluations: usize,
    pub gradient_norm: f64,
    /// The last level, at the task's knots, met its convergence test.
    pub converged: bool,
    pub stop: LevelStop,
}

impl OptimizeResult {
    /// The moving joints' knot accelerations (knot-major, N × moving joints, rad/s²), as
    /// `knots.csv` holds them: the optimiser's values, or for the line mode s̈_k (q_d − q₀)_j,
    /// which interpolate to the same joint splines.
    pub fn joint_knot_values(&self, problem: &Problem) -> Vec<f64> {
        match self.mode {
            Mode::Free => self.values.clone(),
            Mode::Line => {
                let dir: Vec<f64> = problem
                    .moving
                    .iter()
                    .map(|&j| problem.task.goal[j] - problem.task.start[j])
                    .collect();
                self.values
                    .iter()
                    .flat_map(|s| dir.iter().map(move |d| s * d))
                    .collect()
            }
        }
    }
}

/// Where to start [`optimize`]: a level's knot count and knot values (a checkpoint, or a
/// user's initial guess).
#[derive(Debug, Clone, PartialEq)]
pub struct Start {
    pub knots: usize,
    pub values: Vec<f64>,
}

/// What one level's local solve hands to the next.
struct LevelOutcome {
    x: Vec<f64>,
    result: LevelResult,
    initial_cost: f64,
    /// The dense inverse-Hessian approximation (row-major), from BFGS or the exact Hessian.
    inverse_hessian: Option<Vec<f64>>,
    stopped: bool,
}

/// Counters shared by the starts' threads, the observer, and the stop request.
struct Shared<'c> {
    iterations: std::sync::atomic::AtomicUsize,
    evaluations: std::sync::atomic::AtomicUsize,
    stop: std::sync::atomic::AtomicBool,
    #[allow(clippy::type_complexity)]
    callback: std::sync::Mutex<&'c mut (dyn FnMut(Event) -> bool + Send)>,
}

impl Shared<'_> {
    /// Tells the observer `e`; its `false` stops the run.
    fn event(&self, e: Event) -> bool {
        use std::sync::atomic::Ordering::Relaxed;
        let go = {
            let mut cb = self.callback.lock().unwrap_or_else(|e| e.into_inner());
            (*cb)(e)
        };
        if !go {
            self.stop.store(true, Relaxed);
        }
        go
    }

    /// Reports an iteration; `false` once the run is to stop.
    fn report(&self, p: &Progress) -> bool {
        if self.stopped() {
            return false;
        }
        self.event(Event::Iteration(p))
    }

    fn stopped(&self) -> bool {
        self.stop.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// Where a level sits in the run, for its progress reports.
#[derive(Clone, Copy)]
struct LevelContext {
    level: usize,
    levels: usize,
    start: usize,
    starts: usize,
    last: bool,
    /// Iterations this level (this start) had done before this call: a screened start runs
    /// its first level in rounds.
    first_iteration: usize,
}

/// How a trust-region solve ended, judged as every Newton solve of the pipeline is: the
/// predicted relative decrease ½gᵀH⁻¹g/J of a full Newton step at its exact Hessian (`None`
/// where H is not positive definite), the level's stop — a region that collapsed at the
/// integration's noise floor where that step would gain less than 1e-7 of J is a minimum to
/// the accuracy J has — and H's Cholesky factor.
fn newton_end(
    out: &trust_region::Outcome,
    cost_total: f64,
) -> (
    Option<f64>,
    LevelStop,
    Option<nalgebra::Cholesky<f64, nalgebra::Dyn>>,
) {
    let chol = out.hessian.clone().cholesky();
    let g = DVector::from_column_slice(&out.gradient);
    let predicted = chol
        .as_ref()
        .map(|c| 0.5 * g.dot(&c.solve(&g)) / cost_total.abs().max(f64::MIN_POSITIVE));
    let mut stop = LevelStop::from(out.stop);
    if stop == LevelStop::RadiusCollapsed && predicted.is_some_and(|d| d <= 1e-7) {
        stop = LevelStop::Converged;
    }
    (predicted, stop, chol)
}

/// Runs one level from `x` with the level's local method.
fn run_level(
    problem: &Problem,
    settings: &Settings,
    knots: usize,
    x: &[f64],
    hinv: Option<Vec<f64>>,
    ctx: LevelContext,
    shared: &Shared,
) -> Result<LevelOutcome, OptimizeError> {
    use std::sync::atomic::Ordering::Relaxed;
    let mut ev = Evaluator::new(problem, knots, settings.mode, settings.gradient)?;
    if ctx.last {
        // The last level ends on a first-order condition: the gradient as accurate as J
        // (the costate at the state's tolerances rather than 100× looser).
        ev.set_costate_tolerance_factor(1.0)?;
    }
    let unknowns = knots * crate::input::KnotInput::channels_of(problem, settings.mode);
    let newton = settings.method == Method::Newton
        && unknowns <= settings.newton_max_unknowns
        && settings.gradient == GradientKind::Exact;
    let initial_cost = ev.costs_at(x)?.total;
    let mut stopped = false;
    // Iterations and evaluations already reported by this level (the shared totals advance by
    // the increments).
    let (mut seen_iters, mut seen_evals) = (0, 0);
    let mut report = |iteration: usize, evaluations: usize, value: f64, gnorm: f64, xr: &[f64]| {
        shared.iterations.fetch_add(iteration - seen_iters, Relaxed);
        shared
            .evaluations
            .fetch_add(evaluations - seen_evals, Relaxed);
        seen_iters = iteration;
        seen_evals = evaluations;
        let go = shared.report(&Progress {
            level: ctx.level,
            knots,
            levels: ctx.levels,
            start: ctx.start,
            starts: ctx.starts,
            iteration: ctx.first_iteration + iteration,
            total_iterations: shared.iterations.load(Relaxed),
            evaluations: shared.evaluations.load(Relaxed),
            value,
            gradient_norm: gnorm,
            x: xr,
        });
        stopped |= !go;
        go
    };
    if newton {
        let mut ts = settings.newton.clone();
        if !ctx.last {
            ts.decrease_tol = settings.coarse_decrease_tol;
        }
        let out = trust_region::minimize(&mut ev, x, &ts, |r| {
            report(r.iteration, r.evaluations, r.value, r.gradient_norm, r.x)
        })?;
        let cost = ev.costs_at(&out.x)?;
        // The exact Hessian at the level's end, inverted for the next level when positive
        // definite; its Newton decrement is the level's first-order measure.
        let g = DVector::from_column_slice(&out.gradient);
        let (predicted_decrease, stop, chol) = newton_end(&out, cost.total);
        let inverse_hessian = chol.map(|c| {
            let inv = c.inverse();
            let n = inv.nrows();
            (0..n * n).map(|k| inv[(k / n, k % n)]).collect()
        });
        Ok(LevelOutcome {
            result: LevelResult {
                knots,
                method: Method::Newton,
                cost,
                iterations: out.iterations,
                evaluations: ev.evaluations,
                stop,
                gradient_norm: g.norm(),
                predicted_decrease,
            },
            x: out.x,
            initial_cost,
            inverse_hessian,
            stopped,
        })
    } else {
        let mut ls = settings.bfgs.clone();
        if ctx.last {
            ls.decrease_tol = settings.bfgs_decrease_tol;
        } else {
            ls.max_iters = ls.max_iters.min(settings.coarse_max_iters);
            if let Some(t) = settings.coarse_tol {
                ls.tol = t;
            }
            if let Some(w) = settings.coarse_tol_window {
                ls.tol_window = w;
            }
        }
        let out = bfgs::minimize_from(&mut ev, x, hinv, &ls, |r| {
            report(r.iteration, r.evaluations, r.value, r.gradient_norm, r.x)
        })
        .map_err(Box::new)?;
        let cost = ev.costs_at(&out.x)?;
        let gnorm = out.gradient.iter().map(|g| g * g).sum::<f64>().sqrt();
        // ½ gᵀHg/J with BFGS's final inverse-Hessian approximation.
        let predicted_decrease = out.inverse_hessian.as_ref().map(|h| {
            let n = out.gradient.len();
            let g = &out.gradient;
            let ghg: f64 = (0..n)
                .map(|i| g[i] * (0..n).map(|j| h[i * n + j] * g[j]).sum::<f64>())
                .sum();
            0.5 * ghg / cost.total.abs().max(f64::MIN_POSITIVE)
        });
        let mut stop = LevelStop::from(out.stop);
        // A line search that failed at J's noise where the model predicts no worthwhile
        // decrease has found the minimum to J's accuracy.
        if ctx.last
            && stop == LevelStop::LineSearchFailed
            && settings.bfgs_decrease_tol > 0.0
            && predicted_decrease.is_some_and(|d| d <= settings.bfgs_decrease_tol)
        {
            stop = LevelStop::Converged;
        }
        let (mut x, mut cost, mut gnorm, mut predicted_decrease) =
            (out.x, cost, gnorm, predicted_decrease);
        let mut iterations = out.iterations;
        // Exact Newton steps at the task's knots decide where the run ends: on the first-order
        // test of the exact Hessian (the Newton levels' own), not on BFGS's model, whose inverse
        // Hessian in the directions the coarse level did not have is the transfer's guess — on
        // the testbed tasks BFGS stopped 1.3 % above the minimum those steps reach, on task 2
        // after its own test had passed.
        if ctx.last
            && stop != LevelStop::Interrupted
            && settings.method == Method::Newton
            && settings.gradient == GradientKind::Exact
            && settings.polish_iters > 0
            && !shared.stopped()
        {
            let mut ts = settings.newton.clone();
            ts.max_iters = settings.polish_iters;
            ts.decrease_tol = settings.bfgs_decrease_tol;
            let (base_it, base_ev) = (out.iterations, out.evaluations);
            let p = trust_region::minimize(&mut ev, &x, &ts, |r| {
                report(
                    base_it + r.iteration,
                    base_ev + r.evaluations,
                    r.value,
                    r.gradient_norm,
                    r.x,
                )
            })?;
            let c = ev.costs_at(&p.x)?;
            // Judged as the Newton levels are.
            let (pd, st, _) = newton_end(&p, c.total);
            if c.total <= cost.total {
                predicted_decrease = pd;
                gnorm = DVector::from_column_slice(&p.gradient).norm();
                cost = c;
                x = p.x;
            }
            iterations += p.iterations;
            stop = st;
        }
        Ok(LevelOutcome {
            result: LevelResult {
                knots,
                method: Method::Bfgs,
                cost,
                iterations,
                evaluations: ev.evaluations,
                stop,
                gradient_norm: gnorm,
                predicted_decrease,
            },
            x,
            initial_cost,
            inverse_hessian: out.inverse_hessian,
            stopped,
        })
    }
}

/// How a run of [`optimize_run`] begins.
#[derive(Debug, Clone, PartialEq)]
pub enum Plan {
    /// A new run: from the family of [`Settings::starts`], or from the one start given.
    Fresh(Option<Start>),
    /// A run resumed where an interrupted one stopped ([`crate::driver`]'s checkpoints).
    Resume(Resume),
}

/// Where an interrupted run was: its counters and the state of its first level or of the
/// level it was on.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Resume {
    /// Iterations and simulations done before the interruption (all starts).
    pub iterations: usize,
    pub evaluations: usize,
    pub state: ResumeState,
}

/// The resumable state of a run.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "phase", rename_all = "snake_case")]
pub enum ResumeState {
    /// On the first level of a run from its family of starts: the starts that had finished
    /// (the others run again from their initial guesses).
    Starts { finished: Vec<FinishedStart> },
    /// On level `level` (of [`Settings::levels`], from a single start or after the starts): its
    /// knot values when interrupted, the iterations it had done (its budget continues), and the
    /// record of what came before.
    Level {
        level: usize,
        knots: usize,
        values: Vec<f64>,
        iterations: usize,
        starts: Vec<StartResult>,
        chosen_start: usize,
        levels: Vec<LevelResult>,
    },
}

/// A start that finished its first level (or was dropped by the screening): its index in the
/// family, where it ended, its J after each screening round, and the records of it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FinishedStart {
    pub index: usize,
    pub values: Vec<f64>,
    pub start: StartResult,
    pub level: LevelResult,
    pub round_costs: Vec<f64>,
}

/// What [`optimize_run`] tells its observer.
#[derive(Debug, Clone, Copy)]
pub enum Event<'a> {
    /// After every iteration (from the starts' threads, one at a time).
    Iteration(&'a Progress<'a>),
    /// A start finished the first level.
    StartFinished(&'a FinishedStart),
    /// The first level's starts are done: the records of all of them and the index of the one
    /// that continues.
    StartsChosen {
        starts: &'a [StartResult],
        chosen: usize,
    },
    /// A level finished (for the chosen start: its first level and every later one).
    LevelFinished {
        level: usize,
        values: &'a [f64],
        result: &'a LevelResult,
    },
    /// [`crate::limits::enforce`] begins a run at the limits' penalty weight `weight` (μ).
    Stage { weight: f64 },
}

/// Minimises J for `problem`: on the first refinement level the local method runs from every
/// initial guess of [`Settings::starts`] ([`crate::starts::family`]; from `start` alone when
/// one is given), in parallel, and the best (lowest J, the earlier start on a tie) continues;
/// each further level starts from the previous one's solution prolonged to its knots. The
/// choice depends only on the starts' costs, so the result is the same for any thread count.
/// `callback` sees every iteration (from the starts' threads, one at a time) and may stop the
/// run by returning `false`; the result then holds the best point so far with
/// `converged = false`. [`crate::driver::Driver`] adds checkpoints, resume and cancellation.
pub fn optimize(
    problem: &Problem,
    settings: &Settings,
    start: Option<Start>,
    mut callback: impl FnMut(&Progress) -> bool + Send,
) -> Result<OptimizeResult, OptimizeError> {
    optimize_run(problem, settings, Plan::Fresh(start), &mut |e| match e {
        Event::Iteration(p) => callback(p),
        _ => true,
    })
}

/// [`optimize`] from a [`Plan`] (a fresh run or a resumed one), telling `observer` every
/// [`Event`]; `observer` may stop the run by returning `false`.
pub fn optimize_run(
    problem: &Problem,
    settings: &Settings,
    plan: Plan,
    observer: &mut (dyn FnMut(Event) -> bool + Send),
) -> Result<OptimizeResult, OptimizeError> {
    let mut levels = settings.levels();
    if settings.method == Method::Newton {
        // Between the last Newton level and the task's knots the BFGS levels gain nothing (on
        // the benchmark tasks J changes by < 1e-5 from 127 knots to the task's 400–500 with
        // BFGS at 255, whose first steps start from a guessed curvature): straight to the
        // last level.
        let ch = crate::input::KnotInput::channels_of(problem, settings.mode);
        let last = *levels.last().expect("at least one level");
        levels.retain(|&n| n == last || n * ch <= settings.newton_max_unknowns);
    }
    let (offset_iters, offset_evals) = match &plan {
        Plan::Resume(r) => (r.iterations, r.evaluations),
        Plan::Fresh(_) => (0, 0),
    };
    let shared = Shared {
        iterations: offset_iters.into(),
        evaluations: offset_evals.into(),
        stop: false.into(),
        callback: std::sync::Mutex::new(observer),
    };
    // The state the later levels continue from: (first level index to run, its knots, its
    // values, iterations already done there, an inverse Hessian, the records so far).
    let (mut li0, x0, mut done, starts, chosen_index, mut results, hinv0, stopped0, current0);
    let mut on_plateau = false;
    match plan {
        Plan::Resume(Resume {
            state:
                ResumeState::Level {
                    level,
                    knots,
                    values,
                    iterations,
                    starts: st,
                    chosen_start,
                    levels: lv,
                },
            ..
        }) => {
            // A run that began from a given start at other knots had that level first.
            li0 = level;
            if levels.get(level) != Some(&knots) {
                levels.retain(|&n| n >= knots);
                if levels.first() != Some(&knots) {
                    levels.insert(0, knots);
                }
                li0 = 0;
            }
            // The level continues from its own values at its own knots.
            current0 = knots;
            x0 = values;
            done = iterations;
            starts = st;
            chosen_index = chosen_start;
            results = lv;
            hinv0 = None;
            stopped0 = false;
        }
        plan => {
            let (guesses, finished): (Vec<InitialGuess>, Vec<FinishedStart>) = match plan {
                Plan::Fresh(Some(s)) => {
                    levels.retain(|&n| n >= s.knots);
                    if levels.first() != Some(&s.knots) {
                        levels.insert(0, s.knots);
                    }
                    let g = vec![InitialGuess {
                        kind: StartKind::Given,
                        values: s.values,
                    }];
                    (g, Vec::new())
                }
                Plan::Fresh(None) => (start_family(problem, settings, levels[0])?, Vec::new()),
                Plan::Resume(Resume {
                    state: ResumeState::Starts { finished },
                    ..
                }) => (start_family(problem, settings, levels[0])?, finished),
                Plan::Resume(_) => unreachable!("handled above"),
            };
            on_plateau = settings.method == Method::Bfgs
                && guesses.len() == 1
                && guesses[0].kind == StartKind::Polynomial
                && settings.coarse_tol.is_some()
                && polynomial_start_on_plateau(problem, settings.mode, levels[0])?;
            let first_settings = plateau_settings(settings, on_plateau);
            let phase = first_level(
                problem,
                &first_settings,
                &levels,
                guesses,
                finished,
                &shared,
            )?;
            li0 = 1;
            current0 = levels[0];
            x0 = phase.best.x;
            done = 0;
            starts = phase.starts;
            chosen_index = phase.chosen;
            hinv0 = phase.best.inverse_hessian;
            stopped0 = phase.best.stopped || shared.stopped();
            results = vec![phase.best.result];
        }
    }
    let settings = &plateau_settings(settings, on_plateau);
    let nlevels = levels.len();
    let nstarts = starts.len().max(1);
    let channels = crate::input::KnotInput::channels_of(problem, settings.mode);
    let mut stopped = stopped0;
    let mut x = x0;
    let mut hinv = hinv0;
    let mut current = current0;
    while li0 < nlevels && !stopped {
        let knots = levels[li0];
        if knots != current {
            let from_newton = results.last().is_some_and(|r| r.method == Method::Newton);
            hinv = match hinv.take() {
                Some(h) if settings.transfer_hessian || from_newton => {
                    transfer_inverse_hessian(problem, current, &h, channels, knots)?
                }
                _ => None,
            };
            x = prolong(problem, current, &x, channels, knots)?;
            current = knots;
        }
        let mut level_settings = settings.clone();
        let budget = |n: usize| n.saturating_sub(done).max(1);
        level_settings.newton.max_iters = budget(level_settings.newton.max_iters);
        level_settings.bfgs.max_iters = budget(level_settings.bfgs.max_iters);
        level_settings.coarse_max_iters = budget(level_settings.coarse_max_iters);
        let out = run_level(
            problem,
            &level_settings,
            knots,
            &x,
            hinv.take(),
            LevelContext {
                level: li0,
                levels: nlevels,
                start: chosen_index,
                starts: nstarts,
                last: li0 + 1 == nlevels,
                first_iteration: 0,
            },
            &shared,
        )?;
        let mut result = out.result;
        result.iterations += done;
        done = 0;
        stopped = out.stopped;
        x = out.x;
        hinv = out.inverse_hessian;
        if !stopped {
            shared.event(Event::LevelFinished {
                level: li0,
                values: &x,
                result: &result,
            });
        }
        results.push(result);
        li0 += 1;
    }
    let last = results.last().expect("at least one level ran").clone();
    let stop = if stopped {
        LevelStop::Interrupted
    } else {
        last.stop
    };
    Ok(OptimizeResult {
        values: x,
        knots: current,
        mode: settings.mode,
        cost: last.cost,
        converged: !stopped && last.stop.converged() && current == settings.knots,
        gradient_norm: last.gradient_norm,
        stop,
        starts,
        chosen_start: chosen_index,
        levels: results,
        iterations: shared.iterations.load(std::sync::atomic::Ordering::Relaxed),
        evaluations: shared
            .evaluations
            .load(std::sync::atomic::Ordering::Relaxed),
    })
}

/// The settings with the coarse levels' tolerance switched off where the thesis's method
/// starts from the quintic on a mirror-symmetric task (see [`Settings::coarse_tol`]).
fn plateau_settings(settings: &Settings, on_plateau: bool) -> Settings {
    let mut s = settings.clone();
    if on_plateau {
        s.coarse_tol = None;
        s.coarse_tol_window = None;
    }
    s
}

/// The family of initial guesses of a fresh run at `knots` knots.
fn start_family(
    problem: &Problem,
    settings: &Settings,
    knots: usize,
) -> Result<Vec<InitialGuess>, OptimizeError> {
    let mut starts = settings.starts.clone();
    // The thesis's method from the quintic on a mirror-symmetric task keeps the strict
    // tolerance on its coarse levels (see `Settings::coarse_tol`); the Coupling Map's path is
    // the start that leaves the plateau.
    if settings.method == Method::Bfgs
        && starts == StartSettings::polynomial_only()
        && settings.coarse_tol.is_some()
        && polynomial_start_on_plateau(problem, settings.mode, knots)?
    {
        starts.coupling_map = false;
    }
    crate::starts::family(problem, knots, settings.mode, &starts)
}

/// The first level's outcome: the records of every start, the chosen one's index, and its
/// level outcome.
struct FirstLevel {
    starts: Vec<StartResult>,
    chosen: usize,
    best: LevelOutcome,
}

/// Runs the first level from every guess not already `finished` (in parallel), screening
/// them in rounds ([`Settings::screening`]), and chooses the best.
fn first_level(
    problem: &Problem,
    settings: &Settings,
    levels: &[usize],
    guesses: Vec<InitialGuess>,
    finished: Vec<FinishedStart>,
    shared: &Shared,
) -> Result<FirstLevel, OptimizeError> {
    use rayon::prelude::*;
    let nlevels = levels.len();
    let nstarts = guesses.len();
    let first = levels[0];
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads.unwrap_or(0))
        .build()?;
    /// A start in the race: where it is, its J after each round it ran, and how it ended.
    struct Runner {
        x: Vec<f64>,
        initial_cost: Option<f64>,
        iterations: usize,
        evaluations: usize,
        round_costs: Vec<f64>,
        outcome: Option<LevelOutcome>,
        /// Finished: converged, stopped by the level's test, or dropped by the screening.
        done: bool,
        dropped: bool,
    }
    let mut runners: Vec<Runner> = guesses
        .iter()
        .map(|g| Runner {
            x: g.values.clone(),
            initial_cost: None,
            iterations: 0,
            evaluations: 0,
            round_costs: Vec::new(),
            outcome: None,
            done: false,
            dropped: false,
        })
        .collect();
    // Starts a resumed run had finished (or dropped) need not run again.
    let mut records: Vec<Option<FinishedStart>> = (0..nstarts).map(|_| None).collect();
    for f in finished {
        if f.index < nstarts && f.values.len() == guesses[f.index].values.len() {
            let r = &mut runners[f.index];
            r.x = f.values.clone();
            r.round_costs = f.round_costs.clone();
            r.done = true;
            r.dropped = f.start.stop == LevelStop::Screened;
            let i = f.index;
            records[i] = Some(f);
        }
    }
    // The record of a start that has finished (or was dropped), as a checkpoint keeps it.
    let record = |i: usize, r: &Runner| -> Option<FinishedStart> {
        let o = r.outcome.as_ref()?;
        let stop = if r.dropped {
            LevelStop::Screened
        } else {
            o.result.stop
        };
        let mut level = o.result.clone();
        level.iterations = r.iterations;
        level.evaluations = r.evaluations;
        level.stop = stop;
        Some(FinishedStart {
            index: i,
            start: StartResult {
                kind: guesses[i].kind.clone(),
                initial_cost: r.initial_cost.unwrap_or(o.initial_cost),
                cost: o.result.cost,
                iterations: r.iterations,
                stop,
            },
            values: o.x.clone(),
            level,
            round_costs: r.round_costs.clone(),
        })
    };
    let mut emitted = vec![false; nstarts];
    // Round budgets: the screening rounds, then the rest of the level.
    let screening = if nstarts > settings.screening_keep.max(1) {
        settings.screening.clone()
    } else {
        Vec::new()
    };
    let rounds = screening.len() + 1;
    let kept_after = |round: usize, alive: usize| -> usize {
        let keep = settings.screening_keep.max(1);
        if round + 1 == rounds - 1 {
            keep.min(alive)
        } else {
            alive.div_ceil(2).max(keep).min(alive)
        }
    };
    for round in 0..rounds {
        let budget = screening.get(round).copied();
        let active: Vec<usize> = (0..nstarts)
            .filter(|&i| !runners[i].done && !runners[i].dropped)
            .collect();
        let step = |i: usize| -> Result<(usize, LevelOutcome), OptimizeError> {
            let r = &runners[i];
            let mut st = settings.clone();
            // The level's own iteration limit for its method, less what the start has done.
            let unknowns = first * crate::input::KnotInput::channels_of(problem, st.mode);
            let total = if st.method == Method::Newton
                && unknowns <= st.newton_max_unknowns
                && st.gradient == GradientKind::Exact
            {
                st.newton.max_iters
            } else if nlevels == 1 {
                st.bfgs.max_iters
            } else {
                st.bfgs.max_iters.min(st.coarse_max_iters)
            };
            let remaining = total.saturating_sub(r.iterations).max(1);
            let b = budget.map_or(remaining, |b| b.min(remaining));
            st.newton.max_iters = b;
            st.bfgs.max_iters = b;
            st.coarse_max_iters = b;
            let o = run_level(
                problem,
                &st,
                first,
                &r.x,
                None,
                LevelContext {
                    level: 0,
                    levels: nlevels,
                    start: i,
                    starts: nstarts,
                    last: nlevels == 1,
                    first_iteration: r.iterations,
                },
                shared,
            )?;
            Ok((i, o))
        };
        let outcomes: Vec<Result<(usize, LevelOutcome), OptimizeError>> = if active.len() == 1 {
            vec![step(active[0])]
        } else {
            pool.install(|| active.par_iter().map(|&i| step(i)).collect())
        };
        let mut first_error = None;
        for o in outcomes {
            match o {
                Ok((i, o)) => {
                    let r = &mut runners[i];
                    r.initial_cost.get_or_insert(o.initial_cost);
                    r.iterations += o.result.iterations;
                    r.evaluations += o.result.evaluations;
                    r.x = o.x.clone();
                    r.round_costs.push(o.result.cost.total);
                    // A start that stopped before its round's budget has met the level's test.
                    let hit_budget = o.result.stop == LevelStop::MaxIterations;
                    r.done = o.stopped || budget.is_none() || !hit_budget;
                    r.outcome = Some(o);
                }
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        // A start whose simulation failed is out of the race.
        for &i in &active {
            if runners[i].outcome.is_none() {
                runners[i].dropped = true;
            }
        }
        if shared.stopped() {
            break;
        }
        if let Some(b) = budget {
            let _ = b;
            // Rank everything still in the race by its latest J; keep the better part.
            let mut alive: Vec<usize> = (0..nstarts).filter(|&i| !runners[i].dropped).collect();
            // J after this round (a start that finished earlier: its final J), so that a
            // resumed run, which knows the recorded starts' J per round, decides the same.
            let cost_at = |i: usize| {
                let rc = &runners[i].round_costs;
                rc.get(round)
                    .or(rc.last())
                    .copied()
                    .unwrap_or(f64::INFINITY)
            };
            alive.sort_by(|&a, &b| cost_at(a).total_cmp(&cost_at(b)).then(a.cmp(&b)));
            let keep = kept_after(round, alive.len());
            for &i in &alive[keep..] {
                runners[i].dropped = true;
            }
        }
        // Tell the observer (a checkpoint) of every start that is now out of the race or done.
        if !shared.stopped() {
            for i in 0..nstarts {
                let r = &runners[i];
                if !emitted[i] && records[i].is_none() && (r.done || r.dropped) {
                    if let Some(f) = record(i, r) {
                        shared.event(Event::StartFinished(&f));
                        emitted[i] = true;
                    }
                }
            }
        }
        if (0..nstarts).all(|i| runners[i].done || runners[i].dropped) {
            break;
        }
        if let Some(e) = first_error {
            if (0..nstarts).all(|i| runners[i].dropped) {
                return Err(e);
            }
        }
    }
    // The records of every start; the best of those that finished the level continues.
    let mut starts = Vec::with_capacity(nstarts);
    let mut finished_runs: Vec<(usize, FinishedStart)> = Vec::new();
    for (i, r) in runners.into_iter().enumerate() {
        if let Some(f) = records[i].take() {
            starts.push(f.start.clone());
            if f.start.stop != LevelStop::Screened {
                finished_runs.push((i, f));
            }
            continue;
        }
        let Some(f) = record(i, &r) else {
            continue;
        };
        let stopped = r.outcome.as_ref().is_some_and(|o| o.stopped);
        if !stopped && !emitted[i] {
            shared.event(Event::StartFinished(&f));
        }
        starts.push(f.start.clone());
        // An interrupted start is still a candidate (the result says the run stopped).
        if f.start.stop != LevelStop::Screened {
            finished_runs.push((i, f));
        }
    }
    let best = finished_runs
        .iter()
        .enumerate()
        .min_by(|(_, a), (_, b)| {
            a.1.start
                .cost
                .total
                .total_cmp(&b.1.start.cost.total)
                .then(a.0.cmp(&b.0))
        })
        .map(|(k, _)| k);
    let Some(best) = best else {
        return Err(OptimizeError::NoStart);
    };
    let (chosen_index, f) = finished_runs.swap_remove(best);
    let chosen = starts
        .iter()
        .position(|s| s == &f.start)
        .unwrap_or(chosen_index.min(starts.len().saturating_sub(1)));
    shared.event(Event::StartsChosen {
        starts: &starts,
        chosen,
    });
    shared.event(Event::LevelFinished {
        level: 0,
        values: &f.values,
        result: &f.level,
    });
    Ok(FirstLevel {
        starts,
        chosen,
        best: LevelOutcome {
            x: f.values,
            result: f.level,
            initial_cost: f.start.initial_cost,
            inverse_hessian: None,
            stopped: shared.stopped(),
        },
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
            method: Method::Bfgs,
            newton: trust_region::Settings::default(),
            coarse_decrease_tol: COARSE_DECREASE_TOL,
            bfgs_decrease_tol: 0.0,
            newton_max_unknowns: NEWTON_MAX_UNKNOWNS,
            polish_iters: 0,
            starts: StartSettings::polynomial_only(),
            screening: Vec::new(),
            screening_keep: 1,
            threads: None,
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
            (1, LevelStop::FunctionTolerance)
        );
        let rem = load("remspatial");
        let plateau = first_level(&rem, None);
        assert_eq!(
            (plateau.iterations, plateau.stop),
            (4, LevelStop::MaxIterations)
        );
        let given = Start {
            knots: 7,
            values: initial_guess(&rem, 7, Mode::Free).unwrap(),
        };
        let from_start = first_level(&rem, Some(given));
        assert_eq!(
            (from_start.iterations, from_start.stop),
            (1, LevelStop::FunctionTolerance)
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
