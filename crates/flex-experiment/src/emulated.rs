//! The emulated testbed: torque-driven forward dynamics of a "truth" model that may differ from
//! the planning model (more beam elements, structural damping, perturbed parameters), seen
//! through noisy, quantised sensors and driven through torque-limited amplifiers.
//!
//! Integration: classical fixed-step RK4, several sub-steps per control period. The torque is
//! piecewise constant (held between control ticks), so the right-hand side jumps at every tick:
//! a variable-step method would restart 4000 times a second and gain nothing. The sub-step is
//! chosen from the truth model's highest natural frequency ω_max so that ω_max·h ≤ 1, well
//! inside RK4's stability interval (2√2 ≈ 2.83 on the imaginary axis), and for a trajectory run
//! refined from the closed loop under the PD gains ([`EmulatedPlant::fit_step_to_loop`]). RK4
//! damps a mode at a ratio of about (ω h)⁵/144: at most 0.7 % for the stiffest mode, and below
//! 1e-7 for the modes that carry the strain energy (ω h ≲ 0.1 at the testbed's 4000 Hz).

use crate::error::{input, Result};
use crate::plant::{GaugeSite, Measurement, Plant};
use crate::rng::Noise;
use flex_multibody::desc::ChainDesc;
use flex_multibody::{GravityStiffness, Model, Workspace};
use nalgebra::{DMatrix, DVector};

/// Most RK4 sub-steps per control period: 1000 resolve a loop frequency of 1000 × the control
/// rate, far beyond any gains a real controller at that rate could use.
pub const MAX_SUBSTEPS: usize = 1000;

/// Sensor imperfections of the emulated testbed.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorConfig {
    /// Encoder counts per revolution (angles are rounded to multiples of 2π/counts); `None`:
    /// no quantisation.
    pub encoder_counts: Option<u64>,
    /// Standard deviation of the angle noise added before quantisation, rad.
    pub angle_noise: f64,
    /// Standard deviation of the joint-rate noise, rad/s.
    pub rate_noise: f64,
    /// Standard deviation of the gauge noise, N·m.
    pub gauge_noise: f64,
    /// Seed of the noise generator.
    pub seed: u64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        SensorConfig {
            encoder_counts: None,
            angle_noise: 0.0,
            rate_noise: 0.0,
            gauge_noise: 0.0,
            seed: 1,
        }
    }
}

/// Everything the emulated plant is built from (usually read from a plant file by
/// [`crate::plant_file`]).
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatedConfig {
    /// The truth model.
    pub truth: ChainDesc,
    /// Control period, s (0.25 ms for the testbed's 4000 Hz).
    pub period: f64,
    /// Modal structural damping ratio of every elastic mode (dimensionless, ≥ 0).
    pub damping_ratio: f64,
    /// Sensor imperfections.
    pub sensors: SensorConfig,
    /// Strain gauges (positions on the truth beams, m from their roots).
    pub gauges: Vec<GaugeSite>,
    /// Torque limit per joint, N·m (> 0; `f64::INFINITY` for none).
    pub torque_limits: Vec<f64>,
    /// The testbed's PD gains, when the plant file gives them (a task's `[controller]` table
    /// takes precedence).
    pub gains: Option<crate::controller::PdGains>,
}

/// How the joints move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointMode {
    /// Driven by the commanded torques.
    Driven,
    /// Motors and air bearings off (thesis §4.2.3): the joints do not move and only the elastic
    /// coordinates vibrate; torque commands are ignored.
    Locked,
}

/// The emulated testbed (see the module documentation).
#[derive(Debug, Clone)]
pub struct EmulatedPlant {
    model: Model,
    ws: Workspace,
    mode: JointMode,
    period: f64,
    substeps: usize,
    damping: DMatrix<f64>,
    sensors: SensorConfig,
    gauges: Vec<GaugeSite>,
    limits: Vec<f64>,
    noise: Noise,
    t: f64,
    /// Generalised coordinates and rates (m + s each).
    q: Vec<f64>,
    qd: Vec<f64>,
    meas: Measurement,
    // RK4 scratch.
    k: [Vec<f64>; 8],
    qs: Vec<f64>,
    qds: Vec<f64>,
    forces: Vec<f64>,
}

