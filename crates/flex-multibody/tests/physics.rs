//! Physical invariants of the benchmark models: a symmetric positive-definite mass matrix, exact
//! Jacobians, energy conservation and the work–energy balance, and the decoupling the thesis
//! relies on (REMSPATIAL at q2 = ±90°, the testbed at q2 = 90°).

mod common;

use common::{all_models, benchmark, random_state, rk4_step, Rng};
use flex_multibody::{GravityStiffness, Model};
use nalgebra::DMatrix;

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut rng = Rng::new(1);
    for (name, model) in all_models() {
        let mut ws = model.workspace();
        let n = model.n_coords();
        for _ in 0..20 {
            let x = random_state(&model, &mut rng);
            let (m, _) = model.mass_and_nonlinear(&mut ws, &x[..n], &x[n..]).unwrap();
            let asym = (m - m.transpose()).abs().max();
            assert!(asym <= 1e-14 * m.abs().max(), "{name}: asymmetry {asym}");
            let eig = m.clone().symmetric_eigen().eigenvalues;
            assert!(eig.min() > 0.0, "{name}: eigenvalues {eig}");
        }
    }
}

/// The state equation computes only the elastic rows of M and h; it must equal eq. (2.16) solved
/// with the whole M and h from `mass_and_nonlinear`: q̈_e = −M_ee⁻¹(M_er u + h_e + K q_e + D q̇_e).
#[test]
fn state_derivative_equals_the_full_mass_matrix_solve() {
    let mut rng = Rng::new(7);
    for (name, model) in all_models() {
        let mut ws = model.workspace();
        let (m, s) = (model.n_rigid(), model.n_elastic());
        let nc = m + s;
        let mut xdot = vec![0.0; 2 * nc];
        for _ in 0..20 {
            let x = random_state(&model, &mut rng);
            let u: Vec<f64> = (0..m).map(|_| rng.uniform(-5.0, 5.0)).collect();
            model.state_derivative(&mut ws, &x, &u, &mut xdot).unwrap();
            let (mass, h) = model
                .mass_and_nonlinear(&mut ws, &x[..nc], &x[nc..])
                .unwrap();
            let mee = mass.view((m, m), (s, s)).into_owned();
            let mer = mass.view((m, 0), (s, m)).into_owned();
            let qe = nalgebra::DVector::from_column_slice(&x[m..nc]);
            let qde = nalgebra::DVector::from_column_slice(&x[nc + m..]);
            let rhs = -(mer * nalgebra::DVector::from_column_slice(&u)
                + h.rows(m, s)
                + model.stiffness() * qe
                + model.damping() * qde);
            let qdd_e = mee.cholesky().expect("M_ee positive definite").solve(&rhs);
            // The kinematic rows are copies, so exactly equal.
            assert_eq!(&xdot[..nc], &x[nc..], "{name}: q̇ rows");
            assert_eq!(&xdot[nc..nc + m], &u[..], "{name}: u rows");
            // The elastic rows of M and h are computed by the same operations in both paths, so
            // they differ at most by the rounding of the two s × s solves: 1e-14 relative.
            let scale = qdd_e.amax();
            for a in 0..s {
                let err = (xdot[nc + m + a] - qdd_e[a]).abs();
                assert!(
                    err <= 1e-14 * scale,
                    "{name}: q̈_e[{a}] = {} vs {}, error {err:e} of scale {scale:e}",
                    xdot[nc + m + a],
                    qdd_e[a]
                );
            }
        }
    }
}

