//! Running the optimiser as a job: progress observers, checkpoints that a later run resumes
//! from, and cancellation — one implementation for the command line, the benches, the
//! examples and the Python bindings (after argmin's `Executor` with its observers and
//! checkpoints).
//!
//! A [`Driver`] wraps [`crate::optimize::optimize_run`] (through [`crate::limits::enforce`],
//! which runs it in stages for a task with limits): every iteration goes to its
//! [`Observer`]s, a checkpoint ([`Checkpoint`]) is written every few iterations and when the
//! run stops early, and a shared flag (a Ctrl-C handler's) stops the run at its next
//! iteration. A checkpoint holds the run's counters and where it was (the first level's
//! finished starts, or the level, knot values and iterations of the level it was on), and a
//! [`Fingerprint`] of the task, the model and the options: it resumes only the run it was
//! written by, with its budgets and counters continued (and, under limits, the stage's
//! penalty weight).

use crate::limits::{enforce, Enforced, LimitReport};
use crate::optimize::{
    Event, FinishedStart, LevelResult, OptimizeError, OptimizeResult, Plan, Progress, Resume,
    ResumeState, Settings, Start, StartResult,
};
use crate::problem::Problem;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// What an observer tells the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    Continue,
    Stop,
}

/// Sees every iteration of a run (from the starts' threads, one call at a time).
pub trait Observer: Send {
    fn observe(&mut self, progress: &Progress) -> Control;
}

impl<F: FnMut(&Progress) -> Control + Send> Observer for F {
    fn observe(&mut self, progress: &Progress) -> Control {
        self(progress)
    }
}

/// A failure of a driven run.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    #[error("{0}")]
    Optimize(#[from] OptimizeError),
    /// The checkpoint file cannot be read, written or parsed.
    #[error("{path}: {message}")]
    Checkpoint { path: PathBuf, message: String },
    /// The checkpoint belongs to another run: what differs.
    #[error("{path}: the checkpoint was written by a different run: {what} differs")]
    Mismatch { path: PathBuf, what: String },
}

/// Identifies a run for its checkpoint: 64-bit FNV-1a hashes of the task file's and the model
/// file's contents and of the optimiser's settings (their `Debug` form, every field).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Fingerprint {
    pub task: String,
    pub model: String,
    pub options: String,
}

/// FNV-1a (64 bit): a stable, dependency-free hash for telling contents apart (not for
/// security), written out because std's hasher is not stable across releases.
fn fnv1a(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

impl Fingerprint {
    /// The fingerprint of `problem` (its task and model files as read now; their parsed form
    /// where the files cannot be read) optimised with `settings`. The options' hash covers the
    /// settings and the parsed task (so `--set`, `--robust` and the limits count) and leaves
    /// out what does not change the result: the thread count and the files' paths.
    pub fn new(problem: &Problem, settings: &Settings) -> Self {
        let task = std::fs::read(&problem.task.path)
            .unwrap_or_else(|_| format!("{:?}", problem.task).into_bytes());
        let model = std::fs::read(&problem.task.model_path)
            .unwrap_or_else(|_| format!("{:?}", problem.task.model).into_bytes());
        let mut options = settings.clone();
        options.threads = None;
        // The options that change J (also the knot count, in settings), and the task as the
        // optimiser sees it — after `--set` overrides, with `--robust`'s variants and the
        // limits — but for where its files are.
        let mut parsed = problem.task.clone();
        parsed.path = PathBuf::new();
        parsed.model_path = PathBuf::new();
        let text = format!("{options:?} {parsed:?}");
        Fingerprint {
            task: fnv1a(&task),
            model: fnv1a(&model),
            options: fnv1a(text.as_bytes()),
        }
    }

    /// What differs from `other`: "task", "model", "options" (the first that does).
    pub fn difference(&self, other: &Fingerprint) -> Option<&'static str> {
        if self.task != other.task {
            Some("the task file")
        } else if self.model != other.model {
            Some("the model file")
        } else if self.options != other.options {
            Some("the optimiser's options")
        } else {
            None
        }
    }
}

