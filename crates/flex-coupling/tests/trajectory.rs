//! The planner → initial-guess helper: a path followed with the quintic's speed profile.

mod common;

use common::{benchmark, full_spec, task};
use flex_coupling::{plan, CouplingError, CouplingMap, PathTrajectory, PlanOptions, Speed};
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

fn remspatial_trajectory(speed: Speed) -> (PathTrajectory, flex_pmp::task::Task) {
    let t = task("remspatial");
    let model = benchmark("remspatial");
    let map = CouplingMap::compute(&model, full_spec([0, 1], 101, t.start.clone())).unwrap();
    let path = plan(
        &map,
        [t.start[0], t.start[1]],
        [t.goal[0], t.goal[1]],
        &PlanOptions {
            // One quintic cannot pass a sharp corner: round the corners instead.
            corner_angle: if speed == Speed::Quintic {
                std::f64::consts::PI
            } else {
                PlanOptions::default().corner_angle
            },
            ..PlanOptions::default()
        },
    )
    .unwrap();
    (
        PathTrajectory::from_plan(&path, speed, &t.start, &t.goal, t.duration).unwrap(),
        t,
    )
}

/// Along REMSPATIAL's planned path with one quintic: exact ends at rest (q̇ = q̈ = 0 at t = 0
/// and T), rates and accelerations equal to central differences of the angles and rates (step
/// 1e-5 s: truncation ~1e-10 · q⁗, round-off ~1e-11 / 1e-5; asserted 1e-6 of each quantity's
/// peak), and speed along the path L σ'(t/T)/T to 5e-3 (measured 1.8e-3, at the rounded
/// corners: the spline's parameter is chord length, not exact arc length).
#[test]
fn planned_path_history_is_consistent() {
    let (tr, t) = remspatial_trajectory(Speed::Quintic);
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
    let mut worst = 0.0f64;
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
        worst = worst.max((qd[0].hypot(qd[1]) - speed).abs() / speed);
    }
    assert!(worst < 5e-3, "speed off by {worst:e}");
    eprintln!("REMSPATIAL plan: speed off by at most {worst:e}; L = {:.4} rad, peak |q̇| {qd_peak:.3} rad/s, peak |q̈| {qdd_peak:.2} rad/s²", tr.length());
}

/// `accelerations` lays out joint c at times[k] as out[k·m + c], matching `state`.
#[test]
fn accelerations_are_time_major() {
    let (tr, t) = remspatial_trajectory(Speed::RestAtCorners);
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
    let (tr, t) = remspatial_trajectory(Speed::RestAtCorners);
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

/// Stopping at the corners of REMSPATIAL's planned path (two, where the elbow has rolled to
/// |q2| ≥ 80°): at rest at every stop (q̇ = 0 exactly, q̈ = 0 to round-off), rates and
/// accelerations still central differences of angles and rates (as above, 1e-6 of the peaks,
/// stops excluded from the stencils), the pieces' durations ∝ √(length), and during the middle
/// piece the elbow stays within 10° of ±90° while the shoulder slews.
#[test]
fn rest_at_corners_stops_at_each_corner() {
    let (tr, t) = remspatial_trajectory(Speed::RestAtCorners);
    let rests = tr.rest_times();
    assert_eq!(rests.len(), 4, "{rests:?}");
    assert_eq!((rests[0], rests[3]), (0.0, t.duration));
    for &s in &rests {
        let (q, qd, qdd) = state(&tr, s);
        assert!(qd.iter().all(|v| *v == 0.0), "t = {s}: {qd:?}");
        assert!(qdd.iter().all(|v| v.abs() < 1e-12), "t = {s}: {qdd:?}");
        if s > 0.0 && s < t.duration {
            assert!(
                q[1].abs() >= 80f64.to_radians(),
                "stop at q2 = {}°",
                q[1].to_degrees()
            );
        }
    }
    let h = 1e-5;
    let times: Vec<f64> = (1..400)
        .map(|k| t.duration * k as f64 / 400.0)
        .filter(|s| rests.iter().all(|r| (s - r).abs() > 2.0 * h))
        .collect();
    let mut peak = [0.0f64; 2];
    for &s in &times {
        let (_, qd, qdd) = state(&tr, s);
        peak[0] = peak[0].max(qd[0].abs()).max(qd[1].abs());
        peak[1] = peak[1].max(qdd[0].abs()).max(qdd[1].abs());
    }
    for &s in &times {
        let (_, qd, qdd) = state(&tr, s);
        let (qp, qdp, _) = state(&tr, s + h);
        let (qm, qdm, _) = state(&tr, s - h);
        for c in 0..2 {
            assert!(
                ((qp[c] - qm[c]) / (2.0 * h) - qd[c]).abs() < 1e-6 * peak[0],
                "t = {s}"
            );
            assert!(
                ((qdp[c] - qdm[c]) / (2.0 * h) - qdd[c]).abs() < 1e-6 * peak[1],
                "t = {s}"
            );
        }
        if s > rests[1] && s < rests[2] {
            let (q, _, _) = state(&tr, s);
            assert!(
                (q[1].abs().to_degrees() - 90.0).abs() < 10.0,
                "t = {s}: q2 = {}°",
                q[1].to_degrees()
            );
        }
    }
    // Durations ∝ √(piece length): the pieces' lengths from the angles at the stops are not
    // available directly, but their ratio of durations squared equals their length ratio, and the
    // three pieces (roll, slew, roll back) have lengths near π/2, π, π/2.
    let d: Vec<f64> = rests.windows(2).map(|w| w[1] - w[0]).collect();
    let r = (d[1] / d[0]).powi(2);
    assert!((r - 2.0).abs() < 0.2, "slew/roll length ratio {r}");
    eprintln!(
        "REMSPATIAL rest-at-corners: stops at {rests:?} s; peak |q̇| {:.3} rad/s, |q̈| {:.3} rad/s²",
        peak[0], peak[1]
    );
}
