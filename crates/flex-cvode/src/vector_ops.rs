//! Rust fast paths for the serial N_Vector operations CVODE calls most.
//!
//! CVODE's Adams predictor applies the Nordsieck array's Pascal-triangle update as q(q+1)/2
//! separate `N_VLinearSum(1, zₖ₋₁, 1, zₖ, zₖ₋₁)` calls (28 per step at order 7), and for the
//! 4–14 components of our state equation each call is mostly call overhead: the generic
//! wrapper, the serial implementation's chain of special-case tests, and a second call into
//! its private `Vaxpy_Serial`. [`install`] replaces the serial vector's `nvlinearsum` by
//! [`linear_sum`], which does the in-place cases CVODE uses (z = x or z = y) in one loop and
//! hands every other case to SUNDIALS' own `N_VLinearSum_Serial`; `nvscale` likewise by
//! [`scale`], and `nvwrmsnorm` (the norm of the error and convergence tests) by
//! [`wrms_norm`].
//!
//! It also supplies three of the serial vector's fused operations, which SUNDIALS leaves
//! unset by default and then runs as one `N_VScale` or `N_VLinearSum` call per vector:
//! [`scale_add_multi`] (the Nordsieck update after every step, q + 1 vectors),
//! [`scale_vector_array`] (its rescaling when h changes) and [`linear_combination`]
//! (`CVodeGetDky`, twice per step in the recording, which at a step's end also skips the
//! columns weighted by 0).
//!
//! Hand-written because SUNDIALS has no cheaper entry point for this. The loops repeat the
//! library's operations in the same order, so results are bit for bit those CVODE computed
//! without these paths (tested against it in `tests`; the linear combination up to the sign
//! of an exact zero).

use std::os::raw::c_int;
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

/// The data of serial vector `v` as a slice.
///
/// # Safety
/// `v` must be a live serial N_Vector whose data nothing writes while the slice lives.
#[inline(always)]
unsafe fn data<'a>(v: N_Vector) -> &'a [f64] {
    let (d, n) = parts(v);
    std::slice::from_raw_parts(d, n)
}

/// The data of serial vector `v` as a mutable slice.
///
/// # Safety
/// `v` must be a live serial N_Vector whose data nothing else reads or writes while the slice
/// lives.
#[inline(always)]
unsafe fn data_mut<'a>(v: N_Vector) -> &'a mut [f64] {
    let (d, n) = parts(v);
    std::slice::from_raw_parts_mut(d, n)
}

/// y ← a·x + y, as SUNDIALS' `Vaxpy_Serial` computes it (including its a = ±1 cases, which
/// skip the multiplication, keeping it off the predictor's chain of dependent sums). On
/// distinct slices, so that the compiler vectorises it; [`linear_sum`] sends x = y to
/// [`zip2`].
#[inline(always)]
fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    if a == 1.0 {
        y.iter_mut().zip(x).for_each(|(y, x)| *y += *x);
    } else if a == -1.0 {
        y.iter_mut().zip(x).for_each(|(y, x)| *y -= *x);
    } else {
        y.iter_mut().zip(x).for_each(|(y, x)| *y += a * *x);
    }
}

/// z ← a·x + b·y, SUNDIALS' `N_VLinearSum_Serial` with its two in-place axpy cases and the
/// four out-of-place cases CVODE's Newton iteration and error test use (x ± y, c·x ± y)
/// inlined; the rarer a = ±b and general cases go to the library.
///
/// # Safety
/// Called by SUNDIALS with live serial vectors of one length.
pub(crate) unsafe extern "C" fn linear_sum(a: f64, x: N_Vector, b: f64, y: N_Vector, z: N_Vector) {
    // The same tests in the same order as N_VLinearSum_Serial: z ← c·src + z.
    let (c, src) = if b == 1.0 && z == y {
        (a, x)
    } else if a == 1.0 && z == x {
        (b, y)
    } else {
        return out_of_place_sum(a, x, b, y, z);
    };
    if src == z {
        // y ← c·y + y, which CVODE never asks for: multiplying by c = ±1 is exact, so one
        // expression gives Vaxpy_Serial's bits for every c.
        zip2(z, z, z, |y, x| y + c * x);
    } else {
        axpy(c, data(src), data_mut(z));
    }
}

