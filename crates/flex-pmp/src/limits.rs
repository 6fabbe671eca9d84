//! Hard limits of a task (`[limits]`): per-joint bounds on the joint rate, acceleration, torque
//! and angle, and how the optimiser enforces them (docs/method.md §8).
//!
//! Each limit bounds a signal g(t) of one joint, lo ≤ g(t) ≤ hi on [0, T]: q̇_j (rad/s), q̈_j =
//! u_j (rad/s²) and τ_j (N·m, inverse dynamics of the model along the trajectory) within ±max,
//! q_j (rad) within [lo, hi]. The optimiser adds the exterior penalty
//!
//! P = (μ/2T) Σ_ℓ ∫₀ᵀ v_ℓ(t)² dt,  v_ℓ = (max(0, g_ℓ − b_ℓ) + max(0, a_ℓ − g_ℓ)) / s_ℓ,
//!
//! with the band [a, b] the limit tightened by a margin ([`LIMIT_MARGIN`] of its scale s, the
//! maximum magnitude or half the angle range), to J's [`Term::Limits`], and raises μ tenfold
//! ([`enforce`]) until every limit holds to [`LIMIT_TOLERANCE`] of its scale.
//!
//! - Rate, acceleration and angle of the clamped splines are linear in the knot values U
//!   (q̇ = ∫u, q = q₀ + ∫∫u from rest), so their penalties are [`KnotTerm`]s: the integral is a
//!   Gauss sum on every knot interval, and the penalty's gradient and Hessian (the active
//!   nodes' rows, the penalty being piecewise quadratic in U) are exact.
//! - Torque depends on the state: it is a [`PathTerm`], a running cost in the costate
//!   equations. Why not a penalty on samples of the trajectory with an adjoint: that is the
//!   same integral discretised by fixed nodes, whose adjoint would need jumps of the costate at
//!   every node; as a running cost the costate, the Hamiltonian's input gradient and the exact
//!   Hessian (∫ zᵀ∇²L z with τ's second derivatives on hyper-dual numbers) take it exactly as
//!   they take the Strain term, with CVODE's error control on its integral.

use crate::input::{JointInput, KnotInput, Mode, QuinticInput};
use crate::optimize::{optimize_run, Event, OptimizeError, OptimizeResult, Plan, Settings, Start};
use crate::problem::Problem;
use crate::simulate::{costs, integrator_options, simulate, SimError};
use crate::spline::{gauss_legendre, SplineBasis, SplineError};
use crate::terms::{KnotTerm, PathTerm, Term};
use flex_cvode::{Integrator, Solution};
use flex_multibody::file::source::{KeyPath, Source};
use flex_multibody::file::FileError;
use flex_multibody::{DynamicsError, Model, Workspace};
use nalgebra::DMatrix;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::sync::Arc;

/// The penalty keeps a signal within its limit less this fraction of the limit's scale (the
/// maximum magnitude, or half an angle range; for an angle at most half the distance from the
/// start or goal to the bound): the exterior penalty's optimum lies slightly outside its band,
/// and the margin puts that slightly inside the limit.
pub const LIMIT_MARGIN: f64 = 0.005;

/// A limit holds when its largest violation is at most this fraction of its scale: 0.1 %.
pub const LIMIT_TOLERANCE: f64 = 1e-3;

/// The penalty weight's factor from one stage of [`enforce`] to the next.
pub const WEIGHT_STEP: f64 = 10.0;

/// The raises of the penalty weight after the first stage: the last stage's weight is 10⁶ times
/// the first's. A limit still violated there is infeasible (or so nearly so that the penalty
/// cannot tell).
pub const MAX_RAISES: usize = 6;

/// Gauss panels per knot interval, and points per panel, of the knot-based limits' integrals:
/// 8 nodes per interval.
const PANELS: usize = 2;
const POINTS: usize = 4;

/// What a limit bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitKind {
    /// The joint rate q̇_j, rad/s.
    Rate,
    /// The joint acceleration q̈_j = u_j, rad/s².
    Acceleration,
    /// The joint torque τ_j of inverse dynamics (eq. 2.13), N·m.
    Torque,
    /// The joint angle q_j, rad (degrees in files and reports).
    Angle,
}

impl LimitKind {
    /// Every kind, in the order of the task file's documentation.
    pub const ALL: [LimitKind; 4] = [
        LimitKind::Rate,
        LimitKind::Acceleration,
        LimitKind::Torque,
        LimitKind::Angle,
    ];

