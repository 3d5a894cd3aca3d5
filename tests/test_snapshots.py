"""Pickling and deepcopy by snapshot: no replay, no files read, and a copy
continues exactly as the original."""

from __future__ import annotations

import copy
import pickle
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import fvvha_gym
from fvvha_gym import _core
from fvvha_gym.vector import ValveLiftVectorEnv


def continue_both(a, b, steps: int, batched: bool = False) -> None:
    for step in range(steps):
        action = np.full((2, 1) if batched else (1,), 0.2 * np.sin(step), dtype=np.float32)
        x, y = a.step(action), b.step(action)
        for u, v in zip(x[:4], y[:4]):
            np.testing.assert_array_equal(u, v)
        assert x[4].keys() == y[4].keys()


def test_a_pickled_environment_continues_as_the_original_at_any_step() -> None:
    env = gym.make("fvvha_gym/ValveLiftRandomized-v2").unwrapped
    env.reset(seed=4)
    sizes = []
    for steps in (10, 3000):
        while env._steps < steps:
            env.step(np.full(1, 0.1, dtype=np.float32))
        data = pickle.dumps(env)
        sizes.append(len(data))
        continue_both(pickle.loads(data), env, 200)
        continue_both(copy.deepcopy(env), env, 200)
    # No action log: the state is the same size whatever the episode's length.
    assert abs(sizes[1] - sizes[0]) < 0.02 * sizes[0], sizes


@pytest.mark.source_tree
def test_unpickling_reads_no_files(tmp_path: Path) -> None:
    params = tmp_path / "plant.toml"
    params.write_text("m = 0.2\n")
    gains = tmp_path / "gains.toml"
    gains.write_text((Path(__file__).parents[1] / "crates/plant/gains/default-valve.toml").read_text())
    env = fvvha_gym.ValveLiftEnv(params=str(params), gains=str(gains))
    env.reset(seed=0)
    continue_both(env, fvvha_gym.ValveLiftEnv(params=str(params), gains=str(gains)), 0)
    for _ in range(50):
        env.step(np.zeros(1, dtype=np.float32))
    data = pickle.dumps(env)
    params.unlink()
    gains.unlink()
    restored = pickle.loads(data)
    assert restored.true_params["m"] == 0.2
    continue_both(restored, env, 100)


def test_a_vector_environment_pickles_and_copies_with_its_autoreset_state() -> None:
    env = ValveLiftVectorEnv(num_envs=2, scenario="random", cycles=1, decimation=50)
    env.reset(seed=[1, 2])
    for step in range(120):  # across the first episodes' ends
        env.step(np.full((2, 1), 0.1, dtype=np.float32))
        if step in (10, 97):
            continue_both(pickle.loads(pickle.dumps(env)), copy.deepcopy(env), 60, batched=True)
    restored = pickle.loads(pickle.dumps(env))
    continue_both(restored, env, 150, batched=True)


def test_a_damaged_snapshot_is_refused_by_name() -> None:
    env = fvvha_gym.ValveLiftEnv()
    env.reset(seed=0)
    restore, (snapshots, *rest) = env._batch.__reduce__()
    damaged = bytearray(snapshots[0])
    damaged[-5] ^= 0xFF
    with pytest.raises(_core.SnapshotError, match="digest"):
        restore([bytes(damaged)], *rest)
    with pytest.raises(_core.SnapshotError, match="truncated"):
        restore([snapshots[0][:30]], *rest)
    with pytest.raises(_core.SnapshotError, match="not a task snapshot"):
        restore([b"pickle me"], *rest)
