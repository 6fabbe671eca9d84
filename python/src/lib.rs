//! `flex._native`: the Python extension over the flex libraries (PyO3). The Python package
//! `flex` (python/pysrc/flex) wraps these functions' dicts into dataclasses; everything here
//! returns plain dicts of numpy arrays, floats, ints and strings.
//!
//! Units are the libraries': angles rad, rates rad/s, accelerations rad/s², torques N·m,
//! energies J, times s, frequencies Hz.
//!
//! The optimiser runs with the interpreter released ([`Python::detach`]), so its threads work in
//! parallel; each iteration takes the interpreter back for a moment to call the progress
//! callback and to look for Ctrl-C ([`Python::check_signals`]), so `KeyboardInterrupt` stops
//! the run through the driver's cancellation flag, as Ctrl-C stops `flex optimize`.

use flex_coupling::{CouplingMap, MapSpec};
use flex_experiment::gauges::GaugeEstimator;
use flex_experiment::identify::{
    analyse_record_file, apply_bounds, free_params, identify as identify_params,
};

use flex_experiment::ExperimentError;
use flex_multibody::desc::{ChainDesc, LinkDesc};
use flex_multibody::file::load_model;
use flex_multibody::params::with_measured_damping;
use flex_multibody::{GravityStiffness, Model as MbModel};
use flex_pmp::driver::{Checkpoint, Control, Driver, DriverError};
use flex_pmp::formats::knots::read_knots;
use flex_pmp::formats::trajectory::{sample_times, trajectory_table, MAX_SAMPLES};
use flex_pmp::input::{JointInput, LineInput, QuinticInput, SplineInput};
use flex_pmp::optimize::{GradientKind, Method, Mode, OptimizeResult, Progress};
use flex_pmp::options::OptimizeOptions;
use flex_pmp::problem::{Costs, Problem};
use flex_pmp::shaping::{ShaperKind, ShapingDesign};
use flex_pmp::simulate::simulate_and_analyse;
use flex_pmp::spline::SplineBasis;
use flex_pmp::starts::{apply_choice, StartChoice, StartError};
use flex_pmp::task::load_task;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

pyo3::create_exception!(
    flex,
    FlexError,
    PyException,
    "Any error of flex: its message names the file, line and key, or the option."
);
pyo3::create_exception!(
    flex,
    InputError,
    FlexError,
    "A bad file or option (the command line's exit code 2)."
);
pyo3::create_exception!(
    flex,
    ComputationError,
    FlexError,
    "A computation that failed (the command line's exit code 1)."
);

fn input_err(e: impl std::fmt::Display) -> PyErr {
    InputError::new_err(e.to_string())
}

/// A computation error named by the file it concerns, as the command line writes it.
fn failed(path: &std::path::Path, e: impl std::fmt::Display) -> PyErr {
    ComputationError::new_err(format!("{}: {e}", path.display()))
}

fn experiment_err(e: ExperimentError) -> PyErr {
    if e.is_input() {
        input_err(e)
    } else {
        ComputationError::new_err(e.to_string())
    }
}

/// A task file, loaded and checked (`flex_pmp::task::Task`).
#[pyclass(frozen, module = "flex._native")]
struct Task {
    inner: flex_pmp::task::Task,
}

#[pymethods]
impl Task {
    /// Loads and checks a task file (TOML); raises InputError naming file, line and key.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Task> {
        Ok(Task {
            inner: load_task(&path).map_err(input_err)?,
        })
    }
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }
    #[getter]
    fn path(&self) -> String {
        self.inner.path.display().to_string()
    }
    #[getter]
    fn model_path(&self) -> String {
        self.inner.model_path.display().to_string()
    }
    /// The task's model.
    #[getter]
    fn model(&self) -> Model {
        Model {
            desc: self.inner.model.clone(),
            path: self.inner.model_path.clone(),
        }
    }
    /// Duration T, s.
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration
    }
    /// Interior knots of the input splines.
    #[getter]
    fn knots(&self) -> usize {
        self.inner.knots
    }
    /// Joint names in chain order.
    #[getter]
    fn joints(&self) -> Vec<String> {
        self.inner
            .model
            .joints
            .iter()
            .map(|j| j.name.clone())
            .collect()
    }
    /// Names of the joints that move (are not locked).
    #[getter]
    fn moving(&self) -> Vec<String> {
        self.inner
            .moving_joints()
            .into_iter()
            .map(|j| self.inner.model.joints[j].name.clone())
            .collect()
    }
    /// Start and goal joint angles, rad.
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.start.clone())
    }
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.goal.clone())
    }
    /// Weights α (Final), β (Strain), γ (Inputs) of J.
    #[getter]
    fn weights(&self) -> (f64, f64, f64) {
        (self.inner.alpha, self.inner.beta, self.inner.gamma)
    }
    fn __repr__(&self) -> String {
        format!(
            "Task({:?}, T = {} s, {} knots, model {:?})",
            self.inner.name, self.inner.duration, self.inner.knots, self.inner.model.name
        )
    }
}

