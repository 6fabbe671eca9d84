//! The generalised coupling matrix Q̃ = M_re M_ee⁻¹ K⁻¹ M_ee⁻¹ M_reᵀ (thesis eq. 3.34).
//!
//! With X = M_ee⁻¹ M_reᵀ (a Cholesky solve) and K = L_K L_Kᵀ, Q̃ = Xᵀ K⁻¹ X = Zᵀ Z with
//! Z = L_K⁻¹ X (a triangular solve). Forming Zᵀ Z rather than multiplying inverses keeps the
//! computed Q̃ exactly symmetric and positive semi-definite, and no inverse is ever formed.
//!
//! M is evaluated at q_e = 0 and q̇ = 0: the map describes motions starting from rest about the
//! undeformed configuration (thesis §3.3, assumption 1).

use crate::error::CouplingError;
use flex_multibody::{Model, Workspace};
use nalgebra::{Cholesky, DMatrix};

/// Evaluates Q̃ for one model. Holds the Cholesky factor of K, computed once; cheap to share
/// between threads (each thread brings its own [`Scratch`]).
#[derive(Debug, Clone)]
pub struct CouplingEvaluator<'m> {
    model: &'m Model,
    /// Lower Cholesky factor L_K of the stiffness, K = L_K L_Kᵀ.
    l_k: DMatrix<f64>,
}

/// Per-thread scratch for [`CouplingEvaluator`]: the dynamics workspace and buffers, so that an
/// evaluation of a restricted Q̃ over two joints allocates nothing.
#[derive(Debug, Clone)]
pub struct Scratch {
    ws: Workspace,
    q: Vec<f64>,
    qd: Vec<f64>,
    mee: DMatrix<f64>,
    x: DMatrix<f64>,
}

impl<'m> CouplingEvaluator<'m> {
    /// Factorises the model's stiffness K. Fails if the model has no elastic coordinates or K is
    /// not positive definite.
    pub fn new(model: &'m Model) -> Result<Self, CouplingError> {
        let s = model.n_elastic();
        if s == 0 {
            return Err(CouplingError::NoElasticCoordinates);
        }
        let k = model.stiffness().clone();
        if !k.iter().all(|v| v.is_finite()) {
            return Err(CouplingError::NonFinite("stiffness K"));
        }
        let chol = Cholesky::new(k).ok_or(CouplingError::NotPositiveDefinite("the stiffness K"))?;
        Ok(Self {
            model,
            l_k: chol.l(),
        })
    }

