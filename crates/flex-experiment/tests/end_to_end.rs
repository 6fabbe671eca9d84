//! Thesis chapter 4 end to end through the libraries (what `flex reproduce` does through the
//! commands): optimise testbed tasks 1 and 2 for the
//! Constrained (line) and Optimal (free) trajectories, simulate them and the Polynomial on the
//! planning model, run all three on the emulated plant, and compare the measured strain costs.
//!
//! Long (two optimisations per task): run with
//! `cargo test --release -p flex-experiment --test end_to_end -- --ignored --nocapture`.
//! The optimisations use 31 knots (coarse level 15) instead of the tasks' 400 to keep the run
//! to minutes; the comparison of the three trajectories does not depend on it.

use flex_cvode::Integrator;
use flex_experiment::controller::{PdController, PdGains, SetPoints, THESIS_SET_POINTS};
use flex_experiment::emulated::{EmulatedPlant, JointMode};
use flex_experiment::plant_file::load_plant;
use flex_experiment::run::{analyse, run_trajectory};
use flex_experiment::trajectory::DesiredTrajectory;
use flex_pmp::input::{JointInput, LineInput, QuinticInput, SplineInput};
use flex_pmp::optimize::{optimize, Mode, Settings};
use flex_pmp::problem::{Costs, Problem};
use flex_pmp::simulate::{integrator_options, simulate};
use flex_pmp::spline::SplineBasis;
use flex_pmp::task::load_task;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The planning-model simulation of `input` sampled at 401 times: the trajectory file's
/// columns (q, q̇, u) and the simulated costs.
fn simulated<I: JointInput>(p: &Problem, input: &I) -> (DesiredTrajectory, Costs) {
    let mut integ = Integrator::new(p.model.n_state(), integrator_options(p)).unwrap();
    let sol = simulate(p, input, &mut integ).unwrap();
    let times: Vec<f64> = (0..=400)
        .map(|k| p.task.duration * k as f64 / 400.0)
        .collect();
    let a = flex_pmp::simulate::analyse(p, &sol, input, &times).unwrap();
    let (m, n) = (p.model.n_rigid(), p.model.n_coords());
    let samples: Vec<_> = a
        .samples
        .iter()
        .filter(|s| times.iter().any(|t| (t - s.t).abs() < 1e-12))
        .collect();
    let col = |f: &dyn Fn(&flex_pmp::simulate::Sample, usize) -> f64| -> Vec<Vec<f64>> {
        (0..m)
            .map(|j| samples.iter().map(|s| f(s, j)).collect())
            .collect()
    };
    let traj = DesiredTrajectory {
        t: samples.iter().map(|s| s.t).collect(),
        q: col(&|s, j| s.x[j]),
        qd: col(&|s, j| s.x[n + j]),
        u: Some(col(&|s, j| s.u[j])),
    };
    (traj, a.costs)
}

fn measured(p: &Problem, traj: &DesiredTrajectory) -> (Costs, Vec<f64>) {
    let config = load_plant(&root().join("plants/testbed.toml")).unwrap();
    let mut plant = EmulatedPlant::new(config, &p.task.start, JointMode::Driven).unwrap();
    let points = SetPoints::sample(traj, THESIS_SET_POINTS).unwrap();
    let mut ctrl = PdController::new(PdGains::testbed(), points, None).unwrap();
    let names = p.model.joint_names().map(str::to_owned).collect();
    let log = run_trajectory(&mut plant, &mut ctrl, names, p.task.duration, 0.01).unwrap();
    let a = analyse(p, &log).unwrap();
    (a.costs, a.tracking.angle_deg)
}

fn optimised(p: &Problem, mode: Mode) -> (DesiredTrajectory, Costs) {
    let mut s = Settings::for_problem(p);
    s.mode = mode;
    s.knots = 31;
    let r = optimize(p, &s, None, |_| true).unwrap();
    let basis = SplineBasis::new(p.task.duration, r.knots).unwrap();
    match mode {
        Mode::Line => simulated(p, &LineInput::new(p, basis, &r.values).unwrap()),
        Mode::Free => simulated(p, &SplineInput::new(p, basis, &r.values).unwrap()),
    }
}

/// The thesis's conclusion (tables 4.6 and 4.8): on the experiment, the measured strain cost
/// is lowest for Optimal.
#[test]
#[ignore]
fn optimal_has_lowest_measured_strain() {
    for task in ["testbed-task1", "testbed-task2"] {
        let p =
            Problem::new(load_task(&root().join("tasks").join(format!("{task}.toml"))).unwrap())
                .unwrap();
        let clock = Instant::now();
        let poly = simulated(&p, &QuinticInput::new(&p).unwrap());
        let line = optimised(&p, Mode::Line);
        let free = optimised(&p, Mode::Free);
        let mut strain = Vec::new();
        for (name, (traj, sim)) in [
            ("Polynomial", &poly),
            ("Constrained", &line),
            ("Optimal", &free),
        ] {
            let (c, err) = measured(&p, traj);
            println!("{task} {name}: simulated {sim:?}\n    measured {c:?}, max angle errors {err:?} deg");
            strain.push(c.strain);
        }
        println!("{task}: {:.1} s", clock.elapsed().as_secs_f64());
        assert!(
            strain[2] < strain[0] && strain[2] < strain[1],
            "{task}: {strain:?}"
        );
    }
}
