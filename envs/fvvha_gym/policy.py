"""Exported policies (``python -m agents.export``) evaluated in Rust, without torch."""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np

from . import _config, _core
from ._errors import invalid_input

#: Environment arguments that set an episode (scenario, length, plant draw,
#: sensors) rather than the agent's task: a policy's training run does not
#: carry them into :func:`fvvha_gym.simulate` or an evaluation.
EPISODE_KEYS = ("scenario", "engine_speed_rpm", "lift_mm", "cycles", "randomize", "nominal_share", "sensor_noise", "max_lift_error_mm")


def training_kwargs(env_id: str, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """The environment arguments of a training run: the id's registered ones
    under the run's own (a record's old argument names read as the new ones)."""
    if env_id not in gymnasium.registry:
        raise invalid_input(f"unknown environment id {env_id!r}", field="env_id", value=env_id, allowed="a registered fvvha_gym id")
    return {**gymnasium.spec(env_id).kwargs, **_config.current_names(env_kwargs, warn=False)}


class NativePolicy:
    """A policy file written by ``python -m agents.export``: the dense network,
    the observation normalization and the action post-processing of a saved
    SB3 agent, evaluated in Rust. :meth:`predict` gives what
    ``model.predict(vec_normalize.normalize_obs(obs), deterministic=True)``
    gives, within float32 rounding."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"no policy file {path!r}")
        self._core = _core.NativePolicy(path)
        self.path = path
        self.name: str = self._core.name
        #: The algorithm that trained it ("sac", "td3", "ppo").
        self.algorithm: str = self._core.algorithm
        self.env_id: str = self._core.env_id
        #: The training run's environment arguments (under their current names).
        self.env_kwargs: dict[str, Any] = _config.current_names(self._core.env_kwargs, warn=False)
        self.observation_names: tuple[str, ...] = tuple(self._core.observation_names)
        self.obs_dim: int = self._core.obs_dim
        self.action_dim: int = self._core.action_dim
        #: Output widths of the dense layers, the last being the action's.
        self.layer_sizes: tuple[int, ...] = tuple(self._core.layer_sizes)

    def __repr__(self) -> str:
        return f"NativePolicy({self.path!r}: {self.algorithm} {self.name!r}, {self.obs_dim} -> {' -> '.join(map(str, self.layer_sizes))})"

    def task_kwargs(self) -> dict[str, Any]:
        """The environment arguments of the agent's task (action mode, baseline,
        decimation, valve, gains, ...) without those of an episode
        (:data:`EPISODE_KEYS`)."""
        kwargs = training_kwargs(self.env_id, self.env_kwargs)
        return {key: value for key, value in kwargs.items() if key not in EPISODE_KEYS}

    def predict(self, obs: Any) -> np.ndarray:
        """The deterministic action of one raw observation (shape (obs_dim,)) or
        of a batch (shape (n, obs_dim)), float32 or float64; the result has the
        observation's dtype. Observations of the wrong length or with NaN or
        infinite entries raise ``InvalidInputError``."""
        array = np.asarray(obs)
        if array.dtype not in (np.float32, np.float64):
            raise TypeError(f"obs must be a float32 or float64 array, got dtype {array.dtype}")
        if array.ndim not in (1, 2) or array.shape[-1] != self.obs_dim:
            raise invalid_input(
                f"obs must have shape ({self.obs_dim},) or (n, {self.obs_dim}), got {array.shape}",
                field="obs", value=array.shape, allowed=f"shape ({self.obs_dim},) or (n, {self.obs_dim})",
            )
        # The core reads float32 and float64 rows in place, without a copy.
        actions = self._core.predict(array.reshape(-1, self.obs_dim)).astype(array.dtype, copy=False)
        return actions[0] if array.ndim == 1 else actions
