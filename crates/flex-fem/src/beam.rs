//! A uniform Euler–Bernoulli beam clamped at x = 0, discretised by equal cubic Hermite elements.
//!
//! The generalized coordinates q hold (w, θ) — deflection (m) and slope (rad) — of nodes
//! 1..=elements, root to tip: node k sits at x = k·le and owns entries 2(k−1) and 2(k−1)+1.
//! The clamped root node 0 has no coordinates.

use nalgebra::{DMatrix, DVector, Matrix4};

use crate::element;
use crate::error::FemError;
use crate::hermite;

/// A uniform beam clamped at its root.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Beam {
    /// Length L (m).
    pub length: f64,
    /// Flexural rigidity EI (N·m²).
    pub ei: f64,
    /// Mass per unit length ρA (kg/m).
    pub mass_per_length: f64,
    /// Number of equal elements (≥ 1).
    pub elements: usize,
}

/// Where an axial position falls in the mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Location {
    /// Index of the element holding the position, 0 at the root.
    pub element: usize,
    /// Local coordinate ξ ∈ [0, 1] within that element (dimensionless).
    pub xi: f64,
    /// Global coordinate index of each of the element's four local dofs (w_a, θ_a, w_b, θ_b);
    /// `None` for the clamped root dofs, whose value is zero.
    pub dofs: [Option<usize>; 4],
}

fn positive(name: &'static str, value: f64) -> Result<(), FemError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(FemError::InvalidParameter {
            name,
            value,
            requirement: "must be finite and positive",
        })
    }
}

impl Beam {
    /// A validated beam: `length` (m), `ei` (N·m²) and `mass_per_length` (kg/m) finite and
    /// positive, `elements` ≥ 1.
    pub fn new(
        length: f64,
        ei: f64,
        mass_per_length: f64,
        elements: usize,
    ) -> Result<Self, FemError> {
        let beam = Beam {
            length,
            ei,
            mass_per_length,
            elements,
        };
        beam.validate()?;
        Ok(beam)
    }

    /// Checks the invariants that [`Beam::new`] enforces; the fields are public, so every
    /// fallible method re-checks them.
    pub fn validate(&self) -> Result<(), FemError> {
        positive("length", self.length)?;
        positive("ei", self.ei)?;
        positive("mass_per_length", self.mass_per_length)?;
        if self.elements == 0 {
            return Err(FemError::NoElements);
        }
        Ok(())
    }

    /// Number of generalized coordinates, 2·elements.
    pub fn dofs(&self) -> usize {
        2 * self.elements
    }

    /// Length of one element le = L / elements (m).
    pub fn element_length(&self) -> f64 {
        self.length / self.elements as f64
    }

    /// Global indices of the four local dofs of element `e` (`None` for the clamped root).
    fn element_dofs(e: usize) -> [Option<usize>; 4] {
        let left = e.checked_sub(1).map(|k| 2 * k);
        [left, left.map(|i| i + 1), Some(2 * e), Some(2 * e + 1)]
    }

    /// Adds the element matrix `ke` of every element into a dofs×dofs matrix, dropping the
    /// rows and columns of the clamped root.
    fn assemble(&self, ke: &Matrix4<f64>) -> DMatrix<f64> {
        let n = self.dofs();
        let mut global = DMatrix::zeros(n, n);
        for e in 0..self.elements {
            let map = Self::element_dofs(e);
            for (a, ga) in map.iter().enumerate() {
                let Some(ga) = *ga else { continue };
                for (b, gb) in map.iter().enumerate() {
                    let Some(gb) = *gb else { continue };
                    global[(ga, gb)] += ke[(a, b)];
                }
            }
        }
        global
    }

    /// Assembled consistent mass matrix (dofs×dofs; kg, kg·m, kg·m²) with the root dofs removed.
    /// Meaningful only for a beam that passes [`Beam::validate`].
    pub fn mass_matrix(&self) -> DMatrix<f64> {
        self.assemble(&element::mass_matrix(
            self.mass_per_length,
            self.element_length(),
        ))
    }

