//! Identification from free-vibration records (thesis §4.2.3): tip deflection and slope from
//! the gauges (eq. 4.3–4.4), their Welch spectra and peaks, the first mode's damping ratio by a
//! decaying-sinusoid fit, and the fit of a model's free parameters so that its first natural
//! frequency matches the measured one while its highest frequency is as low as possible.
//!
//! The thesis chose the hinge's radius, inertia and stiffness graphically; here the equality
//! f₁(p) = f₁,measured is solved for one *primary* parameter (the hinge stiffness when free,
//! else the first free parameter) by a bracketed root search, and the others minimise the
//! highest frequency by Nelder–Mead within their bounds. With one free parameter the match is
//! all there is.

use crate::error::{input, ExperimentError, Result};
use crate::fit::{fit_damped_sinusoid, DampedSinusoid};
use crate::gauges::GaugeEstimator;
use crate::records::GaugeRecord;
use crate::spectrum::{default_segment, peaks, welch, Spectrum, NATURAL_FREQUENCY_PEAKS};
use flex_multibody::desc::ChainDesc;
use flex_multibody::params::{Param, ParamKind};
use flex_multibody::{GravityStiffness, Model};

/// A free parameter and its bounds (in its unit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreeParam {
    /// The parameter.
    pub param: Param,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl FreeParam {
    /// Default bounds around the model's value v: [v/20, 20 v] for positive parameters,
    /// [0, beam length] for a hinge radius.
    pub fn with_default_bounds(desc: &ChainDesc, param: Param) -> Result<Self> {
        if param.kind == ParamKind::Elements {
            return Err(input("`elements` is a count and cannot be identified"));
        }
        let v = param.get(desc);
        let (lo, hi) = match param.kind {
            ParamKind::HingeRadius => {
                let len = match &desc.joints[param.joint].link {
                    flex_multibody::desc::LinkDesc::Flexible(f) => f.length,
                    flex_multibody::desc::LinkDesc::Rigid(r) => r.length,
                };
                (0.0, len.max(v))
            }
            _ => (v / 20.0, v * 20.0),
        };
        Ok(FreeParam { param, lo, hi })
    }

    fn check(&self, desc: &ChainDesc) -> Result<()> {
        let name = self.param.full_name(desc);
        let min = if self.param.kind == ParamKind::HingeRadius {
            0.0
        } else {
            f64::MIN_POSITIVE
        };
        if !(self.lo.is_finite() && self.hi.is_finite() && self.lo >= min && self.lo < self.hi) {
            return Err(input(format!(
                "bounds of {name}: need {}, got [{}, {}]",
                if min == 0.0 {
                    "0 ≤ lo < hi"
                } else {
                    "0 < lo < hi (positive bounds)"
                },
                self.lo,
                self.hi
            )));
        }
        Ok(())
    }

    /// Maps u ∈ [0, 1] to the bounds: logarithmically for positive bounds, linearly when the
    /// lower bound is 0.
    fn unit_to_value(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        if self.lo > 0.0 {
            (self.lo.ln() + u * (self.hi.ln() - self.lo.ln())).exp()
        } else {
            self.lo + u * (self.hi - self.lo)
        }
    }

    fn value_to_unit(&self, v: f64) -> f64 {
        let u = if self.lo > 0.0 {
            (v.ln() - self.lo.ln()) / (self.hi.ln() - self.lo.ln())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        };
        u.clamp(0.0, 1.0)
    }
}

/// One record, analysed.
#[derive(Debug, Clone)]
pub struct RecordAnalysis {
    /// Sample times, s.
    pub t: Vec<f64>,
    /// Estimated tip deflection (eq. 4.3), m.
    pub tip_deflection: Vec<f64>,
    /// Estimated tip slope (eq. 4.4), rad.
    pub tip_slope: Vec<f64>,
    /// Welch PSD of the tip slope, rad²/Hz.
    pub slope_psd: Spectrum,
    /// Welch PSD of the tip deflection, m²/Hz.
    pub deflection_psd: Spectrum,
    /// Peaks of the slope PSD that stand out of the noise
    /// ([`NATURAL_FREQUENCY_PEAKS`]), ascending, Hz.
    pub peaks_hz: Vec<f64>,
    /// The decaying sinusoid fitted to the tip slope at its lowest peak.
    pub fit: DampedSinusoid,
}

