"""The Rust-batched vector environment and the SB3 adapter: equivalence with
single environments, autoreset semantics, threads, per-copy plants, training."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import fvvha_gym
from conftest import SHORT
from fvvha_gym.sb3 import RustVecEnv, make_vec_env

RANDOMIZED = {"scenario": "random", "randomize": fvvha_gym.DEFAULT_RANDOMIZATION, **SHORT}
# At 120 r/min one cycle would be 2000 steps of 25 ticks; a step limit ends episodes sooner.
STEP_LIMIT = 150


def single_next_step_rollout(
    seed: int, actions: np.ndarray, env_id: str = "fvvha_gym/ValveLift-v1", **kwargs: Any
) -> dict[str, np.ndarray]:
    """One single environment stepped with Gymnasium's NEXT_STEP autoreset done by hand."""
    env = gym.make(env_id, max_episode_steps=STEP_LIMIT, **kwargs)
    obs, _ = env.reset(seed=seed)
    out: dict[str, list[Any]] = {"obs": [obs], "reward": [], "terminated": [], "truncated": []}
    needs_reset = False
    for action in actions:
        if needs_reset:
            obs, reward, terminated, truncated = env.reset()[0], 0.0, False, False
        else:
            obs, reward, terminated, truncated, _ = env.step(action)
        needs_reset = terminated or truncated
        for key, value in (("obs", obs), ("reward", reward), ("terminated", terminated), ("truncated", truncated)):
            out[key].append(value)
    return {key: np.array(value) for key, value in out.items()}


def test_make_vec_returns_the_rust_batch_with_autoreset_metadata() -> None:
    vec = gym.make_vec("fvvha_gym/ValveLift-v1", num_envs=64)
    assert isinstance(vec, fvvha_gym.ValveLiftVectorEnv)
    assert vec.num_envs == 64 and vec.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    obs, info = vec.reset(seed=0)
    assert obs.shape == (64, 16) and obs.dtype == np.float32 and vec.observation_space.contains(obs)
    assert vec.action_space.shape == (64, 1)


# -v1 ticks each copy alone (RK4); -v2's copies are stepped together, their
# plants' ROS2 substeps four to a SIMD instruction.
@pytest.mark.parametrize("env_id", ["fvvha_gym/ValveLift-v1", "fvvha_gym/ValveLift-v2"])
def test_vector_copies_step_exactly_like_single_environments(env_id: str, rng: np.random.Generator) -> None:
    n, steps, seed = 6, 400, 21
    actions = rng.uniform(-1, 1, (steps, n, 1))
    vec = gym.make_vec(env_id, num_envs=n, max_episode_steps=STEP_LIMIT, **RANDOMIZED)
    obs, _ = vec.reset(seed=seed)
    got: dict[str, list[Any]] = {"obs": [obs], "reward": [], "terminated": [], "truncated": []}
    for a in actions:
        obs, reward, terminated, truncated, _ = vec.step(a)
        for key, value in (("obs", obs), ("reward", reward), ("terminated", terminated), ("truncated", truncated)):
            got[key].append(value)
    stacked = {key: np.array(value) for key, value in got.items()}
    assert stacked["truncated"].sum() >= n * 2, "the rollout crosses several episode ends"
    for i in range(n):
        single = single_next_step_rollout(seed + i, actions[:, i], env_id, **RANDOMIZED)
        for key in single:
            np.testing.assert_array_equal(stacked[key][:, i], single[key], err_msg=f"env {i}, {key}")


def test_next_step_autoreset_and_info_masks() -> None:
    vec = fvvha_gym.ValveLiftVectorEnv(num_envs=2, max_episode_steps=3, **SHORT)
    first, _ = vec.reset(seed=0)
    for _ in range(2):
        vec.step(np.zeros((2, 1)))
    obs, reward, terminated, truncated, info = vec.step(np.zeros((2, 1)))
    assert truncated.all() and not terminated.any()
    assert info["_tracking"].all()
    obs, reward, terminated, truncated, info = vec.step(np.ones((2, 1)))  # the reset step ignores the action
    np.testing.assert_array_equal(obs, first)
    assert (reward == 0).all() and not terminated.any() and not truncated.any()
    assert not info["_tracking"].any()


def test_same_step_autoreset_returns_the_reset_observation_and_the_final_one() -> None:
    vec = fvvha_gym.ValveLiftVectorEnv(num_envs=2, max_episode_steps=3, autoreset_mode=AutoresetMode.SAME_STEP, **SHORT)
    assert vec.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    single = gym.make("fvvha_gym/ValveLift-v1", max_episode_steps=3, **SHORT)
    vec.reset(seed=0)
    single.reset(seed=0)
    for _ in range(3):
        obs, reward, terminated, truncated, info = vec.step(np.zeros((2, 1)))
        last, single_reward, *_ , single_info = single.step(np.zeros(1))
    assert truncated.all() and reward[0] == single_reward
    np.testing.assert_array_equal(info["final_obs"][0], last)
    np.testing.assert_array_equal(obs[0], single.reset()[0])
    assert info["_final_obs"].all() and info["final_info"]["_tracking"].all()
    assert info["final_info"]["tracking"][0] == single_info["tracking"]
    assert not info["_tracking"].any(), "the step's own info belongs to the final info"
    with pytest.raises(ValueError, match="autoreset_mode"):
        fvvha_gym.ValveLiftVectorEnv(num_envs=2, autoreset_mode="sometimes")


