//! The input-shaping baselines on the benchmark tasks: the shaped quintic's end conditions and
//! exact quadrature, what the shapers do to the residual vibration and to the strain, and
//! their behaviour on models whose hinge stiffness differs from the one they were designed
//! for. The comparison with full optimisations is `#[ignore]`d (run in release by CI):
//! `cargo test --release -p flex-pmp --test shaping -- --ignored`.

mod common;
use common::{problem, root};
use flex_cvode::Integrator;
use flex_multibody::params::Sweep;
use flex_pmp::input::{JointInput, QuinticInput};
use flex_pmp::optimize::{optimize, Settings};
use flex_pmp::problem::{Costs, Problem};
use flex_pmp::robustness::{evaluate, variants};
use flex_pmp::shaping::{ShapedInput, ShaperKind, ShapingDesign, ShapingError};
use flex_pmp::simulate::{costs, integrator_options, simulate};
use flex_pmp::spline::gauss_legendre;
use flex_pmp::task::load_task;

/// The tasks the shapers are compared on.
const TASKS: [&str; 3] = ["testbed-task1", "testbed-task2", "remspatial"];

fn run<I: JointInput>(p: &Problem, input: &I) -> Costs {
    let mut integ = Integrator::new(p.model.n_state(), integrator_options(p)).unwrap();
    let solution = simulate(p, input, &mut integ).unwrap();
    costs(p, &solution, input)
}

/// `name` with its duration replaced by `duration` s.
fn with_duration(name: &str, duration: f64) -> Problem {
    let mut task = load_task(&root().join(format!("tasks/{name}.toml"))).unwrap();
    task.duration = duration;
    Problem::new(task).unwrap()
}

/// ∫₀ᵀ u_j² dt summed over joints by 4-point Gauss on the input's breakpoints, each interval
/// cut into `pieces` equal parts.
fn integral_u2(input: &ShapedInput, t_end: f64, joints: usize, pieces: usize) -> f64 {
    let rule = gauss_legendre(4).unwrap();
    let mut breaks = input.breakpoints();
    breaks.extend([0.0, t_end]);
    breaks.sort_by(f64::total_cmp);
    breaks.dedup();
    let mut u = vec![0.0; joints];
    let mut sum = 0.0;
    for w in breaks.windows(2) {
        for k in 0..pieces {
            let a = w[0] + (w[1] - w[0]) * k as f64 / pieces as f64;
            let half = 0.5 * (w[1] - w[0]) / pieces as f64;
            for &(xi, wt) in &rule {
                input.accel(a + half * (1.0 + xi), &mut u);
                sum += half * wt * u.iter().map(|v| v * v).sum::<f64>();
            }
        }
    }
    sum
}

/// Same endpoints, same time: every shaped move starts at the start and ends at the goal at
/// rest exactly at T, its base quintic lasts T − t_n, its acceleration is the derivative of its
/// rate, and it is a cubic between its breakpoints (the cost quadrature on them is exact).
#[test]
fn shaped_moves_take_the_task_time_and_end_at_rest() {
    for name in TASKS {
        let p = problem(name);
        let design = ShapingDesign::for_problem(&p).unwrap();
        let (t, m) = (p.task.duration, p.model.n_rigid());
        for kind in ShaperKind::ALL {
            let input = design.input(&p, kind).unwrap();
            let tn = input.shaper().duration();
            assert!((input.base_duration() - (t - tn)).abs() < 1e-14 * t);
            for j in 0..m {
                let (a, b) = (input.joint_state(j, 0.0), input.joint_state(j, t));
                let (q0, q1) = (p.task.start[j], p.task.goal[j]);
                assert!((a.q - q0).abs() < 1e-14 && a.qd == 0.0 && a.qdd == 0.0);
                assert!((b.q - q1).abs() < 1e-14 && b.qd.abs() < 1e-15 && b.qdd.abs() < 1e-15);
                // q̇ is the integral of q̈: a central difference over 1e-5 s at a few times.
                let h = 1e-5;
                for frac in [0.1, 0.37, 0.5, 0.93] {
                    let s = frac * t;
                    let fd = (input.joint_state(j, s + h).qd - input.joint_state(j, s - h).qd)
                        / (2.0 * h);
                    let mut u = vec![0.0; m];
                    input.accel(s, &mut u);
                    assert!((u[j] - input.joint_state(j, s).qdd).abs() < 1e-12);
                    assert!(
                        (fd - u[j]).abs() < 1e-6 * (1.0 + u[j].abs()),
                        "{name} {kind:?}"
                    );
                }
            }
            // Exact on the breakpoints: cutting every interval into 7 changes nothing but
            // rounding (on intervals that straddled a kink the rule would not be exact).
            let (one, seven) = (integral_u2(&input, t, m, 1), integral_u2(&input, t, m, 7));
            assert!(
                (one - seven).abs() < 1e-12 * seven,
                "{name} {kind:?}: {one} {seven}"
            );
        }
    }
}

