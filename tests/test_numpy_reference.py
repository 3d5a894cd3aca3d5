"""The Rust trajectories against the independent NumPy implementation of the
same plant, valve and BIF controller (tests/numpy_reference.py)."""

from __future__ import annotations

import numpy as np

import fvvha_gym
from numpy_reference import BifBatch

STEPS = 600  # 1.2 engine cycles at 1200 r/min: opening, dwell, closing, landing, and the next cycle's delay shift


def test_rust_and_numpy_trajectories_agree() -> None:
    actions = np.zeros((STEPS, 2))
    actions[:, 1] = np.random.default_rng(1).uniform(-0.5, 0.5, STEPS)  # copy 1 with a residual
    reference = BifBatch(2)
    vec = fvvha_gym.ValveLiftVectorEnv(num_envs=2)
    vec.reset(seed=0)
    rust, numpy_lift, rust_reward, numpy_reward = [], [], [], []
    for action in actions:
        lift, reward = reference.step(action)
        _, _, terminated, truncated, info = vec.step(action[:, None])
        assert not (terminated.any() or truncated.any())
        rust.append(info["lift"])
        numpy_lift.append(lift)
        rust_reward.append(info["tracking"])  # the NumPy side has no effort or seating terms
        numpy_reward.append(reward)
    difference = np.abs(np.array(rust) - np.array(numpy_lift))
    assert np.array(rust).max() > 0.0119, "the valve opened to 12 mm"
    # The implementations differ only in substep splitting and exp: sub-micrometre
    # agreement, except near landing, where the seat contact instant shifts a little.
    assert np.quantile(difference, 0.95) < 0.2e-6, np.quantile(difference, 0.95)
    assert difference.max() < 10e-6, difference.max()
    np.testing.assert_allclose(np.mean(rust_reward, axis=0), np.mean(numpy_reward, axis=0), rtol=0.05)
