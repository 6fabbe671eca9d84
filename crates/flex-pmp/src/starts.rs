//! The family of initial guesses the optimiser explores on its first, coarse level: J has
//! many local minima (the valleys of motions that leave little vibration), and which one a
//! local method reaches depends on where it starts. The family: the quintic of thesis eq.
//! (4.1); "bump" starts, the quintic plus a rest-to-rest swing of one moving joint of several
//! amplitudes and both signs (the better optima of the benchmark tasks swing a joint that ends
//! where it starts, or swing it further than the quintic: the testbed's elbow by 180° and
//! more); and the least-coupling path of the Coupling Map (thesis §3.3) where it applies.

use crate::input::Mode;
use crate::optimize::{initial_guess, OptimizeError};
use crate::problem::Problem;
use crate::spline::SplineBasis;

/// Which starts [`family`] makes.
#[derive(Debug, Clone, PartialEq)]
pub struct StartSettings {
    /// The quintic (with the small symmetry-breaking perturbation of
    /// [`crate::optimize::initial_guess`]).
    pub polynomial: bool,
    /// The Coupling Map's least-coupling path, for free mode with two or more moving joints.
    pub coupling_map: bool,
    /// Swing amplitudes (rad, > 0) of the bump starts; each is tried with both signs on every
    /// moving joint that ends where it starts (on every moving joint if none does). Empty: no
    /// bump starts.
    pub amplitudes: Vec<f64>,
}

impl Default for StartSettings {
    /// The quintic, the Coupling Map's path, and bumps of ±90° and ±180°.
    fn default() -> Self {
        StartSettings {
            polynomial: true,
            coupling_map: true,
            amplitudes: vec![std::f64::consts::FRAC_PI_2, std::f64::consts::PI],
        }
    }
}

impl StartSettings {
    /// Only the quintic: the single start of the thesis's method.
    pub fn polynomial_only() -> Self {
        StartSettings {
            polynomial: true,
            coupling_map: false,
            amplitudes: Vec::new(),
        }
    }
}

/// What an initial guess is.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StartKind {
    /// The quintic.
    Polynomial,
    /// The Coupling Map's least-coupling path.
    CouplingMap,
    /// The quintic plus a swing of `joint` (its name) by `amplitude_deg` and back.
    Bump { joint: String, amplitude_deg: f64 },
    /// Knot values given by the caller (a checkpoint, a user's guess).
    Given,
}

impl StartKind {
    /// A short label: `polynomial`, `coupling-map`, `elbow+90`, `given`.
    pub fn label(&self) -> String {
        match self {
            StartKind::Polynomial => "polynomial".into(),
            StartKind::CouplingMap => "coupling-map".into(),
            StartKind::Bump {
                joint,
                amplitude_deg,
            } => format!("{joint}{amplitude_deg:+.0}"),
            StartKind::Given => "given".into(),
        }
    }
}

/// One initial guess: its kind and its knot values (knot-major, N × channels, rad/s²; 1/s² on
/// the line).
#[derive(Debug, Clone, PartialEq)]
pub struct InitialGuess {
    pub kind: StartKind,
    pub values: Vec<f64>,
}

/// The rest-to-rest swing s(τ) = 64 τ³(1 − τ)³ (τ = t/T, peak 1 at τ = ½), whose first and
/// second derivatives vanish at both ends, so that its acceleration starts and ends at zero
/// like the clamped input splines: s̈(t) = 64 · d²[w³]/dτ² / T² with w = τ − τ², i.e.
/// 64 (6 w (1 − 2τ)² − 6 w²) / T² (1/s² per unit amplitude).
pub fn bump_acceleration(t: f64, duration: f64) -> f64 {
    let tau = t / duration;
    let w = tau - tau * tau;
    64.0 * (6.0 * w * (1.0 - 2.0 * tau).powi(2) - 6.0 * w * w) / (duration * duration)
}

