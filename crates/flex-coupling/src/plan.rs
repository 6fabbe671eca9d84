//! The automatic planner (beyond the thesis, which leaves path choice to a human reading the
//! map): the joint path between start and goal that minimises the coupling integrated along it,
//! found as a shortest path on the map's grid.
//!
//! The cost of a path p(s) (s: arc length in joint space, rad) is ∫ w(p(s), p'(s)) ds with
//!
//! - [`Metric::LambdaMax`]: w = λ_max(p) + ε λ̂ — the shading as an isotropic metric: the path
//!   avoids dark regions whatever the direction it moves in them;
//! - [`Metric::Directional`]: w = √(p'ᵀ (Q̃(p) + ε λ̂ I) p') — the Riemannian length of the
//!   motion under the metric tensor Q̃ + ε λ̂ I. For a step δq_r, δq_rᵀ Q̃ δq_r is the strain
//!   measure of eq. (3.32), so its square root is the size of the elastic displacement the step
//!   induces, and the integral adds these up along the path. It lets the path run along the
//!   least-coupling lines in dark regions, the thesis's heuristic (§3.3). (The square root
//!   matters: the weight must be a norm of the velocity, convex and of degree one, or a zigzag of
//!   two coupled directions would cost less than a straight move between them.)
//!
//! λ̂ is the map's largest λ_max and ε = [`PlanOptions::epsilon`] (default 0.01): without it a
//! region or direction of zero coupling would make every path through it free, so the optimum
//! would not be unique and could wander; with it, paths through such regions are as short as
//! possible.
//!
//! Dijkstra's algorithm runs on the grid with 8 or 16 neighbours per node (16 adds the (1, 2)
//! "knight" moves, so that straight lines in 16 directions rather than 8 are exact); an edge's
//! cost is Simpson's rule on w over the straight segment, with Q̃ interpolated bilinearly at its
//! midpoint. The grid path is then smoothed by a moving average (ends pinned) and resampled at
//! half the grid spacing, so that the [`crate::PathTrajectory`] through it has bounded curvature.

use crate::error::CouplingError;
use crate::map::CouplingMap;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// How the coupling weights a path (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Metric {
    /// w = λ_max + ε λ̂: the shading, whatever the direction of motion.
    #[default]
    LambdaMax,
    /// w = √(dᵀ (Q̃ + ε λ̂ I) d) for the unit direction of motion d.
    Directional,
}

/// Neighbours of a grid node in the shortest-path search.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Connectivity {
    /// Axis and diagonal neighbours.
    Eight,
    /// Axis, diagonal and (1, 2) neighbours: a straight line in any direction is matched to within
    /// 2.8 % of its length, 1/cos(13.3°) (8 neighbours: 8.2 %, 1/cos(22.5°)).
    #[default]
    Sixteen,
}

/// Planner settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanOptions {
    /// The path metric.
    pub metric: Metric,
    /// ε, the weight added everywhere as a fraction of the map's largest λ_max (≥ 0; > 0 on a
    /// map that is zero everywhere).
    pub epsilon: f64,
    /// Grid neighbours.
    pub connectivity: Connectivity,
    /// Half-width of the moving average that smooths the grid path, as joint-space arc length,
    /// rad (0: no smoothing). It rounds the path's corners to a radius of about this size.
    pub smoothing: f64,
}

impl Default for PlanOptions {
    fn default() -> Self {
        Self {
            metric: Metric::LambdaMax,
            epsilon: 0.01,
            connectivity: Connectivity::Sixteen,
            smoothing: 0.1,
        }
    }
}

/// A planned path in the plane of the map's two joints.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedPath {
    /// The two joints (0-based) of the map the path was planned on: point k is (q_i, q_j).
    pub joints: [usize; 2],
    /// The smoothed path, rad, at uniform arc-length spacing; first point the start, last the goal.
    pub points: Vec<[f64; 2]>,
    /// The raw shortest path through grid nodes, rad (start and goal included).
    pub grid_points: Vec<[f64; 2]>,
    /// The graph cost of the grid path (∫ w ds by the edges' Simpson rule).
    pub graph_cost: f64,
    /// ∫ w ds along the smoothed path ([`path_cost`]).
    pub cost: f64,
    /// ∫ w ds along the straight line from start to goal (the quintic's path), for comparison.
    pub straight_cost: f64,
    /// The absolute weight ε λ̂ added everywhere (to λ_max, or to Q̃ as ε λ̂ I).
    pub epsilon_weight: f64,
    /// The metric used.
    pub metric: Metric,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    cost: f64,
    node: usize,
}
impl Eq for Entry {}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        // Reversed: BinaryHeap is a max-heap and Dijkstra pops the least cost.
        other
            .cost
            .total_cmp(&self.cost)
            .then_with(|| other.node.cmp(&self.node))
    }
}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