/// N_VLinearSum_Serial's cases after its two axpy tests, in its order: VSum (a = b = 1),
/// VDiff (a, b = ±1, ∓1), VLin1 (a or b = 1: c·v₁ + v₂) and VLin2 (a or b = −1: c·v₁ − v₂),
/// each with the library's expression; the rest is the library's own.
#[inline(always)]
unsafe fn out_of_place_sum(a: f64, x: N_Vector, b: f64, y: N_Vector, z: N_Vector) {
    if a == 1.0 && b == 1.0 {
        zip2(x, y, z, |x, y| x + y);
    } else if a == 1.0 && b == -1.0 {
        zip2(x, y, z, |x, y| x - y);
    } else if a == -1.0 && b == 1.0 {
        zip2(y, x, z, |y, x| y - x);
    } else if a == 1.0 {
        zip2(y, x, z, |y, x| b * y + x);
    } else if b == 1.0 {
        zip2(x, y, z, |x, y| a * x + y);
    } else if a == -1.0 {
        zip2(y, x, z, |y, x| b * y - x);
    } else if b == -1.0 {
        zip2(x, y, z, |x, y| a * x - y);
    } else {
        sun::N_VLinearSum_Serial(a, x, b, y, z);
    }
}

/// z_i ← f(u_i, v_i). On raw pointers: z may be u or v (each component is read before it is
/// written).
#[inline(always)]
unsafe fn zip2(u: N_Vector, v: N_Vector, z: N_Vector, f: impl Fn(f64, f64) -> f64) {
    let (ud, n) = parts(u);
    let (vd, zd) = (parts(v).0, parts(z).0);
    for i in 0..n {
        *zd.add(i) = f(*ud.add(i), *vd.add(i));
    }
}

/// z ← c·x, SUNDIALS' `N_VScale_Serial`: in place (CVODE's step-size rescaling of the
/// Nordsieck array), its negation case, and otherwise c·x, which for c = 1 (CVODE's output of
/// y) is the library's copy bit for bit, without a memcpy call.
///
/// # Safety
/// Called by SUNDIALS with live serial vectors of one length.
pub(crate) unsafe extern "C" fn scale(c: f64, x: N_Vector, z: N_Vector) {
    if z == x {
        data_mut(x).iter_mut().for_each(|x| *x *= c);
    } else if c == -1.0 {
        data_mut(z)
            .iter_mut()
            .zip(data(x))
            .for_each(|(z, x)| *z = -*x);
    } else {
        data_mut(z)
            .iter_mut()
            .zip(data(x))
            .for_each(|(z, x)| *z = c * *x);
    }
}

/// sqrt((1/n) Σ (x_i w_i)²), SUNDIALS' `N_VWrmsNorm_Serial` (the norm of every error and
/// convergence test, 2–4 per step) without its inner call: the same products and the same
/// summation order, so the same bits.
///
/// # Safety
/// Called by SUNDIALS with live serial vectors of one length.
pub(crate) unsafe extern "C" fn wrms_norm(x: N_Vector, w: N_Vector) -> f64 {
    let (x, w) = (data(x), data(w));
    let sum = x.iter().zip(w).fold(0.0, |sum, (x, w)| {
        let p = x * w;
        sum + p * p
    });
    let n = x.len();
    // For n a power of two 1/n is exact, and sum·(1/n) is then the correctly rounded sum/n
    // like the division: the same bits, without the division's latency on the error test's
    // critical path.
    let mean = if n.is_power_of_two() {
        sum * (1.0 / n as f64)
    } else {
        sum / n as f64
    };
    mean.sqrt()
}

/// z ← Σᵢ cᵢ·Xᵢ, SUNDIALS' `N_VLinearCombination_Serial`: `CVodeGetDky`'s interpolation
/// (2 per step in the recording), which without a fused operation SUNDIALS runs as one
/// `N_VScale` and q − k `N_VLinearSum` calls. The sum is accumulated in i for each component,
/// as both the library's fused loop and that fallback do.
///
/// Terms whose coefficient is exactly 0 are skipped: at a step's end (s = 0) `CVodeGetDky`
/// weights every Nordsieck column but the k-th by 0, so the recording's two calls become two
/// scalings. Adding 0·x leaves every nonzero sum unchanged, so the result is the library's bit
/// for bit except in the sign of an exact zero (−0 where the library may give +0), and in not
/// propagating a non-finite x whose weight is 0 (CVODE's error test rejects those first).
///
/// # Safety
/// Called by SUNDIALS with `nvec` ≥ 1 coefficients and live serial vectors of one length.
pub(crate) unsafe extern "C" fn linear_combination(
    nvec: c_int,
    c: *mut f64,
    xs: *mut N_Vector,
    z: N_Vector,
) -> sun::SUNErrCode {
    let nvec = nvec.max(0) as usize;
    let (c, xs) = (
        std::slice::from_raw_parts(c, nvec),
        std::slice::from_raw_parts(xs, nvec),
    );
    // z among the summands after the first (CVODE never does this): the library's own.
    if nvec < 2 || xs[1..].contains(&z) {
        return sun::N_VLinearCombination_Serial(
            nvec as c_int,
            c.as_ptr() as *mut f64,
            xs.as_ptr() as *mut N_Vector,
            z,
        );
    }
    let zd = data_mut(z);
    // Whether zd holds a partial sum yet.
    let mut started = xs[0] == z;
    if started && c[0] != 1.0 {
        zd.iter_mut().for_each(|z| *z *= c[0]);
    }
    for (i, (&ci, &xi)) in c.iter().zip(xs).enumerate() {
        if ci == 0.0 || (i == 0 && xi == z) {
            continue;
        }
        let xd = data(xi);
        if started {
            zd.iter_mut().zip(xd).for_each(|(z, x)| *z += ci * *x);
        } else {
            zd.iter_mut().zip(xd).for_each(|(z, x)| *z = ci * *x);
            started = true;
        }
    }
    if !started {
        zd.fill(0.0);
    }
    sun::SUN_SUCCESS
}