/// Central finite differences of f in every state and input direction.
fn fd_jacobian(model: &Model, x: &[f64], u: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (model.n_state(), model.n_rigid());
    let mut ws = model.workspace();
    let mut fx = DMatrix::zeros(n, n);
    let mut fu = DMatrix::zeros(n, m);
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    for col in 0..n + m {
        let (mut xp, mut xm, mut up, mut um) = (x.to_vec(), x.to_vec(), u.to_vec(), u.to_vec());
        let base = if col < n { x[col] } else { u[col - n] };
        // Step ~ ε^(1/3) · scale balances truncation (h²) and round-off (ε/h) errors.
        let h = 1e-5 * base.abs().max(1e-2);
        if col < n {
            xp[col] += h;
            xm[col] -= h;
        } else {
            up[col - n] += h;
            um[col - n] -= h;
        }
        model.state_derivative(&mut ws, &xp, &up, &mut fp).unwrap();
        model.state_derivative(&mut ws, &xm, &um, &mut fm).unwrap();
        for r in 0..n {
            let d = (fp[r] - fm[r]) / (2.0 * h);
            if col < n {
                fx[(r, col)] = d;
            } else {
                fu[(r, col - n)] = d;
            }
        }
    }
    (fx, fu)
}

#[test]
fn jacobians_match_central_differences() {
    let mut rng = Rng::new(2);
    for (name, model) in all_models() {
        let mut ws = model.workspace();
        let (n, m) = (model.n_state(), model.n_rigid());
        for _ in 0..5 {
            let x = random_state(&model, &mut rng);
            let u: Vec<f64> = (0..m).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let mut xdot = vec![0.0; n];
            let (mut fx, mut fu) = (DMatrix::zeros(n, n), DMatrix::zeros(n, m));
            model
                .state_jacobians(&mut ws, &x, &u, &mut xdot, &mut fx, &mut fu)
                .unwrap();
            let mut fx_only = DMatrix::zeros(n, n);
            let mut xdot_only = vec![0.0; n];
            model
                .state_jacobian_x(&mut ws, &x, &u, &mut xdot_only, &mut fx_only)
                .unwrap();
            assert_eq!(
                fx_only, fx,
                "{name}: ∂f/∂x alone differs from the full Jacobian's"
            );
            let mut f0 = vec![0.0; n];
            model.state_derivative(&mut ws, &x, &u, &mut f0).unwrap();
            // The dual pass runs the same arithmetic on the real parts, but its sin/cos and
            // Cholesky differ from f64's by round-off.
            for (a, b) in xdot.iter().zip(&f0) {
                assert!(
                    (a - b).abs() <= 1e-12 * b.abs().max(1.0),
                    "{name}: f {a} vs {b}"
                );
            }
            let (fdx, fdu) = fd_jacobian(&model, &x, &u);
            // Relative to the largest entry of the row: the elastic rows are ~1e4 larger than
            // the kinematic ones, and an entry-wise relative test would divide by exact zeros.
            for (ad, fd, what) in [(&fx, &fdx, "∂f/∂x"), (&fu, &fdu, "∂f/∂u")] {
                for r in 0..n {
                    let scale = fx.row(r).abs().max().max(fu.row(r).abs().max()).max(1e-300);
                    for col in 0..ad.ncols() {
                        let err = (ad[(r, col)] - fd[(r, col)]).abs() / scale;
                        assert!(
                            err <= 1e-6,
                            "{name}: {what}[{r},{col}] AD {} vs FD {} (rel {err:.2e})",
                            ad[(r, col)],
                            fd[(r, col)]
                        );
                    }
                }
            }
        }
    }
}

