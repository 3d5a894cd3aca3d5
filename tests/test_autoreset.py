"""The vector environment's autoreset modes and reset mask against Gymnasium's
``SyncVectorEnv``, and all-or-nothing steps and resets."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import fvvha_gym
from fvvha_gym import _core
from fvvha_gym.vector import ValveLiftVectorEnv

#: Short episodes of different lengths (random cycles, one cycle each).
SHORT = {"scenario": "random", "cycles": 1, "decimation": 50}
N = 3


def actions(step: int) -> np.ndarray:
    return np.array([[0.3 * np.sin(0.1 * step + i)] for i in range(N)], dtype=np.float32)


def test_disabled_autoreset_with_a_reset_mask_matches_sync_vector_env() -> None:
    ours = ValveLiftVectorEnv(num_envs=N, autoreset_mode=AutoresetMode.DISABLED, **SHORT)
    theirs = SyncVectorEnv([lambda: fvvha_gym.ValveLiftEnv(**SHORT) for _ in range(N)], autoreset_mode=AutoresetMode.DISABLED)
    obs_a, _ = ours.reset(seed=5)
    obs_b, _ = theirs.reset(seed=5)
    np.testing.assert_array_equal(obs_a, obs_b)
    resets = 0
    for step in range(400):
        a = ours.step(actions(step))
        b = theirs.step(actions(step))
        for x, y in zip(a[:4], b[:4]):
            np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(a[4]["tracking"], b[4]["tracking"])
        done = a[2] | a[3]
        if done.any():
            resets += 1
            obs_a, _ = ours.reset(options={"reset_mask": done})
            obs_b, _ = theirs.reset(options={"reset_mask": done})
            np.testing.assert_array_equal(obs_a, obs_b)
    assert resets >= 3, "episodes of different lengths ended and were reset by mask"


def test_a_copy_whose_episode_ended_is_left_alone_until_it_is_reset() -> None:
    env = ValveLiftVectorEnv(num_envs=N, autoreset_mode=AutoresetMode.DISABLED, **SHORT)
    env.reset(seed=1)
    ended = np.zeros(N, dtype=bool)
    step = 0
    while not ended.any():
        obs, reward, terminated, truncated, info = env.step(actions(step))
        ended = terminated | truncated
        step += 1
    final = obs[ended].copy()
    obs, reward, terminated, truncated, info = env.step(actions(step))
    np.testing.assert_array_equal(obs[ended], final)
    assert (reward[ended] == 0).all() and not (terminated | truncated)[ended].any()
    assert not info["_tracking"][ended].any() and info["_tracking"][~ended].all()
    # The copies still running continue as in a batch without the ended ones.
    assert env._batch.ended == ended.tolist()


def test_a_reset_mask_resets_only_its_copies_and_is_checked_like_gymnasiums() -> None:
    env = ValveLiftVectorEnv(num_envs=N, autoreset_mode=AutoresetMode.DISABLED, **SHORT)
    first, _ = env.reset(seed=[10, 11, 12])
    moved, *_ = env.step(actions(0))
    mask = np.array([False, True, False])
    obs, _ = env.reset(seed=[None, 11, None], options={"reset_mask": mask})
    np.testing.assert_array_equal(obs[1], first[1])
    np.testing.assert_array_equal(obs[~mask], moved[~mask])
    with pytest.raises(TypeError, match="numpy array"):
        env.reset(options={"reset_mask": [True, False, False]})
    with pytest.raises(_core.InvalidInputError, match="shape") as shape:
        env.reset(options={"reset_mask": np.ones(2, dtype=bool)})
    assert shape.value.field == "reset_mask"
    with pytest.raises(TypeError, match="dtype"):
        env.reset(options={"reset_mask": np.ones(N, dtype=int)})
    with pytest.raises(_core.InvalidInputError, match="at least one True"):
        env.reset(options={"reset_mask": np.zeros(N, dtype=bool)})
    with pytest.raises(_core.InvalidInputError) as unknown:
        env.reset(options={"seeds": 3})
    assert unknown.value.field == "options"


def test_make_vec_takes_the_disabled_mode() -> None:
    env = gym.make_vec("fvvha_gym/ValveLift-v2", num_envs=2, autoreset_mode=AutoresetMode.DISABLED)
    assert env.unwrapped.metadata["autoreset_mode"] is AutoresetMode.DISABLED
    env.reset(seed=0)
    env.step(np.zeros((2, 1), dtype=np.float32))


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED])
def test_a_rejected_step_or_reset_leaves_every_copy_as_it_was(mode: AutoresetMode) -> None:
    env, twin = (ValveLiftVectorEnv(num_envs=N, autoreset_mode=mode, **SHORT) for _ in range(2))
    env.reset(seed=3)
    twin.reset(seed=3)
    for step in range(150):  # past the first episode ends
        bad = actions(step).copy()
        bad[step % N, 0] = np.nan
        with pytest.raises(_core.InvalidInputError) as error:
            env.step(bad)
        assert error.value.field == f"action[{step % N}]" and np.isnan(error.value.value)
        with pytest.raises(_core.InvalidInputError):
            env.step(np.zeros((N + 1, 1)))
        with pytest.raises(ValueError):
            env.reset(seed=[1, 2, -3])
        a, b = env.step(actions(step)), twin.step(actions(step))
        for x, y in zip(a[:4], b[:4]):
            np.testing.assert_array_equal(x, y)
        done = a[2] | a[3]
        if mode is AutoresetMode.DISABLED and done.any():
            env.reset(options={"reset_mask": done})
            twin.reset(options={"reset_mask": done})


def test_an_infeasible_corner_of_the_randomization_is_refused_when_the_environment_is_made() -> None:
    with pytest.raises(_core.InvalidInputError, match="infeasible") as error:
        gym.make("fvvha_gym/ValveLiftRandom-v2", randomize={"x_max": (1.0, 1.3), "stroke_end": (0.8, 1.0)})
    assert error.value.fields == ("randomize.x_max", "randomize.stroke_end")
    assert error.value.value == "stroke_end x 0.8, x_max x 1.3"
    env = gym.make("fvvha_gym/ValveLiftRandom-v2", randomize={"x_max": (1.0, 1.1), "stroke_end": (0.95, 1.0)})
    for seed in range(20):
        env.reset(seed=seed)
