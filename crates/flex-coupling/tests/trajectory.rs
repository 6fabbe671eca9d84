//! The planner → initial-guess helper: a path followed with the quintic's speed profile.

mod common;

use common::{benchmark, full_spec, task};
use flex_coupling::{plan, CouplingError, CouplingMap, PathTrajectory, PlanOptions};
use flex_pmp::quintic::quintic;

/// Angles, rates and accelerations of every joint at one time.
type State = (Vec<f64>, Vec<f64>, Vec<f64>);

fn state(tr: &PathTrajectory, t: f64) -> State {
    let m = tr.n_joints();
    let (mut q, mut qd, mut qdd) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    tr.state(t, &mut q, &mut qd, &mut qdd).unwrap();
    (q, qd, qdd)
}

/// A straight two-point path is the quintic (eq. 4.1) on every joint, to 1e-12: the natural
/// spline through two points is the line, and u(t) = L σ(t/T) puts each joint at
/// q₀ + (q_T − q₀) σ. A third joint off the path follows its own quintic.
#[test]
fn straight_path_is_the_quintic() {
    let start = [0.3, -1.0, 0.5];
    let goal = [1.5, 0.2, -0.25];
    let big_t = 4.0;
    let tr = PathTrajectory::new(
        &[[start[2], start[0]], [goal[2], goal[0]]],
        [2, 0],
        &start,
        &goal,
        big_t,
    )
    .unwrap();
    for k in 0..=40 {
        let t = big_t * k as f64 / 40.0;
        let (q, qd, qdd) = state(&tr, t);
        for c in 0..3 {
            let (a, b, cc) = quintic(start[c], goal[c], big_t, t);
            assert!(
                (q[c] - a).abs() < 1e-12
                    && (qd[c] - b).abs() < 1e-12
                    && (qdd[c] - cc).abs() < 1e-12,
                "t = {t}, joint {c}"
            );
        }
    }
}

fn remspatial_trajectory() -> (PathTrajectory, flex_pmp::task::Task) {
    let t = task("remspatial");
    let model = benchmark("remspatial");
    let map = CouplingMap::compute(&model, full_spec([0, 1], 101, t.start.clone())).unwrap();
    let path = plan(
        &map,
        [t.start[0], t.start[1]],
        [t.goal[0], t.goal[1]],
        &PlanOptions::default(),
    )
    .unwrap();
    (
        PathTrajectory::from_plan(&path, &t.start, &t.goal, t.duration).unwrap(),
        t,
    )
}

/// Along REMSPATIAL's planned path: exact ends at rest (q̇ = q̈ = 0 at t = 0 and T), rates and
/// accelerations equal to central differences of the angles and rates (step 1e-5 s: truncation
/// ~1e-10 · q⁗, round-off ~1e-11 / 1e-5; asserted 1e-6 of each quantity's peak), and speed along
/// the path L σ'(t/T)/T to 1e-3 (the spline's parameter is chord length, not exact arc length).
#[test]
fn planned_path_history_is_consistent() {
    let (tr, t) = remspatial_trajectory();
    let big_t = t.duration;
    let (q0, qd0, qdd0) = state(&tr, 0.0);
    let (q1, qd1, qdd1) = state(&tr, big_t);
    assert_eq!(q0, t.start);
    assert_eq!(q1, t.goal);
    assert!(qd0
        .iter()
        .chain(&qdd0)
        .chain(&qd1)
        .chain(&qdd1)
        .all(|v| *v == 0.0));
    let h = 1e-5;
    let times: Vec<f64> = (1..200).map(|k| big_t * k as f64 / 200.0).collect();
    let peak =
        |f: &dyn Fn(&State) -> f64| times.iter().map(|&s| f(&state(&tr, s))).fold(0.0, f64::max);
    let qd_peak = peak(&|s| s.1.iter().fold(0.0f64, |m, v| m.max(v.abs())));
    let qdd_peak = peak(&|s| s.2.iter().fold(0.0f64, |m, v| m.max(v.abs())));
    for &s in &times {
        let (_, qd, qdd) = state(&tr, s);
        let (qp, qdp, _) = state(&tr, s + h);
        let (qm, qdm, _) = state(&tr, s - h);
        for c in 0..2 {
            assert!(
                ((qp[c] - qm[c]) / (2.0 * h) - qd[c]).abs() < 1e-6 * qd_peak,
                "t = {s}"
            );
            assert!(
                ((qdp[c] - qdm[c]) / (2.0 * h) - qdd[c]).abs() < 1e-6 * qdd_peak,
                "t = {s}"
            );
        }
        let tau = s / big_t;
        let speed = tr.length() * 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / big_t;
        assert!((qd[0].hypot(qd[1]) - speed).abs() < 1e-3 * speed, "t = {s}");
    }
    eprintln!("REMSPATIAL plan: L = {:.4} rad, peak |q̇| {qd_peak:.3} rad/s, peak |q̈| {qdd_peak:.2} rad/s²", tr.length());
}

/// `accelerations` lays out joint c at times[k] as out[k·m + c], matching `state`.
#[test]
fn accelerations_are_time_major() {
    let (tr, t) = remspatial_trajectory();
    let times: Vec<f64> = (1..=10).map(|k| t.duration * k as f64 / 11.0).collect();
    let u = tr.accelerations(&times);
    assert_eq!(u.len(), 20);
    for (k, &s) in times.iter().enumerate() {
        let (_, _, qdd) = state(&tr, s);
        assert_eq!(&u[2 * k..2 * k + 2], &qdd[..]);
    }
}

/// A path that does not start at the start angles, or a bad duration, is refused.
#[test]
fn mismatched_path_is_refused() {
    let start = [0.0, 0.0];
    let goal = [1.0, 0.0];
    assert!(matches!(
        PathTrajectory::new(&[[0.1, 0.0], [1.0, 0.0]], [0, 1], &start, &goal, 1.0),
        Err(CouplingError::Invalid(_))
    ));
    assert!(matches!(
        PathTrajectory::new(&[[0.0, 0.0], [1.0, 0.0]], [0, 1], &start, &goal, 0.0),
        Err(CouplingError::Invalid(_))
    ));
    assert_eq!(
        PathTrajectory::new(&[[0.0, 0.0], [1.0, 0.0]], [0, 2], &start, &goal, 1.0),
        Err(CouplingError::JointIndex {
            index: 2,
            joints: 2
        })
    );
}

/// `accelerations_of` selects joints in the order given: out[k·n + c] = joints[c] at times[k].
#[test]
fn accelerations_of_selects_joints() {
    let (tr, t) = remspatial_trajectory();
    let times = [0.7, 2.5, 4.1];
    let all = tr.accelerations(&times);
    let some = tr.accelerations_of(&times, &[1, 0]).unwrap();
    for k in 0..3 {
        assert_eq!(some[2 * k], all[2 * k + 1]);
        assert_eq!(some[2 * k + 1], all[2 * k]);
    }
    assert_eq!(
        tr.accelerations_of(&times, &[2]),
        Err(CouplingError::JointIndex {
            index: 2,
            joints: 2
        })
    );
    let _ = t;
}
