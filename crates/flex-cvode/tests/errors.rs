//! Callback failures, panics, SUNDIALS failures and invalid input.

mod common;

use common::{dist, Harmonic};
use flex_cvode::{AbsTol, CallbackError, CvodeError, Integrator, Method, OdeSystem, Options};

#[derive(Clone, Copy, PartialEq)]
enum Fault {
    Fatal,
    Panic,
    RecoverableOnce,
    RecoverableAlways,
    Nan,
}

/// The harmonic oscillator whose right-hand side or Jacobian misbehaves for t > t_star.
struct Faulty {
    inner: Harmonic,
    t_star: f64,
    fault: Fault,
    in_jacobian: bool,
    triggered: usize,
}

impl Faulty {
    fn new(fault: Fault, in_jacobian: bool) -> Self {
        Faulty {
            inner: Harmonic { omega: 2.0 },
            t_star: 1.0,
            fault,
            in_jacobian,
            triggered: 0,
        }
    }

    fn maybe_fail(&mut self, t: f64, out: &mut [f64]) -> Result<(), CallbackError> {
        // From the first call past t_star on, the "always" faults fail on every call, whatever
        // its t, so that no step can get around them.
        match self.fault {
            Fault::RecoverableOnce if self.triggered > 0 => return Ok(()),
            Fault::RecoverableAlways | Fault::Nan if self.triggered > 0 => {}
            _ if t <= self.t_star => return Ok(()),
            _ => {}
        }
        self.triggered += 1;
        match self.fault {
            Fault::Fatal => Err(CallbackError::Fatal(format!(
                "boom (call {})",
                self.triggered
            ))),
            Fault::Panic => panic!("exploded at t = {t}"),
            Fault::RecoverableOnce | Fault::RecoverableAlways => {
                Err(CallbackError::Recoverable("try a smaller step".into()))
            }
            Fault::Nan => {
                out.fill(f64::NAN);
                Ok(())
            }
        }
    }
}

impl OdeSystem for Faulty {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&mut self, t: f64, y: &[f64], ydot: &mut [f64]) -> Result<(), CallbackError> {
        self.inner.rhs(t, y, ydot)?;
        if !self.in_jacobian {
            self.maybe_fail(t, ydot)?;
        }
        Ok(())
    }
    fn jacobian(
        &mut self,
        t: f64,
        y: &[f64],
        fy: &[f64],
        jac: &mut [f64],
    ) -> Result<(), CallbackError> {
        self.inner.jacobian(t, y, fy, jac)?;
        if self.in_jacobian {
            self.maybe_fail(t, jac)?;
        }
        Ok(())
    }
}

fn options(method: Method) -> Options {
    Options {
        method,
        rtol: 1e-8,
        atol: AbsTol::Scalar(1e-10),
        ..Options::default()
    }
}

const T_END: f64 = 4.0;

fn solve(sys: &mut Faulty, method: Method) -> Result<flex_cvode::Solution, CvodeError> {
    Integrator::new(2, options(method))
        .unwrap()
        .solve(sys, 0.0, &[1.0, 0.0], T_END)
}

#[test]
fn fatal_callback_error_reaches_the_caller() {
    for (method, in_jacobian) in [
        (Method::Bdf, false),
        (Method::Adams, false),
        (Method::Bdf, true),
        (Method::AdamsNewton, true),
    ] {
        let mut sys = Faulty::new(Fault::Fatal, in_jacobian);
        match solve(&mut sys, method) {
            Err(CvodeError::Callback { t, message }) => {
                println!("{method:?} (jacobian: {in_jacobian}): Callback at t = {t}: {message}");
                assert!(t > sys.t_star && t <= T_END, "t = {t}");
                // The first fatal error is the one reported, and CVODE stopped at once.
                assert_eq!(message, "boom (call 1)");
                assert_eq!(sys.triggered, 1);
            }
            other => panic!("expected a callback error, got {other:?}"),
        }
    }
}

