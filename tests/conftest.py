"""Shared helpers of the Python tests."""

from __future__ import annotations

import sys
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import fvvha_gym  # noqa: F401  (registers the ids)

#: Short episodes (one 1200 r/min cycle = 500 steps) so tests cross episode ends quickly.
SHORT = {"cycles": 1, "decimation": 25}  # 200 steps per episode


def rollout(env: gym.Env, seed: int, actions: np.ndarray) -> dict[str, list[Any]]:
    """Steps `env` from reset(seed) through `actions`, resetting (seed stream continued) after each end."""
    obs, _ = env.reset(seed=seed)
    out: dict[str, list[Any]] = {"obs": [obs], "reward": [], "terminated": [], "truncated": []}
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action)
        for key, value in (("reward", reward), ("terminated", terminated), ("truncated", truncated)):
            out[key].append(value)
        if terminated or truncated:
            obs, _ = env.reset()
        out["obs"].append(obs)
    return out


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(2026)


@pytest.fixture(autouse=True)
def close_figures() -> Any:
    """Closes every pyplot figure a test leaves open: pyplot keeps them for
    the whole session, and more than 20 open figures raise a warning (an error here)."""
    yield
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot is not None:
        pyplot.close("all")


@pytest.fixture(autouse=True, scope="session")
def sb3_logs_in_the_session_directory(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """stable-baselines3 writes each model's logs to ``$SB3_LOGDIR`` or, unset,
    to a new ``SB3-<date>`` folder of the system temp directory; the tests'
    go to their own temporary directory (and the subprocesses they start inherit it)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("SB3_LOGDIR", str(tmp_path_factory.mktemp("sb3-logs")))
        yield
