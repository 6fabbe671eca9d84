//! The emulated testbed, the PD controller and the identification, end to end on the testbed
//! model (thesis chapter 4).

use flex_experiment::controller::{
    FeedForward, PdController, PdGains, SetPoints, THESIS_SET_POINTS,
};
use flex_experiment::emulated::{EmulatedPlant, JointMode};
use flex_experiment::gauges::GaugeEstimator;
use flex_experiment::identify::{analyse_record, identify, FreeParam};
use flex_experiment::plant::Plant;
use flex_experiment::plant_file::{ideal_plant, load_plant};
use flex_experiment::replay::ReplayPlant;
use flex_experiment::run::{analyse, run_trajectory, tracking_errors};
use flex_experiment::trajectory::DesiredTrajectory;
use flex_experiment::vibration::{vibration_test, Excitation};
use flex_multibody::desc::ChainDesc;
use flex_multibody::params::Param;
use flex_multibody::{GravityStiffness, Model};
use flex_pmp::problem::Problem;
use flex_pmp::task::load_task;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn problem(task: &str) -> Problem {
    Problem::new(load_task(&root().join("tasks").join(task)).unwrap()).unwrap()
}

fn joint_names(p: &Problem) -> Vec<String> {
    p.model.joint_names().map(str::to_owned).collect()
}

fn first_frequency(desc: &ChainDesc) -> f64 {
    let model = Model::new(desc.clone());
    let mut ws = model.workspace();
    model
        .natural_modes(&mut ws, &[0.0, 0.0], GravityStiffness::Include)
        .unwrap()
        .frequencies_hz[0]
}

/// Thesis §4.3.3: the PD controller of table 4.3 at 4000 Hz on 100 interpolated set points
/// tracks the testbed polynomial (task 1, 120° shoulder slew in 4 s) on the emulated truth plant
/// (two elements, softer hinge, damping, noisy quantised sensors) with maximum angle errors
/// below 1° (table 4.4 has 0.29° and 0.27°). The run of 16 000 control periods must also be
/// quick: its wall time is printed.
#[test]
fn pd_tracks_testbed_polynomial() {
    let p = problem("testbed-task1.toml");
    let config = load_plant(&root().join("plants/testbed.toml")).unwrap();
    let mut plant = EmulatedPlant::new(config, &p.task.start, JointMode::Driven).unwrap();
    let traj = DesiredTrajectory::quintic(&p.task.start, &p.task.goal, p.task.duration, 401);
    let points = SetPoints::sample(&traj, THESIS_SET_POINTS).unwrap();
    let mut ctrl = PdController::new(PdGains::testbed(), points, None).unwrap();
    let clock = Instant::now();
    let log = run_trajectory(
        &mut plant,
        &mut ctrl,
        joint_names(&p),
        p.task.duration,
        0.01,
    )
    .unwrap();
    let elapsed = clock.elapsed().as_secs_f64();
    let e = tracking_errors(&log);
    let a = analyse(&p, &log).unwrap();
    println!(
        "polynomial on plants/testbed.toml: {} substeps/period, {elapsed:.2} s wall; max angle errors {:?} deg, rate errors {:?} rad/s; costs {:?}",
        plant.substeps(),
        e.angle_deg,
        e.rate_rad_s,
        a.costs
    );
    assert_eq!(log.rows.len(), 401);
    assert!(e.angle_deg.iter().all(|&d| d < 1.0), "{:?}", e.angle_deg);
    // The slew must actually have happened: the shoulder ends within 1° of 120°.
    let last = log.rows.last().unwrap();
    assert!((last.q[0].to_degrees() - 120.0).abs() < 1.0);
    // Vibration was excited and measured as the model predicts: the measured strain cost
    // within 3 % of the model's for the quintic (the independent reference's Strain for
    // testbed-task1, tests/reference/reference.json; measured 0.7 % below: the plant's truth
    // differs from the model and its gauges are noisy, see cli_experiment.rs).
    let reference: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("tests/reference/reference.json")).unwrap(),
    )
    .unwrap();
    let model_strain = reference["polynomial"]["testbed-task1"]["costs"]["Strain"]
        .as_f64()
        .unwrap();
    assert!(
        (a.costs.strain - model_strain).abs() <= 0.03 * model_strain,
        "measured strain {} vs model {model_strain}",
        a.costs.strain
    );
    assert!(elapsed < 60.0, "the 4 s run took {elapsed} s");
}

