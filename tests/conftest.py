"""Shared helpers of the Python tests."""

from __future__ import annotations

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
