//! The transposed state Jacobian applied to a costate, (∂f/∂x)ᵀ p, without forming ∂f/∂x: what
//! the costate equation ṗ = −Qx − (∂f/∂x)ᵀ p (thesis eq. 3.6) needs at every right-hand side.
//!
//! f's elastic-acceleration rows g(x) = q̈_e are defined implicitly by the elastic rows of the
//! equations of motion, r_e(q, q̇, q̈) = [M q̈ + h + K q]_e = 0 with q̈ = (u, g(x)). Differentiating
//! at fixed u gives ∂g/∂x = −M_ee⁻¹ ∂r_e/∂x|_q̈, so with w = M_ee⁻¹ p_q̇e
//!
//! (∂g/∂x)ᵀ p_q̇e = −∇ₓ [wᵀ r_e(q, q̇, q̈)]  at fixed q̈ and w,
//!
//! the gradient of one scalar: the virtual power of the inertial, gravity and elastic forces in
//! the virtual velocity (0, w). That scalar costs O(frames + bodies) (one kinematic pass already
//! contracted with q̇, q̈ and w, then one dot product per body), where f costs O(bodies · n²) for
//! the mass matrix plus a Cholesky solve; its gradient is taken by one hand-written reverse sweep
//! ([`virtual_power_gradient`]), about two evaluations of f in all, where ∂f/∂x takes 2n
//! dual-number passes of f. Its forward sweep costs almost nothing: every quantity it needs is
//! linear in q̈ and w, so it follows from the kinematics f already ran.

use crate::kinematics::{c, cv, frame_offset, Data};
use crate::model::Model;
use nalgebra::{Matrix3, RealField, Vector3};

