//! Power spectral density by Welch's method (Hann window, 50 % overlap) and its peaks: the
//! natural frequencies of a free-vibration record (thesis §4.2.3, fig. 4.3).

use crate::error::{input, Result};
use rustfft::num_complex::Complex;
use rustfft::FftPlanner;

/// The fewest samples a spectrum is computed from: two 128-sample segments' worth.
pub const MIN_SAMPLES: usize = 256;

/// A one-sided power spectral density.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    /// Frequencies, Hz, from 0 to the Nyquist frequency in steps of fs/segment.
    pub freq: Vec<f64>,
    /// Density, (signal unit)²/Hz: its integral over frequency is the signal's variance.
    pub psd: Vec<f64>,
    /// Number of averaged segments.
    pub segments: usize,
}

/// The segment length used for `n` samples: the largest power of two ≤ n/2 (so at least three
/// half-overlapping segments are averaged), at least 128.
pub fn default_segment(n: usize) -> usize {
    let mut s = 128;
    while s * 2 <= n / 2 {
        s *= 2;
    }
    s
}

/// Welch's PSD of `x` sampled at `fs` Hz with segments of `nseg` samples (even, ≥ 8): each
/// segment has its mean removed, is Hann-windowed and transformed; the periodograms, scaled by
/// 1/(fs Σw²) and doubled except at 0 and Nyquist, are averaged.
pub fn welch(x: &[f64], fs: f64, nseg: usize) -> Result<Spectrum> {
    if x.len() < MIN_SAMPLES {
        return Err(input(format!(
            "too few samples for a spectrum: got {}, need at least {MIN_SAMPLES}",
            x.len()
        )));
    }
    if nseg < 8 || !nseg.is_multiple_of(2) || nseg > x.len() {
        return Err(input(format!(
            "Welch segment length must be even, ≥ 8 and ≤ {}, got {nseg}",
            x.len()
        )));
    }
    if !(fs.is_finite() && fs > 0.0) {
        return Err(input(format!("sample rate must be positive, got {fs} Hz")));
    }
    let window: Vec<f64> = (0..nseg)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / nseg as f64).cos())
        .collect();
    let wss: f64 = window.iter().map(|w| w * w).sum();
    let fft = FftPlanner::new().plan_fft_forward(nseg);
    let half = nseg / 2;
    let mut psd = vec![0.0; half + 1];
    let mut buf = vec![Complex::new(0.0, 0.0); nseg];
    let step = nseg / 2;
    let mut segments = 0;
    let mut start = 0;
    while start + nseg <= x.len() {
        let seg = &x[start..start + nseg];
        let mean = seg.iter().sum::<f64>() / nseg as f64;
        for (b, (&v, &w)) in buf.iter_mut().zip(seg.iter().zip(&window)) {
            *b = Complex::new((v - mean) * w, 0.0);
        }
        fft.process(&mut buf);
        for (k, p) in psd.iter_mut().enumerate() {
            let scale = if k == 0 || k == half { 1.0 } else { 2.0 };
            *p += scale * buf[k].norm_sqr() / (fs * wss);
        }
        segments += 1;
        start += step;
    }
    for p in &mut psd {
        *p /= segments as f64;
    }
    let freq = (0..=half).map(|k| k as f64 * fs / nseg as f64).collect();
    Ok(Spectrum {
        freq,
        psd,
        segments,
    })
}

/// The spectrum's peaks, ascending in frequency: bins above their three neighbours on each
/// side and above `rel` × the largest non-DC value, each refined by a parabola through the
/// logarithms of the three bins around it (a Hann main lobe is close to a Gaussian, whose
/// logarithm is a parabola), Hz.
pub fn peaks(s: &Spectrum, rel: f64) -> Vec<f64> {
    let p = &s.psd;
    let n = p.len();
    if n < 3 {
        return Vec::new();
    }
    let top = p[1..].iter().fold(0.0_f64, |a, &b| a.max(b));
    let df = s.freq[1] - s.freq[0];
    let mut out = Vec::new();
    for i in 1..n - 1 {
        let lo = i.saturating_sub(3).max(1);
        let hi = (i + 3).min(n - 1);
        let is_max = (lo..=hi).all(|k| k == i || p[k] < p[i]);
        if !is_max || p[i] < rel * top || p[i] <= 0.0 {
            continue;
        }
        let (a, b, c) = (
            p[i - 1].max(1e-300).ln(),
            p[i].ln(),
            p[i + 1].max(1e-300).ln(),
        );
        let den = a - 2.0 * b + c;
        let delta = if den < 0.0 {
            (0.5 * (a - c) / den).clamp(-0.5, 0.5)
        } else {
            0.0
        };
        out.push((i as f64 + delta) * df);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sinusoid of amplitude A has variance A²/2: the PSD's integral must give it (to 1 %,
    /// the leakage of the Hann window beyond the integrated band is far below that), and its
    /// peak must sit at the sinusoid's frequency to a tenth of a bin.
    #[test]
    fn sinusoid_power_and_peak() {
        let (fs, f, a) = (100.0, 2.37, 0.8);
        let x: Vec<f64> = (0..4000)
            .map(|i| a * (2.0 * std::f64::consts::PI * f * i as f64 / fs).sin())
            .collect();
        let s = welch(&x, fs, default_segment(x.len())).unwrap();
        assert_eq!(default_segment(4000), 1024);
        let df = s.freq[1];
        let power: f64 = s.psd.iter().sum::<f64>() * df;
        assert!(
            (power - a * a / 2.0).abs() < 0.01 * a * a / 2.0,
            "power {power}"
        );
        let pk = peaks(&s, 1e-3);
        assert_eq!(pk.len(), 1, "{pk:?}");
        assert!((pk[0] - f).abs() < 0.1 * df, "peak {} vs {f}", pk[0]);
    }

    #[test]
    fn too_few_samples() {
        let e = welch(&[0.0; 100], 100.0, 64).unwrap_err();
        assert!(e.to_string().contains("too few samples"));
    }
}
