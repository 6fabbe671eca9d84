//! The `extern "C"` functions CVODE calls: right-hand side, Jacobian, and the SUNDIALS error
//! handler. None of them lets a panic unwind into C.

use std::any::Any;
use std::cell::RefCell;
use std::ffi::CStr;
use std::os::raw::{c_char, c_int, c_void};
use std::panic::{catch_unwind, AssertUnwindSafe};

use sundials_sys::{
    N_Vector, SUNContext, SUNDenseMatrix_Data, SUNDenseMatrix_LData, SUNErrCode, SUNMatrix,
};

use crate::{CallbackError, OdeSystem};

/// A callback failure remembered for the caller, since CVODE itself only reports a flag.
#[derive(Debug, Clone)]
pub(crate) struct Failure {
    pub t: f64,
    pub message: String,
}

/// What CVODE's `user_data` points to during one solve.
pub(crate) struct CallbackData<'a> {
    pub sys: &'a mut dyn OdeSystem,
    pub n: usize,
    /// f(t0, y0), copied from CVODE's first right-hand-side call of the solve (which is always at
    /// the initial point), so that the Solution's first derivative is exact and free.
    pub first_rhs: &'a mut [f64],
    pub first_rhs_seen: bool,
    /// The first fatal error or panic; once set the solve is over.
    pub fatal: Option<Failure>,
    /// The latest recoverable error, reported only if the solve fails anyway.
    pub last_recoverable: Option<Failure>,
    /// The relative tolerance and the absolute one (one entry, or one per component), for
    /// [`error_weights`].
    pub rtol: f64,
    pub atol: &'a [f64],
}

impl CallbackData<'_> {
    /// Turns a callback's outcome into CVODE's return convention: 0 ok, 1 retry, −1 stop.
    fn settle(
        &mut self,
        t: f64,
        what: &str,
        outcome: std::thread::Result<Result<(), CallbackError>>,
    ) -> c_int {
        match outcome {
            Ok(Ok(())) => 0,
            Ok(Err(CallbackError::Recoverable(message))) => {
                self.last_recoverable = Some(Failure { t, message });
                1
            }
            Ok(Err(CallbackError::Fatal(message))) => {
                self.fatal.get_or_insert(Failure { t, message });
                -1
            }
            Err(payload) => {
                let message = format!("{what} panicked: {}", panic_text(&*payload));
                self.fatal.get_or_insert(Failure { t, message });
                -1
            }
        }
    }
}

fn panic_text(payload: &(dyn Any + Send)) -> &str {
    if let Some(s) = payload.downcast_ref::<&str>() {
        s
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s
    } else {
        "non-string panic payload"
    }
}

/// Views a serial N_Vector's data as a slice of length n.
///
/// # Safety
/// `v` must be a live serial N_Vector of length `n` not aliased mutably elsewhere.
unsafe fn view<'v>(v: N_Vector, n: usize) -> &'v [f64] {
    // The serial vector's data pointer read directly: `N_VGetArrayPointer` is a call through
    // the vector's operation table, twice per right-hand side.
    std::slice::from_raw_parts(crate::vector_ops::parts(v).0, n)
}

/// # Safety
/// As for [`view`], and no other live reference to `v`'s data may exist.
unsafe fn view_mut<'v>(v: N_Vector, n: usize) -> &'v mut [f64] {
    std::slice::from_raw_parts_mut(crate::vector_ops::parts(v).0, n)
}

