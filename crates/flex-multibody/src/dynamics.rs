//! Mass matrix, nonlinear terms and the equations of motion (thesis eq. 2.13–2.16).
//!
//! The equations are obtained by projecting every body's Newton–Euler equations on its partial
//! velocities (Kane's method), which for a holonomic chain is Lagrange's equations:
//!
//! M(q) q̈ + h(q, q̇) + [0; K q_e + D q̇_e] = [τ; 0],
//!
//! with D the structural damping of the links (zero in the thesis's models),
//! M = Σ m J_vᵀ J_v + J_ωᵀ I J_ω,  h = Σ m J_vᵀ (a_bias − g) + J_ωᵀ (I α_bias + ω × I ω).

use crate::kinematics::{c, cv, elastic_frames, frames, Data};
use crate::model::Model;
use crate::model::Motion;
use nalgebra::{DMatrix, DVector, Matrix3, RealField, Vector3};

/// A dynamics evaluation that cannot produce a finite result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    /// The elastic (or full) mass matrix is not positive definite at this configuration.
    #[error("the mass matrix is not positive definite (a degenerate configuration or a massless elastic coordinate)")]
    NotPositiveDefinite,
    /// The linearised stiffness about rest is not positive definite (natural modes): the
    /// structure is unstable there, e.g. a soft hinge that gravity buckles. `lowest` is the
    /// lowest ω², 1/s² (≤ 0).
    #[error("{}", stiffness_message(.lowest, .with_gravity))]
    StiffnessNotPositiveDefinite { lowest: f64, with_gravity: bool },
    /// A non-finite value (NaN or infinity) appeared in the state, the input or the result.
    #[error("non-finite value in the {0}")]
    NonFinite(&'static str),
    /// An index (of a link, a beam) beyond what the model has.
    #[error("{what} {index} does not exist: the model has {len}")]
    Index {
        what: &'static str,
        index: usize,
        len: usize,
    },
    /// A value outside the range it must lie in.
    #[error("{what} {value} is outside [{min}, {max}]")]
    OutOfRange {
        what: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
    /// Newton's iteration for the static equilibrium under gravity did not converge (the arm
    /// buckles under its own weight, or sags past where the iteration can follow it).
    #[error("no static equilibrium under gravity: {0}")]
    NoEquilibrium(String),
    /// An argument of the wrong length.
    #[error("{what} has length {got}, expected {expected}")]
    Dimension {
        what: &'static str,
        got: usize,
        expected: usize,
    },
}

/// The message of [`DynamicsError::StiffnessNotPositiveDefinite`].
fn stiffness_message(lowest: &f64, with_gravity: &bool) -> String {
    if *with_gravity {
        format!(
            "the linearised stiffness K + K_g (structure plus gravity) is not positive definite at these joint angles (lowest ω² = {lowest:.4e} 1/s²): the arm buckles under its own weight here, a hinge or beam too soft for its load (the structural frequencies alone leave gravity out)"
        )
    } else {
        format!(
            "the stiffness K is not positive definite (lowest ω² = {lowest:.4e} 1/s²): an elastic coordinate has no stiffness"
        )
    }
}

/// Checks a slice's length.
pub(crate) fn check_len(
    what: &'static str,
    got: usize,
    expected: usize,
) -> Result<(), DynamicsError> {
    if got == expected {
        Ok(())
    } else {
        Err(DynamicsError::Dimension {
            what,
            got,
            expected,
        })
    }
}

/// Fills `d.mass` and `d.h` from `d.q`, `d.qd` (the frames pass included).
pub(crate) fn mass_and_bias<S: RealField + Copy>(model: &Model, d: &mut Data<S>) {
    frames(model, d);
    mass_and_bias_lower(model, d);
    let n = d.n;
    for i in 0..n {
        for j in 0..i {
            d.mass[(j, i)] = d.mass[(i, j)];
        }
    }
}

/// The lower triangle of M and h, after a frames pass.
fn mass_and_bias_lower<S: RealField + Copy>(model: &Model, d: &mut Data<S>) {
    let n = d.n;
    for i in 0..n {
        d.h[i] = S::zero();
        for j in 0..=i {
            d.mass[(i, j)] = S::zero();
        }
    }
    let g = cv::<S>(&model.gravity);
    let two: S = c(2.0);
    for b in &model.bodies {
        let k = b.frame;
        let rho = d.rot[k] * cv::<S>(&b.com);
        let (w, al) = (d.omega[k], d.alpha[k]);
        let m: S = c(b.mass);
        let iw = b.world_inertia(&d.rot[k]);
        let a_bias = d.acc[k] + al.cross(&rho) + w.cross(&w.cross(&rho)) - g;
        let t_bias = iw * al + w.cross(&(iw * w));
        for j in 0..n {
            d.jv[j] = d.p_vel[k * n + j] + d.p_omega[k * n + j].cross(&rho);
            d.jw[j] = d.p_omega[k * n + j];
            d.iw_jw[j] = iw * d.jw[j];
        }
        for i in 0..n {
            d.h[i] += d.jv[i].dot(&a_bias) * m + d.jw[i].dot(&t_bias);
            for j in 0..=i {
                let mij = d.jv[i].dot(&d.jv[j]) * m + d.jw[i].dot(&d.iw_jw[j]);
                d.mass[(i, j)] += mij;
            }
        }
    }
    for p in &model.points {
        let k = p.frame;
        let (wdot, bw, rho) = point_motion(d, p);
        let (w, al) = (d.omega[k], d.alpha[k]);
        let m: S = c(p.mass);
        let a_bias =
            d.acc[k] + al.cross(&rho) + w.cross(&w.cross(&rho)) + w.cross(&bw) * (wdot * two) - g;
        for j in 0..n {
            d.jv[j] = d.p_vel[k * n + j] + d.p_omega[k * n + j].cross(&rho);
        }
        for &(idx, coef) in &p.shape {
            d.jv[idx] += bw * c::<S>(coef);
        }
        for i in 0..n {
            d.h[i] += d.jv[i].dot(&a_bias) * m;
            for j in 0..=i {
                d.mass[(i, j)] += d.jv[i].dot(&d.jv[j]) * m;
            }
        }
    }
}

/// A beam mass point's deflection rate ẇ (m/s), its bending direction in world axes and its
/// offset ρ from its frame's origin in world axes (m), from `d.q`, `d.qd` after a kinematics
/// pass.
fn point_motion<S: RealField + Copy>(
    d: &Data<S>,
    p: &crate::model::MassPoint,
) -> (S, Vector3<S>, Vector3<S>) {
    let mut wdef = S::zero();
    let mut wdot = S::zero();
    for &(idx, coef) in &p.shape {
        wdef += d.q[idx] * c::<S>(coef);
        wdot += d.qd[idx] * c::<S>(coef);
    }
    let bw = d.rot[p.frame] * cv::<S>(&p.bend);
    let rho = d.rot[p.frame] * cv::<S>(&p.axial) + bw * wdef;
    (wdot, bw, rho)
}

/// Elastic restoring and damping force K q_e + D q̇_e added to the elastic rows of `out`
/// (length m + s).
pub(crate) fn add_elastic_force<S: RealField + Copy>(
    model: &Model,
    q: &[S],
    qd: &[S],
    out: &mut DVector<S>,
) {
    let (m, s) = (model.n_rigid(), model.n_elastic());
    for a in 0..s {
        out[m + a] += elastic_force_row(model, a, &q[m..], &qd[m..]);
    }
}

/// Row `a` of K q_e + D q̇_e (N, N·m) for elastic coordinates and rates `qe`, `qde`; the
/// damping part only when the model is damped, so an undamped model computes K q_e alone.
#[inline]
fn elastic_force_row<S: RealField + Copy>(model: &Model, a: usize, qe: &[S], qde: &[S]) -> S {
    let s = model.n_elastic();
    let stiff = model.stiffness();
    let mut f = S::zero();
    for b in 0..s {
        let kab = stiff[(a, b)];
        if kab != 0.0 {
            f += qe[b] * c::<S>(kab);
        }
    }
    if model.damped {
        let damp = model.damping();
        for b in 0..s {
            let dab = damp[(a, b)];
            if dab != 0.0 {
                f += qde[b] * c::<S>(dab);
            }
        }
    }
    f
}

/// Solves `a x = b` in place by Cholesky (a = L Lᵀ), for a symmetric positive-definite `a` of
/// which only the lower triangle is read; `a`'s lower triangle is overwritten by L and `b` by
/// x. Written out rather than through nalgebra's `Cholesky`, whose setup dominates for the
/// 2 × 2 to 7 × 7 matrices here; allocates nothing.
pub(crate) fn cholesky_solve_in_place<S: RealField + Copy>(
    a: &mut DMatrix<S>,
    b: &mut DVector<S>,
) -> Result<(), DynamicsError> {
    let n = a.nrows();
    debug_assert!(
        a.ncols() == n && b.len() == n,
        "{n} × {} system, {} right-hand sides",
        a.ncols(),
        b.len()
    );
    if n == 2 {
        return cholesky_solve_2x2(a.as_mut_slice(), b.as_mut_slice());
    }
    for j in 0..n {
        let mut djj = a[(j, j)];
        for k in 0..j {
            djj -= a[(j, k)] * a[(j, k)];
        }
        let ljj = positive_pivot(djj)?.sqrt();
        a[(j, j)] = ljj;
        for i in j + 1..n {
            let mut v = a[(i, j)];
            for k in 0..j {
                v -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = v / ljj;
        }
    }
    cholesky_substitute(a, b);
    Ok(())
}

/// `d` if it is greater than zero; not greater, or incomparable (NaN): not positive definite.
#[inline(always)]
fn positive_pivot<S: RealField + Copy>(d: S) -> Result<S, DynamicsError> {
    match d.partial_cmp(&S::zero()) {
        Some(std::cmp::Ordering::Greater) => Ok(d),
        _ => Err(DynamicsError::NotPositiveDefinite),
    }
}

/// [`cholesky_solve_in_place`] for n = 2 (column-major `a`): M_ee of a one-element beam, the
/// state equation's solve on remspatial, where the general loops' index arithmetic and
/// branches cost more than the 2 × 2 arithmetic (~360 instructions a call). Straight-line
/// code with the general path's operations in its order, so the same bits (tested).
#[inline(always)]
fn cholesky_solve_2x2<S: RealField + Copy>(a: &mut [S], b: &mut [S]) -> Result<(), DynamicsError> {
    let (a00, a10, a11) = (a[0], a[1], a[3]);
    let l00 = positive_pivot(a00)?.sqrt();
    let l10 = a10 / l00;
    let l11 = positive_pivot(a11 - l10 * l10)?.sqrt();
    a[0] = l00;
    a[1] = l10;
    a[3] = l11;
    // L y = b, then Lᵀ x = y.
    let y0 = b[0] / l00;
    let y1 = (b[1] - l10 * y0) / l11;
    let x1 = y1 / l11;
    b[0] = (y0 - l10 * x1) / l00;
    b[1] = x1;
    Ok(())
}

/// x = (L Lᵀ)⁻¹ b in place, for the factor L left in `l`'s lower triangle by
/// [`cholesky_solve_in_place`].
pub(crate) fn cholesky_substitute<S: RealField + Copy>(l: &DMatrix<S>, b: &mut DVector<S>) {
    let n = l.nrows();
    // L y = b, then Lᵀ x = y.
    for i in 0..n {
        let mut v = b[i];
        for k in 0..i {
            v -= l[(i, k)] * b[k];
        }
        b[i] = v / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut v = b[i];
        for k in i + 1..n {
            v -= l[(k, i)] * b[k];
        }
        b[i] = v / l[(i, i)];
    }
}

/// M_re w (N·m per unit w, length m, into `out`) for elastic rates or accelerations `w`
/// (length s), after [`elastic_frames`]: the joint torques that q̈ = (0, w) would need without
/// velocity terms, by one backward recursive Newton–Euler pass — each body's inertial force
/// m·a and moment I·α under w, accumulated from the leaves to the root as a force and a moment
/// about each frame's origin, and projected on the joint axes. O(frames + bodies), where
/// forming M_er takes the rigid partial velocities and O(bodies · m · s) products.
pub(crate) fn joint_coupling<S: RealField + Copy>(
    model: &Model,
    d: &mut Data<S>,
    w: &[S],
    out: &mut [S],
) {
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let nf = model.frames.len();
    for k in 0..nf {
        // Per frame: the angular and linear (origin) acceleration under q̈ = (0, w).
        let (mut al, mut ac) = (Vector3::zeros(), Vector3::zeros());
        if model.frames_moved_by_elastic[k] {
            for e in 0..s {
                al += d.pe_omega[k * s + e] * w[e];
                ac += d.pe_vel[k * s + e] * w[e];
            }
        }
        d.alpha_w[k] = al;
        d.acc_w[k] = ac;
        d.force[k] = Vector3::zeros();
        d.moment[k] = Vector3::zeros();
    }
    for b in &model.bodies {
        let k = b.frame;
        if !model.frames_moved_by_elastic[k] {
            continue;
        }
        let r = d.rot[k];
        let rho = r * cv::<S>(&b.com);
        let f = (d.acc_w[k] + d.alpha_w[k].cross(&rho)) * c::<S>(b.mass);
        d.force[k] += f;
        d.moment[k] += rho.cross(&f) + r * (b.inertia.map(c::<S>) * (r.transpose() * d.alpha_w[k]));
    }
    for p in &model.points {
        let k = p.frame;
        let (mut wdef, mut wacc) = (S::zero(), S::zero());
        for &(idx, coef) in &p.shape {
            let coef: S = c(coef);
            wdef += d.q[idx] * coef;
            wacc += w[idx - m] * coef;
        }
        let bw = d.rot[k] * cv::<S>(&p.bend);
        let rho = d.rot[k] * cv::<S>(&p.axial) + bw * wdef;
        let f = (d.acc_w[k] + d.alpha_w[k].cross(&rho) + bw * wacc) * c::<S>(p.mass);
        d.force[k] += f;
        d.moment[k] += rho.cross(&f);
    }
    out.fill(S::zero());
    for (k, fr) in model.frames.iter().enumerate().rev() {
        if let Motion::Revolute { axis, coord } = fr.motion {
            if coord < m {
                let rp = fr.parent.map_or(Matrix3::identity(), |p| d.rot[p]);
                out[coord] = (rp * cv::<S>(&axis)).dot(&d.moment[k]);
            }
        }
        if let Some(p) = fr.parent {
            let (f, n) = (d.force[k], d.moment[k]);
            d.force[p] += f;
            d.moment[p] += n + d.dvec[k].cross(&f);
        }
    }
}

/// Solves M_ee x = `d.rhs_e` in place with the factor that [`elastic_state_derivative`] left in
/// `d.mee` (two triangular solves; no refactorisation).
pub(crate) fn solve_with_elastic_factor<S: RealField + Copy>(d: &mut Data<S>) {
    cholesky_substitute(&d.mee, &mut d.rhs_e);
}

/// The state derivative ẋ = f(x, u) of eq. (2.16) into `d.xdot`, for x = (q_r, q_e, q̇_r, q̇_e)
/// and u = q̈_r; leaves the whole M and h in `d.mass` and `d.h` (for the joint torques).
pub(crate) fn state_derivative<S: RealField + Copy>(
    model: &Model,
    d: &mut Data<S>,
    x: &[S],
    u: &[S],
) -> Result<(), DynamicsError> {
    let n = model.n_coords();
    d.set_coords(&x[..n], &x[n..]);
    mass_and_bias(model, d);
    elastic_accelerations(model, d, x, u)
}

/// ẋ = f(x, u) as [`state_derivative`], for the right-hand side of the forward simulation: the
/// same result to rounding from the elastic rows of the equations of motion alone. With q̈ =
/// (u, 0) in the kinematics ([`elastic_frames`]), the elastic projection of the body forces is
/// r_e = M_er u + h_e, and M_ee comes from the elastic partial velocities; M_rr, M_er and the
/// rigid partial velocities are never formed. Leaves M_ee's Cholesky factor in `d.mee` (for a
/// second solve with it, [`solve_with_elastic_factor`]) and the frames' motion under q̈ = (u, 0)
/// in `d`. `d.mass` and `d.h` are not touched.
pub(crate) fn elastic_state_derivative<S: RealField + Copy>(
    model: &Model,
    d: &mut Data<S>,
    x: &[S],
    u: &[S],
) -> Result<(), DynamicsError> {
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let n = m + s;
    d.set_coords(&x[..n], &x[n..]);
    d.xdot[..n].copy_from_slice(&x[n..]);
    d.xdot[n..n + m].copy_from_slice(u);
    if s == 0 {
        return Ok(());
    }
    elastic_frames(model, d, Some(u));
    elastic_mass_and_residual(model, d, true);
    // M_ee q̈_e = −(M_er u + h_e + K q_e + D q̇_e)
    for a in 0..s {
        let kq = elastic_force_row(model, a, &x[m..n], &x[n + m..]);
        d.rhs_e[a] = -(d.rhs_e[a] + kq);
    }
    cholesky_solve_in_place(&mut d.mee, &mut d.rhs_e)?;
    for a in 0..s {
        d.xdot[n + m + a] = d.rhs_e[a];
    }
    Ok(())
}

/// M_ee (lower triangle, into `d.mee`) and, if `residual`, r_e = M_er u + h_e (into
/// `d.rhs_e`) after [`elastic_frames`] (with `u` for the residual): each body's forces at the
/// accelerations of q̈ = (u, 0), projected on the elastic partial velocities. Bodies on frames
/// no elastic coordinate moves project to exact zeros and are skipped.
pub(crate) fn elastic_mass_and_residual<S: RealField + Copy>(
    model: &Model,
    d: &mut Data<S>,
    residual: bool,
) {
    let (m, s) = (model.n_rigid(), model.n_elastic());
    for a in 0..s {
        d.rhs_e[a] = S::zero();
        for b in 0..=a {
            d.mee[(a, b)] = S::zero();
        }
    }
    let g = cv::<S>(&model.gravity);
    let two: S = c(2.0);
    for b in &model.bodies {
        let k = b.frame;
        if !model.frames_moved_by_elastic[k] {
            continue;
        }
        let rho = d.rot[k] * cv::<S>(&b.com);
        let (w, al) = (d.omega[k], d.alpha[k]);
        let mass: S = c(b.mass);
        let iw = b.world_inertia(&d.rot[k]);
        for e in 0..s {
            d.jv[e] = d.pe_vel[k * s + e] + d.pe_omega[k * s + e].cross(&rho);
            d.jw[e] = d.pe_omega[k * s + e];
            d.iw_jw[e] = iw * d.jw[e];
        }
        if residual {
            let acc = d.acc[k] + al.cross(&rho) + w.cross(&w.cross(&rho)) - g;
            let torque = iw * al + w.cross(&(iw * w));
            for a in 0..s {
                d.rhs_e[a] += d.jv[a].dot(&acc) * mass + d.jw[a].dot(&torque);
            }
        }
        for a in 0..s {
            for c2 in 0..=a {
                let mab = d.jv[a].dot(&d.jv[c2]) * mass + d.jw[a].dot(&d.iw_jw[c2]);
                d.mee[(a, c2)] += mab;
            }
        }
    }
    for p in &model.points {
        let k = p.frame;
        let (wdot, bw, rho) = point_motion(d, p);
        let (w, al) = (d.omega[k], d.alpha[k]);
        let mass: S = c(p.mass);
        // On a frame no elastic coordinate moves (a beam's root at a joint) the frame's
        // elastic partial velocities are zero, and only the shape functions move the point.
        let moved = model.frames_moved_by_elastic[k];
        for e in 0..s {
            d.jv[e] = if moved {
                d.pe_vel[k * s + e] + d.pe_omega[k * s + e].cross(&rho)
            } else {
                Vector3::zeros()
            };
        }
        // A beam's shape functions carry only its own (elastic) coordinates.
        for &(idx, coef) in &p.shape {
            d.jv[idx - m] += bw * c::<S>(coef);
        }
        if residual {
            let acc =
                d.acc[k] + al.cross(&rho) + w.cross(&w.cross(&rho)) + w.cross(&bw) * (wdot * two)
                    - g;
            for a in 0..s {
                d.rhs_e[a] += d.jv[a].dot(&acc) * mass;
            }
        }
        for a in 0..s {
            for c2 in 0..=a {
                d.mee[(a, c2)] += d.jv[a].dot(&d.jv[c2]) * mass;
            }
        }
    }
}

/// The rest of eq. (2.16) once the elastic rows of M (lower triangle) and h are in `d`:
/// ẋ = (q̇_r, q̇_e, u, q̈_e) with M_ee q̈_e = −(M_er u + h_e + K q_e + D q̇_e).
fn elastic_accelerations<S: RealField + Copy>(
    model: &Model,
    d: &mut Data<S>,
    x: &[S],
    u: &[S],
) -> Result<(), DynamicsError> {
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let n = m + s;
    d.xdot[..n].copy_from_slice(&x[n..]);
    d.xdot[n..n + m].copy_from_slice(u);
    if s == 0 {
        return Ok(());
    }
    let mut kq = std::mem::replace(&mut d.rhs_full, DVector::zeros(0));
    kq.fill(S::zero());
    add_elastic_force(model, &x[..n], &x[n..], &mut kq);
    for a in 0..s {
        let mut r = d.h[m + a] + kq[m + a];
        for i in 0..m {
            r += d.mass[(m + a, i)] * u[i];
        }
        d.rhs_e[a] = -r;
    }
    d.rhs_full = kq;
    solve_elastic_mass(model, d)?;
    for a in 0..s {
        d.xdot[n + m + a] = d.rhs_e[a];
    }
    Ok(())
}

/// Solves M_ee w = `d.rhs_e` in place (w into `d.rhs_e`), with M_ee read from the lower triangle
/// of the full `d.mass`'s elastic rows (M is symmetric). `d.mee` holds the factor afterwards.
/// Nothing to do without elastic coordinates.
fn solve_elastic_mass<S: RealField + Copy>(
    model: &Model,
    d: &mut Data<S>,
) -> Result<(), DynamicsError> {
    let (m, s) = (model.n_rigid(), model.n_elastic());
    if s == 0 {
        return Ok(());
    }
    for a in 0..s {
        for b in 0..s {
            d.mee[(a, b)] = d.mass[(m + a.max(b), m + a.min(b))];
        }
    }
    cholesky_solve_in_place(&mut d.mee, &mut d.rhs_e)
}

/// Force-driven accelerations q̈ = M⁻¹(Q − h − [0; K q_e + D q̇_e]) into `d.rhs_full`, for
/// generalised forces Q (length m + s: joint torques, then any further forces on the elastic
/// coordinates).
pub(crate) fn forward_dynamics<S: RealField + Copy>(
    model: &Model,
    d: &mut Data<S>,
    q: &[S],
    qd: &[S],
    forces: &[S],
) -> Result<(), DynamicsError> {
    d.set_coords(q, qd);
    mass_and_bias(model, d);
    d.rhs_full.fill(S::zero());
    let mut r = std::mem::replace(&mut d.rhs_full, DVector::zeros(0));
    add_elastic_force(model, q, qd, &mut r);
    for i in 0..r.len() {
        r[i] = forces[i] - (r[i] + d.h[i]);
    }
    d.full.copy_from(&d.mass);
    let res = cholesky_solve_in_place(&mut d.full, &mut r);
    d.rhs_full = r;
    res
}

/// World position of a point given in frame `frame` (m), after a frames pass.
pub(crate) fn point_in_frame<S: RealField + Copy>(
    d: &Data<S>,
    frame: usize,
    local: &Vector3<S>,
) -> Vector3<S> {
    d.pos[frame] + d.rot[frame] * local
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hand-written Cholesky solve agrees with nalgebra's on SPD matrices of the sizes the
    /// models have (1 to 7), reading only the lower triangle, and rejects indefinite and NaN
    /// matrices.
    #[test]
    fn cholesky_solve_matches_nalgebra_and_rejects_non_spd() {
        for n in 1..=7 {
            // A = BᵀB + I with a fixed, non-symmetric B: SPD with condition number ~ 10².
            let b = DMatrix::from_fn(n, n, |i, j| ((3 * i + 5 * j) % 7) as f64 / 7.0 - 0.4);
            let a = b.transpose() * &b + DMatrix::identity(n, n);
            let rhs = DVector::from_fn(n, |i, _| 1.0 + i as f64);
            let reference = a.clone().cholesky().expect("SPD").solve(&rhs);
            let mut work = a.clone();
            // Garbage above the diagonal must not matter.
            for i in 0..n {
                for j in i + 1..n {
                    work[(i, j)] = 1e3;
                }
            }
            let mut x = rhs.clone();
            cholesky_solve_in_place(&mut work, &mut x).expect("SPD");
            // Two backward-stable solves of a well-conditioned system: agreement to ~1e-15
            // relative; 1e-13 leaves room for the condition number.
            let err = (&x - &reference).amax();
            assert!(err <= 1e-13 * reference.amax(), "n = {n}: error {err:e}");
        }
        // The 2 × 2 path against the general one (a 2 × 2 system embedded in a 3 × 3 one with
        // a decoupled third row runs the general loops with the same operations on the
        // first two rows), bit for bit.
        for seed in 0..50 {
            let f = |k: u32| ((seed * 7 + k) as f64 * 0.618).fract();
            let (p, q, r) = (0.1 + 2.0 * f(1), f(2) - 0.5, 0.1 + 2.0 * f(3));
            let a = DMatrix::from_row_slice(2, 2, &[p * p + 0.3, p * q, p * q, q * q + r]);
            let rhs = DVector::from_vec(vec![f(4) - 0.5, f(5) * 3.0]);
            let (mut l2, mut x2) = (a.clone(), rhs.clone());
            cholesky_solve_in_place(&mut l2, &mut x2).expect("SPD");
            let mut l3 = DMatrix::identity(3, 3);
            l3.view_mut((0, 0), (2, 2)).copy_from(&a);
            let mut x3 = DVector::from_vec(vec![rhs[0], rhs[1], 0.0]);
            cholesky_solve_in_place(&mut l3, &mut x3).expect("SPD");
            for i in 0..2 {
                assert_eq!(x2[i].to_bits(), x3[i].to_bits(), "seed {seed}: x[{i}]");
                for j in 0..=i {
                    assert_eq!(
                        l2[(i, j)].to_bits(),
                        l3[(i, j)].to_bits(),
                        "seed {seed}: L[{i}{j}]"
                    );
                }
            }
        }
        let mut indefinite = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        let mut x = DVector::from_element(2, 1.0);
        assert_eq!(
            cholesky_solve_in_place(&mut indefinite, &mut x),
            Err(DynamicsError::NotPositiveDefinite)
        );
        let mut nan = DMatrix::from_element(1, 1, f64::NAN);
        let mut y = DVector::from_element(1, 1.0);
        assert_eq!(
            cholesky_solve_in_place(&mut nan, &mut y),
            Err(DynamicsError::NotPositiveDefinite)
        );
    }
}
