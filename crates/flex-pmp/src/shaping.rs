//! Input-shaping baselines: the quintic of eq. (4.1) convolved with the ZV and ZVD shapers of
//! Singer & Seering (1990) or the EI shaper of Singhose, Seering & Singer (1994), designed for
//! the model's locked-joint modes at the task's start (docs/method.md §7).
//!
//! A shaper is a train of impulses A_i at times t_i (ΣA_i = 1, t_1 = 0). Convolving a rest-to-
//! rest base move q_b of duration T_b with it gives q(t) = Σ A_i q_b(t − t_i), which reaches the
//! same goal at rest at T_b + t_n; the base quintic is shortened to T_b = T − t_n so that the
//! shaped move takes the task's duration T. Each impulse response of a mode (ω, ζ) cancels the
//! others' after t_n — exactly at the design frequency for ZV and ZVD, to within the tolerance
//! V over a band of frequencies for EI.

use crate::input::JointInput;
use crate::problem::Problem;
use crate::quintic::{JointState, Quintic};
use crate::simulate::{integrator_options, simulate, SimError};
use crate::spline::gauss_legendre;
use flex_cvode::Integrator;
use flex_multibody::{DynamicsError, GravityStiffness};
use nalgebra::{DMatrix, SMatrix, SVector};
use num_dual::{Dual64, DualNum};
use std::f64::consts::PI;

/// The EI shaper's vibration tolerance V: the residual vibration it allows at the design
/// frequency, as a fraction of an unshaped impulse's (5 %, the value Singhose et al. use).
pub const EI_TOLERANCE: f64 = 0.05;

/// A second mode is shaped as well (its shaper convolved with the first mode's) when it holds
/// more than this fraction of the polynomial move's modal strain integral
/// ([`ShapingDesign::strain_shares`]). 1 %: below that, even a complete removal of the second
/// mode's strain changes the baseline's Strain by less than the spread between the shapers.
pub const SECOND_MODE_SHARE: f64 = 0.01;

/// How many modes [`ShapingDesign::strain_shares`] reports (the shaped ones among them).
const REPORTED_MODES: usize = 3;

/// Which shaper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum ShaperKind {
    /// Zero vibration: two impulses, half a damped period long (Singer & Seering 1990).
    Zv,
    /// Zero vibration and zero derivative with respect to frequency: three impulses, one damped
    /// period long (Singer & Seering 1990).
    Zvd,
    /// Extra-insensitive: three impulses, one period long, residual vibration [`EI_TOLERANCE`]
    /// at the design frequency and stationary there (Singhose, Seering & Singer 1994).
    Ei,
}

impl ShaperKind {
    /// Every shaper, shortest first.
    pub const ALL: [ShaperKind; 3] = [ShaperKind::Zv, ShaperKind::Zvd, ShaperKind::Ei];

    /// The lower-case keyword (`zv`, `zvd`, `ei`) of `flex simulate --trajectory`.
    pub fn keyword(self) -> &'static str {
        match self {
            ShaperKind::Zv => "zv",
            ShaperKind::Zvd => "zvd",
            ShaperKind::Ei => "ei",
        }
    }

    /// The name in tables (`ZV`, `ZVD`, `EI`).
    pub fn label(self) -> &'static str {
        match self {
            ShaperKind::Zv => "ZV",
            ShaperKind::Zvd => "ZVD",
            ShaperKind::Ei => "EI",
        }
    }

    /// The shaper whose [`ShaperKind::keyword`] is `word`.
    pub fn from_keyword(word: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.keyword() == word)
    }
}

/// Why a shaper or a shaped move cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum ShapingError {
    #[error("a shaper needs a positive, finite frequency, got {0} Hz")]
    Frequency(f64),
    #[error("a shaper needs a damping ratio in [0, 1), got {0}")]
    Damping(f64),
    #[error("the EI shaper's vibration tolerance must lie in (0, 1), got {0}")]
    Tolerance(f64),
    /// The shaper is at least as long as the task, leaving no time for the base move.
    #[error(
        "the {shaper} shaper lasts {shaper_s:.4} s, which leaves no time for the base quintic \
         in the task's {duration_s} s"
    )]
    DoesNotFit {
        shaper: &'static str,
        shaper_s: f64,
        duration_s: f64,
    },
    #[error("the EI shaper for damping ratio {zeta}: Newton's method did not converge")]
    NoConvergence { zeta: f64 },
    #[error("the modes at the start: {0}")]
    Modes(#[from] DynamicsError),
    #[error("the polynomial move: {0}")]
    Simulation(#[from] SimError),
}

/// One impulse of a shaper.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Impulse {
    /// Time, s (≥ 0).
    pub time: f64,
    /// Amplitude (dimensionless; a shaper's amplitudes sum to 1).
    pub amplitude: f64,
}

