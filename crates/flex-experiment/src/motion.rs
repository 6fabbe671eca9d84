//! A trajectory experiment assembled from its parts (thesis §4.3.3): a task, an emulated
//! plant, the PD gains, set points sampled from the desired trajectory and, beyond the thesis,
//! computed-torque feed-forward; then run on the plant and analysed (§4.3.4–4.3.5). This is
//! what `flex run-experiment TASK --trajectory FILE` does between reading its files and
//! writing its results.

use crate::controller::{FeedForward, PdController, PdGains, SetPoints, THESIS_SET_POINTS};
use crate::emulated::{EmulatedConfig, EmulatedPlant, JointMode};
use crate::error::{input, Result};
use crate::run::{analyse, run_trajectory_watched, Analysis, ExperimentLog};
use crate::trajectory::DesiredTrajectory;
use flex_pmp::problem::Problem;
use flex_pmp::task::Task;

/// Most control periods of one run ((duration + settle) × control rate): 4 million are
/// 1000 s at the testbed's 4000 Hz, a few minutes of computation.
pub const MAX_CONTROL_TICKS: f64 = 4e6;
/// Most log rows of one run ((duration + settle) × log rate).
pub const MAX_LOG_ROWS: f64 = 1e6;
/// Most set points (`--set-points`): more than one per control period adds nothing.
pub const MAX_SET_POINTS: usize = 1_000_000;
/// How far (rad) a trajectory's first and last angles may be from the task's start and goal:
/// a trajectory planned for the task ends on its goal to the optimiser's final error (well
/// below 0.01° on the thesis's tasks), one of another task tens of degrees away.
pub const END_TOLERANCE: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// How far (relative to the task's duration) a trajectory's first and last times may be from
/// 0 and the duration: files print times to 13 digits.
pub const TIME_TOLERANCE: f64 = 1e-6;

/// How a trajectory is run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionOptions {
    /// Set points over the trajectory, linearly interpolated (thesis: 100).
    pub set_points: usize,
    /// Add computed-torque feed-forward from the planning model (not in the thesis).
    pub feedforward: bool,
    /// Seconds of logging after the task's duration, set points held at the goal (≥ 0).
    pub settle: f64,
    /// Log rate, Hz (thesis: 100); the log period must be a whole number of control periods.
    pub log_rate: f64,
}

impl Default for MotionOptions {
    /// The thesis's run: 100 set points, no feed-forward, no settling, a 100 Hz log.
    fn default() -> Self {
        MotionOptions {
            set_points: THESIS_SET_POINTS,
            feedforward: false,
            settle: 0.0,
            log_rate: 100.0,
        }
    }
}

impl MotionOptions {
    /// Checks the settling time and the log rate.
    pub fn check(&self) -> Result<()> {
        if !(self.settle.is_finite() && self.settle >= 0.0) {
            return Err(input(format!(
                "the settling time must be ≥ 0 s, got {} s",
                self.settle
            )));
        }
        if !(self.log_rate.is_finite() && self.log_rate > 0.0) {
            return Err(input(format!(
                "the log rate must be positive, got {} Hz",
                self.log_rate
            )));
        }
        Ok(())
    }
}

/// A task ready to run on a plant: its planning problem, the plant and the PD gains.
#[derive(Debug, Clone)]
pub struct MotionExperiment {
    problem: Problem,
    config: EmulatedConfig,
    gains: PdGains,
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct MotionRun {
    /// The log at the log rate.
    pub log: ExperimentLog,
    /// Tracking errors, strain energy and measured costs.
    pub analysis: Analysis,
    /// Length of the run, s: the task's duration plus the settling time.
    pub duration: f64,
    /// The emulator's RK4 substeps per control period.
    pub substeps: usize,
}

impl MotionExperiment {
    /// The experiment of `task` on the plant `config`: the plant's joints must be the task's
    /// (by name, in chain order); the gains are the task's `[controller]` table, else the plant
    /// file's.
    pub fn new(task: Task, config: EmulatedConfig) -> Result<Self> {
        let names: Vec<&str> = task.model.joints.iter().map(|j| j.name.as_str()).collect();
        let truth: Vec<&str> = config
            .truth
            .joints
            .iter()
            .map(|j| j.name.as_str())
            .collect();
        if names != truth {
            return Err(input(format!(
                "the plant's joints ({}) are not the task's ({})",
                truth.join(", "),
                names.join(", ")
            )));
        }
        let gains = match (&task.controller, &config.gains) {
            (Some(g), _) => PdGains {
                kp: g.kp.clone(),
                kd: g.kd.clone(),
            },
            (None, Some(g)) => g.clone(),
            (None, None) => {
                return Err(input(format!(
                    "no PD gains: add a [controller] table (kp, kd by joint) to {} or to the plant file",
                    task.path.display()
                )))
            }
        };
        let problem = Problem::new(task)?;
        Ok(MotionExperiment {
            problem,
            config,
            gains,
        })
    }