/// A model file, loaded and checked (`flex_multibody::desc::ChainDesc`).
#[pyclass(frozen, module = "flex._native")]
struct Model {
    desc: ChainDesc,
    path: PathBuf,
}

#[pymethods]
impl Model {
    /// Loads and checks a model file (TOML); raises InputError naming file, line and key.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Model> {
        Ok(Model {
            desc: load_model(&path).map_err(input_err)?,
            path,
        })
    }
    #[getter]
    fn name(&self) -> &str {
        &self.desc.name
    }
    #[getter]
    fn path(&self) -> String {
        self.path.display().to_string()
    }
    /// Joint names in chain order.
    #[getter]
    fn joints(&self) -> Vec<String> {
        self.desc.joints.iter().map(|j| j.name.clone()).collect()
    }
    /// Names of the joints whose links are flexible.
    #[getter]
    fn flexible(&self) -> Vec<String> {
        self.desc
            .joints
            .iter()
            .filter(|j| matches!(j.link, LinkDesc::Flexible(_)))
            .map(|j| j.name.clone())
            .collect()
    }
    /// Names of the elastic coordinates (trajectory columns `qe_<name>`).
    #[getter]
    fn elastic(&self) -> Vec<String> {
        flex_pmp::formats::trajectory::elastic_names(&self.desc)
    }
    /// Natural frequencies (Hz) and damping ratios with the joints locked at `at` (rad, one per
    /// joint; default zero), with gravity's linearised stiffness unless `gravity` is false.
    #[pyo3(signature = (at=None, gravity=true))]
    fn modes<'py>(
        &self,
        py: Python<'py>,
        at: Option<Vec<f64>>,
        gravity: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let m = self.desc.joints.len();
        let q = at.unwrap_or_else(|| vec![0.0; m]);
        if q.len() != m || q.iter().any(|v| !v.is_finite()) {
            return Err(input_err(format!(
                "at: {} has {m} joints: give {m} finite angles (rad), got {}",
                self.path.display(),
                q.len()
            )));
        }
        let model = MbModel::new(self.desc.clone());
        let mut ws = model.workspace();
        let g = if gravity {
            GravityStiffness::Include
        } else {
            GravityStiffness::Exclude
        };
        let modes = py
            .detach(|| model.natural_modes(&mut ws, &q, g))
            .map_err(|e| failed(&self.path, e))?;
        let d = PyDict::new(py);
        d.set_item(
            "frequencies_hz",
            PyArray1::from_vec(py, modes.frequencies_hz),
        )?;
        d.set_item(
            "damping_ratios",
            PyArray1::from_vec(py, modes.damping_ratios),
        )?;
        let (r, c) = modes.shapes.shape();
        // nalgebra is column-major: the transpose's storage is the row-major matrix.
        let shapes = Array2::from_shape_vec((r, c), modes.shapes.transpose().as_slice().to_vec())
            .map_err(|e| ComputationError::new_err(e.to_string()))?;
        d.set_item("shapes", shapes.into_pyarray(py))?;
        Ok(d)
    }
    fn __repr__(&self) -> String {
        format!(
            "Model({:?}, joints {:?})",
            self.desc.name,
            self.desc
                .joints
                .iter()
                .map(|j| j.name.as_str())
                .collect::<Vec<_>>()
        )
    }
}

/// A model file, or a task file's model with the task: (Model, Task or None).
#[pyfunction]
fn load_model_or_task(path: PathBuf) -> PyResult<(Model, Option<Task>)> {
    let (desc, task) = flex_pmp::task::load_model_or_task(&path).map_err(input_err)?;
    let model_path = task
        .as_ref()
        .map_or_else(|| path.clone(), |t| t.model_path.clone());
    Ok((
        Model {
            desc,
            path: model_path,
        },
        task.map(|inner| Task { inner }),
    ))
}