const MOVES_8: [(i64, i64); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];
const MOVES_KNIGHT: [(i64, i64); 8] = [
    (1, 2),
    (2, 1),
    (-1, 2),
    (-2, 1),
    (1, -2),
    (2, -1),
    (-1, -2),
    (-2, -1),
];

/// w at point q (rad) for unit direction d; None outside the map.
fn weight(map: &CouplingMap, metric: Metric, eps_w: f64, q: [f64; 2], d: [f64; 2]) -> Option<f64> {
    let w = match metric {
        Metric::LambdaMax => map.lambda_max_at(q)?,
        Metric::Directional => {
            let [a, b, c] = map.matrix_at(q)?;
            // Q̃ is PSD (and so is its bilinear interpolation), so the form is ≥ 0 up to
            // round-off; |d| = 1, so adding ε λ̂ is adding ε λ̂ I to Q̃.
            let form = (d[0] * d[0] * a + 2.0 * d[0] * d[1] * b + d[1] * d[1] * c).max(0.0);
            return Some((form + eps_w).sqrt());
        }
    };
    Some(w + eps_w)
}

/// ∫ w ds over the straight segment p → r by Simpson's rule.
fn segment_cost(
    map: &CouplingMap,
    metric: Metric,
    eps_w: f64,
    p: [f64; 2],
    r: [f64; 2],
) -> Option<f64> {
    let len = (r[0] - p[0]).hypot(r[1] - p[1]);
    if len == 0.0 {
        return Some(0.0);
    }
    let d = [(r[0] - p[0]) / len, (r[1] - p[1]) / len];
    let mid = [0.5 * (p[0] + r[0]), 0.5 * (p[1] + r[1])];
    let (w0, wm, w1) = (
        weight(map, metric, eps_w, p, d)?,
        weight(map, metric, eps_w, mid, d)?,
        weight(map, metric, eps_w, r, d)?,
    );
    Some(len * (w0 + 4.0 * wm + w1) / 6.0)
}

/// ∫ w ds along the polyline `points` (rad), each segment split into pieces no longer than a
/// quarter of the smaller grid spacing (composite Simpson's rule), with the metric `metric` and
/// the absolute added weight `epsilon_weight` (ε λ̂). Fails if a point leaves the map.
pub fn path_cost(
    map: &CouplingMap,
    points: &[[f64; 2]],
    metric: Metric,
    epsilon_weight: f64,
) -> Result<f64, CouplingError> {
    let h = map.spec().spacing();
    let piece = 0.25 * h[0].min(h[1]);
    let mut total = 0.0;
    for (k, seg) in points.windows(2).enumerate() {
        let (p, r) = (seg[0], seg[1]);
        if !(p.iter().chain(&r).all(|v| v.is_finite())) {
            return Err(CouplingError::NonFinite("path point"));
        }
        let len = (r[0] - p[0]).hypot(r[1] - p[1]);
        let n = ((len / piece).ceil() as usize).max(1);
        for s in 0..n {
            let lerp = |t: f64| [p[0] + (r[0] - p[0]) * t, p[1] + (r[1] - p[1]) * t];
            let (a, b) = (lerp(s as f64 / n as f64), lerp((s + 1) as f64 / n as f64));
            total += segment_cost(map, metric, epsilon_weight, a, b).ok_or(
                CouplingError::OutsideMap {
                    what: if k == 0 && s == 0 {
                        "path start"
                    } else {
                        "path point"
                    },
                    point: if map.contains(a) { b } else { a },
                },
            )?;
        }
    }
    Ok(total)
}

/// Arc length of a polyline, rad.
pub fn arc_length(points: &[[f64; 2]]) -> f64 {
    points
        .windows(2)
        .map(|s| (s[1][0] - s[0][0]).hypot(s[1][1] - s[0][1]))
        .sum()
}

