//! The Coupling Map: Q̃ restricted to two joints over a grid of their angles, with the other
//! joints held at given angles (thesis §3.3, figs. 3.5, 3.14, 3.24, 4.8).

use crate::eigen::sym2_eigen;
use crate::error::CouplingError;
use crate::matrix::CouplingEvaluator;
use flex_multibody::Model;
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Relative gap λ_max − λ_min (to the map's largest λ_max) below which a point's least-coupling
/// direction is undefined: the two eigenvalues agree to round-off, e.g. where Q̃ vanishes.
pub const DEGENERATE_GAP: f64 = 1e-9;

/// What to map: two joints, their ranges, the grid, and the angles of every other joint.
#[derive(Debug, Clone, PartialEq)]
pub struct MapSpec {
    /// The two mapped joints, 0-based chain indices (i, j), distinct.
    pub joints: [usize; 2],
    /// (min, max) angle of joint i and of joint j, rad, min < max.
    pub ranges: [(f64, f64); 2],
    /// Grid points along joint i and along joint j (≥ 2 each), ends included.
    pub grid: [usize; 2],
    /// Angles of all m joints, rad: the unmapped joints are held here; the entries of the two
    /// mapped joints are ignored.
    pub base: Vec<f64>,
}

impl MapSpec {
    /// Checks the spec against a model with `m` joints.
    pub fn validate(&self, m: usize) -> Result<(), CouplingError> {
        for &j in &self.joints {
            if j >= m {
                return Err(CouplingError::JointIndex {
                    index: j,
                    joints: m,
                });
            }
        }
        if self.joints[0] == self.joints[1] {
            return Err(CouplingError::SameJoint(self.joints[0]));
        }
        self.validate_axes()?;
        if self.base.len() != m {
            return Err(CouplingError::Dimension {
                what: "base joint angles",
                got: self.base.len(),
                expected: m,
            });
        }
        if !self.base.iter().all(|v| v.is_finite()) {
            return Err(CouplingError::NonFinite("base joint angles"));
        }
        Ok(())
    }

    /// Checks the ranges (finite, min < max) and the grid (≥ 2 points per axis).
    fn validate_axes(&self) -> Result<(), CouplingError> {
        for (k, &(min, max)) in self.ranges.iter().enumerate() {
            if !(min.is_finite() && max.is_finite() && min < max) {
                return Err(CouplingError::Range {
                    joint: self.joints[k],
                    min,
                    max,
                });
            }
        }
        for &n in &self.grid {
            if n < 2 {
                return Err(CouplingError::Grid(n));
            }
        }
        Ok(())
    }

    /// The point (q_i, q_j) of the map's plane of the angles `q` of all joints (rad).
    pub fn plane_point(&self, q: &[f64]) -> [f64; 2] {
        self.joints.map(|j| q[j])
    }

    /// Whether (q_i, q_j) (rad) lies in the ranges.
    pub fn contains(&self, q: [f64; 2]) -> bool {
        (0..2).all(|k| q[k] >= self.ranges[k].0 && q[k] <= self.ranges[k].1)
    }

    /// Grid spacing along joint i and joint j, rad.
    pub fn spacing(&self) -> [f64; 2] {
        [0, 1].map(|k| (self.ranges[k].1 - self.ranges[k].0) / (self.grid[k] - 1) as f64)
    }

    /// Angle (rad) of grid line `a` of axis `k` (0: joint i, 1: joint j).
    pub fn axis_value(&self, k: usize, a: usize) -> f64 {
        let (min, max) = self.ranges[k];
        let n = self.grid[k] - 1;
        // Interpolating between both ends makes the last grid line exactly `max`.
        if a == n {
            max
        } else {
            min + (max - min) * (a as f64 / n as f64)
        }
    }
}

/// A computed Coupling Map. Point (a, b) is joint i at grid line a and joint j at grid line b;
/// arrays are stored with a fastest (index b·nᵢ + a).
#[derive(Debug, Clone, PartialEq)]
pub struct CouplingMap {
    spec: MapSpec,
    matrices: Vec<[f64; 3]>,
    lambda_max: Vec<f64>,
    lambda_min: Vec<f64>,
    directions: Vec<[f64; 2]>,
    max_lambda: f64,
}

impl CouplingMap {
    /// Evaluates Q̃ restricted to the two joints at every grid point, in parallel (one dynamics
    /// workspace per rayon worker).
    pub fn compute(model: &Model, spec: MapSpec) -> Result<Self, CouplingError> {
        Self::compute_watched(model, spec, &|_| true)
    }

    /// [`CouplingMap::compute`] under a caller's watch: called with the fraction of the grid
    /// done after every grid point (from the worker threads), it returns whether to go on;
    /// false stops the computation with [`CouplingError::Stopped`].
    pub fn compute_watched(
        model: &Model,
        spec: MapSpec,
        watch: &(dyn Fn(f64) -> bool + Sync),
    ) -> Result<Self, CouplingError> {
        spec.validate(model.n_rigid())?;
        let ev = CouplingEvaluator::new(model)?;
        let [ni, nj] = spec.grid;
        let total = ni * nj;
        let done = AtomicUsize::new(0);
        let matrices = (0..total)
            .into_par_iter()
            .map_init(
                || (ev.scratch(), spec.base.clone()),
                |(sc, q), idx| {
                    let finished = done.fetch_add(1, Ordering::Relaxed);
                    if !watch(finished as f64 / total as f64) {
                        return Err(CouplingError::Stopped);
                    }
                    let (a, b) = (idx % ni, idx / ni);
                    q[spec.joints[0]] = spec.axis_value(0, a);
                    q[spec.joints[1]] = spec.axis_value(1, b);
                    ev.pair(sc, q, spec.joints)
                },
            )
            .collect::<Result<Vec<_>, _>>()?;
        Self::from_matrices(spec, matrices)
    }

    /// A map from given restricted matrices (Q̃_ii, Q̃_ij, Q̃_jj), one per grid point in the
    /// map's order (a fastest): for synthetic maps and tests. Each must be symmetric positive
    /// semi-definite (checked to 1e-12 relative to the largest entry).
    pub fn from_matrices(spec: MapSpec, matrices: Vec<[f64; 3]>) -> Result<Self, CouplingError> {
        spec.validate_axes()?;
        let [ni, nj] = spec.grid;
        if matrices.len() != ni * nj {
            return Err(CouplingError::Dimension {
                what: "map matrices",
                got: matrices.len(),
                expected: ni * nj,
            });
        }
        if !matrices.iter().flatten().all(|v| v.is_finite()) {
            return Err(CouplingError::NonFinite("coupling matrix"));
        }
        let scale = matrices
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let tol = 1e-12 * scale;
        if matrices.iter().any(|&[a, b, c]| {
            a < -tol || c < -tol || a * c - b * b < -tol * scale.max(f64::MIN_POSITIVE)
        }) {
            return Err(CouplingError::Invalid(
                "a coupling matrix of the map is not positive semi-definite".into(),
            ));
        }
        let eig: Vec<_> = matrices
            .iter()
            .map(|&[a, b, c]| sym2_eigen(a, b, c))
            .collect();
        let max_lambda = eig.iter().fold(0.0f64, |m, e| m.max(e.max));
        Ok(Self {
            spec,
            lambda_max: eig.iter().map(|e| e.max).collect(),
            lambda_min: eig.iter().map(|e| e.min).collect(),
            directions: eig.iter().map(|e| e.least).collect(),
            matrices,
            max_lambda,
        })
    }

    /// What was mapped.
    pub fn spec(&self) -> &MapSpec {
        &self.spec
    }
    /// The two mapped joints (0-based).
    pub fn joints(&self) -> [usize; 2] {
        self.spec.joints
    }
    /// Grid points along joint i and joint j.
    pub fn grid(&self) -> [usize; 2] {
        self.spec.grid
    }
    /// Flat index of grid point (a, b).
    pub fn index(&self, a: usize, b: usize) -> usize {
        b * self.spec.grid[0] + a
    }
    /// Joint angles (q_i, q_j) of grid point (a, b), rad.
    pub fn coord(&self, a: usize, b: usize) -> [f64; 2] {
        [self.spec.axis_value(0, a), self.spec.axis_value(1, b)]
    }
    /// Restricted Q̃ entries (Q̃_ii, Q̃_ij, Q̃_jj) of every point, in map order.
    pub fn matrices(&self) -> &[[f64; 3]] {
        &self.matrices
    }
    /// Largest eigenvalue of every point, in map order.
    pub fn lambda_max(&self) -> &[f64] {
        &self.lambda_max
    }
    /// Least eigenvalue of every point, in map order.
    pub fn lambda_min(&self) -> &[f64] {
        &self.lambda_min
    }
    /// Least-coupling unit direction (dq_i, dq_j) of every point, in map order.
    pub fn directions(&self) -> &[[f64; 2]] {
        &self.directions
    }
    /// The largest λ_max over the map.
    pub fn max_lambda(&self) -> f64 {
        self.max_lambda
    }
    /// The grid point (q_i, q_j) (rad) of the largest λ_max (the first, in storage order, of
    /// equal ones).
    pub fn max_lambda_point(&self) -> [f64; 2] {
        let (imax, _) =
            self.lambda_max
                .iter()
                .enumerate()
                .fold((0, f64::NEG_INFINITY), |best, (i, &v)| {
                    if v > best.1 {
                        (i, v)
                    } else {
                        best
                    }
                });
        let ni = self.spec.grid[0];
        self.coord(imax % ni, imax / ni)
    }

    /// Whether the least-coupling direction at flat index `idx` is defined: its eigenvalues
    /// differ by more than [`DEGENERATE_GAP`] times the map's largest λ_max.
    pub fn direction_defined(&self, idx: usize) -> bool {
        self.lambda_max[idx] - self.lambda_min[idx] > DEGENERATE_GAP * self.max_lambda
    }

    /// Whether (q_i, q_j) (rad) lies in the map's ranges.
    pub fn contains(&self, q: [f64; 2]) -> bool {
        self.spec.contains(q)
    }

    /// Bilinear interpolation weights of (q_i, q_j): the cell's lower-left grid point and the
    /// fractions within the cell; None outside the map.
    fn cell(&self, q: [f64; 2]) -> Option<([usize; 2], [f64; 2])> {
        if !self.contains(q) {
            return None;
        }
        let h = self.spec.spacing();
        let mut lo = [0usize; 2];
        let mut frac = [0.0; 2];
        for k in 0..2 {
            let x = (q[k] - self.spec.ranges[k].0) / h[k];
            let cells = self.spec.grid[k] - 1;
            let a = (x.floor().max(0.0) as usize).min(cells - 1);
            lo[k] = a;
            frac[k] = (x - a as f64).clamp(0.0, 1.0);
        }
        Some((lo, frac))
    }

    /// Bilinear interpolation of the restricted Q̃ entries at (q_i, q_j) (rad); None outside.
    pub fn matrix_at(&self, q: [f64; 2]) -> Option<[f64; 3]> {
        let ([a, b], [fa, fb]) = self.cell(q)?;
        let w = [
            (1.0 - fa) * (1.0 - fb),
            fa * (1.0 - fb),
            (1.0 - fa) * fb,
            fa * fb,
        ];
        let idx = [
            self.index(a, b),
            self.index(a + 1, b),
            self.index(a, b + 1),
            self.index(a + 1, b + 1),
        ];
        let mut out = [0.0; 3];
        for (wk, &i) in w.iter().zip(&idx) {
            for (o, v) in out.iter_mut().zip(&self.matrices[i]) {
                *o += wk * v;
            }
        }
        Some(out)
    }

    /// Bilinear interpolation of λ_max at (q_i, q_j) (rad); None outside.
    pub fn lambda_max_at(&self, q: [f64; 2]) -> Option<f64> {
        let ([a, b], [fa, fb]) = self.cell(q)?;
        let l = &self.lambda_max;
        Some(
            (1.0 - fa) * (1.0 - fb) * l[self.index(a, b)]
                + fa * (1.0 - fb) * l[self.index(a + 1, b)]
                + (1.0 - fa) * fb * l[self.index(a, b + 1)]
                + fa * fb * l[self.index(a + 1, b + 1)],
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic 3 × 2 map whose largest λ_max sits at grid point (2, 0), then is tied at
    /// (1, 1): the point is the first of equal maxima in storage order.
    #[test]
    fn max_lambda_point_is_the_first_largest() {
        let spec = MapSpec {
            joints: [0, 1],
            ranges: [(0.0, 2.0), (-1.0, 1.0)],
            grid: [3, 2],
            base: vec![0.0, 0.0],
        };
        let diag = |v: f64| [v, 0.0, 0.0];
        let mut m = vec![
            diag(1.0),
            diag(2.0),
            diag(5.0),
            diag(1.0),
            diag(3.0),
            diag(0.0),
        ];
        let map = CouplingMap::from_matrices(spec.clone(), m.clone()).unwrap();
        assert_eq!(map.max_lambda_point(), [2.0, -1.0]);
        m[4] = diag(5.0);
        let map = CouplingMap::from_matrices(spec, m).unwrap();
        assert_eq!(map.max_lambda_point(), [2.0, -1.0]);
        assert_eq!(map.max_lambda(), 5.0);
    }
}