fn costs_dict<'py>(py: Python<'py>, c: &Costs) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("final", c.final_)?;
    d.set_item("strain", c.strain)?;
    d.set_item("inputs", c.inputs)?;
    d.set_item("total", c.total)?;
    Ok(d)
}

fn problem_of(task: flex_pmp::task::Task) -> PyResult<Problem> {
    let path = task.path.clone();
    Problem::new(task).map_err(|e| failed(&path, e))
}

/// Simulates and analyses `input`; the dict of a simulation.
fn simulation<'py, I: JointInput + Sync>(
    py: Python<'py>,
    problem: &Problem,
    input: &I,
    samples: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let times = sample_times(problem.task.duration, samples);
    let (analysis, stats) = py
        .detach(|| simulate_and_analyse(problem, input, &times))
        .map_err(|e| failed(&problem.task.path, e))?;
    let table = trajectory_table(problem, &analysis).map_err(|e| failed(&problem.task.path, e))?;
    let d = PyDict::new(py);
    d.set_item("costs", costs_dict(py, &analysis.costs)?)?;
    d.set_item("max_strain_energy", analysis.max_strain_energy)?;
    d.set_item(
        "energy_check_max_rel_error",
        analysis.energy_check_max_rel_error,
    )?;
    d.set_item("dissipated_work", analysis.dissipated_work)?;
    let (header, columns) = table.into_parts();
    let cols = PyDict::new(py);
    for (name, col) in header.into_iter().zip(columns) {
        cols.set_item(name, PyArray1::from_vec(py, col))?;
    }
    d.set_item("columns", cols)?;
    let n = analysis.samples.len();
    let ns = problem.model.n_state();
    let m = problem.model.n_rigid();
    let mut x = Vec::with_capacity(n * ns);
    let mut u = Vec::with_capacity(n * m);
    let mut tau = Vec::with_capacity(n * m);
    for s in &analysis.samples {
        x.extend_from_slice(&s.x);
        u.extend_from_slice(&s.u);
        tau.extend_from_slice(&s.tau);
    }
    let arr = |v: Vec<f64>, c: usize| -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(Array2::from_shape_vec((n, c), v)
            .map_err(|e| ComputationError::new_err(e.to_string()))?
            .into_pyarray(py))
    };
    d.set_item(
        "t",
        PyArray1::from_vec(py, analysis.samples.iter().map(|s| s.t).collect()),
    )?;
    d.set_item("x", arr(x, ns)?)?;
    d.set_item("u", arr(u, m)?)?;
    d.set_item("tau", arr(tau, m)?)?;
    d.set_item(
        "strain_energy",
        PyArray1::from_vec(
            py,
            analysis.samples.iter().map(|s| s.strain_energy).collect(),
        ),
    )?;
    let st = PyDict::new(py);
    st.set_item("steps", stats.steps)?;
    st.set_item("rhs_evals", stats.rhs_evals)?;
    st.set_item("jac_evals", stats.jac_evals)?;
    d.set_item("integrator", st)?;
    Ok(d)
}

/// Simulates a task along `trajectory`: "polynomial" (the quintic of thesis eq. 4.1), "zv",
/// "zvd" or "ei" (that quintic input-shaped), or the path of a knot file (`knots.csv`);
/// or along `knot_values` (knot-major, the task's knots × moving joints, rad/s²) when given.
/// `samples` rows uniformly over [0, T].
#[pyfunction]
#[pyo3(signature = (task, trajectory="polynomial", knot_values=None, samples=1001))]
fn simulate<'py>(
    py: Python<'py>,
    task: &Task,
    trajectory: &str,
    knot_values: Option<Vec<f64>>,
    samples: usize,
) -> PyResult<Bound<'py, PyDict>> {
    if !(2..=MAX_SAMPLES).contains(&samples) {
        return Err(input_err(format!(
            "samples: need 2 to {MAX_SAMPLES} rows, got {samples}"
        )));
    }
    let t = &task.inner;
    let shaper = ShaperKind::from_keyword(trajectory);
    let values = match knot_values {
        Some(v) => Some(v),
        None if trajectory == "polynomial" || shaper.is_some() => None,
        None => Some(read_knots(std::path::Path::new(trajectory), t).map_err(input_err)?),
    };
    let problem = problem_of(t.clone())?;
    match (values, shaper) {
        (Some(v), _) => {
            let basis = SplineBasis::new(t.duration, t.knots).map_err(|e| failed(&t.path, e))?;
            let input = SplineInput::new(&problem, basis, &v)
                .map_err(|e| input_err(format!("knot_values: {e}")))?;
            simulation(py, &problem, &input, samples)
        }
        (None, Some(kind)) => {
            let design = ShapingDesign::for_problem(&problem).map_err(|e| failed(&t.path, e))?;
            let input = design
                .input(&problem, kind)
                .map_err(|e| input_err(format!("trajectory {}: {e}", kind.keyword())))?;
            simulation(py, &problem, &input, samples)
        }
        (None, None) => {
            let input = QuinticInput::new(&problem).map_err(|e| failed(&t.path, e))?;
            simulation(py, &problem, &input, samples)
        }
    }
}

