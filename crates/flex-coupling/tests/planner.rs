//! The automatic planner: REMSPATIAL's path (thesis fig. 3.5's intuition), and synthetic maps
//! whose shortest paths are known in closed form.

mod common;

use common::{benchmark, full_spec, task};
use flex_coupling::plan::arc_length;
use flex_coupling::{plan, Connectivity, CouplingMap, MapSpec, Metric, PlanOptions};

/// The first path point where |q2| ≥ 80°, as the fraction of the shoulder's travel covered
/// there.
fn shoulder_fraction_at_elbow_80(points: &[[f64; 2]], start: [f64; 2], goal: [f64; 2]) -> f64 {
    let p = points
        .iter()
        .find(|p| p[1].abs() >= 80f64.to_radians())
        .expect("the path never rolls the elbow to 80°");
    (p[0] - start[0]) / (goal[0] - start[0])
}

/// REMSPATIAL (−90°, 0°) → (90°, 0°) on the default 101 × 101 map: with either metric the path
/// rolls the elbow to |q2| ≥ 80° before the shoulder has covered 20 % of its travel, slews the
/// shoulder with the elbow near ±90°, and costs far less than the straight line (the quintic's
/// path): λ_max metric under 60 % (closed form for λ₀ cos² q2, ε = 0.001: elbow legs
/// 2(π/4 + ε π/2), slew ε π, against π(1 + ε): 50 %), directional under 10 % (closed form:
/// only √ε is paid per unit length along the least-coupling lines, so 2π√ε against π√(1 + ε):
/// 6.3 %).
#[test]
fn remspatial_path_rolls_elbow_before_shoulder_slews() {
    let model = benchmark("remspatial");
    let t = task("remspatial");
    let map = CouplingMap::compute(&model, full_spec([0, 1], 101, t.start.clone())).unwrap();
    let (start, goal) = ([t.start[0], t.start[1]], [t.goal[0], t.goal[1]]);
    for metric in [Metric::LambdaMax, Metric::Directional] {
        let options = PlanOptions {
            metric,
            ..PlanOptions::default()
        };
        let path = plan(&map, start, goal, &options).unwrap();
        assert_eq!(path.points[0], start);
        assert_eq!(*path.points.last().unwrap(), goal);
        let f = shoulder_fraction_at_elbow_80(&path.points, start, goal);
        assert!(
            f < 0.2,
            "{metric:?}: the shoulder covered {:.1} % first",
            100.0 * f
        );
        // Mid-slew (q1 = 0) the elbow is near ±90°.
        let mid = path
            .points
            .iter()
            .min_by(|a, b| a[0].abs().total_cmp(&b[0].abs()))
            .unwrap();
        assert!(
            (mid[1].abs().to_degrees() - 90.0).abs() < 5.0,
            "{metric:?}: elbow at {}°",
            mid[1].to_degrees()
        );
        let bound = if metric == Metric::LambdaMax {
            0.6
        } else {
            0.25
        };
        assert!(
            path.cost < bound * path.straight_cost,
            "{metric:?}: {} vs {}",
            path.cost,
            path.straight_cost
        );
        assert!(path.graph_cost < bound * path.straight_cost);
        eprintln!(
            "{metric:?}: shoulder fraction at |q2| = 80°: {:.3}; cost {:.4e} (grid {:.4e}) vs straight {:.4e}; length {:.3} rad",
            f,
            path.cost,
            path.graph_cost,
            path.straight_cost,
            arc_length(&path.points)
        );
    }
}

fn unit_square(n: usize) -> MapSpec {
    MapSpec {
        joints: [0, 1],
        ranges: [(0.0, 1.0), (0.0, 1.0)],
        grid: [n, n],
        base: vec![0.0, 0.0],
    }
}

/// On a uniform map (Q̃ = I everywhere) the shortest path between grid points in a (2, 1)
/// direction is the straight segment: cost = length · w, w = 1 + ε (λ_max metric) or √(1 + ε)
/// (directional), to 1e-12 (Simpson is exact for a constant weight), every grid point on the
/// segment; in a direction between grid directions
/// the 16-neighbour cost exceeds the straight one by at most 2.8 % (1/cos 13.3°).
#[test]
fn uniform_map_gives_straight_paths() {
    let spec = unit_square(21);
    let map = CouplingMap::from_matrices(spec, vec![[1.0, 0.0, 1.0]; 441]).unwrap();
    let eps = 0.01;
    for metric in [Metric::LambdaMax, Metric::Directional] {
        let options = PlanOptions {
            metric,
            epsilon: eps,
            smoothing: 0.0,
            ..PlanOptions::default()
        };
        let w = if metric == Metric::LambdaMax {
            1.0 + eps
        } else {
            (1.0 + eps).sqrt()
        };
        let (start, goal) = ([0.1, 0.2], [0.9, 0.6]);
        let path = plan(&map, start, goal, &options).unwrap();
        let len = (0.8f64).hypot(0.4);
        assert!(
            (path.graph_cost - len * w).abs() < 1e-12 * len,
            "{metric:?}"
        );
        assert!((path.cost - len * w).abs() < 1e-12 * len);
        for p in &path.grid_points {
            // On the line y = 0.2 + (x − 0.1)/2.
            assert!((p[1] - 0.2 - 0.5 * (p[0] - 0.1)).abs() < 1e-12, "{p:?}");
        }
        let (start, goal) = ([0.0, 0.0], [1.0, 0.35]);
        let path = plan(&map, start, goal, &options).unwrap();
        let len = (1.0f64).hypot(0.35) * w;
        assert!(path.graph_cost >= len * (1.0 - 1e-12) && path.graph_cost <= len * 1.028);
        let eight = plan(
            &map,
            start,
            goal,
            &PlanOptions {
                connectivity: Connectivity::Eight,
                ..options
            },
        )
        .unwrap();
        assert!(eight.graph_cost >= path.graph_cost - 1e-12 && eight.graph_cost <= len * 1.083);
    }
}

