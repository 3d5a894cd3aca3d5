"""A stable-baselines3 ``VecEnv`` over the Rust batch (needs the ``sb3`` extra).

:func:`make_vec_env` returns it behind SB3's ``VecMonitor``, as SB3's own
``make_vec_env`` puts each copy behind a ``Monitor``: episode returns and
lengths go to ``info["episode"]`` at each episode's end and to the logs
(``rollout/ep_rew_mean``, ``rollout/ep_len_mean``); ``monitor=False`` leaves
it out.

SB3 resets an environment in the step that ends its episode: the returned
observation is the reset one, and ``info["terminal_observation"]`` holds the
last one; ``info["TimeLimit.truncated"]`` marks truncations. As in the
Gymnasium environments, stepping before the first ``reset()`` raises
``gymnasium.error.ResetNeeded`` and any use after ``close()``
``gymnasium.error.ClosedEnvironmentError``. ::

    from stable_baselines3 import SAC
    from fvvha_gym.sb3 import make_vec_env

    venv = make_vec_env("fvvha_gym/ValveLift-v3", n_envs=8, seed=0)
    SAC("MlpPolicy", venv, verbose=1).learn(10_000)  # logs rollout/ep_rew_mean

The copies are one batch, not Python environments: ``get_attr`` answers the
attributes of :data:`COPY_ATTRIBUTES` and ``env_method`` the methods of
:data:`COPY_METHODS`, one value per copy, and raises ``AttributeError``
naming those sets for anything else; nothing is settable (``set_attr``);
``env_is_wrapped`` is False for every copy (no Gymnasium wrapper: the step
limit is the batch's own, the episode statistics ``VecMonitor``'s).
"""

from __future__ import annotations

import dataclasses
import numbers
import os
from collections.abc import Iterable, Sequence
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import EnvSpec
from gymnasium.error import ClosedEnvironmentError, ResetNeeded
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.monitor import ResultsWriter
from stable_baselines3.common.vec_env import VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn

from . import DEFAULT_ENV_ID, _config
from ._errors import invalid_input
from .env import CYCLE_METRIC_NAMES, STEP_INFO_KEYS, ValveLiftEnv, as_actions, check_options
from .vector import ValveLiftVectorEnv, open_batch, validate_vector_params

#: What ``get_attr`` answers, one value per copy: ``true_params`` (the true
#: plant parameters of the copy's current episode), ``control_period`` [s]
#: (of the copy's nominal plant), ``observation_names``, and what every copy
#: shares: ``observation_space`` and ``action_space`` (one copy's),
#: ``render_mode`` (None), ``spec`` (the registered id's, with these
#: arguments; None for a :class:`RustVecEnv` made directly) and ``metadata``
#: (the single environment's, without render modes).
COPY_ATTRIBUTES = (
    "true_params",
    "control_period",
    "observation_names",
    "observation_space",
    "action_space",
    "render_mode",
    "spec",
    "metadata",
)
#: What ``env_method`` calls, one result per copy: ``true_params()`` and
#: ``get_wrapper_attr(name)`` (``get_attr(name)``, as Gymnasium's environments have it).
COPY_METHODS = ("true_params", "get_wrapper_attr")
#: The copies' ``metadata``: they do not render.
COPY_METADATA = {**ValveLiftEnv.metadata, "render_modes": []}