/// The options of [`optimize`] from its keywords (the defaults are `flex optimize`'s).
#[allow(clippy::too_many_arguments)]
fn options_from(
    knots: Option<usize>,
    constrained: bool,
    gradient: &str,
    method: &str,
    max_iters: Option<usize>,
    decrease_tol: Option<f64>,
    polish_iters: Option<usize>,
    threads: Option<usize>,
    tol: Option<f64>,
    tol_window: Option<usize>,
    gtol: Option<f64>,
    lbfgs: Option<usize>,
    precondition: bool,
    transfer_hessian: bool,
    refine: bool,
    init: &str,
) -> PyResult<OptimizeOptions> {
    let d = OptimizeOptions::default();
    Ok(OptimizeOptions {
        knots,
        constrained,
        gradient: match gradient {
            "exact" => GradientKind::Exact,
            "thesis" => GradientKind::Thesis,
            g => return Err(input_err(format!("gradient: `{g}` is not exact or thesis"))),
        },
        method: match method {
            "newton" => Method::Newton,
            "bfgs" => Method::Bfgs,
            m => return Err(input_err(format!("method: `{m}` is not newton or bfgs"))),
        },
        max_iters,
        decrease_tol: decrease_tol.unwrap_or(d.decrease_tol),
        polish_iters: polish_iters.unwrap_or(d.polish_iters),
        threads,
        tol: tol.unwrap_or(d.tol),
        tol_window: tol_window.unwrap_or(d.tol_window),
        gtol: gtol.unwrap_or(d.gtol),
        lbfgs,
        precondition,
        transfer_hessian,
        refine,
        init: StartChoice::parse(init).ok_or_else(|| {
            input_err(format!(
                "init: `{init}` is not family, auto, polynomial or coupling-map"
            ))
        })?,
    })
}

fn progress_dict<'py>(py: Python<'py>, p: &Progress) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("event", "iteration")?;
    d.set_item("level", p.level)?;
    d.set_item("levels", p.levels)?;
    d.set_item("knots", p.knots)?;
    d.set_item("start", p.start)?;
    d.set_item("starts", p.starts)?;
    d.set_item("iteration", p.iteration)?;
    d.set_item("total_iterations", p.total_iterations)?;
    d.set_item("evaluations", p.evaluations)?;
    d.set_item("value", p.value)?;
    d.set_item("gradient_norm", p.gradient_norm)?;
    d.set_item("x", PyArray1::from_vec(py, p.x.to_vec()))?;
    Ok(d)
}

