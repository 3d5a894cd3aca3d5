"""The ``-v3`` ids: ``-v2``'s plant, sensors, estimator and integrator with
the valve-event spec in the reward and the cost, and the extended
observation; a hover above the seat scores worse than BIF and fails the
spec; the check run's constraint budget is one BIF meets."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import yaml
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import fvvha_gym

ROOT = Path(__file__).resolve().parent.parent
V3_IDS = [env_id for env_id in fvvha_gym.VARIANTS if env_id.endswith("-v3")]
PLANT_AND_SENSORS = ("valve", "gains", "sensor_noise", "estimator", "seat_logic", "integrator", "substeps", "residual_scale", "randomize", "scenario", "action_mode")


def test_every_variant_has_a_v3_id_on_v2_s_plant_with_the_spec_in_reward_and_cost() -> None:
    assert len(V3_IDS) == 8 and fvvha_gym.DEFAULT_ENV_ID == "fvvha_gym/ValveLift-v3"
    for v3_id in V3_IDS:
        v2, v3 = fvvha_gym.VARIANTS[v3_id.replace("-v3", "-v2")], fvvha_gym.VARIANTS[v3_id]
        assert {k: v2.get(k) for k in PLANT_AND_SENSORS} == {k: v3.get(k) for k in PLANT_AND_SENSORS}
        assert v3["observation"] == "extended" and v3["tracking_normalization"] == "cycle"
        assert v3["reward_weights"] == {"landing": fvvha_gym.LANDING_WEIGHT_V3, "closing": fvvha_gym.CLOSING_WEIGHT_V3}
        assert v3["late_closing_cost_weight"] == fvvha_gym.LATE_CLOSING_COST_WEIGHT_V3 > 0.0


def test_v2_warns_that_v3_exists_and_v3_does_not() -> None:
    with pytest.warns(DeprecationWarning, match="ValveLift-v2 is out of date"):
        gym.make("fvvha_gym/ValveLift-v2").close()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym.make("fvvha_gym/ValveLift-v3").close()


def test_the_extended_observation_is_named_documented_and_bounded() -> None:
    env = gym.make(fvvha_gym.DEFAULT_ENV_ID)
    names = env.unwrapped.observation_names
    extended = ("estimated_lift", "estimated_velocity", "estimated_p_b", "estimated_p_d", "reference_closed_time", "previous_error", "previous_error_5deg", "previous_error_10deg", "previous_error_20deg")
    assert names == gym.make("fvvha_gym/ValveLift-v2").unwrapped.observation_names + extended
    assert env.observation_space.shape == (25,)
    gains = gym.make("fvvha_gym/ValveLiftGains-v3")
    assert gains.observation_space.shape == (29,) and gains.unwrapped.observation_names[-4:] == ("gain_k1", "gain_k2", "gain_kvs", "gain_kvc")
    # The docstring's table lists every entry by index, in the core's order.
    doc = fvvha_gym.ValveLiftEnv.__doc__ or ""
    for name in extended:
        assert f"``{name}``" in doc, name


def _first_cycle(env: gym.Env, lift_mm: float, hover: float) -> tuple[float, dict[str, float], dict[str, Any]]:
    """BIF with a residual of 0 until the closing reference is below 0.5 mm
    and `hover` from then on (holding the valve above its seat): the first
    cycle's return, its reward terms and cost summed, and its metrics."""
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, np.float32)
    peaked, total = False, 0.0
    sums = dict.fromkeys(("tracking", "landing", "closing", "cost", "cost_landing", "cost_late_closing"), 0.0)
    while True:
        _, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        for key in sums:
            sums[key] += info[key]
        peaked |= info["reference"] > 0.9 * lift_mm * 1e-3
        if peaked and info["reference"] < 0.5e-3:
            action[:] = hover
        if "cycle" in info:
            return total, sums, info["cycle"]
        assert not (terminated or truncated)