    /// The task's planning problem (its model estimates the state and weighs the costs).
    pub fn problem(&self) -> &Problem {
        &self.problem
    }

    /// The plant.
    pub fn config(&self) -> &EmulatedConfig {
        &self.config
    }

    /// Names of the joints, chain order.
    pub fn joint_names(&self) -> Vec<String> {
        self.problem
            .model
            .joint_names()
            .map(str::to_owned)
            .collect()
    }

    /// Checks `options` ([`MotionOptions::check`]) and the size of the run they ask for: at
    /// most [`MAX_CONTROL_TICKS`] control periods, [`MAX_LOG_ROWS`] log rows and
    /// [`MAX_SET_POINTS`] set points.
    pub fn check_options(&self, options: &MotionOptions) -> Result<()> {
        options.check()?;
        let duration = self.problem.task.duration + options.settle;
        let ticks = duration / self.config.period;
        if ticks > MAX_CONTROL_TICKS {
            return Err(input(format!(
                "the run of {duration} s (task duration + settling time) is {ticks:.3e} control periods at {} Hz, above the ceiling of {MAX_CONTROL_TICKS:e}",
                1.0 / self.config.period
            )));
        }
        let rows = duration * options.log_rate;
        if rows > MAX_LOG_ROWS {
            return Err(input(format!(
                "the run of {duration} s at a {} Hz log rate is {rows:.3e} log rows, above the ceiling of {MAX_LOG_ROWS:e}",
                options.log_rate
            )));
        }
        if options.set_points > MAX_SET_POINTS {
            return Err(input(format!(
                "at most {MAX_SET_POINTS} set points, got {}",
                options.set_points
            )));
        }
        Ok(())
    }

    /// Checks that `desired` is a trajectory of this task: it starts at t = 0 and ends at the
    /// task's duration (to [`TIME_TOLERANCE`] of it), and its first and last angles are the
    /// task's start and goal (to [`END_TOLERANCE`]). The message says what differs.
    pub fn check_trajectory(&self, desired: &DesiredTrajectory) -> Result<()> {
        let task = &self.problem.task;
        let (t0, t1) = desired.span();
        let dt = TIME_TOLERANCE * task.duration;
        if t0.abs() > dt || (t1 - task.duration).abs() > dt {
            return Err(input(format!(
                "the trajectory runs from t = {t0} s to {t1} s, but the task {} runs from 0 to {} s: it is not a trajectory of this task",
                task.name, task.duration
            )));
        }
        let names = self.joint_names();
        let last = desired.t.len() - 1;
        for (what, target, k) in [("start", &task.start, 0), ("goal", &task.goal, last)] {
            for (j, name) in names.iter().enumerate() {
                let q = desired.q[j][k];
                if (q - target[j]).abs() > END_TOLERANCE {
                    return Err(input(format!(
                        "the trajectory's joint {name} is at {:.4}° at t = {} s, but the task {}'s {what} is {:.4}° (tolerance {}°): it is not a trajectory of this task",
                        q.to_degrees(),
                        desired.t[k],
                        task.name,
                        target[j].to_degrees(),
                        END_TOLERANCE.to_degrees()
                    )));
                }
            }
        }
        Ok(())
    }

    /// Runs `desired` from rest at the task's start under the PD controller and analyses the
    /// log.
    pub fn run(&self, desired: &DesiredTrajectory, options: &MotionOptions) -> Result<MotionRun> {
        self.run_watched(desired, options, &|_| true)
    }

