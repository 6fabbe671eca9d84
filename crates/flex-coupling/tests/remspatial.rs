//! The "must show" properties of the REMSPATIAL Coupling Map (thesis §3.4.1, fig. 3.5).
//!
//! REMSPATIAL's forearm rolls about its own axis (the elbow) and carries a sphere on that axis,
//! so elbow motion moves no mass off the axis and M_re's elbow row vanishes at q_e = 0; the
//! shoulder's row is the horizontal component of the bending direction, cos q2 times its value
//! at q2 = 0, while M_ee does not depend on the roll. Hence Q̃ = diag(λ₀ cos² q2, 0): zero at
//! q2 = ±90°, largest at q2 = 0 (and ±180°), least-coupling direction pure elbow rotation, and
//! no dependence on the shoulder angle q1 (no gravity, shoulder axis vertical).

mod common;

use common::{benchmark, full_spec};
use flex_coupling::CouplingMap;

/// 37 × 37 grid: 10° steps over ±180°, so q2 = −90°, 0°, 90° are grid lines (indices 9, 18, 27).
fn remspatial_map() -> CouplingMap {
    let model = benchmark("remspatial");
    CouplingMap::compute(&model, full_spec([0, 1], 37, vec![0.0, 0.0])).unwrap()
}

/// λ_max is zero to round-off along q2 = ±90°: below 1e-12 of the map's maximum (measured:
/// ~1e-32, the square of cos(π/2) ≈ 6e-17 in floating point).
#[test]
fn lambda_max_vanishes_at_elbow_plus_minus_90() {
    let map = remspatial_map();
    let top = map.max_lambda();
    assert!(top > 0.0);
    for b in [9, 27] {
        assert!((map.coord(0, b)[1].to_degrees().abs() - 90.0).abs() < 1e-9);
        for a in 0..37 {
            let l = map.lambda_max()[map.index(a, b)];
            assert!(
                l <= 1e-12 * top,
                "λ_max = {l:e} at q2 = {}",
                map.coord(a, b)[1].to_degrees()
            );
        }
    }
}

/// λ_max is largest at q2 = 0 on every shoulder line (ties at ±180° allowed: the map is
/// π-periodic in q2), and follows λ₀ cos² q2 to 1e-12 relative.
#[test]
fn lambda_max_is_largest_at_elbow_zero_and_follows_cos_squared() {
    let map = remspatial_map();
    for a in 0..37 {
        let l0 = map.lambda_max()[map.index(a, 18)];
        assert_eq!(map.coord(a, 18)[1], 0.0);
        for b in 0..37 {
            let l = map.lambda_max()[map.index(a, b)];
            assert!(l <= l0 * (1.0 + 1e-12));
            let c = map.coord(a, b)[1].cos();
            assert!(
                (l - l0 * c * c).abs() <= 1e-12 * l0,
                "q2 = {}",
                map.coord(a, b)[1].to_degrees()
            );
        }
        assert!((map.max_lambda() - l0).abs() <= 1e-12 * l0);
    }
}

/// At q2 = 0 the least-coupling direction is pure elbow rotation: (dq1, dq2) = (0, 1) to 1e-12,
/// and the least eigenvalue is zero to 1e-12 of λ_max there.
#[test]
fn least_coupling_direction_at_elbow_zero_is_pure_elbow() {
    let map = remspatial_map();
    for a in 0..37 {
        let idx = map.index(a, 18);
        let d = map.directions()[idx];
        assert!(d[0].abs() < 1e-12 && (d[1] - 1.0).abs() < 1e-12, "{d:?}");
        assert!(map.direction_defined(idx));
        assert!(map.lambda_min()[idx] <= 1e-12 * map.lambda_max()[idx]);
    }
}

/// The map does not depend on q1: every entry of Q̃ agrees with the q1 = −180° column to 1e-12
/// of the map's maximum (rotating the whole arm about the vertical changes M only by round-off).
#[test]
fn map_does_not_depend_on_shoulder_angle() {
    let map = remspatial_map();
    let top = map.max_lambda();
    for b in 0..37 {
        let reference = map.matrices()[map.index(0, b)];
        for a in 1..37 {
            let q = map.matrices()[map.index(a, b)];
            for k in 0..3 {
                assert!(
                    (q[k] - reference[k]).abs() <= 1e-12 * top,
                    "a = {a}, b = {b}, entry {k}"
                );
            }
        }
    }
}

/// The map is blind to gravity (thesis §3.4.3): REMGRAVITY is REMSPATIAL with gravity on, and
/// gravity enters only the nonlinear terms h, not M or K, so the two maps agree to round-off
/// (1e-14 of the maximum) — although on REMGRAVITY rolling the elbow to ±90°, the map's
/// zero-coupling line, turns the beam's bending plane vertical, into gravity.
#[test]
fn remgravity_map_equals_remspatial_map() {
    let a = remspatial_map();
    let b = CouplingMap::compute(
        &benchmark("remgravity"),
        full_spec([0, 1], 37, vec![0.0, 0.0]),
    )
    .unwrap();
    let top = a.max_lambda();
    for (x, y) in a.matrices().iter().zip(b.matrices()) {
        for k in 0..3 {
            assert!((x[k] - y[k]).abs() <= 1e-14 * top);
        }
    }
}
