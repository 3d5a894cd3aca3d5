"""A stable-baselines3 ``VecEnv`` over the Rust batch (needs the ``sb3`` extra).

SB3 resets an environment in the step that ends its episode: the returned
observation is the reset one, and ``info["terminal_observation"]`` holds the
last one; ``info["TimeLimit.truncated"]`` marks truncations. As in the
Gymnasium environments, stepping before the first ``reset()`` raises
``gymnasium.error.ResetNeeded`` and any use after ``close()``
``gymnasium.error.ClosedEnvironmentError``. ::

    from stable_baselines3 import SAC
    from fvvha_gym.sb3 import make_vec_env

    venv = make_vec_env("fvvha_gym/ValveLift-v1", n_envs=8, seed=0)
    SAC("MlpPolicy", venv).learn(10_000)
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.error import ClosedEnvironmentError, ResetNeeded
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn

from .env import STEP_INFO_KEYS, cycle_info, TERMINATION_REASONS, as_actions, make_spaces
from .vector import entropy_seeds, make_batch, open_batch


class RustVecEnv(VecEnv):
    """``num_envs`` environments of the given keyword arguments in one Rust
    batch, with SB3's same-step reset. ``max_episode_steps`` truncates like
    ``TimeLimit``; ``num_threads`` None uses every core."""

    def __init__(
        self,
        num_envs: int,
        max_episode_steps: int | None = None,
        num_threads: int | None = None,
        params_per_env: Sequence[Any] | None = None,
        **kwargs: Any,
    ) -> None:
        self._batch = make_batch(num_envs, "same_step", num_threads, max_episode_steps, params_per_env, kwargs)
        self.env_kwargs = dict(kwargs)
        self.max_episode_steps = max_episode_steps
        observation_space, action_space = make_spaces(self._batch)
        self.render_mode = None  # read by VecEnv.__init__
        super().__init__(self._batch.num_envs, observation_space, action_space)
        self._actions: np.ndarray | None = None
        self._seeded = False
        self._needs_reset = True
        self.closed = False

    def reset(self) -> VecEnvObs:
        batch = open_batch(self, "reset()")
        seeds: list[int | None] = list(self._seeds)
        if not self._seeded and all(s is None for s in seeds):
            seeds = list(entropy_seeds(self.num_envs))
        obs = batch.reset(seeds)
        self._seeded = True
        self._needs_reset = False
        self._actions = None
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        batch = open_batch(self, "step_async()")
        if self._needs_reset:
            raise ResetNeeded("Cannot call step() before reset(): call reset() first")
        self._actions = as_actions(actions, self.num_envs, batch.action_dim, batched=True)

    def step_wait(self) -> VecEnvStepReturn:
        batch = open_batch(self, "step_wait()")
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        out = batch.step(self._actions)
        self._actions = None
        terminated, truncated = out["terminated"], out["truncated"]
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        columns = {key: out[key].tolist() for key in STEP_INFO_KEYS}
        for i, info in enumerate(infos):
            for key, values in columns.items():
                info[key] = values[i]
        for i in np.flatnonzero(out["cycle_mask"]).tolist():
            infos[i]["cycle"] = cycle_info(out["cycle"][i].tolist())
        for i in np.flatnonzero(terminated | truncated).tolist():
            info = infos[i]
            info["terminal_observation"] = out["final_obs"][i]
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            if terminated[i]:
                info["termination_reason"] = TERMINATION_REASONS[int(out["termination"][i])]
                if out["failure"][i] is not None:
                    info["failure"] = out["failure"][i]
        return out["obs"], out["reward"].astype(np.float32), terminated | truncated, infos

    def close(self) -> None:
        self.closed = True
        self._batch = None
        self._actions = None

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(f"the environments of a Rust batch have no settable attribute {attr_name!r}")

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any) -> list[Any]:
        raise AttributeError(f"the environments of a Rust batch have no method {method_name!r}")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs


def make_vec_env(
    env_id: str = "fvvha_gym/ValveLift-v1",
    n_envs: int = 8,
    seed: int | None = None,
    num_threads: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    params_per_env: Iterable[Any] | None = None,
) -> RustVecEnv:
    """A :class:`RustVecEnv` for a registered id: its keyword arguments and
    ``max_episode_steps``, updated by `env_kwargs`; seeded like SB3's
    ``make_vec_env`` (environment i gets seed + i)."""
    spec = gym.spec(env_id)
    if not str(spec.entry_point).startswith("fvvha_gym"):
        raise ValueError(f"{env_id!r} is not an fvvha_gym environment")
    kwargs = {**spec.kwargs, **(env_kwargs or {})}
    steps = kwargs.pop("max_episode_steps", spec.max_episode_steps)
    venv = RustVecEnv(
        n_envs,
        max_episode_steps=steps,
        num_threads=num_threads,
        params_per_env=None if params_per_env is None else list(params_per_env),
        **kwargs,
    )
    if seed is not None:
        venv.seed(seed)
    return venv
