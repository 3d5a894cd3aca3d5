"""The Rust extension module of fvvha_gym (private: use the package's API)."""

import os
from typing import Any, TypedDict, final, type_check_only

import numpy as np
import numpy.typing as npt

__all__ = [
    "__version__",
    "Autoreset",
    "CYCLE_METRIC_NAMES",
    "DEFAULT_FAILURE_PENALTY",
    "FLAG_ROWS",
    "SnapshotError",
    "StepSummary",
    "TERMINATION_REASONS",
    "TRAJECTORY_KEYS",
    "VALUE_ROWS",
    "_restore_batch",
    "GainFileError",
    "InternalError",
    "InvalidInputError",
    "InvalidParameterError",
    "InvalidTypeError",
    "NativePolicy",
    "NumericalFailureError",
    "OBS_BOUND",
    "ParameterFileError",
    "PolicyFileError",
    "TaskBatch",
    "_inject_panic",
    "default_params",
    "default_task_args",
    "parameter_info",
    "plant_rhs",
    "resolve_gains",
    "resolve_params",
    "simulate",
    "task_config",
]

__version__: str
OBS_BOUND: float
CYCLE_METRIC_NAMES: list[str]
TERMINATION_REASONS: list[str]
TRAJECTORY_KEYS: list[str]
#: The default penalty of a numerical failure, subtracted from the reward of the
#: step on which the simulation fails (``reward_weights["failure_penalty"]`` sets another).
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

class InvalidTypeError(InvalidInputError, TypeError):
    """An option or configuration value of the wrong type."""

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
class Trajectory(TypedDict):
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

@type_check_only
class SimulationResult(TypedDict):
    trajectory: Trajectory
    cycles: list[dict[str, float | None]]
    termination: str | None
    failure: str | None

@final
class Autoreset:
    """When an environment of the batch resets itself after its episode ended."""

    Disabled: Autoreset
    NextStep: Autoreset
    SameStep: Autoreset
    def __int__(self) -> int: ...
    def __reduce__(self) -> tuple[Any, tuple[type[Autoreset], str]]: ...

@final
class StepSummary:
    """What `TaskBatch.step_into` returns besides the arrays it writes."""

    @property
    def any_cycle(self) -> bool: ...
    @property
    def any_final(self) -> bool: ...
    @property
    def all_stepped(self) -> bool: ...
    @property
    def terminations(self) -> list[str | None] | None: ...
    @property
    def failures(self) -> list[str | None] | None: ...

@final
class TaskBatch:
    def __new__(cls, configs: list[dict[str, Any]], autoreset: Autoreset, num_threads: int | None = None) -> TaskBatch: ...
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
    def longest_episode_steps(self) -> list[int]: ...
    @property
    def ended(self) -> list[bool]: ...
    @property
    def outputs(self) -> BatchOutputs: ...
    def true_params(self) -> list[dict[str, float]]: ...
    def reset(self, seeds: list[int | None], mask: list[bool] | None = None) -> npt.NDArray[np.float32]: ...
    def step_one(self, action: list[float]) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]: ...
    def step_into(self, actions: npt.NDArray[np.float32] | npt.NDArray[np.float64]) -> StepSummary: ...
    def copied_outputs(self) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.bool_]]: ...
    def __reduce__(self) -> tuple[Any, tuple[list[bytes], Autoreset, int | None, list[bool]]]: ...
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
    def env_kwargs(self) -> dict[str, Any]: ...
    @property
    def task_config(self) -> dict[str, Any]: ...
    @property
    def observation_names(self) -> list[str]: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def layer_sizes(self) -> list[int]: ...
    def predict(self, observations: npt.NDArray[np.float32] | npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...

def _restore_batch(snapshots: list[bytes], autoreset: Autoreset, num_threads: int | None, ended: list[bool]) -> TaskBatch: ...
def default_params() -> dict[str, float]: ...
def parameter_info() -> dict[str, ParameterInfo]: ...
def task_config(kwargs: dict[str, Any]) -> dict[str, Any]: ...
def default_task_args() -> dict[str, Any]: ...
def resolve_params(kwargs: dict[str, Any]) -> dict[str, float]: ...
def resolve_gains(kwargs: dict[str, Any]) -> dict[str, Any]: ...
def plant_rhs(
    state: list[float] | tuple[float, float, float, float, float, float],
    valve_opening: float,
    params: dict[str, float] | None = None,
) -> npt.NDArray[np.float64]: ...
def simulate(
    config: dict[str, Any],
    cycles: int | None = None,
    seed: int = 0,
    record_every: int = 1,
    policy: NativePolicy | None = None,
) -> SimulationResult: ...
def _inject_panic(operation: str | None) -> None:
    """Tests only: the entry point `operation` (as InternalError names it, or
    "detached" for work with the GIL released) panics until called with None."""
