//! What the optimiser beyond the thesis achieves, by full optimisations of testbed task 1 at
//! 31 knots (levels 15 and 31, both Newton): a torque limit at half the unconstrained
//! optimum's peak torque, an elbow angle limit of ±170° against an optimum that swings the
//! elbow past 180°, the shortest move within 10× the 4 s optimum's J, and the robust optimum
//! over the hinge stiffness at ±20 %. `#[ignore]`d in the quick suite (minutes in the test
//! profile); CI runs them in release (`.ci/run`). The numbers at the tasks' own knots are in
//! docs/results.md.

use flex_cvode::Integrator;
use flex_multibody::params::Sweep;
use flex_pmp::driver::{Driver, RunOutcome};
use flex_pmp::input::{KnotInput, Mode};
use flex_pmp::limits::{self, Limit, LimitKind};
use flex_pmp::min_time::{minimize_duration, RunResult, Settings as MinTimeSettings};
use flex_pmp::optimize::{Settings, Start};
use flex_pmp::problem::{Costs, Problem};
use flex_pmp::robust::{variant_costs, Robust};
use flex_pmp::robustness::{evaluate, variants};
use flex_pmp::shaping::{ShaperKind, ShapingDesign};
use flex_pmp::simulate::{costs, integrator_options, simulate};
use flex_pmp::spline::SplineBasis;
use flex_pmp::starts::StartSettings;
use flex_pmp::task::{load_task, Task};
use std::path::PathBuf;

const KNOTS: usize = 31;

fn task() -> Task {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tasks/testbed-task1.toml");
    let mut t = load_task(&path).unwrap();
    t.knots = KNOTS;
    t
}

fn settings(p: &Problem, starts: StartSettings) -> Settings {
    let mut s = Settings::for_problem(p);
    s.starts = starts;
    s
}

fn run(p: &Problem, s: &Settings, start: Option<Start>) -> RunOutcome {
    Driver::new(p, s.clone(), start).run().unwrap()
}

/// The unconstrained nominal optimum (the default family of starts), made once for the tests
/// that start from it or compare with it.
fn nominal_optimum() -> &'static (Problem, RunOutcome) {
    static OPTIMUM: std::sync::OnceLock<(Problem, RunOutcome)> = std::sync::OnceLock::new();
    OPTIMUM.get_or_init(|| {
        let p = Problem::new(task()).unwrap();
        let o = run(&p, &settings(&p, StartSettings::default()), None);
        (p, o)
    })
}

fn input_of(p: &Problem, o: &RunOutcome) -> KnotInput {
    let basis = SplineBasis::new(p.task.duration, o.result.knots).unwrap();
    KnotInput::new(p, o.result.mode, basis, &o.result.values).unwrap()
}

/// The extremes of a signal of the result, from the limits' report with a limit that never
/// binds.
fn extremes(p: &Problem, o: &RunOutcome, kind: LimitKind, joint: usize) -> (f64, f64) {
    let mut t = p.task.clone();
    t.limits = vec![Limit {
        kind,
        joint,
        joint_name: "j".into(),
        lo: -1e9,
        hi: 1e9,
    }];
    let q = Problem::new(t).unwrap();
    let input = input_of(&q, o);
    let mut integ = Integrator::new(q.model.n_state(), integrator_options(&q)).unwrap();
    let sol = simulate(&q, &input, &mut integ).unwrap();
    let r = limits::check(&q, &sol, &input, 0.0).unwrap();
    // The report is in the file's units: degrees for angles.
    let si = |v: f64| {
        if kind == LimitKind::Angle {
            v.to_radians()
        } else {
            v
        }
    };
    (si(r.limits[0].min), si(r.limits[0].max))
}