/// The design: the first mode at the start (as `flex modes` gives it) on the benchmark tasks,
/// whose second mode holds a negligible share of the strain; on LAURA-SARA the second mode
/// holds a quarter and is shaped as well (the convolution cancels both), and the shapers are
/// longer than its 1 s task, which is refused.
#[test]
fn design_shapes_the_modes_that_hold_the_strain() {
    for (name, f1) in [("testbed-task1", 2.2390977), ("remspatial", 1.7500091)] {
        let d = ShapingDesign::for_problem(&problem(name)).unwrap();
        assert_eq!(d.modes.len(), 1, "{name}: {d:?}");
        assert!((d.modes[0].frequency_hz - f1).abs() < 1e-6, "{name}: {d:?}");
        assert!(
            d.strain_shares[0] > 0.99 && d.strain_shares[1] < 1e-3,
            "{name}: {d:?}"
        );
    }
    let p = problem("laura-sara");
    let d = ShapingDesign::for_problem(&p).unwrap();
    assert_eq!(d.modes.len(), 2, "{d:?}");
    assert!(d.strain_shares[1] > 0.1, "{d:?}");
    let total: f64 = d.strain_shares.iter().sum();
    assert!(total <= 1.0 + 1e-12);
    for kind in ShaperKind::ALL {
        let s = d.shaper(kind).unwrap();
        for m in &d.modes {
            let v = s.residual_vibration(m.frequency_hz, m.damping_ratio);
            let bound = if kind == ShaperKind::Ei {
                0.05 + 1e-12
            } else {
                1e-12
            };
            assert!(v <= bound, "{kind:?} at {} Hz: {v}", m.frequency_hz);
        }
        match d.input(&p, kind) {
            Err(ShapingError::DoesNotFit {
                shaper_s,
                duration_s,
                ..
            }) => {
                assert!(shaper_s > duration_s)
            }
            other => panic!("{kind:?}: {other:?}"),
        }
    }
}

/// On the benchmark moves (4–5 s, 9–11 periods of the first mode) the shapers remove the
/// residual vibration the quintic leaves — Final falls by 10⁴ or more for ZV and ZVD — but their
/// Strain is 11–35 % *above* the quintic's: the strain integral of such a slow move is the
/// beam's quasi-static bending, which follows the joint acceleration, and the shortened base
/// quintic accelerates harder. Their Strain grows with ∫u² (their Inputs), within 5 %.
#[test]
fn shapers_cancel_the_vibration_and_pay_in_quasi_static_strain() {
    for name in TASKS {
        let p = problem(name);
        let poly = run(&p, &QuinticInput::new(&p).unwrap());
        let design = ShapingDesign::for_problem(&p).unwrap();
        for kind in ShaperKind::ALL {
            let c = run(&p, &design.input(&p, kind).unwrap());
            let (strain, inputs) = (c.strain / poly.strain, c.inputs / poly.inputs);
            assert!(strain > 1.05, "{name} {kind:?}: strain ratio {strain}");
            assert!(
                (strain / inputs - 1.0).abs() < 0.05,
                "{name} {kind:?}: strain ×{strain} against inputs ×{inputs}"
            );
            // testbed-task2's quintic leaves almost no vibration (Final 3e-6 of its Strain);
            // there the shaped moves' Final stays as negligible.
            let bound = if name == "testbed-task2" {
                1e-4 * poly.strain
            } else if kind == ShaperKind::Ei {
                // EI leaves up to V = 5 % of the vibration at the design frequency.
                2e-2 * poly.final_
            } else {
                1e-3 * poly.final_
            };
            assert!(
                c.final_ < bound,
                "{name} {kind:?}: Final {} vs {}",
                c.final_,
                poly.final_
            );
        }
    }
}

