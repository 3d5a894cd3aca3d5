"""Loading a trained agent from its run folder in one call.

A run folder is what ``python -m agents.train`` writes and what each
shipped agent of ``agents/results/`` is: ``model.zip`` (the stable-baselines3
model at the end of training), ``vecnormalize.pkl`` (its
observation-normalization statistics), ``run.json`` (algorithm, environment
id and arguments) and, where training selected a checkpoint on its
validation set, ``best/`` (that model, its statistics and
``selection.json``): the model the folder ships::

    from fvvha_gym.agents import load

    agent = load("agents/results/v2/gains/seed0")
    env = agent.make_env()
    obs, info = env.reset(seed=0)
    action = agent.predict(obs)

The environment package itself needs only numpy and gymnasium;
stable-baselines3 (the ``sb3`` extra) is imported when :func:`load` is
called. This is the one loader: the project's own commands (evaluation,
export) load agents through it too.

``vecnormalize.pkl`` is a pickle, and unpickling runs code: load run folders
from sources you trust only. The exported policy file
(``policy.safetensors``, :class:`fvvha_gym.NativePolicy`) holds data only.
"""

from __future__ import annotations

import json
import warnings
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, replace
from os import PathLike
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ._config import current_names

RUN_FILE = "run.json"
MODEL_FILE = "model.zip"
NORMALIZATION_FILE = "vecnormalize.pkl"
REPLAY_BUFFER_FILE = "replay_buffer.pkl"
#: The entries of ``run.json`` that loading needs.
RECORD_KEYS = ("algo", "env_id", "env_kwargs", "hyperparams")


class RunFolderError(ValueError):
    """A run folder that cannot be loaded: a file missing or unreadable."""


@dataclass(frozen=True)
class Agent:
    """A trained agent with the observation normalization it was trained with.

    ``predict`` takes raw observations of :meth:`make_env`'s environment (one,
    or a batch as rows) and returns deterministic actions in [-1, 1].
    """

    model: Any
    normalization: Any
    algo: str
    env_id: str
    env_kwargs: Mapping[str, Any]
    #: The whole run record (``run.json``): hyperparameters, seed, step counts, versions.
    record: Mapping[str, Any]

    def predict(self, obs: Any, deterministic: bool = True) -> np.ndarray:
        raw = np.asarray(obs, dtype=np.float32)
        normalized = raw if self.normalization is None else self.normalization.normalize_obs(raw)
        action, _ = self.model.predict(normalized, deterministic=deterministic)
        return np.asarray(action, dtype=np.float32)

    def make_env(self, **overrides: Any) -> gym.Env:
        """The environment the agent was trained on (its id and recorded
        arguments), with `overrides` on top (e.g. ``scenario="transient-lift"``,
        ``render_mode="rgb_array"``)."""
        with warnings.catch_warnings():
            # The shipped agents were trained on -v0, -v1 and -v2 ids; an older
            # agent asks for its own version deliberately, so the newer-version notice is noise.
            warnings.filterwarnings("ignore", message=r".*is out of date\. You should consider upgrading")
            return gym.make(self.env_id, **{**self.env_kwargs, **current_names(overrides)})


def _algorithms() -> dict[str, Any]:
    try:
        from stable_baselines3 import PPO, SAC, TD3
    except ImportError as error:
        raise ImportError("loading an agent needs stable-baselines3: pip install 'fvvha-gym[sb3]'") from error
    return {"sac": SAC, "td3": TD3, "ppo": PPO}


def _read_record(folder: Path) -> dict[str, Any]:
    path = folder / RUN_FILE
    if not path.is_file():
        raise RunFolderError(f"{folder}: no {RUN_FILE}; a run folder holds {MODEL_FILE}, {NORMALIZATION_FILE} and {RUN_FILE}")
    try:
        record = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise RunFolderError(f"{path}: not a run record (JSONDecodeError: {error})") from None
    missing = [key for key in RECORD_KEYS if not isinstance(record, dict) or key not in record]
    if missing:
        raise RunFolderError(f"{path}: not a run record (missing {', '.join(missing)})")
    if not isinstance(record["env_kwargs"], dict):
        raise RunFolderError(f"{path}: not a run record (env_kwargs is not a mapping)")
    # Records of earlier releases may use the old argument names; they read as the new ones, silently.
    record["env_kwargs"] = current_names(record["env_kwargs"], warn=False)
    return record