/// The free parameters `names` (as [`Param::parse`] reads them, e.g. `hinge.stiffness`) with
/// their default bounds ([`FreeParam::with_default_bounds`]): what `flex identify --free` and
/// the Python bindings' `identify` read.
pub fn free_params(desc: &ChainDesc, names: &[&str]) -> Result<Vec<FreeParam>> {
    names
        .iter()
        .map(|n| {
            let p = Param::parse(desc, n.trim()).map_err(|e| input(e.0))?;
            FreeParam::with_default_bounds(desc, p)
        })
        .collect()
}

/// Puts `bounds` (name, lo, hi) on the free parameters they name (`--bounds`); a bound on a
/// parameter that is not free is an input error. The bounds themselves are checked by
/// [`identify`].
pub fn apply_bounds(
    desc: &ChainDesc,
    free: &mut [FreeParam],
    bounds: &[(String, f64, f64)],
) -> Result<()> {
    for (name, lo, hi) in bounds {
        let p = Param::parse(desc, name.trim()).map_err(|e| input(e.0))?;
        let f = free
            .iter_mut()
            .find(|f| f.param == p)
            .ok_or_else(|| input(format!("{name} is not among the free parameters")))?;
        f.lo = *lo;
        f.hi = *hi;
    }
    Ok(())
}

/// Reads the gauge record at `path` and analyses it ([`analyse_record`]); an input error
/// names the file.
pub fn analyse_record_file(path: &std::path::Path, est: &GaugeEstimator) -> Result<RecordAnalysis> {
    let rec = crate::records::read_gauge_record(path)?;
    analyse_record(&rec, est).map_err(|e| match e {
        ExperimentError::Input(m) => ExperimentError::Input(format!("{}: {m}", path.display())),
        other => other,
    })
}

/// Analyses a record with the planning beam's estimator: the first two gauge columns are M₁
/// and M₂ at the estimator's positions.
pub fn analyse_record(rec: &GaugeRecord, est: &GaugeEstimator) -> Result<RecordAnalysis> {
    // A record whose gauges never change holds no vibration: its "spectrum" is round-off, and
    // its highest bin would pass for a natural frequency.
    if rec.moments.iter().all(|m| m.iter().all(|&v| v == m[0])) {
        return Err(input(
            "the gauge readings are constant: this is not a free-vibration record",
        ));
    }
    let n = rec.t.len();
    let fs = 1.0 / rec.dt;
    let (mut defl, mut slope) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        let (y, th) = est.tip(rec.moments[0][i], rec.moments[1][i]);
        defl.push(y);
        slope.push(th);
    }
    let nseg = default_segment(n);
    let slope_psd = welch(&slope, fs, nseg)?;
    let deflection_psd = welch(&defl, fs, nseg)?;
    let peaks_hz: Vec<f64> = peaks(&slope_psd, &NATURAL_FREQUENCY_PEAKS)
        .iter()
        .map(|p| p.freq_hz)
        .collect();
    let f0 = *peaks_hz.first().ok_or_else(|| {
        input("no spectral peak stands above the noise: is this a free-vibration record?")
    })?;
    let fit = fit_damped_sinusoid(&rec.t, &slope, f0, 0.01)?;
    Ok(RecordAnalysis {
        t: rec.t.clone(),
        tip_deflection: defl,
        tip_slope: slope,
        slope_psd,
        deflection_psd,
        peaks_hz,
        fit,
    })
}

