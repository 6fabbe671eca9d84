//! Forward simulation of the benchmark tasks along the quintic (eq. 4.1): the energy check of
//! thesis §3.2.4 and the costs' basic properties.

use flex_cvode::Integrator;
use flex_pmp::input::QuinticInput;
use flex_pmp::problem::Problem;
use flex_pmp::simulate::{analyse, integrator_options, simulate};
use flex_pmp::task::load_task;
use std::path::PathBuf;

const TASKS: [&str; 6] = [
    "remspatial",
    "remgravity-slow",
    "remgravity-fast",
    "laura-sara",
    "testbed-task1",
    "testbed-task2",
];

fn problem(name: &str) -> Problem {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tasks")
        .join(format!("{name}.toml"));
    Problem::new(load_task(&path).unwrap_or_else(|e| panic!("{e}"))).unwrap()
}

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
        assert!(a.costs.strain > 0.0 && a.costs.inputs > 0.0 && a.costs.final_ >= 0.0);
        assert!(
            (a.costs.total - (a.costs.final_ + a.costs.strain + a.costs.inputs)).abs() <= 1e-15
        );
    }
}
