//! The owner of all SUNDIALS objects, and the solve loop.

use std::os::raw::{c_int, c_long, c_void};
use std::ptr;

use sundials_sys as sun;
use sundials_sys::{N_Vector, SUNContext, SUNLinearSolver, SUNMatrix, SUNNonlinearSolver};

use crate::callbacks::{self, CallbackData, ErrorSink};
use crate::error::{flag_name, ls_flag_name};
use crate::{dense_inverse, vector_ops, LinearSolver};
use crate::{AbsTol, CvodeError, Method, OdeSystem, Options, Solution, Stats};

/// A CVODE(S) solver for systems of one dimension, reusable across solves.
///
/// Owns the SUNContext, the N_Vectors, the dense SUNMatrix and SUNLinearSolver (BDF) or the
/// fixed-point SUNNonlinearSolver (Adams) and the CVODE memory; `Drop` frees them, CVODE memory
/// first and the context last. A second [`Integrator::solve`] reinitialises CVODE
/// (`CVodeReInit`) instead of reallocating, and gives the same result as a fresh integrator.
///
/// SUNDIALS' error messages are captured into the returned [`CvodeError`] instead of being
/// printed, and its "t + h = t" warnings are switched off (a step that small ends in an error
/// anyway).
pub struct Integrator {
    dim: usize,
    options: Options,
    ctx: SUNContext,
    mem: *mut c_void,
    /// The state CVODE integrates; also the template for every vector CVODE clones.
    y: N_Vector,
    /// ẏ and ÿ at each step (from the Nordsieck array and `CVodeGetDky`).
    dky: N_Vector,
    ddky: N_Vector,
    /// ẏ from zn[1]/h instead of `CVodeGetDky(t, 1)` (always, but for the test that compares
    /// the two).
    dky_from_nordsieck: bool,
    /// The absolute tolerance: one entry, or one per component (what
    /// `callbacks::error_weights` reads through the solve's CallbackData).
    atol: Vec<f64>,
    matrix: SUNMatrix,
    linsol: SUNLinearSolver,
    nls: SUNNonlinearSolver,
    /// Boxed so the address registered with SUNContext_PushErrHandler stays valid when the
    /// Integrator moves; dropped after the context (fields drop after `Drop::drop`).
    errors: Box<ErrorSink>,
    /// Receives f(t0, y0) during each solve (kept to avoid allocating it per solve).
    first_rhs: Vec<f64>,
    /// Stored points of the longest successful solve so far: the next solution reserves that
    /// much (plus a margin), since repeated solves of one problem take similar step counts and
    /// growing by doubling would copy the whole record about log2(points) times.
    points_hint: usize,
    /// A solution handed back by [`Integrator::recycle`], whose storage the next solve reuses.
    spare: Option<Solution>,
}

// SAFETY: every SUNDIALS object here is serial, owned by this Integrator alone and used only
// through `&mut self`; none is tied to the thread that created it.
unsafe impl Send for Integrator {}

impl std::fmt::Debug for Integrator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Integrator")
            .field("dim", &self.dim)
            .field("options", &self.options)
            .finish_non_exhaustive()
    }
}

fn setup_error(name: &'static str, flag: i32, message: String) -> CvodeError {
    CvodeError::Solver {
        name,
        flag,
        t: f64::NAN,
        message,
    }
}

