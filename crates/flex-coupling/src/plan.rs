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
//! λ̂ is the map's largest λ_max and ε = [`PlanOptions::epsilon`] (default 0.001): without it a
//! region or direction of zero coupling would make every path through it free, so the optimum
//! would not be unique and could wander; with it, paths through such regions are as short as
//! possible.
//!
//! Dijkstra's algorithm runs on the grid with 8 or 16 neighbours per node (16 adds the (1, 2)
//! "knight" moves, so that straight lines in 16 directions rather than 8 are exact); an edge's
//! cost is Simpson's rule on w over the straight segment, with Q̃ interpolated bilinearly at its
//! midpoint. The grid path is then resampled at half the grid spacing, split at its corners
//! (turns sharper than [`PlanOptions::corner_angle`]), and each piece smoothed by a moving
//! average with its ends pinned, so that the [`crate::PathTrajectory`] through it has bounded
//! curvature between corners — where it can stop, as the thesis's optimal REMSPATIAL path does.

use crate::error::CouplingError;
use crate::map::{CouplingMap, MapSpec};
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
    /// Half-width of the moving average that smooths the grid path between corners, as
    /// joint-space arc length, rad (0: no smoothing). It removes the grid's staircase; corners
    /// are kept sharp.
    pub smoothing: f64,
    /// A corner of the path is where its direction turns by more than this angle (rad) within
    /// [`PlanOptions::corner_window`] on each side; the path is smoothed
    /// piece by piece between corners and [`PlannedPath::corners`] lists them, so that a speed
    /// profile can stop there ([`crate::trajectory::Speed::RestAtCorners`]). π or more: no corners.
    pub corner_angle: f64,
    /// Arc length (rad) on each side of a point over which its turn is measured; at least two
    /// grid cells are used. It should exceed the radius of the path's rounded turns: the
    /// shortest path's turns are rounded by ε (on REMSPATIAL with ε = 0.01 the turn onto
    /// q2 = 90° spans about 10°), not by the grid.
    pub corner_window: f64,
}

impl Default for PlanOptions {
    fn default() -> Self {
        Self {
            metric: Metric::LambdaMax,
            epsilon: 1e-3,
            connectivity: Connectivity::Sixteen,
            smoothing: 0.1,
            corner_angle: std::f64::consts::FRAC_PI_4,
            corner_window: 0.3,
        }
    }
}

/// A planned path in the plane of the map's two joints.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedPath {
    /// The two joints (0-based) of the map the path was planned on: point k is (q_i, q_j).
    pub joints: [usize; 2],
    /// The smoothed path, rad, at (nearly) uniform arc-length spacing; first point the start,
    /// last the goal.
    pub points: Vec<[f64; 2]>,
    /// Indices into `points` of the path's interior corners (increasing): where the direction
    /// turns by more than [`PlanOptions::corner_angle`].
    pub corners: Vec<usize>,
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

