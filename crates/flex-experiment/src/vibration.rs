//! Free-vibration tests of the emulated plant (thesis §4.2.3): motors and air bearings off, so
//! the joints stand still and only the flexible link vibrates; the gauges are recorded.
//!
//! The three excitations act on the last flexible link of the chain (the testbed's only one):
//!
//! - **pluck**: released from rest from the static shape under a tip force, tip displaced
//!   10 mm along the bending direction (mostly the first mode, with hinge rocking);
//! - **strike**: at rest and undeformed, struck at mid-length: an impulse giving the
//!   mid-point 0.2 m/s (several modes);
//! - **slap**: a moment impulse on the virtual hinge giving it 0.5 rad/s (on the tip slope
//!   without a hinge) — the rocking of the elbow motor that a slap on the rigid link excites.
//!   (The torsion the thesis saw is not in the planar model.)

use crate::emulated::{EmulatedConfig, EmulatedPlant, JointMode};
use crate::error::{input, ExperimentError, Result};
use crate::plant::Plant;
use crate::records::GaugeRecord;
use nalgebra::{DMatrix, DVector};

/// How the link is set vibrating.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Excitation {
    /// Released from a static tip deflection.
    Pluck,
    /// An impulse at mid-length.
    Strike,
    /// A moment impulse on the hinge.
    Slap,
}

impl std::str::FromStr for Excitation {
    type Err = ExperimentError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "pluck" => Ok(Excitation::Pluck),
            "strike" => Ok(Excitation::Strike),
            "slap" => Ok(Excitation::Slap),
            _ => Err(input(format!(
                "unknown vibration test `{s}`; use pluck, strike or slap"
            ))),
        }
    }
}

/// Tip displacement of the pluck, m.
pub const PLUCK_TIP: f64 = 0.01;
/// Mid-point velocity after the strike, m/s.
pub const STRIKE_VELOCITY: f64 = 0.2;
/// Hinge rate after the slap, rad/s.
pub const SLAP_RATE: f64 = 0.5;

/// Longest vibration record, s (`run-experiment --test --duration`; the thesis's are 20 s).
pub const MAX_RECORD_DURATION: f64 = 1000.0;
/// Most samples of a vibration record (duration × rate + 1).
pub const MAX_RECORD_SAMPLES: usize = 1_000_000;

/// The number of samples of a record of `duration` s at `sample_rate` Hz (duration × rate + 1),
/// checked: both positive and finite, the duration at most [`MAX_RECORD_DURATION`], the rate at
/// most [`crate::plant_file::MAX_CONTROL_RATE`], the samples at most [`MAX_RECORD_SAMPLES`].
pub fn check_record_length(duration: f64, sample_rate: f64) -> Result<usize> {
    if !(sample_rate.is_finite() && sample_rate > 0.0 && duration.is_finite() && duration > 0.0) {
        return Err(input(format!(
            "vibration test: duration ({duration} s) and sample rate ({sample_rate} Hz) must be positive"
        )));
    }
    if duration > MAX_RECORD_DURATION {
        return Err(input(format!(
            "vibration test: at most {MAX_RECORD_DURATION} s of record, got {duration} s"
        )));
    }
    let rate_max = crate::plant_file::MAX_CONTROL_RATE;
    if sample_rate > rate_max {
        return Err(input(format!(
            "vibration test: a sample rate of at most {rate_max} Hz, got {sample_rate} Hz"
        )));
    }
    let samples = (duration * sample_rate).round() + 1.0;
    if samples < 2.0 {
        return Err(input(format!(
            "vibration test: {duration} s at {sample_rate} Hz is less than two samples"
        )));
    }
    if samples > MAX_RECORD_SAMPLES as f64 {
        return Err(input(format!(
            "vibration test: at most {MAX_RECORD_SAMPLES} samples (duration × rate), got {samples}"
        )));
    }
    Ok(samples as usize)
}

/// Records `duration` s of free vibration at `sample_rate` Hz after `excitation`, with the
/// joints at `q_r` (rad). The record starts at the release (t = 0).
pub fn vibration_test(
    config: &EmulatedConfig,
    q_r: &[f64],
    excitation: Excitation,
    duration: f64,
    sample_rate: f64,
) -> Result<GaugeRecord> {
    vibration_test_watched(config, q_r, excitation, duration, sample_rate, &|_| true)
}