/// The checkpoint file's contents (`checkpoint.json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Checkpoint {
    /// The format's version.
    pub format: u32,
    pub fingerprint: Fingerprint,
    /// The task's name, for messages.
    pub task: String,
    /// Wall time spent before, s (a resumed run's own time adds to it).
    pub elapsed_s: f64,
    /// J at the last iteration seen.
    pub value: f64,
    pub resume: Resume,
    /// The limits' penalty weight μ of the stage the run was on ([`crate::limits::enforce`];
    /// absent for a task without limits).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit_weight: Option<f64>,
}

/// The format version this build writes and reads.
pub const CHECKPOINT_FORMAT: u32 = 2;

impl Checkpoint {
    /// Reads a checkpoint; errors name the file.
    pub fn read(path: &Path) -> Result<Checkpoint, DriverError> {
        let err = |message: String| DriverError::Checkpoint {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot read: {e}")))?;
        let c: Checkpoint =
            serde_json::from_str(&text).map_err(|e| err(format!("not a flex checkpoint: {e}")))?;
        if c.format != CHECKPOINT_FORMAT {
            return Err(err(format!(
                "checkpoint format {} is not this version's ({CHECKPOINT_FORMAT})",
                c.format
            )));
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let ok = match &c.resume.state {
            ResumeState::Starts { finished } => finished.iter().all(|f| finite(&f.values)),
            ResumeState::Level { values, knots, .. } => *knots > 0 && finite(values),
        };
        if !ok || !c.value.is_finite() {
            return Err(err("checkpoint values are damaged".into()));
        }
        Ok(c)
    }

    /// Writes the checkpoint atomically: a temporary file beside `path`, synced, then renamed
    /// over it, so that a kill leaves the previous checkpoint or this one, never a mix.
    pub fn write(&self, path: &Path) -> Result<(), DriverError> {
        write_atomic(path, self)
    }
}

/// Writes `value` as JSON to `path` atomically (a synced temporary file renamed over it).
fn write_atomic(path: &Path, value: &impl serde::Serialize) -> Result<(), DriverError> {
    let err = |message: String| DriverError::Checkpoint {
        path: path.to_path_buf(),
        message,
    };
    let text = serde_json::to_string(value).map_err(|e| err(e.to_string()))?;
    let tmp = path.with_extension(format!("json.tmp.{}", std::process::id()));
    let write = || -> std::io::Result<()> {
        use std::io::Write;
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        err(format!("cannot write: {e}"))
    })
}

/// A finished run's record (`finished.json`): what a job of several runs (`flex compare`'s
/// optimised rows) keeps of each run it has done, so that resuming the job does not run it
/// again. Accepted only for the same task, model and options, as a [`Checkpoint`] is.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Finished {
    /// The format's version ([`CHECKPOINT_FORMAT`]).
    pub format: u32,
    pub fingerprint: Fingerprint,
    /// Wall time of the run, s (the runs it resumed included).
    pub elapsed_s: f64,
    pub result: OptimizeResult,
}

impl Finished {
    /// The record of `result`, a run of `problem` with `settings`.
    pub fn new(
        problem: &Problem,
        settings: &Settings,
        result: OptimizeResult,
        elapsed_s: f64,
    ) -> Self {
        Finished {
            format: CHECKPOINT_FORMAT,
            fingerprint: Fingerprint::new(problem, settings),
            elapsed_s,
            result,
        }
    }