/// The initial guesses of `settings` at `knots` knots, in a fixed order (polynomial, Coupling
/// Map, then bumps joint by joint, amplitude by amplitude, + before −): the order breaks ties
/// between equal costs, so that the choice is reproducible. The line mode has a single path,
/// so only the quintic's speed profile: bumps and the map apply to free mode.
pub fn family(
    problem: &Problem,
    knots: usize,
    mode: Mode,
    settings: &StartSettings,
) -> Result<Vec<InitialGuess>, OptimizeError> {
    let base = initial_guess(problem, knots, mode)?;
    let mut out = Vec::new();
    if settings.polynomial || mode == Mode::Line {
        out.push(InitialGuess {
            kind: StartKind::Polynomial,
            values: base.clone(),
        });
    }
    if mode == Mode::Line {
        return Ok(out);
    }
    if settings.coupling_map && problem.moving.len() >= 2 {
        if let Some(values) = coupling_map_guess(problem, knots)? {
            out.push(InitialGuess {
                kind: StartKind::CouplingMap,
                values,
            });
        }
    }
    let basis = SplineBasis::new(problem.task.duration, knots)?;
    let m = problem.moving.len();
    let names: Vec<&str> = problem.model.joint_names().collect();
    // A joint that returns to where it started is free to swing on the way (its quintic does
    // not move it at all); a joint that travels already swings. On the benchmark tasks the
    // better optima swing the returning joint (the elbow) by 90–270°.
    let task = &problem.task;
    let returning: Vec<usize> = (0..m)
        .filter(|&c| task.start[problem.moving[c]] == task.goal[problem.moving[c]])
        .collect();
    let swung: Vec<usize> = if returning.is_empty() {
        (0..m).collect()
    } else {
        returning
    };
    for &c in &swung {
        let j = problem.moving[c];
        for &a in &settings.amplitudes {
            for sign in [1.0, -1.0] {
                let mut values = base.clone();
                for k in 0..knots {
                    let t = basis.knot_time(k + 1);
                    values[k * m + c] += sign * a * bump_acceleration(t, problem.task.duration);
                }
                out.push(InitialGuess {
                    kind: StartKind::Bump {
                        joint: names[j].to_string(),
                        amplitude_deg: sign * a.to_degrees(),
                    },
                    values,
                });
            }
        }
    }
    Ok(out)
}

/// The Coupling Map's least-coupling path at `knots` knots, or `None` where the map cannot be
/// made (no elastic coordinates, or a planner failure: the other starts remain).
fn coupling_map_guess(problem: &Problem, knots: usize) -> Result<Option<Vec<f64>>, OptimizeError> {
    let task = &problem.task;
    let basis = SplineBasis::new(task.duration, knots)?;
    Ok(flex_coupling::least_coupling_start(
        &problem.model,
        &task.start,
        &task.goal,
        &problem.moving,
        task.duration,
        &basis.interior_knot_times(),
    )
    .ok())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The swing's acceleration integrates to the swing: ∫∫ s̈ = s with s(T/2) = 1 (its peak)
    /// and s(T) = 0, ṡ(T) = 0 (rest to rest), by fine trapezoidal integration.
    #[test]
    fn bump_is_a_unit_rest_to_rest_swing() {
        let t_end = 4.0;
        let n = 200_000;
        let h = t_end / n as f64;
        let (mut v, mut s, mut s_mid) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let (a0, a1) = (
                bump_acceleration(i as f64 * h, t_end),
                bump_acceleration((i + 1) as f64 * h, t_end),
            );
            let v1 = v + 0.5 * h * (a0 + a1);
            s += 0.5 * h * (v + v1);
            v = v1;
            if i + 1 == n / 2 {
                s_mid = s;
            }
        }
        assert!((s_mid - 1.0).abs() < 1e-6, "peak {s_mid}");
        assert!(s.abs() < 1e-6 && v.abs() < 1e-8, "end {s}, {v}");
        assert!(bump_acceleration(0.0, t_end).abs() < 1e-15);
        assert!(bump_acceleration(t_end, t_end).abs() < 1e-12);
    }

    #[test]
    fn the_family_is_ordered_and_labelled() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tasks/testbed-task1.toml");
        let problem = Problem::new(crate::task::load_task(&path).unwrap()).unwrap();
        let f = family(&problem, 7, Mode::Free, &StartSettings::default()).unwrap();
        let labels: Vec<String> = f.iter().map(|g| g.kind.label()).collect();
        // The elbow returns to 0°, the shoulder travels: bumps on the elbow alone.
        assert_eq!(
            labels,
            [
                "polynomial",
                "coupling-map",
                "elbow+90",
                "elbow-90",
                "elbow+180",
                "elbow-180"
            ]
        );
        // A bump changes only its own channel.
        let (poly, bump) = (&f[0].values, &f[2].values);
        for k in 0..7 {
            assert_eq!(poly[2 * k], bump[2 * k]);
        }
        assert!((0..7).any(|k| poly[2 * k + 1] != bump[2 * k + 1]));
        // The line has one path: only the quintic's speed.
        let line = family(&problem, 7, Mode::Line, &StartSettings::default()).unwrap();
        assert_eq!(line.len(), 1);
    }
}

