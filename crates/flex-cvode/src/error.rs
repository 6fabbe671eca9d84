//! Errors: what a user callback reports to the solver, and what a solve reports to its caller.

use std::os::raw::c_int;

/// What a right-hand-side or Jacobian callback returns when it cannot produce a value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CallbackError {
    /// The point is unusable but a smaller step might avoid it (e.g. a state outside a model's
    /// domain reached by an over-long trial step). CVODE retries the step with a reduced size.
    #[error("recoverable callback error: {0}")]
    Recoverable(String),
    /// The integration cannot continue; the solve stops and reports [`CvodeError::Callback`].
    #[error("fatal callback error: {0}")]
    Fatal(String),
}

/// Why a solve (or building an [`crate::Integrator`]) failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CvodeError {
    /// CVODE itself failed.
    #[error("CVODE failed with {name} ({flag}) at t = {t}: {message}")]
    Solver {
        /// Symbolic name of the CVODE return flag, e.g. `"CV_TOO_MUCH_WORK"`.
        name: &'static str,
        /// The numeric CVODE return flag.
        flag: i32,
        /// The time reached (the last successful internal step), in the system's time unit.
        t: f64,
        /// SUNDIALS' own message, captured by the error handler, plus the last recoverable
        /// callback error if one preceded the failure; empty if neither exists.
        message: String,
    },
    /// A user callback returned [`CallbackError::Fatal`] or panicked.
    #[error("callback failed at t = {t}: {message}")]
    Callback {
        /// The time argument of the failing callback call.
        t: f64,
        /// The callback's own message (for a panic: the panic payload).
        message: String,
    },
    /// Arguments rejected before calling CVODE.
    #[error("invalid input: {0}")]
    InvalidInput(String),
}

