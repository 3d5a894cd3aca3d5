"""The SB3 adapter (``fvvha_gym.sb3``): episode statistics behind VecMonitor,
per-copy attributes and methods, and SB3's VecEnv answers."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize, is_vecenv_wrapped

import fvvha_gym
from fvvha_gym.sb3 import COPY_ATTRIBUTES, COPY_METHODS, RustVecEnv, make_vec_env

ID = "fvvha_gym/ValveLift-v2"
#: One 1200 r/min cycle in 20 steps of 250 ticks.
QUICK = {"cycles": 1, "decimation": 250}
EPISODE = 20
RANDOMIZED = {"randomize": fvvha_gym.RANDOMIZATION_V2, **QUICK}


def run_episode(venv: Any) -> tuple[list[float], list[dict[str, Any]]]:
    """Zero actions until the first episode ends: each step's rewards of copy 0, the last infos."""
    venv.reset()
    rewards = []
    for _ in range(EPISODE):
        _, reward, dones, infos = venv.step(np.zeros((venv.num_envs, 1), np.float32))
        rewards.append(float(reward[0]))
        if dones.any():
            break
    assert dones.all()
    return rewards, infos


def test_make_vec_env_records_episode_statistics_through_vec_monitor() -> None:
    venv = make_vec_env(ID, n_envs=2, seed=0, env_kwargs=QUICK)
    assert isinstance(venv, VecMonitor) and isinstance(venv.venv, RustVecEnv) and is_vecenv_wrapped(venv, VecMonitor)
    rewards, infos = run_episode(venv)
    assert len(rewards) == EPISODE
    episode = infos[0]["episode"]
    assert episode["l"] == EPISODE and episode["r"] == pytest.approx(sum(rewards), rel=1e-5)
    assert "terminal_observation" in infos[0] and infos[0]["TimeLimit.truncated"] is True


def test_sb3_logs_episode_returns_of_make_vec_env() -> None:
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", make_vec_env(ID, n_envs=2, seed=0, env_kwargs=QUICK), n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=64)
    # What rollout/ep_rew_mean averages.
    assert len(model.ep_info_buffer) >= 2 and all(info["l"] == EPISODE for info in model.ep_info_buffer)


def test_monitor_false_returns_the_bare_batch() -> None:
    venv = make_vec_env(ID, n_envs=2, seed=0, env_kwargs=QUICK, monitor=False)
    assert type(venv) is RustVecEnv
    _, infos = run_episode(venv)
    assert "episode" not in infos[0] and "terminal_observation" in infos[0]


def test_the_infos_are_those_of_the_single_environment() -> None:
    venv = RustVecEnv(2, **RANDOMIZED)
    venv.seed(5)
    venv.reset()
    single = fvvha_gym.ValveLiftEnv(**RANDOMIZED)
    single.reset(seed=5)
    for _ in range(EPISODE):
        _, rewards, dones, infos = venv.step(np.zeros((2, 1), np.float32))
        _, reward, terminated, truncated, info = single.step(np.zeros(1, np.float32))
        assert rewards[0] == np.float32(reward) and dones[0] == (terminated or truncated)
        assert {key: value for key, value in infos[0].items() if key not in ("terminal_observation", "TimeLimit.truncated")} == info
    assert dones.all() and set(infos[0]["cycle"]) == set(fvvha_gym.CYCLE_METRIC_NAMES)


def test_a_termination_names_its_reason_and_is_no_truncation() -> None:
    venv = RustVecEnv(2, baseline="none", max_lift_error_mm=0.5, **QUICK)
    venv.seed(0)
    venv.reset()
    for _ in range(EPISODE):
        _, _, dones, infos = venv.step(np.ones((2, 1), np.float32))
        if dones.any():
            break
    assert infos[0]["termination_reason"] == "lift_error" and infos[0]["TimeLimit.truncated"] is False


def test_get_attr_answers_per_copy() -> None:
    venv = make_vec_env(ID, n_envs=3, seed=0, env_kwargs=RANDOMIZED)
    venv.reset()
    params = venv.get_attr("true_params")
    assert len(params) == 3 and params[0]["m"] != params[1]["m"] != params[2]["m"]
    assert venv.get_attr("true_params", 1) == [params[1]] == venv.get_attr("true_params", [-2])
    assert venv.get_attr("true_params", np.array([2, 0])) == [params[2], params[0]]
    inner = venv.unwrapped.vector_env.true_params
    assert params == (inner() if callable(inner) and not isinstance(inner, list) else inner)
    single = gym.make(ID, **RANDOMIZED)
    assert venv.get_attr("control_period") == [single.unwrapped.control_period] * 3
    assert venv.get_attr("observation_names", [0]) == [single.unwrapped.observation_names]
    assert venv.get_attr("observation_space") == [single.observation_space] * 3
    assert venv.get_attr("action_space", 2) == [single.action_space]
    assert venv.get_attr("render_mode") == [None] * 3
    (spec,) = venv.get_attr("spec", 0)
    assert (spec.id, spec.max_episode_steps) == (ID, gym.spec(ID).max_episode_steps)
    assert spec.kwargs == {**gym.spec(ID).kwargs, **RANDOMIZED}
    assert venv.get_attr("metadata", 0)[0]["render_modes"] == []
    assert RustVecEnv(1, **QUICK).get_attr("spec") == [None]