    /// The key in `[limits]`.
    pub fn key(self) -> &'static str {
        match self {
            LimitKind::Rate => "rate",
            LimitKind::Acceleration => "acceleration",
            LimitKind::Torque => "torque",
            LimitKind::Angle => "angle",
        }
    }

    /// The unit of the task file and the reports.
    pub fn unit(self) -> &'static str {
        match self {
            LimitKind::Rate => "rad/s",
            LimitKind::Acceleration => "rad/s²",
            LimitKind::Torque => "N·m",
            LimitKind::Angle => "°",
        }
    }

    /// A value in SI units (rad for angles) in the file's unit.
    pub fn to_file_unit(self, v: f64) -> f64 {
        match self {
            LimitKind::Angle => v.to_degrees(),
            _ => v,
        }
    }

    /// Whether the signal is a function of the knot values alone (not of the state).
    pub fn knot_based(self) -> bool {
        !matches!(self, LimitKind::Torque)
    }
}

/// One limit: lo ≤ g(t) ≤ hi over the move, g the `kind`'s signal of joint `joint`.
#[derive(Debug, Clone, PartialEq)]
pub struct Limit {
    pub kind: LimitKind,
    /// The joint's index in chain order, and its name.
    pub joint: usize,
    pub joint_name: String,
    /// The bounds in SI units (rad for angles); −hi for the magnitudes.
    pub lo: f64,
    pub hi: f64,
}

impl Limit {
    /// The limit's scale s: the maximum magnitude, or half the angle range (SI units).
    pub fn scale(&self) -> f64 {
        0.5 * (self.hi - self.lo)
    }

    /// "the torque limit of shoulder (|τ| ≤ 20 N·m)".
    pub fn describe(&self) -> String {
        let f = |v: f64| tidy(self.kind.to_file_unit(v));
        let bound = match self.kind {
            LimitKind::Angle => format!("{}° ≤ q ≤ {}°", f(self.lo), f(self.hi)),
            LimitKind::Rate => format!("|q̇| ≤ {} rad/s", f(self.hi)),
            LimitKind::Acceleration => format!("|q̈| ≤ {} rad/s²", f(self.hi)),
            LimitKind::Torque => format!("|τ| ≤ {} N·m", f(self.hi)),
        };
        format!(
            "the {} limit of {} ({bound})",
            self.kind.key(),
            self.joint_name
        )
    }

    /// The band [a, b] the penalty keeps the signal in ([`LIMIT_MARGIN`]); `start` and `goal`
    /// are the joint's angles (rad), which an angle's band keeps inside.
    fn band(&self, start: f64, goal: f64) -> (f64, f64) {
        let s = self.scale();
        match self.kind {
            LimitKind::Angle => {
                let room = (self.hi - start.max(goal)).min(start.min(goal) - self.lo);
                let margin = (LIMIT_MARGIN * s).min(0.5 * room.max(0.0));
                (self.lo + margin, self.hi - margin)
            }
            _ => {
                let b = (1.0 - LIMIT_MARGIN) * self.hi;
                (-b, b)
            }
        }
    }
}

/// `v` with at most nine decimals and no trailing zeros.
fn tidy(v: f64) -> String {
    let r = (v * 1e9).round() / 1e9;
    let s = format!("{r}");
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// The raw `[limits]` table of a task file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawLimits {
    rate: Option<BTreeMap<String, f64>>,
    acceleration: Option<BTreeMap<String, f64>>,
    torque: Option<BTreeMap<String, f64>>,
    angle: Option<BTreeMap<String, Vec<f64>>>,
}