#[test]
fn panicking_callback_becomes_an_error() {
    for in_jacobian in [false, true] {
        let mut sys = Faulty::new(Fault::Panic, in_jacobian);
        match solve(&mut sys, Method::Bdf) {
            Err(CvodeError::Callback { t, message }) => {
                let what = if in_jacobian {
                    "Jacobian"
                } else {
                    "right-hand side"
                };
                assert!(t > sys.t_star);
                assert_eq!(message, format!("{what} panicked: exploded at t = {t}"));
            }
            other => panic!("expected a callback error, got {other:?}"),
        }
    }
}

#[test]
fn bdf_without_a_jacobian_reports_it() {
    struct NoJacobian;
    impl OdeSystem for NoJacobian {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&mut self, _t: f64, y: &[f64], ydot: &mut [f64]) -> Result<(), CallbackError> {
            ydot[0] = -y[0];
            Ok(())
        }
    }
    let mut integ = Integrator::new(1, Options::default()).unwrap();
    match integ.solve(&mut NoJacobian, 0.0, &[1.0], 1.0) {
        Err(CvodeError::Callback { t, message }) => {
            assert_eq!(message, "no Jacobian");
            assert!((0.0..=1.0).contains(&t));
        }
        other => panic!("expected a callback error, got {other:?}"),
    }
    // Adams never needs it.
    let mut adams = Integrator::new(1, Options::new(Method::Adams, 1e-8, 1e-10)).unwrap();
    let sol = adams.solve(&mut NoJacobian, 0.0, &[1.0], 1.0).unwrap();
    assert!((sol.final_state()[0] - (-1.0f64).exp()).abs() < 1e-7);
}

/// One recoverable failure makes CVODE retry with a smaller step; the solve still succeeds
/// with the accuracy of an undisturbed one.
#[test]
fn recoverable_error_once_is_retried() {
    for (method, in_jacobian) in [
        (Method::Bdf, false),
        (Method::Adams, false),
        (Method::Bdf, true),
        (Method::AdamsNewton, true),
    ] {
        let mut plain = Faulty::new(Fault::RecoverableOnce, in_jacobian);
        plain.t_star = f64::INFINITY;
        let reference = solve(&mut plain, method).unwrap();
        let mut sys = Faulty::new(Fault::RecoverableOnce, in_jacobian);
        let sol = solve(&mut sys, method).unwrap();
        assert_eq!(sys.triggered, 1);
        let exact = sys.inner.exact(T_END);
        let (e, e_ref) = (
            dist(sol.final_state(), &exact),
            dist(reference.final_state(), &exact),
        );
        println!(
            "{method:?} (jacobian: {in_jacobian}): error {e:.2e} (undisturbed {e_ref:.2e}); nonlinear failures {} vs {}",
            sol.stats().nonlinear_failures,
            reference.stats().nonlinear_failures
        );
        // Same tolerance, so the same accuracy up to a small factor.
        assert!(
            e < 1e-6 && e < 10.0 * e_ref + 1e-9,
            "error {e:e} vs {e_ref:e}"
        );
        // The failure was counted as a nonlinear-solver failure and retried.
        assert!(sol.stats().nonlinear_failures > reference.stats().nonlinear_failures);
    }
}

/// A callback that keeps failing recoverably makes CVODE give up; the report names CVODE's flag
/// and carries the callback's last message.
#[test]
fn recoverable_error_forever_fails_with_the_last_message() {
    let mut sys = Faulty::new(Fault::RecoverableAlways, false);
    match solve(&mut sys, Method::Bdf) {
        Err(CvodeError::Solver {
            name,
            flag,
            t,
            message,
        }) => {
            println!("{name} ({flag}) at t = {t}: {message}");
            // CVODE gives up after 10 consecutive failed attempts at one step.
            assert_eq!(name, "CV_REPTD_RHSFUNC_ERR");
            assert!(
                message.contains("repeated recoverable right-hand side function errors"),
                "{message}"
            );
            assert!(t <= sys.t_star + 1e-12 && t > 0.5, "t = {t}");
            assert!(
                message.contains("last recoverable callback error at t = "),
                "{message}"
            );
            assert!(message.contains("try a smaller step"), "{message}");
            assert!(sys.triggered > 1);
        }
        other => panic!("expected a solver error, got {other:?}"),
    }
}