def test_true_params_reads_the_vector_env_s_property_without_calling_it() -> None:
    venv = RustVecEnv(2, **RANDOMIZED)
    venv.seed(1)
    venv.reset()
    # Calling it, as before fvvha-gym 0.2, warns (an error here).
    assert venv.get_attr("true_params") == [dict(p) for p in venv.vector_env.true_params]


def test_each_copy_has_its_own_nominal_control_period() -> None:
    rate = fvvha_gym.valve_params()["sample_rate"]
    venv = RustVecEnv(2, params_per_env=[{}, {"sample_rate": rate / 2}], **QUICK)
    assert venv.get_attr("control_period") == [1 / rate, 2 / rate]


def test_env_method_calls_the_per_copy_methods_through_wrappers() -> None:
    venv = VecNormalize(make_vec_env(ID, n_envs=2, seed=3, env_kwargs=RANDOMIZED))
    venv.reset()
    params = venv.get_attr("true_params")
    assert venv.env_method("true_params") == params and venv.env_method("true_params", indices=1) == [params[1]]
    assert venv.env_method("get_wrapper_attr", "true_params", indices=[0]) == [params[0]]
    assert venv.has_attr("true_params") and not venv.has_attr("np_random")
    assert venv.env_is_wrapped(Monitor) == [False, False] and venv.env_is_wrapped(gym.Wrapper, indices=1) == [False]


def test_anything_else_raises_naming_what_is_answered() -> None:
    venv = RustVecEnv(2, **QUICK)
    for name in ("np_random", "unwrapped", "num_threads"):
        with pytest.raises(AttributeError, match=rf"no attribute '{name}'.*{', '.join(COPY_ATTRIBUTES)}"):
            venv.get_attr(name)
    for name in ("reset", "render", "compute_reward"):
        with pytest.raises(AttributeError, match=rf"no method '{name}'.*{', '.join(COPY_METHODS)}"):
            venv.env_method(name)
    with pytest.raises(AttributeError, match="no settable attribute"):
        venv.set_attr("render_mode", "rgb_array")
    with pytest.raises(TypeError, match="no arguments"):
        venv.env_method("true_params", 1)
    with pytest.raises(IndexError, match="out of range for 2"):
        venv.get_attr("true_params", 2)
    with pytest.raises(IndexError, match="out of range"):
        venv.env_is_wrapped(Monitor, indices=[-3])
    venv.close()
    with pytest.raises(gym.error.ClosedEnvironmentError, match="closed RustVecEnv"):
        venv.get_attr("true_params")


def test_monitor_dir_writes_the_monitor_files_of_sb3_s_make_vec_env(tmp_path: Any) -> None:
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.monitor import load_results

    ours = make_vec_env(ID, n_envs=2, seed=4, env_kwargs=QUICK, monitor_dir=tmp_path / "ours")
    theirs = sb3_make_vec_env(ID, n_envs=2, seed=4, env_kwargs=QUICK, monitor_dir=str(tmp_path / "theirs"))
    for venv in (ours, theirs):
        venv.reset()
        for _ in range(3 * EPISODE):
            venv.step(np.zeros((2, 1), np.float32))
        venv.close()
    names = sorted(p.name for p in (tmp_path / "ours").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "theirs").iterdir()) == ["0.monitor.csv", "1.monitor.csv"]
    # load_results reads every monitor file of a folder.
    mine, sb3s = (load_results(str(tmp_path / side)) for side in ("ours", "theirs"))
    assert list(mine.columns) == list(sb3s.columns)
    assert len(mine) == len(sb3s) == 6, "three episodes of each copy"
    assert sorted(mine["l"]) == sorted(sb3s["l"])
    np.testing.assert_allclose(sorted(mine["r"]), sorted(sb3s["r"]), rtol=1e-5)
    with pytest.raises(ValueError, match="monitor_dir"):
        make_vec_env(ID, n_envs=2, monitor=False, monitor_dir=tmp_path / "none")


def test_reset_applies_set_options_as_sb3_s_own_vec_env_does() -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    ours = RustVecEnv(2, **QUICK)
    theirs = DummyVecEnv([lambda: gym.make(ID, **QUICK)] * 2)
    for venv in (ours, theirs):
        venv.set_options({"lift_mm": 8.0})
        with pytest.raises(ValueError, match="options") as refused:
            venv.reset()
        assert refused.value.field == "options"  # type: ignore[attr-defined]
    # Options are for one reset each; without them the reset goes through.
    ours.set_options(None)
    ours.reset()
