"""The Rust extension module of fvvha_gym (private: use the package's API)."""

import os
from typing import Any, TypedDict, final, type_check_only

import numpy as np
import numpy.typing as npt

__all__ = [
    "__version__",
    "CYCLE_METRIC_NAMES",
    "DEFAULT_FAILURE_PENALTY",
    "FLAG_ROWS",
    "SnapshotError",
    "VALUE_ROWS",
    "_restore_batch",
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
DEFAULT_FAILURE_PENALTY: float
VALUE_ROWS: list[str]
FLAG_ROWS: list[str]

@type_check_only
class _Details:
    # Every exception of the core answers these (None where they do not apply).
    field: str | None
    fields: tuple[str, ...] | None
    value: Any
    allowed: str | None
    path: str | None

class InvalidParameterError(ValueError, _Details):
    """A plant parameter is unknown, out of range or inconsistent."""

class InvalidInputError(ValueError, _Details):
    """An action, option or configuration value is invalid."""

class ParameterFileError(ValueError, _Details):
    """A parameter file could not be read or parsed."""

class GainFileError(ValueError, _Details):
    """A gain file could not be read or parsed."""

class NumericalFailureError(RuntimeError, _Details):
    """The simulation produced a non-finite state."""

class PolicyFileError(ValueError, _Details):
    """A policy file is missing, truncated, altered or inconsistent (shapes, non-finite weights)."""

class SnapshotError(ValueError, _Details):
    """A pickled environment state is truncated, altered or of another version."""

class InternalError(RuntimeError, _Details):
    """A defect of the simulation core (a Rust panic), caught and named by its operation; please report it."""

@type_check_only
class BatchOutputs(TypedDict):
    """The arrays `TaskBatch.step_into` writes in place."""

    obs: npt.NDArray[np.float32]
    values: npt.NDArray[np.float64]
    flags: npt.NDArray[np.bool_]
    termination: npt.NDArray[np.int8]
    cycle: npt.NDArray[np.float64]
    final_obs: npt.NDArray[np.float32]

@type_check_only
class ParameterInfo(TypedDict):
    symbol: str
    unit: str
    default: float
    allowed: str
    min: float
    max: float
    source: str

@type_check_only
class SimulationResult(TypedDict):
    time: npt.NDArray[np.float64]
    lift: npt.NDArray[np.float64]
    velocity: npt.NDArray[np.float64]
    p_b: npt.NDArray[np.float64]
    p_c: npt.NDArray[np.float64]
    p_d: npt.NDArray[np.float64]
    spool: npt.NDArray[np.float64]
    reference: npt.NDArray[np.float64]
    command: npt.NDArray[np.float64]
    baseline_command: npt.NDArray[np.float64]
    cycles: list[dict[str, float]]
    termination: int
    failure: str | None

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
    @property
    def ended(self) -> list[bool]: ...
    @property
    def outputs(self) -> BatchOutputs: ...
    def true_params(self) -> list[dict[str, float]]: ...
    def schedules(self) -> list[list[list[float]]]: ...
    def reset(self, seeds: list[int | None], mask: list[bool] | None = None) -> npt.NDArray[np.float32]: ...
    def step_one(
        self, action: list[float]
    ) -> tuple[
        npt.NDArray[np.float32],
        float,
        bool,
        bool,
        list[float],
        list[float] | None,
        int,
        str | None,
    ]: ...
    def step_into(
        self, actions: npt.NDArray[np.float32] | npt.NDArray[np.float64]
    ) -> tuple[bool, bool, bool, bool, list[str | None] | None]: ...
    def __reduce__(self) -> tuple[Any, tuple[list[bytes], str, int | None, list[bool]]]: ...
    def __deepcopy__(self, _memo: Any) -> TaskBatch: ...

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
    def predict(self, observations: npt.NDArray[np.float32] | npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...

def _restore_batch(snapshots: list[bytes], autoreset: str, num_threads: int | None, ended: list[bool]) -> TaskBatch: ...
def default_params() -> dict[str, float]: ...
def parameter_info() -> dict[str, ParameterInfo]: ...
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
) -> SimulationResult: ...
def _inject_panic(operation: str | None) -> None:
    """Tests only: the entry point `operation` (as InternalError names it, or
    "detached" for work with the GIL released) panics until called with None."""
