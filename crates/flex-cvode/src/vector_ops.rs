//! Rust fast paths for the serial N_Vector operations CVODE calls most.
//!
//! CVODE's Adams predictor applies the Nordsieck array's Pascal-triangle update as q(q+1)/2
//! separate `N_VLinearSum(1, zₖ₋₁, 1, zₖ, zₖ₋₁)` calls (28 per step at order 7), and for the
//! 4–14 components of our state equation each call is mostly call overhead: the generic
//! wrapper, the serial implementation's chain of special-case tests, and a second call into
//! its private `Vaxpy_Serial`. [`install`] replaces the serial vector's `nvlinearsum` by
//! [`linear_sum`], which does the in-place cases CVODE uses (z = x or z = y) in one loop and
//! hands every other case to SUNDIALS' own `N_VLinearSum_Serial`; `nvscale` likewise by
//! [`scale`], and `nvwrmsnorm` (the norm of the error and convergence tests) by [`wrms_norm`]. Hand-written because
//! SUNDIALS has no cheaper entry point for this; the loops repeat `Vaxpy_Serial`'s operations in
//! the same order, so results are bit for bit those of the library (tested against it in
//! `tests`).

use sundials_sys as sun;
use sundials_sys::N_Vector;

/// Data pointer and length of a serial N_Vector.
///
/// # Safety
/// `v` must be a live serial N_Vector.
#[inline(always)]
pub(crate) unsafe fn parts(v: N_Vector) -> (*mut f64, usize) {
    let content = (*v).content as *const sun::_N_VectorContent_Serial;
    // A serial vector's length is never negative.
    ((*content).data, (*content).length as usize)
}

/// y ← a·x + y over n components, as SUNDIALS' `Vaxpy_Serial` computes it (including its
/// a = ±1 cases, which skip the multiplication). Raw pointers because CVODE may pass x = y.
///
/// # Safety
/// x and y must be valid for n reads / n reads and writes.
#[inline(always)]
unsafe fn axpy(a: f64, x: *const f64, y: *mut f64, n: usize) {
    if a == 1.0 {
        for i in 0..n {
            *y.add(i) += *x.add(i);
        }
    } else if a == -1.0 {
        for i in 0..n {
            *y.add(i) -= *x.add(i);
        }
    } else {
        for i in 0..n {
            *y.add(i) += a * *x.add(i);
        }
    }
}

/// z ← a·x + b·y, SUNDIALS' `N_VLinearSum_Serial` with its two in-place axpy cases inlined.
///
/// # Safety
/// Called by SUNDIALS with live serial vectors of one length.
pub(crate) unsafe extern "C" fn linear_sum(a: f64, x: N_Vector, b: f64, y: N_Vector, z: N_Vector) {
    // The same tests in the same order as N_VLinearSum_Serial.
    if b == 1.0 && z == y {
        let (xd, n) = parts(x);
        axpy(a, xd, parts(y).0, n);
    } else if a == 1.0 && z == x {
        let (yd, n) = parts(y);
        axpy(b, yd, parts(x).0, n);
    } else {
        sun::N_VLinearSum_Serial(a, x, b, y, z);
    }
}

/// z ← c·x, SUNDIALS' `N_VScale_Serial` with its in-place case (z = x, which CVODE's step-size
/// rescaling of the Nordsieck array uses) inlined.
///
/// # Safety
/// Called by SUNDIALS with live serial vectors of one length.
pub(crate) unsafe extern "C" fn scale(c: f64, x: N_Vector, z: N_Vector) {
    if z == x {
        let (xd, n) = parts(x);
        for i in 0..n {
            *xd.add(i) *= c;
        }
    } else {
        sun::N_VScale_Serial(c, x, z);
    }
}

/// sqrt((1/n) Σ (x_i w_i)²), SUNDIALS' `N_VWrmsNorm_Serial` (the norm of every error and
/// convergence test, 2–4 per step) without its inner call: the same products and the same
/// summation order, so the same bits.
///
/// # Safety
/// Called by SUNDIALS with live serial vectors of one length.
pub(crate) unsafe extern "C" fn wrms_norm(x: N_Vector, w: N_Vector) -> f64 {
    let (xd, n) = parts(x);
    let wd = parts(w).0;
    let mut sum = 0.0;
    for i in 0..n {
        let p = *xd.add(i) * *wd.add(i);
        sum += p * p;
    }
    (sum / n as f64).sqrt()
}