#[test]
#[ignore]
fn torque_limit_at_half_the_optimum_peak_is_respected() {
    let (free, o) = nominal_optimum();
    let s = settings(free, StartSettings::default());
    let (lo, hi) = extremes(free, o, LimitKind::Torque, 0);
    let peak = lo.abs().max(hi);
    let max = 0.5 * peak;
    let mut t = task();
    t.limits = vec![Limit {
        kind: LimitKind::Torque,
        joint: 0,
        joint_name: "shoulder".into(),
        lo: -max,
        hi: max,
    }];
    let limited = Problem::new(t).unwrap();
    // From the unconstrained optimum (the family of starts, run again under the limit, ends in
    // the same valley at 31 knots and costs twice as long: docs/results.md).
    let start = Start {
        knots: o.result.knots,
        values: o.result.values.clone(),
    };
    let ol = run(&limited, &s, Some(start));
    let report = ol.limits.clone().expect("a report");
    let (llo, lhi) = extremes(&limited, &ol, LimitKind::Torque, 0);
    let c = ol.result.cost;
    eprintln!(
        "unconstrained J {:.4e} (strain {:.3e}), peak shoulder torque {peak:.4} N·m; limit {max:.4} N·m: J {:.4e} (physical {:.4e}, strain {:.3e}), torque [{llo:.4}, {lhi:.4}] N·m, stages {:?}",
        o.result.cost.total,
        o.result.cost.strain,
        c.total,
        c.physical(),
        c.strain,
        ol.weights
    );
    assert!(report.satisfied, "{report:?}");
    assert!(
        llo.abs().max(lhi) <= 1.01 * max,
        "torque [{llo}, {lhi}] vs ±{max}"
    );
    // The limit binds: the limited optimum pays for it.
    assert!(c.physical() > o.result.cost.total, "{c:?}");
}

#[test]
#[ignore]
fn elbow_angle_limit_is_respected() {
    // From the −180° swing of the elbow, where the unconstrained optimum swings past −180°.
    let swings = StartSettings {
        polynomial: false,
        coupling_map: false,
        amplitudes: vec![std::f64::consts::PI],
    };
    let free = Problem::new(task()).unwrap();
    let s = settings(&free, StartSettings::polynomial_only());
    let first = s.levels()[0];
    let guess = flex_pmp::starts::family(&free, first, Mode::Free, &swings)
        .unwrap()
        .into_iter()
        .find(|g| g.kind.label() == "elbow-180")
        .expect("the elbow's −180° swing");
    let start = Start {
        knots: first,
        values: guess.values,
    };
    let o = run(&free, &s, Some(start.clone()));
    let (lo, hi) = extremes(&free, &o, LimitKind::Angle, 1);
    eprintln!(
        "unconstrained J {:.4e}: elbow [{:.2}°, {:.2}°]",
        o.result.cost.total,
        lo.to_degrees(),
        hi.to_degrees()
    );
    assert!(lo.abs().max(hi.abs()) > 170f64.to_radians());
    let mut t = task();
    t.limits = vec![Limit {
        kind: LimitKind::Angle,
        joint: 1,
        joint_name: "elbow".into(),
        lo: (-170f64).to_radians(),
        hi: 170f64.to_radians(),
    }];
    let limited = Problem::new(t).unwrap();
    let ol = run(&limited, &s, Some(start));
    let (llo, lhi) = extremes(&limited, &ol, LimitKind::Angle, 1);
    eprintln!(
        "limited J {:.4e} (physical {:.4e}): elbow [{:.3}°, {:.3}°], stages {:?}",
        ol.result.cost.total,
        ol.result.cost.physical(),
        llo.to_degrees(),
        lhi.to_degrees(),
        ol.weights
    );
    assert!(ol.limits.as_ref().unwrap().satisfied);
    assert!(llo >= (-170f64).to_radians() - 1e-9 && lhi <= 170f64.to_radians() + 1e-9);
}