/// A train of impulses, the first at t = 0, sorted by time, amplitudes summing to 1.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Shaper {
    impulses: Vec<Impulse>,
}

/// Damped period T_d = 2π/(ω√(1−ζ²)) (s) and K = exp(−ζπ/√(1−ζ²)) of a mode, after checking
/// the mode.
fn period_and_k(frequency_hz: f64, zeta: f64) -> Result<(f64, f64), ShapingError> {
    if !(frequency_hz.is_finite() && frequency_hz > 0.0) {
        return Err(ShapingError::Frequency(frequency_hz));
    }
    if !(zeta.is_finite() && (0.0..1.0).contains(&zeta)) {
        return Err(ShapingError::Damping(zeta));
    }
    let root = (1.0 - zeta * zeta).sqrt();
    Ok((1.0 / (frequency_hz * root), (-zeta * PI / root).exp()))
}

impl Shaper {
    /// The impulses, by time.
    pub fn impulses(&self) -> &[Impulse] {
        &self.impulses
    }

    /// Time of the last impulse t_n, s: how much longer the shaped move is than its base.
    pub fn duration(&self) -> f64 {
        self.impulses.last().map_or(0.0, |i| i.time)
    }

    /// The ZV shaper for a mode of `frequency_hz` (undamped natural frequency) and damping ratio
    /// `zeta`: A = (1, K)/(1 + K) at t = (0, T_d/2).
    pub fn zv(frequency_hz: f64, zeta: f64) -> Result<Self, ShapingError> {
        let (td, k) = period_and_k(frequency_hz, zeta)?;
        let s = 1.0 + k;
        Ok(Self::from_pairs(&[(0.0, 1.0 / s), (0.5 * td, k / s)]))
    }

    /// The ZVD shaper: A = (1, 2K, K²)/(1 + K)² at t = (0, T_d/2, T_d) — the ZV shaper convolved
    /// with itself.
    pub fn zvd(frequency_hz: f64, zeta: f64) -> Result<Self, ShapingError> {
        let (td, k) = period_and_k(frequency_hz, zeta)?;
        let s = (1.0 + k) * (1.0 + k);
        Ok(Self::from_pairs(&[
            (0.0, 1.0 / s),
            (0.5 * td, 2.0 * k / s),
            (td, k * k / s),
        ]))
    }

    /// The EI shaper with vibration tolerance `tolerance` (fraction, 0 < V < 1). Undamped, the
    /// closed form A = ((1+V)/4, (1−V)/2, (1+V)/4) at t = (0, T/2, T); damped, the three
    /// impulses that satisfy the same conditions (residual vibration V at the design frequency,
    /// stationary there, zero at one frequency below and one above), found by Newton's method
    /// continued in ζ from the closed form.
    pub fn ei(frequency_hz: f64, zeta: f64, tolerance: f64) -> Result<Self, ShapingError> {
        period_and_k(frequency_hz, zeta)?;
        if !(tolerance.is_finite() && tolerance > 0.0 && tolerance < 1.0) {
            return Err(ShapingError::Tolerance(tolerance));
        }
        let omega = 2.0 * PI * frequency_hz;
        let x = ei_dimensionless(zeta, tolerance)?;
        let (a1, a3) = (x[0], x[1]);
        Ok(Self::from_pairs(&[
            (0.0, a1),
            (x[2] / omega, 1.0 - a1 - a3),
            (x[3] / omega, a3),
        ]))
    }

    /// The shaper of `kind` (EI with [`EI_TOLERANCE`]) for one mode.
    pub fn design(kind: ShaperKind, frequency_hz: f64, zeta: f64) -> Result<Self, ShapingError> {
        match kind {
            ShaperKind::Zv => Self::zv(frequency_hz, zeta),
            ShaperKind::Zvd => Self::zvd(frequency_hz, zeta),
            ShaperKind::Ei => Self::ei(frequency_hz, zeta, EI_TOLERANCE),
        }
    }