/// Computed-torque feed-forward from the planning model removes the PD lag of the rigid motion:
/// on an ideal plant (the planning model itself, exact sensors) the shoulder's maximum angle
/// error must drop by at least 40 %. (It drops about 2.4-fold: what remains is the beam's
/// reaction, which the feed-forward leaves out because the trajectory file has no elastic
/// state.)
#[test]
fn feedforward_reduces_tracking_error() {
    let p = problem("testbed-task1.toml");
    let traj = DesiredTrajectory::quintic(&p.task.start, &p.task.goal, p.task.duration, 401);
    let points = SetPoints::sample(&traj, THESIS_SET_POINTS).unwrap();
    let mut errs = Vec::new();
    for ff in [false, true] {
        let mut plant =
            EmulatedPlant::new(ideal_plant(&p.task.model), &p.task.start, JointMode::Driven)
                .unwrap();
        let feed = ff.then(|| FeedForward::new(&p.model, &traj, &points).unwrap());
        let mut ctrl = PdController::new(PdGains::testbed(), points.clone(), feed).unwrap();
        let log = run_trajectory(
            &mut plant,
            &mut ctrl,
            joint_names(&p),
            p.task.duration,
            0.01,
        )
        .unwrap();
        errs.push(tracking_errors(&log).angle_deg[0]);
    }
    println!("shoulder max angle error without / with feed-forward: {errs:?} deg");
    assert!(errs[1] < 0.6 * errs[0], "{errs:?}");
}

/// The replay plant is a [`Plant`] as good as the emulator: replaying a log at its own rate
/// reproduces every measured value (to round-off of the time grid, 1e-9 relative), and the
/// controller's commands are the PD law of the replayed readings.
#[test]
fn replay_reproduces_log() {
    let p = problem("testbed-task2.toml");
    let traj = DesiredTrajectory::quintic(&p.task.start, &p.task.goal, 1.0, 101);
    let points = SetPoints::sample(&traj, 20).unwrap();
    let mut plant = EmulatedPlant::new(
        load_plant(&root().join("plants/testbed.toml")).unwrap(),
        &p.task.start,
        JointMode::Driven,
    )
    .unwrap();
    let mut ctrl = PdController::new(PdGains::testbed(), points.clone(), None).unwrap();
    let log = run_trajectory(&mut plant, &mut ctrl, joint_names(&p), 1.0, 0.01).unwrap();
    let mut replay = ReplayPlant::from_log(&log, 0.01).unwrap();
    let mut ctrl2 = PdController::new(PdGains::testbed(), points, None).unwrap();
    let again = run_trajectory(&mut replay, &mut ctrl2, joint_names(&p), 1.0, 0.01).unwrap();
    assert_eq!(again.rows.len(), log.rows.len());
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-300);
    for (r, s) in log.rows.iter().zip(&again.rows) {
        for (a, b) in
            r.q.iter()
                .chain(&r.qd)
                .chain(&r.moments)
                .zip(s.q.iter().chain(&s.qd).chain(&s.moments))
        {
            assert!(close(*a, *b), "{a} vs {b} at t = {}", r.t);
        }
    }
    // The same log through its CSV form (what `run-experiment` writes as log.csv).
    let csv = std::env::temp_dir().join(format!("flex-replay-{}.csv", std::process::id()));
    std::fs::write(&csv, log.to_table().to_csv().unwrap()).unwrap();
    let mut from_file =
        ReplayPlant::read(&csv, &["shoulder", "elbow"], log.gauges.clone(), 0.01).unwrap();
    let _ = std::fs::remove_file(&csv);
    for r in log.rows.iter().skip(1).take(50) {
        let m = from_file.step(&[0.0, 0.0]).unwrap();
        for (a, b) in
            r.q.iter()
                .chain(&r.moments)
                .zip(m.angles.iter().chain(&m.moments))
        {
            // The CSV keeps 13 significant digits.
            assert!(
                (a - b).abs() <= 1e-11 * a.abs().max(1e-3),
                "{a} vs {b} at t = {}",
                r.t
            );
        }
    }
    let gains = PdGains::testbed();
    for (k, cmd) in replay.commands().iter().enumerate() {
        let r = &log.rows[k];
        for (j, &c) in cmd.iter().enumerate() {
            let pd = gains.kp[j] * (r.q_cmd[j] - r.q[j]) + gains.kd[j] * (r.qd_cmd[j] - r.qd[j]);
            assert!((c - pd).abs() <= 1e-9 * pd.abs().max(1.0));
        }
    }
}