/// (∂f/∂x)ᵀ p without forming ∂f/∂x (the reverse sweep) and (∂f/∂u)ᵀ p (formed from the
/// elastic rows of M) equal the transposes of the dual-number Jacobians applied to p, and the
/// first one's f equals `state_derivative`'s.
#[test]
fn jacobian_transpose_products_equal_the_jacobians_transposes() {
    let mut rng = Rng::new(7);
    for (name, model) in all_models() {
        let mut ws = model.workspace();
        let (n, m) = (model.n_state(), model.n_rigid());
        for _ in 0..5 {
            let x = random_state(&model, &mut rng);
            let u: Vec<f64> = (0..m).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let p: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let pv = nalgebra::DVector::from_column_slice(&p);
            let (mut xdot, mut fx, mut fu) =
                (vec![0.0; n], DMatrix::zeros(n, n), DMatrix::zeros(n, m));
            model
                .state_jacobians(&mut ws, &x, &u, &mut xdot, &mut fx, &mut fu)
                .unwrap();

            let expected = fx.transpose() * &pv;
            let (mut f, mut out) = (vec![0.0; n], vec![0.0; n]);
            model
                .state_jacobian_transpose_product(&mut ws, &x, &u, &p, &mut f, &mut out)
                .unwrap();
            let mut f0 = vec![0.0; n];
            model.state_derivative(&mut ws, &x, &u, &mut f0).unwrap();
            assert_eq!(f, f0, "{name}: f");
            // Both are exact (reverse sweep against dual numbers); they differ by round-off of
            // different operation orders and of M_ee⁻¹ applied before rather than after the
            // differentiation, relative to |∂f/∂x|ᵀ|p| for each entry (measured ≤ 1.2e-11). An
            // entry that is exactly zero by symmetry (∂f/∂q1 for a vertical shoulder axis) comes
            // out as the round-off of cancelling terms of the size of the largest entries: a
            // floor of 1e-4 of the largest entry's scale, so ~1e-14 of it in absolute terms
            // (the cancellation leaves about 1e-16 of it).
            let scale = fx.abs().transpose() * pv.abs();
            let floor = 1e-4 * scale.max();
            for i in 0..n {
                let err = (out[i] - expected[i]).abs();
                assert!(
                    err <= 1e-10 * scale[i].max(floor),
                    "{name}: (∂f/∂x)ᵀp entry {i}: {} vs {} (scale {:e})",
                    out[i],
                    expected[i],
                    scale[i]
                );
            }

            let expected = fu.transpose() * &pv;
            let mut out = vec![0.0; m];
            model
                .input_jacobian_transpose_product(&mut ws, &x, &p, &mut out)
                .unwrap();
            // Both exact; round-off relative to |∂f/∂u|ᵀ|p|.
            let scale = fu.abs().transpose() * pv.abs();
            for j in 0..m {
                assert!(
                    (out[j] - expected[j]).abs() <= 1e-12 * scale[j].max(1e-300),
                    "{name}: (∂f/∂u)ᵀp joint {j}: {} vs {}",
                    out[j],
                    expected[j]
                );
            }
        }
    }
}

