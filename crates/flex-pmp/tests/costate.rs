//! The costate integrated backward gives the functional gradient ∂H/∂u of J: its integral
//! against a perturbation δu(t) must equal the directional derivative of J, by central
//! differences of full forward simulations.

use flex_cvode::{Integrator, Options};
use flex_pmp::costate::{costate, Hamiltonian};
use flex_pmp::input::{JointInput, QuinticInput};
use flex_pmp::problem::Problem;
use flex_pmp::simulate::{analyse, integrator_options, simulate};
use flex_pmp::task::load_task;
use std::f64::consts::PI;
use std::path::PathBuf;

fn problem(name: &str) -> Problem {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tasks")
        .join(format!("{name}.toml"));
    Problem::new(load_task(&path).unwrap()).unwrap()
}

/// The quintic plus ε·b(t) on one joint, b(t) = sin(πt/T)² sin(3πt/T) rad/s².
struct Perturbed {
    base: QuinticInput,
    joint: usize,
    eps: f64,
    t_final: f64,
}

fn bump(t: f64, t_final: f64) -> f64 {
    (PI * t / t_final).sin().powi(2) * (3.0 * PI * t / t_final).sin()
}

impl JointInput for Perturbed {
    fn accel(&self, t: f64, u: &mut [f64]) {
        self.base.accel(t, u);
        u[self.joint] += self.eps * bump(t, self.t_final);
    }
}

fn tight(p: &Problem) -> Options {
    // Central differences of J divide integration noise by 2ε: tolerances far below the
    // default keep that noise under the 1e-5 agreement asserted.
    let mut o = integrator_options(p);
    o.rtol = 1e-11;
    o.atol = flex_cvode::AbsTol::Scalar(1e-13);
    o.max_steps = 2_000_000;
    o
}

fn total_cost(p: &Problem, input: &Perturbed) -> f64 {
    let mut integ = Integrator::new(p.model.n_state(), tight(p)).unwrap();
    let sol = simulate(p, input, &mut integ).unwrap();
    analyse(p, &sol, input, &[]).unwrap().costs.total
}

#[test]
fn costate_gradient_matches_finite_differences_of_j() {
    for (name, joint) in [
        ("testbed-task1", 0),
        ("testbed-task1", 1),
        ("remspatial", 0),
        ("laura-sara", 3),
    ] {
        let p = problem(name);
        let t_final = p.task.duration;
        let at = |eps| Perturbed {
            base: QuinticInput::new(&p).unwrap(),
            joint,
            eps,
            t_final,
        };
        let input = at(0.0);
        let mut integ = Integrator::new(p.model.n_state(), tight(&p)).unwrap();
        let fwd = simulate(&p, &input, &mut integ).unwrap();
        let bwd = costate(&p, &input, &fwd, &mut integ).unwrap();
        assert_eq!(bwd.t_end(), 0.0);
        let mut ham = Hamiltonian::new(&p, &input, &fwd, &bwd);
        let mut g = vec![0.0; p.model.n_rigid()];
        // ∫ ∂H/∂u_j b dt by 4-point Gauss on 2000 panels: the integrand is smooth on the
        // scale of the arm's periods (≥ 0.02 s), so the quadrature error is ~1e-12.
        let panels = 2000;
        let h = t_final / panels as f64;
        let rule = [
            (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
            (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
            (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
            (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
        ];
        let mut adjoint = 0.0;
        for k in 0..panels {
            for &(x, w) in &rule {
                let t = (k as f64 + 0.5 * (1.0 + x)) * h;
                ham.input_gradient(t, &mut g).unwrap();
                adjoint += 0.5 * h * w * g[joint] * bump(t, t_final);
            }
        }
        let eps = 1e-4;
        let fd = (total_cost(&p, &at(eps)) - total_cost(&p, &at(-eps))) / (2.0 * eps);
        let rel = (adjoint - fd).abs() / fd.abs();
        eprintln!("{name} joint {joint}: adjoint {adjoint:.9e}, FD {fd:.9e}, rel {rel:.2e}");
        assert!(
            rel <= 1e-5,
            "{name} joint {joint}: adjoint {adjoint} vs FD {fd}"
        );
    }
}