fn result_dict<'py>(
    py: Python<'py>,
    problem: &Problem,
    r: &OptimizeResult,
    interrupted: bool,
    elapsed_s: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let channels = r.values.len().checked_div(r.knots).unwrap_or(0);
    let values = Array2::from_shape_vec((r.knots, channels), r.values.clone())
        .map_err(|e| ComputationError::new_err(e.to_string()))?;
    d.set_item("values", values.into_pyarray(py))?;
    let joints = Array2::from_shape_vec(
        (r.knots, problem.moving.len()),
        r.joint_knot_values(problem),
    )
    .map_err(|e| ComputationError::new_err(e.to_string()))?;
    d.set_item("joint_values", joints.into_pyarray(py))?;
    let basis = SplineBasis::new(problem.task.duration, r.knots)
        .map_err(|e| failed(&problem.task.path, e))?;
    d.set_item(
        "knot_times",
        PyArray1::from_vec(py, basis.interior_knot_times()),
    )?;
    d.set_item("knots", r.knots)?;
    d.set_item(
        "mode",
        if r.mode == Mode::Line {
            "constrained"
        } else {
            "optimal"
        },
    )?;
    d.set_item("costs", costs_dict(py, &r.cost)?)?;
    d.set_item("iterations", r.iterations)?;
    d.set_item("evaluations", r.evaluations)?;
    d.set_item("gradient_norm", r.gradient_norm)?;
    d.set_item("converged", r.converged)?;
    d.set_item("stop", format!("{:?}", r.stop))?;
    d.set_item("interrupted", interrupted)?;
    d.set_item("elapsed_s", elapsed_s)?;
    let starts = PyList::empty(py);
    for s in &r.starts {
        let sd = PyDict::new(py);
        sd.set_item("start", s.kind.label())?;
        sd.set_item("initial_total", s.initial_cost)?;
        sd.set_item("costs", costs_dict(py, &s.cost)?)?;
        sd.set_item("iterations", s.iterations)?;
        sd.set_item("stop", format!("{:?}", s.stop))?;
        starts.append(sd)?;
    }
    d.set_item("starts", starts)?;
    d.set_item(
        "chosen_start",
        r.starts
            .get(r.chosen_start)
            .map_or_else(|| "given".to_owned(), |s| s.kind.label()),
    )?;
    let levels = PyList::empty(py);
    for l in &r.levels {
        let ld = PyDict::new(py);
        ld.set_item("knots", l.knots)?;
        ld.set_item("method", format!("{:?}", l.method).to_lowercase())?;
        ld.set_item("costs", costs_dict(py, &l.cost)?)?;
        ld.set_item("iterations", l.iterations)?;
        ld.set_item("evaluations", l.evaluations)?;
        ld.set_item("stop", format!("{:?}", l.stop))?;
        ld.set_item("gradient_norm", l.gradient_norm)?;
        ld.set_item("predicted_decrease", l.predicted_decrease)?;
        levels.append(ld)?;
    }
    d.set_item("levels", levels)?;
    Ok(d)
}

/// Minimises J for `task` through flex-pmp's driver, with the options of `flex optimize`
/// (same names, snake case; the same defaults). `callback(dict)` sees every iteration (level,
/// knots, start, iteration, value = J, gradient_norm, evaluations, x = knot values); returning
/// False stops the run (the result then has `interrupted` set). Ctrl-C (KeyboardInterrupt)
/// stops it too and is raised again after the checkpoint, if any, is written. `checkpoint`: a
/// file written every `checkpoint_every` iterations and on an early stop; `resume`: a
/// checkpoint to continue (it must come from the same task, model and options).
#[pyfunction]
#[pyo3(signature = (task, *, knots=None, constrained=false, gradient="exact", method="newton",
    max_iters=None, decrease_tol=None, polish_iters=None, threads=None, tol=None, tol_window=None,
    gtol=None,
    lbfgs=None, precondition=true, transfer_hessian=false, refine=true, init="family",
    callback=None, checkpoint=None, checkpoint_every=5, resume=None))]
