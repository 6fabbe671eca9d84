"""flex: minimum-vibration motion planning for flexible manipulators (Pond 1999), from Python.

The same libraries as the ``flex`` command line, through a Rust extension (``flex._native``):
load a model or a task, its natural modes, simulate a trajectory, optimise one (with a
progress callback and cancellation), the Coupling Map, identification from vibration records.
Results are dataclasses of numpy arrays.

Units: angles rad, rates rad/s, accelerations rad/s², torques N·m, energies J, times s,
frequencies Hz.

>>> import flex
>>> task = flex.load_task("tasks/testbed-task1.toml")            # doctest: +SKIP
>>> sim = flex.simulate(task)                                    # the quintic of eq. 4.1
>>> result = flex.optimize(task, knots=15, max_iters=5,
...                        callback=lambda e: print(e["iteration"], e["value"]))
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._native import ComputationError, FlexError, InputError, Model, Task

__all__ = [
    "Task",
    "Model",
    "FlexError",
    "InputError",
    "ComputationError",
    "Costs",
    "Modes",
    "Simulation",
    "Start",
    "Level",
    "OptimizeResult",
    "CouplingMapResult",
    "Identification",
    "load_task",
    "load_model",
    "modes",
    "simulate",
    "optimize",
    "coupling_map",
    "identify",
]

PathLike = Union[str, "os.PathLike[str]"]


@dataclass(frozen=True)
class Costs:
    """The terms of J (thesis eq. 2.22–2.26): Final, Strain, Inputs and their sum."""

    final: float
    strain: float
    inputs: float
    total: float

    @staticmethod
    def _of(d: Mapping[str, float]) -> "Costs":
        return Costs(d["final"], d["strain"], d["inputs"], d["total"])


@dataclass(frozen=True)
class Modes:
    """Natural modes with the joints locked."""

    frequencies_hz: np.ndarray
    """Natural frequencies, Hz, ascending."""
    damping_ratios: np.ndarray
    """Modal damping ratios (dimensionless)."""
    shapes: np.ndarray
    """Mode shapes as columns over the elastic coordinates (M_ee-orthonormal)."""


@dataclass(frozen=True)
class Simulation:
    """A simulated trajectory sampled uniformly over [0, T]."""

    t: np.ndarray
    """Sample times, s (samples,)."""
    x: np.ndarray
    """States (samples, n_state): q_r (rad), q_e (m or rad), then their rates."""
    u: np.ndarray
    """Joint accelerations (samples, joints), rad/s²."""
    tau: np.ndarray
    """Joint torques (samples, joints), N·m."""
    strain_energy: np.ndarray
    """Strain energy of the beams (samples,), J."""
    costs: Costs
    max_strain_energy: float
    energy_check_max_rel_error: float
    dissipated_work: float
    columns: Dict[str, np.ndarray]
    """The columns of trajectory.csv by name (``t``, ``q_<joint>``, ``qd_<joint>``, ...)."""
    integrator: Dict[str, int]

    @staticmethod
    def _of(d: Dict[str, Any]) -> "Simulation":
        return Simulation(
            t=d["t"],
            x=d["x"],
            u=d["u"],
            tau=d["tau"],
            strain_energy=d["strain_energy"],
            costs=Costs._of(d["costs"]),
            max_strain_energy=d["max_strain_energy"],
            energy_check_max_rel_error=d["energy_check_max_rel_error"],
            dissipated_work=d["dissipated_work"],
            columns=d["columns"],
            integrator=d["integrator"],
        )


@dataclass(frozen=True)
class Start:
    """One start of the first level and where it ended."""

    start: str
    initial_total: float
    costs: Costs
    iterations: int
    stop: str


@dataclass(frozen=True)
class Level:
    """One refinement level of the chosen start."""

    knots: int
    method: str
    costs: Costs
    iterations: int
    evaluations: int
    stop: str
    gradient_norm: float
    predicted_decrease: Optional[float]


@dataclass(frozen=True)
class OptimizeResult:
    """What :func:`optimize` found."""

    values: np.ndarray
    """Knot values (knots, channels): rad/s² per moving joint, or 1/s² along the line."""
    joint_values: np.ndarray
    """The moving joints' knot accelerations (knots, moving joints), rad/s², as knots.csv."""
    knot_times: np.ndarray
    """The interior knots' times, s."""
    knots: int
    mode: str
    """``optimal`` (free) or ``constrained`` (along the straight line)."""
    costs: Costs
    iterations: int
    evaluations: int
    gradient_norm: float
    converged: bool
    stop: str
    interrupted: bool
    """Stopped early by the callback (it returned False)."""
    elapsed_s: float
    """Wall time of the run, s."""
    starts: List[Start] = field(default_factory=list)
    chosen_start: str = ""
    levels: List[Level] = field(default_factory=list)

    @staticmethod
    def _of(d: Dict[str, Any]) -> "OptimizeResult":
        return OptimizeResult(
            values=d["values"],
            joint_values=d["joint_values"],
            knot_times=d["knot_times"],
            knots=d["knots"],
            mode=d["mode"],
            costs=Costs._of(d["costs"]),
            iterations=d["iterations"],
            evaluations=d["evaluations"],
            gradient_norm=d["gradient_norm"],
            converged=d["converged"],
            stop=d["stop"],
            interrupted=d["interrupted"],
            elapsed_s=d["elapsed_s"],
            starts=[
                Start(s["start"], s["initial_total"], Costs._of(s["costs"]), s["iterations"], s["stop"])
                for s in d["starts"]
            ],
            chosen_start=d["chosen_start"],
            levels=[
                Level(
                    level["knots"],
                    level["method"],
                    Costs._of(level["costs"]),
                    level["iterations"],
                    level["evaluations"],
                    level["stop"],
                    level["gradient_norm"],
                    level["predicted_decrease"],
                )
                for level in d["levels"]
            ],
        )