    /// The model evaluated.
    pub fn model(&self) -> &'m Model {
        self.model
    }

    /// Fresh scratch for one thread.
    pub fn scratch(&self) -> Scratch {
        let (m, s) = (self.model.n_rigid(), self.model.n_elastic());
        Scratch {
            ws: self.model.workspace(),
            q: vec![0.0; m + s],
            qd: vec![0.0; m + s],
            mee: DMatrix::zeros(s, s),
            x: DMatrix::zeros(s, 2),
        }
    }

    /// Z = L_K⁻¹ M_ee⁻¹ M_reᵀ[:, joints] into `sc.x` (s × joints.len()), from M at (q_r, q_e = 0).
    fn z_columns(
        &self,
        sc: &mut Scratch,
        q_r: &[f64],
        joints: &[usize],
    ) -> Result<(), CouplingError> {
        let (m, s) = (self.model.n_rigid(), self.model.n_elastic());
        if q_r.len() != m {
            return Err(CouplingError::Dimension {
                what: "joint angles q_r",
                got: q_r.len(),
                expected: m,
            });
        }
        if !q_r.iter().all(|v| v.is_finite()) {
            return Err(CouplingError::NonFinite("joint angles q_r"));
        }
        for &j in joints {
            if j >= m {
                return Err(CouplingError::JointIndex {
                    index: j,
                    joints: m,
                });
            }
        }
        sc.q[..m].copy_from_slice(q_r);
        sc.q[m..].fill(0.0);
        sc.qd.fill(0.0);
        let (mass, _) = self.model.mass_and_nonlinear(&mut sc.ws, &sc.q, &sc.qd)?;
        if sc.mee.shape() != (s, s) {
            sc.mee = DMatrix::zeros(s, s);
        }
        if sc.x.shape() != (s, joints.len()) {
            sc.x = DMatrix::zeros(s, joints.len());
        }
        for a in 0..s {
            for b in 0..s {
                sc.mee[(a, b)] = mass[(m + a, m + b)];
            }
            for (c, &j) in joints.iter().enumerate() {
                sc.x[(a, c)] = mass[(m + a, j)];
            }
        }
        // Move the buffer into the factorisation and back so that nothing is allocated.
        let taken = std::mem::replace(&mut sc.mee, DMatrix::zeros(0, 0));
        let chol = Cholesky::new(taken).ok_or(CouplingError::NotPositiveDefinite(
            "the elastic mass matrix M_ee",
        ))?;
        chol.solve_mut(&mut sc.x);
        sc.mee = chol.unpack_dirty();
        if !self.l_k.solve_lower_triangular_mut(&mut sc.x) {
            return Err(CouplingError::NotPositiveDefinite("the stiffness K"));
        }
        Ok(())
    }

    /// Q̃ restricted to the rows and columns of `joints` (0-based, in the order given): a
    /// k × k symmetric positive semi-definite matrix, k = joints.len(). Joint angles `q_r` (rad)
    /// for every joint of the model.
    pub fn restricted(
        &self,
        sc: &mut Scratch,
        q_r: &[f64],
        joints: &[usize],
    ) -> Result<DMatrix<f64>, CouplingError> {
        self.z_columns(sc, q_r, joints)?;
        Ok(sc.x.tr_mul(&sc.x))
    }

    /// The full m × m Q̃ at joint angles `q_r` (rad).
    pub fn full(&self, sc: &mut Scratch, q_r: &[f64]) -> Result<DMatrix<f64>, CouplingError> {
        let all: Vec<usize> = (0..self.model.n_rigid()).collect();
        self.restricted(sc, q_r, &all)
    }

    /// Q̃ restricted to two joints, as its entries (Q̃_ii, Q̃_ij, Q̃_jj): the map's inner loop,
    /// allocation-free.
    pub fn pair(
        &self,
        sc: &mut Scratch,
        q_r: &[f64],
        joints: [usize; 2],
    ) -> Result<[f64; 3], CouplingError> {
        self.z_columns(sc, q_r, &joints)?;
        let (zi, zj) = (sc.x.column(0), sc.x.column(1));
        Ok([zi.dot(&zi), zi.dot(&zj), zj.dot(&zj)])
    }
}

/// The full m × m coupling matrix Q̃ (eq. 3.34) at joint angles `q_r` (rad), using `ws` for the
/// mass matrix. Factorises K on every call; use [`CouplingEvaluator`] for many evaluations.
pub fn coupling_matrix(
    model: &Model,
    ws: &mut Workspace,
    q_r: &[f64],
) -> Result<DMatrix<f64>, CouplingError> {
    let all: Vec<usize> = (0..model.n_rigid()).collect();
    restricted_coupling_matrix(model, ws, q_r, &all)
}

/// Q̃ (eq. 3.34) restricted to the rows and columns of `joints` (0-based). This is what a map of
/// two joints shows when the model has more: the other joints are held (locked) at their angles
/// in `q_r`, so only motions of the chosen joints are measured, by the corresponding 2 × 2 block of
/// the full Q̃.
pub fn restricted_coupling_matrix(
    model: &Model,
    ws: &mut Workspace,
    q_r: &[f64],
    joints: &[usize],
) -> Result<DMatrix<f64>, CouplingError> {
    let ev = CouplingEvaluator::new(model)?;
    let mut sc = ev.scratch();
    // Reuse the caller's workspace: swap it in for the evaluation.
    std::mem::swap(&mut sc.ws, ws);
    let r = ev.restricted(&mut sc, q_r, joints);
    std::mem::swap(&mut sc.ws, ws);
    r
}
