//! Recursive kinematics of the chain: frame poses, velocities, partial velocities and the
//! velocity-product ("bias") accelerations, generic over the scalar so that the same code runs on
//! `f64` and on dual numbers for exact Jacobians.
//!
//! For each frame k, with all vectors in the inertial frame:
//! ω_k = Σ_j Ω_kj q̇_j, v_k = Σ_j V_kj q̇_j (partial velocities Ω, V), and the accelerations at
//! q̈ = 0 (α_k, a_k), so that the true accelerations are Σ Ω q̈ + α and Σ V q̈ + a.

use crate::model::{FrameDef, Model, Motion};
use nalgebra::{DMatrix, DVector, Matrix3, RealField, Vector3};

/// Converts a model constant to the evaluation scalar.
#[inline]
pub(crate) fn c<S: RealField + Copy>(v: f64) -> S {
    nalgebra::convert(v)
}

#[inline]
pub(crate) fn cv<S: RealField + Copy>(v: &Vector3<f64>) -> Vector3<S> {
    Vector3::new(c(v.x), c(v.y), c(v.z))
}

/// Rotation by `angle` (rad) about a unit axis, from its cross matrix `k` = [axis]× and `k2` =
/// K² (Rodrigues' formula; exact, not linearised). K and K² are constants of the model
/// (`FrameDef::turn_k`), in f64, so that only the two scalings are in S (for dual numbers K·K
/// would cost 27 dual products).
pub(crate) fn rotation<S: RealField + Copy>(
    k: &Matrix3<f64>,
    k2: &Matrix3<f64>,
    angle: S,
) -> Matrix3<S> {
    let (s, co) = angle.sin_cos();
    let one_minus_cos = S::one() - co;
    Matrix3::from_fn(|i, j| {
        let id = if i == j { S::one() } else { S::zero() };
        id + c::<S>(k[(i, j)]) * s + c::<S>(k2[(i, j)]) * one_minus_cos
    })
}

/// Σ coef·v[index] over `terms`, in the scalar of `v`. The first term is formed as a product
/// rather than added to zero, so a single unit coefficient (a joint, a nodal tip coordinate)
/// returns `v[index]` itself, bit for bit.
#[inline]
pub(crate) fn combination<S: RealField + Copy>(terms: &[(usize, f64)], v: &[S]) -> S {
    let mut it = terms.iter();
    let Some(&(i0, c0)) = it.next() else {
        return S::zero();
    };
    let mut acc = v[i0] * c::<S>(c0);
    for &(i, cf) in it {
        acc += v[i] * c::<S>(cf);
    }
    acc
}

/// A frame's origin in its parent's axes at coordinates q (m): the constant offset, plus for a
/// beam tip the beam's length along its axis and the tip deflection.
pub(crate) fn frame_offset<S: RealField + Copy>(fr: &FrameDef, q: &[S]) -> Vector3<S> {
    match (&fr.motion, &fr.slide) {
        (Motion::BeamTip { dir, length, .. }, Some((bend, w))) => {
            cv::<S>(&fr.offset) + cv::<S>(dir) * c::<S>(*length) + cv::<S>(bend) * w.eval(q)
        }
        _ => cv::<S>(&fr.offset),
    }
}

