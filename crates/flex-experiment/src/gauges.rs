//! The beam's elastic coordinates and strain energy estimated from two strain gauges (thesis
//! §4.3.4, eq. 4.2–4.5).
//!
//! The deflection is taken as a cubic y(x) clamped at the root, y(0) = y'(0) = 0, so the
//! curvature is linear: EI y''(x_k) = M_k at the two gauge positions fixes it. Evaluating the
//! cubic gives every node's deflection and slope of the planning beam; for gauges at L/3 and 2L/3
//! the tip values reduce to eq. 4.3 (y(L) = L² M₁/2EI) and eq. 4.4 (y'(L) = L (M₁ + M₂)/2EI).
//! The strain energy is then ½ q̃ᵀ K q̃ with the planning beam's stiffness (eq. 4.5). A planning
//! beam that keeps modal coordinates gets the modal amplitudes nearest to the nodal estimate in
//! kinetic energy, η = (ΦᵀMΦ)⁻¹ΦᵀM q̃, and the strain energy ½ ηᵀ(ΦᵀKΦ)η of those.

use crate::error::{input, Result};
use flex_fem::beam::Beam;
use flex_multibody::BeamInfo;
use nalgebra::{DMatrix, DVector};

/// The estimator for one beam of the planning model and its two gauges.
#[derive(Debug, Clone)]
pub struct GaugeEstimator {
    beam: Beam,
    x1: f64,
    x2: f64,
    /// Stiffness of the planning beam's coordinates (nodal, or modal).
    stiffness: DMatrix<f64>,
    /// Node positions (m) of the beam's nodal coordinates, root excluded.
    nodes: Vec<f64>,
    /// Nodal coordinates → the planning beam's modal ones, for a reduced beam.
    to_coords: Option<DMatrix<f64>>,
}

impl GaugeEstimator {
    /// The estimator of `desc`'s last flexible link (the one the thesis's gauges are on), with
    /// gauges at the fractions `at` of its length (each in (0, 1], distinct; thesis: 1/3 and
    /// 2/3).
    pub fn on_last_beam(desc: &flex_multibody::desc::ChainDesc, at: [f64; 2]) -> Result<Self> {
        if at.iter().any(|g| !(g.is_finite() && *g > 0.0 && *g <= 1.0)) {
            return Err(input(format!(
                "gauges: need two positions along the beam as fractions in (0, 1], got {at:?}"
            )));
        }
        let model = flex_multibody::Model::new(desc.clone());
        let beam = model
            .beams()
            .last()
            .ok_or_else(|| input("the model has no flexible link"))?
            .fem;
        GaugeEstimator::new(beam, at[0] * beam.length, at[1] * beam.length)
    }

    /// The estimator for `beam` (the planning model's, whose coordinates are estimated) with
    /// gauges at `x1` and `x2` (m from the clamped root; distinct, within (0, L]).
    pub fn new(beam: Beam, x1: f64, x2: f64) -> Result<Self> {
        beam.validate()
            .map_err(|e| input(format!("gauge estimator: {e}")))?;
        let l = beam.length;
        let inside = |x: f64| x.is_finite() && x > 0.0 && x <= l;
        if !inside(x1) || !inside(x2) {
            return Err(input(format!(
                "gauge positions must lie within (0, {l}] m, got {x1} m and {x2} m"
            )));
        }
        if (x2 - x1).abs() < 1e-6 * l {
            return Err(input(format!(
                "the two gauges must be at different positions, got {x1} m and {x2} m"
            )));
        }
        let le = beam.element_length();
        let nodes = (1..=beam.elements).map(|k| k as f64 * le).collect();
        Ok(GaugeEstimator {
            stiffness: beam.stiffness_matrix(),
            beam,
            x1,
            x2,
            nodes,
            to_coords: None,
        })
    }

    /// The estimator for a planning model's beam, in that beam's coordinates (modal ones for a
    /// beam that keeps `modes`), with gauges at `x1` and `x2` (m from its root).
    pub fn for_beam(info: &BeamInfo, x1: f64, x2: f64) -> Result<Self> {
        let mut est = Self::new(info.fem, x1, x2)?;
        if let (Some(phi), Some(p)) = (info.modal_basis(), info.nodal_to_coords()) {
            let k = phi.transpose() * &est.stiffness * phi;
            est.stiffness = (&k + k.transpose()) * 0.5;
            est.to_coords = Some(p.clone());
        }
        Ok(est)
    }

