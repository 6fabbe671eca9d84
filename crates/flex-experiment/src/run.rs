//! Running a trajectory on a plant, the 100 Hz log, and its analysis as in thesis §4.3.3–4.3.5:
//! tracking errors (table 4.4), the strain energy estimated from the gauges (eq. 4.2–4.5,
//! fig. 4.14) and the measured objective costs (tables 4.6 and 4.8).

use crate::controller::PdController;
use crate::error::{input, ExperimentError, Result};
use crate::gauges::GaugeEstimator;
use crate::plant::{GaugeSite, Plant};
use crate::records::Table;
use flex_pmp::problem::{Costs, Problem};

/// One 100 Hz log row.
#[derive(Debug, Clone, PartialEq)]
pub struct LogRow {
    /// Time, s.
    pub t: f64,
    /// Commanded (interpolated set-point) angles, rad.
    pub q_cmd: Vec<f64>,
    /// Commanded rates, rad/s.
    pub qd_cmd: Vec<f64>,
    /// Measured (encoder) angles, rad.
    pub q: Vec<f64>,
    /// Measured rates, rad/s.
    pub qd: Vec<f64>,
    /// Torques applied over the control period ending at `t`, N·m.
    pub tau: Vec<f64>,
    /// Gauge moments, N·m.
    pub moments: Vec<f64>,
}

/// The log of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentLog {
    /// Joint names, chain order.
    pub joints: Vec<String>,
    /// The plant's gauges.
    pub gauges: Vec<GaugeSite>,
    /// Rows at the log rate.
    pub rows: Vec<LogRow>,
}

impl ExperimentLog {
    /// CSV header: `t`, then per joint `q_cmd_<j>`, `qd_cmd_<j>`, `q_<j>`, `qd_<j>`, `tau_<j>`,
    /// then `M1`, `M2`, ... (units rad, rad/s, N·m).
    pub fn header(&self) -> Vec<String> {
        let mut h = vec!["t".to_owned()];
        for pre in ["q_cmd_", "qd_cmd_", "q_", "qd_", "tau_"] {
            h.extend(self.joints.iter().map(|j| format!("{pre}{j}")));
        }
        h.extend((1..=self.gauges.len()).map(|i| format!("M{i}")));
        h
    }

    /// The log as a table (`log.csv`): [`ExperimentLog::header`], one row per log row.
    pub fn to_table(&self) -> Table {
        let mut table = Table::new(self.header());
        for row in self.row_values() {
            table.push(row);
        }
        table
    }

    /// The rows in [`ExperimentLog::header`] order.
    pub fn row_values(&self) -> impl Iterator<Item = Vec<f64>> + '_ {
        self.rows.iter().map(|r| {
            let mut v = vec![r.t];
            for part in [&r.q_cmd, &r.qd_cmd, &r.q, &r.qd, &r.tau, &r.moments] {
                v.extend_from_slice(part);
            }
            v
        })
    }
}

/// How far (rad) a measured joint angle may stray from its set point before the run is called
/// diverged: an unstable loop grows without bound and passes it within a few periods of its
/// oscillation, while the worst tracking of the thesis's runs (table 4.4) is below 1°.
pub const DIVERGENCE_ANGLE: f64 = std::f64::consts::FRAC_PI_4;

/// Runs `controller` on `plant` for `duration` s, logging every `log_period` s (which must be a
/// whole number of control periods, to 1e-9 relative). The first row is the reading at t = 0.
pub fn run_trajectory(
    plant: &mut dyn Plant,
    controller: &mut PdController,
    joints: Vec<String>,
    duration: f64,
    log_period: f64,
) -> Result<ExperimentLog> {
    run_trajectory_watched(plant, controller, joints, duration, log_period, &|_| true)
}

