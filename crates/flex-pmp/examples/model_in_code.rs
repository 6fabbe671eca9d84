//! A model and a task built in code, without files: a horizontal two-link arm whose forearm is
//! a steel beam carrying a payload; its natural modes, then the quintic rest-to-rest move
//! simulated and a few optimiser iterations:
//! `cargo run --release -p flex-pmp --example model_in_code`.

use flex_multibody::desc::{
    BodyDesc, ChainDesc, FlexLinkDesc, JointDesc, LinkDesc, RigidLinkDesc, Site,
};
use flex_multibody::{GravityStiffness, Model};
use flex_pmp::driver::Driver;
use flex_pmp::formats::trajectory::sample_times;
use flex_pmp::input::QuinticInput;
use flex_pmp::options::OptimizeOptions;
use flex_pmp::problem::Problem;
use flex_pmp::simulate::simulate_and_analyse;
use flex_pmp::task::{IntegratorSettings, Rest, StrainMeasure, Task};
use std::path::PathBuf;

/// The description a model file would give (SI units; every frame parallel to the inertial one
/// at zero joint angles): joints about z, links along x, the beam bending along y.
fn arm() -> ChainDesc {
    let (length, mass) = (0.5, 2.0);
    let upper = RigidLinkDesc {
        length,
        direction: [1.0, 0.0, 0.0],
        mass,
        com: [0.5 * length, 0.0, 0.0],
        // A uniform rod: m L²/12 about the axes across it.
        inertia: [
            [0.0, 0.0, 0.0],
            [0.0, mass * length * length / 12.0, 0.0],
            [0.0, 0.0, mass * length * length / 12.0],
        ],
        bodies: Vec::new(),
    };
    // A 0.6 m steel strip 40 mm × 3 mm: EI = E w t³/12, ρA = ρ w t.
    let (e, w, t, rho): (f64, f64, f64, f64) = (200e9, 0.04, 0.003, 7850.0);
    let forearm = FlexLinkDesc {
        length: 0.6,
        direction: [1.0, 0.0, 0.0],
        bending: [0.0, 1.0, 0.0],
        ei: e * w * t.powi(3) / 12.0,
        mass_per_length: rho * w * t,
        elements: 2,
        modes: None,
        damping_ratio: 0.0,
        hinge: None,
        bodies: vec![BodyDesc {
            name: "payload".into(),
            site: Site::Tip,
            mass: 0.5,
            com: [0.0; 3],
            inertia: [[0.0; 3]; 3],
        }],
    };
    let joint = |name: &str, link| JointDesc {
        name: name.into(),
        origin: [0.0; 3],
        axis: [0.0, 0.0, 1.0],
        limits: None,
        link,
    };
    ChainDesc {
        name: "arm-in-code".into(),
        gravity: [0.0; 3],
        joints: vec![
            joint("shoulder", LinkDesc::Rigid(upper)),
            joint("elbow", LinkDesc::Flexible(forearm)),
        ],
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let desc = arm();
    let model = Model::new(desc.clone());
    let modes = model.natural_modes(
        &mut model.workspace(),
        &[0.0, 0.0],
        GravityStiffness::Include,
    )?;
    println!(
        "{}: {} elastic coordinates",
        desc.name,
        model.n_coords() - model.n_rigid()
    );
    println!("natural frequencies (Hz): {:.3?}", modes.frequencies_hz);

    // The task a task file would give: shoulder 0 → 90°, elbow 0 → −45° in 1.5 s.
    let task = Task {
        name: "swing".into(),
        // No files: the names appear only in messages (and a checkpoint's fingerprint).
        path: PathBuf::from("(in code)"),
        model_path: PathBuf::from("(in code)"),
        model: desc,
        start: vec![0.0, 0.0],
        goal: vec![90f64.to_radians(), (-45f64).to_radians()],
        locked: vec![false, false],
        duration: 1.5,
        knots: 7,
        alpha: 0.1,
        beta: 10.0,
        gamma: 1e-10,
        rest: Rest::default(),
        strain: StrainMeasure::default(),
        integrator: IntegratorSettings::default(),
        controller: None,
        // No hard limits, one model (no robust variants).
        limits: Vec::new(),
        robust: None,
    };
    let problem = Problem::new(task)?;
    let quintic = QuinticInput::new(&problem)?;
    let times = sample_times(problem.task.duration, 5);
    let (analysis, _) = simulate_and_analyse(&problem, &quintic, &times)?;
    println!(
        "quintic: J = {:.6e}, max strain energy {:.3e} J",
        analysis.costs.total, analysis.max_strain_energy
    );

    // A few iterations from the quintic alone.
    let options = OptimizeOptions {
        max_iters: Some(3),
        init: flex_pmp::starts::StartChoice::Polynomial,
        ..OptimizeOptions::default()
    };
    let mut settings = options.settings(&problem)?;
    let start = flex_pmp::starts::apply_choice(&problem, &mut settings, options.init)?;
    let outcome = Driver::new(&problem, settings, start).run()?;
    let r = &outcome.result;
    println!(
        "optimised: J = {:.6e} after {} iterations ({:?})",
        r.cost.total, r.iterations, r.stop
    );
    assert!(r.cost.total < analysis.costs.total);
    Ok(())
}
