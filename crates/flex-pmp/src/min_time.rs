//! Minimum time (`flex optimize --min-time --budget J_MAX`): the shortest duration T whose
//! optimal J is within a budget (docs/method.md §9).
//!
//! J*(T), the optimiser's J at duration T, falls steeply as T grows (the vibration of a
//! faster move grows like a power of 1/T), so ln J* is nearly linear in ln T. The search
//! optimises at the task's duration T₀, then brackets the budget by steps of ×[`STEP`] down
//! (J* ≤ budget at T₀) or up (J* > budget) — halving or doubling while J* is off the budget
//! by more than 2× — and closes the bracket [T_lo, T_hi] (J*(T_lo) >
//! budget ≥ J*(T_hi)) by regula falsi on ln J* − ln budget against ln T, safeguarded by
//! bisection, until (T_hi − T_lo)/T_hi ≤ [`Settings::rel_tol`]. Every run after the first
//! starts from the knots of the nearest duration run so far, scaled in time (a move
//! compressed by T/T' has the accelerations (T/T')² u(t·T/T')) and handed to the finest
//! Newton level: the warm start keeps the search on one branch of local optima. The result
//! is the bracket's feasible end, whose J meets the budget as it was simulated.

use crate::optimize::{OptimizeError, OptimizeResult, Settings as OptimizerSettings, Start};
use crate::problem::{Costs, Problem};
use crate::spline::SplineBasis;
use crate::task::Task;

/// The bracketing step near the budget: T × 0.8 down, T / 0.8 up (× 0.5 and × 2 while J is
/// off the budget by more than a factor 2).
pub const STEP: f64 = 0.8;

/// Shortest duration the search tries, as a fraction of the task's.
pub const MIN_FRACTION: f64 = 0.05;

/// Longest duration the search tries, as a multiple of the task's (and at most
/// [`crate::task::MAX_DURATION`]).
pub const MAX_MULTIPLE: f64 = 20.0;

/// Settings of [`minimize_duration`].
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The budget on J (dimensionless, > 0): the physical J, Final + Strain + Inputs, without
    /// the limits' penalty.
    pub budget: f64,
    /// Stop when the bracket's width is at most this fraction of its feasible end.
    pub rel_tol: f64,
    /// The most optimisations.
    pub max_runs: usize,
}

impl Settings {
    /// The budget with a 1 % bracket and at most 16 optimisations.
    pub fn new(budget: f64) -> Self {
        Settings {
            budget,
            rel_tol: 0.01,
            max_runs: 16,
        }
    }
}

/// One optimisation of the search.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Trial {
    /// The duration, s.
    pub duration_s: f64,
    /// The optimum's costs there (`None`: the optimisation failed, e.g. the simulation of a
    /// move too fast to integrate).
    pub cost: Option<Costs>,
    /// J (without the limits' penalty) ≤ the budget, and the limits (if any) hold.
    pub feasible: bool,
    /// Why it failed, if it did.
    pub error: Option<String>,
    /// The bracket [T_lo, T_hi] after this trial (s; `None` while an end is missing).
    pub bracket: (Option<f64>, Option<f64>),
}

/// What one optimisation at a duration returns to the search: the result and whether the
/// task's limits hold on it.
pub struct RunResult {
    pub result: OptimizeResult,
    pub limits_satisfied: bool,
}

/// How [`minimize_duration`] optimises one problem from a start (`None`: the family).
pub type RunFn<'r> = dyn FnMut(&Problem, Option<Start>) -> Result<RunResult, OptimizeError> + 'r;

/// The outcome of [`minimize_duration`].
pub struct MinTime {
    /// The shortest feasible duration found, s.
    pub duration_s: f64,
    /// The problem at that duration and its optimum.
    pub problem: Problem,
    pub result: OptimizeResult,
    /// Every optimisation, in order.
    pub trials: Vec<Trial>,
    /// The final bracket (s): T_lo (infeasible; `None` if the shortest duration tried was
    /// feasible) and T_hi = `duration_s`.
    pub bracket: (Option<f64>, f64),
}