/// [`run_trajectory`] under a caller's watch: called with the fraction of the run done at
/// every log row, it returns whether to go on (false stops the run with an error). A run whose
/// joints stray more than [`DIVERGENCE_ANGLE`] from their set points, or whose dynamics fail,
/// has diverged: an error naming the gains.
pub fn run_trajectory_watched(
    plant: &mut dyn Plant,
    controller: &mut PdController,
    joints: Vec<String>,
    duration: f64,
    log_period: f64,
    watch: &(dyn Fn(f64) -> bool + Sync),
) -> Result<ExperimentLog> {
    let dt = plant.period();
    let ratio = log_period / dt;
    let every = ratio.round();
    if !(every >= 1.0 && (ratio - every).abs() <= 1e-9 * ratio) {
        return Err(input(format!(
            "the log period {log_period} s is not a whole number of control periods ({dt} s)"
        )));
    }
    if !(duration.is_finite() && duration > 0.0) {
        return Err(input(format!(
            "run duration must be positive, got {duration} s"
        )));
    }
    let every = every as usize;
    let ticks = (duration / dt).round() as usize;
    let m = plant.joints();
    if joints.len() != m {
        return Err(input(format!(
            "{} joint names for a plant with {m} joints",
            joints.len()
        )));
    }
    let mut tau = vec![0.0; m];
    let mut log = ExperimentLog {
        joints,
        gauges: plant.gauges().to_vec(),
        rows: Vec::with_capacity(ticks / every + 1),
    };
    let record =
        |log: &mut ExperimentLog, controller: &PdController, meas: &crate::plant::Measurement| {
            let (mut qc, mut qdc) = (vec![0.0; m], vec![0.0; m]);
            controller.desired(meas.t, &mut qc, &mut qdc);
            log.rows.push(LogRow {
                t: meas.t,
                q_cmd: qc,
                qd_cmd: qdc,
                q: meas.angles.clone(),
                qd: meas.rates.clone(),
                tau: meas.torques.clone(),
                moments: meas.moments.clone(),
            });
        };
    let rate = 1.0 / dt;
    let diverged = |controller: &PdController, why: String| {
        ExperimentError::Numerical(format!(
            "the closed loop diverged {why}: the PD gains {} are unstable on this plant at its {rate} Hz control rate (lower the gains or raise the plant's control_rate)",
            controller.gains().describe()
        ))
    };
    record(&mut log, controller, plant.measurement());
    for k in 1..=ticks {
        controller.torque(plant.measurement(), &mut tau);
        let meas = match plant.step(&tau) {
            Ok(meas) => meas,
            Err(ExperimentError::Dynamics(e)) => {
                return Err(diverged(
                    controller,
                    format!("at t = {:.4} s ({e})", k as f64 * dt),
                ))
            }
            Err(e) => return Err(e),
        };
        if k % every == 0 {
            record(&mut log, controller, meas);
            let row = log.rows.last().expect("a row was just recorded");
            let far = (0..m).find(|&j| {
                // NaN counts as diverged.
                let e = (row.q[j] - row.q_cmd[j]).abs();
                e.is_nan() || e > DIVERGENCE_ANGLE
            });
            if let Some(j) = far {
                return Err(diverged(
                    controller,
                    format!(
                        "at t = {:.4} s (joint {} is {:.1}° from its set point)",
                        row.t,
                        log.joints[j],
                        (row.q[j] - row.q_cmd[j]).abs().to_degrees()
                    ),
                ));
            }
            if !watch(k as f64 / ticks as f64) {
                return Err(ExperimentError::Numerical(
                    "run stopped by the caller".into(),
                ));
            }
        }
    }
    Ok(log)
}

/// Maximum absolute tracking errors per joint (table 4.4).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TrackingErrors {
    /// max |q_cmd − q|, degrees.
    pub angle_deg: Vec<f64>,
    /// max |q̇_cmd − q̇|, rad/s.
    pub rate_rad_s: Vec<f64>,
}

/// Table 4.4's errors over every row of `log`.
pub fn tracking_errors(log: &ExperimentLog) -> TrackingErrors {
    let m = log.joints.len();
    let mut e = TrackingErrors {
        angle_deg: vec![0.0; m],
        rate_rad_s: vec![0.0; m],
    };
    for r in &log.rows {
        for j in 0..m {
            e.angle_deg[j] = e.angle_deg[j].max((r.q_cmd[j] - r.q[j]).abs().to_degrees());
            e.rate_rad_s[j] = e.rate_rad_s[j].max((r.qd_cmd[j] - r.qd[j]).abs());
        }
    }
    e
}

/// Gauge estimators for every beam of the planning model: the two gauges on beam b feed
/// beam b's estimator. Fails unless every planning beam has exactly two gauges.
pub fn estimators(
    problem: &Problem,
    gauges: &[GaugeSite],
) -> Result<Vec<(GaugeEstimator, [usize; 2])>> {
    let mut out = Vec::new();
    for (b, info) in problem.model.beams().iter().enumerate() {
        let idx: Vec<usize> = (0..gauges.len()).filter(|&g| gauges[g].beam == b).collect();
        let [g1, g2] = idx[..] else {
            return Err(input(format!(
                "beam {b} of the planning model has {} strain gauges on the plant; the estimate of eq. 4.2–4.5 needs exactly 2",
                idx.len()
            )));
        };
        out.push((
            GaugeEstimator::for_beam(info, gauges[g1].x, gauges[g2].x)?,
            [g1, g2],
        ));
    }
    Ok(out)
}

