"""``fvvha_gym.agents.load``: a shipped run folder in one call, and the run
folders it refuses."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fvvha_gym import NativePolicy
from fvvha_gym.agents import RunFolderError, load

RESULTS = Path(__file__).resolve().parent.parent / "agents" / "results"


@pytest.mark.parametrize("name", ["residual", "gains"])
def test_a_shipped_agent_acts_as_its_exported_policy(name: str) -> None:
    """The loader's torch model with its statistics against the independent
    Rust evaluation of the exported network: a wrong or missing
    normalization, or the wrong model file, would differ by far more."""
    agent = load(RESULTS / name)
    exported = NativePolicy(RESULTS / name / "policy.safetensors")
    obs = np.random.default_rng(3).uniform(-2, 2, size=(5, agent.model.observation_space.shape[0])).astype(np.float32)
    actions = agent.predict(obs)
    assert actions.dtype == np.float32
    np.testing.assert_allclose(actions, exported.predict(obs), rtol=0, atol=1e-5)
    assert (agent.env_id, dict(agent.env_kwargs)) == (exported.env_id, exported.env_kwargs) == (agent.record["env_id"], agent.record["env_kwargs"])


def test_make_env_rebuilds_the_recorded_environment_and_predict_takes_its_observations() -> None:
    agent = load(RESULTS / "residual")
    env = agent.make_env(scenario="steady", randomize=None)
    assert env.spec is not None and env.spec.id == "fvvha_gym/ValveLiftRandomized-v0"
    assert env.unwrapped._kwargs["residual_scale"] == 10
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        action = agent.predict(obs)
        assert action.shape == env.action_space.shape and np.all(np.abs(action) <= 1)
        obs, reward, terminated, truncated, _ = env.step(action)
        assert np.isfinite(reward) and not terminated
    env.close()


def copy_run(tmp_path: Path, without: str) -> Path:
    folder = tmp_path / "run"
    shutil.copytree(RESULTS / "gains", folder)
    (folder / without).unlink()
    return folder


def test_a_run_folder_without_its_normalization_statistics_is_refused(tmp_path: Path) -> None:
    with pytest.raises(RunFolderError, match=r"no vecnormalize\.pkl; this agent was trained on normalized observations"):
        load(copy_run(tmp_path, "vecnormalize.pkl"))


@pytest.mark.parametrize(("without", "message"), [("run.json", r"no run\.json"), ("model.zip", r"no model\.zip")])
def test_a_run_folder_without_its_record_or_model_is_refused(tmp_path: Path, without: str, message: str) -> None:
    with pytest.raises(RunFolderError, match=message):
        load(copy_run(tmp_path, without))


def test_a_path_that_is_not_a_folder_is_refused(tmp_path: Path) -> None:
    with pytest.raises(RunFolderError, match="no such run folder"):
        load(tmp_path / "missing")


def test_importing_the_loader_does_not_import_stable_baselines3() -> None:
    code = "import sys, fvvha_gym.agents; sys.exit('stable_baselines3' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