#[test]
#[ignore]
fn min_time_within_ten_times_the_optimum_is_shorter_and_meets_its_budget() {
    let base = task();
    let (p, o4) = nominal_optimum();
    let s = settings(p, StartSettings::default());
    let budget = 10.0 * o4.result.cost.total;
    let ms = MinTimeSettings::new(budget);
    let mut make = |t: Task| Problem::new(t).map_err(|e| e.to_string());
    let mut runner = |p: &Problem, start: Option<Start>| {
        let o = Driver::new(p, s.clone(), start)
            .run()
            .map_err(|e| match e {
                flex_pmp::driver::DriverError::Optimize(e) => e,
                e => flex_pmp::optimize::OptimizeError::Run(e.to_string()),
            })?;
        Ok(RunResult {
            limits_satisfied: o.limits.is_none_or(|r| r.satisfied),
            result: o.result,
        })
    };
    let found = minimize_duration(&base, &s, &ms, &mut make, &mut runner).unwrap();
    // Re-simulate the knots at the duration found.
    let q = &found.problem;
    let input = KnotInput::new(
        q,
        Mode::Free,
        SplineBasis::new(found.duration_s, found.result.knots).unwrap(),
        &found.result.values,
    )
    .unwrap();
    let mut integ = Integrator::new(q.model.n_state(), integrator_options(q)).unwrap();
    let sol = simulate(q, &input, &mut integ).unwrap();
    let c = costs(q, &sol, &input);
    eprintln!(
        "4 s optimum J {:.4e}; budget {budget:.4e}: {:.4} s (bracket {:?}), re-simulated J {:.4e}; runs {:?}",
        o4.result.cost.total,
        found.duration_s,
        found.bracket,
        c.total,
        found
            .trials
            .iter()
            .map(|t| (t.duration_s, t.cost.map(|c| c.total), t.feasible))
            .collect::<Vec<_>>()
    );
    assert!(found.duration_s < 4.0);
    assert!(c.total <= budget, "{c:?}");
    // J is scaled by the move's own energy E = M L²/T² (and R = γT³), so J*(T) hardly changes
    // with T: 10× the 4 s optimum's J is met down to the search's floor, 0.05 T₀, and the
    // search stops there (docs/results.md), or closes a 1 % bracket.
    match found.bracket.0 {
        Some(lo) => assert!(found.duration_s - lo <= 0.011 * found.duration_s),
        None => assert!(found.duration_s < 2.0 * flex_pmp::min_time::MIN_FRACTION * 4.0),
    }
}

/// Strain of `input` on each model of the sweep, its worst.
fn worst_strain<I: flex_pmp::input::JointInput>(
    models: &[Problem],
    sweep: &Sweep,
    input: &I,
) -> (f64, Vec<Costs>) {
    let c = evaluate(models, sweep, input).unwrap();
    (c.iter().map(|c| c.strain).fold(0.0, f64::max), c)
}

#[test]
#[ignore]
fn robust_optimum_has_a_lower_worst_case_strain_than_zvd_and_the_nominal_optimum() {
    let spec = "elbow.hinge.stiffness=±20%";
    let (nominal, o) = nominal_optimum();
    let mut rt = task();
    rt.robust = Some(Robust::new(&rt.model, &[spec.to_owned()]).unwrap());
    let robust = Problem::new(rt).unwrap();
    // From the nominal optimum, as `flex compare --robust` starts it.
    let start = Start {
        knots: o.result.knots,
        values: o.result.values.clone(),
    };
    let or = run(
        &robust,
        &settings(&robust, StartSettings::default()),
        Some(start),
    );
    let sweep = Sweep::parse(&nominal.task.model, spec).unwrap();
    let models = variants(nominal, &sweep).unwrap();
    let (w_nominal, c_nominal) = worst_strain(&models, &sweep, &input_of(nominal, o));
    let (w_robust, c_robust) = worst_strain(&models, &sweep, &input_of(&robust, &or));
    let zvd = ShapingDesign::for_problem(nominal)
        .unwrap()
        .input(nominal, ShaperKind::Zvd)
        .unwrap();
    let (w_zvd, _) = worst_strain(&models, &sweep, &zvd);
    let per = variant_costs(&robust, &input_of(&robust, &or)).unwrap();
    let mean = per.iter().map(|(_, c)| c.total).sum::<f64>() / per.len() as f64;
    eprintln!(
        "worst strain: ZVD {w_zvd:.4e}, nominal optimum {w_nominal:.4e}, robust {w_robust:.4e}\nnominal: {:?}\nrobust: {:?}\nmean J nominal-opt {:.4e}, robust {:.4e} ({mean:.4e})",
        c_nominal.iter().map(|c| c.strain).collect::<Vec<_>>(),
        c_robust.iter().map(|c| c.strain).collect::<Vec<_>>(),
        c_nominal.iter().map(|c| c.total).sum::<f64>() / 5.0,
        or.result.cost.total,
    );
    assert!((mean - or.result.cost.total).abs() <= 1e-9 * mean);
    assert!(w_robust < w_zvd);
    assert!(w_robust < w_nominal);
}