/// Corners of a uniformly spaced polyline: indices where the chords over `w` points before and
/// after turn by more than `angle` (rad), taking the largest turns first and keeping corners
/// more than 2w points apart (one turn spans the window on both sides of its apex).
fn find_corners(points: &[[f64; 2]], w: usize, angle: f64) -> Vec<usize> {
    let n = points.len();
    if n < 2 * w + 1 {
        return Vec::new();
    }
    let turn = |i: usize| {
        let (p, q, r) = (points[i - w], points[i], points[i + w]);
        let (a, b) = ([q[0] - p[0], q[1] - p[1]], [r[0] - q[0], r[1] - q[1]]);
        (a[0] * b[1] - a[1] * b[0])
            .atan2(a[0] * b[0] + a[1] * b[1])
            .abs()
    };
    let mut candidates: Vec<(usize, f64)> = (w..n - w)
        .map(|i| (i, turn(i)))
        .filter(|&(_, t)| t > angle)
        .collect();
    candidates.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let mut chosen: Vec<usize> = Vec::new();
    for (i, _) in candidates {
        if chosen.iter().all(|&c| c.abs_diff(i) > 2 * w) {
            chosen.push(i);
        }
    }
    chosen.sort_unstable();
    chosen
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

/// The search lattice: the map's grid spacing, adjusted per axis (by less than half a cell
/// over the start–goal distance) so that the start and the goal are both nodes, and shifted to
/// pass through the start. On an axis where start and goal differ by a multiple of the grid
/// spacing and the start is a grid line (e.g. REMSPATIAL on 101 points over ±180°) the lattice is
/// the map's grid; elsewhere the weights at its nodes are interpolated bilinearly. Without this a
/// start or goal off the grid would be joined to its nearest node by a short move in whatever
/// direction that node lies — often the most coupled one.
struct Lattice {
    /// Nodes per axis.
    n: [usize; 2],
    /// Spacing per axis, rad.
    h: [f64; 2],
    /// Value of node 0 per axis, rad.
    origin: [f64; 2],
    /// The map's range per axis (nodes are clamped into it against round-off).
    ranges: [(f64, f64); 2],
    /// Lattice indices of the start and the goal.
    start: [usize; 2],
    goal: [usize; 2],
    /// The exact start and goal (returned for their nodes instead of a rounded value).
    ends: [[f64; 2]; 2],
}

impl Lattice {
    fn new(map: &CouplingMap, start: [f64; 2], goal: [f64; 2]) -> Self {
        let grid_h = map.spec().spacing();
        let ranges = map.spec().ranges;
        let mut n = [0; 2];
        let mut h = [0.0; 2];
        let mut origin = [0.0; 2];
        let mut s_idx = [0; 2];
        let mut g_idx = [0; 2];
        for k in 0..2 {
            let d = goal[k] - start[k];
            // A move of less than half a cell along an axis takes no lattice step along it (the
            // goal node's exact coordinates still end the path): shrinking the spacing to the
            // move instead would make a lattice of (range / move)² nodes, gigabytes for a
            // move of a thousandth of a degree.
            let steps = (d.abs() / grid_h[k]).round();
            h[k] = if steps == 0.0 {
                grid_h[k]
            } else {
                d.abs() / steps
            };
            // Nodes below and above the start that stay inside the range (1e-9 of a cell of
            // slack so that a start or goal on the range's edge is a node).
            let below = ((start[k] - ranges[k].0) / h[k] + 1e-9).floor() as usize;
            let above = ((ranges[k].1 - start[k]) / h[k] + 1e-9).floor() as usize;
            n[k] = below + above + 1;
            origin[k] = start[k] - below as f64 * h[k];
            s_idx[k] = below;
            g_idx[k] = if steps == 0.0 {
                below
            } else if d > 0.0 {
                below + steps as usize
            } else {
                below - steps as usize
            };
        }
        Self {
            n,
            h,
            origin,
            ranges,
            start: s_idx,
            goal: g_idx,
            ends: [start, goal],
        }
    }

    fn index(&self, ab: [usize; 2]) -> usize {
        ab[0] + ab[1] * self.n[0]
    }

    fn coord(&self, a: usize, b: usize) -> [f64; 2] {
        if [a, b] == self.start {
            return self.ends[0];
        }
        if [a, b] == self.goal {
            return self.ends[1];
        }
        let v = |k: usize, i: usize| {
            (self.origin[k] + i as f64 * self.h[k]).clamp(self.ranges[k].0, self.ranges[k].1)
        };
        [v(0, a), v(1, b)]
    }
}

/// Checks, before the (costly) map of `spec` is computed, that a path can be planned on it
/// from the joint angles `start` to `goal` (rad, every joint; `locked[j]`: joint j may not
/// move): neither mapped joint is locked and both ends lie in the map's ranges. Returns the
/// ends in the map's plane, the `start` and `goal` of [`plan`].
pub fn check_ends(
    spec: &MapSpec,
    locked: &[bool],
    start: &[f64],
    goal: &[f64],
) -> Result<([f64; 2], [f64; 2]), CouplingError> {
    for q in [start, goal] {
        if q.len() != spec.base.len() {
            return Err(CouplingError::Dimension {
                what: "start or goal joint angles",
                got: q.len(),
                expected: spec.base.len(),
            });
        }
    }
    if let Some(&j) = spec.joints.iter().find(|&&j| locked.get(j) == Some(&true)) {
        return Err(CouplingError::LockedJoint(j));
    }
    let ends = (spec.plane_point(start), spec.plane_point(goal));
    for (what, p) in [("start", ends.0), ("goal", ends.1)] {
        if !spec.contains(p) {
            return Err(CouplingError::OutsideMap { what, point: p });
        }
    }
    Ok(ends)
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
    if !(options.corner_angle.is_finite() && options.corner_angle > 0.0) {
        return Err(CouplingError::Invalid(format!(
            "the planner's corner angle must be a finite angle > 0 rad, got {}",
            options.corner_angle
        )));
    }
    if !(options.corner_window.is_finite() && options.corner_window >= 0.0) {
        return Err(CouplingError::Invalid(format!(
            "the planner's corner window must be a finite arc length ≥ 0 rad, got {}",
            options.corner_window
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
            corners: Vec::new(),
            grid_points: vec![start, goal],
            graph_cost: 0.0,
            cost: 0.0,
            straight_cost,
            epsilon_weight: eps_w,
            metric,
        });
    }

    let lattice = Lattice::new(map, start, goal);
    let [ni, nj] = lattice.n;
    let h = lattice.h;
    let s_idx = lattice.index(lattice.start);
    let g_idx = lattice.index(lattice.goal);
    if s_idx == g_idx {
        // Start and goal within half a grid cell of each other: nothing to search.
        return Ok(PlannedPath {
            joints,
            points: vec![start, goal],
            corners: Vec::new(),
            grid_points: vec![start, goal],
            graph_cost: straight_cost,
            cost: straight_cost,
            straight_cost,
            epsilon_weight: eps_w,
            metric,
        });
    }

    let moves: Vec<(i64, i64)> = match options.connectivity {
        Connectivity::Eight => MOVES_8.to_vec(),
        Connectivity::Sixteen => MOVES_8.iter().chain(&MOVES_KNIGHT).copied().collect(),
    };
    let mut dist = vec![f64::INFINITY; ni * nj];
    let mut prev = vec![usize::MAX; ni * nj];
    let mut heap = BinaryHeap::new();
    dist[s_idx] = 0.0;
    heap.push(Entry {
        cost: 0.0,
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
        let p = lattice.coord(a as usize, b as usize);
        for &(da, db) in &moves {
            let (na, nb) = (a + da, b + db);
            if na < 0 || nb < 0 || na >= ni as i64 || nb >= nj as i64 {
                continue;
            }
            let next = na as usize + nb as usize * ni;
            let r = lattice.coord(na as usize, nb as usize);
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
    let grid_points: Vec<[f64; 2]> = nodes
        .iter()
        .map(|&n| lattice.coord(n % ni, n / ni))
        .collect();
    let graph_cost = dist[g_idx];

    let spacing = 0.5 * h[0].min(h[1]);
    let dense = resample(&grid_points, spacing);
    let k = (options.smoothing / spacing).round() as usize;
    let window = ((options.corner_window.max(2.0 * h[0].max(h[1]))) / spacing).round() as usize;
    let cuts = find_corners(&dense, window.max(1), options.corner_angle);
    let mut points = vec![dense[0]];
    let mut corners = Vec::new();
    let mut from = 0;
    for &to in cuts.iter().chain(std::iter::once(&(dense.len() - 1))) {
        let piece = &dense[from..=to];
        let piece = if k == 0 || piece.len() < 3 {
            piece.to_vec()
        } else {
            resample(&smooth(piece, k), spacing)
        };
        points.extend_from_slice(&piece[1..]);
        corners.push(points.len() - 1);
        from = to;
    }
    corners.pop();
    let cost = path_cost(map, &points, metric, eps_w)?;
    Ok(PlannedPath {
        joints,
        points,
        corners,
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

    /// A planning request is refused over a locked joint, with an end outside the ranges or
    /// with angles for the wrong number of joints; otherwise its ends are the mapped joints'.
    #[test]
    fn check_ends_refuses_locked_joints_and_ends_outside() {
        let spec = MapSpec {
            joints: [2, 0],
            ranges: [(-1.0, 1.0), (0.0, 2.0)],
            grid: [3, 3],
            base: vec![0.0; 3],
        };
        let (start, goal) = ([0.5, 9.0, -0.5], [1.5, 9.0, 1.0]);
        let ends = check_ends(&spec, &[false, true, false], &start, &goal).unwrap();
        assert_eq!(ends, ([-0.5, 0.5], [1.0, 1.5]));
        let e = check_ends(&spec, &[true, false, false], &start, &goal);
        assert_eq!(e, Err(CouplingError::LockedJoint(0)));
        let e = check_ends(&spec, &[false; 3], &start, &[2.5, 0.0, 0.0]);
        assert_eq!(
            e,
            Err(CouplingError::OutsideMap {
                what: "goal",
                point: [0.0, 2.5]
            })
        );
        assert!(check_ends(&spec, &[false; 3], &start[..2], &goal).is_err());
    }

    /// An L-shaped polyline has one corner, at its apex (index 10 of the resampled 0.1-spaced
    /// points); a straight line and a staircase of alternating (2, 1) and (1, 1) grid moves
    /// (turns of 18°) have none at the 45° threshold.
    #[test]
    fn corners_are_sharp_turns_only() {
        let l = resample(&[[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]], 0.1);
        assert_eq!(find_corners(&l, 3, std::f64::consts::FRAC_PI_4), vec![10]);
        let line = resample(&[[0.0, 0.0], [3.0, 1.0]], 0.1);
        assert!(find_corners(&line, 3, std::f64::consts::FRAC_PI_4).is_empty());
        let mut stairs = vec![[0.0, 0.0]];
        for k in 0..10 {
            let last = stairs[stairs.len() - 1];
            let step = if k % 2 == 0 { [0.2, 0.1] } else { [0.1, 0.1] };
            stairs.push([last[0] + step[0], last[1] + step[1]]);
        }
        let stairs = resample(&stairs, 0.025);
        assert!(find_corners(&stairs, 4, std::f64::consts::FRAC_PI_4).is_empty());
    }
}
