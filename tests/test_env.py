"""The single environment: checkers, determinism, episode end, info, rendering, pickling."""

from __future__ import annotations

import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import fvvha_gym
from conftest import rollout


@pytest.mark.parametrize("env_id", list(fvvha_gym.VARIANTS))
def test_gymnasium_checker_passes_on_every_registered_id(env_id: str) -> None:
    # pytest turns every warning into an error (pyproject), so "passes" means
    # "with no warnings" but Gymnasium's own on an older version.
    if env_id.endswith("-v0"):
        with pytest.warns(DeprecationWarning, match="out of date"):
            env = gym.make(env_id, render_mode="rgb_array")
    else:
        env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped)
    assert env.spec is not None and env.spec.max_episode_steps is not None


@pytest.mark.parametrize("action_mode", ["residual", "gains", "residual+gains"])
def test_sb3_checker_passes(action_mode: str) -> None:
    sb3_check_env(fvvha_gym.ValveLiftEnv(action_mode=action_mode), warn=True)


def test_registration_works_without_an_explicit_import() -> None:
    code = "import gymnasium, sys; e = gymnasium.make('fvvha_gym:fvvha_gym/ValveLift-v1'); e.reset(seed=0); print(e.spec.id)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "fvvha_gym/ValveLift-v1"
    # Tools with a --gym-packages option (rl-zoo3) import the package by name, then make the id.
    code = "import importlib, gymnasium; importlib.import_module('fvvha_gym'); gymnasium.make('fvvha_gym/ValveLiftGains-v1')"
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("env_id", ["fvvha_gym/ValveLiftRandomized-v1", "fvvha_gym/ValveLiftResidualGains-v1"])
def test_same_seed_and_actions_give_identical_trajectories(env_id: str, rng: np.random.Generator) -> None:
    actions = rng.uniform(-1, 1, size=(300, gym.make(env_id).action_space.shape[0])).astype(np.float32)
    kwargs = {"sensor_noise": {"lift": 2e-6, "p_c": 2e4}}
    a = rollout(gym.make(env_id, **kwargs), 11, actions)
    b = rollout(gym.make(env_id, **kwargs), 11, actions)
    c = rollout(gym.make(env_id, **kwargs), 12, actions)
    np.testing.assert_array_equal(np.array(a["obs"]), np.array(b["obs"]))
    assert a["reward"] == b["reward"]
    assert not np.array_equal(np.array(a["obs"]), np.array(c["obs"])), "another seed draws another episode"


def test_reset_without_seed_continues_the_seed_stream() -> None:
    env = fvvha_gym.ValveLiftEnv(scenario="random", randomize=fvvha_gym.DEFAULT_RANDOMIZATION)
    env.reset(seed=3)
    first = env.true_params
    env.reset()
    second = env.true_params
    env.reset(seed=3)
    assert env.true_params == first
    env.reset()
    assert env.true_params == second != first


def test_episode_truncates_after_its_cycles_with_python_types_and_per_cycle_metrics() -> None:
    env = gym.make("fvvha_gym/ValveLift-v1")
    env.reset(seed=0)
    steps, cycles = 0, []
    while True:
        obs, reward, terminated, truncated, info = env.step(np.zeros(1, np.float32))
        steps += 1
        assert type(reward) is float and type(terminated) is bool and type(truncated) is bool
        assert np.isclose(reward, info["tracking"] + info["effort"] + info["landing"])
        if "cycle" in info:
            cycles.append(info["cycle"])
        if terminated or truncated:
            break
    assert (steps, terminated, truncated) == (1000, False, True)
    assert [c["cycle"] for c in cycles] == [0.0, 1.0]
    # Zero residual = BIF alone: the settled cycle of the paper's case 1 with the matched gains.
    # (simulate defaults to the newest id's setup; the environment's own
    # defaults are -v1's plant, valve and gains.)
    assert cycles[1] == fvvha_gym.simulate("bif", cycles=2, seed=0, **fvvha_gym.VARIANTS["fvvha_gym/ValveLift-v1"]).cycles[1]
    # Measured: 1.31 mm and 0.34 m/s; the bounds are 1.2x those.
    assert 0 < cycles[1]["max_abs_error"] < 1.6e-3 and 0 < cycles[1]["seating_velocity"] < 0.41
    assert set(fvvha_gym.CYCLE_METRIC_NAMES) == set(cycles[1])


def test_pure_rl_terminates_on_the_lift_error_bound_with_finite_observations() -> None:
    env = fvvha_gym.ValveLiftEnv(baseline="none", max_lift_error_mm=3.0)
    env.reset(seed=0)
    for _ in range(1000):
        obs, reward, terminated, truncated, info = env.step(np.array([-1.0]))
        assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        if terminated:
            break
    assert terminated and not truncated
    assert info["termination_reason"] == "lift_error"
    assert abs(info["lift"] - info["reference"]) > 3e-3