/// The tangents (forward-mode directional derivatives) of f, of (∂f/∂x)ᵀp and of (∂f/∂u)ᵀp —
/// what forward sensitivities and the second-order adjoint of Hessian-vector products integrate
/// — against the dual-number Jacobians: δf = (∂f/∂x)δx + (∂f/∂u)δu exactly, and the second
/// derivatives against central differences of those exact Jacobians along the direction.
#[test]
fn tangents_match_the_jacobians_and_their_central_differences() {
    let mut rng = Rng::new(11);
    for (name, model) in all_models() {
        let mut ws = model.workspace();
        let (n, m) = (model.n_state(), model.n_rigid());
        for _ in 0..4 {
            let x = random_state(&model, &mut rng);
            let u: Vec<f64> = (0..m).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let p: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let dx: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let du: Vec<f64> = (0..m).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let dp: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let jac = |ws: &mut flex_multibody::Workspace, x: &[f64], u: &[f64]| {
                let (mut f, mut fx, mut fu) =
                    (vec![0.0; n], DMatrix::zeros(n, n), DMatrix::zeros(n, m));
                model
                    .state_jacobians(ws, x, u, &mut f, &mut fx, &mut fu)
                    .unwrap();
                (fx, fu)
            };
            let (fx, fu) = jac(&mut ws, &x, &u);
            let dxv = nalgebra::DVector::from_column_slice(&dx);
            let duv = nalgebra::DVector::from_column_slice(&du);
            let (pv, dpv) = (
                nalgebra::DVector::from_column_slice(&p),
                nalgebra::DVector::from_column_slice(&dp),
            );

            // δf: both exact forward mode (the elastic-row and the full path), round-off apart.
            let (mut f, mut df) = (vec![0.0; n], vec![0.0; n]);
            model
                .state_tangent(&mut ws, &x, &u, &dx, &du, &mut f, &mut df)
                .unwrap();
            let expected = &fx * &dxv + &fu * &duv;
            let scale = fx.abs() * dxv.abs() + fu.abs() * duv.abs();
            for i in 0..n {
                assert!(
                    (df[i] - expected[i]).abs() <= 1e-10 * scale[i].max(1e-6 * scale.max()),
                    "{name}: δf[{i}] {} vs {}",
                    df[i],
                    expected[i]
                );
            }

            // The second derivatives: central differences of the exact Jacobians along (δx, δu)
            // with h = 1e-5 (relative to O(1) states): truncation ~h²·f''' ≈ 1e-10 of the
            // curvature even on LAURA-SARA's longer chain, round-off ~1e-16/h ≈ 1e-11;
            // tolerance 1e-6 of each entry's scale.
            let h = 1e-5;
            let shift = |s: f64| {
                let xs: Vec<f64> = x.iter().zip(&dx).map(|(a, b)| a + s * b).collect();
                let us: Vec<f64> = u.iter().zip(&du).map(|(a, b)| a + s * b).collect();
                (xs, us)
            };
            let (xp, up) = shift(h);
            let (xm, um) = shift(-h);
            let (fxp, fup) = jac(&mut ws, &xp, &up);
            let (fxm, fum) = jac(&mut ws, &xm, &um);
            let dfx = (fxp - fxm) / (2.0 * h);
            let dfu = (fup - fum) / (2.0 * h);

            let (mut out, mut dout) = (vec![0.0; n], vec![0.0; n]);
            model
                .state_jacobian_transpose_product_tangent(
                    &mut ws, &x, &u, &p, &dx, &du, &dp, &mut out, &mut dout,
                )
                .unwrap();
            let expected = fx.transpose() * &dpv + dfx.transpose() * &pv;
            let scale = fx.abs().transpose() * dpv.abs() + dfx.abs().transpose() * pv.abs();
            for i in 0..n {
                let err = (dout[i] - expected[i]).abs();
                assert!(
                    err <= 1e-6 * scale[i].max(1e-3 * scale.max()),
                    "{name}: tangent of (∂f/∂x)ᵀp entry {i}: {} vs {} (scale {:e})",
                    dout[i],
                    expected[i],
                    scale[i]
                );
            }

            let (mut out, mut dout) = (vec![0.0; m], vec![0.0; m]);
            model
                .input_jacobian_transpose_product_tangent(
                    &mut ws, &x, &p, &dx, &dp, &mut out, &mut dout,
                )
                .unwrap();
            // f is affine in u, so ∂f/∂u varies with x alone: dfu is its derivative along δx.
            let expected = fu.transpose() * &dpv + dfu.transpose() * &pv;
            let scale = fu.abs().transpose() * dpv.abs() + dfu.abs().transpose() * pv.abs();
            for j in 0..m {
                let err = (dout[j] - expected[j]).abs();
                assert!(
                    err <= 1e-6 * scale[j].max(1e-3 * scale.max()),
                    "{name}: tangent of (∂f/∂u)ᵀp joint {j}: {} vs {}",
                    dout[j],
                    expected[j]
                );
            }
        }
    }
}