/// Why the search failed.
#[derive(Debug, thiserror::Error)]
pub enum MinTimeError {
    #[error("{0}")]
    Optimize(#[from] OptimizeError),
    /// No duration up to the longest tried meets the budget.
    #[error("no duration up to {longest} s meets the budget {budget:e} (J there: {cost:e})")]
    Unreachable {
        longest: f64,
        budget: f64,
        cost: f64,
    },
    /// The task at a duration could not be made.
    #[error("{0}")]
    Task(String),
}

/// The knot values `values` of a move of duration `from` at `knots` knots (`channels` per
/// knot) as a move of duration `to` at `to_knots` knots: the same shape in normalised time,
/// accelerations scaled by (from/to)².
pub fn rescale(
    values: &[f64],
    knots: usize,
    channels: usize,
    from: f64,
    to: f64,
    to_knots: usize,
) -> Result<Vec<f64>, OptimizeError> {
    let basis = SplineBasis::new(from, knots)?;
    let scale = (from / to).powi(2);
    let mut out = vec![0.0; to_knots * channels];
    let mut channel = vec![0.0; knots];
    for c in 0..channels {
        for k in 0..knots {
            channel[k] = values[k * channels + c];
        }
        let p = basis.prolong(&channel, to_knots)?;
        for k in 0..to_knots {
            out[k * channels + c] = scale * p[k];
        }
    }
    Ok(out)
}

/// The knots of the finest Newton level of `settings` for `problem` (the first level if no
/// level is a Newton one): where a warm start begins.
fn warm_knots(problem: &Problem, settings: &OptimizerSettings) -> usize {
    let ch = crate::input::KnotInput::channels_of(problem, settings.mode);
    let levels = settings.levels();
    levels
        .iter()
        .copied()
        .filter(|&n| n * ch <= settings.newton_max_unknowns)
        .max()
        .unwrap_or(levels[0])
}

/// The shortest duration whose optimum's J meets `ms.budget` (module docs). `task` is the task
/// at its own duration; `make` builds the problem for a task (with the caller's options, e.g.
/// a robust objective); `run` optimises one problem from a start (`None`: the optimiser's
/// family of starts) — the caller's driver, with its progress and cancellation.
pub fn minimize_duration(
    task: &Task,
    optimizer: &OptimizerSettings,
    ms: &Settings,
    make: &mut dyn FnMut(Task) -> Result<Problem, String>,
    run: &mut RunFn,
) -> Result<MinTime, MinTimeError> {
    let t0 = task.duration;
    let shortest = MIN_FRACTION * t0;
    let longest = (MAX_MULTIPLE * t0).min(crate::task::MAX_DURATION);
    let mut trials: Vec<Trial> = Vec::new();
    // The runs so far: duration, problem, result, J (None: failed), feasible.
    struct Done {
        t: f64,
        problem: Problem,
        result: Option<OptimizeResult>,
        j: Option<f64>,
        feasible: bool,
    }
    let mut done: Vec<Done> = Vec::new();
    let (mut lo, mut hi): (Option<usize>, Option<usize>) = (None, None);
    let mut attempt =
        |t: f64, done: &mut Vec<Done>, trials: &mut Vec<Trial>| -> Result<usize, MinTimeError> {
            let mut tk = task.clone();
            tk.duration = t;
            let problem = make(tk).map_err(MinTimeError::Task)?;
            // Warm start from the nearest duration that produced a result.
            let start = done
                .iter()
                .filter(|d| d.result.is_some())
                .min_by(|a, b| (a.t / t).ln().abs().total_cmp(&(b.t / t).ln().abs()))
                .map(|d| -> Result<Start, OptimizeError> {
                    let r = d.result.as_ref().expect("filtered");
                    let ch = crate::input::KnotInput::channels_of(&problem, r.mode);
                    let knots = warm_knots(&problem, optimizer);
                    Ok(Start {
                        knots,
                        values: rescale(&r.values, r.knots, ch, d.t, t, knots)?,
                    })
                })
                .transpose()?;
            let (result, j, feasible, error) = match run(&problem, start) {
                Ok(rr) => {
                    let j = rr.result.cost.physical();
                    let ok = j <= ms.budget && rr.limits_satisfied;
                    (Some(rr.result), Some(j), ok, None)
                }
                // A move the integrator cannot follow, or whose limits cannot be met, is too
                // short; other failures end the search.
                Err(e @ (OptimizeError::Sim(_) | OptimizeError::Infeasible(_))) => {
                    (None, None, false, Some(e.to_string()))
                }
                Err(e) => return Err(e.into()),
            };
            trials.push(Trial {
                duration_s: t,
                cost: result.as_ref().map(|r| r.cost),
                feasible,
                error,
                bracket: (None, None),
            });
            done.push(Done {
                t,
                problem,
                result,
                j,
                feasible,
            });
            Ok(done.len() - 1)
        };
    let set_bracket =
        |trials: &mut Vec<Trial>, done: &[Done], lo: Option<usize>, hi: Option<usize>| {
            if let Some(tr) = trials.last_mut() {
                tr.bracket = (lo.map(|i| done[i].t), hi.map(|i| done[i].t));
            }
        };
    let first = attempt(t0, &mut done, &mut trials)?;
    if done[first].feasible {
        hi = Some(first);
    } else {
        lo = Some(first);
    }
    set_bracket(&mut trials, &done, lo, hi);
    // Bracketing.
    while lo.is_none() || hi.is_none() {
        if done.len() >= ms.max_runs {
            break;
        }
        // Halve or double while J is off the budget by more than 2×, else ×0.8.
        let far = |i: usize, below: bool| {
            done[i].j.is_some_and(|j| {
                if below {
                    j < 0.5 * ms.budget
                } else {
                    j > 2.0 * ms.budget
                }
            })
        };
        let t = match (lo, hi) {
            (None, Some(h)) => done[h].t * if far(h, true) { 0.5 } else { STEP },
            (Some(l), None) => done[l].t / if far(l, false) { 0.5 } else { STEP },
            _ => unreachable!("one end is missing"),
        };
        if t < shortest || t > longest {
            break;
        }
        let i = attempt(t, &mut done, &mut trials)?;
        if done[i].feasible {
            hi = Some(i);
        } else {
            lo = Some(i);
        }
        set_bracket(&mut trials, &done, lo, hi);
    }
    let Some(mut h) = hi else {
        let l = lo.expect("the first run is one end");
        return Err(MinTimeError::Unreachable {
            longest: done[l].t,
            budget: ms.budget,
            cost: done[l].j.unwrap_or(f64::INFINITY),
        });
    };
    // Regula falsi on ln J − ln budget against ln T, safeguarded by bisection.
    if let Some(mut l) = lo {
        while done.len() < ms.max_runs && (done[h].t - done[l].t) > ms.rel_tol * done[h].t {
            let (xl, xh) = (done[l].t.ln(), done[h].t.ln());
            let bisect = 0.5 * (xl + xh);
            let x = match (done[l].j, done[h].j) {
                (Some(jl), Some(jh)) if jl > 0.0 && jh > 0.0 => {
                    let (fl, fh) = ((jl / ms.budget).ln(), (jh / ms.budget).ln());
                    if fl > fh {
                        let x = xh - fh * (xh - xl) / (fh - fl);
                        // Keep a tenth of the bracket on either side.
                        let w = xh - xl;
                        x.clamp(xl + 0.1 * w, xh - 0.1 * w)
                    } else {
                        bisect
                    }
                }
                _ => bisect,
            };
            let i = attempt(x.exp(), &mut done, &mut trials)?;
            if done[i].feasible {
                h = i;
            } else {
                l = i;
            }
            lo = Some(l);
            set_bracket(&mut trials, &done, lo, Some(h));
        }
    }
    let lo_t = lo.map(|l| done[l].t);
    let best = done.swap_remove(h);
    Ok(MinTime {
        duration_s: best.t,
        problem: best.problem,
        result: best.result.expect("a feasible run has a result"),
        trials,
        bracket: (lo_t, best.t),
    })
}
