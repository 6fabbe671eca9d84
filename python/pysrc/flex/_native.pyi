# Type stubs of the Rust extension flex._native (python/src/lib.rs). Every function returns
# plain dicts of numpy arrays and numbers; the package `flex` wraps them in dataclasses.
import os
from typing import Any, Callable, Dict, List, Optional, Tuple, Union

import numpy as np

_Path = Union[str, os.PathLike[str]]

class FlexError(Exception): ...
class InputError(FlexError): ...
class ComputationError(FlexError): ...

class Model:
    @staticmethod
    def load(path: _Path) -> Model: ...
    @property
    def name(self) -> str: ...
    @property
    def path(self) -> str: ...
    @property
    def joints(self) -> List[str]: ...
    @property
    def flexible(self) -> List[str]: ...
    @property
    def elastic(self) -> List[str]: ...
    def modes(self, at: Optional[List[float]] = None, gravity: bool = True) -> Dict[str, np.ndarray]: ...

class Task:
    @staticmethod
    def load(path: _Path) -> Task: ...
    @property
    def name(self) -> str: ...
    @property
    def path(self) -> str: ...
    @property
    def model_path(self) -> str: ...
    @property
    def model(self) -> Model: ...
    @property
    def duration(self) -> float: ...
    @property
    def knots(self) -> int: ...
    @property
    def joints(self) -> List[str]: ...
    @property
    def moving(self) -> List[str]: ...
    @property
    def start(self) -> np.ndarray: ...
    @property
    def goal(self) -> np.ndarray: ...
    @property
    def weights(self) -> Tuple[float, float, float]: ...

def load_model_or_task(path: _Path) -> Tuple[Model, Optional[Task]]: ...
def simulate(
    task: Task,
    trajectory: str = "polynomial",
    knot_values: Optional[List[float]] = None,
    samples: int = 1001,
) -> Dict[str, Any]: ...
def simulate_knots(
    task: Task, values: List[float], knots: int, constrained: bool = False, samples: int = 1001
) -> Dict[str, Any]: ...
def optimize(
    task: Task,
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
    checkpoint: Optional[str] = None,
    checkpoint_every: int = 5,
    resume: Optional[str] = None,
) -> Dict[str, Any]: ...
def coupling_map(
    model: Model,
    joints: Tuple[int, int] = (0, 1),
    grid: Tuple[int, int] = (101, 101),
    ranges: Optional[Tuple[Tuple[float, float], Tuple[float, float]]] = None,
    at: Optional[List[float]] = None,
) -> Dict[str, Any]: ...
def identify(
    records: List[str],
    model: Model,
    free: List[str],
    bounds: Optional[Dict[str, Tuple[float, float]]] = None,
    gauges: Tuple[float, float] = (1.0 / 3.0, 2.0 / 3.0),
    at: Optional[List[float]] = None,
) -> Dict[str, Any]: ...