/// The Jacobians from the elastic rows equal the full-path dual-number ones, and the Hessian
/// of pᵀf is symmetric (its x–u blocks come from two different passes) and matches central
/// differences of the exact Jacobians' transposes applied to p.
#[test]
fn elastic_jacobians_and_the_hamiltonian_hessian_match_the_full_path() {
    let mut rng = Rng::new(5);
    for (name, model) in all_models() {
        let mut ws = model.workspace();
        let (n, m) = (model.n_state(), model.n_rigid());
        for _ in 0..3 {
            let x = random_state(&model, &mut rng);
            let u: Vec<f64> = (0..m).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let p: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let jac = |ws: &mut flex_multibody::Workspace, x: &[f64], u: &[f64]| {
                let (mut f, mut fx, mut fu) =
                    (vec![0.0; n], DMatrix::zeros(n, n), DMatrix::zeros(n, m));
                model
                    .state_jacobians(ws, x, u, &mut f, &mut fx, &mut fu)
                    .unwrap();
                (fx, fu)
            };
            let (fx, fu) = jac(&mut ws, &x, &u);
            let (mut f, mut ex, mut eu) =
                (vec![0.0; n], DMatrix::zeros(n, n), DMatrix::zeros(n, m));
            model
                .state_jacobians_elastic(&mut ws, &x, &u, &mut f, &mut ex, &mut eu)
                .unwrap();
            // Two exact forward-mode paths: round-off of different operation orders.
            assert!(
                (&ex - &fx).amax() <= 1e-10 * fx.amax(),
                "{name}: ∂f/∂x differs by {:e}",
                (&ex - &fx).amax()
            );
            assert!((&eu - &fu).amax() <= 1e-10 * fu.amax(), "{name}: ∂f/∂u");

            let mut w = DMatrix::zeros(n + m, n + m);
            model
                .hamiltonian_hessian(&mut ws, &x, &u, &p, &mut w)
                .unwrap();
            let scale = w.amax();
            assert!(
                (&w - w.transpose()).amax() <= 1e-9 * scale,
                "{name}: W asymmetric by {:e} of {scale:e}",
                (&w - w.transpose()).amax()
            );
            let pv = nalgebra::DVector::from_column_slice(&p);
            // Central differences of the exact Jacobians, h = 1e-5 (see the tangents' test).
            let h = 1e-5;
            for j in 0..n + m {
                let (mut xp, mut xm, mut up, mut um) = (x.clone(), x.clone(), u.clone(), u.clone());
                if j < n {
                    xp[j] += h;
                    xm[j] -= h;
                } else {
                    up[j - n] += h;
                    um[j - n] -= h;
                }
                let (fxp, fup) = jac(&mut ws, &xp, &up);
                let (fxm, fum) = jac(&mut ws, &xm, &um);
                let cx = (fxp - fxm).transpose() * &pv / (2.0 * h);
                let cu = (fup - fum).transpose() * &pv / (2.0 * h);
                for i in 0..n {
                    assert!(
                        (w[(i, j)] - cx[i]).abs() <= 1e-6 * scale,
                        "{name}: W[{i},{j}] {} vs {}",
                        w[(i, j)],
                        cx[i]
                    );
                }
                for i in 0..m {
                    assert!(
                        (w[(n + i, j)] - cu[i]).abs() <= 1e-6 * scale,
                        "{name}: W[{},{j}] {} vs {}",
                        n + i,
                        w[(n + i, j)],
                        cu[i]
                    );
                }
            }
        }
    }
}

/// Highest natural frequency (rad/s) at the zero configuration, for choosing an RK4 step.
fn highest_frequency(model: &Model) -> f64 {
    let mut ws = model.workspace();
    let modes = model
        .natural_modes(
            &mut ws,
            &vec![0.0; model.n_rigid()],
            GravityStiffness::Exclude,
        )
        .unwrap();
    2.0 * std::f64::consts::PI * modes.frequencies_hz.last().copied().unwrap_or(1.0)
}

/// Torque-free motion: the total energy changes only by the work of the damping forces,
/// E(t) − E(0) = −∫ q̇_eᵀ D q̇_e dt (zero for an undamped model), integrated with the state.
/// Highest natural frequency (rad/s) with every joint free, at the zero configuration: the
/// torque-free motion's stiffest mode (a light link between two beams vibrates faster free than
/// locked).
fn highest_free_frequency(model: &Model) -> f64 {
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let mut ws = model.workspace();
    let z = vec![0.0; m + s];
    let (mass, _) = model.mass_and_nonlinear(&mut ws, &z, &z).unwrap();
    let mut k = DMatrix::zeros(m + s, m + s);
    k.view_mut((m, m), (s, s)).copy_from(model.stiffness());
    let (w2, _) = flex_fem::generalized_eigen(&k, mass).unwrap();
    w2.iter().fold(1.0_f64, |a, &b| a.max(b)).sqrt()
}