impl Integrator {
    /// Allocates and configures CVODE for systems of dimension `dim` (≥ 1).
    ///
    /// Errors: [`CvodeError::InvalidInput`] for a zero dimension or invalid options;
    /// [`CvodeError::Solver`] (with `t` = NaN) if SUNDIALS fails to allocate or configure.
    pub fn new(dim: usize, options: Options) -> Result<Self, CvodeError> {
        if dim == 0 {
            return Err(CvodeError::InvalidInput(
                "dimension must be at least 1".into(),
            ));
        }
        let n = sun::sunindextype::try_from(dim)
            .map_err(|_| CvodeError::InvalidInput(format!("dimension {dim} too large")))?;
        options.validate(dim)?;
        let atol = match &options.atol {
            AbsTol::Scalar(a) => vec![*a],
            AbsTol::PerComponent(v) => v.clone(),
        };
        let mut it = Integrator {
            dim,
            options,
            ctx: ptr::null_mut(),
            mem: ptr::null_mut(),
            y: ptr::null_mut(),
            dky: ptr::null_mut(),
            ddky: ptr::null_mut(),
            dky_from_nordsieck: true,
            atol,
            matrix: ptr::null_mut(),
            linsol: ptr::null_mut(),
            nls: ptr::null_mut(),
            errors: Box::new(ErrorSink::default()),
            first_rhs: vec![0.0; dim],
            points_hint: 0,
            spare: None,
        };
        // On any early return `it` is dropped, freeing whatever was allocated so far.
        unsafe { it.configure(n)? };
        Ok(it)
    }

    /// # Safety
    /// Called once, from `new`, on an Integrator whose handles are all null.
    unsafe fn configure(&mut self, n: sun::sunindextype) -> Result<(), CvodeError> {
        let code = sun::SUNContext_Create(sun::SUN_COMM_NULL, &mut self.ctx);
        self.check_sun(code, "SUNContext_Create")?;
        // Replace the default handler (which prints to stderr) by one that records the message.
        let code = sun::SUNContext_ClearErrHandlers(self.ctx);
        self.check_sun(code, "SUNContext_ClearErrHandlers")?;
        let sink = &*self.errors as *const ErrorSink as *mut c_void;
        let code = sun::SUNContext_PushErrHandler(self.ctx, Some(callbacks::capture_error), sink);
        self.check_sun(code, "SUNContext_PushErrHandler")?;

        self.y = self.non_null(sun::N_VNew_Serial(n, self.ctx), "N_VNew_Serial")?;
        // Before any clone, so that CVODE's work vectors (all clones of y) and the
        // CVodeGetDky outputs inherit the fast paths.
        vector_ops::install(self.y);
        self.dky = self.non_null(sun::N_VClone(self.y), "N_VClone")?;
        self.ddky = self.non_null(sun::N_VClone(self.y), "N_VClone")?;
        sun::N_VConst(0.0, self.y);

        let lmm = match self.options.method {
            Method::Bdf => sun::CV_BDF,
            Method::Adams | Method::AdamsNewton => sun::CV_ADAMS,
        };
        self.mem = self.non_null(sun::CVodeCreate(lmm, self.ctx), "CVodeCreate")?;
        // Tolerances and solvers can only be attached after CVodeInit; each solve re-inits.
        self.check(
            sun::CVodeInit(self.mem, Some(callbacks::rhs), 0.0, self.y),
            "CVodeInit",
        )?;
        // The tolerances reach the weights through `callbacks::error_weights` and the solve's
        // CallbackData (validated: rtol > 0, every atol > 0, the right length).
        self.check(
            sun::CVodeWFtolerances(self.mem, Some(callbacks::error_weights)),
            "CVodeWFtolerances",
        )?;
        match self.options.method {
            Method::Bdf | Method::AdamsNewton => {
                // `validate` checked that a block divides the dimension.
                let size = self.options.linear_solver.matrix_size(self.dim);
                let nm = size as sun::sunindextype;
                self.matrix =
                    self.non_null(sun::SUNDenseMatrix(nm, nm, self.ctx), "SUNDenseMatrix")?;
                self.linsol = match self.options.linear_solver {
                    LinearSolver::DenseInverse => self.non_null(
                        dense_inverse::new(self.dim, 1, self.ctx),
                        "SUNLinSolNewEmpty",
                    )?,
                    LinearSolver::BlockDiagonal { block } => self.non_null(
                        dense_inverse::new(block, self.dim / block, self.ctx),
                        "SUNLinSolNewEmpty",
                    )?,
                    LinearSolver::DenseLu => self.non_null(
                        sun::SUNLinSol_Dense(self.y, self.matrix, self.ctx),
                        "SUNLinSol_Dense",
                    )?,
                };
                let flag = sun::CVodeSetLinearSolver(self.mem, self.linsol, self.matrix);
                self.check_ls(flag, "CVodeSetLinearSolver")?;
                let flag = sun::CVodeSetJacFn(self.mem, Some(callbacks::jacobian));
                self.check_ls(flag, "CVodeSetJacFn")?;
                // `validate` bounded both by i32::MAX, so the casts are exact.
                if let Some(k) = self.options.jac_eval_frequency {
                    let flag = sun::CVodeSetJacEvalFrequency(self.mem, k as c_long);
                    self.check_ls(flag, "CVodeSetJacEvalFrequency")?;
                }
                if let Some(k) = self.options.lsetup_frequency {
                    let flag = sun::CVodeSetLSetupFrequency(self.mem, k as c_long);
                    self.check(flag, "CVodeSetLSetupFrequency")?;
                }
            }
            Method::Adams => {
                // m = 0: plain fixed-point iteration, no Anderson acceleration.
                self.nls = self.non_null(
                    sun::SUNNonlinSol_FixedPoint(self.y, 0, self.ctx),
                    "SUNNonlinSol_FixedPoint",
                )?;
                self.check(
                    sun::CVodeSetNonlinearSolver(self.mem, self.nls),
                    "CVodeSetNonlinearSolver",
                )?;
            }
        }
        if let Some(q) = self.options.max_order {
            // `validate` bounded q by 12.
            self.check(sun::CVodeSetMaxOrd(self.mem, q as c_int), "CVodeSetMaxOrd")?;
        }
        if let Some(h) = self.options.max_step {
            self.check(sun::CVodeSetMaxStep(self.mem, h), "CVodeSetMaxStep")?;
        }
        // CVODE's own step limit counts per CVode call, i.e. one step in CV_ONE_STEP mode; the
        // solve loop enforces `max_steps` itself. Negative: never print the "t + h = t" warning.
        self.check(
            sun::CVodeSetMaxHnilWarns(self.mem, -1),
            "CVodeSetMaxHnilWarns",
        )?;
        Ok(())
    }

