//! Natural frequencies and mode shapes with the joints locked (thesis §4.2.2–4.2.3).

use crate::dynamics::{check_len, mass_and_bias, DynamicsError};
use crate::model::Model;
use crate::workspace::Workspace;
use nalgebra::DMatrix;
use num_dual::Dual64;

/// Small free vibration of the elastic coordinates about (q_r, q_e = 0) with the joints locked.
#[derive(Debug, Clone)]
pub struct Modes {
    /// Natural frequencies, Hz, ascending.
    pub frequencies_hz: Vec<f64>,
    /// Mode shapes as columns over the elastic coordinates, M_ee-orthonormal.
    pub shapes: DMatrix<f64>,
    /// Modal damping ratio of each mode from the structural damping D, φᵀDφ/(2ω)
    /// (dimensionless): exact when D is diagonal in these modes (a single damped link alone,
    /// without gravity), the first-order value otherwise; zeros for an undamped model.
    pub damping_ratios: Vec<f64>,
}

/// Whether the modes include gravity's linearised stiffness.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GravityStiffness {
    /// K + ∂h_e/∂q_e at rest: the small-oscillation frequencies of the full nonlinear model
    /// (a payload above a hinge softens it, as on the testbed).
    Include,
    /// K alone: the structural frequencies.
    Exclude,
}

impl Model {
    /// Natural frequencies and mode shapes at joint angles `q_r` (rad) with the joints locked,
    /// from M_ee φ ω² = K_eff φ. With gravity on and [`GravityStiffness::Include`], K_eff adds
    /// the exact (dual-number) derivative of the gravity terms of h_e with respect to q_e at
    /// rest. Fails if the linearised system is not positive definite (e.g. a payload heavy
    /// enough to buckle the arm).
    pub fn natural_modes(
        &self,
        ws: &mut Workspace,
        q_r: &[f64],
        gravity: GravityStiffness,
    ) -> Result<Modes, DynamicsError> {
        check_len("joint angles", q_r.len(), self.n_rigid())?;
        if q_r.iter().any(|v| !v.is_finite()) {
            return Err(DynamicsError::NonFinite("joint angles"));
        }
        let (m, s) = (self.n_rigid(), self.n_elastic());
        let n = m + s;
        let mut k_eff = self.stiffness().clone();
        let zero = Dual64::from(0.0);
        let mut q = vec![zero; n];
        let qd = vec![zero; n];
        for i in 0..m {
            q[i] = Dual64::from(q_r[i]);
        }
        if gravity == GravityStiffness::Include && self.gravity.norm() > 0.0 {
            for b in 0..s {
                q[m + b].eps = 1.0;
                ws.ad.set_coords(&q, &qd);
                mass_and_bias(self, &mut ws.ad);
                for a in 0..s {
                    k_eff[(a, b)] += ws.ad.h[m + a].eps;
                }
                q[m + b].eps = 0.0;
            }
        }
        let qf: Vec<f64> = q.iter().map(|v| v.re).collect();
        let zf = vec![0.0; n];
        ws.f.set_coords(&qf, &zf);
        mass_and_bias(self, &mut ws.f);
        let mee = ws.f.mass.view((m, m), (s, s)).clone_owned();
        let (w2, shapes) = flex_fem::cantilever::generalized_eigen(&k_eff, &mee)
            .map_err(|_| DynamicsError::NotPositiveDefinite)?;
        if w2.iter().any(|v| v.is_nan()) {
            return Err(DynamicsError::NonFinite("natural frequencies"));
        }
        // M_ee is positive definite (the Cholesky above): a non-positive ω² is the stiffness's.
        if let Some(&lowest) = w2.first().filter(|&&v| v <= 0.0) {
            return Err(DynamicsError::StiffnessNotPositiveDefinite {
                lowest,
                with_gravity: gravity == GravityStiffness::Include && self.gravity.norm() > 0.0,
            });
        }
        let d = self.damping();
        let damping_ratios = w2
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let phi = shapes.column(i);
                (phi.transpose() * d * phi)[(0, 0)] / (2.0 * v.sqrt())
            })
            .collect();
        Ok(Modes {
            frequencies_hz: w2
                .iter()
                .map(|v| v.sqrt() / (2.0 * std::f64::consts::PI))
                .collect(),
            shapes,
            damping_ratios,
        })
    }
}

/// A mode shape at one point of one beam.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeSample {
    /// Index of the beam in [`Model::beams`].
    pub beam: usize,
    /// Position along the beam from its root, m.
    pub x: f64,
    /// Displacement of the beam's axis along its bending direction relative to its link's joint
    /// frame, linearised: the beam's deflection plus the virtual hinge's rotation times the
    /// lever arm x (zero without a hinge). Normalised with the mode's largest |displacement| over
    /// all beams = 1 (that sample positive), so dimensionless.
    pub displacement: f64,
    /// The beam's own deflection w(x) alone, with the same normalisation.
    pub deflection: f64,
}

impl Model {
    /// Mode `mode` of `modes` (from [`Model::natural_modes`] of this model) sampled at
    /// `points` ≥ 2 equally spaced positions along every beam, root to tip.
    pub fn mode_shape(
        &self,
        modes: &Modes,
        mode: usize,
        points: usize,
    ) -> Result<Vec<ShapeSample>, DynamicsError> {
        let (m, s) = (self.n_rigid(), self.n_elastic());
        check_len("mode shape rows", modes.shapes.nrows(), s)?;
        if mode >= modes.shapes.ncols() {
            return Err(DynamicsError::Index {
                what: "mode",
                index: mode,
                len: modes.shapes.ncols(),
            });
        }
        if points < 2 {
            return Err(DynamicsError::Dimension {
                what: "samples per beam",
                got: points,
                expected: 2,
            });
        }
        let phi = modes.shapes.column(mode);
        let mut q = vec![0.0; m + s];
        for a in 0..s {
            q[m + a] = phi[a];
        }
        let mut out = Vec::with_capacity(points * self.beams.len());
        for (bi, b) in self.beams.iter().enumerate() {
            // (hinge axis × beam direction)·bending: how far along the bending direction a unit
            // hinge rotation moves the point at unit distance (1 for the default hinge axis).
            let lever = match (&self.desc().joints[b.link].link, b.hinge_coord) {
                (crate::desc::LinkDesc::Flexible(f), Some(h)) => {
                    let a = f.hinge.as_ref().map_or(b.dir.cross(&b.bend), |h| {
                        nalgebra::Vector3::new(h.axis[0], h.axis[1], h.axis[2])
                    });
                    q[h] * a.cross(&b.dir).dot(&b.bend)
                }
                _ => 0.0,
            };
            let qb = &q[b.first_coord..b.first_coord + b.n_coords()];
            for k in 0..points {
                let x = if k + 1 == points {
                    b.fem.length
                } else {
                    b.fem.length * k as f64 / (points - 1) as f64
                };
                let w = b.deflection(x, qb)?;
                out.push(ShapeSample {
                    beam: bi,
                    x,
                    displacement: w + lever * x,
                    deflection: w,
                });
            }
        }
        let big = out.iter().fold(0.0_f64, |a, p| {
            if p.displacement.abs() > a.abs() {
                p.displacement
            } else {
                a
            }
        });
        if big != 0.0 {
            for p in &mut out {
                p.displacement /= big;
                p.deflection /= big;
            }
        }
        Ok(out)
    }
}