class RustVecEnv(VecEnv):
    """``num_envs`` environments of the given keyword arguments in one Rust
    batch, with SB3's same-step reset. ``max_episode_steps`` truncates like
    ``TimeLimit``; ``num_threads`` None uses every core; ``params_per_env``
    gives each copy its own nominal plant.

    :attr:`vector_env` is the batch as a Gymnasium vector environment
    (:class:`fvvha_gym.ValveLiftVectorEnv`, ``SAME_STEP`` autoreset), whose
    copies ``get_attr`` and ``env_method`` read."""

    def __init__(
        self,
        num_envs: int,
        max_episode_steps: int | None = None,
        num_threads: int | None = None,
        params_per_env: Sequence[Any] | None = None,
        **kwargs: Any,
    ) -> None:
        self.vector_env = ValveLiftVectorEnv(
            num_envs,
            max_episode_steps=max_episode_steps,
            num_threads=num_threads,
            params_per_env=params_per_env,
            autoreset_mode=AutoresetMode.SAME_STEP,
            **kwargs,
        )
        self.env_kwargs = dict(kwargs)
        self.max_episode_steps = max_episode_steps
        #: The registered id's spec with these arguments (:func:`make_vec_env` sets it): ``get_attr("spec")``.
        self.env_spec: EnvSpec | None = None
        n = self.vector_env.num_envs
        valve, params = kwargs.get("valve", "default"), kwargs.get("params")
        nominal = [_config.resolve_params(params if p is None else p, valve) for p in validate_vector_params(params_per_env, n)]
        self._control_periods = [1.0 / p["sample_rate"] for p in nominal]
        self._observation_names = tuple(open_batch(self.vector_env, "observation_names").observation_names)
        self.closed = False
        super().__init__(n, self.vector_env.single_observation_space, self.vector_env.single_action_space)
        self._actions: np.ndarray | None = None
        self._needs_reset = True

    def _open(self, operation: str) -> ValveLiftVectorEnv:
        if self.closed:
            raise ClosedEnvironmentError(f"{operation} on a closed {type(self).__name__}: make a new one")
        return self.vector_env

    def reset(self) -> VecEnvObs:
        vector_env = self._open("reset()")
        # SB3's set_options: each copy's reset takes them, as each single
        # environment does, and so refuses any (the environments take none).
        for options in self._options:
            check_options(options)
        # No seed given: the first reset draws fresh seeds, later ones continue
        # each copy's stream; a None among seeds continues that copy's.
        seeds = None if all(s is None for s in self._seeds) else cast(Sequence[int], list(self._seeds))
        obs, _ = vector_env.reset(seed=seeds)
        self._needs_reset = False
        self._actions = None
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._open("step_async()")
        if self._needs_reset:
            raise ResetNeeded("Cannot call step() before reset(): call reset() first")
        self._actions = as_actions(actions, self.num_envs, self.action_space.shape[0], batched=True)  # type: ignore[index]

    def step_wait(self) -> VecEnvStepReturn:
        vector_env = self._open("step_wait()")
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        obs, rewards, terminated, truncated, info = vector_env.step(self._actions)
        self._actions = None
        done = terminated | truncated
        infos = copy_infos(info, done)
        final_obs = info.get("final_obs")
        for i in np.flatnonzero(done).tolist():
            infos[i]["terminal_observation"] = final_obs[i]  # type: ignore[index]
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, np.asarray(rewards, dtype=np.float32), done, infos

    def close(self) -> None:
        if not self.closed:
            self.vector_env.close()
        self.closed = True
        self._actions = None

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        """SB3's indices (None: every copy; an int; an iterable of ints), negative
        ones counted from the end as in a list; IndexError beyond the copies."""
        n = self.num_envs
        if indices is None:
            return list(range(n))
        chosen = [indices] if isinstance(indices, (int, np.integer)) else list(indices)
        out: list[int] = []
        for i in chosen:
            if isinstance(i, bool) or not isinstance(i, numbers.Integral):
                raise TypeError(f"indices must be None, an int or an iterable of ints, got {i!r}")
            if not -n <= int(i) < n:
                raise IndexError(f"index {int(i)} is out of range for {n} environments")
            out.append(int(i) % n)
        return out

    def _per_copy(self, attr_name: str) -> list[Any]:
        """`attr_name` of every copy, in order."""
        n = self.num_envs
        if attr_name == "true_params":
            return [dict(p) for p in self._open("get_attr('true_params')").true_params]
        if attr_name == "control_period":
            return list(self._control_periods)
        if attr_name == "observation_names":
            return [self._observation_names] * n
        shared = {
            "observation_space": self.observation_space,
            "action_space": self.action_space,
            "render_mode": None,
            "spec": self.env_spec,
            "metadata": COPY_METADATA,
        }
        if attr_name in shared:
            return [shared[attr_name]] * n
        raise AttributeError(
            f"the copies of a Rust batch have no attribute {attr_name!r} for get_attr; "
            f"it answers {', '.join(COPY_ATTRIBUTES)} (and env_method calls {', '.join(COPY_METHODS)})"
        )

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """`attr_name` of each copy of `indices`: one of :data:`COPY_ATTRIBUTES`."""
        chosen = self._indices(indices)
        values = self._per_copy(attr_name)
        return [values[i] for i in chosen]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            f"the copies of a Rust batch have no settable attribute ({attr_name!r}): make a new one with other arguments"
        )

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any) -> list[Any]:
        """`method_name` called on each copy of `indices`: one of :data:`COPY_METHODS`."""
        chosen = self._indices(indices)
        if method_name == "get_wrapper_attr":
            if len(method_args) != 1 or method_kwargs:
                raise TypeError("get_wrapper_attr() takes one argument, the attribute's name")
            return self.get_attr(method_args[0], chosen)
        if method_name == "true_params":
            if method_args or method_kwargs:
                raise TypeError("true_params() takes no arguments")
            return self.get_attr("true_params", chosen)
        raise AttributeError(
            f"the copies of a Rust batch have no method {method_name!r} for env_method; "
            f"it calls {', '.join(COPY_METHODS)} (they reset and step together, through this VecEnv)"
        )

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """False for each copy of `indices`: no copy is behind a Gymnasium wrapper."""
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs


