//! The point-to-point problem of a task and its objective (thesis eq. 2.22–2.26, as
//! docs/benchmarks.md fixes it):
//!
//! J = ½ x_eᵀ P x_e + ½ ∫₀ᵀ (xᵀ Q x + uᵀ R u) dt, E = M L²/T²,
//! Q = diag(0, K_s, 0, 0)/(E T), R = γ T³ I, P = (β/E)·blockdiag(α E I, K, M(x_d)).
//!
//! With the task's `rest = "equilibrium"` (the default) the start state x(0) and the goal x_d
//! hold the static equilibria under gravity q_e*(q_start), q_e*(q_goal) instead of q_e = 0;
//! with `strain = "dynamic"` the strain integrand measures q_e − q_e*(q_r) at the current joint
//! angles.

use crate::task::{Rest, StrainMeasure, Task};
use flex_multibody::{DynamicsError, Model, Workspace};
use nalgebra::DMatrix;
use std::sync::Mutex;

/// The costs reported by the thesis's tables 4.5–4.8 (dimensionless).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Costs {
    /// ½ x_eᵀ P x_e.
    #[serde(rename = "final")]
    pub final_: f64,
    /// ½ ∫ xᵀ Q x dt: the scaled integral of the beams' strain energy.
    pub strain: f64,
    /// ½ ∫ uᵀ R u dt.
    pub inputs: f64,
    /// Their sum J.
    pub total: f64,
}

impl Costs {
    /// Costs from the three terms, with the total.
    pub fn new(final_: f64, strain: f64, inputs: f64) -> Self {
        Costs {
            final_,
            strain,
            inputs,
            total: final_ + strain + inputs,
        }
    }
}

/// A task made ready to evaluate: the model, the boundary states and the weights of J.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The task as read from its file.
    pub task: Task,
    /// The model the task names.
    pub model: Model,
    /// Indices of the joints that move (not locked), in chain order.
    pub moving: Vec<usize>,
    /// E = M L²/T², J.
    pub energy_scale: f64,
    /// Initial state x(0) = (q_start, 0, 0, 0).
    pub x0: Vec<f64>,
    /// Desired final state x_d = (q_goal, 0, 0, 0).
    pub xd: Vec<f64>,
    /// The final-state weight P (n × n).
    pub p: DMatrix<f64>,
    /// The non-zero block of Q: K_s/(E T) (s × s).
    pub q_strain: DMatrix<f64>,
    /// The input weight r of R = r·I: γ T³.
    pub r_weight: f64,
    /// Scratch of the quasi-static deflection for `strain = "dynamic"` (None otherwise).
    quasi_static: Option<QuasiStatic>,
}

/// A workspace for the equilibria of the dynamic strain measure, behind a lock so that the
/// objective's `&self` methods can use it (uncontended in the usual one problem per thread).
#[derive(Debug)]
struct QuasiStatic(Mutex<QuasiStaticScratch>);

#[derive(Debug, Clone)]
struct QuasiStaticScratch {
    ws: Workspace,
    qe: Vec<f64>,
    /// q_e − q_e*.
    dev: Vec<f64>,
    sensitivity: DMatrix<f64>,
}

impl Clone for QuasiStatic {
    fn clone(&self) -> Self {
        let inner = self.0.lock().unwrap_or_else(|e| e.into_inner()).clone();
        QuasiStatic(Mutex::new(inner))
    }
}

impl Problem {
    /// Builds the model and the weights of a task; fails if `rest = "equilibrium"` and the
    /// arm has no static equilibrium at its start or goal.
    pub fn new(task: Task) -> Result<Self, DynamicsError> {
        let model = Model::new(task.model.clone());
        let (m, s) = (model.n_rigid(), model.n_elastic());
        let n = model.n_state();
        let t = task.duration;
        let e = task.model.total_mass() * task.model.total_length().powi(2) / (t * t);
        let mut x0 = vec![0.0; n];
        let mut xd = vec![0.0; n];
        x0[..m].copy_from_slice(&task.start);
        xd[..m].copy_from_slice(&task.goal);
        let mut ws = model.workspace();
        if task.rest == Rest::Equilibrium {
            model.static_equilibrium(&mut ws, &task.start, &mut x0[m..m + s])?;
            model.static_equilibrium(&mut ws, &task.goal, &mut xd[m..m + s])?;
        }
        let zeros = vec![0.0; m + s];
        let (mass, _) = model.mass_and_nonlinear(&mut ws, &xd[..m + s], &zeros)?;
        let mut p = DMatrix::zeros(n, n);
        let scale = task.beta / e;
        for i in 0..m {
            p[(i, i)] = scale * task.alpha * e;
        }
        for a in 0..s {
            for b in 0..s {
                p[(m + a, m + b)] = scale * model.stiffness()[(a, b)];
            }
        }
        for i in 0..m + s {
            for j in 0..m + s {
                p[(m + s + i, m + s + j)] = scale * mass[(i, j)];
            }
        }
        let q_strain = model.strain_stiffness() / (e * t);
        let quasi_static = (task.strain == StrainMeasure::Dynamic).then(|| {
            QuasiStatic(Mutex::new(QuasiStaticScratch {
                ws: model.workspace(),
                qe: vec![0.0; s],
                dev: vec![0.0; s],
                sensitivity: DMatrix::zeros(s, m),
            }))
        });
        Ok(Problem {
            quasi_static,
            moving: task.moving_joints(),
            r_weight: task.gamma * t.powi(3),
            energy_scale: e,
            x0,
            xd,
            p,
            q_strain,
            model,
            task,
        })
    }

