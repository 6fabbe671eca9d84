//! Forward simulation of the benchmark tasks along the quintic (eq. 4.1): the energy check of
//! thesis §3.2.4, the costs' basic properties, and the cost quadrature against the rule it
//! replaced.

mod common;

use common::{problem, TASKS};
use flex_cvode::{Integrator, Solution};
use flex_pmp::input::{JointInput, LineInput, QuinticInput, SplineInput};
use flex_pmp::optimize::{initial_guess, Mode};
use flex_pmp::problem::{Costs, Problem};
use flex_pmp::simulate::{analyse, costs, integrator_options, simulate};
use flex_pmp::spline::{gauss_legendre, SplineBasis};

#[test]
fn polynomial_of_every_task_passes_the_energy_check() {
    for name in TASKS {
        let p = problem(name);
        let input = QuinticInput::new(&p).unwrap();
        let mut integ = Integrator::new(p.model.n_state(), integrator_options(&p)).unwrap();
        let sol = simulate(&p, &input, &mut integ).unwrap();
        let a = analyse(&p, &sol, &input, &[]).unwrap();
        eprintln!(
            "{name}: steps {} costs {:?} max strain {:.3e} J, energy check {:.2e}",
            sol.len(),
            a.costs,
            a.max_strain_energy,
            a.energy_check_max_rel_error
        );
        assert!(
            a.energy_check_max_rel_error <= 1e-6,
            "{name}: energy check {:.2e}",
            a.energy_check_max_rel_error
        );
        // The costs' values are checked against the independent reference in
        // `reference_quintic.rs`; here only that the motion excites the beam.
        assert!(a.costs.strain > 0.0 && a.costs.inputs > 0.0 && a.costs.final_ >= 0.0);
    }
}

/// `costs` as it was before it read only q_e and integrated u on its own breakpoints: the full
/// state and u at 4 Gauss points on every interval of CVODE's steps ∪ the input's breakpoints.
fn reference_costs<I: JointInput>(p: &Problem, sol: &Solution, input: &I) -> Costs {
    let t_end = p.task.duration;
    let mut breaks: Vec<f64> = sol.times().to_vec();
    breaks.extend(input.breakpoints());
    breaks.retain(|t| (0.0..=t_end).contains(t));
    breaks.push(0.0);
    breaks.push(t_end);
    breaks.sort_by(|a, b| a.total_cmp(b));
    breaks.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * t_end);
    let rule = gauss_legendre(4).unwrap();
    let mut x = vec![0.0; p.model.n_state()];
    let mut u = vec![0.0; p.model.n_rigid()];
    let (mut strain, mut inputs) = (0.0, 0.0);
    for w in breaks.windows(2) {
        let half = 0.5 * (w[1] - w[0]);
        for &(xi, wt) in &rule {
            let t = w[0] + half * (1.0 + xi);
            sol.eval(t, &mut x);
            input.accel(t, &mut u);
            strain += half * wt * p.strain_rate(&x);
            inputs += half * wt * p.input_rate(&u);
        }
    }
    Costs::new(p.final_cost(sol.final_state()), strain, inputs)
}

/// Any input behind a wrapper that makes no polynomial promise: `costs` must fall back to the
/// fine grid.
struct Opaque<'a, I: JointInput>(&'a I);

impl<I: JointInput> JointInput for Opaque<'_, I> {
    fn accel(&self, t: f64, u: &mut [f64]) {
        self.0.accel(t, u);
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.0.breakpoints()
    }
}

fn check_costs<I: JointInput>(name: &str, what: &str, p: &Problem, input: &I) -> Costs {
    let mut integ = Integrator::new(p.model.n_state(), integrator_options(p)).unwrap();
    let sol = simulate(p, input, &mut integ).unwrap();
    let new = costs(p, &sol, input);
    let old = reference_costs(p, &sol, input);
    eprintln!("{name} {what}: {new:?} vs {old:?}");
    for (key, a, b) in [
        ("final", new.final_, old.final_),
        ("strain", new.strain, old.strain),
        ("inputs", new.inputs, old.inputs),
        ("total", new.total, old.total),
    ] {
        assert!(
            (a - b).abs() <= 1e-13 * b.abs(),
            "{name} {what} {key}: {a} vs {b} (rel {:.1e})",
            (a - b).abs() / b.abs()
        );
    }
    // The strain term reads the same components of the same interpolant, bit for bit.
    assert_eq!(new.strain, old.strain, "{name} {what}");
    assert_eq!(
        new,
        analyse(p, &sol, input, &[]).unwrap().costs,
        "{name} {what}"
    );
    // Without the polynomial promise the old rule is used, bit for bit.
    assert_eq!(costs(p, &sol, &Opaque(input)), old, "{name} {what}");
    new
}

/// `costs` equals the full-state, fine-grid quadrature it replaced to 1e-13 on every task, for
/// the quintic, a perturbed free spline and a perturbed line spline, and `analyse`'s costs
/// exactly.
#[test]
fn costs_equal_the_full_state_quadrature_on_every_task() {
    for name in TASKS {
        let p = problem(name);
        let quintic = QuinticInput::new(&p).unwrap();
        let c = check_costs(name, "quintic", &p, &quintic);
        // u = Δ σ''(t/T)/T² with ∫₀¹ σ''² dτ = 120/7, so ½ r ∫ u² dt = ½ γ Σ Δ² · 120/7.
        let closed: f64 = p
            .task
            .start
            .iter()
            .zip(&p.task.goal)
            .map(|(a, b)| 0.5 * p.task.gamma * (b - a).powi(2) * 120.0 / 7.0)
            .sum();
        assert!(
            (c.inputs - closed).abs() <= 1e-14 * closed,
            "{name}: {} vs {closed}",
            c.inputs
        );
        let knots = p.task.knots;
        for mode in [Mode::Free, Mode::Line] {
            let mut x = initial_guess(&p, knots, mode).unwrap();
            for (k, v) in x.iter_mut().enumerate() {
                *v *= 1.0 + 0.2 * ((k as f64) * 0.7).sin();
            }
            let basis = SplineBasis::new(p.task.duration, knots).unwrap();
            match mode {
                Mode::Free => {
                    let input = SplineInput::new(&p, basis, &x).unwrap();
                    check_costs(name, "free spline", &p, &input);
                }
                Mode::Line => {
                    let input = LineInput::new(&p, basis, &x).unwrap();
                    check_costs(name, "line spline", &p, &input);
                }
            }
        }
    }
}