    /// The dimension this integrator was built for.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Hands back a solution no longer needed, so that the next [`Integrator::solve`] records
    /// into its storage instead of allocating (for large systems, such as a batch of forward
    /// sensitivities, fresh pages cost more than the stores themselves).
    pub fn recycle(&mut self, solution: Solution) {
        self.spare = Some(solution);
    }

    /// The options this integrator was built with.
    pub fn options(&self) -> &Options {
        &self.options
    }

    /// Integrates `sys` from (t0, y0) to `t_end`, recording every internal step.
    ///
    /// `t_end < t0` integrates backward in time. CVODE runs in `CV_ONE_STEP` mode with
    /// `CVodeSetStopTime(t_end)`, so no step passes `t_end` and the last stored time is exactly
    /// `t_end`. Times are in the system's time unit.
    ///
    /// Errors: [`CvodeError::InvalidInput`] if `sys.dim()` or `y0.len()` differs from
    /// [`Integrator::dim`], y0 or a time is not finite, or `t_end == t0`;
    /// [`CvodeError::Callback`] if a callback returned [`crate::CallbackError::Fatal`] or
    /// panicked; [`CvodeError::Solver`] for CVODE failures, including `CV_TOO_MUCH_WORK` after
    /// [`Options::max_steps`] steps.
    pub fn solve<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t0: f64,
        y0: &[f64],
        t_end: f64,
    ) -> Result<Solution, CvodeError> {
        self.validate_problem(sys.dim(), t0, y0, t_end)?;
        let mut first_rhs = std::mem::take(&mut self.first_rhs);
        let atol = std::mem::take(&mut self.atol);
        let mut data = CallbackData {
            sys,
            n: self.dim,
            first_rhs: &mut first_rhs,
            first_rhs_seen: false,
            fatal: None,
            last_recoverable: None,
            rtol: self.options.rtol,
            atol: &atol,
        };
        // SAFETY: `data` lives until after the user-data pointer is cleared below.
        let result = unsafe {
            let result = self.run(&mut data as *mut CallbackData, t0, y0, t_end);
            sun::CVodeSetUserData(self.mem, ptr::null_mut());
            result
        };
        self.first_rhs = first_rhs;
        self.atol = atol;
        result
    }

    fn validate_problem(
        &self,
        sys_dim: usize,
        t0: f64,
        y0: &[f64],
        t_end: f64,
    ) -> Result<(), CvodeError> {
        let bad = |m: String| Err(CvodeError::InvalidInput(m));
        if sys_dim != self.dim {
            return bad(format!(
                "system dimension {sys_dim}, integrator dimension {}",
                self.dim
            ));
        }
        if y0.len() != self.dim {
            return bad(format!(
                "y0 has length {}, the system has dimension {}",
                y0.len(),
                self.dim
            ));
        }
        if let Some((i, v)) = y0.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return bad(format!("y0[{i}] = {v} is not finite"));
        }
        if !(t0.is_finite() && t_end.is_finite()) {
            return bad(format!(
                "times must be finite, got t0 = {t0}, t_end = {t_end}"
            ));
        }
        if t_end == t0 {
            return bad(format!("t_end equals t0 = {t0}: empty interval"));
        }
        Ok(())
    }

    /// # Safety
    /// `data` must be valid and stay alive until the caller clears CVODE's user-data pointer.
    /// It is a raw pointer, and is only dereferenced briefly between CVODE calls, because the
    /// callbacks reach the same object through CVODE's copy of it: holding a `&mut` across
    /// those calls would alias theirs.
    unsafe fn run(
        &mut self,
        data: *mut CallbackData,
        t0: f64,
        y0: &[f64],
        t_end: f64,
    ) -> Result<Solution, CvodeError> {
        let n = self.dim;
        self.errors.borrow_mut().clear();
        std::slice::from_raw_parts_mut(sun::N_VGetArrayPointer(self.y), n).copy_from_slice(y0);
        self.check(sun::CVodeReInit(self.mem, t0, self.y), "CVodeReInit")?;
        // After ReInit: SetStopTime rejects a stop time behind the last step of a previous solve.
        self.check(sun::CVodeSetStopTime(self.mem, t_end), "CVodeSetStopTime")?;
        let direction = (t_end - t0).signum();
        let hin = self.options.init_step.map_or(0.0, |h| direction * h);
        self.check(sun::CVodeSetInitStep(self.mem, hin), "CVodeSetInitStep")?;
        self.check(
            sun::CVodeSetUserData(self.mem, data as *mut c_void),
            "CVodeSetUserData",
        )?;

        // A 1/8 margin covers the step-count changes between an optimiser's iterations; beyond
        // it the Vecs double once.
        let hint = self.points_hint + self.points_hint / 8;
        let mut solution = match self.spare.take() {
            Some(mut s) => {
                s.reset(n, hint);
                s
            }
            None => Solution::with_capacity(n, hint),
        };
        let mut steps = 0usize;
        let mut t_reached = t0;
        loop {
            if steps == self.options.max_steps {
                let mut message = format!(
                    "max_steps = {} internal steps taken before reaching t_end = {t_end}",
                    self.options.max_steps
                );
                append_recoverable(&mut message, &*data);
                return Err(CvodeError::Solver {
                    name: flag_name(sun::CV_TOO_MUCH_WORK),
                    flag: sun::CV_TOO_MUCH_WORK,
                    t: t_reached,
                    message,
                });
            }
            let mut tret = t_reached;
            let flag = sun::CVode(self.mem, t_end, self.y, &mut tret, sun::CV_ONE_STEP);
            if flag < 0 {
                return Err(self.step_failure(flag, data));
            }
            steps += 1;
            if steps == 1 {
                // The first CVode call evaluated f(t0, y0) before stepping.
                if !(*data).first_rhs_seen {
                    return Err(setup_error(
                        "CV_UNRECOGNIZED_ERR",
                        sun::CV_UNRECOGNIZED_ERR,
                        "CVODE took a step without evaluating f(t0, y0)".into(),
                    ));
                }
                solution.push(t0, y0, (*data).first_rhs, None);
            }
            self.first_derivative_at_step(tret)?;
            let mut order: c_int = 0;
            self.check_at(
                sun::CVodeGetLastOrder(self.mem, &mut order),
                "CVodeGetLastOrder",
                tret,
            )?;
            // An order-1 polynomial has no second derivative (CVodeGetDky would say CV_BAD_K).
            let has_second = order >= 2;
            if has_second {
                self.check_at(
                    sun::CVodeGetDky(self.mem, tret, 2, self.ddky),
                    "CVodeGetDky",
                    tret,
                )?;
            }
            let y = std::slice::from_raw_parts(sun::N_VGetArrayPointer(self.y), n);
            let ydot = std::slice::from_raw_parts(sun::N_VGetArrayPointer(self.dky), n);
            let yddot = std::slice::from_raw_parts(sun::N_VGetArrayPointer(self.ddky), n);
            // A step below the roundoff of t (t + h == t) leaves t unchanged; storing it would
            // give the dense output a zero-length interval.
            if tret != t_reached {
                solution.push(tret, y, ydot, has_second.then_some(yddot));
            }
            t_reached = tret;
            if flag == sun::CV_TSTOP_RETURN || tret == t_end {
                break;
            }
        }
        solution.set_stats(self.stats()?);
        self.points_hint = self.points_hint.max(solution.len());
        Ok(solution)
    }

    /// ẏ at the end of the step just taken (time `t`), into `self.dky`.
    ///
    /// `CVodeGetDky(t, 1)` at a step's end reduces to zn[1]·(1/h), the Nordsieck array's
    /// first-derivative column over the step size (zn[j] = hʲ y⁽ʲ⁾/j!), but costs ~550
    /// instructions a step for its checks and its coefficient loops over all q columns (3 % of
    /// a simulation). The column and h are read through CVODE's public getters instead and the
    /// product formed here: the same operations, so the same bits (tested against
    /// `CVodeGetDky` below). h is the step just taken: CVODE rescales zn to a new step size
    /// only when the next step begins.
    ///
    /// # Safety
    /// Called in a solve, after a successful `CVode` step.
    unsafe fn first_derivative_at_step(&mut self, t: f64) -> Result<(), CvodeError> {
        if !self.dky_from_nordsieck {
            return self.check_at(sun::CVodeGetDky(self.mem, t, 1, self.dky), "CVodeGetDky", t);
        }
        let (mut tcur, mut gamma, mut rl1) = (0.0, 0.0, 0.0);
        let (mut ypred, mut yn, mut fn_, mut zn1): (N_Vector, N_Vector, N_Vector, N_Vector) = (
            ptr::null_mut(),
            ptr::null_mut(),
            ptr::null_mut(),
            ptr::null_mut(),
        );
        let mut user_data: *mut c_void = ptr::null_mut();
        self.check_at(
            sun::CVodeGetNonlinearSystemData(
                self.mem,
                &mut tcur,
                &mut ypred,
                &mut yn,
                &mut fn_,
                &mut gamma,
                &mut rl1,
                &mut zn1,
                &mut user_data,
            ),
            "CVodeGetNonlinearSystemData",
            t,
        )?;
        let mut h = 0.0;
        self.check_at(
            sun::CVodeGetLastStep(self.mem, &mut h),
            "CVodeGetLastStep",
            t,
        )?;
        // As CVodeGetDky scales: by SUNRpowerI(h, −1) = 1/h.
        let r = 1.0 / h;
        let n = self.dim;
        let zn1 = std::slice::from_raw_parts(sun::N_VGetArrayPointer(zn1), n);
        let dky = std::slice::from_raw_parts_mut(sun::N_VGetArrayPointer(self.dky), n);
        for (d, z) in dky.iter_mut().zip(zn1) {
            *d = z * r;
        }
        Ok(())
    }

    /// The error for a negative flag from `CVode`: the callback's own error if one was fatal.
    unsafe fn step_failure(&self, flag: c_int, data: *mut CallbackData) -> CvodeError {
        if let Some(f) = (*data).fatal.take() {
            return CvodeError::Callback {
                t: f.t,
                message: f.message,
            };
        }
        let mut t = f64::NAN;
        sun::CVodeGetCurrentTime(self.mem, &mut t);
        let mut message = std::mem::take(&mut *self.errors.borrow_mut());
        append_recoverable(&mut message, &*data);
        CvodeError::Solver {
            name: flag_name(flag),
            flag,
            t,
            message,
        }
    }

    unsafe fn stats(&self) -> Result<Stats, CvodeError> {
        let get = |f: unsafe extern "C" fn(*mut c_void, *mut c_long) -> c_int, what: &str| {
            let mut v: c_long = 0;
            self.check(f(self.mem, &mut v), what)?;
            Ok::<usize, CvodeError>(usize::try_from(v).unwrap_or(0))
        };
        let jac_evals = match self.options.method {
            Method::Bdf | Method::AdamsNewton => {
                let mut v: c_long = 0;
                self.check_ls(
                    sun::CVodeGetNumJacEvals(self.mem, &mut v),
                    "CVodeGetNumJacEvals",
                )?;
                usize::try_from(v).unwrap_or(0)
            }
            Method::Adams => 0,
        };
        Ok(Stats {
            steps: get(sun::CVodeGetNumSteps, "CVodeGetNumSteps")?,
            rhs_evals: get(sun::CVodeGetNumRhsEvals, "CVodeGetNumRhsEvals")?,
            jac_evals,
            error_test_failures: get(sun::CVodeGetNumErrTestFails, "CVodeGetNumErrTestFails")?,
            nonlinear_failures: get(sun::CVodeGetNumStepSolveFails, "CVodeGetNumStepSolveFails")?,
        })
    }

    fn captured(&self, what: &str) -> String {
        let msg = std::mem::take(&mut *self.errors.borrow_mut());
        if msg.is_empty() {
            what.to_string()
        } else {
            format!("{what}: {msg}")
        }
    }

    fn check_at(&self, flag: c_int, what: &str, t: f64) -> Result<(), CvodeError> {
        if flag < 0 {
            return Err(CvodeError::Solver {
                name: flag_name(flag),
                flag,
                t,
                message: self.captured(what),
            });
        }
        Ok(())
    }

    fn check(&self, flag: c_int, what: &str) -> Result<(), CvodeError> {
        self.check_at(flag, what, f64::NAN)
    }

    fn check_ls(&self, flag: c_int, what: &str) -> Result<(), CvodeError> {
        if flag < 0 {
            return Err(setup_error(ls_flag_name(flag), flag, self.captured(what)));
        }
        Ok(())
    }

    fn check_sun(&self, code: sun::SUNErrCode, what: &str) -> Result<(), CvodeError> {
        if code != 0 {
            // SAFETY: SUNGetErrMsg returns a static NUL-terminated string for any code.
            let text = unsafe { std::ffi::CStr::from_ptr(sun::SUNGetErrMsg(code)) };
            return Err(setup_error(
                "SUN_ERR",
                code,
                format!("{what}: {}", text.to_string_lossy()),
            ));
        }
        Ok(())
    }

    fn non_null<T>(&self, p: *mut T, what: &str) -> Result<*mut T, CvodeError> {
        if p.is_null() {
            return Err(setup_error(
                flag_name(sun::CV_MEM_FAIL),
                sun::CV_MEM_FAIL,
                self.captured(&format!("{what} returned NULL")),
            ));
        }
        Ok(p)
    }
}

