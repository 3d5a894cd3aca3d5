"""A numerical failure ends its episode with a finite, configurable penalty
that SB3's reward normalization and replay buffers take like any reward."""

from __future__ import annotations

import numpy as np
import pytest

import fvvha_gym

#: A chamber C of 1e-9 m^3 fed through the open valve: RK4 x8 diverges within
#: a few steps (a pressure mode of 1e7 1/s and more; ROS2 would not).
FAILING = {
    "params": {"v_c": 1e-9},
    "baseline": "none",
    "max_lift_error_mm": 1e6,
    "residual_scale": 10.0,
    "decimation": 10,
    "integrator": "rk4",
    "substeps": 8,
}


def failing_step(env: fvvha_gym.ValveLiftEnv) -> tuple[float, dict]:
    env.reset(seed=0)
    for _ in range(100):
        _, reward, terminated, truncated, info = env.step(np.ones(1, dtype=np.float32))
        if terminated:
            return reward, info
    raise AssertionError("the episode did not fail")


@pytest.mark.parametrize(("weights", "penalty"), [(None, fvvha_gym.DEFAULT_FAILURE_PENALTY), ({"failure_penalty": 50.0}, 50.0)])
def test_a_failing_step_has_a_finite_documented_penalty(weights, penalty) -> None:
    reward, info = failing_step(fvvha_gym.ValveLiftEnv(**FAILING, reward_weights=weights))
    assert info["termination_reason"] == "numerical_failure" and "non-finite" in info["failure"]
    assert info["failure_penalty"] == -penalty
    terms = [info[key] for key in ("tracking", "effort", "landing", "failure_penalty")]
    assert reward == pytest.approx(sum(terms))
    assert all(np.isfinite(np.float32(value)) for value in [reward, *terms])


def test_a_failing_step_passes_through_vecnormalize_and_a_sac_replay_buffer() -> None:
    pytest.importorskip("stable_baselines3")
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import VecNormalize

    from fvvha_gym.sb3 import make_vec_env

    venv = VecNormalize(make_vec_env("fvvha_gym/ValveLift-v2", n_envs=2, env_kwargs=FAILING), norm_reward=True)
    model = SAC("MlpPolicy", venv, buffer_size=500, learning_starts=16, batch_size=16, seed=0, device="cpu")
    model.learn(total_timesteps=64)
    buffer = model.replay_buffer
    stored = slice(0, buffer.pos)
    assert buffer.dones[stored].sum() >= 2, "failed episodes reached the buffer"
    assert np.isfinite(buffer.rewards[stored]).all() and np.isfinite(buffer.observations[stored]).all()
    assert np.isfinite(venv.ret_rms.var).all() and np.isfinite(venv.obs_rms.var).all()
    assert all(torch.isfinite(p).all() for p in model.critic.parameters()), "the critic trained on finite targets"