    /// Reads the record at `path` and checks that it is a run of `problem` with `settings`;
    /// errors name the file and, for another run's record, what differs.
    pub fn read_for(
        path: &Path,
        problem: &Problem,
        settings: &Settings,
    ) -> Result<Finished, DriverError> {
        let err = |message: String| DriverError::Checkpoint {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot read: {e}")))?;
        let f: Finished =
            serde_json::from_str(&text).map_err(|e| err(format!("not a flex run record: {e}")))?;
        if f.format != CHECKPOINT_FORMAT {
            return Err(err(format!(
                "record format {} is not this version's ({CHECKPOINT_FORMAT})",
                f.format
            )));
        }
        let r = &f.result;
        if r.values.is_empty()
            || !r.values.iter().all(|x| x.is_finite())
            || !r.cost.total.is_finite()
        {
            return Err(err("the record's values are damaged".into()));
        }
        if let Some(what) = Fingerprint::new(problem, settings).difference(&f.fingerprint) {
            return Err(DriverError::Mismatch {
                path: path.to_path_buf(),
                what: what.into(),
            });
        }
        Ok(f)
    }

    /// Writes the record atomically (as [`Checkpoint::write`]).
    pub fn write(&self, path: &Path) -> Result<(), DriverError> {
        write_atomic(path, self)
    }
}

/// The record a checkpointing run keeps of where it is.
#[derive(Default)]
struct Tracker {
    finished: Vec<FinishedStart>,
    chosen: Option<(Vec<StartResult>, usize)>,
    levels: Vec<LevelResult>,
    last: Option<LastIteration>,
    /// The penalty weight of the current stage.
    weight: Option<f64>,
}

/// The last iteration seen: level, knots, values, iterations at that level, J, the run's
/// iteration and evaluation counters, and the number of starts.
type LastIteration = (usize, usize, Vec<f64>, usize, f64, usize, usize, usize);

impl Tracker {
    fn resume(&self) -> Option<(Resume, f64)> {
        let (level, knots, values, iterations, value, total_iters, total_evals, nstarts) =
            self.last.clone()?;
        let state = match &self.chosen {
            // A single start's first level resumes from its point.
            None if nstarts == 1 => ResumeState::Level {
                level,
                knots,
                values,
                iterations,
                starts: Vec::new(),
                chosen_start: 0,
                levels: Vec::new(),
            },
            // On the first level of a family: the starts that finished.
            None => ResumeState::Starts {
                finished: self.finished.clone(),
            },
            Some((starts, chosen)) => ResumeState::Level {
                level,
                knots,
                values,
                iterations,
                starts: starts.clone(),
                chosen_start: *chosen,
                // The levels before this one (it may have finished already: it is run again).
                levels: self.levels.iter().take(level).cloned().collect(),
            },
        };
        Some((
            Resume {
                iterations: total_iters,
                evaluations: total_evals,
                state,
            },
            value,
        ))
    }
}

/// Runs the optimiser for one problem with observers, checkpoints and cancellation.
pub struct Driver<'a> {
    problem: &'a Problem,
    settings: Settings,
    plan: Plan,
    observers: Vec<Box<dyn Observer + 'a>>,
    checkpoint: Option<(PathBuf, usize)>,
    cancel: Option<Arc<AtomicBool>>,
    elapsed_before: f64,
    weight: Option<f64>,
}

/// What a driven run returns.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub result: OptimizeResult,
    /// The task's limits on the result (None without limits, or when interrupted).
    pub limits: Option<LimitReport>,
    /// The limits' penalty weight of every stage ([`crate::limits::enforce`]).
    pub weights: Vec<f64>,
    /// Stopped by the cancellation flag or an observer before it finished.
    pub interrupted: bool,
    /// Wall time of the run, s, including that of the run it resumed.
    pub elapsed_s: f64,
}

impl<'a> Driver<'a> {
    /// A fresh run of `problem` with `settings` from its family of starts, or from `start`.
    pub fn new(problem: &'a Problem, settings: Settings, start: Option<Start>) -> Self {
        Driver {
            problem,
            settings,
            plan: Plan::Fresh(start),
            observers: Vec::new(),
            checkpoint: None,
            cancel: None,
            elapsed_before: 0.0,
            weight: None,
        }
    }

    /// Resumes the run that wrote `checkpoint` (read from `path`, for messages): it must have
    /// the same fingerprint as this problem and these settings.
    pub fn resume(
        problem: &'a Problem,
        settings: Settings,
        checkpoint: Checkpoint,
        path: &Path,
    ) -> Result<Self, DriverError> {
        let here = Fingerprint::new(problem, &settings);
        if let Some(what) = here.difference(&checkpoint.fingerprint) {
            return Err(DriverError::Mismatch {
                path: path.to_path_buf(),
                what: what.into(),
            });
        }
        let mut d = Driver::new(problem, settings, None);
        d.plan = Plan::Resume(checkpoint.resume);
        d.elapsed_before = checkpoint.elapsed_s;
        d.weight = checkpoint.limit_weight;
        Ok(d)
    }

    /// Adds an observer.
    pub fn observe(mut self, observer: impl Observer + 'a) -> Self {
        self.observers.push(Box::new(observer));
        self
    }

    /// Writes a checkpoint to `path` every `every` iterations (≥ 1) and when the run stops
    /// early.
    pub fn checkpoint(mut self, path: impl Into<PathBuf>, every: usize) -> Self {
        self.checkpoint = Some((path.into(), every.max(1)));
        self
    }