#[allow(clippy::too_many_arguments)]
fn optimize<'py>(
    py: Python<'py>,
    task: &Task,
    knots: Option<usize>,
    constrained: bool,
    gradient: &str,
    method: &str,
    max_iters: Option<usize>,
    decrease_tol: Option<f64>,
    polish_iters: Option<usize>,
    threads: Option<usize>,
    tol: Option<f64>,
    tol_window: Option<usize>,
    gtol: Option<f64>,
    lbfgs: Option<usize>,
    precondition: bool,
    transfer_hessian: bool,
    refine: bool,
    init: &str,
    callback: Option<Py<PyAny>>,
    checkpoint: Option<PathBuf>,
    checkpoint_every: usize,
    resume: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let options = options_from(
        knots,
        constrained,
        gradient,
        method,
        max_iters,
        decrease_tol,
        polish_iters,
        threads,
        tol,
        tol_window,
        gtol,
        lbfgs,
        precondition,
        transfer_hessian,
        refine,
        init,
    )?;
    options.check().map_err(input_err)?;
    let mut t = task.inner.clone();
    options.apply_knots(&mut t).map_err(input_err)?;
    if constrained && t.moving_joints().is_empty() {
        return Err(input_err(format!("{}: no joint moves", t.path.display())));
    }
    let problem = problem_of(t)?;
    let mut settings = options.settings(&problem).map_err(input_err)?;
    let resume = match &resume {
        Some(path) => Some((Checkpoint::read(path).map_err(input_err)?, path.clone())),
        None => None,
    };
    let start = if resume.is_some() {
        None
    } else {
        py.detach(|| apply_choice(&problem, &mut settings, options.init))
            .map_err(|e| match e {
                StartError::NotApplicable(m) => input_err(format!("init {init}: {m}")),
                e => failed(&problem.task.path, e),
            })?
    };
    // What the observer, on the optimiser's threads, hands back: the callback's exception,
    // raised again once the run has stopped.
    let raised: Mutex<Option<PyErr>> = Mutex::new(None);
    let cancel = Arc::new(AtomicBool::new(false));
    let observer = |p: &Progress| -> Control {
        let Some(cb) = &callback else {
            return Control::Continue;
        };
        Python::attach(|py| {
            let outcome = (|| -> PyResult<bool> {
                let r = cb.call1(py, (progress_dict(py, p)?,))?;
                let r = r.bind(py);
                // Only an explicit False stops: a callback that returns nothing continues.
                Ok(!r.is_instance_of::<PyBool>() || r.is_truthy()?)
            })();
            match outcome {
                Ok(true) => Control::Continue,
                Ok(false) => Control::Stop,
                Err(e) => {
                    raised
                        .lock()
                        .unwrap_or_else(|p| p.into_inner())
                        .get_or_insert(e);
                    cancel.store(true, Ordering::SeqCst);
                    Control::Stop
                }
            }
        })
    };
    // The run goes on a thread of its own while this (the interpreter's main) thread waits for
    // it and looks for Ctrl-C every 50 ms: Python runs signal handlers on the main thread only,
    // so the optimiser's threads cannot see a KeyboardInterrupt themselves.
    let (tx, rx) = std::sync::mpsc::channel();
    let outcome = std::thread::scope(|scope| {
        let (problem, settings, flag) = (&problem, &settings, cancel.clone());
        let (checkpoint, observer) = (&checkpoint, &observer);
        scope.spawn(move || {
            let run = || -> Result<_, DriverError> {
                let mut driver = match resume {
                    Some((c, path)) => Driver::resume(problem, settings.clone(), c, &path)?,
                    None => Driver::new(problem, settings.clone(), start),
                };
                driver = driver.observe(observer).cancel(flag);
                if let Some(path) = checkpoint {
                    driver = driver.checkpoint(path, checkpoint_every);
                }
                driver.run()
            };
            // The receiver waits until this send: it cannot have gone.
            let _ = tx.send(run());
        });
        let mut rx = rx;
        loop {
            // A Receiver is Send but not Sync: it goes into the detached closure and back.
            let (wait, back) = py.detach(move || {
                let w = rx.recv_timeout(std::time::Duration::from_millis(50));
                (w, rx)
            });
            rx = back;
            match wait {
                Ok(r) => break Some(r),
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    if let Err(e) = py.check_signals() {
                        raised
                            .lock()
                            .unwrap_or_else(|p| p.into_inner())
                            .get_or_insert(e);
                        cancel.store(true, Ordering::SeqCst);
                    }
                }
                // The run's thread panicked (the scope then raises it as a PanicException).
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break None,
            }
        }
    });
    if let Some(e) = raised.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e);
    }
    let outcome = outcome
        .ok_or_else(|| ComputationError::new_err("the optimiser's thread ended without a result"))?
        .map_err(|e| match e {
            DriverError::Optimize(e) => failed(&problem.task.path, e),
            e => input_err(e),
        })?;
    result_dict(
        py,
        &problem,
        &outcome.result,
        outcome.interrupted,
        outcome.elapsed_s,
    )
}