@pytest.mark.parametrize("lift_mm", [12.0, 8.0])
def test_a_hover_above_the_seat_scores_worse_than_bif_on_the_v3_reward_and_cost_and_fails_the_spec(lift_mm: float) -> None:
    env = gym.make(fvvha_gym.DEFAULT_ENV_ID, lift_mm=lift_mm)
    hover, hover_terms, hover_cycle = _first_cycle(env, lift_mm, 0.4)
    bif, bif_terms, bif_cycle = _first_cycle(env, lift_mm, 0.0)
    # The hover buys its soft landing with the rest of the cycle off the seat ...
    assert hover_cycle["late_closing_ms"] > 25.0 > bif_cycle["late_closing_ms"]
    saved = hover_terms["landing"] - bif_terms["landing"]
    assert saved >= 0.0
    # ... which the closing term prices above the landing it saves, and the cost too.
    assert bif_terms["closing"] - hover_terms["closing"] > saved
    assert hover < bif
    assert hover_terms["cost"] > bif_terms["cost"] > 0.0
    assert not hover_cycle["spec_met"]


@pytest.mark.parametrize("env_id", V3_IDS)
def test_sb3_s_checker_passes_on_every_v3_id(env_id: str) -> None:
    sb3_check_env(gym.make(env_id).unwrapped, warn=True)


def _bif_cost_per_cycle(env_id: str, kwargs: dict[str, Any], part: str, copies: int = 256) -> float:
    """BIF's (zero residual) mean `part` of the cost per engine cycle over one episode of each of `copies` copies."""
    env = gym.make_vec(env_id, num_envs=copies, **kwargs)
    env.reset(seed=0)
    cost, cycles, done = 0.0, 0, np.zeros(copies, bool)
    zero = np.zeros((copies, 1), np.float32)
    while not done.all():
        _, _, terminated, truncated, info = env.step(zero)
        live = ~done
        cost += float(info[part][live].sum())
        if "cycle" in info:
            cycles += int((info["_cycle"] & live).sum())
        done |= terminated | truncated
    env.close()
    return cost / cycles


@pytest.mark.slow
def test_the_check_run_s_budget_is_one_bif_meets_and_its_multiplier_is_bounded() -> None:
    config = yaml.safe_load((ROOT / "agents" / "configs.yml").read_text())["residual-v3"]
    constraint = config["constraint"]
    bif = _bif_cost_per_cycle(config["env"], config["env_kwargs"], constraint["part"])
    # The budget bounds the landing part alone, at BIF's own (0.155 per
    # cycle over these 256 episodes) rounded up.
    assert constraint["part"] == "cost_landing"
    assert bif <= constraint["budget"] <= 1.05 * bif, bif
    assert 0.0 < constraint["max_multiplier"] < float("inf")
    # Capped, the multiplier cannot make a hover pay: BIF's landing excess at
    # the cap costs less than the closing term of a hover through the rest
    # of a 1200 r/min cycle (54 ms).
    assert constraint["max_multiplier"] * constraint["budget"] < 54.0 * fvvha_gym.CLOSING_WEIGHT_V3


@pytest.mark.slow
def test_the_two_constraint_check_run_bounds_late_closing_at_bif_s_own() -> None:
    config = yaml.safe_load((ROOT / "agents" / "configs.yml").read_text())["residual-v3-parts"]
    landing, closing = config["constraint"]
    assert (landing["part"], closing["part"]) == ("cost_landing", "cost_late_closing")
    bif = _bif_cost_per_cycle(config["env"], config["env_kwargs"], "cost_late_closing")
    assert bif <= closing["budget"] <= 1.05 * bif, bif
    assert 0.0 < closing["max_multiplier"] < float("inf")


def test_v3_runs_v2_s_trajectory_for_the_same_actions() -> None:
    v2, v3 = gym.make("fvvha_gym/ValveLiftRandomized-v2"), gym.make("fvvha_gym/ValveLiftRandomized-v3")
    v2.reset(seed=5)
    v3.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(600):
        action = rng.uniform(-1.0, 1.0, (1,)).astype(np.float32)
        *_, info2 = v2.step(action)
        *_, info3 = v3.step(action)
        assert (info2["lift"], info2["reference"], info2["command"], info2["spool"]) == (info3["lift"], info3["reference"], info3["command"], info3["spool"])