def copy_infos(info: dict[str, Any], done: np.ndarray) -> list[dict[str, Any]]:
    """SB3's list of per-copy info dicts of a ``SAME_STEP`` vector step's
    dict-of-arrays info: an ending copy's step is in ``final_info``."""
    infos: list[dict[str, Any]] = [{} for _ in range(len(done))]
    for source, mask in ((info, ~done), (info.get("final_info"), done)):
        copies = np.flatnonzero(mask).tolist()
        if source is None or not copies:
            continue
        columns = {key: source[key].tolist() for key in STEP_INFO_KEYS if key in source}
        for i in copies:
            for key, values in columns.items():
                infos[i][key] = values[i]
        if "cycle" in source:
            metrics, measured = source["cycle"], source["_cycle"]
            for i in copies:
                if measured[i]:
                    infos[i]["cycle"] = {
                        name: float(metrics[name][i]) if metrics[f"_{name}"][i] else None for name in CYCLE_METRIC_NAMES
                    }
        for key in ("termination_reason", "failure"):
            if key in source:
                for i in copies:
                    if source[f"_{key}"][i]:
                        infos[i][key] = source[key][i]
    return infos


def make_vec_env(
    env_id: str = DEFAULT_ENV_ID,
    n_envs: int = 8,
    seed: int | None = None,
    num_threads: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    params_per_env: Iterable[Any] | None = None,
    monitor: bool = True,
    monitor_dir: str | os.PathLike[str] | None = None,
) -> VecEnv:
    """A :class:`RustVecEnv` for a registered id (:data:`fvvha_gym.DEFAULT_ENV_ID`
    unless given): its keyword arguments and ``max_episode_steps``, updated
    by `env_kwargs`; seeded like SB3's ``make_vec_env`` (environment i gets
    seed + i). With `monitor` (the default) it is behind ``VecMonitor``,
    which records each episode's return and length in ``info["episode"]`` for
    SB3's logs (``ep_rew_mean``); attributes of the :class:`RustVecEnv` read
    through it. With `monitor_dir`, each copy's episodes also go to
    ``<monitor_dir>/<i>.monitor.csv``, the file SB3's ``Monitor`` writes for
    environment i of SB3's ``make_vec_env(monitor_dir=...)``
    (``stable_baselines3.common.monitor.load_results`` reads them)."""
    if monitor_dir is not None and not monitor:
        raise invalid_input("monitor_dir needs monitor=True", field="monitor_dir", value=str(monitor_dir), allowed="None when monitor=False")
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
    venv.env_spec = dataclasses.replace(spec, kwargs=dict(kwargs), max_episode_steps=steps)
    if seed is not None:
        venv.seed(seed)
    if not monitor:
        return venv
    return CopyMonitors(venv, monitor_dir, env_id) if monitor_dir is not None else VecMonitor(venv)


class CopyMonitors(VecMonitor):
    """``VecMonitor`` that also writes each copy's episodes to its own SB3
    monitor file, ``<monitor_dir>/<i>.monitor.csv`` (a JSON header with
    ``t_start`` and ``env_id``, then ``r,l,t`` per episode), as SB3's
    ``Monitor`` does for each environment of its ``make_vec_env``."""

    def __init__(self, venv: VecEnv, monitor_dir: str | os.PathLike[str], env_id: str) -> None:
        super().__init__(venv)
        os.makedirs(monitor_dir, exist_ok=True)
        header: dict[str, float | str] = {"t_start": self.t_start, "env_id": env_id}
        self.writers = [ResultsWriter(os.path.join(monitor_dir, str(i)), header=header) for i in range(venv.num_envs)]

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = super().step_wait()
        for i in np.flatnonzero(dones):
            # Rounded as SB3's Monitor rounds its rows.
            episode = infos[i]["episode"]
            self.writers[i].write_row({"r": round(float(episode["r"]), 6), "l": int(episode["l"]), "t": episode["t"]})
        return obs, rewards, dones, infos

    def close(self) -> None:
        for writer in self.writers:
            writer.close()
        super().close()
