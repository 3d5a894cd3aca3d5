"""The landing cost in ``info["cost"]``, the per-cycle tracking normalization,
and the true spool position in ``info``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import fvvha_gym
from fvvha_gym import InvalidInputError
from fvvha_gym.vector import ValveLiftVectorEnv

ID = "fvvha_gym/ValveLift-v2"


def episode(**kwargs: Any) -> dict[str, Any]:
    """A zero-residual episode: its per-step terms, cost, landings and observations."""
    steps = fvvha_gym.episode_steps(**{**fvvha_gym.VARIANTS[ID], **kwargs})
    env = gym.make(ID, max_episode_steps=steps, **kwargs)
    obs, _ = env.reset(seed=3)
    out: dict[str, Any] = {"tracking": [], "reward": [], "cost": [], "obs": [obs], "landings": [], "spool": [], "cycle_ends": []}
    while True:
        obs, reward, terminated, truncated, info = env.step(np.zeros(1, np.float32))
        out["tracking"].append(info["tracking"])
        out["reward"].append(reward)
        out["cost"].append(info["cost"])
        out["spool"].append(info["spool"])
        out["obs"].append(obs)
        if "cycle" in info and info["cycle"]["seating_velocity"] is not None:
            out["landings"].append(info["cycle"]["seating_velocity"])
            out["cycle_ends"].append(len(out["cost"]))
        if terminated or truncated:
            return {k: np.asarray(v) for k, v in out.items()}


def test_the_cost_is_each_landings_excess_over_the_limit() -> None:
    free = episode(landing_speed_limit=0.0, cycles=3)
    assert len(free["landings"]) >= 2
    # With a limit of 0 every landing (bounces too) costs its whole speed on
    # its step; a cycle's hardest landing is its costliest step.
    starts = [0, *free["cycle_ends"][:-1]]
    for start, end, hardest in zip(starts, free["cycle_ends"], free["landings"]):
        assert free["cost"][start:end].max() == pytest.approx(hardest, rel=1e-12)
    assert free["cost"].sum() >= sum(free["landings"]) - 1e-12
    limit = 0.5 * min(free["landings"])
    half = episode(landing_speed_limit=limit, cycles=3)
    costly = free["cost"] > limit
    np.testing.assert_allclose(half["cost"][costly], free["cost"][costly] - limit, rtol=1e-12)
    assert np.all(half["cost"][~costly] == 0.0)
    above = episode(landing_speed_limit=float(free["cost"].max()) + 0.01, cycles=3)
    assert above["cost"].sum() == 0.0
    # The cost is not part of the reward: trajectories and rewards are those of the default.
    default = episode(cycles=3)
    for run in (free, half, above):
        np.testing.assert_array_equal(run["reward"], default["reward"])
        np.testing.assert_array_equal(run["obs"], default["obs"])


@pytest.mark.parametrize("rpm", [120.0, 600.0, 1200.0])
def test_per_cycle_tracking_scales_each_step_to_a_1200_rpm_cycle(rpm: float) -> None:
    per_step = episode(engine_speed_rpm=rpm)
    per_cycle = episode(engine_speed_rpm=rpm, tracking_normalization="cycle")
    np.testing.assert_array_equal(per_cycle["obs"], per_step["obs"])
    np.testing.assert_allclose(per_cycle["tracking"], per_step["tracking"] * rpm / 1200.0, rtol=1e-12, atol=0)
    # Per cycle, a cycle's tracking terms sum to its mean squared error times 500 steps at any speed.
    steps_per_cycle = round(120.0 / rpm / (10 * 20e-6))
    assert len(per_step["tracking"]) >= steps_per_cycle
    mean_per_step = per_step["tracking"][:steps_per_cycle].mean()
    assert per_cycle["tracking"][:steps_per_cycle].sum() == pytest.approx(500 * mean_per_step, rel=1e-9)


def test_the_vector_env_carries_the_cost_and_the_options() -> None:
    env = ValveLiftVectorEnv(num_envs=2, landing_speed_limit=0.0, tracking_normalization="cycle", **fvvha_gym.VARIANTS[ID])
    env.reset(seed=3)
    total = np.zeros(2)
    for _ in range(600):
        _, _, _, _, info = env.step(np.zeros((2, 1), np.float32))
        total += info["cost"]
    assert np.all(total > 0)
    single = episode(landing_speed_limit=0.0, tracking_normalization="cycle")
    assert total[0] == pytest.approx(single["cost"][:600].sum(), rel=1e-12)


def test_the_spool_in_info_is_the_true_one_the_native_trajectory_records() -> None:
    run = episode(cycles=1)
    # The same episode run whole in Rust: the ticks that end each agent step.
    native = fvvha_gym.simulate(**{**fvvha_gym.VARIANTS[ID], "cycles": 1}, seed=3, record_every=1)
    true_spool = native.trajectory["spool"][9::10]
    np.testing.assert_array_equal(run["spool"], true_spool[: len(run["spool"])])
    # Observation 10 is the measurement: noisy and quantized, near the true spool but not it.
    measured = run["obs"][1:, 10] * 10.0
    assert not np.array_equal(measured, run["spool"])
    assert np.abs(measured - run["spool"]).mean() < 0.1


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"landing_speed_limit": -0.1}, "landing_speed_limit"),
        ({"landing_speed_limit": float("nan")}, "landing_speed_limit"),
        ({"landing_speed_limit": 1e3}, "landing_speed_limit"),
        ({"tracking_normalization": "episode"}, "tracking_normalization"),
    ],
)
def test_bad_options_are_refused_by_name(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(InvalidInputError) as raised:
        gym.make(ID, **kwargs)
    assert raised.value.field == field