/// With no damping and the joints locked, the free vibration conserves the truth model's total
/// energy. Started in the first mode (ω h ≈ 0.003 at the sub-step the plant picks, where RK4
/// loses energy at (ω h)⁶/72 per step), 3 s of motion must keep the total within 1e-6 of the
/// initial elastic energy; what drift there is comes from the small nonlinear coupling into the
/// stiff modes, which RK4 damps at (ω_max h)⁵/144 ≤ 0.7 % ratio.
#[test]
fn locked_free_vibration_conserves_energy() {
    let mut config = load_plant(&root().join("plants/testbed.toml")).unwrap();
    config.damping_ratio = 0.0;
    config.sensors = Default::default();
    config.period = 0.01;
    let model = Model::new(config.truth.clone());
    let mut plant = EmulatedPlant::new(config, &[0.0, 0.0], JointMode::Locked).unwrap();
    let s = model.n_elastic();
    let mut ws = model.workspace();
    let modes = model
        .natural_modes(&mut ws, &[0.0, 0.0], GravityStiffness::Include)
        .unwrap();
    let scale = 0.01 / modes.shapes.column(0).amax();
    let qe: Vec<f64> = modes.shapes.column(0).iter().map(|v| v * scale).collect();
    plant.set_elastic(&qe, &vec![0.0; s]).unwrap();
    let energy = |pl: &EmulatedPlant, ws: &mut flex_multibody::Workspace| {
        let (q, qd) = pl.state();
        model.energy(ws, q, qd).unwrap()
    };
    let e0 = energy(&plant, &mut ws);
    let elastic0 = e0.strain + e0.hinge;
    for _ in 0..300 {
        plant.step(&[5.0, 5.0]).unwrap();
    }
    let e1 = energy(&plant, &mut ws);
    let (q, _) = plant.state();
    assert_eq!(&q[..2], &[0.0, 0.0], "locked joints moved");
    assert!(
        (e1.total() - e0.total()).abs() < 1e-6 * elastic0,
        "{} → {}",
        e0.total(),
        e1.total()
    );
}

/// Identification recovers a known hinge stiffness: noisy pluck data from a truth plant whose
/// hinge is 500 N·m/rad (the planning model's 672), one beam element as the planner, 0.5 %
/// damping, gauge noise 3e-3 N·m. The identified model's first frequency must be within 2 %
/// of the truth's (the requirement; it comes out far closer), the stiffness within 2 % of 500,
/// and the damping ratio within 20 % of 0.005.
#[test]
fn identification_recovers_hinge_stiffness() {
    let planning = flex_multibody::file::load_model(&root().join("models/testbed.toml")).unwrap();
    let mut truth = planning.clone();
    let k = Param::parse(&truth, "hinge.stiffness").unwrap();
    k.set(&mut truth, 500.0).unwrap();
    let mut config = ideal_plant(&truth);
    config.damping_ratio = 0.005;
    config.sensors.gauge_noise = 3e-3;
    let clock = Instant::now();
    let rec = vibration_test(&config, &[0.0, 0.0], Excitation::Pluck, 20.0, 100.0).unwrap();
    let beam = Model::new(planning.clone()).beams()[0].fem;
    let est = GaugeEstimator::thirds(beam).unwrap();
    let analysis = analyse_record(&rec, &est).unwrap();
    let free = [FreeParam::with_default_bounds(&planning, k).unwrap()];
    let id = identify(&planning, &[analysis], &free, &[0.0, 0.0]).unwrap();
    let f_truth = first_frequency(&truth);
    let f_id = id.model_frequencies_hz_after[0];
    println!(
        "identify: truth f1 {f_truth:.5} Hz, before {:.5}, after {f_id:.5} Hz; stiffness {:.3} N·m/rad; zeta {:.5}; measured {:?}; {:.2} s",
        id.model_frequencies_hz_before[0],
        id.parameters[0].2,
        id.damping_ratio,
        id.measured_frequencies_hz,
        clock.elapsed().as_secs_f64()
    );
    assert!((f_id - f_truth).abs() < 0.02 * f_truth);
    assert!((id.parameters[0].2 - 500.0).abs() < 0.02 * 500.0);
    assert!((id.damping_ratio - 0.005).abs() < 0.2 * 0.005);
    assert!(
        (id.model_frequencies_hz_before[0] - f_truth).abs() > 0.05 * f_truth,
        "the test must start off"
    );
}