impl EmulatedPlant {
    /// The plant at rest at joint angles `q_r` (rad) with the beams undeformed, its joints
    /// `mode`.
    pub fn new(config: EmulatedConfig, q_r: &[f64], mode: JointMode) -> Result<Self> {
        let model = Model::new(config.truth.clone());
        let (m, s) = (model.n_rigid(), model.n_elastic());
        if q_r.len() != m {
            return Err(input(format!(
                "the truth model {} has {m} joints, got {} initial angles",
                config.truth.name,
                q_r.len()
            )));
        }
        if !(config.period.is_finite() && config.period > 0.0) {
            return Err(input(format!(
                "control period must be positive, got {} s",
                config.period
            )));
        }
        if !(config.damping_ratio.is_finite() && (0.0..1.0).contains(&config.damping_ratio)) {
            return Err(input(format!(
                "damping ratio must lie in [0, 1), got {}",
                config.damping_ratio
            )));
        }
        if config.torque_limits.len() != m
            || config.torque_limits.iter().any(|&l| l.is_nan() || l <= 0.0)
        {
            return Err(input(format!("torque limits: need {m} positive values")));
        }
        for g in &config.gauges {
            let b = model.beams().get(g.beam).ok_or_else(|| {
                input(format!(
                    "a gauge is on beam {} but the truth model has {} beams",
                    g.beam,
                    model.beams().len()
                ))
            })?;
            if !(g.x > 0.0 && g.x <= b.fem.length) {
                return Err(input(format!(
                    "gauge at {} m lies outside beam {} (0, {}] m",
                    g.x, g.beam, b.fem.length
                )));
            }
        }
        let mut ws = model.workspace();
        let (damping, omega_max) = if s > 0 {
            let modes = model.natural_modes(&mut ws, q_r, GravityStiffness::Include)?;
            let zeros = vec![0.0; m + s];
            let mut q0 = zeros.clone();
            q0[..m].copy_from_slice(q_r);
            let (mass, _) = model.mass_and_nonlinear(&mut ws, &q0, &zeros)?;
            let mee = mass.view((m, m), (s, s)).clone_owned();
            // C = M Φ diag(2ζω) Φᵀ M gives ΦᵀCΦ = diag(2ζω) for M-orthonormal Φ: each mode
            // decays with the same ratio ζ.
            let w: Vec<f64> = modes
                .frequencies_hz
                .iter()
                .map(|f| 2.0 * std::f64::consts::PI * f)
                .collect();
            let diag = DMatrix::from_diagonal(&DVector::from_iterator(
                w.len(),
                w.iter().map(|wi| 2.0 * config.damping_ratio * wi),
            ));
            let mp = &mee * &modes.shapes;
            let c = &mp * diag * mp.transpose();
            (c, w.iter().fold(0.0_f64, |a, &b| a.max(b)))
        } else {
            (DMatrix::zeros(0, 0), 0.0)
        };
        let substeps = ((config.period * omega_max).ceil() as usize).max(1);
        let n = m + s;
        let mut q = vec![0.0; n];
        q[..m].copy_from_slice(q_r);
        let gauges = config.gauges.clone();
        let mut plant = EmulatedPlant {
            ws,
            mode,
            period: config.period,
            substeps,
            damping,
            noise: Noise::new(config.sensors.seed),
            sensors: config.sensors,
            limits: config.torque_limits,
            t: 0.0,
            q,
            qd: vec![0.0; n],
            meas: Measurement::zeros(m, gauges.len()),
            gauges,
            k: std::array::from_fn(|_| vec![0.0; n]),
            qs: vec![0.0; n],
            qds: vec![0.0; n],
            forces: vec![0.0; n],
            model,
        };
        plant.sense()?;
        Ok(plant)
    }