    /// The convolution of two shapers (every pair of impulses: times add, amplitudes multiply),
    /// which cancels the vibration both cancel. Impulses closer than 1e-12 of the duration merge.
    pub fn convolve(&self, other: &Shaper) -> Shaper {
        let mut pairs: Vec<(f64, f64)> = self
            .impulses
            .iter()
            .flat_map(|a| {
                other
                    .impulses
                    .iter()
                    .map(move |b| (a.time + b.time, a.amplitude * b.amplitude))
            })
            .collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        Self::from_pairs(&pairs)
    }

    /// Sorted impulses from (time, amplitude) pairs sorted by time, merging equal times.
    fn from_pairs(pairs: &[(f64, f64)]) -> Shaper {
        let span = pairs.last().map_or(0.0, |p| p.0);
        let mut impulses: Vec<Impulse> = Vec::with_capacity(pairs.len());
        for &(time, amplitude) in pairs {
            match impulses.last_mut() {
                Some(last) if time - last.time <= 1e-12 * span => last.amplitude += amplitude,
                _ => impulses.push(Impulse { time, amplitude }),
            }
        }
        Shaper { impulses }
    }

    /// Residual vibration after the last impulse of a mode of `frequency_hz` and damping ratio
    /// `zeta`, relative to a unit impulse's (Singer & Seering's V):
    /// V = e^{−ζωt_n} √(C² + S²), C, S = Σ A_i e^{ζωt_i} (cos, sin)(ω_d t_i).
    pub fn residual_vibration(&self, frequency_hz: f64, zeta: f64) -> f64 {
        let omega = 2.0 * PI * frequency_hz;
        let wd = omega * (1.0 - zeta * zeta).sqrt();
        let tn = self.duration();
        let (mut c, mut s) = (0.0, 0.0);
        for i in &self.impulses {
            let decay = i.amplitude * (-zeta * omega * (tn - i.time)).exp();
            c += decay * (wd * i.time).cos();
            s += decay * (wd * i.time).sin();
        }
        c.hypot(s)
    }
}

/// The EI conditions in time scaled by the design frequency (τ = ωt) and frequency ratio
/// r = ω'/ω, for unknowns x = (A₁, A₃, τ₂, τ₃, r_lo, r_hi), A₂ = 1 − A₁ − A₃:
/// Z(r_lo) = Z(r_hi) = 0 (four real equations, Z = Σ A_i e^{ζrτ_i} e^{i r√(1−ζ²) τ_i}),
/// e^{−2ζτ₃}|Z(1)|² = V², and d/dr (e^{−2ζrτ₃}|Z(r)|²) = 0 at r = 1 (divided by 2e^{−2ζτ₃}).
fn ei_residual<D: DualNum<Primitive = f64> + Copy>(x: &[D; 6], zeta: f64, v: f64) -> [D; 6] {
    let one = D::from(1.0);
    let amps = [x[0], one - x[0] - x[1], x[1]];
    let times = [D::from(0.0), x[2], x[3]];
    let root = (1.0 - zeta * zeta).sqrt();
    // Z(r) and, at r = 1 only, dZ/dr.
    let z = |r: D| {
        let (mut c, mut s) = (D::from(0.0), D::from(0.0));
        for k in 0..3 {
            let e = amps[k] * (r * times[k] * zeta).exp();
            let phase = r * times[k] * root;
            c += e * phase.cos();
            s += e * phase.sin();
        }
        (c, s)
    };
    let (lo_c, lo_s) = z(x[4]);
    let (hi_c, hi_s) = z(x[5]);
    let (c, s) = z(one);
    let (mut dc, mut ds) = (D::from(0.0), D::from(0.0));
    for k in 0..3 {
        let e = amps[k] * times[k] * (times[k] * zeta).exp();
        let phase = times[k] * root;
        dc += e * (phase.cos() * zeta - phase.sin() * root);
        ds += e * (phase.sin() * zeta + phase.cos() * root);
    }
    let magnitude2 = c * c + s * s;
    [
        lo_c,
        lo_s,
        hi_c,
        hi_s,
        (x[3] * (-2.0 * zeta)).exp() * magnitude2 - v * v,
        -(x[3] * zeta) * magnitude2 + c * dc + s * ds,
    ]
}