/// The limits of a task file's `[limits]` table at `key`, checked: magnitudes positive, angle
/// ranges `[lo, hi]` with lo < hi (degrees) that hold the start and goal angles (`start_deg`,
/// `goal_deg`), joints named as in the model (`joint_index`).
pub(crate) fn parse_limits(
    src: &Source,
    key: &KeyPath,
    raw: RawLimits,
    joint_index: &dyn Fn(&KeyPath, &str) -> Result<usize, FileError>,
    start_deg: &[f64],
    goal_deg: &[f64],
) -> Result<Vec<Limit>, FileError> {
    let mut limits = Vec::new();
    for (kind, table) in [
        (LimitKind::Rate, raw.rate),
        (LimitKind::Acceleration, raw.acceleration),
        (LimitKind::Torque, raw.torque),
    ] {
        let tk = key.key(kind.key());
        for (name, &value) in table.iter().flatten() {
            let k = tk.key(name);
            let joint = joint_index(&k, name)?;
            let max = src.positive(&k, value, &format!("{}, a maximum magnitude", kind.unit()))?;
            limits.push(Limit {
                kind,
                joint,
                joint_name: name.clone(),
                lo: -max,
                hi: max,
            });
        }
    }
    let tk = key.key("angle");
    for (name, range) in raw.angle.iter().flatten() {
        let k = tk.key(name);
        let joint = joint_index(&k, name)?;
        let [lo, hi] = range[..] else {
            return Err(src.error(
                &k,
                format!(
                    "must be [lower, upper] in degrees, got {} number{}",
                    range.len(),
                    if range.len() == 1 { "" } else { "s" }
                ),
            ));
        };
        let lo = src.finite(&k, lo, "degrees")?;
        let hi = src.finite(&k, hi, "degrees")?;
        if lo >= hi {
            return Err(src.error(
                &k,
                format!("the lower bound {lo}° must be below the upper bound {hi}°"),
            ));
        }
        for (what, angle) in [("start", start_deg[joint]), ("goal", goal_deg[joint])] {
            if angle < lo || angle > hi {
                return Err(src.error(
                    &k,
                    format!(
                        "the {what} angle {angle}° of joint \"{name}\" is outside the limit [{lo}°, {hi}°]"
                    ),
                ));
            }
        }
        limits.push(Limit {
            kind: LimitKind::Angle,
            joint,
            joint_name: name.clone(),
            lo: lo.to_radians(),
            hi: hi.to_radians(),
        });
    }
    Ok(limits)
}

/// The penalty of one knot-based limit on one knot grid: with z_k = Σ_c w_c U_{k,c} (w_c the
/// limit's joint's weight in channel c), g(t_i) = g₀ + (A z)_i at the Gauss nodes t_i, A's
/// rows the cardinal splines' u, ∫u or ∫∫u there.
#[derive(Debug)]
struct KnotLimit {
    rows: DMatrix<f64>,
    /// μ w_i / (T s²) per node (w_i the Gauss weight, s).
    weights: Vec<f64>,
    channel_weights: Vec<f64>,
    offset: f64,
    band: (f64, f64),
}

impl KnotLimit {
    fn excess(&self, g: f64) -> f64 {
        let (a, b) = self.band;
        if g > b {
            g - b
        } else if g < a {
            g - a
        } else {
            0.0
        }
    }
}

impl KnotTerm for KnotLimit {
    fn term(&self) -> Term {
        Term::Limits
    }

    fn evaluate(
        &self,
        values: &[f64],
        gradient: Option<&mut [f64]>,
        hessian: Option<&mut DMatrix<f64>>,
    ) -> f64 {
        let ch = self.channel_weights.len();
        let nk = self.rows.ncols();
        let z = nalgebra::DVector::from_fn(nk, |k, _| {
            (0..ch)
                .map(|c| self.channel_weights[c] * values[k * ch + c])
                .sum::<f64>()
        });
        let g = &self.rows * &z;
        let mut value = 0.0;
        let mut r = nalgebra::DVector::zeros(g.len());
        let mut active = Vec::new();
        for i in 0..g.len() {
            let e = self.excess(self.offset + g[i]);
            if e != 0.0 {
                value += 0.5 * self.weights[i] * e * e;
                r[i] = self.weights[i] * e;
                active.push(i);
            }
        }
        if active.is_empty() {
            return 0.0;
        }
        if let Some(grad) = gradient {
            let gz = self.rows.tr_mul(&r);
            for k in 0..nk {
                for c in 0..ch {
                    grad[k * ch + c] += self.channel_weights[c] * gz[k];
                }
            }
        }
        if let Some(h) = hessian {
            let mut b = DMatrix::zeros(active.len(), nk);
            for (row, &i) in active.iter().enumerate() {
                let sw = self.weights[i].sqrt();
                for k in 0..nk {
                    b[(row, k)] = sw * self.rows[(i, k)];
                }
            }
            let hz = b.tr_mul(&b);
            for k in 0..nk {
                for l in 0..nk {
                    let v = hz[(k, l)];
                    for c in 0..ch {
                        for d in 0..ch {
                            h[(k * ch + c, l * ch + d)] +=
                                self.channel_weights[c] * self.channel_weights[d] * v;
                        }
                    }
                }
            }
        }
        value
    }
}