def test_cycle_metrics_arrive_as_masked_arrays() -> None:
    vec = fvvha_gym.ValveLiftVectorEnv(num_envs=2, **SHORT)
    vec.reset(seed=0)
    for _ in range(200):
        *_, info = vec.step(np.zeros((2, 1)))
    assert info["_cycle"].all()
    # The first cycle, before the delay measurement acts: 2.58 mm (measured); 1.2x that.
    assert (info["cycle"]["max_abs_error"] < 3.1e-3).all() and info["cycle"]["_rms_error"].all()


@pytest.mark.parametrize("env_id", ["fvvha_gym/ValveLift-v1", "fvvha_gym/ValveLift-v2"])
def test_thread_count_does_not_change_results_and_copies_get_their_own_plants(env_id: str) -> None:
    n = 12  # batches below 4 environments per thread run on the calling thread
    results = []
    for threads in (1, 2):
        vec = gym.make_vec(env_id, num_envs=n, num_threads=threads, **RANDOMIZED)
        assert vec.num_threads == threads
        vec.reset(seed=4)
        masses = [p["m"] for p in vec.true_params]
        out = [vec.step(np.full((n, 1), 0.3))[0] for _ in range(50)]
        results.append((masses, np.array(out)))
    assert results[0][0] == results[1][0] and len(set(results[0][0])) == n
    np.testing.assert_array_equal(results[0][1], results[1][1])


def test_params_per_env_gives_each_copy_its_nominal_plant() -> None:
    vec = fvvha_gym.ValveLiftVectorEnv(num_envs=2, params_per_env=[{"m": 0.15}, {"m": 0.19}])
    vec.reset(seed=0)
    assert [p["m"] for p in vec.true_params] == [0.15, 0.19]


def test_sb3_adapter_resets_on_the_same_step_with_the_terminal_observation() -> None:
    venv = RustVecEnv(2, max_episode_steps=5, **SHORT)
    single = gym.make("fvvha_gym/ValveLift-v1", max_episode_steps=5, **SHORT)
    venv.seed(9)
    reset_obs = venv.reset()
    np.testing.assert_array_equal(reset_obs[0], single.reset(seed=9)[0])
    for step in range(5):
        venv.step_async(np.zeros((2, 1), np.float32))
        obs, rewards, dones, infos = venv.step_wait()
        expected, reward, *_ = single.step(np.zeros(1, np.float32))
        assert rewards.dtype == np.float32 and rewards[0] == np.float32(reward)
    assert dones.all()
    np.testing.assert_array_equal(infos[0]["terminal_observation"], expected)
    assert infos[0]["TimeLimit.truncated"] is True
    np.testing.assert_array_equal(obs[0], single.reset()[0])


@pytest.mark.parametrize("algo", ["PPO", "SAC"])
def test_sb3_trains_saves_and_reloads_a_model_on_the_adapter(algo: str, tmp_path: Any) -> None:
    import stable_baselines3
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(make_vec_env("fvvha_gym/ValveLift-v1", n_envs=4, seed=0, env_kwargs=SHORT))
    cls = getattr(stable_baselines3, algo)
    extra = {"n_steps": 32, "batch_size": 64} if algo == "PPO" else {"learning_starts": 50, "batch_size": 32}
    model = cls("MlpPolicy", venv, seed=0, device="cpu", **extra)
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    model.save(tmp_path / "model")
    action, _ = cls.load(tmp_path / "model", device="cpu").predict(venv.reset(), deterministic=True)
    assert action.shape == (4, 1)


def test_sb3_subprocess_vector_env_runs_the_pickled_environments() -> None:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    # The workers start fresh interpreters: the "module:" prefix makes them import fvvha_gym (which registers the ids).
    env_fns = [lambda: gym.make("fvvha_gym:fvvha_gym/ValveLift-v1", **SHORT) for _ in range(2)]
    venv = SubprocVecEnv(env_fns)
    try:
        venv.seed(3)
        obs = venv.reset()
        obs, rewards, dones, infos = venv.step(np.zeros((2, 1), np.float32))
        assert obs.shape == (2, 16) and np.isfinite(rewards).all() and "tracking" in infos[0]
    finally:
        venv.close()


def test_vector_env_needs_a_reset_before_stepping_and_refuses_use_after_close() -> None:
    vec = gym.make_vec("fvvha_gym/ValveLift-v1", num_envs=2, **SHORT)
    with pytest.raises(gym.error.ResetNeeded, match="reset"):
        vec.step(np.zeros((2, 1)))
    vec.reset(seed=0)
    obs, *_ = vec.step(np.zeros((2, 1)))
    assert np.isfinite(obs).all()
    vec.close()
    vec.close()  # closing twice is harmless
    for use in (lambda: vec.step(np.zeros((2, 1))), lambda: vec.reset(seed=0), lambda: vec.true_params):
        with pytest.raises(gym.error.ClosedEnvironmentError, match="closed"):
            use()


def test_sb3_adapter_needs_a_reset_before_stepping_and_refuses_use_after_close() -> None:
    venv = make_vec_env("fvvha_gym/ValveLift-v1", n_envs=2, seed=0, env_kwargs=SHORT)
    for step in (lambda: venv.step(np.zeros((2, 1), np.float32)), lambda: venv.step_async(np.zeros((2, 1)))):
        with pytest.raises(gym.error.ResetNeeded, match="reset"):
            step()
    venv.reset()
    obs, rewards, *_ = venv.step(np.zeros((2, 1), np.float32))
    assert np.isfinite(obs).all() and np.isfinite(rewards).all()
    venv.step_async(np.zeros((2, 1), np.float32))
    venv.close()
    for use in (venv.step_wait, venv.reset, lambda: venv.step(np.zeros((2, 1), np.float32))):
        with pytest.raises(gym.error.ClosedEnvironmentError, match="closed"):
            use()