/// On a short move (testbed task 1 in 0.75 s, 1.7 periods of the first mode) vibration dominates
/// the strain, and every shaper lowers it below the quintic's.
#[test]
fn shapers_lower_the_strain_of_a_short_move() {
    let p = with_duration("testbed-task1", 0.75);
    let poly = run(&p, &QuinticInput::new(&p).unwrap());
    let design = ShapingDesign::for_problem(&p).unwrap();
    for kind in ShaperKind::ALL {
        let c = run(&p, &design.input(&p, kind).unwrap());
        assert!(
            c.strain < 0.8 * poly.strain,
            "{kind:?}: {} vs {}",
            c.strain,
            poly.strain
        );
    }
}

/// On models whose hinge is 10–20 % stiffer or softer than the design's: the nominal variant
/// repeats the nominal costs exactly; ZV's cancellation is lost (its Final grows by orders of
/// magnitude off the nominal) while ZVD, flat in frequency, keeps 100× less residual at ±10 %.
#[test]
fn shapers_off_their_design_frequency() {
    let p = problem("testbed-task1");
    let sweep = Sweep::parse(&p.task.model, "elbow.hinge.stiffness=±20%").unwrap();
    let models = variants(&p, &sweep).unwrap();
    let design = ShapingDesign::for_problem(&p).unwrap();
    let zv = design.input(&p, ShaperKind::Zv).unwrap();
    let zvd = design.input(&p, ShaperKind::Zvd).unwrap();
    let zv_costs = evaluate(&models, &sweep, &zv).unwrap();
    let zvd_costs = evaluate(&models, &sweep, &zvd).unwrap();
    assert_eq!(zv_costs[2], run(&p, &zv));
    for k in [0, 1, 3, 4] {
        assert!(
            zv_costs[k].final_ > 1e3 * zv_costs[2].final_,
            "{k}: {zv_costs:?}"
        );
    }
    for k in [1, 3] {
        assert!(zvd_costs[k].final_ < 1e-2 * zv_costs[k].final_, "{k}");
    }
    // The sweep's frequencies move with the stiffness.
    let mut ws = models[0].model.workspace();
    let f = |p: &Problem, ws: &mut _| {
        p.model
            .natural_modes(ws, &p.task.start, flex_multibody::GravityStiffness::Include)
            .unwrap()
            .frequencies_hz[0]
    };
    let freqs: Vec<f64> = models.iter().map(|m| f(m, &mut ws)).collect();
    assert!(freqs.windows(2).all(|w| w[0] < w[1]), "{freqs:?}");
}

fn optimal_strain(p: &Problem) -> f64 {
    let settings = Settings::for_problem(p);
    optimize(p, &settings, None, |_| true).unwrap().cost.strain
}

/// The optimum's Strain lies below every shaper's on the three benchmark moves, where the
/// shapers rank above the quintic (see the test above), and on the short move the order is
/// Optimal < every shaper < Polynomial. The testbed's optimisations stop at 31 knots (the
/// ranking does not need finer splines); REMSPATIAL keeps its 500, because from the polynomial
/// start its coarse levels sit on the plateau around the straight line (docs/results.md) and
/// only the finer ones leave it.
#[test]
#[ignore]
fn shapers_rank_against_polynomial_and_optimal() {
    let mut problems: Vec<(String, Problem)> = TASKS
        .iter()
        .map(|&name| {
            let mut task = load_task(&root().join(format!("tasks/{name}.toml"))).unwrap();
            if name != "remspatial" {
                task.knots = 31;
            }
            (name.to_owned(), Problem::new(task).unwrap())
        })
        .collect();
    let mut short = with_duration("testbed-task1", 0.75).task;
    short.knots = 31;
    problems.push((
        "testbed-task1 in 0.75 s".into(),
        Problem::new(short).unwrap(),
    ));
    for (name, p) in &problems {
        let poly = run(p, &QuinticInput::new(p).unwrap()).strain;
        let optimal = optimal_strain(p);
        let design = ShapingDesign::for_problem(p).unwrap();
        for kind in ShaperKind::ALL {
            let s = run(p, &design.input(p, kind).unwrap()).strain;
            eprintln!(
                "{name} {kind:?}: polynomial {poly:.3e}, shaped {s:.3e}, optimal {optimal:.3e}"
            );
            assert!(optimal < s, "{name} {kind:?}: optimal {optimal} vs {s}");
            if p.task.duration < 1.0 {
                assert!(s < poly, "{name} {kind:?}: {s} vs {poly}");
            }
        }
    }
}