/// The penalties of `problem`'s knot-based limits on the knot grid `basis` in `mode`, at the
/// problem's penalty weight (none at weight 0); joints the parameterisation does not move have none (their
/// signal is constant, within its limit by the task's checks).
pub fn knot_terms(
    problem: &Problem,
    basis: &SplineBasis,
    mode: Mode,
) -> Result<Vec<Box<dyn KnotTerm>>, SplineError> {
    let limits: Vec<&Limit> = problem
        .task
        .limits
        .iter()
        .filter(|l| l.kind.knot_based())
        .collect();
    if limits.is_empty() || problem.limit_weight == 0.0 {
        return Ok(Vec::new());
    }
    let param = KnotInput::zeros(problem, mode, basis.clone())?;
    let ch = KnotInput::channels_of(problem, mode);
    let nodes = basis.composite_nodes(PANELS, POINTS)?;
    let cardinals = (0..basis.knot_count())
        .map(|k| basis.cardinal_spline(k))
        .collect::<Result<Vec<_>, _>>()?;
    let t_end = problem.task.duration;
    let mut terms: Vec<Box<dyn KnotTerm>> = Vec::new();
    for l in limits {
        let channel_weights: Vec<f64> = (0..ch).map(|c| param.joint_weight(l.joint, c)).collect();
        if channel_weights.iter().all(|&w| w == 0.0) {
            continue;
        }
        let rows = DMatrix::from_fn(nodes.len(), cardinals.len(), |i, k| {
            let v = cardinals[k].eval(nodes[i].0);
            match l.kind {
                LimitKind::Rate => v.int1,
                LimitKind::Acceleration => v.u,
                _ => v.int2,
            }
        });
        let s = l.scale();
        let coef = problem.limit_weight / (t_end * s * s);
        let (start, goal) = (problem.task.start[l.joint], problem.task.goal[l.joint]);
        terms.push(Box::new(KnotLimit {
            rows,
            weights: nodes.iter().map(|&(_, w)| coef * w).collect(),
            channel_weights,
            offset: if l.kind == LimitKind::Angle {
                start
            } else {
                0.0
            },
            band: l.band(start, goal),
        }));
    }
    Ok(terms)
}

/// The torque limits' penalty as a running cost: L = (μ/2T) Σ_j (excess of τ_j over its band /
/// s_j)².
#[derive(Debug)]
struct TorqueLimits {
    /// (joint, band, μ/(T s²)).
    joints: Vec<(usize, (f64, f64), f64)>,
}

/// The torque limits' working arrays: τ, the residuals r_j, and τ's Jacobian in (x, u), sized
/// for the model at first use. The cost and derivative quadratures call the integrand at every
/// node, from several threads (the starts, the robust variants), so each thread keeps its own
/// and nothing is allocated per node.
#[derive(Default)]
struct TorqueScratch {
    tau: Vec<f64>,
    r: Vec<f64>,
    jac: DMatrix<f64>,
}

impl TorqueScratch {
    fn sized(&mut self, n: usize, m: usize) -> &mut Self {
        if self.tau.len() != m || self.jac.ncols() != n + m {
            self.tau = vec![0.0; m];
            self.r = vec![0.0; m];
            self.jac = DMatrix::zeros(m, n + m);
        }
        self
    }
}

thread_local! {
    static TORQUE_SCRATCH: std::cell::RefCell<TorqueScratch> =
        std::cell::RefCell::new(TorqueScratch::default());
}

impl TorqueLimits {
    fn excess(band: (f64, f64), tau: f64) -> f64 {
        if tau > band.1 {
            tau - band.1
        } else if tau < band.0 {
            tau - band.0
        } else {
            0.0
        }
    }