    /// Number of the planning beam's coordinates the estimate fills (2·elements, or its modes).
    pub fn n_coords(&self) -> usize {
        self.to_coords
            .as_ref()
            .map_or(2 * self.nodes.len(), |p| p.nrows())
    }

    /// The thesis's gauges at L/3 and 2L/3 of `beam`.
    pub fn thirds(beam: Beam) -> Result<Self> {
        let l = beam.length;
        Self::new(beam, l / 3.0, 2.0 * l / 3.0)
    }

    /// The planning beam.
    pub fn beam(&self) -> &Beam {
        &self.beam
    }

    /// Gauge positions (m from the root).
    pub fn positions(&self) -> (f64, f64) {
        (self.x1, self.x2)
    }

    /// Curvature y''(x) = a + b x of the estimated cubic: (a in 1/m, b in 1/m²) from the
    /// moments `m1`, `m2` (N·m) at the two gauges.
    pub fn curvature_line(&self, m1: f64, m2: f64) -> (f64, f64) {
        let ei = self.beam.ei;
        let b = (m2 - m1) / (ei * (self.x2 - self.x1));
        let a = m1 / ei - b * self.x1;
        (a, b)
    }

    /// Deflection y(x) (m) and slope y'(x) (rad) of the estimated cubic at `x` (m).
    pub fn deflection_and_slope(&self, x: f64, m1: f64, m2: f64) -> (f64, f64) {
        let (a, b) = self.curvature_line(m1, m2);
        (
            a * x * x / 2.0 + b * x * x * x / 6.0,
            a * x + b * x * x / 2.0,
        )
    }

    /// Tip deflection y(L) (m) and slope y'(L) (rad): eq. 4.3–4.4 for gauges at the thirds.
    pub fn tip(&self, m1: f64, m2: f64) -> (f64, f64) {
        self.deflection_and_slope(self.beam.length, m1, m2)
    }

    /// The estimated cubic's nodal values (deflection m, slope rad at each node, root to tip),
    /// into `out` (length 2·elements).
    fn nodal(&self, m1: f64, m2: f64, out: &mut [f64]) {
        for (k, &x) in self.nodes.iter().enumerate() {
            let (w, th) = self.deflection_and_slope(x, m1, m2);
            out[2 * k] = w;
            out[2 * k + 1] = th;
        }
    }

    /// The planning beam's coordinates of the estimated cubic, into `out` (length
    /// [`GaugeEstimator::n_coords`]): its nodal values (deflection m, slope rad at each node,
    /// root to tip), or for a modal beam the modal amplitudes nearest to them (m).
    pub fn coordinates(&self, m1: f64, m2: f64, out: &mut [f64]) {
        match &self.to_coords {
            None => self.nodal(m1, m2, out),
            Some(p) => {
                let mut q = DVector::zeros(2 * self.nodes.len());
                self.nodal(m1, m2, q.as_mut_slice());
                out.copy_from_slice((p * q).as_slice());
            }
        }
    }