/// The symbolic name of a CVODE(S) return flag, as in `cvodes.h`.
///
/// Written out here rather than taken from `CVodeGetReturnFlagName`, which returns a string
/// allocated with `malloc` that the caller would have to free, and not a `&'static str`.
pub fn flag_name(flag: c_int) -> &'static str {
    use sundials_sys as s;
    match flag {
        s::CV_SUCCESS => "CV_SUCCESS",
        s::CV_TSTOP_RETURN => "CV_TSTOP_RETURN",
        s::CV_ROOT_RETURN => "CV_ROOT_RETURN",
        s::CV_WARNING => "CV_WARNING",
        s::CV_TOO_MUCH_WORK => "CV_TOO_MUCH_WORK",
        s::CV_TOO_MUCH_ACC => "CV_TOO_MUCH_ACC",
        s::CV_ERR_FAILURE => "CV_ERR_FAILURE",
        s::CV_CONV_FAILURE => "CV_CONV_FAILURE",
        s::CV_LINIT_FAIL => "CV_LINIT_FAIL",
        s::CV_LSETUP_FAIL => "CV_LSETUP_FAIL",
        s::CV_LSOLVE_FAIL => "CV_LSOLVE_FAIL",
        s::CV_RHSFUNC_FAIL => "CV_RHSFUNC_FAIL",
        s::CV_FIRST_RHSFUNC_ERR => "CV_FIRST_RHSFUNC_ERR",
        s::CV_REPTD_RHSFUNC_ERR => "CV_REPTD_RHSFUNC_ERR",
        s::CV_UNREC_RHSFUNC_ERR => "CV_UNREC_RHSFUNC_ERR",
        s::CV_RTFUNC_FAIL => "CV_RTFUNC_FAIL",
        s::CV_NLS_INIT_FAIL => "CV_NLS_INIT_FAIL",
        s::CV_NLS_SETUP_FAIL => "CV_NLS_SETUP_FAIL",
        s::CV_CONSTR_FAIL => "CV_CONSTR_FAIL",
        s::CV_NLS_FAIL => "CV_NLS_FAIL",
        s::CV_MEM_FAIL => "CV_MEM_FAIL",
        s::CV_MEM_NULL => "CV_MEM_NULL",
        s::CV_ILL_INPUT => "CV_ILL_INPUT",
        s::CV_NO_MALLOC => "CV_NO_MALLOC",
        s::CV_BAD_K => "CV_BAD_K",
        s::CV_BAD_T => "CV_BAD_T",
        s::CV_BAD_DKY => "CV_BAD_DKY",
        s::CV_TOO_CLOSE => "CV_TOO_CLOSE",
        s::CV_VECTOROP_ERR => "CV_VECTOROP_ERR",
        s::CV_NO_QUAD => "CV_NO_QUAD",
        s::CV_QRHSFUNC_FAIL => "CV_QRHSFUNC_FAIL",
        s::CV_FIRST_QRHSFUNC_ERR => "CV_FIRST_QRHSFUNC_ERR",
        s::CV_REPTD_QRHSFUNC_ERR => "CV_REPTD_QRHSFUNC_ERR",
        s::CV_UNREC_QRHSFUNC_ERR => "CV_UNREC_QRHSFUNC_ERR",
        s::CV_NO_SENS => "CV_NO_SENS",
        s::CV_SRHSFUNC_FAIL => "CV_SRHSFUNC_FAIL",
        s::CV_FIRST_SRHSFUNC_ERR => "CV_FIRST_SRHSFUNC_ERR",
        s::CV_REPTD_SRHSFUNC_ERR => "CV_REPTD_SRHSFUNC_ERR",
        s::CV_UNREC_SRHSFUNC_ERR => "CV_UNREC_SRHSFUNC_ERR",
        s::CV_BAD_IS => "CV_BAD_IS",
        s::CV_NO_QUADSENS => "CV_NO_QUADSENS",
        s::CV_QSRHSFUNC_FAIL => "CV_QSRHSFUNC_FAIL",
        s::CV_FIRST_QSRHSFUNC_ERR => "CV_FIRST_QSRHSFUNC_ERR",
        s::CV_REPTD_QSRHSFUNC_ERR => "CV_REPTD_QSRHSFUNC_ERR",
        s::CV_UNREC_QSRHSFUNC_ERR => "CV_UNREC_QSRHSFUNC_ERR",
        s::CV_CONTEXT_ERR => "CV_CONTEXT_ERR",
        s::CV_PROJ_MEM_NULL => "CV_PROJ_MEM_NULL",
        s::CV_PROJFUNC_FAIL => "CV_PROJFUNC_FAIL",
        s::CV_REPTD_PROJFUNC_ERR => "CV_REPTD_PROJFUNC_ERR",
        s::CV_BAD_TINTERP => "CV_BAD_TINTERP",
        s::CV_UNRECOGNIZED_ERR => "CV_UNRECOGNIZED_ERR",
        s::CV_NO_ADJ => "CV_NO_ADJ",
        s::CV_NO_FWD => "CV_NO_FWD",
        s::CV_NO_BCK => "CV_NO_BCK",
        s::CV_BAD_TB0 => "CV_BAD_TB0",
        s::CV_REIFWD_FAIL => "CV_REIFWD_FAIL",
        s::CV_FWD_FAIL => "CV_FWD_FAIL",
        s::CV_GETY_BADT => "CV_GETY_BADT",
        _ => "CV_UNKNOWN_FLAG",
    }
}

/// The symbolic name of a CVODE linear-solver-interface return flag (`CVLS_*`, as returned by
/// `CVodeSetLinearSolver` and `CVodeSetJacFn`), whose values overlap the `CV_*` ones.
pub fn ls_flag_name(flag: c_int) -> &'static str {
    use sundials_sys as s;
    match flag {
        0 => "CVLS_SUCCESS",
        s::CVLS_MEM_NULL => "CVLS_MEM_NULL",
        s::CVLS_LMEM_NULL => "CVLS_LMEM_NULL",
        s::CVLS_ILL_INPUT => "CVLS_ILL_INPUT",
        s::CVLS_MEM_FAIL => "CVLS_MEM_FAIL",
        s::CVLS_PMEM_NULL => "CVLS_PMEM_NULL",
        s::CVLS_JACFUNC_UNRECVR => "CVLS_JACFUNC_UNRECVR",
        s::CVLS_JACFUNC_RECVR => "CVLS_JACFUNC_RECVR",
        s::CVLS_SUNMAT_FAIL => "CVLS_SUNMAT_FAIL",
        s::CVLS_SUNLS_FAIL => "CVLS_SUNLS_FAIL",
        _ => "CVLS_UNKNOWN_FLAG",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flag_names_match_the_header_constants() {
        assert_eq!(
            flag_name(sundials_sys::CV_TOO_MUCH_WORK),
            "CV_TOO_MUCH_WORK"
        );
        assert_eq!(flag_name(-4), "CV_CONV_FAILURE");
        assert_eq!(flag_name(-8), "CV_RHSFUNC_FAIL");
        assert_eq!(flag_name(12345), "CV_UNKNOWN_FLAG");
    }
}