    /// Runs `f` on this thread's scratch after filling its torques and the penalty's
    /// residuals r_j = coef·excess (zero where within) at (x, u).
    fn with_residuals<T>(
        &self,
        model: &Model,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        f: impl FnOnce(&mut TorqueScratch, &mut Workspace) -> Result<T, DynamicsError>,
    ) -> Result<T, DynamicsError> {
        TORQUE_SCRATCH.with(|cell| {
            let mut guard = cell.borrow_mut();
            let sc = guard.sized(model.n_state(), model.n_rigid());
            model.inverse_dynamics(ws, x, u, &mut sc.tau)?;
            sc.r.iter_mut().for_each(|v| *v = 0.0);
            for &(j, band, coef) in &self.joints {
                sc.r[j] = coef * Self::excess(band, sc.tau[j]);
            }
            f(sc, ws)
        })
    }
}

impl PathTerm for TorqueLimits {
    fn term(&self) -> Term {
        Term::Limits
    }

    fn rate(
        &self,
        model: &Model,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
    ) -> Result<f64, DynamicsError> {
        self.with_residuals(model, ws, x, u, |sc, _| {
            Ok(self
                .joints
                .iter()
                .map(|&(j, band, coef)| 0.5 * coef * Self::excess(band, sc.tau[j]).powi(2))
                .sum())
        })
    }

    fn gradient(
        &self,
        model: &Model,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        gx: &mut [f64],
        gu: &mut [f64],
    ) -> Result<bool, DynamicsError> {
        self.with_residuals(model, ws, x, u, |sc, ws| {
            if sc.r.iter().all(|&v| v == 0.0) {
                return Ok(false);
            }
            let (n, m) = (model.n_state(), model.n_rigid());
            model.inverse_dynamics_jacobian(ws, x, u, &mut sc.tau, &mut sc.jac)?;
            for j in 0..m {
                let rj = sc.r[j];
                if rj == 0.0 {
                    continue;
                }
                for c in 0..n {
                    gx[c] += rj * sc.jac[(j, c)];
                }
                for c in 0..m {
                    gu[c] += rj * sc.jac[(j, n + c)];
                }
            }
            Ok(true)
        })
    }

    fn hessian(
        &self,
        model: &Model,
        ws: &mut Workspace,
        x: &[f64],
        u: &[f64],
        w: &mut DMatrix<f64>,
    ) -> Result<bool, DynamicsError> {
        self.with_residuals(model, ws, x, u, |sc, ws| {
            if sc.r.iter().all(|&v| v == 0.0) {
                return Ok(false);
            }
            let (n, m) = (model.n_state(), model.n_rigid());
            model.inverse_dynamics_jacobian(ws, x, u, &mut sc.tau, &mut sc.jac)?;
            // Gauss–Newton part coef ∇τ_j ∇τ_jᵀ on the active joints, and r_j ∇²τ_j.
            for &(j, _, coef) in &self.joints {
                if sc.r[j] == 0.0 {
                    continue;
                }
                for a in 0..n + m {
                    for b in 0..n + m {
                        w[(a, b)] += coef * sc.jac[(j, a)] * sc.jac[(j, b)];
                    }
                }
            }
            model.inverse_dynamics_hessian(ws, x, u, &sc.r, w)?;
            Ok(true)
        })
    }
}

/// The running-cost terms of the task's state-dependent limits (torque) at penalty weight
/// `weight` (μ): none without torque limits or at weight 0.
pub fn path_terms(problem_task: &crate::task::Task, weight: f64) -> Vec<Arc<dyn PathTerm>> {
    if weight == 0.0 {
        return Vec::new();
    }
    let t_end = problem_task.duration;
    let joints: Vec<(usize, (f64, f64), f64)> = problem_task
        .limits
        .iter()
        .filter(|l| l.kind == LimitKind::Torque)
        .map(|l| {
            let s = l.scale();
            let band = l.band(0.0, 0.0);
            (l.joint, band, weight / (t_end * s * s))
        })
        .collect();
    if joints.is_empty() {
        Vec::new()
    } else {
        vec![Arc::new(TorqueLimits { joints })]
    }
}

/// How one limit fared on a trajectory.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LimitCheck {
    pub kind: LimitKind,
    pub joint: String,
    /// The limit's bounds, in `unit`.
    pub lower: f64,
    pub upper: f64,
    /// The unit of the bounds and the signal: rad/s, rad/s², N·m or °.
    pub unit: &'static str,
    /// The signal's extremes over the move, in `unit`.
    pub min: f64,
    pub max: f64,
    /// How far the signal leaves the bounds at worst (≥ 0, in `unit`), and as a fraction of
    /// the limit's scale.
    pub violation: f64,
    pub relative_violation: f64,
    /// When the worst violation (or the closest approach to a bound) occurs, s.
    pub time_s: f64,
    /// Whether the violation is within [`LIMIT_TOLERANCE`].
    pub satisfied: bool,
}