@dataclass(frozen=True)
class CouplingMapResult:
    """The Coupling Map (thesis eq. 3.34) over two joints; grids are indexed [i1, i2]."""

    joints: Tuple[str, str]
    q1: np.ndarray
    """Angles of the first joint, rad (n1,)."""
    q2: np.ndarray
    """Angles of the second joint, rad (n2,)."""
    lambda_max: np.ndarray
    """Largest eigenvalue of the restricted coupling matrix (n1, n2)."""
    lambda_min: np.ndarray
    direction_1: np.ndarray
    """Least-coupling unit direction, first joint's component (n1, n2)."""
    direction_2: np.ndarray


@dataclass(frozen=True)
class Identification:
    """Parameters fitted to measured free vibration (thesis §4.2.3)."""

    measured_frequencies_hz: np.ndarray
    damping_ratio: float
    model_frequencies_hz_before: np.ndarray
    model_frequencies_hz_after: np.ndarray
    parameters: Dict[str, Dict[str, Any]]
    """{name: {"before", "after", "at_bound"}}."""
    model_toml: str
    """The identified model as a model file."""


def _task(task: Union[Task, PathLike]) -> Task:
    return task if isinstance(task, Task) else Task.load(os.fspath(task))


def _model(model: Union[Model, Task, PathLike]) -> Model:
    if isinstance(model, Model):
        return model
    if isinstance(model, Task):
        return model.model
    return Model.load(os.fspath(model))


def load_task(path: PathLike) -> Task:
    """Loads and checks a task file (raises :class:`InputError` naming file, line and key)."""
    return Task.load(os.fspath(path))


def load_model(path: PathLike) -> Model:
    """Loads and checks a model file (raises :class:`InputError` naming file, line and key)."""
    return Model.load(os.fspath(path))


def modes(
    model: Union[Model, Task, PathLike], at: Optional[Sequence[float]] = None, gravity: bool = True
) -> Modes:
    """Natural frequencies, damping ratios and mode shapes with the joints locked at ``at``
    (rad, one per joint; default zero), with gravity's linearised stiffness unless ``gravity``
    is False (``flex modes``)."""
    d = _model(model).modes(None if at is None else [float(a) for a in at], gravity)
    return Modes(d["frequencies_hz"], d["damping_ratios"], d["shapes"])


def simulate(
    task: Union[Task, PathLike],
    trajectory: Union[str, "os.PathLike[str]"] = "polynomial",
    knot_values: Optional[np.ndarray] = None,
    samples: int = 1001,
) -> Simulation:
    """Simulates ``task`` (``flex simulate``): along ``trajectory`` — ``"polynomial"`` (the
    quintic of thesis eq. 4.1), ``"zv"``, ``"zvd"``, ``"ei"`` (that quintic input-shaped) or a
    knot file (knots.csv) — or along ``knot_values`` (task knots × moving joints, rad/s²)."""
    values = None if knot_values is None else np.asarray(knot_values, dtype=float).ravel().tolist()
    d = _native.simulate(_task(task), os.fspath(trajectory), values, samples)
    return Simulation._of(d)


def simulate_result(
    task: Union[Task, PathLike], result: OptimizeResult, samples: int = 1001
) -> Simulation:
    """Simulates an :class:`OptimizeResult` of ``task``."""
    d = _native.simulate_knots(
        _task(task),
        np.asarray(result.values, dtype=float).ravel().tolist(),
        result.knots,
        result.mode == "constrained",
        samples,
    )
    return Simulation._of(d)