    /// [`MotionExperiment::run`] under a caller's watch: called with the fraction of the run
    /// done at every log row, it returns whether to go on (false stops the run with an error).
    /// The options are checked first ([`MotionExperiment::check_options`]), and the emulator's
    /// RK4 step is fitted to the closed loop along the trajectory
    /// ([`EmulatedPlant::fit_step_to_loop`]).
    pub fn run_watched(
        &self,
        desired: &DesiredTrajectory,
        options: &MotionOptions,
        watch: &(dyn Fn(f64) -> bool + Sync),
    ) -> Result<MotionRun> {
        self.check_options(options)?;
        let problem = &self.problem;
        let points = SetPoints::sample(desired, options.set_points)?;
        let ff = if options.feedforward {
            Some(FeedForward::new(&problem.model, desired, &points)?)
        } else {
            None
        };
        let mut controller = PdController::new(self.gains.clone(), points, ff)?;
        let mut plant =
            EmulatedPlant::new(self.config.clone(), &problem.task.start, JointMode::Driven)?;
        plant.fit_step_to_loop(&self.gains, &loop_configurations(desired))?;
        let duration = problem.task.duration + options.settle;
        let log = run_trajectory_watched(
            &mut plant,
            &mut controller,
            self.joint_names(),
            duration,
            1.0 / options.log_rate,
            watch,
        )?;
        let analysis = analyse(problem, &log)?;
        let (peak, _) = analysis.peak_strain_energy();
        if !(peak.is_finite() && analysis.costs.total.is_finite()) {
            return Err(crate::error::ExperimentError::Numerical(format!(
                "the run's strain-energy estimate or costs are not finite (peak {peak} J, total cost {}): the gauge readings overflow",
                analysis.costs.total
            )));
        }
        Ok(MotionRun {
            log,
            analysis,
            duration,
            substeps: plant.substeps(),
        })
    }
}

/// Configurations the closed loop is linearised about to choose the RK4 step: the desired
/// trajectory at 11 uniform times (the inertia seen by each joint changes along it).
fn loop_configurations(desired: &DesiredTrajectory) -> Vec<Vec<f64>> {
    const SAMPLES: usize = 11;
    let (t0, t1) = desired.span();
    let m = desired.joints();
    let (mut q, mut qd) = (vec![0.0; m], vec![0.0; m]);
    (0..SAMPLES)
        .map(|k| {
            desired.eval(
                t0 + (t1 - t0) * k as f64 / (SAMPLES - 1) as f64,
                &mut q,
                &mut qd,
            );
            q.clone()
        })
        .collect()
}

impl Analysis {
    /// The largest estimated strain energy of the run and when: (J, s); (0, 0) for a run
    /// whose estimate is nowhere positive.
    pub fn peak_strain_energy(&self) -> (f64, f64) {
        self.strain_energy.iter().fold(
            (0.0, 0.0),
            |acc, &(t, v)| if v > acc.0 { (v, t) } else { acc },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant_file::{ideal_plant, load_plant};
    use flex_pmp::task::load_task;
    use std::path::{Path, PathBuf};

    fn root() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
    }

    /// The gains come from the task, else the plant; the plant must have the task's joints;
    /// a bad option is refused before anything runs.
    #[test]
    fn assembly_checks_joints_gains_and_options() {
        let tb = load_task(&root().join("tasks/testbed-task1.toml")).unwrap();
        let rem = load_task(&root().join("tasks/remspatial.toml")).unwrap();
        let plant = load_plant(&root().join("plants/testbed.toml")).unwrap();
        let laura = load_task(&root().join("tasks/laura-sara.toml")).unwrap();
        let e = MotionExperiment::new(laura, plant.clone()).unwrap_err();
        assert!(
            e.is_input() && e.to_string().contains("are not the task's"),
            "{e}"
        );
        let e = MotionExperiment::new(rem.clone(), ideal_plant(&rem.model)).unwrap_err();
        assert!(
            e.is_input() && e.to_string().starts_with("no PD gains"),
            "{e}"
        );
        let x = MotionExperiment::new(rem, plant.clone()).unwrap();
        assert_eq!(x.gains, plant.gains.clone().unwrap());
        let x = MotionExperiment::new(tb.clone(), ideal_plant(&tb.model)).unwrap();
        assert_eq!(x.gains.kp, tb.controller.as_ref().unwrap().kp);
        let desired = DesiredTrajectory::quintic(&tb.start, &tb.goal, tb.duration, 11);
        for bad in [
            MotionOptions {
                settle: -1.0,
                ..MotionOptions::default()
            },
            MotionOptions {
                log_rate: 0.0,
                ..MotionOptions::default()
            },
        ] {
            assert!(x.run(&desired, &bad).unwrap_err().is_input());
        }
    }
}
