//! Least-squares fit of a decaying sinusoid, y(t) = e^(−σt)(a cos ω_d t + b sin ω_d t) + c:
//! the damping ratio and natural frequency of a free-vibration record's first mode (thesis
//! §4.2.3: "determined ... by fitting a sinusoid to the tip slope").
//!
//! Levenberg–Marquardt on the five parameters with the exact Jacobian, started from the
//! spectral peak; the linear parameters (a, b, c) are first solved exactly for the initial
//! (ω_d, σ).

use crate::error::{ExperimentError, Result};
use nalgebra::{DMatrix, DVector, Matrix5, Vector5};

/// The fitted decaying sinusoid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampedSinusoid {
    /// Undamped natural frequency √(ω_d² + σ²)/2π, Hz.
    pub natural_hz: f64,
    /// Damped frequency ω_d/2π, Hz.
    pub damped_hz: f64,
    /// Damping ratio ζ = σ/√(ω_d² + σ²).
    pub damping_ratio: f64,
    /// Initial amplitude √(a² + b²), signal units.
    pub amplitude: f64,
    /// Root-mean-square residual, signal units.
    pub rms_residual: f64,
}

fn model_and_jacobian(
    p: &Vector5<f64>,
    t: &[f64],
    y: &[f64],
    r: &mut DVector<f64>,
    j: &mut DMatrix<f64>,
) {
    let (a, b, c, w, s) = (p[0], p[1], p[2], p[3], p[4]);
    for (i, (&ti, &yi)) in t.iter().zip(y).enumerate() {
        let e = (-s * ti).exp();
        let (sn, cs) = (w * ti).sin_cos();
        let osc = a * cs + b * sn;
        r[i] = e * osc + c - yi;
        j[(i, 0)] = e * cs;
        j[(i, 1)] = e * sn;
        j[(i, 2)] = 1.0;
        j[(i, 3)] = e * ti * (-a * sn + b * cs);
        j[(i, 4)] = -ti * e * osc;
    }
}

/// Fits the decaying sinusoid to samples `y` at times `t` (s), starting from frequency
/// `f_guess` (Hz) and damping ratio `zeta_guess`.
pub fn fit_damped_sinusoid(
    t: &[f64],
    y: &[f64],
    f_guess: f64,
    zeta_guess: f64,
) -> Result<DampedSinusoid> {
    let n = t.len();
    if n < 8 || y.len() != n {
        return Err(ExperimentError::Input(format!(
            "a sinusoid fit needs at least 8 samples, got {n}"
        )));
    }
    let t0 = t[0];
    let ts: Vec<f64> = t.iter().map(|v| v - t0).collect();
    let w0 = 2.0 * std::f64::consts::PI * f_guess;
    let s0 = zeta_guess * w0;
    // Linear parameters for the initial (ω, σ): least squares on the three basis functions.
    let basis = DMatrix::from_fn(n, 3, |i, k| {
        let e = (-s0 * ts[i]).exp();
        match k {
            0 => e * (w0 * ts[i]).cos(),
            1 => e * (w0 * ts[i]).sin(),
            _ => 1.0,
        }
    });
    let yv = DVector::from_column_slice(y);
    let lin = (basis.transpose() * &basis)
        .lu()
        .solve(&(basis.transpose() * &yv))
        .ok_or_else(|| {
            ExperimentError::Numerical("sinusoid fit: singular initial system".into())
        })?;
    let mut p = Vector5::new(lin[0], lin[1], lin[2], w0, s0);
    let mut r = DVector::zeros(n);
    let mut j = DMatrix::zeros(n, 5);
    model_and_jacobian(&p, &ts, y, &mut r, &mut j);
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    for _ in 0..200 {
        let jt = j.transpose();
        let jtj: Matrix5<f64> = (&jt * &j).fixed_view::<5, 5>(0, 0).into_owned();
        let g: Vector5<f64> = (&jt * &r).fixed_rows::<5>(0).into_owned();
        let mut improved = false;
        for _ in 0..30 {
            let mut a = jtj;
            for k in 0..5 {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-300);
            }
            let Some(step) = a.lu().solve(&(-g)) else {
                lambda *= 10.0;
                continue;
            };
            let trial = p + step;
            let mut rt = DVector::zeros(n);
            let mut jt2 = DMatrix::zeros(n, 5);
            model_and_jacobian(&trial, &ts, y, &mut rt, &mut jt2);
            let ct = rt.norm_squared();
            if ct.is_finite() && ct < cost {
                let rel = (cost - ct) / cost.max(1e-300);
                p = trial;
                r = rt;
                j = jt2;
                cost = ct;
                lambda = (lambda / 10.0).max(1e-12);
                improved = true;
                if rel < 1e-14 {
                    return finish(&p, cost, n);
                }
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    finish(&p, cost, n)
}

fn finish(p: &Vector5<f64>, cost: f64, n: usize) -> Result<DampedSinusoid> {
    let (w, s) = (p[3].abs(), p[4]);
    let wn = (w * w + s * s).sqrt();
    if !(wn.is_finite() && wn > 0.0) {
        return Err(ExperimentError::Numerical("sinusoid fit diverged".into()));
    }
    let tau = 2.0 * std::f64::consts::PI;
    Ok(DampedSinusoid {
        natural_hz: wn / tau,
        damped_hz: w / tau,
        damping_ratio: s / wn,
        amplitude: (p[0] * p[0] + p[1] * p[1]).sqrt(),
        rms_residual: (cost / n as f64).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Noise;

    /// A decaying sinusoid of known f = 2.5 Hz, ζ = 0.8 % with an offset, noise at 2 % of its
    /// amplitude and a small second mode at 23 Hz, sampled at 100 Hz for 20 s: the fit must
    /// recover f to 0.1 % and ζ to 5 % of itself (the noise's expected effect is an order of
    /// magnitude smaller), started 4 % off in frequency.
    #[test]
    fn recovers_frequency_and_damping() {
        let (f, zeta, amp): (f64, f64, f64) = (2.5, 0.008, 0.01);
        let wn = 2.0 * std::f64::consts::PI * f;
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let mut noise = Noise::new(3);
        let t: Vec<f64> = (0..2000).map(|i| i as f64 * 0.01).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&ti| {
                amp * (-zeta * wn * ti).exp() * (wd * ti + 0.3).cos()
                    + 0.05
                        * amp
                        * (-0.1 * ti).exp()
                        * (2.0 * std::f64::consts::PI * 23.0 * ti).sin()
                    + 1e-4
                    + noise.gaussian(0.02 * amp)
            })
            .collect();
        let fit = fit_damped_sinusoid(&t, &y, 2.6, 0.02).unwrap();
        assert!(
            (fit.natural_hz - f).abs() < 1e-3 * f,
            "f {}",
            fit.natural_hz
        );
        assert!(
            (fit.damping_ratio - zeta).abs() < 0.05 * zeta,
            "zeta {}",
            fit.damping_ratio
        );
        assert!((fit.amplitude - amp).abs() < 0.02 * amp);
    }
}