#[test]
fn torque_free_motion_loses_energy_only_to_damping() {
    let mut rng = Rng::new(3);
    for (name, model) in all_models() {
        let mut ws = model.workspace();
        let (m, nc) = (model.n_rigid(), model.n_coords());
        let n = 2 * nc;
        let mut y = random_state(&model, &mut rng);
        // State augmented with the dissipated work W_d = ∫ q̇_eᵀ D q̇_e dt.
        y.push(0.0);
        let tau = vec![0.0; m];
        // ω_max·h = 0.01 keeps RK4's energy error per period ~ (ωh)⁴ far below the bound.
        let h = 0.01 / highest_free_frequency(&model);
        let steps = (0.2 / h).ceil() as usize;
        let e0 = model.energy(&mut ws, &y[..nc], &y[nc..n]).unwrap();
        let mut f = |_t: f64, y: &[f64], dy: &mut [f64]| {
            dy[..nc].copy_from_slice(&y[nc..n]);
            model
                .forward_dynamics(&mut ws, &y[..nc], &y[nc..n], &tau, &mut dy[nc..n])
                .unwrap();
            dy[n] = model.damping_power(&y[nc + m..n]);
        };
        for k in 0..steps {
            rk4_step(&mut f, k as f64 * h, &mut y, h);
        }
        let mut ws = model.workspace();
        let e1 = model.energy(&mut ws, &y[..nc], &y[nc..n]).unwrap();
        // Relative to the kinetic plus elastic energy: gravity's zero is arbitrary.
        let scale = e0.kinetic + e0.strain + e0.hinge;
        let drift = (e1.total() - e0.total() + y[n]).abs() / scale;
        assert!(
            drift <= 1e-8,
            "{name}: work–energy residual {drift:.2e} over {steps} steps (dissipated {:.3e} J)",
            y[n]
        );
        if model.is_damped() {
            // The check is not vacuous: the damping took a visible share of the energy.
            assert!(y[n] > 1e-3 * scale, "{name}: dissipated only {:e} J", y[n]);
        } else {
            assert_eq!(y[n], 0.0);
        }
    }
}

#[test]
fn joint_work_equals_energy_change_and_dissipation_along_a_prescribed_motion() {
    for (name, model) in all_models() {
        let (m, nc) = (model.n_rigid(), model.n_coords());
        let n = 2 * nc;
        let mut ws = model.workspace();
        let mut ws2 = model.workspace();
        // Smooth rest-to-rest joint accelerations u_i(t) = a_i sin(2π t/T) over T = 0.5 s.
        let period = 0.5;
        let amp: Vec<f64> = (0..m).map(|i| 2.0 + i as f64).collect();
        let u_at = |t: f64, u: &mut [f64]| {
            for i in 0..m {
                u[i] = amp[i] * (2.0 * std::f64::consts::PI * t / period).sin();
            }
        };
        // State augmented with the work W = ∫ τ·q̇_r dt and the dissipated work W_d.
        let mut y = vec![0.0; n + 2];
        let mut u = vec![0.0; m];
        let mut tau = vec![0.0; m];
        let mut f = |t: f64, y: &[f64], dy: &mut [f64]| {
            u_at(t, &mut u);
            model
                .state_derivative(&mut ws, &y[..n], &u, &mut dy[..n])
                .unwrap();
            model
                .inverse_dynamics(&mut ws2, &y[..n], &u, &mut tau)
                .unwrap();
            dy[n] = (0..m).map(|i| tau[i] * y[nc + i]).sum();
            dy[n + 1] = model.damping_power(&y[nc + m..n]);
        };
        let h = 0.01 / highest_frequency(&model);
        let steps = (period / h).ceil() as usize;
        let h = period / steps as f64;
        let mut ws3 = model.workspace();
        let e0 = model.energy(&mut ws3, &y[..nc], &y[nc..n]).unwrap();
        let mut e_max: f64 = 0.0;
        for k in 0..steps {
            rk4_step(&mut f, k as f64 * h, &mut y, h);
            let e = model.energy(&mut ws3, &y[..nc], &y[nc..n]).unwrap();
            e_max = e_max.max(e.kinetic + e.strain + e.hinge);
        }
        let e1 = model.energy(&mut ws3, &y[..nc], &y[nc..n]).unwrap();
        let residual = (y[n] - y[n + 1] - (e1.total() - e0.total())).abs() / e_max;
        assert!(
            residual <= 1e-8,
            "{name}: work {} − dissipated {} vs energy change {} (rel {residual:.2e})",
            y[n],
            y[n + 1],
            e1.total() - e0.total()
        );
    }
}

