//! A matrix-based SUNLinearSolver for the Newton systems (I − γJ) x = b of small dense
//! problems: the explicit inverse, formed at each setup and applied as one matrix–vector
//! product per solve — or, for a block-diagonal J with one repeated block (a batch of linear
//! systems sharing one matrix), the inverse of the block applied to every block of b.
//!
//! Why not SUNDIALS' dense LU (`SUNLinSol_Dense`): for the 8–14 states of our state equation
//! its solve (`denseGETRS`) cost ~75 ns per call through per-column pointers, with n divisions
//! in the back substitution, and was 8–9 % of a whole simulation — one solve per Newton
//! iteration, i.e. per step, against a setup only every tens of steps (CVODE refactorises when
//! γ has changed by 30 % or after `lsetup_frequency` steps). The inverse moves the O(n³) work
//! into the rare setup and leaves the solve a contiguous, division-free O(n²) product.
//! Accuracy: the inverse of the well-conditioned I − γJ is accurate to a few ulps times its
//! condition number, far below what the modified-Newton iteration (which already uses a stale
//! J) tolerates; CVODE's error test is on the converged corrector, not on the solve.
//!
//! The inverse is formed by Gauss–Jordan elimination with partial pivoting, written out
//! (tested against nalgebra's inverse below) so that setup allocates nothing.

use std::os::raw::{c_int, c_void};

use sundials_sys as sun;
use sundials_sys::{N_Vector, SUNContext, SUNLinearSolver, SUNMatrix};

/// What the solver's `content` points to.
struct Content {
    /// The matrix's (the block's) size.
    n: usize,
    /// How many blocks the vectors hold (1: a plain dense system).
    blocks: usize,
    /// (I − γJ)⁻¹, column-major.
    inverse: Vec<f64>,
    /// Gauss–Jordan workspace: the matrix being reduced, column-major.
    work: Vec<f64>,
    /// Solve workspace, for an aliased x = b.
    rhs: Vec<f64>,
    /// 0, or the 1-based column of a zero pivot at the last setup (as SUNDIALS' dense LU).
    last_flag: sun::sunindextype,
}

/// Inverts the n × n column-major `a` into `inv` in place of the identity, by Gauss–Jordan
/// elimination with partial pivoting; `a` is destroyed. Returns the 1-based column of the
/// first zero (or non-finite) pivot if `a` is singular.
pub(crate) fn invert(n: usize, a: &mut [f64], inv: &mut [f64]) -> Result<(), usize> {
    debug_assert!(a.len() == n * n && inv.len() == n * n);
    inv.fill(0.0);
    for i in 0..n {
        inv[i + i * n] = 1.0;
    }
    for k in 0..n {
        // The largest |a_ik|, i ≥ k, as pivot.
        let mut p = k;
        for i in k + 1..n {
            if a[i + k * n].abs() > a[p + k * n].abs() {
                p = i;
            }
        }
        let pivot = a[p + k * n];
        if pivot == 0.0 || !pivot.is_finite() {
            return Err(k + 1);
        }
        if p != k {
            for j in 0..n {
                a.swap(k + j * n, p + j * n);
                inv.swap(k + j * n, p + j * n);
            }
        }
        let scale = 1.0 / pivot;
        for j in 0..n {
            a[k + j * n] *= scale;
            inv[k + j * n] *= scale;
        }
        for i in 0..n {
            let f = a[i + k * n];
            if i == k || f == 0.0 {
                continue;
            }
            for j in 0..n {
                a[i + j * n] -= f * a[k + j * n];
                inv[i + j * n] -= f * inv[k + j * n];
            }
        }
    }
    Ok(())
}

