//! A plant that replays a recorded log: the second implementation of [`Plant`], which shows the
//! interface carries no emulator assumptions (a real rig's driver would look the same).
//!
//! The readings are the log's measured angles, rates and gauge moments, linearly interpolated
//! to the control period; the commanded torques are recorded, not acted on.

use crate::error::{input, Result};
use crate::plant::{GaugeSite, Measurement, Plant};
use crate::records::Table;
use crate::run::ExperimentLog;
use crate::trajectory::bracket;
use flex_multibody::file::FileError;
use std::path::Path;

/// Replays `t`, `q_<joint>`, `qd_<joint>` and `M<k>` columns of a log.
#[derive(Debug, Clone)]
pub struct ReplayPlant {
    t: Vec<f64>,
    angles: Vec<Vec<f64>>,
    rates: Vec<Vec<f64>>,
    moments: Vec<Vec<f64>>,
    gauges: Vec<GaugeSite>,
    period: f64,
    meas: Measurement,
    commands: Vec<Vec<f64>>,
}

impl ReplayPlant {
    /// Replays `log` at control period `period` (s).
    pub fn from_log(log: &ExperimentLog, period: f64) -> Result<Self> {
        let m = log.joints.len();
        let g = log.gauges.len();
        let col = |f: &dyn Fn(&crate::run::LogRow) -> &Vec<f64>, n: usize| -> Vec<Vec<f64>> {
            (0..n)
                .map(|i| log.rows.iter().map(|r| f(r)[i]).collect())
                .collect()
        };
        Self::new(
            log.rows.iter().map(|r| r.t).collect(),
            col(&|r| &r.q, m),
            col(&|r| &r.qd, m),
            col(&|r| &r.moments, g),
            log.gauges.clone(),
            period,
        )
    }

    /// Replays a log CSV (as `run-experiment` writes) for `joints` with `gauges`.
    pub fn read(path: &Path, joints: &[&str], gauges: Vec<GaugeSite>, period: f64) -> Result<Self> {
        let table = Table::read(path)?;
        let col = |name: String| {
            table
                .column(&name)
                .map(<[f64]>::to_vec)
                .ok_or_else(|| table.header_error(format!("no column `{name}` to replay")))
        };
        let t = col("t".into())?;
        table.check_increasing(table.index("t").unwrap_or(0))?;
        let angles = joints
            .iter()
            .map(|j| col(format!("q_{j}")))
            .collect::<Result<_, FileError>>()?;
        let rates = joints
            .iter()
            .map(|j| col(format!("qd_{j}")))
            .collect::<Result<_, FileError>>()?;
        let moments = (1..=gauges.len())
            .map(|k| col(format!("M{k}")))
            .collect::<Result<_, FileError>>()?;
        Self::new(t, angles, rates, moments, gauges, period)
    }

    fn new(
        t: Vec<f64>,
        angles: Vec<Vec<f64>>,
        rates: Vec<Vec<f64>>,
        moments: Vec<Vec<f64>>,
        gauges: Vec<GaugeSite>,
        period: f64,
    ) -> Result<Self> {
        if t.len() < 2 {
            return Err(input("a replayed log needs at least 2 rows"));
        }
        if !(period.is_finite() && period > 0.0) {
            return Err(input(format!(
                "control period must be positive, got {period} s"
            )));
        }
        let mut p = ReplayPlant {
            meas: Measurement::zeros(angles.len(), moments.len()),
            t,
            angles,
            rates,
            moments,
            gauges,
            period,
            commands: Vec::new(),
        };
        p.read_at(0.0);
        p.meas.t = p.t[0];
        Ok(p)
    }

    fn read_at(&mut self, t: f64) {
        let (i, w) = bracket(&self.t, t);
        let lerp = |v: &[f64]| (1.0 - w) * v[i] + w * v[i + 1];
        self.meas.t = t;
        for (slot, v) in self.meas.angles.iter_mut().zip(&self.angles) {
            *slot = lerp(v);
        }
        for (slot, v) in self.meas.rates.iter_mut().zip(&self.rates) {
            *slot = lerp(v);
        }
        for (slot, v) in self.meas.moments.iter_mut().zip(&self.moments) {
            *slot = lerp(v);
        }
    }

    /// The torque commands received, one per step.
    pub fn commands(&self) -> &[Vec<f64>] {
        &self.commands
    }
}

impl Plant for ReplayPlant {
    fn joints(&self) -> usize {
        self.angles.len()
    }

    fn gauges(&self) -> &[GaugeSite] {
        &self.gauges
    }

    fn period(&self) -> f64 {
        self.period
    }

    fn measurement(&self) -> &Measurement {
        &self.meas
    }

    fn step(&mut self, torque: &[f64]) -> Result<&Measurement> {
        if torque.len() != self.joints() {
            return Err(input(format!(
                "torque command has {} entries, the log {} joints",
                torque.len(),
                self.joints()
            )));
        }
        self.commands.push(torque.to_vec());
        let ticks = ((self.meas.t - self.t[0]) / self.period).round() + 1.0;
        let t = self.t[0] + ticks * self.period;
        self.read_at(t);
        self.meas.torques = torque.to_vec();
        Ok(&self.meas)
    }
}