/// Zᵢ ← aᵢ·x + Yᵢ, SUNDIALS' `N_VScaleAddMulti_Serial`: the correction of the whole Nordsieck
/// array after each step (q + 1 vectors, in place), which without a fused operation SUNDIALS
/// runs as q + 1 `N_VLinearSum` calls. Same products and sums, so the same bits.
///
/// # Safety
/// Called by SUNDIALS with `nvec` ≥ 1 coefficients and live serial vectors of one length.
pub(crate) unsafe extern "C" fn scale_add_multi(
    nvec: c_int,
    a: *mut f64,
    x: N_Vector,
    ys: *mut N_Vector,
    zs: *mut N_Vector,
) -> sun::SUNErrCode {
    let nvec = nvec.max(0) as usize;
    let (a, y, z) = (
        std::slice::from_raw_parts(a, nvec),
        std::slice::from_raw_parts(ys, nvec),
        std::slice::from_raw_parts(zs, nvec),
    );
    // x among the outputs (CVODE never does this): the library's own.
    if z.contains(&x) {
        return sun::N_VScaleAddMulti_Serial(nvec as c_int, a.as_ptr() as *mut f64, x, ys, zs);
    }
    let xd = data(x);
    for ((&ai, &yi), &zi) in a.iter().zip(y).zip(z) {
        if zi == yi {
            data_mut(zi)
                .iter_mut()
                .zip(xd)
                .for_each(|(z, x)| *z += ai * *x);
        } else {
            let yd = data(yi);
            data_mut(zi)
                .iter_mut()
                .zip(xd.iter().zip(yd))
                .for_each(|(z, (x, y))| *z = ai * *x + *y);
        }
    }
    sun::SUN_SUCCESS
}

/// Zᵢ ← cᵢ·Xᵢ, SUNDIALS' `N_VScaleVectorArray_Serial`: the rescaling of the Nordsieck array
/// when the step size changes (q vectors, in place), otherwise q `N_VScale` calls.
///
/// # Safety
/// Called by SUNDIALS with `nvec` ≥ 1 coefficients and live serial vectors of one length.
pub(crate) unsafe extern "C" fn scale_vector_array(
    nvec: c_int,
    c: *mut f64,
    xs: *mut N_Vector,
    zs: *mut N_Vector,
) -> sun::SUNErrCode {
    let nvec = nvec.max(0) as usize;
    let (c, x, z) = (
        std::slice::from_raw_parts(c, nvec),
        std::slice::from_raw_parts(xs, nvec),
        std::slice::from_raw_parts(zs, nvec),
    );
    for ((&ci, &xi), &zi) in c.iter().zip(x).zip(z) {
        if zi == xi {
            data_mut(zi).iter_mut().for_each(|z| *z *= ci);
        } else {
            data_mut(zi)
                .iter_mut()
                .zip(data(xi))
                .for_each(|(z, x)| *z = ci * *x);
        }
    }
    sun::SUN_SUCCESS
}