/// The identification's result.
#[derive(Debug, Clone)]
pub struct Identification {
    /// Measured natural frequencies, Hz: the spectral peaks, the first replaced by the mean
    /// fitted natural frequency of the records.
    pub measured_frequencies_hz: Vec<f64>,
    /// Mean fitted damping ratio of the first mode.
    pub damping_ratio: f64,
    /// The model's natural frequencies before and after, Hz.
    pub model_frequencies_hz_before: Vec<f64>,
    /// After fitting.
    pub model_frequencies_hz_after: Vec<f64>,
    /// (full name, value before, value after, at a bound) per free parameter.
    pub parameters: Vec<(String, f64, f64, bool)>,
    /// The identified model.
    pub desc: ChainDesc,
}

fn frequencies(desc: &ChainDesc, q_r: &[f64]) -> Result<Vec<f64>> {
    let model = Model::new(desc.clone());
    let mut ws = model.workspace();
    Ok(model
        .natural_modes(&mut ws, q_r, GravityStiffness::Include)?
        .frequencies_hz)
}

fn with_values(desc: &ChainDesc, free: &[FreeParam], values: &[f64]) -> Result<ChainDesc> {
    let mut d = desc.clone();
    for (f, &v) in free.iter().zip(values) {
        f.param.set(&mut d, v)?;
    }
    Ok(d)
}

/// Solves f₁ = `target` for the primary parameter `free[pi]` with the others at `values`;
/// returns the updated values, or `None` when no value within the bounds matches.
fn match_first(
    desc: &ChainDesc,
    free: &[FreeParam],
    pi: usize,
    values: &[f64],
    target: f64,
    q_r: &[f64],
) -> Result<Option<Vec<f64>>> {
    let mut v = values.to_vec();
    let fp = free[pi];
    let mut g = |u: f64| -> Result<f64> {
        v[pi] = fp.unit_to_value(u);
        Ok(frequencies(&with_values(desc, free, &v)?, q_r)?[0] - target)
    };
    let scan = 24;
    let us: Vec<f64> = (0..=scan).map(|k| k as f64 / scan as f64).collect();
    let gs = us.iter().map(|&u| g(u)).collect::<Result<Vec<_>>>()?;
    let start = fp.value_to_unit(values[pi]);
    let bracket = (0..scan)
        .filter(|&k| gs[k] == 0.0 || gs[k].signum() != gs[k + 1].signum())
        .min_by(|&a, &b| (us[a] - start).abs().total_cmp(&(us[b] - start).abs()));
    let Some(k) = bracket else { return Ok(None) };
    // Illinois regula falsi on u.
    let (mut a, mut b, mut ga, mut gb) = (us[k], us[k + 1], gs[k], gs[k + 1]);
    let mut side = 0;
    for _ in 0..100 {
        if ga == 0.0 {
            b = a;
            break;
        }
        let c = if gb != ga {
            b - gb * (b - a) / (gb - ga)
        } else {
            0.5 * (a + b)
        };
        let gc = g(c)?;
        if gc.abs() <= 1e-12 * target || (b - a).abs() < 1e-15 {
            a = c;
            b = c;
            break;
        }
        if gc.signum() == gb.signum() {
            b = c;
            gb = gc;
            if side == 1 {
                ga /= 2.0;
            }
            side = 1;
        } else {
            a = c;
            ga = gc;
            if side == -1 {
                gb /= 2.0;
            }
            side = -1;
        }
    }
    let mut out = values.to_vec();
    out[pi] = fp.unit_to_value(0.5 * (a + b));
    Ok(Some(out))
}