/// y = A b for the n × n column-major `a`, each y_i summed over j in order.
#[inline]
fn multiply(n: usize, a: &[f64], b: &[f64], y: &mut [f64]) {
    // Up to 16 components the sums run in a local array, which the compiler knows aliases
    // nothing: the column updates then vectorise without a runtime overlap test per column
    // (which had cost more than the arithmetic at n = 8). Same operations, same bits.
    const LOCAL: usize = 16;
    if (1..=LOCAL).contains(&n) {
        let mut acc = [0.0; LOCAL];
        let acc = &mut acc[..n];
        let (last, a) = (n - 1, &a[..n * n]);
        for (bj, col) in b[..last].iter().zip(a.chunks_exact(n)) {
            for (yi, aij) in acc.iter_mut().zip(col) {
                *yi += aij * bj;
            }
        }
        // The last column's update writes y (a separate copy would be a memcpy call).
        let bj = b[last];
        for ((yi, si), aij) in y.iter_mut().zip(acc.iter()).zip(&a[last * n..]) {
            *yi = si + aij * bj;
        }
        return;
    }
    y.fill(0.0);
    for (j, &bj) in b.iter().enumerate() {
        for (yi, aij) in y.iter_mut().zip(&a[j * n..(j + 1) * n]) {
            *yi += aij * bj;
        }
    }
}

/// # Safety
/// `ls` must be a solver made by [`new`].
unsafe fn content<'a>(ls: SUNLinearSolver) -> &'a mut Content {
    &mut *((*ls).content as *mut Content)
}

unsafe extern "C" fn get_type(_ls: SUNLinearSolver) -> sun::SUNLinearSolver_Type {
    sun::SUNLinearSolver_Type_SUNLINEARSOLVER_DIRECT
}

unsafe extern "C" fn get_id(_ls: SUNLinearSolver) -> sun::SUNLinearSolver_ID {
    sun::SUNLinearSolver_ID_SUNLINEARSOLVER_CUSTOM
}

unsafe extern "C" fn initialize(ls: SUNLinearSolver) -> sun::SUNErrCode {
    content(ls).last_flag = 0;
    sun::SUN_SUCCESS
}

/// Inverts the dense matrix CVODE has formed, I − γJ. A singular matrix is a recoverable
/// failure (CVODE retries with a smaller step), as for SUNDIALS' dense LU.
unsafe extern "C" fn setup(ls: SUNLinearSolver, a: SUNMatrix) -> c_int {
    let c = content(ls);
    let n = c.n;
    if sun::SUNDenseMatrix_Rows(a) as usize != n || sun::SUNDenseMatrix_LData(a) as usize != n * n {
        c.last_flag = -1;
        return sun::SUN_ERR_ARG_DIMSMISMATCH;
    }
    c.work.copy_from_slice(std::slice::from_raw_parts(
        sun::SUNDenseMatrix_Data(a),
        n * n,
    ));
    match invert(n, &mut c.work, &mut c.inverse) {
        Ok(()) => {
            c.last_flag = 0;
            0
        }
        Err(column) => {
            c.last_flag = column as sun::sunindextype;
            sun::SUNLS_LUFACT_FAIL as c_int
        }
    }
}

/// x = (I − γJ)⁻¹ b with the inverse of the last setup.
unsafe extern "C" fn solve(
    ls: SUNLinearSolver,
    _a: SUNMatrix,
    x: N_Vector,
    b: N_Vector,
    _tol: f64,
) -> c_int {
    let c = content(ls);
    let n = c.n;
    let bp = crate::vector_ops::parts(b).0;
    let xp = crate::vector_ops::parts(x).0;
    for k in 0..c.blocks {
        // Copy b first: CVODE passes distinct vectors, but a solve into b itself stays correct.
        c.rhs
            .copy_from_slice(std::slice::from_raw_parts(bp.add(k * n) as *const f64, n));
        multiply(
            n,
            &c.inverse,
            &c.rhs,
            std::slice::from_raw_parts_mut(xp.add(k * n), n),
        );
    }
    0
}

unsafe extern "C" fn last_flag(ls: SUNLinearSolver) -> sun::sunindextype {
    content(ls).last_flag
}

unsafe extern "C" fn space(
    ls: SUNLinearSolver,
    lenrw: *mut std::os::raw::c_long,
    leniw: *mut std::os::raw::c_long,
) -> sun::SUNErrCode {
    let n = content(ls).n as std::os::raw::c_long;
    *lenrw = 2 * n * n + n;
    *leniw = 2;
    sun::SUN_SUCCESS
}

