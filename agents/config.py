"""Hyperparameter files, the run record written beside each model, and the
environments built from them. Trained agents load through
:func:`fvvha_gym.agents.load`, the package's one loader.

A hyperparameter file (``agents/hyperparams/<algo>.yml``) maps environment ids
(or ``default``) to one entry; an entry's keys are the project's own
(:data:`OWN_KEYS`) or keyword arguments of the algorithm's constructor, and
every value is plain YAML data: nothing is evaluated.
"""

from __future__ import annotations

import inspect
import json
import platform
import zipfile
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import stable_baselines3
import torch
import yaml
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

import fvvha_gym
from fvvha_gym._config import current_names
from fvvha_gym.agents import MODEL_FILE, NORMALIZATION_FILE, REPLAY_BUFFER_FILE, RUN_FILE, companion, run_folder_of
from fvvha_gym.sb3 import make_vec_env

from .constraint import constraints_from
from .errors import AgentError

ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"sac": SAC, "td3": TD3, "ppo": PPO}
HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
#: The named agent configurations (``--config``); entries starting with "_" are YAML anchors only.
CONFIGS_FILE = Path(__file__).parent / "configs.yml"

#: Keys of a hyperparameter entry that are not constructor arguments.
OWN_KEYS = {
    "n_timesteps": "default number of timesteps",
    "n_envs": "default number of parallel environments",
    "policy": "policy name (MlpPolicy)",
    "normalize": "true, false or VecNormalize keyword arguments",
    "env_kwargs": "environment keyword arguments, under those of the command line",
    "initial_action_scale": "factor on the initial weights of the action output (residuals start near zero)",
    "actor_warmup_steps": "environment steps over which only the critic learns (the actor and the entropy coefficient are held; off-policy algorithms)",
}
#: Constructor arguments the command sets itself.
RESERVED = {"self", "env", "policy", "verbose", "seed", "device", "tensorboard_log", "_init_setup_model"}
ACTIVATIONS: dict[str, type[torch.nn.Module]] = {
    "relu": torch.nn.ReLU,
    "tanh": torch.nn.Tanh,
    "elu": torch.nn.ELU,
    "leaky_relu": torch.nn.LeakyReLU,
}
NOISES = {"normal": NormalActionNoise, "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise}


def algorithm(name: str) -> type[BaseAlgorithm]:
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise AgentError(f"unknown algorithm {name!r}; choose one of {', '.join(ALGORITHMS)}") from None


def check_env_id(env_id: str) -> None:
    """Raises unless `env_id` is a registered fvvha_gym environment."""
    ours = sorted(key for key, spec in gym.registry.items() if str(spec.entry_point).startswith("fvvha_gym"))
    if env_id not in ours:
        raise AgentError(f"unknown environment id {env_id!r}; fvvha_gym ids: {', '.join(ours)}")


def load_hyperparams(
    algo: str, env_id: str, path: Path | None = None, overrides: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The entry for `env_id` (or ``default``) of `algo`'s hyperparameter file,
    updated by `overrides`, validated."""
    cls = algorithm(algo)
    path = path or HYPERPARAMS_DIR / f"{algo}.yml"
    table = _read_yaml(path)
    if not isinstance(table, Mapping):
        raise AgentError(f"{path}: expected a mapping of environment ids to hyperparameters")
    entry = table.get(env_id, table.get("default"))
    if entry is None:
        raise AgentError(f"{path}: no entry for {env_id!r} and no 'default' entry")
    if not isinstance(entry, Mapping):
        raise AgentError(f"{path}: the entry for {env_id!r} must be a mapping")
    entry = {**entry, **(overrides or {})}
    allowed = (set(inspect.signature(cls.__init__).parameters) - RESERVED) | set(OWN_KEYS)
    unknown = sorted(set(entry) - allowed)
    if unknown:
        raise AgentError(f"{path}: unknown hyperparameter(s) {', '.join(unknown)} for {algo}")
    return dict(entry)


def constructor_kwargs(hyperparams: Mapping[str, Any], action_dim: int) -> dict[str, Any]:
    """Hyperparameters -> keyword arguments of the algorithm's constructor."""
    kwargs = {key: value for key, value in hyperparams.items() if key not in OWN_KEYS}
    policy_kwargs = dict(kwargs.pop("policy_kwargs", None) or {})
    if "activation_fn" in policy_kwargs:
        name = policy_kwargs["activation_fn"]
        if name not in ACTIVATIONS:
            raise AgentError(f"policy_kwargs.activation_fn must be one of {', '.join(ACTIVATIONS)}, got {name!r}")
        policy_kwargs["activation_fn"] = ACTIVATIONS[name]
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    if "train_freq" in kwargs and isinstance(kwargs["train_freq"], list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    if "action_noise" in kwargs:
        noise = kwargs["action_noise"]
        if not isinstance(noise, Mapping) or noise.get("type") not in NOISES or set(noise) != {"type", "sigma"}:
            raise AgentError(f"action_noise must be {{type: {' | '.join(NOISES)}, sigma: number}}, got {noise!r}")
        kwargs["action_noise"] = NOISES[noise["type"]](
            mean=np.zeros(action_dim), sigma=float(noise["sigma"]) * np.ones(action_dim)
        )
    return kwargs


def normalization_kwargs(hyperparams: Mapping[str, Any]) -> dict[str, Any] | None:
    setting = hyperparams.get("normalize", False)
    if setting is False:
        return None
    if setting is True:
        return {}
    if not isinstance(setting, Mapping):
        raise AgentError(f"normalize must be true, false or a mapping, got {setting!r}")
    allowed = set(inspect.signature(VecNormalize.__init__).parameters) - {"self", "venv"}
    unknown = sorted(set(setting) - allowed)
    if unknown:
        raise AgentError(f"normalize: unknown VecNormalize argument(s) {', '.join(unknown)}")
    return dict(setting)


@dataclass(frozen=True)
class AgentConfig:
    """A named configuration of ``agents/configs.yml``: what one training command trains."""

    name: str
    algo: str
    env: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    override: dict[str, Any] = field(default_factory=dict)
    timesteps: int | None = None
    description: str = ""
    #: The constraint's settings (:class:`agents.constraint.Constraint`), or a
    #: list of them on different parts of the cost, if any.
    constraint: dict[str, Any] | list[dict[str, Any]] | None = None


def _read_yaml(path: Path) -> Any:
    try:
        return yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise AgentError(f"{path}: malformed YAML{where}: {getattr(error, 'problem', error)}") from None


def load_configs(path: Path | None = None) -> dict[str, AgentConfig]:
    """Every configuration of the file (default ``agents/configs.yml``), validated."""
    path = path or CONFIGS_FILE
    table = _read_yaml(path)
    if not isinstance(table, Mapping):
        raise AgentError(f"{path}: expected a mapping of configuration names to settings")
    allowed = {f.name for f in AgentConfig.__dataclass_fields__.values()} - {"name"}
    configs = {}
    for name, entry in table.items():
        if str(name).startswith("_"):
            continue
        if not isinstance(entry, Mapping):
            raise AgentError(f"{path}: configuration {name!r} must be a mapping")
        unknown = sorted(set(entry) - allowed)
        if unknown:
            raise AgentError(f"{path}: configuration {name!r} has unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(allowed))}")
        missing = sorted({"algo", "env"} - set(entry))
        if missing:
            raise AgentError(f"{path}: configuration {name!r} lacks {', '.join(missing)}")
        for key in ("env_kwargs", "override"):
            if not isinstance(entry.get(key) or {}, Mapping):
                raise AgentError(f"{path}: configuration {name!r}: {key} must be a mapping")
        timesteps = entry.get("timesteps")
        if timesteps is not None and (not isinstance(timesteps, int) or isinstance(timesteps, bool) or timesteps < 1):
            raise AgentError(f"{path}: configuration {name!r}: timesteps must be a positive integer, got {timesteps!r}")
        constraint = entry.get("constraint")
        if constraint is not None:
            constraints = constraints_from(constraint, f"{path}: configuration {name!r}")
            constraint = constraints[0] if len(constraints) == 1 else constraints
        config = AgentConfig(
            constraint=constraint,
            name=str(name),
            algo=str(entry["algo"]),
            env=str(entry["env"]),
            env_kwargs=dict(entry.get("env_kwargs") or {}),
            override=dict(entry.get("override") or {}),
            timesteps=timesteps,
            description=str(entry.get("description", "")),
        )
        algorithm(config.algo)
        check_env_id(config.env)
        configs[config.name] = config
    return configs


def agent_config(name: str, path: Path | None = None) -> AgentConfig:
    configs = load_configs(path)
    if name not in configs:
        raise AgentError(f"unknown configuration {name!r}; {path or CONFIGS_FILE} has {', '.join(configs)}")
    return configs[name]


@dataclass
class RunRecord:
    """Everything needed to rebuild and reload a training run (``run.json``)."""

    algo: str
    env_id: str
    env_kwargs: dict[str, Any]
    hyperparams: dict[str, Any]
    seed: int
    n_envs: int
    timesteps: int
    num_threads: int | None = None
    #: The configuration of agents/configs.yml the run was started from, if any.
    config: str | None = None
    status: str = "running"
    num_timesteps: int = 0
    wall_seconds: float = 0.0
    command: list[str] = field(default_factory=list)
    resumed_with: list[list[str]] = field(default_factory=list)
    #: The constraint (settings and the multiplier reached), or a list of them, if any.
    constraint: dict[str, Any] | list[dict[str, Any]] | None = None
    #: Environment seeds from SeedSequence streams (runs recorded before them: seed + offsets).
    seed_streams: bool = False
    versions: dict[str, str] = field(default_factory=dict)

    def save(self, folder: Path) -> None:
        self.versions = {
            "python": platform.python_version(),
            "fvvha_gym": getattr(fvvha_gym, "__version__", "unknown"),
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
            "gymnasium": gym.__version__,
        }
        (folder / RUN_FILE).write_text(json.dumps(asdict(self), indent=2) + "\n")

    @classmethod
    def load(cls, folder: Path) -> RunRecord:
        path = folder / RUN_FILE
        if not path.is_file():
            raise AgentError(f"{path}: no run record (is {folder} a training output folder?)")
        try:
            record = cls(**json.loads(path.read_text()))
            # Records of earlier releases may use the old argument names; they read as the new ones.
            record.env_kwargs = current_names(record.env_kwargs, warn=False)
        except (json.JSONDecodeError, TypeError, ValueError) as error:
            raise AgentError(f"{path}: not a valid run record: {error}") from None
        return record


def make_env(
    env_id: str,
    env_kwargs: Mapping[str, Any],
    n_envs: int,
    seed: int,
    num_threads: int | None = None,
) -> VecEnv:
    """The Rust batch of `n_envs` copies behind SB3's episode statistics
    (``make_vec_env``'s ``VecMonitor``)."""
    check_env_id(env_id)
    try:
        return make_vec_env(env_id, n_envs=n_envs, seed=seed, num_threads=num_threads, env_kwargs=dict(env_kwargs))
    except (TypeError, ValueError) as error:
        raise AgentError(f"environment arguments {dict(env_kwargs)}: {error}") from None


def parse_pairs(option: str, pairs: list[str]) -> dict[str, Any]:
    """``key=value`` pairs; a value is read as JSON where it parses (numbers,
    lists, mappings, true/false/null), else as a string."""
    kwargs: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key:
            raise AgentError(f"{option}: expected key=value, got {pair!r}")
        try:
            kwargs[key] = json.loads(text)
        except json.JSONDecodeError:
            kwargs[key] = text
    return kwargs


def model_path_of(path: Path) -> Path:
    """A model file, or a run folder -> its ``model.zip``."""
    path = Path(path)
    if path.is_dir():
        path = path / MODEL_FILE
    if not path.is_file():
        raise AgentError(f"{path}: no such model file")
    return path


def load_model(algo: str, model_file: Path, **kwargs: Any) -> BaseAlgorithm:
    """A saved model of algorithm `algo`, with a clear error if it is not one."""
    try:
        return algorithm(algo).load(model_file, device="cpu", **kwargs)
    except (ValueError, KeyError, OSError, zipfile.BadZipFile) as error:
        raise AgentError(f"{model_file}: cannot load a {algo} model: {error}") from None