/// Simulates an optimisation result's knot values (as [`optimize`] returns them in `values`,
/// knot-major) for `task` with `knots` interior knots, free or constrained (`mode`).
#[pyfunction]
#[pyo3(signature = (task, values, knots, constrained=false, samples=1001))]
fn simulate_knots<'py>(
    py: Python<'py>,
    task: &Task,
    values: Vec<f64>,
    knots: usize,
    constrained: bool,
    samples: usize,
) -> PyResult<Bound<'py, PyDict>> {
    if !(2..=MAX_SAMPLES).contains(&samples) {
        return Err(input_err(format!(
            "samples: need 2 to {MAX_SAMPLES} rows, got {samples}"
        )));
    }
    let mut t = task.inner.clone();
    t.knots = flex_pmp::task::check_knots(knots).map_err(|m| input_err(format!("knots: {m}")))?;
    let problem = problem_of(t)?;
    let basis = SplineBasis::new(problem.task.duration, knots)
        .map_err(|e| failed(&problem.task.path, e))?;
    if constrained {
        let input = LineInput::new(&problem, basis, &values)
            .map_err(|e| input_err(format!("values: {e}")))?;
        simulation(py, &problem, &input, samples)
    } else {
        let input = SplineInput::new(&problem, basis, &values)
            .map_err(|e| input_err(format!("values: {e}")))?;
        simulation(py, &problem, &input, samples)
    }
}

/// The Coupling Map (thesis eq. 3.34) of `model` over joints `joints` (0-based), on a grid of
/// `grid` points along each (ends included) over `ranges` (rad; default: the joints' limits,
/// else ±π), the other joints held at `at` (rad, one per joint; default zero).
#[pyfunction]
#[pyo3(signature = (model, joints=(0, 1), grid=(101, 101), ranges=None, at=None))]
fn coupling_map<'py>(
    py: Python<'py>,
    model: &Model,
    joints: (usize, usize),
    grid: (usize, usize),
    ranges: Option<((f64, f64), (f64, f64))>,
    at: Option<Vec<f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let desc = &model.desc;
    let m = desc.joints.len();
    let joints = [joints.0, joints.1];
    let limits = |j: usize| {
        desc.joints
            .get(j)
            .and_then(|jd| jd.limits)
            .unwrap_or((-std::f64::consts::PI, std::f64::consts::PI))
    };
    let ranges = ranges.map_or_else(|| joints.map(limits), |(a, b)| [a, b]);
    const MAX_GRID: usize = 2001;
    for n in [grid.0, grid.1] {
        if n > MAX_GRID {
            return Err(input_err(format!(
                "grid: at most {MAX_GRID} points per joint, got {n}"
            )));
        }
    }
    let spec = MapSpec {
        joints,
        ranges,
        grid: [grid.0, grid.1],
        base: at.unwrap_or_else(|| vec![0.0; m]),
    };
    spec.validate(m)
        .map_err(|e| input_err(format!("{}: {e}", model.path.display())))?;
    let mb = MbModel::new(desc.clone());
    let map = py
        .detach(|| CouplingMap::compute(&mb, spec))
        .map_err(|e| failed(&model.path, e))?;
    let [n0, n1] = map.grid();
    // Arrays indexed [a, b]: a along the first joint, b along the second.
    let grid_of = |v: &[f64]| -> PyResult<Bound<'py, PyArray2<f64>>> {
        let mut out = Vec::with_capacity(n0 * n1);
        for a in 0..n0 {
            for b in 0..n1 {
                out.push(v[map.index(a, b)]);
            }
        }
        Ok(Array2::from_shape_vec((n0, n1), out)
            .map_err(|e| ComputationError::new_err(e.to_string()))?
            .into_pyarray(py))
    };
    let d = PyDict::new(py);
    d.set_item(
        "q1",
        PyArray1::from_vec(py, (0..n0).map(|a| map.coord(a, 0)[0]).collect()),
    )?;
    d.set_item(
        "q2",
        PyArray1::from_vec(py, (0..n1).map(|b| map.coord(0, b)[1]).collect()),
    )?;
    d.set_item("lambda_max", grid_of(map.lambda_max())?)?;
    d.set_item("lambda_min", grid_of(map.lambda_min())?)?;
    let dir: Vec<f64> = map.directions().iter().map(|d| d[0]).collect();
    d.set_item("direction_1", grid_of(&dir)?)?;
    let dir: Vec<f64> = map.directions().iter().map(|d| d[1]).collect();
    d.set_item("direction_2", grid_of(&dir)?)?;
    d.set_item(
        "joints",
        (
            desc.joints[joints[0]].name.clone(),
            desc.joints[joints[1]].name.clone(),
        ),
    )?;
    Ok(d)
}