/// [`vibration_test`] under a caller's watch: called with the fraction of the record done
/// after every sample, it returns whether to go on (false stops the test with an error).
pub fn vibration_test_watched(
    config: &EmulatedConfig,
    q_r: &[f64],
    excitation: Excitation,
    duration: f64,
    sample_rate: f64,
    watch: &(dyn Fn(f64) -> bool + Sync),
) -> Result<GaugeRecord> {
    let samples = check_record_length(duration, sample_rate)?;
    if config.gauges.is_empty() {
        return Err(input("vibration test: the plant has no strain gauges"));
    }
    let mut cfg = config.clone();
    cfg.period = 1.0 / sample_rate;
    let mut plant = EmulatedPlant::new(cfg, q_r, JointMode::Locked)?;
    let model = plant.model().clone();
    let (m, s) = (model.n_rigid(), model.n_elastic());
    let beam = model
        .beams()
        .last()
        .ok_or_else(|| input("vibration test: the model has no flexible link"))?
        .clone();
    let b0 = beam.first_coord - m;
    let hinge = beam.hinge_coord.map(|h| h - m);
    let l = beam.fem.length;
    let numerical = |e: flex_multibody::DynamicsError| ExperimentError::Numerical(e.to_string());
    // Generalised force (on the elastic coordinates) of a unit force along the bending
    // direction at x on the beam: the hinge sees its moment arm x, the beam its shape functions
    // (through the modal basis of a reduced beam).
    let point_force = |x: f64| -> Result<DVector<f64>> {
        let mut f = DVector::zeros(s);
        if let Some(h) = hinge {
            f[h] = x;
        }
        for (i, c) in beam
            .coefficients(x, false)
            .map_err(numerical)?
            .iter()
            .enumerate()
        {
            f[b0 + i] += c;
        }
        Ok(f)
    };
    let mut ws = model.workspace();
    let mut q0 = vec![0.0; m + s];
    q0[..m].copy_from_slice(q_r);
    let zeros = vec![0.0; m + s];
    let (mass, _) = model.mass_and_nonlinear(&mut ws, &q0, &zeros)?;
    let mee: DMatrix<f64> = mass.view((m, m), (s, s)).clone_owned();
    let singular = || ExperimentError::Numerical("vibration test: singular elastic matrix".into());
    let (qe, qde) = match excitation {
        Excitation::Pluck => {
            let f = point_force(l)?;
            let shape = model
                .stiffness()
                .clone()
                .cholesky()
                .ok_or_else(singular)?
                .solve(&f);
            // f·q is the tip displacement along the bending direction (to first order).
            let scale = PLUCK_TIP / f.dot(&shape);
            (shape * scale, DVector::zeros(s))
        }
        Excitation::Strike | Excitation::Slap => {
            let (f, target) = match (excitation, hinge) {
                (Excitation::Strike, _) => (point_force(l / 2.0)?, STRIKE_VELOCITY),
                (_, Some(h)) => (
                    DVector::from_fn(s, |i, _| if i == h { 1.0 } else { 0.0 }),
                    SLAP_RATE,
                ),
                (_, None) => {
                    // A unit moment at the tip: the tip slope's coefficients.
                    let mut f = DVector::zeros(s);
                    for (i, c) in beam
                        .coefficients(l, true)
                        .map_err(numerical)?
                        .iter()
                        .enumerate()
                    {
                        f[b0 + i] = *c;
                    }
                    (f, SLAP_RATE)
                }
            };
            let v = mee.clone().cholesky().ok_or_else(singular)?.solve(&f);
            let scale = target / f.dot(&v);
            (DVector::zeros(s), v * scale)
        }
    };
    plant.set_elastic(qe.as_slice(), qde.as_slice())?;
    let g = plant.gauges().len();
    let mut t = Vec::with_capacity(samples);
    let mut moments = vec![Vec::with_capacity(samples); g];
    let zeros_tau = vec![0.0; m];
    for k in 0..samples {
        if !watch(k as f64 / samples as f64) {
            return Err(ExperimentError::Numerical(
                "vibration test: stopped by the caller".into(),
            ));
        }
        let meas = if k == 0 {
            plant.measurement()
        } else {
            plant.step(&zeros_tau)?
        };
        t.push(meas.t);
        for (col, &v) in moments.iter_mut().zip(&meas.moments) {
            col.push(v);
        }
    }
    Ok(GaugeRecord {
        t,
        dt: 1.0 / sample_rate,
        names: (1..=g).map(|i| format!("M{i}")).collect(),
        moments,
    })
}