/// Per-evaluation scratch space for one scalar type. Sized once for a model; evaluations
/// allocate nothing.
#[derive(Debug, Clone)]
pub struct Data<S: RealField + Copy> {
    pub(crate) n: usize,
    pub(crate) rot: Vec<Matrix3<S>>,
    pub(crate) pos: Vec<Vector3<S>>,
    pub(crate) omega: Vec<Vector3<S>>,
    pub(crate) vel: Vec<Vector3<S>>,
    pub(crate) alpha: Vec<Vector3<S>>,
    pub(crate) acc: Vec<Vector3<S>>,
    /// Partial angular velocities, frame-major: index k·n + j.
    pub(crate) p_omega: Vec<Vector3<S>>,
    /// Partial linear velocities, frame-major.
    pub(crate) p_vel: Vec<Vector3<S>>,
    /// Partial angular and linear velocities for the elastic coordinates only, frame-major:
    /// index k·s + e for coordinate m + e ([`elastic_frames`]).
    pub(crate) pe_omega: Vec<Vector3<S>>,
    pub(crate) pe_vel: Vec<Vector3<S>>,
    /// Per frame, for `dynamics::joint_coupling`: accelerations under elastic accelerations
    /// alone, and the inertial force and moment (about the frame origin) of everything outboard.
    pub(crate) alpha_w: Vec<Vector3<S>>,
    pub(crate) acc_w: Vec<Vector3<S>>,
    pub(crate) force: Vec<Vector3<S>>,
    pub(crate) moment: Vec<Vector3<S>>,
    /// Scratch partial velocities of one body.
    pub(crate) jv: Vec<Vector3<S>>,
    pub(crate) jw: Vec<Vector3<S>>,
    pub(crate) iw_jw: Vec<Vector3<S>>,
    /// Generalised coordinates and rates of the current evaluation.
    pub(crate) q: Vec<S>,
    pub(crate) qd: Vec<S>,
    /// Mass matrix M(q) (n × n) and nonlinear terms h(q, q̇) (inertial and gravity; not K q_e).
    pub(crate) mass: DMatrix<S>,
    pub(crate) h: DVector<S>,
    /// M_ee block, factorised in place by Cholesky (no allocation).
    pub(crate) mee: DMatrix<S>,
    pub(crate) rhs_e: DVector<S>,
    pub(crate) full: DMatrix<S>,
    pub(crate) rhs_full: DVector<S>,
    pub(crate) xdot: Vec<S>,
    /// Per frame: the angular and linear velocity under virtual rates ([`add_elastic_motion`]).
    pub(crate) omega_virt: Vec<Vector3<S>>,
    pub(crate) vel_virt: Vec<Vector3<S>>,
    /// Per frame, kept by [`elastic_frames`] for the reverse sweep: the rotation relative to the
    /// parent and the origin offset in world axes.
    pub(crate) rel_rot: Vec<Matrix3<S>>,
    pub(crate) dvec: Vec<Vector3<S>>,
    /// Adjoints (reverse-mode sensitivities of one scalar) of rot, omega, alpha, acc, omega_virt
    /// and vel_virt.
    pub(crate) bar_rot: Vec<Matrix3<S>>,
    pub(crate) bar_omega: Vec<Vector3<S>>,
    pub(crate) bar_alpha: Vec<Vector3<S>>,
    pub(crate) bar_acc: Vec<Vector3<S>>,
    pub(crate) bar_omega_virt: Vec<Vector3<S>>,
    pub(crate) bar_vel_virt: Vec<Vector3<S>>,
}

impl<S: RealField + Copy> Data<S> {
    pub(crate) fn new(model: &Model) -> Self {
        let n = model.n_coords();
        let s = model.n_elastic();
        let nf = model.n_frames();
        let z = Vector3::zeros();
        Data {
            n,
            rot: vec![Matrix3::identity(); nf],
            pos: vec![z; nf],
            omega: vec![z; nf],
            vel: vec![z; nf],
            alpha: vec![z; nf],
            acc: vec![z; nf],
            p_omega: vec![z; nf * n],
            p_vel: vec![z; nf * n],
            pe_omega: vec![z; nf * s],
            pe_vel: vec![z; nf * s],
            alpha_w: vec![z; nf],
            acc_w: vec![z; nf],
            force: vec![z; nf],
            moment: vec![z; nf],
            jv: vec![z; n],
            jw: vec![z; n],
            iw_jw: vec![z; n],
            q: vec![S::zero(); n],
            qd: vec![S::zero(); n],
            mass: DMatrix::zeros(n, n),
            h: DVector::zeros(n),
            mee: DMatrix::zeros(s, s),
            rhs_e: DVector::zeros(s),
            full: DMatrix::zeros(n, n),
            rhs_full: DVector::zeros(n),
            xdot: vec![S::zero(); 2 * n],
            omega_virt: vec![z; nf],
            vel_virt: vec![z; nf],
            rel_rot: vec![Matrix3::identity(); nf],
            dvec: vec![z; nf],
            bar_rot: vec![Matrix3::zeros(); nf],
            bar_omega: vec![z; nf],
            bar_alpha: vec![z; nf],
            bar_acc: vec![z; nf],
            bar_omega_virt: vec![z; nf],
            bar_vel_virt: vec![z; nf],
        }
    }