/// What the analysis of a run yields.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    /// Table 4.4's errors.
    pub tracking: TrackingErrors,
    /// (t s, estimated strain energy J) per log row: fig. 4.14.
    pub strain_energy: Vec<(f64, f64)>,
    /// Measured costs (table 4.6): Final from the state at T, Strain and Inputs by the
    /// trapezoidal rule over [0, T].
    pub costs: Costs,
    /// Joint rates by first-order differences of the encoder angles (fig. 4.10–4.12's
    /// "experimental" curve), rad/s: `rates_fd[j]` is a list of (t, q̇).
    pub rates_fd: Vec<Vec<(f64, f64)>>,
}

/// The planning model's state x = (q_r, q_e, q̇_r, q̇_e) estimated at every log row: angles and
/// rates measured, beam coordinates from the gauges, their rates by central differences, and
/// virtual hinges at 0 (no sensor sees them, as in the thesis).
pub fn estimated_states(problem: &Problem, log: &ExperimentLog) -> Result<Vec<Vec<f64>>> {
    let est = estimators(problem, &log.gauges)?;
    let (m, n) = (problem.model.n_rigid(), problem.model.n_coords());
    let mut xs: Vec<Vec<f64>> = log
        .rows
        .iter()
        .map(|r| {
            let mut x = vec![0.0; 2 * n];
            x[..m].copy_from_slice(&r.q);
            x[n..n + m].copy_from_slice(&r.qd);
            for (b, (e, [g1, g2])) in est.iter().enumerate() {
                let first = problem.model.beams()[b].first_coord;
                let dofs = e.n_coords();
                e.coordinates(r.moments[*g1], r.moments[*g2], &mut x[first..first + dofs]);
            }
            x
        })
        .collect();
    let k = xs.len();
    if k >= 2 {
        for i in 0..k {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(k - 1));
            let dt = log.rows[b].t - log.rows[a].t;
            for c in m..n {
                xs[i][n + c] = (xs[b][c] - xs[a][c]) / dt;
            }
        }
    }
    Ok(xs)
}

/// Analyses a run of `problem`'s task: tracking errors, strain energy and measured costs.
pub fn analyse(problem: &Problem, log: &ExperimentLog) -> Result<Analysis> {
    if log.rows.len() < 2 {
        return Err(input("the log has fewer than 2 rows"));
    }
    let xs = estimated_states(problem, log)?;
    let m = problem.model.n_rigid();
    let t_end = problem.task.duration;
    let ts: Vec<f64> = log.rows.iter().map(|r| r.t).collect();
    let est = estimators(problem, &log.gauges)?;
    let strain_energy = log
        .rows
        .iter()
        .map(|r| {
            (
                r.t,
                est.iter()
                    .map(|(e, [a, b])| e.strain_energy(r.moments[*a], r.moments[*b]))
                    .sum(),
            )
        })
        .collect();
    // The row at T (the log grid contains it when the run lasts at least T).
    let i_end = ts
        .iter()
        .enumerate()
        .min_by(|a, b| (a.1 - t_end).abs().total_cmp(&(b.1 - t_end).abs()))
        .map_or(0, |(i, _)| i);
    if (ts[i_end] - t_end).abs() > 0.5 * (ts[1] - ts[0]) {
        return Err(input(format!(
            "the run ends at {} s, before the task's duration {t_end} s",
            ts[ts.len() - 1]
        )));
    }
    let final_ = problem.final_cost(&xs[i_end]);
    let mut strain = 0.0;
    let mut inputs = 0.0;
    let accel = |i: usize, u: &mut [f64]| {
        let (a, b) = (i.saturating_sub(1), (i + 1).min(ts.len() - 1));
        for j in 0..m {
            u[j] = (log.rows[b].qd[j] - log.rows[a].qd[j]) / (ts[b] - ts[a]);
        }
    };
    let (mut u0, mut u1) = (vec![0.0; m], vec![0.0; m]);
    for i in 0..i_end {
        let h = ts[i + 1] - ts[i];
        strain += 0.5 * h * (problem.strain_rate(&xs[i]) + problem.strain_rate(&xs[i + 1]));
        accel(i, &mut u0);
        accel(i + 1, &mut u1);
        inputs += 0.5 * h * (problem.input_rate(&u0) + problem.input_rate(&u1));
    }
    let rates_fd = (0..m)
        .map(|j| {
            log.rows
                .windows(2)
                .map(|w| (w[1].t, (w[1].q[j] - w[0].q[j]) / (w[1].t - w[0].t)))
                .collect()
        })
        .collect();
    Ok(Analysis {
        tracking: tracking_errors(log),
        strain_energy,
        costs: Costs::new(final_, strain, inputs),
        rates_fd,
    })
}
