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

/// When a spectral bin counts as a peak: a natural frequency standing out of the noise.
///
/// A bin i is a peak if it is the largest of the bins within ±`lobe` of it (the Hann main lobe
/// spans ±2 bins), at least `relative` times the largest non-DC density, and at least
/// `prominence` times the local noise floor: the median of the bins within ±`floor_window` of
/// i, leaving out i's own ±`lobe` bins and the DC bin. The median ignores the few bins of any
/// other peak in the window, so the floor is that of the noise, or of a stronger mode's skirt
/// where one dominates the neighbourhood; a ripple on such a skirt is not a peak.
///
/// Why a factor of 10 is safe: in noise, a Welch estimate averaging K half-overlapping Hann
/// segments is the true density times χ²_ν/ν with ν ≈ 1.9 K degrees of freedom (at least
/// 5.7: K ≥ 3, see [`default_segment`]); its median is ≈ 0.9 of the true density, so a noise
/// bin passes only if χ²_ν/ν > 9, which has probability below 1e-7 per bin for ν ≥ 5.7 (and
/// below 1e-15 for the 20 s records at 100 Hz, K = 6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeakCriterion {
    /// Half-width of the neighbourhood a peak must be the maximum of, bins.
    pub lobe: usize,
    /// Half-width of the window the local noise floor is the median of, bins.
    pub floor_window: usize,
    /// Least ratio of a peak's density to the local noise floor.
    pub prominence: f64,
    /// Least ratio of a peak's density to the largest non-DC density.
    pub relative: f64,
}

/// The criterion `flex identify` uses: ±3 bins, a floor over ±16 bins, a decade above it, and
/// above 1e-3 of the largest density.
pub const NATURAL_FREQUENCY_PEAKS: PeakCriterion = PeakCriterion {
    lobe: 3,
    floor_window: 16,
    prominence: 10.0,
    relative: 1e-3,
};

/// A peak of a spectrum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Frequency refined between bins, Hz.
    pub freq_hz: f64,
    /// Density at the peak's bin, (signal unit)²/Hz.
    pub psd: f64,
    /// The local noise floor there (see [`PeakCriterion`]), (signal unit)²/Hz.
    pub floor: f64,
}

/// The local noise floor at bin `i` under `c`: the median of the bins within
/// ±`c.floor_window` of i, without i's ±`c.lobe` bins and the DC bin (0 if none remain).
pub fn noise_floor(s: &Spectrum, i: usize, c: &PeakCriterion) -> f64 {
    let p = &s.psd;
    let lo = i.saturating_sub(c.floor_window).max(1);
    let hi = (i + c.floor_window).min(p.len() - 1);
    let mut window: Vec<f64> = (lo..=hi)
        .filter(|&k| k.abs_diff(i) > c.lobe)
        .map(|k| p[k])
        .collect();
    if window.is_empty() {
        return 0.0;
    }
    let mid = window.len() / 2;
    let (_, median, _) = window.select_nth_unstable_by(mid, f64::total_cmp);
    *median
}

/// The spectrum's peaks under criterion `c`, ascending in frequency, each refined by a
/// parabola through the logarithms of the three bins around it (a Hann main lobe is close to a
/// Gaussian, whose logarithm is a parabola).
pub fn peaks(s: &Spectrum, c: &PeakCriterion) -> Vec<Peak> {
    let p = &s.psd;
    let n = p.len();
    if n < 3 {
        return Vec::new();
    }
    let top = p[1..].iter().fold(0.0_f64, |a, &b| a.max(b));
    let df = s.freq[1] - s.freq[0];
    let mut out = Vec::new();
    for i in 1..n - 1 {
        let lo = i.saturating_sub(c.lobe).max(1);
        let hi = (i + c.lobe).min(n - 1);
        let is_max = (lo..=hi).all(|k| k == i || p[k] < p[i]);
        if !is_max || p[i] < c.relative * top || p[i] <= 0.0 {
            continue;
        }
        let floor = noise_floor(s, i, c);
        if p[i] < c.prominence * floor {
            continue;
        }
        let (a, b, cc) = (
            p[i - 1].max(1e-300).ln(),
            p[i].ln(),
            p[i + 1].max(1e-300).ln(),
        );
        let den = a - 2.0 * b + cc;
        let delta = if den < 0.0 {
            (0.5 * (a - cc) / den).clamp(-0.5, 0.5)
        } else {
            0.0
        };
        out.push(Peak {
            freq_hz: (i as f64 + delta) * df,
            psd: p[i],
            floor,
        });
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
        let pk = peaks(&s, &NATURAL_FREQUENCY_PEAKS);
        assert_eq!(pk.len(), 1, "{pk:?}");
        assert!(
            (pk[0].freq_hz - f).abs() < 0.1 * df,
            "peak {} vs {f}",
            pk[0].freq_hz
        );
    }

    /// A free-vibration-like record: a decaying 2.19 Hz mode, a weaker 22.3 Hz one and white
    /// noise at 2 % of the peak, 20 s at 100 Hz (the reference records' shape). Only the two
    /// modes stand out of the noise. Pure noise has no peak.
    #[test]
    fn only_peaks_above_the_local_noise_floor() {
        use crate::rng::Noise;
        let (fs, n) = (100.0, 2001);
        let tau = 2.0 * std::f64::consts::PI;
        let mut noise = Noise::new(5);
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                (-0.012 * tau * 2.19 * t).exp() * (tau * 2.19 * t).cos()
                    + 0.3 * (-0.005 * tau * 22.3 * t).exp() * (tau * 22.3 * t).sin()
                    + noise.gaussian(0.02)
            })
            .collect();
        let s = welch(&x, fs, default_segment(n)).unwrap();
        let df = s.freq[1];
        // The prominence test alone (no height threshold) finds the two modes and nothing else;
        // neither test (every local maximum) finds dozens of noise ripples and skirt bins.
        for c in [
            NATURAL_FREQUENCY_PEAKS,
            PeakCriterion {
                relative: 0.0,
                ..NATURAL_FREQUENCY_PEAKS
            },
        ] {
            let found: Vec<f64> = peaks(&s, &c).iter().map(|p| p.freq_hz).collect();
            assert_eq!(found.len(), 2, "{found:?}");
            assert!((found[0] - 2.19).abs() < 0.5 * df, "{found:?}");
            assert!((found[1] - 22.3).abs() < 0.5 * df, "{found:?}");
        }
        let every_maximum = PeakCriterion {
            relative: 0.0,
            prominence: 0.0,
            ..NATURAL_FREQUENCY_PEAKS
        };
        let all = peaks(&s, &every_maximum);
        assert!(all.len() > 10, "{all:?}");

        let pure: Vec<f64> = (0..n).map(|_| noise.gaussian(0.02)).collect();
        let s = welch(&pure, fs, default_segment(n)).unwrap();
        let no_height = PeakCriterion {
            relative: 0.0,
            ..NATURAL_FREQUENCY_PEAKS
        };
        assert!(peaks(&s, &no_height).is_empty());
    }

    #[test]
    fn too_few_samples() {
        let e = welch(&[0.0; 100], 100.0, 64).unwrap_err();
        assert!(e.to_string().contains("too few samples"));
    }
}