/// Identifies `free` parameters of `model` (names as `flex identify --free`) from
/// free-vibration gauge records (CSV files), with `bounds` {name: (lo, hi)}, gauges at
/// `gauges` fractions of the last beam's length, joints at `at` (rad; default zero). Returns
/// the measured frequencies (Hz) and damping ratio, the model's frequencies before and after,
/// the fitted parameters, and the identified model as TOML text.
#[pyfunction]
#[pyo3(signature = (records, model, free, bounds=None, gauges=(1.0/3.0, 2.0/3.0), at=None))]
fn identify<'py>(
    py: Python<'py>,
    records: Vec<PathBuf>,
    model: &Model,
    free: Vec<String>,
    bounds: Option<std::collections::BTreeMap<String, (f64, f64)>>,
    gauges: (f64, f64),
    at: Option<Vec<f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let desc = &model.desc;
    if free.is_empty() {
        return Err(input_err(format!(
            "free: no free parameters (e.g. [\"hinge.stiffness\"]) for model {}",
            model.path.display()
        )));
    }
    let names: Vec<&str> = free.iter().map(String::as_str).collect();
    let mut params = free_params(desc, &names).map_err(|e| input_err(e.to_string()))?;
    let bounds: Vec<(String, f64, f64)> = bounds
        .unwrap_or_default()
        .into_iter()
        .map(|(name, (lo, hi))| (name, lo, hi))
        .collect();
    apply_bounds(desc, &mut params, &bounds).map_err(|e| input_err(format!("bounds: {e}")))?;
    let m = desc.joints.len();
    let q_r = at.unwrap_or_else(|| vec![0.0; m]);
    if q_r.len() != m || q_r.iter().any(|v| !v.is_finite()) {
        return Err(input_err(format!("at: need {m} finite angles (rad)")));
    }
    let est = GaugeEstimator::on_last_beam(desc, [gauges.0, gauges.1]).map_err(|e| match e {
        ExperimentError::Input(m) => input_err(format!("{}: {m}", model.path.display())),
        e => experiment_err(e),
    })?;
    let analyses = records
        .iter()
        .map(|path| analyse_record_file(path, &est))
        .collect::<Result<Vec<_>, _>>()
        .map_err(experiment_err)?;
    let (id, identified) = py
        .detach(|| -> flex_experiment::error::Result<_> {
            let id = identify_params(desc, &analyses, &params, &q_r)?;
            let identified = with_measured_damping(&id.desc, id.damping_ratio, &q_r)?;
            Ok((id, identified))
        })
        .map_err(experiment_err)?;
    let d = PyDict::new(py);
    d.set_item(
        "measured_frequencies_hz",
        PyArray1::from_vec(py, id.measured_frequencies_hz.clone()),
    )?;
    d.set_item("damping_ratio", id.damping_ratio)?;
    d.set_item(
        "model_frequencies_hz_before",
        PyArray1::from_vec(py, id.model_frequencies_hz_before.clone()),
    )?;
    d.set_item(
        "model_frequencies_hz_after",
        PyArray1::from_vec(py, id.model_frequencies_hz_after.clone()),
    )?;
    let ps = PyDict::new(py);
    for (n, before, after, at_bound) in &id.parameters {
        let p = PyDict::new(py);
        p.set_item("before", before)?;
        p.set_item("after", after)?;
        p.set_item("at_bound", at_bound)?;
        ps.set_item(n, p)?;
    }
    d.set_item("parameters", ps)?;
    d.set_item(
        "model_toml",
        flex_experiment::model_toml::to_model_toml(
            &identified,
            &format!(
                "Identified from {} record(s) by flex (Python).",
                records.len()
            ),
        ),
    )?;
    Ok(d)
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("FlexError", py.get_type::<FlexError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("ComputationError", py.get_type::<ComputationError>())?;
    m.add_class::<Task>()?;
    m.add_class::<Model>()?;
    m.add_function(wrap_pyfunction!(load_model_or_task, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_knots, m)?)?;
    m.add_function(wrap_pyfunction!(optimize, m)?)?;
    m.add_function(wrap_pyfunction!(coupling_map, m)?)?;
    m.add_function(wrap_pyfunction!(identify, m)?)?;
    Ok(())
}
