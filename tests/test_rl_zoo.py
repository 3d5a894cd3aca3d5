"""rl-baselines3-zoo as a client: its train and enjoy commands on a ``-v2`` id,
with the project's SAC hyperparameter file as the zoo's ``--conf-file``."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rl_zoo3")
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
ENV = "fvvha_gym/ValveLift-v2"


def zoo(command: str, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    # One torch thread: the zoo leaves torch at every core, which small networks only slow down.
    environment = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    done = subprocess.run(
        [sys.executable, "-m", f"rl_zoo3.{command}", "--algo", "sac", "--env", ENV, "--gym-packages", "fvvha_gym", *args],
        cwd=cwd, capture_output=True, text=True, timeout=900, env=environment,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done


def test_rl_zoo3_trains_on_our_conf_file_and_enjoy_loads_the_result(tmp_path: Path) -> None:
    conf = ROOT / "agents" / "hyperparams" / "sac.yml"
    trained = zoo(
        "train", "--conf-file", str(conf), "-n", "2000", "--log-folder", "logs", "--seed", "0", "--eval-freq", "-1",
        "--hyperparams", "learning_starts:1000", "n_envs:2", cwd=tmp_path,
    )  # fmt: skip
    run = tmp_path / "logs" / "sac" / "fvvha_gym-ValveLift-v2_1"
    assert (run / "fvvha_gym-ValveLift-v2.zip").is_file(), trained.stdout[-2000:]
    assert (run / "fvvha_gym-ValveLift-v2" / "vecnormalize.pkl").is_file(), "the entry's normalize setting reached the zoo"
    config = (run / "fvvha_gym-ValveLift-v2" / "config.yml").read_text()
    assert "use_sde" in config and "net_arch" in config, "the zoo read our entry"
    # Enjoy loads the trained model with its statistics and runs one whole episode (1000 steps) and a bit.
    enjoyed = zoo("enjoy", "-f", "logs", "--exp-id", "1", "-n", "1100", "--no-render", "--deterministic", cwd=tmp_path)
    assert f"Loading {run / 'fvvha_gym-ValveLift-v2.zip'}".replace(str(tmp_path) + "/", "") in enjoyed.stdout
    lengths = [line for line in enjoyed.stdout.splitlines() if line.startswith("Episode Length")]
    assert lengths and lengths[0].split()[-1] == "1000", enjoyed.stdout[-2000:]
    rewards = [float(line.split(":")[1]) for line in enjoyed.stdout.splitlines() if line.startswith("Episode Reward")]
    assert rewards and -1e4 < rewards[0] < 0