def companion(model_file: Path, kind: str) -> Path:
    """The normalization statistics (`kind` "vecnormalize") or replay buffer
    ("replay_buffer") saved with a model: beside ``model.zip`` as
    ``vecnormalize.pkl``, or with a checkpoint ``<prefix>_<steps>_steps.zip``
    as ``<prefix>_<kind>_<steps>_steps.pkl``."""
    name = model_file.stem
    prefix, sep, steps = name.rpartition("_steps")[0].rpartition("_")
    if sep and steps.isdigit() and name.endswith("_steps"):
        return model_file.with_name(f"{prefix}_{kind}_{steps}_steps.pkl")
    return model_file.with_name(NORMALIZATION_FILE if kind == "vecnormalize" else REPLAY_BUFFER_FILE)


def run_folder_of(model_file: Path) -> Path:
    """The run folder of a model file: its own folder, or for a checkpoint the one above."""
    for folder in (model_file.parent, model_file.parent.parent):
        if (folder / RUN_FILE).is_file():
            return folder
    raise RunFolderError(f"{model_file}: no {RUN_FILE} in its folder or the one above")


def _trained_without_normalization(record: Mapping[str, Any]) -> bool:
    return record["hyperparams"].get("normalize", False) is False


#: The folder of the model a run selected on validation, and its record.
SELECTED_FOLDER = "best"
SELECTION_FILE = "selection.json"


def shipped_model_file(folder: Path) -> Path:
    """The model a run folder ships: the one selected on validation
    (``best/model.zip``, with ``best/selection.json``) where training made a
    selection, else ``model.zip``."""
    selected = folder / SELECTED_FOLDER
    return selected / MODEL_FILE if (selected / SELECTION_FILE).is_file() else folder / MODEL_FILE


def load(path: str | PathLike[str]) -> Agent:
    """The agent of a run folder (the model it ships, :func:`shipped_model_file`)
    or of a model file (``model.zip``, ``best/model.zip`` or a checkpoint
    ``<prefix>_<steps>_steps.zip`` of its ``checkpoints/`` folder): the
    model, the normalization statistics saved with it and the recorded
    environment.

    Raises :class:`RunFolderError` when the path, ``run.json`` or the model
    is missing, or when the statistics are missing for a run trained with
    normalization (its policy fed raw observations acts on the wrong scale).
    The statistics are a pickle: load only run folders you trust.
    """
    path = Path(path)
    if path.is_dir():
        folder, model_file = path, shipped_model_file(path)
        record = _read_record(folder)
        if not model_file.is_file():
            raise RunFolderError(f"{folder}: no {model_file.relative_to(folder)}")
    elif path.suffix == ".zip":
        if not path.is_file():
            raise RunFolderError(f"{path}: no such model file")
        folder, model_file = run_folder_of(path), path
        record = _read_record(folder)
    else:
        raise RunFolderError(f"{path}: no such run folder")
    algorithms = _algorithms()
    if record["algo"] not in algorithms:
        raise RunFolderError(f"{folder / RUN_FILE}: unknown algorithm {record['algo']!r}; expected one of {', '.join(algorithms)}")
    statistics = companion(model_file, "vecnormalize")
    if not statistics.is_file() and not _trained_without_normalization(record):
        raise RunFolderError(
            f"{folder}: no {statistics.name}; this agent was trained on normalized observations "
            f"and acts on the wrong scale without its statistics (copy {NORMALIZATION_FILE} from the training output)"
        )
    try:
        model = algorithms[record["algo"]].load(model_file, device="cpu")
    except (ValueError, KeyError, OSError, zipfile.BadZipFile) as error:
        raise RunFolderError(f"{model_file}: cannot load a {record['algo']} model: {error}") from None
    agent = Agent(model, None, record["algo"], record["env_id"], dict(record["env_kwargs"]), record)
    if not statistics.is_file():
        return agent
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    # The statistics are checked against the spaces of one copy of the recorded environment.
    normalization = VecNormalize.load(str(statistics), DummyVecEnv([agent.make_env]))
    normalization.training = False
    return replace(agent, normalization=normalization)


__all__ = [
    "MODEL_FILE",
    "NORMALIZATION_FILE",
    "REPLAY_BUFFER_FILE",
    "RUN_FILE",
    "SELECTED_FOLDER",
    "SELECTION_FILE",
    "Agent",
    "RunFolderError",
    "companion",
    "load",
    "run_folder_of",
    "shipped_model_file",
]