def optimize(
    task: Union[Task, PathLike],
    *,
    knots: Optional[int] = None,
    constrained: bool = False,
    gradient: str = "exact",
    method: str = "newton",
    max_iters: Optional[int] = None,
    decrease_tol: Optional[float] = None,
    polish_iters: Optional[int] = None,
    threads: Optional[int] = None,
    tol: Optional[float] = None,
    tol_window: Optional[int] = None,
    gtol: Optional[float] = None,
    lbfgs: Optional[int] = None,
    precondition: bool = True,
    transfer_hessian: bool = False,
    refine: bool = True,
    init: str = "family",
    callback: Optional[Callable[[Dict[str, Any]], Optional[bool]]] = None,
    checkpoint: Optional[PathLike] = None,
    checkpoint_every: int = 5,
    resume: Optional[PathLike] = None,
) -> OptimizeResult:
    """Minimises J for ``task`` with the options of ``flex optimize`` (the same names in snake
    case and the same defaults; ``precondition=False`` is ``--no-precondition``,
    ``refine=False`` ``--no-refine``), through the same driver, so that the same options give
    the same J.

    ``callback(event)`` receives a dict after every iteration: ``event`` ("iteration"),
    ``level``, ``levels``, ``knots``, ``start``, ``starts``, ``iteration``,
    ``total_iterations``, ``evaluations``, ``value`` (J), ``gradient_norm`` and ``x`` (the
    knot values). Returning False stops the run: the result holds the best point so far with
    ``interrupted`` set. An exception in the callback, or Ctrl-C (KeyboardInterrupt), stops
    the run and is raised again. ``checkpoint``: a file written every ``checkpoint_every``
    iterations and when the run stops early; ``resume``: continue from such a file.
    """
    d = _native.optimize(
        _task(task),
        knots=knots,
        constrained=constrained,
        gradient=gradient,
        method=method,
        max_iters=max_iters,
        decrease_tol=decrease_tol,
        polish_iters=polish_iters,
        threads=threads,
        tol=tol,
        tol_window=tol_window,
        gtol=gtol,
        lbfgs=lbfgs,
        precondition=precondition,
        transfer_hessian=transfer_hessian,
        refine=refine,
        init=init,
        callback=callback,
        checkpoint=None if checkpoint is None else os.fspath(checkpoint),
        checkpoint_every=checkpoint_every,
        resume=None if resume is None else os.fspath(resume),
    )
    return OptimizeResult._of(d)


def coupling_map(
    model: Union[Model, Task, PathLike],
    joints: Tuple[Union[int, str], Union[int, str]] = (0, 1),
    grid: Union[int, Tuple[int, int]] = 101,
    ranges: Optional[Tuple[Tuple[float, float], Tuple[float, float]]] = None,
    at: Optional[Sequence[float]] = None,
) -> CouplingMapResult:
    """The Coupling Map of a model (a model, a task, or either's file) over two joints (0-based
    indices or names), ``grid`` points along each
    (ends included) over ``ranges`` (rad; default the joints' limits, else ±π), the others held
    at ``at`` (rad, one per joint; default: a task's start angles, else zero)."""
    task = model if isinstance(model, Task) else None
    if isinstance(model, (Model, Task)):
        m = _model(model)
    else:
        m, task = _native.load_model_or_task(os.fspath(model))
    names = m.joints
    idx = []
    for j in joints:
        if isinstance(j, str):
            if j not in names:
                raise InputError(f"joints: the model has no joint {j!r}: its joints are {names}")
            idx.append(names.index(j))
        else:
            idx.append(int(j))
    if at is None and task is not None:
        at = list(task.start)
    g = (grid, grid) if isinstance(grid, int) else (int(grid[0]), int(grid[1]))
    d = _native.coupling_map(
        m, (idx[0], idx[1]), g, ranges, None if at is None else [float(a) for a in at]
    )
    return CouplingMapResult(
        joints=tuple(d["joints"]),  # type: ignore[arg-type]
        q1=d["q1"],
        q2=d["q2"],
        lambda_max=d["lambda_max"],
        lambda_min=d["lambda_min"],
        direction_1=d["direction_1"],
        direction_2=d["direction_2"],
    )


def identify(
    records: Sequence[PathLike],
    model: Union[Model, PathLike],
    free: Sequence[str],
    bounds: Optional[Mapping[str, Tuple[float, float]]] = None,
    gauges: Tuple[float, float] = (1.0 / 3.0, 2.0 / 3.0),
    at: Optional[Sequence[float]] = None,
) -> Identification:
    """Fits the ``free`` parameters of ``model`` (``flex identify --free`` names, e.g.
    ``"hinge.stiffness"``) to free-vibration records (CSV: ``t`` and two gauge columns, N·m),
    with optional ``bounds`` {name: (lo, hi)}, gauges at ``gauges`` fractions of the last
    beam's length and the joints at ``at`` (rad)."""
    d = _native.identify(
        [os.fspath(r) for r in records],
        _model(model),
        list(free),
        None if bounds is None else dict(bounds),
        gauges,
        None if at is None else [float(a) for a in at],
    )
    return Identification(
        measured_frequencies_hz=d["measured_frequencies_hz"],
        damping_ratio=d["damping_ratio"],
        model_frequencies_hz_before=d["model_frequencies_hz_before"],
        model_frequencies_hz_after=d["model_frequencies_hz_after"],
        parameters=d["parameters"],
        model_toml=d["model_toml"],
    )