/// NaN derivatives make every error test fail; CVODE's own message (which it would otherwise
/// print to stderr) is captured into the error.
#[test]
fn sundials_message_is_captured() {
    let mut sys = Faulty::new(Fault::Nan, false);
    match solve(&mut sys, Method::Adams) {
        Err(CvodeError::Solver {
            name,
            flag,
            t,
            message,
        }) => {
            println!("{name} ({flag}) at t = {t}: {message}");
            assert_eq!(name, flex_cvode::flag_name(flag));
            assert!(t <= sys.t_star + 1e-12, "t = {t}");
            // SUNDIALS' own text, from the function that raised it.
            assert_eq!(name, "CV_CONV_FAILURE");
            assert!(message.starts_with("cvHandleFailure: At t = "), "{message}");
            assert!(
                message.contains("corrector convergence test failed repeatedly"),
                "{message}"
            );
        }
        other => panic!("expected a solver error, got {other:?}"),
    }
}

fn expect_invalid(r: Result<impl std::fmt::Debug, CvodeError>, what: &str) {
    match r {
        Err(CvodeError::InvalidInput(m)) => {
            assert!(m.contains(what), "message {m:?} lacks {what:?}")
        }
        other => panic!("expected InvalidInput mentioning {what:?}, got {other:?}"),
    }
}

#[test]
fn invalid_options_are_rejected() {
    let with = |f: &dyn Fn(&mut Options)| {
        let mut o = Options::default();
        f(&mut o);
        Integrator::new(2, o)
    };
    expect_invalid(with(&|o| o.rtol = 0.0), "rtol");
    expect_invalid(with(&|o| o.rtol = -1e-6), "rtol");
    expect_invalid(with(&|o| o.rtol = f64::NAN), "rtol");
    expect_invalid(with(&|o| o.atol = AbsTol::Scalar(0.0)), "atol");
    expect_invalid(with(&|o| o.atol = AbsTol::PerComponent(vec![1e-9])), "atol");
    expect_invalid(
        with(&|o| o.atol = AbsTol::PerComponent(vec![1e-9, -1.0])),
        "atol[1]",
    );
    expect_invalid(with(&|o| o.max_steps = 0), "max_steps");
    expect_invalid(with(&|o| o.max_step = Some(0.0)), "max_step");
    expect_invalid(with(&|o| o.init_step = Some(f64::INFINITY)), "init_step");
    expect_invalid(Integrator::new(0, Options::default()), "dimension");
    // Orders beyond what CVODE implements for the method (BDF 5, Adams 12), and order 0.
    expect_invalid(with(&|o| o.max_order = Some(0)), "max_order");
    expect_invalid(with(&|o| o.max_order = Some(6)), "max_order");
    let adams = |f: &dyn Fn(&mut Options)| {
        let mut o = Options::new(Method::AdamsNewton, 1e-6, 1e-9);
        f(&mut o);
        Integrator::new(2, o)
    };
    expect_invalid(adams(&|o| o.max_order = Some(13)), "max_order");
    expect_invalid(
        with(&|o| o.jac_eval_frequency = Some(0)),
        "jac_eval_frequency",
    );
    expect_invalid(with(&|o| o.lsetup_frequency = Some(0)), "lsetup_frequency");
    // Fixed-point Adams has no Jacobian or linear solver to set up.
    let fixed_point = |f: &dyn Fn(&mut Options)| {
        let mut o = Options::new(Method::Adams, 1e-6, 1e-9);
        f(&mut o);
        Integrator::new(2, o)
    };
    expect_invalid(
        fixed_point(&|o| o.jac_eval_frequency = Some(10)),
        "jac_eval_frequency",
    );
    // The extremes that are valid are accepted.
    assert!(adams(&|o| o.max_order = Some(12)).is_ok());
    assert!(with(&|o| o.max_order = Some(1)).is_ok());
    assert!(adams(&|o| {
        o.jac_eval_frequency = Some(1);
        o.lsetup_frequency = Some(1000)
    })
    .is_ok());
}