    /// Stops the run at its next iteration once `flag` is set (e.g. by a Ctrl-C handler).
    pub fn cancel(mut self, flag: Arc<AtomicBool>) -> Self {
        self.cancel = Some(flag);
        self
    }

    /// Runs to the end, or until cancelled or stopped by an observer; a checkpoint is then
    /// left behind for [`Driver::resume`].
    pub fn run(self) -> Result<RunOutcome, DriverError> {
        let Driver {
            problem,
            settings,
            plan,
            mut observers,
            checkpoint,
            cancel,
            elapsed_before,
            weight,
        } = self;
        let started = Instant::now();
        let fingerprint = checkpoint
            .as_ref()
            .map(|_| Fingerprint::new(problem, &settings));
        let mut tracker = Tracker::default();
        if let Plan::Resume(r) = &plan {
            // What the resumed run already knows: the record before the interruption.
            match &r.state {
                ResumeState::Starts { finished } => tracker.finished = finished.clone(),
                ResumeState::Level {
                    starts,
                    chosen_start,
                    levels,
                    ..
                } => {
                    tracker.chosen = Some((starts.clone(), *chosen_start));
                    tracker.levels = levels.clone();
                }
            }
        }
        let mut write_error: Option<DriverError> = None;
        let mut interrupted = false;
        let save = |tracker: &Tracker, write_error: &mut Option<DriverError>| {
            if let (Some((path, _)), Some(fp)) = (&checkpoint, &fingerprint) {
                if let Some((resume, value)) = tracker.resume() {
                    let c = Checkpoint {
                        format: CHECKPOINT_FORMAT,
                        fingerprint: fp.clone(),
                        task: problem.task.name.clone(),
                        elapsed_s: elapsed_before + started.elapsed().as_secs_f64(),
                        value,
                        resume,
                        limit_weight: tracker.weight,
                    };
                    if let Err(e) = c.write(path) {
                        write_error.get_or_insert(e);
                    }
                }
            }
        };
        let every = checkpoint.as_ref().map_or(usize::MAX, |(_, k)| *k);
        let enforced = enforce(problem, &settings, plan, weight, &mut |e| {
            match e {
                Event::Stage { weight } => {
                    tracker.weight = Some(weight);
                    true
                }
                Event::Iteration(p) => {
                    tracker.last = Some((
                        p.level,
                        p.knots,
                        p.x.to_vec(),
                        p.iteration,
                        p.value,
                        p.total_iterations,
                        p.evaluations,
                        p.starts,
                    ));
                    let mut go = true;
                    for o in observers.iter_mut() {
                        go &= o.observe(p) == Control::Continue;
                    }
                    if cancel.as_ref().is_some_and(|c| c.load(Ordering::SeqCst)) {
                        go = false;
                    }
                    if !go {
                        interrupted = true;
                    }
                    if !go || p.total_iterations % every == 0 {
                        save(&tracker, &mut write_error);
                    }
                    go && write_error.is_none()
                }
                Event::StartFinished(f) => {
                    tracker.finished.push(f.clone());
                    true
                }
                Event::StartsChosen { starts, chosen } => {
                    tracker.chosen = Some((starts.to_vec(), chosen));
                    true
                }
                Event::LevelFinished {
                    level,
                    values,
                    result,
                } => {
                    tracker.levels.push(result.clone());
                    // Until the next level reports, a checkpoint resumes this one with its
                    // budget spent (one more iteration, then the next level).
                    if let Some(last) = tracker.last.as_mut() {
                        *last = (
                            level,
                            result.knots,
                            values.to_vec(),
                            result.iterations,
                            result.cost.total,
                            last.5,
                            last.6,
                            last.7,
                        );
                    }
                    true
                }
            }
        })?;
        if interrupted {
            save(&tracker, &mut write_error);
        }
        if let Some(e) = write_error {
            return Err(e);
        }
        let Enforced {
            result,
            report,
            weights,
        } = enforced;
        Ok(RunOutcome {
            limits: report,
            weights,
            interrupted: interrupted || result.stop == crate::optimize::LevelStop::Interrupted,
            result,
            elapsed_s: elapsed_before + started.elapsed().as_secs_f64(),
        })
    }
}