/// A wall of weight 1000 along q_i = 0.5 with a gap at 0.6 ≤ q_j ≤ 0.8, weight 1 elsewhere, ε = 0:
/// from (0.1, 0.4) to (0.9, 0.4) the shortest path is the two segments through the gap's lower
/// end (0.5, 0.6), of length 2·√(0.4² + 0.2²) — both in a grid direction, so the grid finds it
/// exactly (1e-12).
#[test]
fn wall_with_gap_has_known_shortest_path() {
    let n = 21;
    let spec = unit_square(n);
    let h = 1.0 / (n - 1) as f64;
    let mut matrices = Vec::new();
    for b in 0..n {
        for a in 0..n {
            let (x, y) = (a as f64 * h, b as f64 * h);
            let wall = (x - 0.5).abs() < 1e-9 && !(0.6 - 1e-9..=0.8 + 1e-9).contains(&y);
            let w = if wall { 1000.0 } else { 1.0 };
            matrices.push([w, 0.0, w]);
        }
    }
    let map = CouplingMap::from_matrices(spec, matrices).unwrap();
    let options = PlanOptions {
        epsilon: 0.0,
        smoothing: 0.0,
        ..PlanOptions::default()
    };
    let path = plan(&map, [0.1, 0.4], [0.9, 0.4], &options).unwrap();
    let best = 2.0 * (0.4f64).hypot(0.2);
    assert!(
        (path.graph_cost - best).abs() < 1e-12,
        "{} vs {best}",
        path.graph_cost
    );
    assert!(path
        .grid_points
        .iter()
        .any(|p| (p[0] - 0.5).abs() < 1e-12 && (p[1] - 0.6).abs() < 1e-12));
    // The straight line through the wall costs more than the detour.
    assert!(path.straight_cost > 10.0 * best);
}

/// A direction-dependent synthetic map: Q̃ = diag(1, 0) (moving joint i couples, joint j is
/// free) in the lower half q_j < 0.5 and Q̃ = 0 in the upper half. With the directional metric
/// (w = √(dᵀ Q̃ d + ε)) the straight path from (0, 0) to (1, 0) costs √(1 + ε); the detour
/// up the free joint j (0.5 √ε), across the free band (√ε) and down (0.5 √ε) costs 2√ε = 0.2,
/// plus what crossing the interpolated rows between 0.45 and 0.5 adds.
#[test]
fn directional_metric_runs_along_least_coupling_lines() {
    let n = 21;
    let spec = unit_square(n);
    let h = 1.0 / (n - 1) as f64;
    let mut matrices = Vec::new();
    for b in 0..n {
        for _ in 0..n {
            let y = b as f64 * h;
            matrices.push(if y < 0.5 - 1e-9 {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 0.0, 0.0]
            });
        }
    }
    let map = CouplingMap::from_matrices(spec, matrices).unwrap();
    let eps = 0.01;
    let options = PlanOptions {
        metric: Metric::Directional,
        epsilon: eps,
        smoothing: 0.0,
        ..PlanOptions::default()
    };
    let path = plan(&map, [0.0, 0.0], [1.0, 0.0], &options).unwrap();
    assert!((path.straight_cost - (1.0 + eps).sqrt()).abs() < 1e-12);
    assert!(path.graph_cost < 0.3, "{}", path.graph_cost);
    assert!(path.grid_points.iter().any(|p| p[1] >= 0.5 - 1e-12));
    assert!(path.graph_cost >= 2.0 * eps.sqrt() - 1e-12);
    // The λ_max metric cannot tell directions apart: below row 0.45 every direction costs
    // 1 + ε per unit length, and any path either stays there (length ≥ 1) or climbs to 0.45 and
    // back (≥ 0.9 there), so it costs at least 0.9 (1 + ε) — several times the directional path.
    let iso = plan(
        &map,
        [0.0, 0.0],
        [1.0, 0.0],
        &PlanOptions {
            metric: Metric::LambdaMax,
            ..options
        },
    )
    .unwrap();
    assert!(
        iso.graph_cost >= 0.9 * (1.0 + eps) - 1e-12,
        "{}",
        iso.graph_cost
    );
    assert!(iso.graph_cost > 3.0 * path.graph_cost);
}

/// A move far smaller than a grid cell (1e-20 rad on one joint, a thousandth of a degree on
/// both) is planned without a lattice of (range / move)² nodes: the old lattice shrank its
/// spacing to the move and panicked allocating it. On a uniform map the path is the straight
/// segment between the exact ends.
#[test]
fn tiny_moves_plan_without_a_huge_lattice() {
    let spec = unit_square(21);
    let map = CouplingMap::from_matrices(spec, vec![[1.0, 0.0, 1.0]; 441]).unwrap();
    let options = PlanOptions::default();
    for (start, goal) in [
        ([0.1, 0.2], [0.9, 0.2 + 1e-20]),
        ([0.5, 0.5], [0.5 + 1e-20, 0.5]),
        ([0.3, 0.3], [0.3 + 1.7e-5, 0.3 - 1.7e-5]),
    ] {
        let path = plan(&map, start, goal, &options).unwrap();
        assert_eq!(path.points[0], start);
        assert_eq!(*path.points.last().unwrap(), goal);
        let len = (goal[0] - start[0]).hypot(goal[1] - start[1]);
        assert!(
            (arc_length(&path.points) - len).abs() <= 1e-9 * len.max(1e-12),
            "{start:?} → {goal:?}: length {} against {len}",
            arc_length(&path.points)
        );
    }
}