def test_residual_moves_the_valve_and_gain_actions_appear_in_the_observation() -> None:
    env = fvvha_gym.ValveLiftEnv(action_mode="residual+gains", residual_scale=5.0)
    env.reset(seed=0)
    for _ in range(60):  # until the opening ramp
        obs, *_ = env.step(np.zeros(5))
    plain = env.step(np.zeros(5))[4]["command"]
    env.reset(seed=0)
    for _ in range(60):
        obs, *_ = env.step(np.zeros(5))
    action = np.array([0.5, 1.0, -1.0, 0.25, 0.0])
    obs, _, _, _, info = env.step(action)
    assert info["command"] != plain
    assert env.observation_names[-4:] == ("gain_k1", "gain_k2", "gain_kvs", "gain_kvc")
    np.testing.assert_allclose(obs[-4:], action[1:])


def test_observations_are_fresh_arrays() -> None:
    env = fvvha_gym.ValveLiftEnv()
    first, _ = env.reset(seed=0)
    second = env.step(np.zeros(1))[0]
    third = env.step(np.zeros(1))[0]
    assert not np.shares_memory(first, second) and not np.shares_memory(second, third)
    snapshot = second.copy()
    third[:] = 99.0
    np.testing.assert_array_equal(second, snapshot)


def test_pickling_mid_episode_continues_identically(rng: np.random.Generator) -> None:
    env = fvvha_gym.ValveLiftEnv(scenario="random", randomize=fvvha_gym.DEFAULT_RANDOMIZATION)
    env.reset(seed=5)
    env.reset()  # the second episode of seed 5
    for action in rng.uniform(-1, 1, (40, 1)):
        env.step(action)
    copy = pickle.loads(pickle.dumps(env))
    assert copy.true_params == env.true_params
    for action in rng.uniform(-1, 1, (40, 1)):
        a, b = env.step(action), copy.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
    np.testing.assert_array_equal(env.reset()[0], copy.reset()[0])
    assert env.true_params == copy.true_params


def test_render_draws_the_current_cycle() -> None:
    env = fvvha_gym.ValveLiftEnv(render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(150):
        env.step(np.zeros(1))
    image = env.render()
    assert image is not None and image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3
    assert image.std() > 10, "the figure has content"
    env.close()


def test_episode_steps_gives_the_time_limit_for_other_arguments() -> None:
    kwargs = {"decimation": 4, "cycles": 3, "engine_speed_rpm": 600.0}
    steps = fvvha_gym.episode_steps(**kwargs)
    assert steps == 3 * 10_000 // 4  # 0.2 s cycles of 10 000 ticks
    env = gym.make("fvvha_gym/ValveLift-v1", max_episode_steps=steps, **kwargs)
    env.reset(seed=0)
    for step in range(1, steps + 1):
        *_, terminated, truncated, _ = env.step(np.zeros(1, np.float32))
        if truncated or terminated:
            break
    assert (step, truncated) == (steps, True)


def test_a_nominal_share_of_randomized_episodes_keeps_the_nominal_plant() -> None:
    def masses(**kwargs: object) -> list[float]:
        env = gym.make("fvvha_gym/ValveLiftRandomized-v1", **kwargs)
        env.reset(seed=11)
        out = [env.unwrapped.true_params["m"]]
        for _ in range(59):
            env.reset()
            out.append(env.unwrapped.true_params["m"])
        return out

    nominal = fvvha_gym.valve_params("default")["m"]
    share = masses(nominal_share=0.5)
    assert share == masses(nominal_share=0.5), "which episodes are nominal follows from the seed"
    assert 15 <= sum(m == nominal for m in share) <= 45
    assert not any(m == nominal for m in masses())
    with pytest.raises(ValueError, match="nominal_share"):
        gym.make("fvvha_gym/ValveLiftRandomized-v1", nominal_share=1.5)
    with pytest.raises(TypeError, match="nominal_share"):
        gym.make("fvvha_gym/ValveLiftRandomized-v1", nominal_share="half")


def test_the_rosenbrock_integrator_tracks_as_rk4_does_at_two_substeps() -> None:
    # One cycle's largest error moves by several % between integrators (RK4 x8
    # and x32 differ by 1 % on cycle 3); over cycles 2-5 it settles.
    fine = fvvha_gym.simulate("bif", cycles=5, substeps=32)
    ros2 = fvvha_gym.simulate("bif", cycles=5, integrator="ros2", substeps=2)
    for metric in ("max_abs_error", "rms_error"):
        worst = [max(c[metric] for c in run.cycles[1:]) for run in (fine, ros2)]
        assert abs(worst[1] - worst[0]) <= 0.02 * worst[0], (metric, worst)
    assert ros2.termination is None and np.isfinite(ros2.trajectory["p_c"]).all()