#[test]
fn invalid_problems_are_rejected() {
    let mut integ = Integrator::new(2, options(Method::Bdf)).unwrap();
    let mut sys = Harmonic { omega: 1.0 };
    expect_invalid(integ.solve(&mut sys, 0.0, &[1.0], 1.0), "y0 has length 1");
    expect_invalid(
        integ.solve(&mut sys, 0.0, &[1.0, 0.0, 0.0], 1.0),
        "y0 has length 3",
    );
    expect_invalid(integ.solve(&mut sys, 0.0, &[f64::NAN, 0.0], 1.0), "y0[0]");
    expect_invalid(
        integ.solve(&mut sys, 0.0, &[1.0, f64::INFINITY], 1.0),
        "y0[1]",
    );
    expect_invalid(
        integ.solve(&mut sys, 0.0, &[1.0, 0.0], 0.0),
        "empty interval",
    );
    expect_invalid(integ.solve(&mut sys, 0.0, &[1.0, 0.0], f64::NAN), "finite");
    let mut three = common::Robertson;
    expect_invalid(
        integ.solve(&mut three, 0.0, &[1.0, 0.0], 1.0),
        "system dimension 3",
    );
    // Rejected input leaves the integrator usable.
    let sol = integ.solve(&mut sys, 0.0, &[1.0, 0.0], 1.0).unwrap();
    assert!(dist(sol.final_state(), &sys.exact(1.0)) < 1e-6);
}

/// Exceeding `max_steps` is CV_TOO_MUCH_WORK at the time of the last step taken, which is the
/// time of step `max_steps` of an unlimited solve (the step sequence is deterministic).
#[test]
fn too_few_steps_is_too_much_work() {
    let mut sys = Harmonic { omega: 2.0 };
    let full = Integrator::new(2, options(Method::Bdf))
        .unwrap()
        .solve(&mut sys, 0.0, &[1.0, 0.0], T_END)
        .unwrap();
    let max_steps = 25;
    assert!(full.stats().steps > max_steps);
    let mut limited = Integrator::new(
        2,
        Options {
            max_steps,
            ..options(Method::Bdf)
        },
    )
    .unwrap();
    match limited.solve(&mut sys, 0.0, &[1.0, 0.0], T_END) {
        Err(CvodeError::Solver {
            name,
            flag,
            t,
            message,
        }) => {
            assert_eq!(name, "CV_TOO_MUCH_WORK");
            assert_eq!(flag, -1);
            assert_eq!(t, full.times()[max_steps]);
            assert!(t > 0.0 && t < T_END);
            assert!(message.contains("max_steps = 25"), "{message}");
        }
        other => panic!("expected CV_TOO_MUCH_WORK, got {other:?}"),
    }
}

/// Runs `sundials_message_is_captured` in a child process and checks that SUNDIALS printed
/// nothing: its default handler would write "[ERROR][rank 0][cvHandleFailure]..." to stderr.
#[test]
fn sundials_prints_nothing() {
    let exe = std::env::current_exe().unwrap();
    let out = std::process::Command::new(exe)
        .args([
            "--exact",
            "sundials_message_is_captured",
            "--nocapture",
            "--test-threads=1",
        ])
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "child failed: {stdout}\n{stderr}");
    // The child did fail inside CVODE (its println shows the captured message) ...
    assert!(stdout.contains("cvHandleFailure"), "{stdout}");
    // ... yet no SUNDIALS log line reached either stream.
    for text in [&stdout, &stderr] {
        assert!(
            !text.contains("[ERROR]") && !text.contains("[WARNING]"),
            "{text}"
        );
    }
    assert!(!stderr.contains("cvHandleFailure"), "{stderr}");
}