    /// The truth model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// RK4 sub-steps per control period.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Refines the RK4 sub-step for the closed loop under the PD `gains`, linearised about
    /// each joint configuration of `configurations` (rad; e.g. samples of the desired
    /// trajectory): M ẍ + (C + K_d) ẋ + (K + K_p) x = 0 over all coordinates, with the gains on
    /// the joints. Stiff gains raise the loop's frequencies far above the locked-joint modes
    /// the plant was built with (a light distal joint under a large K_p), and RK4 is unstable
    /// beyond |λ| h ≈ 2.8; the sub-step is chosen so that |λ_max| h ≤ 1, as for the modes. The
    /// sub-step only ever shrinks. Errors if the gains do not fit the model.
    pub fn fit_step_to_loop(
        &mut self,
        gains: &crate::controller::PdGains,
        configurations: &[Vec<f64>],
    ) -> Result<()> {
        let (m, s) = (self.model.n_rigid(), self.model.n_elastic());
        let n = m + s;
        if gains.kp.len() != m || gains.kd.len() != m {
            return Err(input(format!(
                "PD gains: need {m} proportional and {m} derivative gains"
            )));
        }
        let mut stiffness = DMatrix::zeros(n, n);
        let mut damping = DMatrix::zeros(n, n);
        for j in 0..m {
            stiffness[(j, j)] = gains.kp[j];
            damping[(j, j)] = gains.kd[j];
        }
        if s > 0 {
            stiffness
                .view_mut((m, m), (s, s))
                .copy_from(self.model.stiffness());
            damping.view_mut((m, m), (s, s)).copy_from(&self.damping);
        }
        let zeros = vec![0.0; n];
        let mut q = vec![0.0; n];
        let mut omega_max = 0.0_f64;
        for q_r in configurations {
            if q_r.len() != m {
                return Err(input(format!(
                    "a configuration of {} angles for a plant with {m} joints",
                    q_r.len()
                )));
            }
            q[..m].copy_from_slice(q_r);
            let (mass, _) = self.model.mass_and_nonlinear(&mut self.ws, &q, &zeros)?;
            let lu = mass
                .clone_owned()
                .cholesky()
                .ok_or(flex_multibody::DynamicsError::NotPositiveDefinite)?;
            let mut a = DMatrix::zeros(2 * n, 2 * n);
            a.view_mut((0, n), (n, n)).fill_with_identity();
            a.view_mut((n, 0), (n, n))
                .copy_from(&(-lu.solve(&stiffness)));
            a.view_mut((n, n), (n, n)).copy_from(&(-lu.solve(&damping)));
            let largest = a
                .complex_eigenvalues()
                .iter()
                .fold(0.0_f64, |acc, l| acc.max(l.norm()));
            if !largest.is_finite() {
                return Err(crate::error::ExperimentError::Numerical(
                    "the closed loop's eigenvalues are not finite".into(),
                ));
            }
            omega_max = omega_max.max(largest);
        }
        let needed = (self.period * omega_max).ceil().max(1.0);
        if needed > MAX_SUBSTEPS as f64 {
            return Err(input(format!(
                "the closed loop under the PD gains {} needs {needed} RK4 sub-steps per control period (at most {MAX_SUBSTEPS}): the gains are far too stiff for this plant",
                gains.describe()
            )));
        }
        self.substeps = self.substeps.max(needed as usize);
        Ok(())
    }

    /// The true generalised coordinates q = (q_r, q_e) and rates (not what the sensors see).
    pub fn state(&self) -> (&[f64], &[f64]) {
        (&self.q, &self.qd)
    }