/// Installs the fast paths on serial vector `v`; vectors cloned from it afterwards
/// (`N_VClone`, which CVODE uses for all its work vectors) inherit them.
///
/// # Safety
/// `v` must be a live serial N_Vector.
pub(crate) unsafe fn install(v: N_Vector) {
    (*(*v).ops).nvlinearsum = Some(linear_sum);
    (*(*v).ops).nvscale = Some(scale);
    (*(*v).ops).nvwrmsnorm = Some(wrms_norm);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every case of N_VLinearSum and N_VScale, and N_VWrmsNorm: the fast paths against
    /// SUNDIALS' own, bit for bit.
    #[test]
    fn fast_paths_match_the_serial_vector_bit_for_bit() {
        unsafe {
            let mut ctx: sun::SUNContext = std::ptr::null_mut();
            assert_eq!(sun::SUNContext_Create(sun::SUN_COMM_NULL, &mut ctx), 0);
            let n = 7;
            let new = |seed: f64| {
                let v = sun::N_VNew_Serial(n as sun::sunindextype, ctx);
                let (d, _) = parts(v);
                for i in 0..n {
                    *d.add(i) = (seed * (i as f64 + 1.3)).sin() * 10f64.powi(i as i32 - 3);
                }
                v
            };
            let read = |v: N_Vector| std::slice::from_raw_parts(parts(v).0, n).to_vec();
            let coefficients = [1.0, -1.0, 0.0, 0.3, -2.7, 1e-9];
            let bits = |v: &(Vec<f64>, Vec<f64>, Vec<f64>)| {
                [&v.0, &v.1, &v.2].map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
            };
            // (x, y, z) aliasing patterns: z = x, z = y, x = y = z, all distinct.
            for pattern in 0..4 {
                for &a in &coefficients {
                    for &b in &coefficients {
                        let run =
                            |op: unsafe extern "C" fn(f64, N_Vector, f64, N_Vector, N_Vector)| {
                                let (x, y, z) = (new(0.7), new(1.9), new(3.1));
                                let (xa, ya, za) = match pattern {
                                    0 => (x, y, x),
                                    1 => (x, y, y),
                                    2 => (x, x, x),
                                    _ => (x, y, z),
                                };
                                op(a, xa, b, ya, za);
                                let out = (read(x), read(y), read(z));
                                for v in [x, y, z] {
                                    sun::N_VDestroy(v);
                                }
                                out
                            };
                        let ours = run(linear_sum);
                        let theirs = run(sun::N_VLinearSum_Serial);
                        assert_eq!(
                            bits(&ours),
                            bits(&theirs),
                            "pattern {pattern}, a = {a}, b = {b}"
                        );
                    }
                }
            }
            for in_place in [true, false] {
                for &c in &coefficients {
                    let run = |op: unsafe extern "C" fn(f64, N_Vector, N_Vector)| {
                        let (x, z) = (new(0.7), new(3.1));
                        op(c, x, if in_place { x } else { z });
                        let out = (read(x), read(z), Vec::new());
                        sun::N_VDestroy(x);
                        sun::N_VDestroy(z);
                        out
                    };
                    let (ours, theirs) = (run(scale), run(sun::N_VScale_Serial));
                    assert_eq!(bits(&ours), bits(&theirs), "in place {in_place}, c = {c}");
                }
            }
            for seed in [0.3, 1.7, 40.0] {
                let (x, w) = (new(seed), new(seed + 0.5));
                let (ours, theirs) = (wrms_norm(x, w), sun::N_VWrmsNorm_Serial(x, w));
                assert_eq!(
                    ours.to_bits(),
                    theirs.to_bits(),
                    "seed {seed}: {ours} vs {theirs}"
                );
                sun::N_VDestroy(x);
                sun::N_VDestroy(w);
            }
            sun::SUNContext_Free(&mut ctx);
        }
    }
}