/// Every limit of a task on one trajectory.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LimitReport {
    /// Every limit holds (to [`LIMIT_TOLERANCE`]).
    pub satisfied: bool,
    /// The penalty weight μ of the last stage of [`enforce`] (dimensionless).
    pub weight: f64,
    pub limits: Vec<LimitCheck>,
}

impl LimitReport {
    /// The limit that fails worst (by relative violation), if any does.
    pub fn binding(&self) -> Option<&LimitCheck> {
        self.limits
            .iter()
            .filter(|c| !c.satisfied)
            .max_by(|a, b| a.relative_violation.total_cmp(&b.relative_violation))
    }
}

impl LimitCheck {
    /// "the torque limit of shoulder (±20 N·m) is exceeded by 3.1 N·m (16 %) at t = 1.2 s".
    pub fn describe(&self) -> String {
        let bounds = if self.kind == LimitKind::Angle {
            format!("[{}°, {}°]", tidy(self.lower), tidy(self.upper))
        } else {
            format!("±{} {}", tidy(self.upper), self.unit)
        };
        format!(
            "the {} limit of {} ({bounds}) is exceeded by {:.4} {} ({:.2} %) at t = {:.3} s",
            self.kind.key(),
            self.joint,
            self.violation,
            self.unit,
            100.0 * self.relative_violation,
            self.time_s
        )
    }
}

/// The limits of `problem` checked on a simulated trajectory (`solution` under `input`): every
/// signal at every step of the integrator and 4 Gauss points within each, and at the input's
/// breakpoints. `weight` is recorded in the report.
pub fn check<I: JointInput>(
    problem: &Problem,
    solution: &Solution,
    input: &I,
    weight: f64,
) -> Result<LimitReport, SimError> {
    let model = &problem.model;
    let (m, nc) = (model.n_rigid(), model.n_coords());
    let rule = gauss_legendre(4).expect("4 points is a valid rule");
    let t_end = problem.task.duration;
    let mut times: Vec<f64> = solution
        .times()
        .iter()
        .copied()
        .chain(input.breakpoints())
        .filter(|t| (0.0..=t_end).contains(t))
        .collect();
    times.push(0.0);
    times.push(t_end);
    times.sort_by(|a, b| a.total_cmp(b));
    times.dedup();
    let mut samples = Vec::with_capacity(5 * times.len());
    for w in times.windows(2) {
        samples.push(w[0]);
        let half = 0.5 * (w[1] - w[0]);
        samples.extend(rule.iter().map(|&(xi, _)| w[0] + half * (1.0 + xi)));
    }
    samples.push(t_end);
    let limits = &problem.task.limits;
    // (min, max, worst violation, its time, closest approach's time)
    let mut state: Vec<(f64, f64, f64, f64, f64, f64)> = limits
        .iter()
        .map(|_| {
            (
                f64::INFINITY,
                f64::NEG_INFINITY,
                0.0,
                0.0,
                f64::INFINITY,
                0.0,
            )
        })
        .collect();
    let need_torque = limits.iter().any(|l| l.kind == LimitKind::Torque);
    let mut ws = problem.workspace();
    let (mut x, mut u, mut tau) = (vec![0.0; model.n_state()], vec![0.0; m], vec![0.0; m]);
    for &t in &samples {
        solution.eval(t, &mut x);
        input.accel(t, &mut u);
        if need_torque {
            model.inverse_dynamics(&mut ws, &x, &u, &mut tau)?;
        }
        for (l, st) in limits.iter().zip(state.iter_mut()) {
            let g = match l.kind {
                LimitKind::Rate => x[nc + l.joint],
                LimitKind::Acceleration => u[l.joint],
                LimitKind::Torque => tau[l.joint],
                LimitKind::Angle => x[l.joint],
            };
            st.0 = st.0.min(g);
            st.1 = st.1.max(g);
            let over = (g - l.hi).max(l.lo - g).max(0.0);
            if over > st.2 {
                st.2 = over;
                st.3 = t;
            }
            let gap = (l.hi - g).min(g - l.lo);
            if gap < st.4 {
                st.4 = gap;
                st.5 = t;
            }
        }
    }
    let checks: Vec<LimitCheck> = limits
        .iter()
        .zip(&state)
        .map(|(l, &(lo, hi, over, t_over, _, t_close))| {
            let f = |v: f64| l.kind.to_file_unit(v);
            let relative = over / l.scale();
            LimitCheck {
                kind: l.kind,
                joint: l.joint_name.clone(),
                lower: f(l.lo),
                upper: f(l.hi),
                unit: l.kind.unit(),
                min: f(lo),
                max: f(hi),
                violation: f(over),
                relative_violation: relative,
                time_s: if over > 0.0 { t_over } else { t_close },
                satisfied: relative <= LIMIT_TOLERANCE,
            }
        })
        .collect();
    Ok(LimitReport {
        satisfied: checks.iter().all(|c| c.satisfied),
        weight,
        limits: checks,
    })
}