/// Adds the last recoverable callback error, if any, to a failure message: recoverable errors
/// that CVODE could not step around are usually the cause of the failure.
fn append_recoverable(message: &mut String, data: &CallbackData) {
    if let Some(r) = &data.last_recoverable {
        if !message.is_empty() {
            message.push_str("; ");
        }
        message.push_str(&format!(
            "last recoverable callback error at t = {}: {}",
            r.t, r.message
        ));
    }
}

impl Drop for Integrator {
    fn drop(&mut self) {
        // SAFETY: each handle is null or owned by self and freed exactly once; CVODE memory goes
        // first because it refers to the solvers and vectors, the context last because every
        // other object refers to it.
        unsafe {
            if !self.mem.is_null() {
                sun::CVodeFree(&mut self.mem);
            }
            if !self.nls.is_null() {
                sun::SUNNonlinSolFree(self.nls);
            }
            if !self.linsol.is_null() {
                sun::SUNLinSolFree(self.linsol);
            }
            if !self.matrix.is_null() {
                sun::SUNMatDestroy(self.matrix);
            }
            for v in [self.y, self.dky, self.ddky] {
                if !v.is_null() {
                    sun::N_VDestroy(v);
                }
            }
            if !self.ctx.is_null() {
                sun::SUNContext_Free(&mut self.ctx);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::CallbackError;

    /// A damped, driven 3-state system whose solution keeps every Nordsieck column busy.
    struct Driven;

    impl OdeSystem for Driven {
        fn dim(&self) -> usize {
            3
        }
        fn rhs(&mut self, t: f64, y: &[f64], ydot: &mut [f64]) -> Result<(), CallbackError> {
            ydot[0] = y[1];
            ydot[1] = -40.0 * y[0] - 0.3 * y[1] + (3.0 * t).sin() + y[2] * y[2];
            ydot[2] = -2.0 * y[2] + 0.1 * y[0];
            Ok(())
        }
        fn jacobian(
            &mut self,
            _t: f64,
            y: &[f64],
            _fy: &[f64],
            jac: &mut [f64],
        ) -> Result<(), CallbackError> {
            // Column-major.
            jac.copy_from_slice(&[0.0, -40.0, 0.1, 1.0, -0.3, 0.0, 0.0, 2.0 * y[2], -2.0]);
            Ok(())
        }
    }

    /// ẏ recorded from zn[1]/h equals CVODE's own `CVodeGetDky(t, 1)` at every step, bit for
    /// bit up to the sign of a zero, for each method and both directions of time.
    #[test]
    fn first_derivative_from_the_nordsieck_array_is_cvodes_own() {
        for method in [Method::AdamsNewton, Method::Bdf, Method::Adams] {
            for (t0, t1) in [(0.0, 4.0), (4.0, 0.0)] {
                let solve = |from_nordsieck: bool| {
                    let mut it = Integrator::new(3, Options::new(method, 1e-9, 1e-11)).unwrap();
                    it.dky_from_nordsieck = from_nordsieck;
                    it.solve(&mut Driven, t0, &[1.0, 0.0, 0.5], t1).unwrap()
                };
                let (ours, theirs) = (solve(true), solve(false));
                assert_eq!(ours.times(), theirs.times(), "{method:?}");
                assert!(ours.len() > 100, "{method:?}: {} steps", ours.len());
                for k in 0..ours.len() {
                    for (a, b) in ours.derivative(k).iter().zip(theirs.derivative(k)) {
                        assert!(
                            a.to_bits() == b.to_bits() || (*a == 0.0 && *b == 0.0),
                            "{method:?} from {t0}, step {k}: {a:e} vs {b:e}"
                        );
                    }
                }
            }
        }
    }
}