/// The EI unknowns (A₁, A₃, τ₂, τ₃, r_lo, r_hi) for damping ratio `zeta` and tolerance `v`.
///
/// A hand-written Newton iteration: six smooth equations in six unknowns with an exact
/// (dual-number) Jacobian, solved at ζ in steps of at most 0.02 from the undamped closed form so
/// that each solve starts within Newton's quadratic basin. Converged when the largest residual
/// is below 1e-13 (the unknowns are O(1): amplitudes, phases in radians, frequency ratios), the
/// level of round-off in the sums.
fn ei_dimensionless(zeta: f64, v: f64) -> Result<[f64; 6], ShapingError> {
    let a = 0.25 * (1.0 + v);
    let phi = (-(1.0 - v) / (1.0 + v)).acos();
    let mut x = [a, a, PI, 2.0 * PI, phi / PI, 2.0 - phi / PI];
    if zeta == 0.0 {
        return Ok(x);
    }
    let steps = (zeta / 0.02).ceil() as usize;
    for step in 1..=steps {
        let z = zeta * step as f64 / steps as f64;
        let mut converged = false;
        for _ in 0..50 {
            let f = ei_residual(&x.map(Dual64::from), z, v).map(|d| d.re);
            if f.iter().all(|r| r.abs() < 1e-13) {
                converged = true;
                break;
            }
            let mut jac = SMatrix::<f64, 6, 6>::zeros();
            for col in 0..6 {
                let mut xd = x.map(Dual64::from);
                xd[col].eps = 1.0;
                let fd = ei_residual(&xd, z, v);
                for row in 0..6 {
                    jac[(row, col)] = fd[row].eps;
                }
            }
            let Some(dx) = jac.lu().solve(&SVector::<f64, 6>::from(f)) else {
                break;
            };
            for k in 0..6 {
                x[k] -= dx[k];
            }
            if !x.iter().all(|v| v.is_finite()) {
                break;
            }
        }
        if !converged {
            return Err(ShapingError::NoConvergence { zeta });
        }
    }
    Ok(x)
}

/// The quintic of eq. (4.1) convolved with a shaper: on every joint
/// q(t) = Σ A_i q_b(t − t_i), q_b the quintic from the task's start to its goal in
/// T_b = T − t_n. Its acceleration is a sum of shifted cubics, so it is a cubic between the
/// impulse times t_i and the ends t_i + T_b of the shifted copies.
#[derive(Debug, Clone)]
pub struct ShapedInput {
    profiles: Vec<Quintic>,
    shaper: Shaper,
    breakpoints: Vec<f64>,
}

impl ShapedInput {
    /// The shaped move for `problem`; fails with [`ShapingError::DoesNotFit`] unless the shaper
    /// is shorter than the task (`label` names it in the message).
    pub fn new(
        problem: &Problem,
        shaper: &Shaper,
        label: &'static str,
    ) -> Result<Self, ShapingError> {
        let t = problem.task.duration;
        let base = t - shaper.duration();
        // The base quintic must last a positive time that the sum of the copies' ends keeps
        // distinct from T: 1e-9 of T is far below any useful base move.
        if base.is_nan() || base <= 1e-9 * t {
            return Err(ShapingError::DoesNotFit {
                shaper: label,
                shaper_s: shaper.duration(),
                duration_s: t,
            });
        }
        let profiles = problem
            .task
            .start
            .iter()
            .zip(&problem.task.goal)
            .map(|(&a, &b)| Quintic::new(a, b, base).expect("the base duration is positive"))
            .collect();
        let mut breakpoints: Vec<f64> = shaper
            .impulses
            .iter()
            .flat_map(|i| [i.time, (i.time + base).min(t)])
            .collect();
        breakpoints.sort_by(|a, b| a.total_cmp(b));
        breakpoints.dedup();
        Ok(ShapedInput {
            profiles,
            shaper: shaper.clone(),
            breakpoints,
        })
    }

    /// The shaper.
    pub fn shaper(&self) -> &Shaper {
        &self.shaper
    }

    /// Duration of the base quintic T_b = T − t_n, s.
    pub fn base_duration(&self) -> f64 {
        self.profiles.first().map_or(0.0, Quintic::t_final)
    }

