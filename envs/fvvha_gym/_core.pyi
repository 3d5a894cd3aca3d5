"""The Rust extension module of fvvha_gym (private: use the package's API)."""

import os
from typing import Any, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "__version__",
    "CYCLE_METRIC_NAMES",
    "GainFileError",
    "InternalError",
    "InvalidInputError",
    "InvalidParameterError",
    "NativePolicy",
    "NumericalFailureError",
    "OBS_BOUND",
    "ParameterFileError",
    "PolicyFileError",
    "TERMINATION_LIFT_ERROR",
    "TERMINATION_NUMERICAL_FAILURE",
    "TaskBatch",
    "_inject_panic",
    "default_params",
    "load_gains",
    "load_params",
    "parameter_info",
    "plant_rhs",
    "sensors",
    "shipped_gains",
    "simulate",
    "validate_params",
    "valve_params",
]

__version__: str
OBS_BOUND: float
CYCLE_METRIC_NAMES: list[str]
TERMINATION_LIFT_ERROR: int
TERMINATION_NUMERICAL_FAILURE: int

class InvalidParameterError(ValueError):
    """A plant parameter is unknown, out of range or inconsistent."""

class InvalidInputError(ValueError):
    """An action, option or configuration value is invalid."""

class ParameterFileError(ValueError):
    """A parameter file could not be read or parsed."""

class GainFileError(ValueError):
    """A gain file could not be read or parsed."""

class NumericalFailureError(RuntimeError):
    """The simulation produced a non-finite state."""

class PolicyFileError(ValueError):
    """A policy file is missing, truncated, altered or inconsistent (shapes, non-finite weights)."""

class InternalError(RuntimeError):
    """A defect of the simulation core (a Rust panic), caught and named by its operation; please report it."""

@final
class TaskBatch:
    def __new__(cls, configs: list[str], autoreset: str, num_threads: int | None = None) -> TaskBatch: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def num_threads(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def observation_names(self) -> list[str]: ...
    @property
    def cycles(self) -> list[int]: ...
    def true_params(self) -> list[dict[str, float]]: ...
    def schedules(self) -> list[list[tuple[float, float, float, float, float]]]: ...
    def reset(self, seeds: list[int | None], mask: list[bool] | None = None) -> npt.NDArray[np.float32]: ...
    def step_one(
        self, action: list[float]
    ) -> tuple[
        npt.NDArray[np.float32],
        float,
        bool,
        bool,
        tuple[float, float, float, float, float, float],
        tuple[float, ...] | None,
        int,
        str | None,
    ]: ...
    def step(self, actions: npt.NDArray[np.float64]) -> dict[str, Any]: ...

@final
class NativePolicy:
    def __new__(cls, path: str | os.PathLike[str]) -> NativePolicy: ...
    @property
    def name(self) -> str: ...
    @property
    def algorithm(self) -> str: ...
    @property
    def env_id(self) -> str: ...
    @property
    def env_kwargs(self) -> str: ...
    @property
    def task_config(self) -> str: ...
    @property
    def observation_names(self) -> list[str]: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def layer_sizes(self) -> list[int]: ...
    def predict(self, observations: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...

def default_params() -> dict[str, float]: ...
def parameter_info() -> dict[str, dict[str, Any]]: ...
def load_params(path: str | os.PathLike[str], base: dict[str, float] | None = None) -> dict[str, float]: ...
def valve_params(name: str) -> dict[str, float]: ...
def shipped_gains(set: str, valve: str) -> str: ...
def load_gains(path: str | os.PathLike[str]) -> str: ...
def sensors(spec: str) -> str: ...
def validate_params(params: dict[str, float]) -> dict[str, float]: ...
def plant_rhs(
    state: list[float] | tuple[float, float, float, float, float, float],
    valve_opening: float,
    params: dict[str, float] | None = None,
) -> npt.NDArray[np.float64]: ...
def simulate(
    config: str,
    cycles: int | None = None,
    seed: int = 0,
    record_every: int = 1,
    policy: NativePolicy | None = None,
) -> dict[str, Any]: ...
def _inject_panic(operation: str | None) -> None:
    """Tests only: the entry point `operation` (as InternalError names it, or
    "detached" for work with the GIL released) panics until called with None."""