unsafe extern "C" fn free(ls: SUNLinearSolver) -> sun::SUNErrCode {
    if ls.is_null() {
        return sun::SUN_SUCCESS;
    }
    if !(*ls).content.is_null() {
        drop(Box::from_raw((*ls).content as *mut Content));
        (*ls).content = std::ptr::null_mut();
    }
    sun::SUNLinSolFreeEmpty(ls);
    sun::SUN_SUCCESS
}

/// A new solver for n × n dense matrices applied to vectors of `blocks` blocks of length n,
/// freed by `SUNLinSolFree` (null if SUNDIALS could not allocate the solver object).
///
/// # Safety
/// `ctx` must be a live SUNContext.
pub(crate) unsafe fn new(n: usize, blocks: usize, ctx: SUNContext) -> SUNLinearSolver {
    let ls = sun::SUNLinSolNewEmpty(ctx);
    if ls.is_null() {
        return ls;
    }
    let content = Box::new(Content {
        n,
        blocks,
        inverse: vec![0.0; n * n],
        work: vec![0.0; n * n],
        rhs: vec![0.0; n],
        last_flag: 0,
    });
    (*ls).content = Box::into_raw(content) as *mut c_void;
    let ops = &mut *(*ls).ops;
    ops.gettype = Some(get_type);
    ops.getid = Some(get_id);
    ops.initialize = Some(initialize);
    ops.setup = Some(setup);
    ops.solve = Some(solve);
    ops.lastflag = Some(last_flag);
    ops.space = Some(space);
    ops.free = Some(free);
    ls
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    #[test]
    fn inverse_matches_nalgebra_and_needs_pivoting() {
        // A zero leading entry forces a row exchange.
        let n = 6;
        let a = DMatrix::from_fn(n, n, |i, j| {
            if i == 0 && j == 0 {
                0.0
            } else {
                ((i * 7 + j * 3) as f64).sin() + if i == j { 2.0 } else { 0.0 }
            }
        });
        let mut work = a.as_slice().to_vec();
        let mut inv = vec![0.0; n * n];
        invert(n, &mut work, &mut inv).unwrap();
        let expected = a.clone().try_inverse().unwrap();
        let got = DMatrix::from_column_slice(n, n, &inv);
        assert!(
            (&got - &expected).amax() < 1e-13 * expected.amax(),
            "{got} vs {expected}"
        );
        let product = &a * &got;
        assert!((product - DMatrix::identity(n, n)).amax() < 1e-13);
        let b: Vec<f64> = (0..n).map(|i| i as f64 - 2.5).collect();
        let mut x = vec![0.0; n];
        multiply(n, &inv, &b, &mut x);
        let r = &a * DMatrix::from_column_slice(n, 1, &x) - DMatrix::from_column_slice(n, 1, &b);
        assert!(r.amax() < 1e-13, "residual {r}");
    }

    /// Both paths of `multiply` (local sums up to n = 16, in place beyond) give each y_i as
    /// the in-order sum over j, bit for bit.
    #[test]
    fn multiply_sums_each_row_in_order() {
        for n in [1, 3, 8, 16, 17, 25] {
            let a: Vec<f64> = (0..n * n).map(|k| ((k * 13) as f64 * 0.37).sin()).collect();
            let b: Vec<f64> = (0..n)
                .map(|j| ((j * 5) as f64 * 0.71).cos() * 1e3)
                .collect();
            let mut y = vec![f64::NAN; n];
            multiply(n, &a, &b, &mut y);
            for (i, yi) in y.iter().enumerate() {
                let sum = (0..n).fold(0.0, |s, j| s + a[i + j * n] * b[j]);
                assert_eq!(yi.to_bits(), sum.to_bits(), "n = {n}, row {i}");
            }
        }
    }

    #[test]
    fn singular_matrix_names_its_zero_pivot() {
        // Third column = first + second.
        let a = [1.0, 2.0, 0.0, 0.0, 1.0, 3.0, 1.0, 3.0, 3.0];
        let mut work = a.to_vec();
        let mut inv = vec![0.0; 9];
        assert_eq!(invert(3, &mut work, &mut inv), Err(3));
        let mut nan = [1.0, f64::NAN, 0.0, 1.0];
        assert!(invert(2, &mut nan, &mut [0.0; 4]).is_err());
    }
}