/// Installs the fast paths on serial vector `v`; vectors cloned from it afterwards
/// (`N_VClone`, which CVODE uses for all its work vectors) inherit them.
///
/// # Safety
/// `v` must be a live serial N_Vector.
pub(crate) unsafe fn install(v: N_Vector) {
    let ops = &mut *(*v).ops;
    ops.nvlinearsum = Some(linear_sum);
    ops.nvscale = Some(scale);
    ops.nvwrmsnorm = Some(wrms_norm);
    ops.nvlinearcombination = Some(linear_combination);
    ops.nvscaleaddmulti = Some(scale_add_multi);
    ops.nvscalevectorarray = Some(scale_vector_array);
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
            let coefficients = [1.0, -1.0, 0.0, 0.3, -0.3, -2.7, 1e-9];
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

    /// The fused operations against what SUNDIALS computes without them (its generic
    /// fallback through N_VScale and N_VLinearSum, which CVODE ran before they were
    /// installed), bit for bit (the linear combination up to the sign of a zero): every count
    /// 1–8, in place and not, with coefficients that include ±1, 0 and repeats.
    #[test]
    fn fused_operations_match_the_unfused_fallback() {
        unsafe {
            let mut ctx: sun::SUNContext = std::ptr::null_mut();
            assert_eq!(sun::SUNContext_Create(sun::SUN_COMM_NULL, &mut ctx), 0);
            let n = 9;
            let new = |seed: f64| {
                let v = sun::N_VNew_Serial(n as sun::sunindextype, ctx);
                let d = data_mut(v);
                for (i, x) in d.iter_mut().enumerate() {
                    *x = (seed * (i as f64 + 0.7)).cos() * 10f64.powi(i as i32 % 5 - 2);
                }
                v
            };
            let bits = |v: N_Vector| data(v).iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let pool = [1.0, -1.0, 0.0, 0.37, -2.9, 0.37, 1e-7, 4.0];
            for nvec in 1..=8usize {
                for shift in 0..pool.len() {
                    let c: Vec<f64> = (0..nvec).map(|i| pool[(i + shift) % pool.len()]).collect();
                    // Each operation twice: once through ours, once through the fallback
                    // (plain serial vectors have no fused operations), on fresh inputs.
                    for in_place in [false, true] {
                        let run = |fused: bool| {
                            let xs: Vec<N_Vector> =
                                (0..nvec).map(|i| new(1.1 + i as f64)).collect();
                            let z = if in_place { xs[0] } else { new(9.3) };
                            let mut xs_mut = xs.clone();
                            if fused {
                                linear_combination(
                                    nvec as c_int,
                                    c.as_ptr() as *mut f64,
                                    xs_mut.as_mut_ptr(),
                                    z,
                                );
                            } else {
                                sun::N_VLinearCombination(
                                    nvec as c_int,
                                    c.as_ptr() as *mut f64,
                                    xs_mut.as_mut_ptr(),
                                    z,
                                );
                            }
                            let out = bits(z);
                            if !in_place {
                                sun::N_VDestroy(z);
                            }
                            xs.into_iter().for_each(|v| sun::N_VDestroy(v));
                            out
                        };
                        // Equal bits, except that a zero may differ in sign (see linear_combination).
                        let (ours, theirs) = (run(true), run(false));
                        for (o, t) in ours.iter().zip(&theirs) {
                            let (o, t) = (f64::from_bits(*o), f64::from_bits(*t));
                            assert!(
                                o.to_bits() == t.to_bits() || (o == 0.0 && t == 0.0),
                                "linear combination, {nvec} vectors, shift {shift}, in place {in_place}: {o:e} vs {t:e}"
                            );
                        }

                        // nvec fresh vectors; the outputs are the inputs themselves in place.
                        let array =
                            |seed: f64| (0..nvec).map(|i| new(seed + i as f64)).collect::<Vec<_>>();
                        let outputs = |inputs: &Vec<N_Vector>, seed: f64| {
                            if in_place {
                                inputs.clone()
                            } else {
                                array(seed)
                            }
                        };
                        // The outputs' bits; frees every vector.
                        let finish = |inputs: Vec<N_Vector>, outputs: Vec<N_Vector>| {
                            let out: Vec<_> = outputs.iter().map(|&z| bits(z)).collect();
                            inputs.iter().for_each(|&v| sun::N_VDestroy(v));
                            if !in_place {
                                outputs.iter().for_each(|&v| sun::N_VDestroy(v));
                            }
                            out
                        };
                        let cp = c.as_ptr() as *mut f64;

                        let run = |fused: bool| {
                            let x = new(0.4);
                            let mut ys = array(2.3);
                            let mut zs = outputs(&ys, 5.1);
                            let op = if fused {
                                scale_add_multi
                            } else {
                                sun::N_VScaleAddMulti
                            };
                            op(nvec as c_int, cp, x, ys.as_mut_ptr(), zs.as_mut_ptr());
                            sun::N_VDestroy(x);
                            finish(ys, zs)
                        };
                        assert_eq!(
                            run(true),
                            run(false),
                            "scale add multi, {nvec} vectors, shift {shift}, in place {in_place}"
                        );

                        let run = |fused: bool| {
                            let mut xs = array(3.7);
                            let mut zs = outputs(&xs, 7.9);
                            let op = if fused {
                                scale_vector_array
                            } else {
                                sun::N_VScaleVectorArray
                            };
                            op(nvec as c_int, cp, xs.as_mut_ptr(), zs.as_mut_ptr());
                            finish(xs, zs)
                        };
                        assert_eq!(
                            run(true),
                            run(false),
                            "scale vector array, {nvec} vectors, shift {shift}, in place {in_place}"
                        );
                    }
                }
            }
            sun::SUNContext_Free(&mut ctx);
        }
    }
}