/// Nelder–Mead minimisation of `f` over [0, 1]^k from `x0` (points are clamped to the box).
fn nelder_mead(
    mut f: impl FnMut(&[f64]) -> Result<f64>,
    x0: &[f64],
    max_evals: usize,
) -> Result<Vec<f64>> {
    let k = x0.len();
    let clamp = |x: Vec<f64>| x.into_iter().map(|v| v.clamp(0.0, 1.0)).collect::<Vec<_>>();
    let mut simplex: Vec<(Vec<f64>, f64)> = Vec::new();
    simplex.push((x0.to_vec(), f(x0)?));
    for i in 0..k {
        let mut x = x0.to_vec();
        x[i] = if x[i] > 0.5 { x[i] - 0.2 } else { x[i] + 0.2 };
        let fx = f(&x)?;
        simplex.push((x, fx));
    }
    let mut evals = k + 1;
    while evals < max_evals {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let spread = simplex[k].1 - simplex[0].1;
        let size = simplex
            .iter()
            .map(|(x, _)| {
                x.iter()
                    .zip(&simplex[0].0)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        if size < 1e-6 || spread.abs() < 1e-12 * simplex[0].1.abs() {
            break;
        }
        let centroid: Vec<f64> = (0..k)
            .map(|d| simplex[..k].iter().map(|(x, _)| x[d]).sum::<f64>() / k as f64)
            .collect();
        let worst = simplex[k].clone();
        let along = |t: f64| {
            clamp(
                centroid
                    .iter()
                    .zip(&worst.0)
                    .map(|(c, w)| c + t * (c - w))
                    .collect(),
            )
        };
        let xr = along(1.0);
        let fr = f(&xr)?;
        evals += 1;
        if fr < simplex[0].1 {
            let xe = along(2.0);
            let fe = f(&xe)?;
            evals += 1;
            simplex[k] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[k - 1].1 {
            simplex[k] = (xr, fr);
        } else {
            let xc = along(-0.5);
            let fc = f(&xc)?;
            evals += 1;
            if fc < worst.1 {
                simplex[k] = (xc, fc);
            } else {
                let best = simplex[0].0.clone();
                for item in simplex.iter_mut().skip(1) {
                    let x: Vec<f64> = item
                        .0
                        .iter()
                        .zip(&best)
                        .map(|(v, b)| b + 0.5 * (v - b))
                        .collect();
                    let fx = f(&x)?;
                    *item = (x, fx);
                    evals += 1;
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    Ok(simplex.swap_remove(0).0)
}

/// What free-vibration records measure, without a model fit (thesis §4.2.3).
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// Measured natural frequencies, Hz, ascending: the peaks of the records' averaged slope
    /// spectrum that stand out of its noise, the lowest replaced by the mean fitted natural
    /// frequency of the records.
    pub measured_frequencies_hz: Vec<f64>,
    /// Mean fitted damping ratio of the first mode (dimensionless).
    pub damping_ratio: f64,
}

/// The mean fitted first natural frequency of `records`, Hz.
fn measured_first(records: &[RecordAnalysis]) -> f64 {
    records.iter().map(|r| r.fit.natural_hz).sum::<f64>() / records.len() as f64
}

/// Natural frequencies and damping measured by the analysed `records`.
pub fn measure(records: &[RecordAnalysis]) -> Result<Measurement> {
    if records.is_empty() {
        return Err(input("no vibration records"));
    }
    let target = measured_first(records);
    let damping_ratio =
        records.iter().map(|r| r.fit.damping_ratio).sum::<f64>() / records.len() as f64;
    // Peaks of the averaged slope spectrum of the records that share the first's grid.
    let grid = &records[0].slope_psd;
    let same: Vec<&RecordAnalysis> = records
        .iter()
        .filter(|r| r.slope_psd.freq == grid.freq)
        .collect();
    let mut avg = grid.clone();
    for (i, p) in avg.psd.iter_mut().enumerate() {
        *p = same.iter().map(|r| r.slope_psd.psd[i]).sum::<f64>() / same.len() as f64;
    }
    // Only peaks that stand out of the noise, as for a single record: averaging lowers the
    // noise's scatter, not its level, so a global height threshold would list noise ripples
    // and the skirts of the first mode as frequencies.
    let mut measured: Vec<f64> = peaks(&avg, &NATURAL_FREQUENCY_PEAKS)
        .iter()
        .map(|p| p.freq_hz)
        .collect();
    let df = grid.freq[1];
    // The fitted frequency replaces the peak it refines (the lowest one, within two bins).
    measured.retain(|&f| (f - target).abs() > 2.0 * df);
    measured.push(target);
    measured.sort_by(f64::total_cmp);

    Ok(Measurement {
        measured_frequencies_hz: measured,
        damping_ratio,
    })
}

/// The natural frequencies (Hz, ascending) of the model `desc` with its joints locked at
/// `q_r` (rad), gravity's stiffness included: what a vibration test of it would measure.
pub fn model_frequencies(desc: &ChainDesc, q_r: &[f64]) -> Result<Vec<f64>> {
    frequencies(desc, q_r)
}

/// Fits `free` parameters of `desc` to the analysed `records` (joints at `q_r`, rad).
pub fn identify(
    desc: &ChainDesc,
    records: &[RecordAnalysis],
    free: &[FreeParam],
    q_r: &[f64],
) -> Result<Identification> {
    if free.is_empty() {
        return Err(input(
            "no free parameters: name the parameters to identify, e.g. --free hinge.stiffness",
        ));
    }
    if records.is_empty() {
        return Err(input("no vibration records"));
    }
    for f in free {
        f.check(desc)?;
    }
    for (i, a) in free.iter().enumerate() {
        if free[..i].iter().any(|b| b.param == a.param) {
            return Err(input(format!(
                "free parameter {} is given twice",
                a.param.full_name(desc)
            )));
        }
    }
    let Measurement {
        measured_frequencies_hz: measured,
        damping_ratio,
    } = measure(records)?;
    let target = measured_first(records);
    let before = frequencies(desc, q_r)?;
    let values0: Vec<f64> = free
        .iter()
        .map(|f| f.param.get(desc).clamp(f.lo, f.hi))
        .collect();
    let pi = free
        .iter()
        .position(|f| f.param.kind == ParamKind::HingeStiffness)
        .unwrap_or(0);
    let others: Vec<usize> = (0..free.len()).filter(|&i| i != pi).collect();
    let no_match = || {
        ExperimentError::Input(format!(
            "no value of {} within [{}, {}] gives the measured first frequency {target:.4} Hz",
            free[pi].param.full_name(desc),
            free[pi].lo,
            free[pi].hi
        ))
    };
    let values = if others.is_empty() {
        match_first(desc, free, pi, &values0, target, q_r)?.ok_or_else(no_match)?
    } else {
        let full = |u: &[f64]| -> Vec<f64> {
            let mut v = values0.clone();
            for (&i, &ui) in others.iter().zip(u) {
                v[i] = free[i].unit_to_value(ui);
            }
            v
        };
        // Infeasible points (no match within the primary's bounds) score above every feasible one.
        let objective = |u: &[f64]| -> Result<f64> {
            match match_first(desc, free, pi, &full(u), target, q_r)? {
                Some(v) => Ok(*frequencies(&with_values(desc, free, &v)?, q_r)?
                    .last()
                    .unwrap_or(&0.0)),
                None => Ok(1e12),
            }
        };
        let u0: Vec<f64> = others
            .iter()
            .map(|&i| free[i].value_to_unit(values0[i]))
            .collect();
        let u = nelder_mead(objective, &u0, 300)?;
        match_first(desc, free, pi, &full(&u), target, q_r)?.ok_or_else(no_match)?
    };
    let identified = with_values(desc, free, &values)?;
    let after = frequencies(&identified, q_r)?;
    let parameters = free
        .iter()
        .zip(&values)
        .map(|(f, &v)| {
            let span = f.hi - f.lo;
            (
                f.param.full_name(desc),
                f.param.get(desc),
                v,
                (v - f.lo) < 1e-6 * span || (f.hi - v) < 1e-6 * span,
            )
        })
        .collect();
    Ok(Identification {
        measured_frequencies_hz: measured,
        damping_ratio,
        model_frequencies_hz_before: before,
        model_frequencies_hz_after: after,
        parameters,
        desc: identified,
    })
}