    /// Sets q and q̇ (each of length m + s).
    pub(crate) fn set_coords(&mut self, q: &[S], qd: &[S]) {
        self.q.copy_from_slice(q);
        self.qd.copy_from_slice(qd);
    }
}

/// Computes every frame's pose, velocity, partial velocities and bias accelerations from
/// `data.q`, `data.qd`.
pub(crate) fn frames<S: RealField + Copy>(model: &Model, d: &mut Data<S>) {
    let n = d.n;
    let two: S = c(2.0);
    for (k, fr) in model.frames.iter().enumerate() {
        let (rp, pp, wp, vp, ap, aap) = match fr.parent {
            Some(p) => (
                d.rot[p], d.pos[p], d.omega[p], d.vel[p], d.alpha[p], d.acc[p],
            ),
            None => {
                let z = Vector3::zeros();
                (Matrix3::identity(), z, z, z, z, z)
            }
        };
        // Relative motion: local rotation, origin offset, and the relative angular and linear
        // velocity contributed by this frame's own coordinate(s).
        let rl = rotation(&fr.turn_k, &fr.turn_k2, fr.turn.eval(&d.q));
        let local = frame_offset(fr, &d.q);
        let ax = rp * cv::<S>(&fr.axis);
        let rel_w = ax * fr.turn.eval(&d.qd);
        let lin = fr.slide.as_ref().map(|(bend, w)| (rp * cv::<S>(bend), w));
        let rel_v = lin.map_or(Vector3::zeros(), |(l, w)| l * w.eval(&d.qd));
        let dvec = rp * local;
        d.rot[k] = rp * rl;
        d.pos[k] = pp + dvec;
        d.omega[k] = wp + rel_w;
        d.vel[k] = vp + wp.cross(&dvec) + rel_v;
        d.alpha[k] = ap + wp.cross(&rel_w);
        d.acc[k] = aap + ap.cross(&dvec) + wp.cross(&wp.cross(&dvec)) + wp.cross(&rel_v) * two;
        // Partial velocities: inherited from the parent (the origin offset turns angular into
        // linear ones), plus this frame's own coordinate.
        for j in 0..n {
            let (po, pv) = match fr.parent {
                Some(p) => (d.p_omega[p * n + j], d.p_vel[p * n + j]),
                None => (Vector3::zeros(), Vector3::zeros()),
            };
            d.p_omega[k * n + j] = po;
            d.p_vel[k * n + j] = pv + po.cross(&dvec);
        }
        fr.turn.scatter(&mut d.p_omega, k * n, 0, ax);
        if let Some((l, w)) = lin {
            w.scatter(&mut d.p_vel, k * n, 0, l);
        }
    }
}