    /// Sets the true elastic coordinates and rates (length s each), e.g. the initial condition
    /// of a vibration test, and re-reads the sensors.
    pub fn set_elastic(&mut self, qe: &[f64], qde: &[f64]) -> Result<()> {
        let m = self.model.n_rigid();
        let s = self.model.n_elastic();
        if qe.len() != s || qde.len() != s {
            return Err(input(format!(
                "the truth model has {s} elastic coordinates"
            )));
        }
        self.q[m..].copy_from_slice(qe);
        self.qd[m..].copy_from_slice(qde);
        self.sense()
    }

    /// q̈ at (q, q̇) under applied joint torques `tau`, into `qdd`.
    fn accel(&mut self, which: usize, tau: &[f64]) -> Result<()> {
        let (m, n) = (self.model.n_rigid(), self.model.n_coords());
        let (q, qd) = (&self.qs, &self.qds);
        let qdd = &mut self.k[which];
        match self.mode {
            JointMode::Driven => {
                self.forces[..m].copy_from_slice(tau);
                for a in 0..n - m {
                    let mut f = 0.0;
                    for b in 0..n - m {
                        f -= self.damping[(a, b)] * qd[m + b];
                    }
                    self.forces[m + a] = f;
                }
                self.model
                    .forward_dynamics_with_forces(&mut self.ws, q, qd, &self.forces, qdd)?;
            }
            JointMode::Locked => {
                let s = n - m;
                let (mass, h) = self.model.mass_and_nonlinear(&mut self.ws, q, qd)?;
                let k = self.model.stiffness();
                // The truth model's own structural damping acts besides the plant's.
                let d = self.model.damping();
                let mee = mass.view((m, m), (s, s)).clone_owned();
                let mut rhs = DVector::zeros(s);
                for a in 0..s {
                    let mut f = -h[m + a];
                    for b in 0..s {
                        f -= k[(a, b)] * q[m + b] + self.damping[(a, b)] * qd[m + b];
                    }
                    if self.model.is_damped() {
                        for b in 0..s {
                            f -= d[(a, b)] * qd[m + b];
                        }
                    }
                    rhs[a] = f;
                }
                let chol = mee
                    .cholesky()
                    .ok_or(flex_multibody::DynamicsError::NotPositiveDefinite)?;
                let x = chol.solve(&rhs);
                qdd[..m].fill(0.0);
                qdd[m..].copy_from_slice(x.as_slice());
            }
        }
        Ok(())
    }

    /// One RK4 step of length `h` with torques `tau`. k[0..4] hold q̇-stage values, k[4..8] q̈.
    fn rk4(&mut self, h: f64, tau: &[f64]) -> Result<()> {
        let n = self.q.len();
        // Stage velocities are kept in k[0..4]; stage accelerations in k[4..8].
        let coef = [0.0, 0.5, 0.5, 1.0];
        for stage in 0..4 {
            for i in 0..n {
                if stage == 0 {
                    self.qs[i] = self.q[i];
                    self.qds[i] = self.qd[i];
                } else {
                    self.qs[i] = self.q[i] + coef[stage] * h * self.k[stage - 1][i];
                    self.qds[i] = self.qd[i] + coef[stage] * h * self.k[4 + stage - 1][i];
                }
            }
            self.k[stage].copy_from_slice(&self.qds);
            self.accel(4 + stage, tau)?;
        }
        for i in 0..n {
            self.q[i] +=
                h / 6.0 * (self.k[0][i] + 2.0 * self.k[1][i] + 2.0 * self.k[2][i] + self.k[3][i]);
            self.qd[i] +=
                h / 6.0 * (self.k[4][i] + 2.0 * self.k[5][i] + 2.0 * self.k[6][i] + self.k[7][i]);
        }
        Ok(())
    }