/// Structural damping identified from a pluck: a truth testbed whose link has the modal damping
/// ratio 0.02 (and the plant none of its own), gauge noise 3e-3 N·m; the ratio written into the
/// identified model must be within 5 % of the truth's.
#[test]
fn a_pluck_identifies_the_links_damping_ratio() {
    let planning = flex_multibody::file::load_model(&root().join("models/testbed.toml")).unwrap();
    let mut truth = planning.clone();
    if let flex_multibody::desc::LinkDesc::Flexible(f) = &mut truth.joints[1].link {
        f.damping_ratio = 0.02;
    }
    let mut config = ideal_plant(&truth);
    config.damping_ratio = 0.0;
    config.sensors.gauge_noise = 3e-3;
    let rec = vibration_test(&config, &[0.0, 0.0], Excitation::Pluck, 20.0, 100.0).unwrap();
    let beam = Model::new(planning.clone()).beams()[0].fem;
    let est = GaugeEstimator::thirds(beam).unwrap();
    let analysis = analyse_record(&rec, &est).unwrap();
    let k = Param::parse(&planning, "hinge.stiffness").unwrap();
    let free = [FreeParam::with_default_bounds(&planning, k).unwrap()];
    let id = identify(&planning, &[analysis], &free, &[0.0, 0.0]).unwrap();
    let written =
        flex_multibody::params::with_measured_damping(&id.desc, id.damping_ratio, &[0.0, 0.0])
            .unwrap();
    let zeta = match &written.joints[1].link {
        flex_multibody::desc::LinkDesc::Flexible(f) => f.damping_ratio,
        flex_multibody::desc::LinkDesc::Rigid(_) => unreachable!(),
    };
    println!(
        "pluck: measured first-mode ratio {:.5}, written link ratio {zeta:.5} (truth 0.02)",
        id.damping_ratio
    );
    assert!((zeta - 0.02).abs() < 0.05 * 0.02, "{zeta}");
}

/// The same against the shipped truth plant (two elements, so the one-element planning model
/// cannot match it exactly, and a 640 N·m/rad hinge): the first frequency still within 2 %.
/// With inertia and stiffness free, the highest frequency must not rise above the
/// stiffness-only fit's.
#[test]
fn identification_against_testbed_plant() {
    let planning = flex_multibody::file::load_model(&root().join("models/testbed.toml")).unwrap();
    let config = load_plant(&root().join("plants/testbed.toml")).unwrap();
    let beam = Model::new(planning.clone()).beams()[0].fem;
    let est = GaugeEstimator::thirds(beam).unwrap();
    let records: Vec<_> = [Excitation::Pluck, Excitation::Strike]
        .into_iter()
        .map(|e| {
            analyse_record(
                &vibration_test(&config, &[0.0, 0.0], e, 20.0, 100.0).unwrap(),
                &est,
            )
            .unwrap()
        })
        .collect();
    let f_truth = first_frequency(&config.truth);
    let stiff = Param::parse(&planning, "hinge.stiffness").unwrap();
    let inertia = Param::parse(&planning, "hinge.inertia").unwrap();
    let one = identify(
        &planning,
        &records,
        &[FreeParam::with_default_bounds(&planning, stiff).unwrap()],
        &[0.0, 0.0],
    )
    .unwrap();
    let mut fi = FreeParam::with_default_bounds(&planning, inertia).unwrap();
    fi.hi = 0.2;
    let two = identify(
        &planning,
        &records,
        &[
            FreeParam::with_default_bounds(&planning, stiff).unwrap(),
            fi,
        ],
        &[0.0, 0.0],
    )
    .unwrap();
    println!(
        "testbed plant: truth f1 {f_truth:.5}; stiffness-only {:?} → {:?}; with inertia {:?} → {:?}",
        one.parameters, one.model_frequencies_hz_after, two.parameters, two.model_frequencies_hz_after
    );
    for id in [&one, &two] {
        assert!((id.model_frequencies_hz_after[0] - f_truth).abs() < 0.02 * f_truth);
    }
    let top = |v: &[f64]| *v.last().unwrap();
    assert!(
        top(&two.model_frequencies_hz_after) <= top(&one.model_frequencies_hz_after) * (1.0 + 1e-9)
    );
}