    /// Angle, rate and acceleration of joint `j` at `t` (s): Σ A_i q_b(t − t_i).
    pub fn joint_state(&self, j: usize, t: f64) -> JointState {
        let p = &self.profiles[j];
        let mut out = JointState::default();
        for i in &self.shaper.impulses {
            let s = p.eval(t - i.time);
            out.q += i.amplitude * s.q;
            out.qd += i.amplitude * s.qd;
            out.qdd += i.amplitude * s.qdd;
        }
        out
    }
}

impl JointInput for ShapedInput {
    fn accel(&self, t: f64, u: &mut [f64]) {
        for (slot, p) in u.iter_mut().zip(&self.profiles) {
            *slot = self
                .shaper
                .impulses
                .iter()
                .map(|i| i.amplitude * p.eval(t - i.time).qdd)
                .sum();
        }
    }

    fn breakpoints(&self) -> Vec<f64> {
        self.breakpoints.clone()
    }

    /// Each shifted quintic's q̈ is a cubic, or zero outside its interval.
    fn polynomial_degree(&self) -> Option<usize> {
        Some(3)
    }
}

/// A mode a shaper is designed for.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DesignMode {
    /// Undamped natural frequency, Hz.
    pub frequency_hz: f64,
    /// Damping ratio ζ.
    pub damping_ratio: f64,
}

/// The modes to shape for a task: the model's locked-joint modes at the start configuration
/// (with gravity's stiffness, as `flex modes` reports them), the first always and the second
/// when the polynomial move puts more than [`SECOND_MODE_SHARE`] of its modal strain into it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ShapingDesign {
    /// The shaped modes, lowest first (one or two).
    pub modes: Vec<DesignMode>,
    /// Share of each of the lowest modes (up to three) in the polynomial move's modal strain
    /// integral: ∫ ½ η_k² φ_kᵀK_sφ_k dt over the sum of these integrals over all modes, with
    /// η = Φᵀ M_ee q_e the modal coordinates at the start (cross terms left out).
    pub strain_shares: Vec<f64>,
}

impl ShapingDesign {
    /// The design for `problem`: its modes at the start and the polynomial move's modal
    /// strain shares (one simulation of the quintic).
    pub fn for_problem(problem: &Problem) -> Result<Self, ShapingError> {
        let model = &problem.model;
        let (m, s) = (model.n_rigid(), model.n_elastic());
        let mut ws = problem.workspace();
        let start = &problem.task.start;
        let modes = model.natural_modes(&mut ws, start, GravityStiffness::Include)?;
        let mut q = vec![0.0; m + s];
        q[..m].copy_from_slice(start);
        let zeros = vec![0.0; m + s];
        let (mass, _) = model.mass_and_nonlinear(&mut ws, &q, &zeros)?;
        let mee = mass.view((m, m), (s, s)).clone_owned();
        // Rows η_k = φ_kᵀ M_ee (the M_ee-orthonormal shapes' inverse) and each mode's strain
        // stiffness φ_kᵀ K_s φ_k.
        let to_modal: DMatrix<f64> = modes.shapes.transpose() * &mee;
        let ks = model.strain_stiffness();
        let modal_ks: Vec<f64> = (0..s)
            .map(|k| {
                let phi = modes.shapes.column(k);
                (phi.transpose() * ks * phi)[(0, 0)]
            })
            .collect();

        let input = crate::input::QuinticInput::new(problem)
            .expect("a loaded task has a positive duration");
        let mut integrator = Integrator::new(model.n_state(), integrator_options(problem))
            .map_err(SimError::from)?;
        let solution = simulate(problem, &input, &mut integrator)?;
        let rule = gauss_legendre(4).expect("4 points is a valid rule");
        let elastic = problem.elastic_range();
        let mut qe = nalgebra::DVector::zeros(s);
        let mut integrals = vec![0.0; s];
        for w in solution.times().windows(2) {
            let half = 0.5 * (w[1] - w[0]);
            for &(xi, wt) in &rule {
                solution.eval_range(w[0] + half * (1.0 + xi), elastic.clone(), qe.as_mut_slice());
                let eta = &to_modal * &qe;
                for k in 0..s {
                    integrals[k] += half * wt * 0.5 * eta[k] * eta[k] * modal_ks[k];
                }
            }
        }
        let total: f64 = integrals.iter().sum();
        let strain_shares: Vec<f64> = integrals
            .iter()
            .take(REPORTED_MODES)
            .map(|v| if total > 0.0 { v / total } else { 0.0 })
            .collect();
        // The model has no structural damping: its locked-joint modes are undamped.
        let damping_ratio = 0.0;
        let shaped = if strain_shares.get(1).is_some_and(|&v| v > SECOND_MODE_SHARE) {
            2
        } else {
            1
        };
        Ok(ShapingDesign {
            modes: modes.frequencies_hz[..shaped.min(s)]
                .iter()
                .map(|&f| DesignMode {
                    frequency_hz: f,
                    damping_ratio,
                })
                .collect(),
            strain_shares,
        })
    }

