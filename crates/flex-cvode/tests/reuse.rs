//! One Integrator solving repeatedly gives exactly what fresh integrators give.

mod common;

use common::{Harmonic, Linear, Robertson};
use flex_cvode::{AbsTol, CallbackError, Integrator, Method, OdeSystem, Options, Solution};

fn options(method: Method) -> Options {
    Options {
        method,
        rtol: 1e-8,
        atol: AbsTol::PerComponent(vec![1e-10, 1e-12]),
        max_step: Some(0.2),
        init_step: Some(1e-4),
        ..Options::default()
    }
}

fn fresh<S: OdeSystem>(method: Method, sys: &mut S, t0: f64, y0: &[f64], t1: f64) -> Solution {
    Integrator::new(2, options(method))
        .unwrap()
        .solve(sys, t0, y0, t1)
        .unwrap()
}

/// Bitwise equality of everything stored: times, states, derivatives and counters.
fn assert_identical(a: &Solution, b: &Solution) {
    assert_eq!(a.stats(), b.stats());
    assert_eq!(a.times(), b.times());
    for k in 0..a.len() {
        assert_eq!(a.state(k), b.state(k), "state {k}");
        assert_eq!(a.derivative(k), b.derivative(k), "derivative {k}");
        assert_eq!(
            a.second_derivative(k),
            b.second_derivative(k),
            "second derivative {k}"
        );
    }
}

/// ẏ = (y1, −y0) − fatal for t > 0.5: used to leave the integrator after a failed solve.
struct FailsLate;

impl OdeSystem for FailsLate {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&mut self, t: f64, y: &[f64], ydot: &mut [f64]) -> Result<(), CallbackError> {
        if t > 0.5 {
            return Err(CallbackError::Fatal("late".into()));
        }
        ydot[0] = y[1];
        ydot[1] = -y[0];
        Ok(())
    }
    fn jacobian(
        &mut self,
        _t: f64,
        _y: &[f64],
        _fy: &[f64],
        jac: &mut [f64],
    ) -> Result<(), CallbackError> {
        jac.copy_from_slice(&[0.0, -1.0, 1.0, 0.0]);
        Ok(())
    }
}

#[test]
fn reused_integrator_matches_fresh_ones() {
    for method in [Method::Bdf, Method::Adams] {
        let mut osc = Harmonic { omega: 3.0 };
        let mut damped = Linear {
            m: [[-0.5, 2.0], [-2.0, -0.1]],
        };
        let mut integ = Integrator::new(2, options(method)).unwrap();

        let a = integ.solve(&mut osc, 0.0, &[1.0, 0.0], 2.0).unwrap();
        // A different system type, a different start, backward in time.
        let b = integ.solve(&mut damped, 1.5, &[0.2, -1.0], -1.0).unwrap();
        // A failed solve in between must not leak state into the next one.
        assert!(integ.solve(&mut FailsLate, 0.0, &[1.0, 0.0], 1.0).is_err());
        let c = integ.solve(&mut osc, 0.0, &[1.0, 0.0], 2.0).unwrap();

        assert_identical(&a, &fresh(method, &mut osc, 0.0, &[1.0, 0.0], 2.0));
        assert_identical(&b, &fresh(method, &mut damped, 1.5, &[0.2, -1.0], -1.0));
        assert_identical(&a, &c);
        assert!(b.times().windows(2).all(|w| w[1] < w[0]));
        // The step-size options hold in both directions.
        for s in [&a, &b] {
            assert!(s
                .times()
                .windows(2)
                .all(|w| (w[1] - w[0]).abs() <= 0.2 + 1e-15));
            assert!((s.times()[1] - s.times()[0]).abs() <= 1e-4 * (1.0 + 1e-12));
        }
    }
}

/// Integrators are independent: interleaved solves on two of them (one stiff) do not interact,
/// and an Integrator can move to another thread.
#[test]
fn integrators_are_independent_and_send() {
    let mut osc = Harmonic { omega: 3.0 };
    let reference = fresh(Method::Bdf, &mut osc, 0.0, &[1.0, 0.0], 2.0);
    let mut one = Integrator::new(2, options(Method::Bdf)).unwrap();
    let mut stiff = Integrator::new(3, Options::default()).unwrap();
    let _ = stiff
        .solve(&mut Robertson, 0.0, &[1.0, 0.0, 0.0], 1.0)
        .unwrap();
    let handle = std::thread::spawn(move || {
        let mut osc = Harmonic { omega: 3.0 };
        one.solve(&mut osc, 0.0, &[1.0, 0.0], 2.0).unwrap()
    });
    let _ = stiff
        .solve(&mut Robertson, 0.0, &[1.0, 0.0, 0.0], 10.0)
        .unwrap();
    assert_identical(&handle.join().unwrap(), &reference);
}