/// The solve's [`CallbackData`] behind CVODE's `user_data`; None if none is set.
///
/// # Safety
/// `Integrator::solve` sets user_data to a CallbackData that outlives every CVODE call of the
/// solve and clears it afterwards; the callbacks use the reference only during their call.
unsafe fn callback_data<'d, 'a>(user_data: *mut c_void) -> Option<&'d mut CallbackData<'a>> {
    (user_data as *mut CallbackData<'a>).as_mut()
}

/// CVODE's `CVRhsFn`.
pub(crate) unsafe extern "C" fn rhs(
    t: f64,
    y: N_Vector,
    ydot: N_Vector,
    user_data: *mut c_void,
) -> c_int {
    let Some(data) = callback_data(user_data) else {
        return -1;
    };
    // SAFETY: CVODE passes distinct length-n vectors.
    let n = data.n;
    let (y, ydot) = (view(y, n), view_mut(ydot, n));
    let outcome = catch_unwind(AssertUnwindSafe(|| data.sys.rhs(t, y, &mut *ydot)));
    let code = data.settle(t, "right-hand side", outcome);
    if code == 0 && !data.first_rhs_seen {
        data.first_rhs.copy_from_slice(ydot);
        data.first_rhs_seen = true;
    }
    code
}

/// CVODE's `CVEwtFn`: the error weights w_i = 1 / (rtol·|y_i| + atol_i) of CVODE's own
/// `cvEwtSetSS` / `cvEwtSetSV`, in one pass instead of their five generic vector calls (N_VAbs,
/// N_VScale, N_VAddConst, N_VMin, N_VInv) per step. The same operations in the same order, so
/// the weights are bit for bit CVODE's; with every atol_i > 0 (checked by `Options::validate`)
/// the weights are positive and CVODE's own check of them is skipped there too.
pub(crate) unsafe extern "C" fn error_weights(
    y: N_Vector,
    ewt: N_Vector,
    user_data: *mut c_void,
) -> c_int {
    let Some(data) = callback_data(user_data) else {
        return -1;
    };
    // SAFETY: CVODE passes distinct length-n vectors.
    let n = data.n;
    let (y, w) = (view(y, n), view_mut(ewt, n));
    // One atol for all components, or one each: cycling covers both.
    for ((wi, yi), a) in w.iter_mut().zip(y).zip(data.atol.iter().cycle()) {
        *wi = 1.0 / (data.rtol * yi.abs() + a);
    }
    0
}

/// CVODE's `CVLsJacFn` for a dense SUNMatrix.
pub(crate) unsafe extern "C" fn jacobian(
    t: f64,
    y: N_Vector,
    fy: N_Vector,
    jac: SUNMatrix,
    user_data: *mut c_void,
    _tmp1: N_Vector,
    _tmp2: N_Vector,
    _tmp3: N_Vector,
) -> c_int {
    let Some(data) = callback_data(user_data) else {
        return -1;
    };
    // SAFETY: `jac` is the dense matrix given to CVodeSetLinearSolver (n × n, or the block of a
    // block-diagonal solver), whose column-major data is contiguous.
    let n = data.n;
    let (y, fy) = (view(y, n), view(fy, n));
    let len = SUNDenseMatrix_LData(jac) as usize;
    let jac = std::slice::from_raw_parts_mut(SUNDenseMatrix_Data(jac), len);
    let outcome = catch_unwind(AssertUnwindSafe(|| data.sys.jacobian(t, y, fy, &mut *jac)));
    data.settle(t, "Jacobian", outcome)
}

/// Where the SUNDIALS error handler writes, owned (boxed, so its address is stable) by the
/// Integrator.
pub(crate) type ErrorSink = RefCell<String>;

/// A `SUNErrHandlerFn` that appends SUNDIALS' message to the [`ErrorSink`] in `err_user_data`
/// instead of printing it to stderr as the default handler does.
pub(crate) unsafe extern "C" fn capture_error(
    _line: c_int,
    func: *const c_char,
    _file: *const c_char,
    msg: *const c_char,
    err_code: SUNErrCode,
    err_user_data: *mut c_void,
    _sunctx: SUNContext,
) {
    if err_user_data.is_null() {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: err_user_data is the boxed ErrorSink registered with this context, which the
        // Integrator frees only after the context; the strings are NUL-terminated C strings.
        let sink = &*(err_user_data as *const ErrorSink);
        let text = |p: *const c_char| (!p.is_null()).then(|| CStr::from_ptr(p).to_string_lossy());
        let message = match text(msg) {
            Some(m) => m.trim().to_string(),
            None => text(sundials_sys::SUNGetErrMsg(err_code))
                .map(|m| m.into_owned())
                .unwrap_or_default(),
        };
        if let Ok(mut s) = sink.try_borrow_mut() {
            if !s.is_empty() {
                s.push_str("; ");
            }
            if let Some(f) = text(func) {
                s.push_str(&f);
                s.push_str(": ");
            }
            s.push_str(&message);
        }
    }));
}