/// How a run chooses its start: `flex optimize --init`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartChoice {
    /// The family of [`StartSettings`], screened on the first level (the default).
    Family,
    /// The quintic alone.
    Polynomial,
    /// The Coupling Map's least-coupling path alone.
    CouplingMap,
    /// The Coupling Map's path for a task mirror-symmetric in a joint (free mode, two or more
    /// moving joints: the straight line is then a stationary point of J,
    /// [`crate::optimize::symmetric_joints`]), the quintic otherwise — the thesis-method
    /// default before the family.
    Auto,
}

impl StartChoice {
    /// The choice named `family`, `polynomial`, `coupling-map` or `auto`.
    pub fn parse(name: &str) -> Option<StartChoice> {
        Some(match name {
            "family" => StartChoice::Family,
            "polynomial" => StartChoice::Polynomial,
            "coupling-map" => StartChoice::CouplingMap,
            "auto" => StartChoice::Auto,
            _ => return None,
        })
    }
}

/// A start that cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The Coupling Map's path was asked for where there is none.
    #[error("{0}")]
    NotApplicable(String),
    #[error("{0}")]
    Optimize(#[from] OptimizeError),
    #[error("coupling-map initial guess: {0}")]
    CouplingMap(#[from] flex_coupling::CouplingError),
}

/// What `choice` makes of `settings`: the settings' family of starts (only the quintic unless
/// [`StartChoice::Family`]) and, for a single given start, that start at the first level.
pub fn apply_choice(
    problem: &Problem,
    settings: &mut crate::optimize::Settings,
    choice: StartChoice,
) -> Result<Option<crate::optimize::Start>, StartError> {
    if choice != StartChoice::Family {
        settings.starts = StartSettings::polynomial_only();
    }
    let coupling = match choice {
        StartChoice::Family | StartChoice::Polynomial => false,
        StartChoice::CouplingMap => true,
        StartChoice::Auto => {
            problem.moving.len() >= 2
                && crate::optimize::polynomial_start_on_plateau(
                    problem,
                    settings.mode,
                    settings.levels()[0],
                )?
        }
    };
    if !coupling {
        return Ok(None);
    }
    if settings.mode == Mode::Line {
        return Err(StartError::NotApplicable(
            "the constrained mode has no path to plan on the Coupling Map".into(),
        ));
    }
    if problem.moving.len() < 2 {
        return Err(StartError::NotApplicable(format!(
            "{} moves fewer than two joints: no Coupling Map to plan on",
            problem.task.path.display()
        )));
    }
    let task = &problem.task;
    let knots = settings.levels()[0];
    let basis = SplineBasis::new(task.duration, knots).map_err(OptimizeError::from)?;
    let values = flex_coupling::least_coupling_start(
        &problem.model,
        &task.start,
        &task.goal,
        &problem.moving,
        task.duration,
        &basis.interior_knot_times(),
    )?;
    Ok(Some(crate::optimize::Start { knots, values }))
}

/// A warm start from a solution of the same move (`knots` interior knots, `values` in `mode`'s
/// layout, e.g. the nominal optimum for the robust objective): the same splines resampled on
/// the finest level that `settings` solves by Newton (the levels above it refine as usual), or
/// at `knots` if no level is that small.
pub fn warm_start(
    problem: &crate::problem::Problem,
    settings: &crate::optimize::Settings,
    mode: crate::input::Mode,
    knots: usize,
    values: &[f64],
) -> Result<crate::optimize::Start, crate::optimize::OptimizeError> {
    let ch = crate::input::KnotInput::channels_of(problem, mode);
    let warm = settings
        .levels()
        .into_iter()
        .filter(|&n| n * ch <= settings.newton_max_unknowns)
        .max()
        .unwrap_or(knots);
    let t_end = problem.task.duration;
    Ok(crate::optimize::Start {
        knots: warm,
        values: crate::min_time::rescale(values, knots, ch, t_end, t_end, warm)?,
    })
}