    /// Estimated strain energy ½ qᵀ K q (J) of the planning beam's coordinates, eq. 4.5.
    pub fn strain_energy(&self, m1: f64, m2: f64) -> f64 {
        let mut q = DVector::zeros(self.n_coords());
        self.coordinates(m1, m2, q.as_mut_slice());
        0.5 * q.dot(&(&self.stiffness * &q))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn testbed_beam(elements: usize) -> Beam {
        // The testbed's aluminium link: EI = 69e9·0.0508·0.00635³/12, ρA = 2700·0.0508·0.00635.
        let ei = 69e9 * 0.0508 * 0.00635_f64.powi(3) / 12.0;
        Beam::new(0.5, ei, 2700.0 * 0.0508 * 0.00635, elements).unwrap()
    }

    /// A static cubic deflection y = c₂x² + c₃x³ has the linear moment EI(2c₂ + 6c₃x): the
    /// estimator must return its node values exactly (to round-off, 1e-12 relative) for a
    /// planning beam of any number of elements, and eq. 4.3–4.4 at the thirds.
    #[test]
    fn exact_for_static_cubic() {
        let (c2, c3) = (0.031, -0.017);
        for elements in [1, 2, 5] {
            let beam = testbed_beam(elements);
            let (l, ei) = (beam.length, beam.ei);
            let est = GaugeEstimator::thirds(beam).unwrap();
            let moment = |x: f64| ei * (2.0 * c2 + 6.0 * c3 * x);
            let (m1, m2) = (moment(l / 3.0), moment(2.0 * l / 3.0));
            let mut q = vec![0.0; 2 * elements];
            est.coordinates(m1, m2, &mut q);
            for k in 1..=elements {
                let x = k as f64 * l / elements as f64;
                assert_relative_eq!(
                    q[2 * k - 2],
                    c2 * x * x + c3 * x.powi(3),
                    max_relative = 1e-12
                );
                assert_relative_eq!(
                    q[2 * k - 1],
                    2.0 * c2 * x + 3.0 * c3 * x * x,
                    max_relative = 1e-12
                );
            }
            let (y, th) = est.tip(m1, m2);
            assert_relative_eq!(y, l * l * m1 / (2.0 * ei), max_relative = 1e-12);
            assert_relative_eq!(th, l * (m1 + m2) / (2.0 * ei), max_relative = 1e-12);
            // The cubic's strain energy ½∫EI y''² dx, in closed form.
            let exact = 0.5
                * ei
                * (4.0 * c2 * c2 * l + 12.0 * c2 * c3 * l * l + 12.0 * c3 * c3 * l.powi(3));
            assert_relative_eq!(est.strain_energy(m1, m2), exact, max_relative = 1e-10);
        }
    }

    /// On a one-element beam every deflection is such a cubic, so the estimator inverts the
    /// beam's own bending moments for arbitrary coordinates and gauge positions.
    #[test]
    fn inverts_single_element_moments() {
        let beam = testbed_beam(1);
        let q = DVector::from_vec(vec![0.012, -0.03]);
        let (x1, x2) = (0.11, 0.42);
        let m1 = beam.bending_moment(x1, &q).unwrap();
        let m2 = beam.bending_moment(x2, &q).unwrap();
        let est = GaugeEstimator::new(beam, x1, x2).unwrap();
        let mut got = [0.0; 2];
        est.coordinates(m1, m2, &mut got);
        assert_relative_eq!(got[0], q[0], max_relative = 1e-12);
        assert_relative_eq!(got[1], q[1], max_relative = 1e-12);
        assert_relative_eq!(
            est.strain_energy(m1, m2),
            beam.strain_energy(&q).unwrap(),
            max_relative = 1e-12
        );
    }

    /// A modal planning beam's estimate: with every mode kept it is the nodal estimate in other
    /// coordinates (Φ η = q̃, the same strain energy); with 2 of 8 elements' 16 modes it is the
    /// nearest modal state, whose strain energy and tip deflection are close.
    #[test]
    fn modal_planning_beams_get_modal_coordinates() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/testbed.toml");
        let mut desc = flex_multibody::file::load_model(&path).unwrap();
        let (m1, m2) = (2.5, 1.1);
        let mut energies = Vec::new();
        for modes in [None, Some(16), Some(2)] {
            if let flex_multibody::desc::LinkDesc::Flexible(f) = &mut desc.joints[1].link {
                f.elements = 8;
                f.modes = modes;
            }
            let model = flex_multibody::Model::new(desc.clone());
            let info = &model.beams()[0];
            let l = info.fem.length;
            let est = GaugeEstimator::for_beam(info, l / 3.0, 2.0 * l / 3.0).unwrap();
            let mut q = vec![0.0; est.n_coords()];
            est.coordinates(m1, m2, &mut q);
            assert_eq!(q.len(), info.n_coords());
            let (tip, _) = est.tip(m1, m2);
            let rel = info.deflection(l, &q).unwrap() / tip - 1.0;
            // All modes: a change of basis, exact to rounding; two modes: within 1 %.
            let bound = if modes == Some(2) { 1e-2 } else { 1e-10 };
            assert!(rel.abs() < bound, "{modes:?}: tip {rel:e}");
            energies.push(est.strain_energy(m1, m2));
        }
        assert_relative_eq!(energies[1], energies[0], max_relative = 1e-10);
        eprintln!("strain energies (nodal, 16 modes, 2 modes): {energies:?}");
        // Measured 4.7e-4 apart.
        assert!(
            (energies[2] / energies[0] - 1.0).abs() < 1e-2,
            "{energies:?}"
        );
    }

    #[test]
    fn rejects_bad_positions() {
        let beam = testbed_beam(1);
        assert!(GaugeEstimator::new(beam, 0.2, 0.2).is_err());
        assert!(GaugeEstimator::new(beam, 0.0, 0.3).is_err());
        assert!(GaugeEstimator::new(beam, 0.2, 0.6).is_err());
    }
}