    /// Assembled stiffness matrix (dofs×dofs; N/m, N, N·m) with the root dofs removed.
    /// Meaningful only for a beam that passes [`Beam::validate`].
    pub fn stiffness_matrix(&self) -> DMatrix<f64> {
        self.assemble(&element::stiffness_matrix(self.ei, self.element_length()))
    }

    /// Indices in q of the tip deflection (m) and tip slope (rad).
    pub fn tip_dofs(&self) -> Result<(usize, usize), FemError> {
        if self.elements == 0 {
            return Err(FemError::NoElements);
        }
        let w = 2 * (self.elements - 1);
        Ok((w, w + 1))
    }

    /// Finds the element and local coordinate of position `x` (m, 0 ≤ x ≤ L). A node between
    /// two elements is reported as the end (ξ = 1) of the element on its root side, except the
    /// root itself; deflection and slope are continuous there, curvature generally is not.
    pub fn locate(&self, x: f64) -> Result<Location, FemError> {
        self.validate()?;
        // The negated form also rejects NaN.
        if !(x >= 0.0 && x <= self.length) {
            return Err(FemError::PositionOutOfRange {
                x,
                length: self.length,
            });
        }
        let s = x / self.element_length();
        // ceil(s) − 1 puts an interior node at the end of its root-side element; the clamp
        // handles x = 0 and any rounding of x / le past the last element.
        let element = (s.ceil() as usize).saturating_sub(1).min(self.elements - 1);
        let xi = (s - element as f64).clamp(0.0, 1.0);
        Ok(Location {
            element,
            xi,
            dofs: Self::element_dofs(element),
        })
    }

    fn check_q(&self, q: &DVector<f64>) -> Result<(), FemError> {
        if q.len() != self.dofs() {
            return Err(FemError::WrongDofCount {
                expected: self.dofs(),
                found: q.len(),
            });
        }
        Ok(())
    }

    /// Σ basis(ξ, le)_a · q[dof_a] at position `x`, with zero for the clamped dofs.
    fn interpolate(
        &self,
        x: f64,
        q: &DVector<f64>,
        basis: fn(f64, f64) -> [f64; 4],
    ) -> Result<f64, FemError> {
        self.check_q(q)?;
        let loc = self.locate(x)?;
        let n = basis(loc.xi, self.element_length());
        Ok(loc
            .dofs
            .iter()
            .zip(n)
            .filter_map(|(d, na)| d.map(|i| na * q[i]))
            .sum())
    }

    /// Transverse deflection w(x) (m) at position `x` (m) for coordinates `q`.
    pub fn deflection(&self, x: f64, q: &DVector<f64>) -> Result<f64, FemError> {
        self.interpolate(x, q, hermite::shape)
    }

    /// Slope w'(x) (rad) at position `x` (m) for coordinates `q`.
    pub fn slope(&self, x: f64, q: &DVector<f64>) -> Result<f64, FemError> {
        self.interpolate(x, q, hermite::shape_dx)
    }

    /// Curvature w''(x) (1/m) at position `x` (m) for coordinates `q`. Piecewise linear in x and
    /// discontinuous at interior nodes; see [`Beam::locate`] for which side a node takes.
    pub fn curvature(&self, x: f64, q: &DVector<f64>) -> Result<f64, FemError> {
        self.interpolate(x, q, hermite::shape_dxx)
    }

    /// Bending moment EI·w''(x) (N·m) at position `x` (m) for coordinates `q`.
    pub fn bending_moment(&self, x: f64, q: &DVector<f64>) -> Result<f64, FemError> {
        Ok(self.ei * self.curvature(x, q)?)
    }