/// The polyline resampled at uniform arc-length spacing close to `h` (ends kept exactly).
fn resample(points: &[[f64; 2]], h: f64) -> Vec<[f64; 2]> {
    let total = arc_length(points);
    let n = ((total / h).ceil() as usize).max(1);
    let mut out = Vec::with_capacity(n + 1);
    out.push(points[0]);
    let mut seg = 0;
    let mut seg_start = 0.0;
    for k in 1..n {
        let target = total * k as f64 / n as f64;
        loop {
            let (p, r) = (points[seg], points[seg + 1]);
            let len = (r[0] - p[0]).hypot(r[1] - p[1]);
            if seg_start + len >= target || seg + 2 == points.len() {
                let t = if len > 0.0 {
                    ((target - seg_start) / len).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                out.push([p[0] + (r[0] - p[0]) * t, p[1] + (r[1] - p[1]) * t]);
                break;
            }
            seg_start += len;
            seg += 1;
        }
    }
    out.push(points[points.len() - 1]);
    out
}

/// Moving average of half-width `k` points, the window shrinking symmetrically near the ends
/// so that the end points stay where they are; two passes (a triangular kernel, which rounds a
/// corner without the kink a box average leaves at the window's edges).
fn smooth(points: &[[f64; 2]], k: usize) -> Vec<[f64; 2]> {
    let mut cur = points.to_vec();
    let n = cur.len();
    for _ in 0..2 {
        let prev = cur.clone();
        for (i, out) in cur.iter_mut().enumerate() {
            let w = k.min(i).min(n - 1 - i);
            let mut acc = [0.0; 2];
            for p in &prev[i - w..=i + w] {
                acc[0] += p[0];
                acc[1] += p[1];
            }
            let c = (2 * w + 1) as f64;
            *out = [acc[0] / c, acc[1] / c];
        }
    }
    cur
}

/// The path of least ∫ w ds from `start` to `goal` (joint angles (q_i, q_j), rad, both inside
/// the map). See the module documentation for the metric, the search and the smoothing.
pub fn plan(
    map: &CouplingMap,
    start: [f64; 2],
    goal: [f64; 2],
    options: &PlanOptions,
) -> Result<PlannedPath, CouplingError> {
    if !(options.epsilon.is_finite() && options.epsilon >= 0.0) {
        return Err(CouplingError::Invalid(format!(
            "the planner's ε must be a finite number ≥ 0, got {}",
            options.epsilon
        )));
    }
    if !(options.smoothing.is_finite() && options.smoothing >= 0.0) {
        return Err(CouplingError::Invalid(format!(
            "the planner's smoothing must be a finite arc length ≥ 0 rad, got {}",
            options.smoothing
        )));
    }
    for (what, p) in [("start", start), ("goal", goal)] {
        if !p.iter().all(|v| v.is_finite()) {
            return Err(CouplingError::NonFinite(if what == "start" {
                "start"
            } else {
                "goal"
            }));
        }
        if !map.contains(p) {
            return Err(CouplingError::OutsideMap { what, point: p });
        }
    }
    let eps_w = options.epsilon * map.max_lambda();
    if eps_w <= 0.0 && map.max_lambda() <= 0.0 {
        return Err(CouplingError::Invalid(
            "the map is zero everywhere and ε = 0: every path costs nothing, so there is no path to choose".into(),
        ));
    }
    let metric = options.metric;
    let straight_cost = path_cost(map, &[start, goal], metric, eps_w)?;
    let joints = map.joints();
    if start == goal {
        return Ok(PlannedPath {
            joints,
            points: vec![start, goal],
            grid_points: vec![start, goal],
            graph_cost: 0.0,
            cost: 0.0,
            straight_cost,
            epsilon_weight: eps_w,
            metric,
        });
    }

    let [ni, nj] = map.grid();
    let h = map.spec().spacing();
    let nearest = |q: [f64; 2]| -> [usize; 2] {
        [0, 1].map(|k| {
            let x = ((q[k] - map.spec().ranges[k].0) / h[k]).round();
            (x.max(0.0) as usize).min(map.grid()[k] - 1)
        })
    };
    let (s_node, g_node) = (nearest(start), nearest(goal));
    let s_idx = map.index(s_node[0], s_node[1]);
    let g_idx = map.index(g_node[0], g_node[1]);
    let s_coord = map.coord(s_node[0], s_node[1]);
    let g_coord = map.coord(g_node[0], g_node[1]);

    let moves: Vec<(i64, i64)> = match options.connectivity {
        Connectivity::Eight => MOVES_8.to_vec(),
        Connectivity::Sixteen => MOVES_8.iter().chain(&MOVES_KNIGHT).copied().collect(),
    };
    let mut dist = vec![f64::INFINITY; ni * nj];
    let mut prev = vec![usize::MAX; ni * nj];
    let mut heap = BinaryHeap::new();
    let link = path_cost(map, &[start, s_coord], metric, eps_w)?;
    dist[s_idx] = link;
    heap.push(Entry {
        cost: link,
        node: s_idx,
    });
    while let Some(Entry { cost, node }) = heap.pop() {
        if cost > dist[node] {
            continue;
        }
        if node == g_idx {
            break;
        }
        let (a, b) = ((node % ni) as i64, (node / ni) as i64);
        let p = map.coord(a as usize, b as usize);
        for &(da, db) in &moves {
            let (na, nb) = (a + da, b + db);
            if na < 0 || nb < 0 || na >= ni as i64 || nb >= nj as i64 {
                continue;
            }
            let next = map.index(na as usize, nb as usize);
            let r = map.coord(na as usize, nb as usize);
            let Some(c) = segment_cost(map, metric, eps_w, p, r) else {
                continue;
            };
            let nc = cost + c;
            if nc < dist[next] {
                dist[next] = nc;
                prev[next] = node;
                heap.push(Entry {
                    cost: nc,
                    node: next,
                });
            }
        }
    }
    if !dist[g_idx].is_finite() {
        return Err(CouplingError::Invalid(
            "the planner found no path to the goal".into(),
        ));
    }
    let mut nodes = vec![g_idx];
    while let Some(&last) = nodes.last() {
        if last == s_idx {
            break;
        }
        nodes.push(prev[last]);
    }
    nodes.reverse();
    let mut grid_points = vec![start];
    for &n in &nodes {
        let c = map.coord(n % ni, n / ni);
        if grid_points.last() != Some(&c) {
            grid_points.push(c);
        }
    }
    if grid_points.last() != Some(&goal) {
        grid_points.push(goal);
    }
    let graph_cost = dist[g_idx] + path_cost(map, &[g_coord, goal], metric, eps_w)?;

    let spacing = 0.5 * h[0].min(h[1]);
    let dense = resample(&grid_points, spacing);
    let k = (options.smoothing / spacing).round() as usize;
    let points = if k == 0 {
        dense
    } else {
        resample(&smooth(&dense, k), spacing)
    };
    let cost = path_cost(map, &points, metric, eps_w)?;
    Ok(PlannedPath {
        joints,
        points,
        grid_points,
        graph_cost,
        cost,
        straight_cost,
        epsilon_weight: eps_w,
        metric,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Resampling keeps the ends and the length of a polyline (to round-off) and spaces points
    /// uniformly; smoothing pins the ends and leaves a straight line straight.
    #[test]
    fn resample_and_smooth_preserve_ends_and_lines() {
        let pts = [[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]];
        let r = resample(&pts, 0.1);
        assert_eq!(r[0], pts[0]);
        assert_eq!(*r.last().unwrap(), pts[2]);
        assert!((arc_length(&r) - 3.0).abs() < 1e-12);
        assert_eq!(r.len(), 31);
        for s in r.windows(2) {
            assert!(((s[1][0] - s[0][0]).hypot(s[1][1] - s[0][1]) - 0.1).abs() < 1e-12);
        }
        let line: Vec<[f64; 2]> = (0..=20)
            .map(|i| [i as f64 * 0.1, 0.5 - i as f64 * 0.05])
            .collect();
        let sm = smooth(&line, 4);
        for (a, b) in sm.iter().zip(&line) {
            assert!((a[0] - b[0]).abs() < 1e-14 && (a[1] - b[1]).abs() < 1e-14);
        }
        let sc = smooth(&r, 3);
        assert_eq!(sc[0], pts[0]);
        assert_eq!(*sc.last().unwrap(), pts[2]);
    }
}
