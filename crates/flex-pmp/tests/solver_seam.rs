//! The solver seam ([`flex_cvode::OdeSolver`]): the state and costate equations of flex-pmp,
//! solved by a solver that is not CVODE — the classical fixed-step Runge–Kutta method of order
//! 4, written below — give CVODE's J and costate to the accuracy of the two integrations. The
//! physics is written once, as `OdeSystem`s; which integrator solves it is the caller's choice.

mod common;
use common::problem;
use flex_cvode::{CallbackError, CvodeError, Integrator, OdeSolver, OdeSystem, Solution, Stats};
use flex_pmp::costate::costate;
use flex_pmp::evaluator::costate_options;
use flex_pmp::input::QuinticInput;
use flex_pmp::simulate::{costs, integrator_options, simulate};

/// Classical RK4 with `steps` equal steps, recording (t, y, ẏ) at every step (cubic Hermite
/// dense output). A test double, not a kernel of the library: its error is O(h⁴), checked
/// below on an oscillator's closed form before it is trusted with the arm.
struct Rk4 {
    dim: usize,
    steps: usize,
}

impl OdeSolver for Rk4 {
    fn dim(&self) -> usize {
        self.dim
    }

    fn solve<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t0: f64,
        y0: &[f64],
        t_end: f64,
    ) -> Result<Solution, CvodeError> {
        let n = self.dim;
        if sys.dim() != n || y0.len() != n || t_end == t0 {
            return Err(CvodeError::InvalidInput("dimension or interval".into()));
        }
        let fail = |t: f64, e: CallbackError| CvodeError::Callback {
            t,
            message: e.to_string(),
        };
        let h = (t_end - t0) / self.steps as f64;
        let mut sol = Solution::new(n, self.steps + 1);
        let (mut y, mut tmp) = (y0.to_vec(), vec![0.0; n]);
        let mut k = [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        sys.rhs(t0, &y, &mut k[0]).map_err(|e| fail(t0, e))?;
        sol.push(t0, &y, &k[0], None);
        for i in 0..self.steps {
            let t = t0 + h * i as f64;
            for (stage, (c, a)) in [(0.5, 0.5), (0.5, 0.5), (1.0, 1.0)].into_iter().enumerate() {
                for j in 0..n {
                    tmp[j] = y[j] + a * h * k[stage][j];
                }
                let next = &mut k.split_at_mut(stage + 1).1[0];
                sys.rhs(t + c * h, &tmp, next)
                    .map_err(|e| fail(t + c * h, e))?;
            }
            for j in 0..n {
                y[j] += h / 6.0 * (k[0][j] + 2.0 * k[1][j] + 2.0 * k[2][j] + k[3][j]);
            }
            // The last time exactly t_end, as the trait promises.
            let t_next = if i + 1 == self.steps {
                t_end
            } else {
                t0 + h * (i + 1) as f64
            };
            sys.rhs(t_next, &y, &mut k[0])
                .map_err(|e| fail(t_next, e))?;
            sol.push(t_next, &y, &k[0], None);
        }
        sol.set_stats(Stats {
            steps: self.steps,
            rhs_evals: 4 * self.steps + 1,
            ..Stats::default()
        });
        Ok(sol)
    }
}

struct Oscillator;
impl OdeSystem for Oscillator {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&mut self, _t: f64, y: &[f64], ydot: &mut [f64]) -> Result<(), CallbackError> {
        ydot[0] = y[1];
        ydot[1] = -y[0];
        Ok(())
    }
}

#[test]
fn rk4_meets_the_oscillators_closed_form_at_fourth_order() {
    // y = cos t: the end error falls 16× per halving of h (order 4), and the cubic Hermite
    // dense output between steps is accurate to O(h⁴) too.
    let err = |steps: usize| {
        let sol = Rk4 { dim: 2, steps }
            .solve(&mut Oscillator, 0.0, &[1.0, 0.0], 3.0)
            .unwrap();
        let mut y = [0.0; 2];
        sol.eval(1.2345, &mut y);
        let mid = (y[0] - 1.2345f64.cos()).abs();
        ((sol.final_state()[0] - 3f64.cos()).abs(), mid)
    };
    let (e1, m1) = err(100);
    let (e2, m2) = err(200);
    assert!(e1 < 1e-7 && m1 < 1e-6, "RK4 errors {e1:e}, {m1:e}");
    let order = (e1 / e2).log2();
    assert!((3.8..4.2).contains(&order), "end error order {order}");
    assert!(m2 < m1 / 8.0, "dense output error {m1:e} → {m2:e}");
}

#[test]
fn the_state_and_costate_solved_by_rk4_give_cvodes_j_and_costate() {
    let p = problem("testbed-task1");
    let input = QuinticInput::new(&p).unwrap();
    let n = p.model.n_state();
    let mut cvode = Integrator::new(n, integrator_options(&p)).unwrap();
    // Steps: h = 4 s / 8000 = 0.5 ms, within RK4's stability limit (|hλ| < 2.8) for the
    // model's highest mode and small enough that RK4's error (O(h⁴)) is below CVODE's
    // tolerance-level error.
    let mut rk4 = Rk4 {
        dim: n,
        steps: 8000,
    };
    let x_c = simulate(&p, &input, &mut cvode).unwrap();
    let x_r = simulate(&p, &input, &mut rk4).unwrap();
    let (j_c, j_r) = (costs(&p, &x_c, &input), costs(&p, &x_r, &input));
    // Measured: total 3e-9, strain 7e-10, final 2.7e-7 relative — the forward solve's own
    // tolerance level (rtol 1e-8); the Final term, the vibration left at T, is a small
    // remainder of the motion and so carries a larger relative error.
    for (name, a, b, tol) in [
        ("total", j_c.total, j_r.total, 1e-7),
        ("strain", j_c.strain, j_r.strain, 1e-7),
        ("final", j_c.final_, j_r.final_, 1e-5),
    ] {
        assert!(
            (a - b).abs() <= tol * a.abs(),
            "{name}: CVODE {a:e}, RK4 {b:e}"
        );
    }
    // The costate p(0), ∂J/∂x(0), along each solver's own forward solution.
    let mut cvode_b = Integrator::new(n, costate_options(&p)).unwrap();
    let mut rk4_b = Rk4 {
        dim: n,
        steps: 8000,
    };
    let p_c = costate(&p, &input, &x_c, &mut cvode_b).unwrap();
    let p_r = costate(&p, &input, &x_r, &mut rk4_b).unwrap();
    let (a, b) = (p_c.final_state(), p_r.final_state());
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.0);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            // Measured: 8.7e-5 of the largest component (the costate is solved at 100× the
            // forward rtol, `costate_options`).
            (x - y).abs() <= 5e-4 * scale,
            "p(0)[{i}]: CVODE {x:e}, RK4 {y:e} (scale {scale:e})"
        );
    }
}