    /// A fresh workspace for this problem's model.
    pub fn workspace(&self) -> Workspace {
        self.model.workspace()
    }

    /// ½ x_eᵀ P x_e for the final state `x_t`.
    pub fn final_cost(&self, x_t: &[f64]) -> f64 {
        let n = self.xd.len();
        let mut c = 0.0;
        for i in 0..n {
            let ei = x_t[i] - self.xd[i];
            if ei == 0.0 {
                continue;
            }
            for j in 0..n {
                c += 0.5 * ei * self.p[(i, j)] * (x_t[j] - self.xd[j]);
            }
        }
        c
    }

    /// ∂(½ x_eᵀ P x_e)/∂x = P x_e: the costate's final value p(T) (eq. 3.6), into `out`.
    pub fn final_cost_gradient(&self, x_t: &[f64], out: &mut [f64]) {
        let n = self.xd.len();
        for i in 0..n {
            out[i] = (0..n).map(|j| self.p[(i, j)] * (x_t[j] - self.xd[j])).sum();
        }
    }

    /// The strain integrand at state `x`, 1/s: ½ xᵀ Q x = ½ q_eᵀ K_s q_e/(E T), or with
    /// `strain = "dynamic"` ½ (q_e − q_e*)ᵀ K_s (q_e − q_e*)/(E T) with q_e* the static
    /// equilibrium at x's joint angles (NaN where there is none, which fails the evaluation).
    pub fn strain_rate(&self, x: &[f64]) -> f64 {
        match &self.quasi_static {
            None => self.strain_rate_elastic(&x[self.elastic_range()]),
            Some(qs) => {
                let mut sc = qs.0.lock().unwrap_or_else(|e| e.into_inner());
                if self.quasi_static_deflection(&mut sc, x).is_err() {
                    return f64::NAN;
                }
                let m = self.model.n_rigid();
                let QuasiStaticScratch { qe, dev, .. } = &mut *sc;
                for (a, d) in dev.iter_mut().enumerate() {
                    *d = x[m + a] - qe[a];
                }
                self.strain_rate_elastic(dev)
            }
        }
    }

    /// Whether the strain integrand reads only the elastic coordinates (`strain = "total"`):
    /// then [`Problem::strain_rate_elastic`] of them is [`Problem::strain_rate`].
    pub fn strain_reads_elastic_only(&self) -> bool {
        self.quasi_static.is_none()
    }

    /// q_e*(q_r) at x's joint angles into `sc.qe`, by Newton from q_e = 0 every time, so that
    /// the result does not depend on the order of evaluation.
    fn quasi_static_deflection(
        &self,
        sc: &mut QuasiStaticScratch,
        x: &[f64],
    ) -> Result<(), DynamicsError> {
        let m = self.model.n_rigid();
        sc.qe.fill(0.0);
        let QuasiStaticScratch { ws, qe, .. } = sc;
        self.model.static_equilibrium(ws, &x[..m], qe)
    }

    /// Indices of the elastic coordinates q_e in the state x = (q_r, q_e, q̇_r, q̇_e).
    pub fn elastic_range(&self) -> std::ops::Range<usize> {
        let m = self.model.n_rigid();
        m..m + self.model.n_elastic()
    }

    /// The total strain integrand ½ q_eᵀ K_s q_e/(E T) from the elastic coordinates `qe` alone
    /// (length s), 1/s: [`Problem::strain_rate`] for `strain = "total"`.
    pub fn strain_rate_elastic(&self, qe: &[f64]) -> f64 {
        let s = self.model.n_elastic();
        debug_assert_eq!(qe.len(), s);
        let mut c = 0.0;
        for a in 0..s {
            for b in 0..s {
                c += 0.5 * qe[a] * self.q_strain[(a, b)] * qe[b];
            }
        }
        c
    }

    /// The gradient of [`Problem::strain_rate`] (length n) at state `x`, into `out`: Q x (its
    /// only non-zero block is the q_e rows), or for the dynamic measure Q_s e on the q_e rows
    /// and −(∂q_e*/∂q_r)ᵀ Q_s e on the joint rows, e = q_e − q_e*.
    pub fn strain_rate_gradient(&self, x: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        let m = self.model.n_rigid();
        let s = self.model.n_elastic();
        let Some(qs) = &self.quasi_static else {
            for a in 0..s {
                out[m + a] = (0..s).map(|b| self.q_strain[(a, b)] * x[m + b]).sum();
            }
            return;
        };
        let mut sc = qs.0.lock().unwrap_or_else(|e| e.into_inner());
        let solved = self.quasi_static_deflection(&mut sc, x).and_then(|()| {
            let QuasiStaticScratch {
                ws,
                qe,
                sensitivity,
                ..
            } = &mut *sc;
            self.model
                .equilibrium_sensitivity(ws, &x[..m], qe, sensitivity)
        });
        if solved.is_err() {
            out.fill(f64::NAN);
            return;
        }
        for a in 0..s {
            out[m + a] = (0..s)
                .map(|b| self.q_strain[(a, b)] * (x[m + b] - sc.qe[b]))
                .sum();
        }
        for j in 0..m {
            out[j] = -(0..s)
                .map(|a| sc.sensitivity[(a, j)] * out[m + a])
                .sum::<f64>();
        }
    }

    /// The input integrand ½ uᵀ R u for joint accelerations `u` (all joints; locked ones are 0).
    pub fn input_rate(&self, u: &[f64]) -> f64 {
        0.5 * self.r_weight * u.iter().map(|v| v * v).sum::<f64>()
    }
}