    /// Reads the sensors at the current true state.
    fn sense(&mut self) -> Result<()> {
        let m = self.model.n_rigid();
        self.meas.t = self.t;
        let res = self
            .sensors
            .encoder_counts
            .map(|c| 2.0 * std::f64::consts::PI / c as f64);
        for i in 0..m {
            let a = self.q[i] + self.noise.gaussian(self.sensors.angle_noise);
            self.meas.angles[i] = match res {
                Some(r) => (a / r).round() * r,
                None => a,
            };
            self.meas.rates[i] = self.qd[i] + self.noise.gaussian(self.sensors.rate_noise);
        }
        for (g, site) in self.gauges.iter().enumerate() {
            let beam = &self.model.beams()[site.beam];
            let first = beam.first_coord;
            // EI w''(x) from the beam's coordinates (through the modal basis of a reduced beam).
            let mom = beam
                .bending_moment(site.x, &self.q[first..first + beam.n_coords()])
                .map_err(|e| crate::error::ExperimentError::Numerical(format!("gauge: {e}")))?;
            self.meas.moments[g] = mom + self.noise.gaussian(self.sensors.gauge_noise);
        }
        Ok(())
    }
}

impl Plant for EmulatedPlant {
    fn joints(&self) -> usize {
        self.model.n_rigid()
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
        let m = self.model.n_rigid();
        if torque.len() != m {
            return Err(input(format!(
                "torque command has {} entries, the plant has {m} joints",
                torque.len()
            )));
        }
        if torque.iter().any(|t| !t.is_finite()) {
            return Err(crate::error::ExperimentError::Numerical(
                "non-finite torque command".into(),
            ));
        }
        let mut applied = std::mem::take(&mut self.meas.torques);
        for i in 0..m {
            applied[i] = match self.mode {
                JointMode::Driven => torque[i].clamp(-self.limits[i], self.limits[i]),
                JointMode::Locked => 0.0,
            };
        }
        let h = self.period / self.substeps as f64;
        let result = (0..self.substeps).try_for_each(|_| self.rk4(h, &applied));
        self.meas.torques = applied;
        result?;
        // t = k·period exactly rather than a running sum, so log times stay on the grid.
        let ticks = (self.t / self.period).round() + 1.0;
        self.t = ticks * self.period;
        self.sense()?;
        Ok(&self.meas)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::PdGains;
    use crate::plant_file::ideal_plant;
    use flex_multibody::file::parse_model;

    /// One rigid rod (0.5 m, 2 kg) on a vertical axis: inertia m L²/3 about the joint.
    fn rod() -> EmulatedPlant {
        let desc = parse_model(
            "name = \"rod\"\n[[joint]]\nname = \"j\"\naxis = [0, 0, 1]\n[joint.link]\ntype = \"rigid\"\nlength = 0.5\nmass = 2.0\n",
            std::path::Path::new("rod.toml"),
        )
        .unwrap();
        EmulatedPlant::new(ideal_plant(&desc), &[0.0], JointMode::Driven).unwrap()
    }

    /// Closed form: under K_p alone the rod's loop frequency is ω = √(K_p / I), so the RK4
    /// sub-steps per period T are ⌈T ω⌉ (|λ| h ≤ 1); gains the step cannot follow within
    /// MAX_SUBSTEPS are refused naming them.
    #[test]
    fn the_rk4_step_follows_the_closed_loop() {
        let mut plant = rod();
        assert_eq!(plant.substeps(), 1, "a rigid arm has no modes of its own");
        let inertia = 2.0 * 0.5 * 0.5 / 3.0;
        let period = plant.period;
        // T ω = 7.5.
        let kp = inertia * (7.5 / period).powi(2);
        let gains = PdGains {
            kp: vec![kp],
            kd: vec![0.0],
        };
        plant
            .fit_step_to_loop(&gains, &[vec![0.0], vec![1.0]])
            .unwrap();
        assert_eq!(plant.substeps(), 8);
        let stiff = PdGains {
            kp: vec![kp * 1e6],
            kd: vec![0.0],
        };
        let e = rod().fit_step_to_loop(&stiff, &[vec![0.0]]).unwrap_err();
        assert!(e.is_input() && e.to_string().contains("kp = ["), "{e}");
    }
}