    /// Elastic strain energy ½ qᵀ K q (J) for coordinates `q`.
    pub fn strain_energy(&self, q: &DVector<f64>) -> Result<f64, FemError> {
        self.validate()?;
        self.check_q(q)?;
        Ok(0.5 * q.dot(&(self.stiffness_matrix() * q)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hermite::GAUSS4;
    use approx::assert_relative_eq;

    fn beam(elements: usize) -> Beam {
        Beam::new(0.9, 4.2, 0.35, elements).unwrap()
    }

    /// Deterministic pseudo-random numbers in [−1, 1) (64-bit LCG), so failures reproduce.
    fn random_vector(n: usize, seed: u64) -> DVector<f64> {
        let mut s = seed;
        DVector::from_fn(n, |_, _| {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        })
    }

    /// Solves K q = f for a load vector with `force` (N) on the tip deflection and `moment`
    /// (N·m) on the tip slope.
    fn tip_load_response(b: &Beam, force: f64, moment: f64) -> DVector<f64> {
        let (w, t) = b.tip_dofs().unwrap();
        let mut f = DVector::zeros(b.dofs());
        f[w] = force;
        f[t] = moment;
        b.stiffness_matrix().cholesky().unwrap().solve(&f)
    }

    #[test]
    fn locate_maps_positions_to_elements_and_dofs() {
        let b = beam(3);
        let root = b.locate(0.0).unwrap();
        assert_eq!((root.element, root.xi), (0, 0.0));
        assert_eq!(root.dofs, [None, None, Some(0), Some(1)]);
        let tip = b.locate(b.length).unwrap();
        assert_eq!(tip.element, 2);
        assert_relative_eq!(tip.xi, 1.0);
        assert_eq!(tip.dofs, [Some(2), Some(3), Some(4), Some(5)]);
        assert_eq!(b.tip_dofs().unwrap(), (4, 5));
        let mid = b.locate(0.45).unwrap();
        assert_eq!(mid.element, 1);
        assert_relative_eq!(mid.xi, 0.5, epsilon = 1e-14);
        // Interior node x = le: end of element 0.
        let node = b.locate(b.element_length()).unwrap();
        assert_eq!(node.element, 0);
        assert_relative_eq!(node.xi, 1.0, epsilon = 1e-14);
    }

    #[test]
    fn nodal_values_are_read_back() {
        let b = beam(4);
        let q = random_vector(b.dofs(), 7);
        for k in 1..=b.elements {
            let x = k as f64 * b.element_length();
            // Shape functions are exactly 0/1 at ξ ∈ {0, 1}; ξ itself is within rounding of it.
            assert_relative_eq!(
                b.deflection(x, &q).unwrap(),
                q[2 * (k - 1)],
                epsilon = 1e-14
            );
            assert_relative_eq!(b.slope(x, &q).unwrap(), q[2 * k - 1], epsilon = 1e-14);
        }
        assert_eq!(b.deflection(0.0, &q).unwrap(), 0.0);
        assert_eq!(b.slope(0.0, &q).unwrap(), 0.0);
    }

    #[test]
    fn slope_and_curvature_are_derivatives_of_deflection() {
        let b = beam(3);
        let q = random_vector(b.dofs(), 11);
        // Points away from nodes, where w is a single cubic.
        for &x in &[0.07, 0.41, 0.52, 0.88] {
            let w = |x| b.deflection(x, &q).unwrap();
            // On a cubic the central first difference errs by exactly h²w'''/6 with
            // |w'''| ≲ 24|q|/le³ ≈ 1e3 here: 2e-10 at h = 1e-6, with rounding |w|·1e-16/h ≈ 1e-10.
            let h = 1e-6;
            let fd_slope = (w(x + h) - w(x - h)) / (2.0 * h);
            // The second difference of a cubic has no truncation error; rounding is
            // ≈ 4|w|·1e-16/h² ≈ 1e-6 at h = 1e-5.
            let h2 = 1e-5;
            let fd_curv = (w(x + h2) - 2.0 * w(x) + w(x - h2)) / (h2 * h2);
            assert_relative_eq!(b.slope(x, &q).unwrap(), fd_slope, epsilon = 1e-8);
            assert_relative_eq!(b.curvature(x, &q).unwrap(), fd_curv, epsilon = 1e-4);
        }
    }

    #[test]
    fn tip_force_is_exact_with_one_element() {
        let p = 3.0; // N
        for elements in [1, 3] {
            let b = beam(elements);
            let (l, ei) = (b.length, b.ei);
            let q = tip_load_response(&b, p, 0.0);
            let (w, t) = b.tip_dofs().unwrap();
            // The exact solution is cubic, so it lies in the element space: only rounding of
            // a small Cholesky solve remains.
            assert_relative_eq!(q[w], p * l.powi(3) / (3.0 * ei), max_relative = 1e-12);
            assert_relative_eq!(q[t], p * l * l / (2.0 * ei), max_relative = 1e-12);
            for i in 0..=20 {
                let x = l * i as f64 / 20.0;
                let m = b.bending_moment(x, &q).unwrap();
                assert!((m - p * (l - x)).abs() < 1e-10, "M({x}) = {m}");
                let exact_w = p * x * x * (3.0 * l - x) / (6.0 * ei);
                assert_relative_eq!(b.deflection(x, &q).unwrap(), exact_w, epsilon = 1e-12);
            }
        }
    }

    #[test]
    fn tip_moment_gives_constant_curvature() {
        let m0 = 1.7; // N·m
        let b = beam(2);
        let (l, ei) = (b.length, b.ei);
        let q = tip_load_response(&b, 0.0, m0);
        let (w, t) = b.tip_dofs().unwrap();
        assert_relative_eq!(q[w], m0 * l * l / (2.0 * ei), max_relative = 1e-12);
        assert_relative_eq!(q[t], m0 * l / ei, max_relative = 1e-12);
        for i in 0..=20 {
            let x = l * i as f64 / 20.0;
            // Rounding only: the exact w = M₀x²/(2EI) is representable.
            assert_relative_eq!(b.curvature(x, &q).unwrap(), m0 / ei, max_relative = 1e-10);
        }
    }

    #[test]
    fn strain_energy_equals_integral_of_curvature_squared() {
        for (elements, seed) in [(1, 1), (5, 2), (8, 3)] {
            let b = beam(elements);
            let q = random_vector(b.dofs(), seed);
            let le = b.element_length();
            // w''² is quadratic on each element, so 4-point Gauss is exact; the curvature is
            // evaluated by interpolation, a path independent of the assembled K.
            let mut integral = 0.0;
            for e in 0..elements {
                for &(xi, wt) in &GAUSS4 {
                    let x = (e as f64 + xi) * le;
                    integral += wt * le * b.ei * b.curvature(x, &q).unwrap().powi(2);
                }
            }
            assert_relative_eq!(
                b.strain_energy(&q).unwrap(),
                0.5 * integral,
                max_relative = 1e-12
            );
        }
    }

    #[test]
    fn mass_matrix_gives_kinetic_energy_integral() {
        let b = beam(6);
        let v = random_vector(b.dofs(), 5);
        let le = b.element_length();
        // Degree-6 integrand per element: 4-point Gauss exact up to rounding.
        let mut integral = 0.0;
        for e in 0..b.elements {
            for &(xi, wt) in &GAUSS4 {
                let x = (e as f64 + xi) * le;
                integral += wt * le * b.mass_per_length * b.deflection(x, &v).unwrap().powi(2);
            }
        }
        let m = b.mass_matrix();
        assert_relative_eq!(v.dot(&(&m * &v)), integral, max_relative = 1e-12);
        assert_eq!(m, m.transpose());
    }

    #[test]
    fn rejects_bad_arguments() {
        let b = beam(2);
        let q = DVector::zeros(b.dofs());
        for x in [-1e-9, b.length * (1.0 + 1e-12), f64::NAN] {
            assert!(matches!(
                b.deflection(x, &q),
                Err(FemError::PositionOutOfRange { .. })
            ));
        }
        let short = DVector::zeros(3);
        assert_eq!(
            b.slope(0.1, &short),
            Err(FemError::WrongDofCount {
                expected: 4,
                found: 3
            })
        );
        assert!(b.strain_energy(&short).is_err());
        assert!(matches!(
            Beam::new(-1.0, 1.0, 1.0, 1),
            Err(FemError::InvalidParameter { name: "length", .. })
        ));
        assert!(matches!(
            Beam::new(1.0, f64::INFINITY, 1.0, 1),
            Err(FemError::InvalidParameter { name: "ei", .. })
        ));
        assert_eq!(Beam::new(1.0, 1.0, 1.0, 0), Err(FemError::NoElements));
        let no_elements = Beam { elements: 0, ..b };
        assert_eq!(no_elements.tip_dofs(), Err(FemError::NoElements));
        assert_eq!(
            no_elements.curvature(0.0, &DVector::zeros(0)),
            Err(FemError::NoElements)
        );
    }
}