/// A task's optional `[controller]` table: gains in chain order; every joint in both tables;
/// kp > 0, kd ≥ 0; unknown joints and keys are errors naming the key.
#[test]
fn task_controller_table() {
    let path = root().join("tasks/inline-controller.toml");
    let base = "model = \"../models/testbed.toml\"\nduration = 4.0\nknots = 10\nalpha = 0.1\nbeta = 10.0\ngamma = 1e-10\n[start]\nshoulder = 0.0\n[goal]\nshoulder = 120.0\n";
    let ok = format!("{base}[controller]\nkp = {{ elbow = 500.0, shoulder = 6400.0 }}\nkd = {{ shoulder = 150.0, elbow = 12.0 }}\n");
    let t = flex_pmp::task::parse_task(&ok, &path).unwrap();
    let g = t.controller.unwrap();
    assert_eq!((g.kp, g.kd), (PdGains::testbed().kp, PdGains::testbed().kd));
    assert!(flex_pmp::task::parse_task(base, &path)
        .unwrap()
        .controller
        .is_none());
    for (tail, key) in [
        ("[controller]\nkp = { shoulder = 1.0, elbow = 1.0 }\n", "controller.kd"),
        ("[controller]\nkp = { shoulder = 1.0 }\nkd = { shoulder = 1.0, elbow = 1.0 }\n", "controller.kp.elbow"),
        ("[controller]\nkp = { shoulder = -1.0, elbow = 1.0 }\nkd = { shoulder = 1.0, elbow = 1.0 }\n", "controller.kp.shoulder"),
        ("[controller]\nkp = { shoulder = 1.0, elbow = 1.0, wrist = 1.0 }\nkd = { shoulder = 1.0, elbow = 1.0 }\n", "controller.kp.wrist"),
        ("[controller]\nki = {}\n", "ki"),
    ] {
        let e = flex_pmp::task::parse_task(&format!("{base}{tail}"), &path).unwrap_err().to_string();
        assert!(e.contains(key), "{tail:?}: {e}");
    }
}

/// What the front ends share for identification: the free parameters and their bounds, and
/// the gauges on the last beam (the same estimator as one built by hand).
#[test]
fn free_params_bounds_and_the_last_beams_gauges() {
    use flex_experiment::identify::{apply_bounds, free_params};
    let desc = problem("testbed-task1.toml").task.model.clone();
    let mut free = free_params(&desc, &["hinge.stiffness", " ei "]).unwrap();
    assert_eq!(free.len(), 2);
    let k = free[0].param.get(&desc);
    assert_eq!((free[0].lo, free[0].hi), (k / 20.0, k * 20.0));
    apply_bounds(&desc, &mut free, &[("hinge.stiffness".into(), 1.0, 2.0)]).unwrap();
    assert_eq!((free[0].lo, free[0].hi), (1.0, 2.0));
    let e = apply_bounds(&desc, &mut free, &[("mass_per_length".into(), 1.0, 2.0)]).unwrap_err();
    assert!(
        e.to_string().contains("not among the free parameters"),
        "{e}"
    );
    assert!(free_params(&desc, &["no.such"]).is_err());
    let est = GaugeEstimator::on_last_beam(&desc, [1.0 / 3.0, 2.0 / 3.0]).unwrap();
    let beam = Model::new(desc.clone()).beams().last().unwrap().fem;
    let by_hand = GaugeEstimator::new(beam, beam.length / 3.0, 2.0 * beam.length / 3.0).unwrap();
    assert_eq!(format!("{est:?}"), format!("{by_hand:?}"));
    assert!(GaugeEstimator::on_last_beam(&desc, [0.0, 0.5]).is_err());
}