/// Elastic accelerations q̈_e from rest (q_e = 0) under joint accelerations u.
fn elastic_response(model: &Model, q_r: &[f64], u: &[f64]) -> Vec<f64> {
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let mut x = vec![0.0; model.n_state()];
    x[..m].copy_from_slice(q_r);
    let mut xdot = vec![0.0; model.n_state()];
    let mut ws = model.workspace();
    model.state_derivative(&mut ws, &x, u, &mut xdot).unwrap();
    xdot[2 * m + s..].to_vec()
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, b| a.max(b.abs()))
}

#[test]
fn remspatial_shoulder_acceleration_bends_the_link_only_when_the_elbow_is_level() {
    let model = benchmark("remspatial");
    let level = max_abs(&elastic_response(&model, &[0.3, 0.0], &[1.0, 0.0]));
    assert!(
        level > 1.0,
        "q2 = 0: elastic acceleration {level} should be O(1)"
    );
    for q2 in [std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2] {
        let rolled = max_abs(&elastic_response(&model, &[0.3, q2], &[1.0, 0.0]));
        // Round-off relative to the level response: cos(π/2) ≈ 6e-17 leaks the rest.
        assert!(
            rolled <= 1e-12 * level,
            "q2 = {q2}: elastic acceleration {rolled}"
        );
    }
}

#[test]
fn testbed_tangential_acceleration_does_not_bend_a_radially_bending_link() {
    let model = benchmark("testbed");
    let tangential = max_abs(&elastic_response(&model, &[0.0, 0.0], &[1.0, 0.0]));
    assert!(
        tangential > 0.1,
        "q2 = 0: elastic acceleration {tangential}"
    );
    let radial = max_abs(&elastic_response(
        &model,
        &[0.0, std::f64::consts::FRAC_PI_2],
        &[1.0, 0.0],
    ));
    assert!(
        radial <= 1e-12 * tangential,
        "q2 = 90°: elastic acceleration {radial}"
    );
}

#[test]
fn beam_points_follow_the_deflection_and_reject_positions_off_the_beam() {
    let model = benchmark("remspatial");
    let mut ws = model.workspace();
    // Shoulder and elbow at 0, tip deflection 0.01 m along the bending direction (y).
    let mut q = vec![0.0; model.n_coords()];
    let b = &model.beams()[0];
    q[b.first_coord] = 0.01;
    let tip = model
        .beam_point_position(&mut ws, &q, 0, b.fem.length)
        .unwrap();
    assert!(
        (tip.x - (0.53 + 0.5)).abs() < 1e-12 && (tip.y - 0.01).abs() < 1e-12,
        "{tip}"
    );
    let root = model.beam_point_position(&mut ws, &q, 0, 0.0).unwrap();
    assert!(
        (root.x - 0.53).abs() < 1e-12 && root.y.abs() < 1e-12,
        "{root}"
    );
    assert!(matches!(
        model.beam_point_position(&mut ws, &q, 0, 0.6),
        Err(flex_multibody::DynamicsError::OutOfRange { .. })
    ));
    // The drawn shape of the flexible link: its joint (at link 1's tip), then the beam from
    // root to the deflected tip.
    let shape = model.link_polyline(&mut ws, &q, 1, 11).unwrap();
    assert_eq!(shape.len(), 12);
    assert!((shape[0] - root).norm() < 1e-12 && (shape[11] - tip).norm() < 1e-12);
    // A cubic Hermite element clamped at the root: the deflection grows monotonically.
    assert!(shape[1..]
        .windows(2)
        .all(|w| w[1].y >= w[0].y && w[1].x > w[0].x));
}
