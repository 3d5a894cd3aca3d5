"""The batched vector environment: ``num_envs`` plants and controllers in one
Rust object, stepped in one call with the GIL released, in parallel."""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium.error import ClosedEnvironmentError, ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _config, _core
from ._errors import invalid_input
from .env import CYCLE_METRIC_NAMES, STEP_INFO_KEYS, as_actions, make_spaces


def validate_vector_params(params: Sequence[Any] | None, num_envs: int) -> list[Any]:
    """Per-environment ``params`` for the batched environments: one entry per copy."""
    if params is None:
        return [None] * num_envs
    if isinstance(params, (str, Mapping)) or len(params) != num_envs:
        raise invalid_input(f"params_per_env must be a list of num_envs ({num_envs}) parameter files or mappings", field="params_per_env", value=type(params).__name__, allowed=f"a list of {num_envs} parameter files or mappings")
    return list(params)


def make_batch(
    num_envs: int,
    autoreset: Any,
    num_threads: int | None,
    max_episode_steps: int | None,
    params_per_env: Sequence[Any] | None,
    kwargs: dict[str, Any],
) -> Any:
    """The Rust batch of `num_envs` tasks with the environment arguments `kwargs`."""
    num_envs = _config.integer("num_envs", num_envs)
    if num_threads is not None:
        num_threads = _config.integer("num_threads", num_threads)
    if params_per_env is not None and "params" in kwargs:
        raise invalid_input("pass either params or params_per_env, not both", field="params_per_env", allowed="params or params_per_env, not both")
    configs = [
        _config.build_config(**kwargs, **({} if p is None else {"params": p}), max_episode_steps=max_episode_steps)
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
        raise invalid_input(f"seed must be an integer or a list of integers, got {seed!r}", field="seed", value=repr(seed), allowed="a non-negative integer or a list of them")
    if isinstance(seed, (int, np.integer)):
        return [_config.seed(seed) + i for i in range(num_envs)]
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise invalid_input(f"seed: need {num_envs} seeds, got {len(seeds)}", field="seed", value=len(seeds), allowed=f"{num_envs} seeds")
    return [None if s is None else _config.seed(s) for s in seeds]


#: The autoreset modes supported, and the Rust batch's of each.
AUTORESET = {
    AutoresetMode.NEXT_STEP: _core.Autoreset.NextStep,
    AutoresetMode.SAME_STEP: _core.Autoreset.SameStep,
    AutoresetMode.DISABLED: _core.Autoreset.Disabled,
}
VALUE_ROW = {name: i for i, name in enumerate(_core.VALUE_ROWS)}
FLAG_ROW = {name: i for i, name in enumerate(_core.FLAG_ROWS)}
#: The rows of the core's value array that are step info (after the reward).
INFO_ROWS = slice(1, len(_core.VALUE_ROWS))


def reset_mask(options: Mapping[str, Any] | None, num_envs: int) -> np.ndarray | None:
    """``options["reset_mask"]`` checked as Gymnasium's ``SyncVectorEnv`` checks
    it (a bool array of shape (num_envs,) with a True entry), or None."""
    if not options:
        return None
    unknown = sorted(set(options) - {"reset_mask"})
    if unknown:
        raise invalid_input(f"reset: unknown options {unknown}; the vector environment takes only reset_mask", field="options", value=unknown, allowed="reset_mask")
    mask = options["reset_mask"]
    if not isinstance(mask, np.ndarray):
        raise TypeError(f"`options['reset_mask']` must be a numpy array, got {type(mask)}")
    if mask.shape != (num_envs,):
        raise invalid_input(f"`options['reset_mask']` must have shape `({num_envs},)`, got {mask.shape}", field="reset_mask", value=mask.shape, allowed=f"shape ({num_envs},)")
    if mask.dtype != np.bool_:
        raise TypeError(f"`options['reset_mask']` must have `dtype=np.bool_`, got {mask.dtype}")
    if not mask.any():
        raise invalid_input(f"`options['reset_mask']` must contain a boolean array with at least one True value, got reset_mask={mask}", field="reset_mask", value=mask.tolist(), allowed="at least one True entry")
    return mask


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
    its own randomized true plant from its own seed. Each thread steps its
    share of the copies together (with ``integrator="ros2"``, the ``-v2``
    default, their plants' moving substeps four to a SIMD instruction); a
    copy's trajectory is bit for bit that of a single environment.

    ``autoreset_mode``: Gymnasium's ``NEXT_STEP`` (default: the step after
    an episode ended returns the reset observation, reward 0 and no
    termination, ignoring its action), ``SAME_STEP`` (the ending step
    returns the reset observation, with ``info["final_obs"]`` and
    ``info["final_info"]``) or ``DISABLED`` (copies are reset only by
    ``reset(options={"reset_mask": mask})``, which resets the copies where
    ``mask`` is True and returns every copy's observation). Where
    Gymnasium's ``SyncVectorEnv`` asserts on stepping a copy whose episode
    ended, this one leaves that copy alone: no simulation, its action
    ignored, its last observation, reward 0, no termination or truncation,
    and every info mask False; so an evaluation steps only the copies it
    still runs. ``copy`` (default True), as in ``SyncVectorEnv``: with
    False, ``step()`` returns the batch's own arrays, overwritten by the
    next step. ``info`` is a dict of arrays, each key with a
    ``_key`` mask; ``info["cycle"]`` is a dict of arrays of the per-cycle
    metrics with mask ``_cycle``, each metric with its own mask too, False
    (and the value 0) where the cycle could not measure it.

    A step or reset either succeeds for every copy or changes none: every
    action (and seed) is checked, and every episode built, before any copy
    moves. Like the single environment, ``step()`` before the first
    ``reset()`` raises ``gymnasium.error.ResetNeeded``; after ``close()``
    (which frees the batch) ``step()``, ``reset()`` and ``true_params``
    raise ``gymnasium.error.ClosedEnvironmentError``. Pickling and
    ``copy.deepcopy`` take a snapshot of every copy's state: the copy
    continues exactly as the original, and reads no files.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        num_threads: int | None = None,
        params_per_env: Sequence[Any] | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        copy: bool = True,
        **kwargs: Any,
    ) -> None:
        if "render_mode" in kwargs and kwargs.pop("render_mode") is not None:
            raise invalid_input("the vector environment does not render; use the single environment", field="render_mode", allowed="None")
        mode = next((m for m in AUTORESET if autoreset_mode in (m, m.value)), None)
        if mode is None:
            raise invalid_input(
                f"autoreset_mode must be AutoresetMode.NEXT_STEP, SAME_STEP or DISABLED, got {autoreset_mode!r}",
                field="autoreset_mode", value=repr(autoreset_mode), allowed="AutoresetMode.NEXT_STEP, SAME_STEP or DISABLED",
            )
        self.autoreset_mode = mode
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self._batch = make_batch(num_envs, AUTORESET[mode], num_threads, max_episode_steps, params_per_env, kwargs)
        self.num_envs = self._batch.num_envs
        self.single_observation_space, self.single_action_space = make_spaces(self._batch)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self.copy = bool(copy)
        self._seeded = False
        self._needs_reset = True
        self._bind_outputs()

    def _bind_outputs(self) -> None:
        """Views of the arrays the batch writes each step in place."""
        out = self._batch.outputs
        values, flags = out["values"], out["flags"]
        self._out = out
        self._obs = out["obs"]
        self._reward = values[VALUE_ROW["reward"]]
        self._info_values = values[INFO_ROWS]
        self._terminated = flags[FLAG_ROW["terminated"]]
        self._truncated = flags[FLAG_ROW["truncated"]]
        self._stepped = flags[FLAG_ROW["stepped"]]
        self._cycle_mask = flags[FLAG_ROW["cycle"]]
        self._final_mask = flags[FLAG_ROW["final"]]
        all_copies = np.ones(self.num_envs, dtype=bool)
        all_copies.flags.writeable = False
        self._all_masks = dict.fromkeys(MASK_KEYS, all_copies)

    # Pickled by the batch's snapshot; the views are rebound to the new batch.
    def __getstate__(self) -> dict[str, Any]:
        return {key: value for key, value in self.__dict__.items() if key not in VIEWS}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        if self._batch is not None:
            self._bind_outputs()

    @property
    def num_threads(self) -> int:
        return int(open_batch(self, "num_threads").num_threads)

    @property
    def true_params(self) -> TrueParams:
        """The true plant parameters of each copy's current episode, one dict per copy."""
        return TrueParams(dict(p) for p in open_batch(self, "true_params").true_params())

    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        batch = open_batch(self, "reset()")
        mask = reset_mask(options, self.num_envs)
        seeds = seed_list(seed, self.num_envs)
        if seed is None and not self._seeded:
            seeds = list(entropy_seeds(self.num_envs))
        obs = batch.reset(seeds, None if mask is None else mask.tolist())
        self._seeded = True
        self._needs_reset = False
        return obs, {}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        batch = self._batch
        if batch is None or self.closed:
            open_batch(self, "step()")
        if self._needs_reset:
            raise ResetNeeded("Cannot call step() before reset(): call reset() first")
        if type(actions) is not np.ndarray or actions.dtype.kind != "f":
            actions = as_actions(actions, self.num_envs, batch.action_dim, batched=True)
        summary = batch.step_into(actions)
        values = self._info_values.copy()
        if summary.all_stepped and not (summary.any_cycle or summary.terminations or summary.any_final):
            # The common step: every copy stepped, nothing ended.
            info = dict(zip(STEP_INFO_KEYS, values))
            info.update(self._all_masks)
        elif self.autoreset_mode is AutoresetMode.SAME_STEP:
            done = self._final_mask.copy()
            info = step_info(self._out, values, ~done, summary)
            if summary.any_final:
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(done):
                    final_obs[i] = self._out["final_obs"][i].copy()
                info.update(final_obs=final_obs, _final_obs=done, final_info=step_info(self._out, values, done, summary), _final_info=done)
        else:
            info = step_info(self._out, values, self._stepped.copy(), summary)
        if not self.copy:
            return self._obs, self._reward, self._terminated, self._truncated, info
        obs, reward, terminated, truncated = batch.copied_outputs()
        return obs, reward, terminated, truncated, info

    def close_extras(self, **kwargs: Any) -> None:
        self._batch = None


#: Attributes of the vector environment that view the batch's arrays.
VIEWS = ("_out", "_obs", "_reward", "_info_values", "_terminated", "_truncated", "_stepped", "_cycle_mask", "_final_mask", "_all_masks")
#: Info keys of the masks of the step values.
MASK_KEYS = tuple(f"_{key}" for key in STEP_INFO_KEYS)


class TrueParams(list):  # type: ignore[type-arg]
    """A list of per-copy parameter dicts that can still be called, as
    ``true_params()`` was a method before fvvha-gym 0.2 (deprecated)."""

    def __call__(self) -> list[dict[str, float]]:
        warnings.warn(
            "ValveLiftVectorEnv.true_params is a property since fvvha-gym 0.2; calling it goes in 0.3",
            DeprecationWarning,
            stacklevel=2,
        )
        return list(self)


def step_info(out: Mapping[str, np.ndarray], values: np.ndarray, mask: np.ndarray, summary: Any) -> dict[str, Any]:
    """Gymnasium's dict-of-arrays info of a batch step for the copies in
    `mask`: the step values (a copy, one row per key of ``STEP_INFO_KEYS``),
    and the cycle metrics and terminations of the copies in `mask`
    (`summary`: the core's ``StepSummary`` of the step)."""
    info: dict[str, Any] = dict(zip(STEP_INFO_KEYS, values))
    info.update(dict.fromkeys(MASK_KEYS, mask))
    if summary.any_cycle:
        cycle_mask = out["flags"][FLAG_ROW["cycle"]] & mask
        if cycle_mask.any():
            # A metric a cycle could not measure (NaN from the core) is 0 with a False mask.
            cycle = out["cycle"]
            measured = cycle_mask[:, None] & ~np.isnan(cycle)
            metrics = np.where(measured, cycle, 0.0)
            info["cycle"] = {name: metrics[:, i] for i, name in enumerate(CYCLE_METRIC_NAMES)}
            info["cycle"].update({f"_{name}": measured[:, i] for i, name in enumerate(CYCLE_METRIC_NAMES)})
            info["_cycle"] = cycle_mask
    if summary.terminations is not None:
        reasons = np.array(summary.terminations, dtype=object)
        terminated = mask & np.array([r is not None for r in summary.terminations])
        if terminated.any():
            reasons[~terminated] = None
            info["termination_reason"] = reasons
            info["_termination_reason"] = terminated
            if summary.failures is not None:
                failed = terminated & np.array([f is not None for f in summary.failures])
                if failed.any():
                    info["failure"] = np.array([f if m else None for f, m in zip(summary.failures, failed)], dtype=object)
                    info["_failure"] = failed
    return info
