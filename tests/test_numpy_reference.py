"""The Rust trajectories against the independent NumPy implementation of the
same plant, valve and BIF controller (tests/numpy_reference.py)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import fvvha_gym
from numpy_reference import BifBatch, dead_time_ticks

pytestmark = pytest.mark.slow


def default_valve() -> tuple[dict[str, float], dict[str, Any]]:
    return fvvha_gym.valve_params("default"), fvvha_gym.gains("matched")["bif"]


def ideal_valve() -> tuple[dict[str, float], dict[str, Any]]:
    return fvvha_gym.valve_params("ideal"), fvvha_gym.gains("printed")["bif"]


#: Engine speed, engine cycles compared, the Rust environment's valve and gain keyword
#: arguments, and the NumPy side's parameters and BIF gains. 1.2 cycles span opening,
#: dwell, closing, landing and the next cycle's delay shift; 0.55 cycles end after the
#: landing (the reference closes at 330 deg CA of 720).
CASES = {
    # The -v1 plant: the default valve (dead time, 200 Hz spool) with its matched gains.
    "default-valve-matched": (1200.0, 1.2, {}, default_valve),
    # The same at 900 r/min, where a speed-scaled k_vc (as matched) is 0.75 of its 1200 r/min
    # value. k_vc acts while the valve moves, so opening to landing shows a wrong scaling; the
    # delay shift of the next cycle is the 1200 r/min cases' to compare.
    "default-valve-matched-900rpm": (900.0, 0.55, {}, default_valve),
    # The -v0 plant: the ideal valve with the paper's printed Table 3 gains.
    "ideal-valve-printed": (1200.0, 1.2, {"valve": "ideal", "gains": "printed"}, ideal_valve),
}


def steps(rpm: float, cycles: float) -> int:
    """`cycles` engine cycles of 10-tick agent steps."""
    return round(cycles * 120.0 / rpm * fvvha_gym.default_params()["sample_rate"] / 10)


def run_both(rpm: float, cycles: float, env_kwargs: dict[str, Any], params: dict[str, float], gains: dict[str, Any]) -> tuple[np.ndarray, ...]:
    """Both implementations over `cycles` cycles; copy 0 without residual, copy 1 with a random one."""
    n_steps = steps(rpm, cycles)
    actions = np.zeros((n_steps, 2))
    actions[:, 1] = np.random.default_rng(1).uniform(-0.5, 0.5, n_steps)
    reference = BifBatch(2, rpm=rpm, p=params, gains=gains)
    vec = fvvha_gym.ValveLiftVectorEnv(num_envs=2, engine_speed_rpm=rpm, **env_kwargs)
    vec.reset(seed=0)
    rust, numpy_lift, rust_reward, numpy_reward = [], [], [], []
    for action in actions:
        lift, reward = reference.step(action)
        _, _, terminated, truncated, info = vec.step(action[:, None])
        assert not (terminated.any() or truncated.any())
        rust.append(info["lift"])
        numpy_lift.append(lift)
        rust_reward.append(info["tracking"])  # the NumPy side has no effort or landing terms
        numpy_reward.append(reward)
    return np.array(rust), np.array(numpy_lift), np.array(rust_reward), np.array(numpy_reward)


@pytest.mark.parametrize("case", list(CASES))
def test_rust_and_numpy_trajectories_agree(case: str) -> None:
    rpm, cycles, env_kwargs, numpy_side = CASES[case]
    params, gains = numpy_side()
    rust, numpy_lift, rust_reward, numpy_reward = run_both(rpm, cycles, env_kwargs, params, gains)
    difference = np.abs(rust - numpy_lift)
    print(f"{case}: max {difference.max():.3g} m, 95 % {np.quantile(difference, 0.95):.3g} m")
    # The comparison spans the whole stroke (peaks: 12.2 mm on the default valve
    # at 1200 r/min, 11.4 mm at 900 r/min, 12.0 mm on the ideal valve).
    assert rust.max() > 0.011, "the valve opened to about 12 mm"
    peak = int(np.argmax(rust.max(axis=1)))
    assert (rust[peak:].max(axis=1) < 20e-6).any(), "the comparison runs past the landing"
    # The implementations differ only in substep splitting and exp: sub-micrometre
    # agreement, except near landing, where the seat contact instant shifts a little.
    assert np.quantile(difference, 0.95) < 0.2e-6, np.quantile(difference, 0.95)
    assert difference.max() < 10e-6, difference.max()
    np.testing.assert_allclose(np.mean(rust_reward, axis=0), np.mean(numpy_reward, axis=0), rtol=0.05)


def test_the_cases_cover_the_dead_time() -> None:
    """The default valve's dead time reaches the NumPy side as 15 ticks of commands in transit, the ideal valve's as none."""
    assert dead_time_ticks(fvvha_gym.valve_params("default")) == 15
    assert dead_time_ticks(fvvha_gym.valve_params("ideal")) == 0
    assert len(BifBatch(2).in_transit) == 15