/// The reverse-mode gradient of the virtual power
///
/// s(q, q̇) = wᵀ [M(q) q̈ + h(q, q̇) + K q + D q̇]_e
///         = Σ_bodies m V·(a − g) + Ω·(I_w α + ω × I_w ω) + Σ_points m V·(a − g)
///           + wᵀ K q_e + wᵀ D q̇_e,
///
/// the power (W) of the inertial, gravity and elastic forces in the virtual velocity `w_full`
/// (length m + s, zero on the joints; V, Ω the velocities it gives each body) at fixed
/// accelerations `qdd` (length m + s; rad/s², m/s²), for the coordinates and rates already in
/// `d` (`set_coords`). The same forces as `dynamics::mass_and_bias` projects, contracted with w
/// and q̈ instead of forming M. Writes ∂s/∂q into `q_bar` and ∂s/∂q̇ into `qd_bar` (both length
/// m + s).
///
/// The forward sweep is done by the caller and left in `d`: every frame's pose, velocity, full
/// acceleration (q̈ = `qdd`), the velocities under `w_full` (`omega_virt`, `vel_virt`), and
/// `rel_rot`, `dvec` — as `kinematics::elastic_frames` (inside the state equation) followed by
/// `kinematics::add_elastic_motion` leave them.
///
/// Hand-written rather than taped: the reverse sweep applies the adjoint of each term of s (for
/// u = a × b with adjoint ū: ā += b × ū, b̄ += ū × a; for u = R v: R̄ += ū vᵀ, v̄ += Rᵀū),
/// bodies first, then frames leaf to root. s itself is never needed, only its gradient. One
/// sweep costs a few forward passes, where forward mode needs 2n; it is tested against the
/// dual-number Jacobian.
///
/// Generic over the scalar: on dual numbers (x, u and p carrying a direction) the same sweep
/// gives the directional derivative of (∂f/∂x)ᵀ p, the forward-over-reverse second derivatives
/// of the Hessian-vector products.
pub(crate) fn virtual_power_gradient<S: RealField + Copy>(
    model: &Model,
    d: &mut Data<S>,
    qdd: &[S],
    w_full: &[S],
    q_bar: &mut [S],
    qd_bar: &mut [S],
) {
    let z = Vector3::zeros();
    for k in 0..d.rot.len() {
        d.bar_rot[k] = Matrix3::zeros();
        d.bar_omega[k] = z;
        d.bar_alpha[k] = z;
        d.bar_acc[k] = z;
        d.bar_omega_virt[k] = z;
        d.bar_vel_virt[k] = z;
    }
    q_bar.fill(S::zero());
    qd_bar.fill(S::zero());
    let g = cv::<S>(&model.gravity);
    let two: S = c(2.0);

    // Adjoint of acc = a + α×ρ + ω×(ω×ρ) − g for the adjoint `acc_bar`: into the frame's bars,
    // returning ρ̄'s contribution.
    let acc_adjoint = |d: &mut Data<S>, k: usize, rho: &Vector3<S>, acc_bar: &Vector3<S>| {
        let (w, al) = (d.omega[k], d.alpha[k]);
        d.bar_acc[k] += acc_bar;
        d.bar_alpha[k] += rho.cross(acc_bar);
        let mut rho_bar = acc_bar.cross(&al);
        let nu = w.cross(rho);
        let nu_bar = acc_bar.cross(&w);
        d.bar_omega[k] += nu.cross(acc_bar) + rho.cross(&nu_bar);
        rho_bar += nu_bar.cross(&w);
        rho_bar
    };

    for b in &model.bodies {
        let k = b.frame;
        // On a frame no elastic coordinate moves, the virtual velocity is zero for every q, so
        // the body's term and its whole gradient vanish (what it would add is multiplied by
        // zero rates further down).
        if !model.frames_moved_by_elastic[k] {
            continue;
        }
        let r = d.rot[k];
        let com = cv::<S>(&b.com);
        let mass: S = c(b.mass);
        let rho = r * com;
        let (w, al, wv) = (d.omega[k], d.alpha[k], d.omega_virt[k]);
        let iw = b.world_inertia(&r);
        let acc = d.acc[k] + al.cross(&rho) + w.cross(&w.cross(&rho)) - g;
        let v = d.vel_virt[k] + wv.cross(&rho);
        let l = iw * w;
        let torque = iw * al + w.cross(&l);
        // s_b = m V·acc + Ω·T
        let v_bar = acc * mass;
        let acc_bar = v * mass;
        d.bar_vel_virt[k] += v_bar;
        d.bar_omega_virt[k] += rho.cross(&v_bar) + torque;
        let mut rho_bar = v_bar.cross(&wv);
        rho_bar += acc_adjoint(d, k, &rho, &acc_bar);
        // T = I_w α + ω × (I_w ω), T̄ = Ω
        let t_bar = wv;
        d.bar_alpha[k] += iw * t_bar;
        let mut iw_bar = t_bar * al.transpose();
        d.bar_omega[k] += l.cross(&t_bar);
        let l_bar = t_bar.cross(&w);
        iw_bar += l_bar * w.transpose();
        d.bar_omega[k] += iw * l_bar;
        // I_w = R I Rᵀ, ρ = R c
        d.bar_rot[k] +=
            (iw_bar + iw_bar.transpose()) * r * b.inertia.map(c::<S>) + rho_bar * com.transpose();
    }
    for p in &model.points {
        let k = p.frame;
        let (mut wdef, mut wdot, mut wddot, mut wvirt) =
            (S::zero(), S::zero(), S::zero(), S::zero());
        for &(idx, coef) in &p.shape {
            let coef: S = c(coef);
            wdef += d.q[idx] * coef;
            wdot += d.qd[idx] * coef;
            wddot += qdd[idx] * coef;
            wvirt += w_full[idx] * coef;
        }
        let r = d.rot[k];
        let (axial, bend) = (cv::<S>(&p.axial), cv::<S>(&p.bend));
        let mass: S = c(p.mass);
        let bw = r * bend;
        let rho = r * axial + bw * wdef;
        let (w, al, wv) = (d.omega[k], d.alpha[k], d.omega_virt[k]);
        let acc = d.acc[k]
            + al.cross(&rho)
            + w.cross(&w.cross(&rho))
            + w.cross(&bw) * (two * wdot)
            + bw * wddot
            - g;
        let v = d.vel_virt[k] + wv.cross(&rho) + bw * wvirt;
        let v_bar = acc * mass;
        let acc_bar = v * mass;
        d.bar_vel_virt[k] += v_bar;
        d.bar_omega_virt[k] += rho.cross(&v_bar);
        let mut rho_bar = v_bar.cross(&wv);
        let mut bw_bar = v_bar * wvirt;
        rho_bar += acc_adjoint(d, k, &rho, &acc_bar);
        d.bar_omega[k] += bw.cross(&acc_bar) * (two * wdot);
        bw_bar += acc_bar.cross(&w) * (two * wdot) + acc_bar * wddot;
        let wdot_bar = two * acc_bar.dot(&w.cross(&bw));
        // ρ = R axial + bw wdef, bw = R bend
        bw_bar += rho_bar * wdef;
        let wdef_bar = rho_bar.dot(&bw);
        d.bar_rot[k] += rho_bar * axial.transpose() + bw_bar * bend.transpose();
        for &(idx, coef) in &p.shape {
            let coef: S = c(coef);
            q_bar[idx] += coef * wdef_bar;
            qd_bar[idx] += coef * wdot_bar;
        }
    }
    // wᵀ K q_e + wᵀ D q̇_e
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let stiff = model.stiffness();
    let damp = model.damping();
    // Every entry: a dual number's real part may be zero where its derivative is not.
    for a in 0..s {
        let wa = w_full[m + a];
        for b in 0..s {
            let kab = stiff[(a, b)];
            if kab != 0.0 {
                q_bar[m + b] += wa * c::<S>(kab);
            }
        }
        if model.damped {
            for b in 0..s {
                let dab = damp[(a, b)];
                if dab != 0.0 {
                    qd_bar[m + b] += wa * c::<S>(dab);
                }
            }
        }
    }

    for (k, fr) in model.frames.iter().enumerate().rev() {
        let (rp, wp, ap, wvp) = match fr.parent {
            Some(p) => (d.rot[p], d.omega[p], d.alpha[p], d.omega_virt[p]),
            None => (Matrix3::identity(), z, z, z),
        };
        // The frame turns by Σ c·q over `fr.turn` and slides by Σ c·q over its slide terms
        // (one unit term for a joint, a hinge or a nodal beam tip): the adjoint of each
        // combination spreads its bar over the terms.
        let axis = cv::<S>(&fr.axis);
        let turn = fr.turn.terms();
        let local = frame_offset::<S>(fr, &d.q);
        let (qd_turn, qdd_turn, w_turn) =
            (fr.turn.eval(&d.qd), fr.turn.eval(qdd), fr.turn.eval(w_full));
        let (rb, wb, alb, ab, wvb, vvb) = (
            d.bar_rot[k],
            d.bar_omega[k],
            d.bar_alpha[k],
            d.bar_acc[k],
            d.bar_omega_virt[k],
            d.bar_vel_virt[k],
        );
        let ax = rp * axis;
        let dv = d.dvec[k];
        let rl = d.rel_rot[k];
        let mut rp_bar = rb * rl.transpose();
        // R_k = R_p rl(θ): ∂rl/∂θ = [axis]× rl.
        let rl_bar = rp.transpose() * rb;
        let angle_bar = rl_bar.dot(&(fr.turn_k.map(c::<S>) * rl));
        for &(i, cf) in turn {
            q_bar[i] += c::<S>(cf) * angle_bar;
        }
        // ω_k = ω_p + A q̇
        let mut wp_bar = wb;
        let mut ax_bar = wb * qd_turn;
        let rate_bar = wb.dot(&ax);
        for &(i, cf) in turn {
            qd_bar[i] += c::<S>(cf) * rate_bar;
        }
        // α_k = α_p + ω_p × (A q̇) + A q̈
        let mut ap_bar = alb;
        let rel_w = ax * qd_turn;
        wp_bar += rel_w.cross(&alb);
        let rel_w_bar = alb.cross(&wp);
        ax_bar += rel_w_bar * qd_turn + alb * qdd_turn;
        let rate_bar = rel_w_bar.dot(&ax);
        for &(i, cf) in turn {
            qd_bar[i] += c::<S>(cf) * rate_bar;
        }
        // a_k = a_p + α_p × d + ω_p × (ω_p × d) [+ 2 ω_p × B q̇_w + B q̈_w]
        let aap_bar = ab;
        ap_bar += dv.cross(&ab);
        let mut dv_bar = ab.cross(&ap);
        let nu = wp.cross(&dv);
        let nu_bar = ab.cross(&wp);
        wp_bar += nu.cross(&ab) + dv.cross(&nu_bar);
        dv_bar += nu_bar.cross(&wp);
        // Ω_k = Ω_p + A w_virt, V_k = V_p + Ω_p × d [+ B w_virt]
        let wvp_bar = wvb + dv.cross(&vvb);
        ax_bar += wvb * w_turn;
        dv_bar += vvb.cross(&wvp);
        if let Some((bend, slide)) = &fr.slide {
            let bend = cv::<S>(bend);
            let bv = rp * bend;
            let qd_w = slide.eval(&d.qd);
            let rel_v = bv * qd_w;
            wp_bar += rel_v.cross(&ab) * two;
            let rel_v_bar = ab.cross(&wp) * two;
            let bv_bar = rel_v_bar * qd_w + ab * slide.eval(qdd) + vvb * slide.eval(w_full);
            let rate_bar = rel_v_bar.dot(&bv);
            // d = R_p local with local ∋ bend·w
            let w_bar = dv_bar.dot(&bv);
            for &(i, cf) in slide.terms() {
                let cf: S = c(cf);
                qd_bar[i] += cf * rate_bar;
                q_bar[i] += cf * w_bar;
            }
            rp_bar += bv_bar * bend.transpose();
        }
        rp_bar += dv_bar * local.transpose() + ax_bar * axis.transpose();
        if let Some(p) = fr.parent {
            d.bar_rot[p] += rp_bar;
            d.bar_omega[p] += wp_bar;
            d.bar_alpha[p] += ap_bar;
            d.bar_acc[p] += aap_bar;
            d.bar_omega_virt[p] += wvp_bar;
            d.bar_vel_virt[p] += vvb;
        }
    }
}