/// Poses and velocities of every frame, the accelerations under q̈ = (`u`, 0) (the joints'
/// accelerations, none of the elastic coordinates) into `alpha`, `acc`, and the partial
/// velocities of the elastic coordinates only into `pe_omega`, `pe_vel`; also `rel_rot` and
/// `dvec` for the reverse sweep. From `data.q`, `data.qd`.
///
/// What the state equation needs and no more: M_ee from the elastic partial velocities, and
/// M_er u + h_e as the elastic projection of the forces at these accelerations, so the rigid
/// partial velocities and the M_er block that [`frames`] and the mass matrix would form are
/// never computed; and since every quantity is linear in q̈, the true accelerations follow by
/// adding Σ_e (partial velocity)·q̈_e once q̈_e is known ([`add_elastic_motion`]).
///
/// With `u` = None only the poses, `rel_rot`, `dvec` and the elastic partial velocities are
/// formed (all that M_ee and M_re need); velocities and accelerations are left as they were.
pub(crate) fn elastic_frames<S: RealField + Copy>(model: &Model, d: &mut Data<S>, u: Option<&[S]>) {
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let two: S = c(2.0);
    for (k, fr) in model.frames.iter().enumerate() {
        let z = Vector3::zeros();
        let rl = rotation(&fr.turn_k, &fr.turn_k2, fr.turn.eval(&d.q));
        let local = frame_offset(fr, &d.q);
        let slide = fr.slide.as_ref();
        // A root frame's parent is the inertial frame: its pose and motion are the relative
        // ones, without the products with the identity and the zero vectors (the same values;
        // at most an exact zero's sign differs).
        let parent = fr.parent.map(|p| {
            (
                d.rot[p], d.pos[p], d.omega[p], d.vel[p], d.alpha[p], d.acc[p],
            )
        });
        let (ax, lin, dvec) = match parent {
            Some((rp, ..)) => (
                rp * cv::<S>(&fr.axis),
                slide.map(|(bend, w)| (rp * cv::<S>(bend), w)),
                rp * local,
            ),
            None => (
                cv::<S>(&fr.axis),
                slide.map(|(bend, w)| (cv::<S>(bend), w)),
                local,
            ),
        };
        d.rot[k] = parent.map_or(rl, |(rp, ..)| rp * rl);
        d.rel_rot[k] = rl;
        d.dvec[k] = dvec;
        d.pos[k] = parent.map_or(dvec, |(_, pp, ..)| pp + dvec);
        if let Some(u) = u {
            let rel_w = ax * fr.turn.eval(&d.qd);
            let rel_v = lin.map_or(z, |(l, w)| l * w.eval(&d.qd));
            let joint_accel = match fr.motion {
                Motion::Revolute { coord, .. } if coord < m => ax * u[coord],
                _ => z,
            };
            match parent {
                Some((_, _, wp, vp, ap, aap)) => {
                    d.omega[k] = wp + rel_w;
                    d.vel[k] = vp + wp.cross(&dvec) + rel_v;
                    d.alpha[k] = ap + wp.cross(&rel_w) + joint_accel;
                    d.acc[k] =
                        aap + ap.cross(&dvec) + wp.cross(&wp.cross(&dvec)) + wp.cross(&rel_v) * two;
                }
                None => {
                    d.omega[k] = rel_w;
                    d.vel[k] = rel_v;
                    d.alpha[k] = joint_accel;
                    d.acc[k] = z;
                }
            }
        }
        // A frame no elastic coordinate moves keeps the zero partial velocities it was created
        // with.
        if !model.frames_moved_by_elastic[k] {
            continue;
        }
        for e in 0..s {
            let (po, pv) = match fr.parent {
                Some(p) => (d.pe_omega[p * s + e], d.pe_vel[p * s + e]),
                None => (z, z),
            };
            d.pe_omega[k * s + e] = po;
            d.pe_vel[k * s + e] = pv + po.cross(&dvec);
        }
        fr.turn.scatter(&mut d.pe_omega, k * s, m, ax);
        if let Some((l, w)) = lin {
            // A beam tip slides only along elastic coordinates.
            w.scatter(&mut d.pe_vel, k * s, m, l);
        }
    }
}

/// After [`elastic_frames`]: adds the elastic accelerations `qdd_e` (length s) to every frame's
/// `alpha`, `acc`, and sets `omega_virt`, `vel_virt` to the velocities under the virtual elastic
/// rates `w_e` (length s; zero joint rates): the frames' full motion for q̈ = (u, qdd_e) and the
/// virtual velocity w = (0, w_e), by linearity, in O(frames · s) instead of a second pass.
pub(crate) fn add_elastic_motion<S: RealField + Copy>(
    model: &Model,
    d: &mut Data<S>,
    qdd_e: &[S],
    w_e: &[S],
) {
    let s = model.n_elastic();
    for k in 0..model.frames.len() {
        let (mut al, mut ac, mut wv, mut vv) = (
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::zeros(),
        );
        if model.frames_moved_by_elastic[k] {
            for e in 0..s {
                let (po, pv) = (d.pe_omega[k * s + e], d.pe_vel[k * s + e]);
                al += po * qdd_e[e];
                ac += pv * qdd_e[e];
                wv += po * w_e[e];
                vv += pv * w_e[e];
            }
        }
        d.alpha[k] += al;
        d.acc[k] += ac;
        d.omega_virt[k] = wv;
        d.vel_virt[k] = vv;
    }
}