    /// The shaper of `kind` for the design's modes: one mode's, or the convolution of the two.
    pub fn shaper(&self, kind: ShaperKind) -> Result<Shaper, ShapingError> {
        let mut shaper = Shaper::from_pairs(&[(0.0, 1.0)]);
        for mode in &self.modes {
            shaper = shaper.convolve(&Shaper::design(
                kind,
                mode.frequency_hz,
                mode.damping_ratio,
            )?);
        }
        Ok(shaper)
    }

    /// The shaped quintic of `kind` for `problem`.
    pub fn input(&self, problem: &Problem, kind: ShaperKind) -> Result<ShapedInput, ShapingError> {
        ShapedInput::new(problem, &self.shaper(kind)?, kind.label())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Closed-form amplitudes and times, and zero residual vibration at the design frequency
    /// for ZV and ZVD, damped and undamped.
    #[test]
    fn zv_and_zvd_cancel_their_mode() {
        for zeta in [0.0, 0.05, 0.3] {
            let f = 2.24;
            let td = 1.0 / (f * (1.0 - zeta * zeta).sqrt());
            let k = (-zeta * PI / (1.0 - zeta * zeta).sqrt()).exp();
            let zv = Shaper::zv(f, zeta).unwrap();
            let zvd = Shaper::zvd(f, zeta).unwrap();
            assert_eq!(zv.impulses().len(), 2);
            assert!((zv.duration() - 0.5 * td).abs() < 1e-15);
            assert!((zv.impulses()[1].amplitude - k / (1.0 + k)).abs() < 1e-15);
            assert!((zvd.duration() - td).abs() < 1e-15);
            for s in [&zv, &zvd] {
                let sum: f64 = s.impulses().iter().map(|i| i.amplitude).sum();
                assert!((sum - 1.0).abs() < 1e-15);
                assert!(s.residual_vibration(f, zeta) < 1e-14, "{s:?}");
                // Off the design frequency the vibration returns.
                assert!(s.residual_vibration(1.3 * f, zeta) > 1e-3);
            }
            // ZVD is ZV convolved with itself, so its vibration is ZV's squared at every
            // frequency: flat (second order) where ZV's is first order, ±1 % off the design.
            let zv2 = zv.convolve(&zv);
            assert_eq!(zvd.impulses().len(), zv2.impulses().len());
            for (a, b) in zvd.impulses().iter().zip(zv2.impulses()) {
                assert!((a.time - b.time).abs() < 1e-14);
                assert!((a.amplitude - b.amplitude).abs() < 1e-15);
            }
            for r in [0.99, 1.01, 1.3] {
                let (d, z) = (
                    zvd.residual_vibration(r * f, zeta),
                    zv.residual_vibration(r * f, zeta),
                );
                assert!((d - z * z).abs() < 1e-14, "{r}: {d} vs {z}²");
                if r != 1.3 {
                    assert!(z > 0.005 && d < 0.02 * z, "{r}: {d} vs {z}");
                }
            }
        }
    }

    /// The EI shaper: V = tolerance at the design frequency, a local maximum there (stationary),
    /// zero at one frequency on each side, at most V in between; the closed form when undamped.
    #[test]
    fn ei_meets_its_conditions() {
        let f = 1.75;
        let v = EI_TOLERANCE;
        let ei = Shaper::ei(f, 0.0, v).unwrap();
        let expected = [0.25 * (1.0 + v), 0.5 * (1.0 - v), 0.25 * (1.0 + v)];
        for (i, e) in ei.impulses().iter().zip(expected) {
            assert!((i.amplitude - e).abs() < 1e-15, "{ei:?}");
        }
        assert!((ei.impulses()[1].time - 0.5 / f).abs() < 1e-15);
        assert!((ei.duration() - 1.0 / f).abs() < 1e-15);
        for zeta in [0.0, 0.02, 0.1, 0.2] {
            let ei = Shaper::ei(f, zeta, v).unwrap();
            let sum: f64 = ei.impulses().iter().map(|i| i.amplitude).sum();
            assert!((sum - 1.0).abs() < 1e-14);
            let at = |r: f64| ei.residual_vibration(r * f, zeta);
            assert!((at(1.0) - v).abs() < 1e-12, "ζ {zeta}: V(1) = {}", at(1.0));
            // Stationary: the one-sided differences over 1e-4 agree to O(h²) and are tiny.
            let h = 1e-4;
            assert!((at(1.0 + h) - at(1.0 - h)).abs() < 1e-8, "ζ {zeta}");
            assert!(
                at(1.0 + h) < v && at(1.0 - h) < v,
                "ζ {zeta}: not a maximum"
            );
            // A zero on each side, and the vibration within V between them.
            let grid: Vec<f64> = (0..=2000).map(|k| 0.6 + 0.8 * k as f64 / 2000.0).collect();
            let below = grid
                .iter()
                .filter(|&&r| r < 1.0)
                .map(|&r| at(r))
                .fold(f64::MAX, f64::min);
            let above = grid
                .iter()
                .filter(|&&r| r > 1.0)
                .map(|&r| at(r))
                .fold(f64::MAX, f64::min);
            assert!(
                below < 1e-3 && above < 1e-3,
                "ζ {zeta}: minima {below} {above}"
            );
            let band: Vec<f64> = grid
                .iter()
                .copied()
                .filter(|r| (0.9..=1.1).contains(r))
                .collect();
            assert!(band.iter().all(|&r| at(r) <= v + 1e-12), "ζ {zeta}");
            // Within 5 % over ±15 % of the design frequency; undamped, ZVD (the same length)
            // is not.
            let widest = |s: &Shaper| [0.85, 1.15].map(|r| s.residual_vibration(r * f, zeta));
            assert!(
                widest(&ei).iter().all(|&x| x < v),
                "ζ {zeta}: {:?}",
                widest(&ei)
            );
            if zeta == 0.0 {
                let zvd = Shaper::zvd(f, zeta).unwrap();
                assert!(widest(&zvd).iter().all(|&x| x > v), "{:?}", widest(&zvd));
            }
        }
    }

    #[test]
    fn rejects_impossible_modes() {
        assert!(matches!(
            Shaper::zv(0.0, 0.0),
            Err(ShapingError::Frequency(_))
        ));
        assert!(matches!(
            Shaper::zvd(f64::NAN, 0.0),
            Err(ShapingError::Frequency(_))
        ));
        assert!(matches!(
            Shaper::zv(1.0, 1.0),
            Err(ShapingError::Damping(_))
        ));
        assert!(matches!(
            Shaper::zv(1.0, -0.1),
            Err(ShapingError::Damping(_))
        ));
        assert!(matches!(
            Shaper::ei(1.0, 0.0, 0.0),
            Err(ShapingError::Tolerance(_))
        ));
        assert!(matches!(
            Shaper::ei(1.0, 0.0, 1.0),
            Err(ShapingError::Tolerance(_))
        ));
    }

    /// Convolving two modes' shapers cancels both.
    #[test]
    fn convolved_shaper_cancels_both_modes() {
        let s = Shaper::zv(2.24, 0.0)
            .unwrap()
            .convolve(&Shaper::zv(22.95, 0.0).unwrap());
        assert_eq!(s.impulses().len(), 4);
        assert!((s.duration() - (0.5 / 2.24 + 0.5 / 22.95)).abs() < 1e-15);
        assert!(s.residual_vibration(2.24, 0.0) < 1e-14);
        assert!(s.residual_vibration(22.95, 0.0) < 1e-14);
        assert_eq!(
            ShaperKind::ALL.map(|k| ShaperKind::from_keyword(k.keyword())),
            ShaperKind::ALL.map(Some)
        );
        assert_eq!(ShaperKind::from_keyword("zvdd"), None);
    }
}
