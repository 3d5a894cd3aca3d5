"""Shared helpers of the Python tests."""

from __future__ import annotations

import shutil
import sys
import tempfile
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
def logs_in_the_session_directories(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """stable-baselines3 writes each model's logs to ``$SB3_LOGDIR`` or, unset,
    to a new ``SB3-<date>`` folder of the system temp directory, and Ray its
    sessions to ``$RAY_TMPDIR/ray`` or ``/tmp/ray``; the tests' go to their own
    temporary directories (and the subprocesses they start inherit them).
    Ray's gets a short path of its own, removed at the end: its socket paths
    must stay within the 107 bytes of a Unix socket address."""
    ray_dir = tempfile.mkdtemp(prefix="fvvha-ray-")
    try:
        with pytest.MonkeyPatch.context() as patch:
            patch.setenv("SB3_LOGDIR", str(tmp_path_factory.mktemp("sb3-logs")))
            patch.setenv("RAY_TMPDIR", ray_dir)
            yield
    finally:
        shutil.rmtree(ray_dir, ignore_errors=True)