/// A task whose limits cannot be met, with the limit that binds.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the limits cannot be met: {message}")]
pub struct Infeasible {
    /// The binding limit, described.
    pub message: String,
}

/// Necessary conditions on the rate and acceleration limits of a rest-to-rest move of every
/// joint by Δ = |q_d − q₀| in T: |q̇| ≤ v needs v ≥ Δ/T, |q̈| ≤ a needs a ≥ 4Δ/T² (bang-bang),
/// and both together T ≥ Δ/v + v/a when v²/a < Δ (the trapezoid). A failure names the limit.
pub fn check_feasible(problem: &Problem) -> Result<(), Infeasible> {
    let t = problem.task.duration;
    for j in 0..problem.model.n_rigid() {
        let delta = (problem.task.goal[j] - problem.task.start[j]).abs();
        if delta == 0.0 {
            continue;
        }
        let find = |kind: LimitKind| {
            problem
                .task
                .limits
                .iter()
                .find(|l| l.joint == j && l.kind == kind)
        };
        let name = problem.model.joint_names().nth(j).unwrap_or("?").to_owned();
        let degrees = delta.to_degrees();
        if let Some(l) = find(LimitKind::Rate) {
            if l.hi * t < delta {
                return Err(Infeasible {
                    message: format!(
                        "{} is binding: moving {name} by {degrees:.4}° in {t} s needs a rate of at least {:.4} rad/s",
                        l.describe(),
                        delta / t
                    ),
                });
            }
        }
        if let Some(l) = find(LimitKind::Acceleration) {
            if l.hi * t * t < 4.0 * delta {
                return Err(Infeasible {
                    message: format!(
                        "{} is binding: moving {name} by {degrees:.4}° in {t} s from rest to rest needs an acceleration of at least {:.4} rad/s²",
                        l.describe(),
                        4.0 * delta / (t * t)
                    ),
                });
            }
            if let Some(r) = find(LimitKind::Rate) {
                let (v, a) = (r.hi, l.hi);
                if v * v / a < delta && delta / v + v / a > t {
                    return Err(Infeasible {
                        message: format!(
                            "{} and {} bind together: moving {name} by {degrees:.4}° takes at least {:.4} s",
                            r.describe(),
                            l.describe(),
                            delta / v + v / a
                        ),
                    });
                }
            }
        }
    }
    Ok(())
}

/// The natural scale of the penalty weight: J of the task's quintic (eq. 4.1) on the nominal
/// model. The first stage of [`enforce`] weighs the limits by it, so that a violation of the
/// order of the margin costs about what the vibration of a plain move does.
pub fn weight_scale(problem: &Problem) -> Result<f64, OptimizeError> {
    let input = QuinticInput::new(problem)?;
    let mut integ = Integrator::new(problem.model.n_state(), integrator_options(problem))
        .map_err(SimError::from)?;
    let sol = simulate(problem, &input, &mut integ)?;
    let c = costs(problem, &sol, &input);
    Ok(c.physical().max(f64::MIN_POSITIVE))
}

