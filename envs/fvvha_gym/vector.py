"""The batched vector environment: ``num_envs`` plants and controllers in one
Rust object, stepped in one call with the GIL released, in parallel."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium.error import ClosedEnvironmentError, ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _config, _core
from .env import CYCLE_METRIC_NAMES, STEP_INFO_KEYS, TERMINATION_REASONS, as_actions, check_options, make_spaces


def validate_vector_params(params: Sequence[Any] | None, num_envs: int) -> list[Any]:
    """Per-environment ``params`` for the batched environments: one entry per copy."""
    if params is None:
        return [None] * num_envs
    if isinstance(params, (str, Mapping)) or len(params) != num_envs:
        raise ValueError(f"params_per_env must be a list of num_envs ({num_envs}) parameter files or mappings")
    return list(params)


def make_batch(
    num_envs: int,
    autoreset: str,
    num_threads: int | None,
    max_episode_steps: int | None,
    params_per_env: Sequence[Any] | None,
    kwargs: dict[str, Any],
) -> Any:
    """The Rust batch of `num_envs` tasks with the environment arguments `kwargs`."""
    num_envs = _config._integer("num_envs", num_envs)
    if num_threads is not None:
        num_threads = _config._integer("num_threads", num_threads)
    if params_per_env is not None and "params" in kwargs:
        raise ValueError("pass either params or params_per_env, not both")
    configs = [
        _config.to_json(_config.build_config(**kwargs, **({} if p is None else {"params": p}), max_episode_steps=max_episode_steps))
        for p in validate_vector_params(params_per_env, num_envs)
    ]
    return _core.TaskBatch(configs, autoreset, num_threads)


def entropy_seeds(num_envs: int) -> list[int]:
    return [int(s) for s in np.random.SeedSequence().generate_state(num_envs, dtype=np.uint64) >> np.uint64(1)]


def seed_list(seed: int | Sequence[int] | None, num_envs: int) -> list[int | None]:
    """Gymnasium's convention: an int seeds environment i with seed + i."""
    if seed is None:
        return [None] * num_envs
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer, Sequence)):
        raise ValueError(f"seed must be an integer or a list of integers, got {seed!r}")
    if isinstance(seed, (int, np.integer)):
        if seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed}")
        return [int(seed) + i for i in range(num_envs)]
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise ValueError(f"seed: need {num_envs} seeds, got {len(seeds)}")
    for s in seeds:
        if s is not None and (isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0):
            raise ValueError(f"seeds must be non-negative integers or None, got {s!r}")
    return [None if s is None else int(s) for s in seeds]


#: The autoreset modes supported, and the Rust batch's name of each.
AUTORESET = {AutoresetMode.NEXT_STEP: "next_step", AutoresetMode.SAME_STEP: "same_step"}



def open_batch(env: Any, operation: str) -> Any:
    """`env`'s Rust batch, or ClosedEnvironmentError naming `operation` once it is closed."""
    if env.closed or env._batch is None:
        raise ClosedEnvironmentError(f"{operation} on a closed {type(env).__name__}: make a new one")
    return env._batch

class ValveLiftVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`fvvha_gym.env.ValveLiftEnv` in one Rust batch.

    Arguments: ``num_envs``; ``max_episode_steps`` (truncation like
    ``TimeLimit``; ``gymnasium.make_vec`` passes the registered one);
    ``num_threads`` (None: every core); ``params_per_env`` (a list with one
    parameter file or mapping per copy: each copy its own nominal plant);
    and every keyword argument of the single environment. Each copy draws
    its own randomized true plant from its own seed.

    ``autoreset_mode``: Gymnasium's ``NEXT_STEP`` (default: the step after
    an episode ended returns the reset observation, reward 0 and no
    termination, ignoring its action) or ``SAME_STEP`` (the ending step
    returns the reset observation, with ``info["final_obs"]`` and
    ``info["final_info"]``). ``info`` is a dict of arrays, each key with a
    ``_key`` mask; ``info["cycle"]`` is a dict of arrays of the per-cycle
    metrics with mask ``_cycle``, each metric with its own mask too, False
    (and the value 0) where the cycle could not measure it.

    Like the single environment, ``step()`` before the first ``reset()``
    raises ``gymnasium.error.ResetNeeded``; after ``close()`` (which frees
    the batch) ``step()``, ``reset()`` and ``true_params()`` raise
    ``gymnasium.error.ClosedEnvironmentError``.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        num_threads: int | None = None,
        params_per_env: Sequence[Any] | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        if "render_mode" in kwargs and kwargs.pop("render_mode") is not None:
            raise ValueError("the vector environment does not render; use the single environment")
        mode = next((m for m in AUTORESET if autoreset_mode in (m, m.value)), None)
        if mode is None:
            raise ValueError(f"autoreset_mode must be AutoresetMode.NEXT_STEP or SAME_STEP, got {autoreset_mode!r}")
        self.autoreset_mode = mode
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self._batch = make_batch(num_envs, AUTORESET[mode], num_threads, max_episode_steps, params_per_env, kwargs)
        self.num_envs = self._batch.num_envs
        self.single_observation_space, self.single_action_space = make_spaces(self._batch)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self._seeded = False
        self._needs_reset = True

    @property
    def num_threads(self) -> int:
        return int(open_batch(self, "num_threads").num_threads)

    def true_params(self) -> list[dict[str, float]]:
        """The true plant parameters of each copy's current episode."""
        return [dict(p) for p in open_batch(self, "true_params()").true_params()]

    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        batch = open_batch(self, "reset()")
        check_options(options)
        seeds = seed_list(seed, self.num_envs)
        if seed is None and not self._seeded:
            seeds = list(entropy_seeds(self.num_envs))
        obs = batch.reset(seeds)
        self._seeded = True
        self._needs_reset = False
        return obs, {}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        batch = open_batch(self, "step()")
        if self._needs_reset:
            raise ResetNeeded("Cannot call step() before reset(): call reset() first")
        out = batch.step(as_actions(actions, self.num_envs, batch.action_dim, batched=True))
        if self.autoreset_mode is AutoresetMode.NEXT_STEP:
            info = step_info(out, ~out["was_reset"])
        else:
            done = out["final_mask"]
            info = step_info(out, ~done)
            if done.any():
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(done):
                    final_obs[i] = out["final_obs"][i]
                info.update(final_obs=final_obs, _final_obs=done, final_info=step_info(out, done), _final_info=done)
        return out["obs"], out["reward"], out["terminated"], out["truncated"], info

    def close_extras(self, **kwargs: Any) -> None:
        self._batch = None


def step_info(out: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
    """Gymnasium's dict-of-arrays info of a batch step for the copies in `mask`."""
    info: dict[str, Any] = {}
    for key in STEP_INFO_KEYS:
        info[key] = out[key]
        info[f"_{key}"] = mask
    cycle_mask = out["cycle_mask"] & mask
    if cycle_mask.any():
        # A metric a cycle could not measure (NaN from the core) is 0 with a False mask.
        measured = cycle_mask[:, None] & ~np.isnan(out["cycle"])
        values = np.where(measured, out["cycle"], 0.0)
        info["cycle"] = {name: values[:, i] for i, name in enumerate(CYCLE_METRIC_NAMES)}
        info["cycle"].update({f"_{name}": measured[:, i] for i, name in enumerate(CYCLE_METRIC_NAMES)})
        info["_cycle"] = cycle_mask
    terminated = out["terminated"] & mask
    if terminated.any():
        reasons = np.full(len(mask), None, dtype=object)
        failures = np.full(len(mask), None, dtype=object)
        for i in np.flatnonzero(terminated):
            reasons[i] = TERMINATION_REASONS[int(out["termination"][i])]
            failures[i] = out["failure"][i]
        info["termination_reason"] = reasons
        info["_termination_reason"] = terminated
        failed = np.array([f is not None for f in failures])
        if failed.any():
            info["failure"] = failures
            info["_failure"] = failed
    return info