/// The limits of `problem` checked on the optimiser's result `r` on every model the objective
/// sums (the nominal one, or the robust variants): per limit the worst over the models.
pub fn check_result(
    problem: &Problem,
    r: &OptimizeResult,
    weight: f64,
) -> Result<LimitReport, OptimizeError> {
    let basis = SplineBasis::new(problem.task.duration, r.knots)?;
    let input = KnotInput::new(problem, r.mode, basis, &r.values)?;
    let mut report: Option<LimitReport> = None;
    for p in problem.members() {
        let mut integ =
            Integrator::new(p.model.n_state(), integrator_options(p)).map_err(SimError::from)?;
        let sol = simulate(p, &input, &mut integ)?;
        let rep = check(p, &sol, &input, weight)?;
        report = Some(match report {
            None => rep,
            Some(mut acc) => {
                for (a, b) in acc.limits.iter_mut().zip(rep.limits) {
                    a.min = a.min.min(b.min);
                    a.max = a.max.max(b.max);
                    if b.violation > a.violation {
                        a.violation = b.violation;
                        a.relative_violation = b.relative_violation;
                        a.time_s = b.time_s;
                        a.satisfied = b.satisfied;
                    }
                }
                acc.satisfied = acc.limits.iter().all(|c| c.satisfied);
                acc
            }
        });
    }
    Ok(report.expect("a problem has at least one member"))
}

/// The outcome of [`enforce`].
#[derive(Debug, Clone)]
pub struct Enforced {
    /// The last stage's result, with the first stage's starts, every stage's levels, and the
    /// iterations and simulations of all stages.
    pub result: OptimizeResult,
    /// The limits on the result (None for a task without limits).
    pub report: Option<LimitReport>,
    /// The penalty weight μ of every stage run.
    pub weights: Vec<f64>,
}

/// Runs the optimiser ([`optimize_run`]) under the task's limits: stage 0 from `plan` at the
/// penalty weight μ₀ = `weight` or [`weight_scale`], then, while a limit is violated by more
/// than [`LIMIT_TOLERANCE`], again at 10μ from the previous stage's knots (the last level
/// alone), at most [`MAX_RAISES`] times; then [`OptimizeError::Infeasible`] names the limit
/// that binds. Without limits, one plain run. Each stage begins with an [`Event::Stage`] to
/// `observer`.
pub fn enforce(
    problem: &Problem,
    settings: &Settings,
    plan: Plan,
    weight: Option<f64>,
    observer: &mut (dyn FnMut(Event) -> bool + Send),
) -> Result<Enforced, OptimizeError> {
    if problem.task.limits.is_empty() {
        let result = optimize_run(problem, settings, plan, observer)?;
        return Ok(Enforced {
            result,
            report: None,
            weights: Vec::new(),
        });
    }
    check_feasible(problem).map_err(OptimizeError::Infeasible)?;
    let scale = weight_scale(problem)?;
    let mut weight = weight.unwrap_or(scale);
    // A resumed run continues at its stage's weight, with the raises it has had.
    let mut raises = ((weight / scale).log10() / WEIGHT_STEP.log10())
        .round()
        .max(0.0) as usize;
    let mut plan = plan;
    let mut weights = Vec::new();
    let mut merged: Option<OptimizeResult> = None;
    loop {
        weights.push(weight);
        observer(Event::Stage { weight });
        let staged = problem.with_limit_weight(weight);
        let r = optimize_run(&staged, settings, plan, observer)?;
        let interrupted = r.stop == crate::optimize::LevelStop::Interrupted;
        let result = match merged.take() {
            None => r,
            Some(prev) => {
                let mut levels = prev.levels;
                levels.extend(r.levels.iter().cloned());
                OptimizeResult {
                    starts: prev.starts,
                    chosen_start: prev.chosen_start,
                    levels,
                    iterations: prev.iterations + r.iterations,
                    evaluations: prev.evaluations + r.evaluations,
                    ..r
                }
            }
        };
        if interrupted {
            return Ok(Enforced {
                result,
                report: None,
                weights,
            });
        }
        let report = check_result(&staged, &result, weight)?;
        if report.satisfied {
            return Ok(Enforced {
                result,
                report: Some(report),
                weights,
            });
        }
        if raises >= MAX_RAISES {
            let binding = report
                .binding()
                .map(LimitCheck::describe)
                .unwrap_or_default();
            return Err(OptimizeError::Infeasible(Infeasible {
                message: format!(
                    "{binding} even at the penalty weight {weight:.3e} ({} × the first)",
                    WEIGHT_STEP.powi(MAX_RAISES as i32)
                ),
            }));
        }
        raises += 1;
        weight *= WEIGHT_STEP;
        plan = Plan::Fresh(Some(Start {
            knots: result.knots,
            values: result.values.clone(),
        }));
        merged = Some(result);
    }
}
