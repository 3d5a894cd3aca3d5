"""agents.sweep: a 2-trial grid on local Ray Tune, its resumption after a
killed trial without retraining the finished one, and bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
TINY = ["--timesteps", "600", "--checkpoint-freq", "200", "--eval-freq", "0", "--", "--n-envs", "2", "--env-kwargs", "cycles=1", "decimation=25",
        "--override", "learning_starts=100", "batch_size=32", "buffer_size=2000"]  # fmt: skip


def sweep(*args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "agents.sweep", *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def record(folder: Path) -> dict:
    return json.loads((folder / "run.json").read_text())


def test_a_two_trial_sweep_trains_both_and_resumes_a_killed_one_only(tmp_path: Path) -> None:
    pytest.importorskip("ray.tune", reason="Ray Tune is not installed (pip install '.[sweep]')")
    out = tmp_path / "sweep"
    first = sweep("--configs", "residual", "gains", "--seeds", "3", "--output", str(out), *TINY)
    assert first.returncode == 0, first.stderr[-3000:]
    residual, gains = out / "residual" / "seed3", out / "gains" / "seed3"
    for folder, env_id in ((residual, "fvvha_gym/ValveLiftRandomized-v2"), (gains, "fvvha_gym/ValveLiftGainsRandomized-v2")):
        run = record(folder)
        assert (run["status"], run["num_timesteps"], run["seed"], run["env_id"]) == ("finished", 600, 3, env_id)
        assert run["config"] == folder.parent.name and run["env_kwargs"]["nominal_share"] > 0
        assert (folder / "model.zip").is_file() and (folder / "vecnormalize.pkl").is_file()
    # As if gains' worker had been killed after its checkpoint at 400 steps.
    killed = record(gains)
    killed.update(status="running", num_timesteps=0)
    (gains / "run.json").write_text(json.dumps(killed))
    (gains / "model.zip").unlink()
    for checkpoint in (gains / "checkpoints").glob("model_*600_steps*"):
        checkpoint.unlink()
    kept = (residual / "model.zip").stat().st_mtime_ns
    assert sweep("--configs", "residual", "--seeds", "3", "--output", str(out), *TINY).returncode == 2, "a second sweep must not overwrite runs"

    second = sweep("--resume", "--output", str(out))
    assert second.returncode == 0, second.stderr[-3000:]
    resumed = record(gains)
    assert (resumed["status"], resumed["num_timesteps"]) == ("finished", 600)
    assert resumed["resumed_with"] and resumed["resumed_with"][0][:2] == ["--resume", str(out / "gains" / "seed3" / "checkpoints" / "model_400_steps.zip")]
    assert (residual / "model.zip").stat().st_mtime_ns == kept, "the finished run was trained again"
    assert record(residual)["resumed_with"] == []


def test_bad_sweeps_fail_with_a_clear_error_before_writing_anything(tmp_path: Path) -> None:
    pytest.importorskip("ray.tune", reason="Ray Tune is not installed (pip install '.[sweep]')")
    out = tmp_path / "sweep"
    unknown = sweep("--configs", "residual", "nonsense", "--seeds", "0", "--output", str(out))
    assert unknown.returncode == 2 and "unknown configuration(s) 'nonsense'" in unknown.stderr
    grid = tmp_path / "grid.yml"
    grid.write_text("configs: [residual]\nseeds: [0]\nlearning_rate: 0.1\n")
    bad_grid = sweep("--grid", str(grid), "--output", str(out))
    assert bad_grid.returncode == 2 and "unknown grid key(s) learning_rate" in bad_grid.stderr
    unreachable = sweep("--configs", "residual", "--seeds", "0", "--output", str(out), "--address", "127.0.0.1:9")
    assert unreachable.returncode == 2 and "--address '127.0.0.1:9'" in unreachable.stderr
    nothing = sweep("--resume", "--output", str(out))
    assert nothing.returncode == 2 and "holds no sweep" in nothing.stderr
    assert not out.exists()


def test_a_run_killed_after_its_checkpoint_reached_the_budget_finishes_from_that_checkpoint(tmp_path: Path) -> None:
    from agents.config import RunRecord
    from fvvha_gym.agents import load
    from agents.sweep import finish_at_checkpoint, resume_point
    from agents.train import train

    folder = tmp_path / "run"
    train(["--config", "residual", "--output", str(folder), "--timesteps", "200", "--checkpoint-freq", "100", "--eval-freq", "0", "--no-progress",
           "--n-envs", "2", "--env-kwargs", "cycles=1", "decimation=25", "--override", "learning_starts=50", "batch_size=32", "buffer_size=2000"])  # fmt: skip
    killed = record(folder)
    killed.update(status="running")
    (folder / "run.json").write_text(json.dumps(killed))
    (folder / "model.zip").unlink()
    (folder / "checkpoints" / "model_200_steps.zip").unlink()
    start = resume_point(folder)
    assert start == folder / "checkpoints" / "model_100_steps.zip"
    done = finish_at_checkpoint(folder, start, RunRecord.load(folder), 100)
    assert (done.status, done.num_timesteps, done.timesteps) == ("finished", 100, 100)
    assert (folder / "model.zip").read_bytes() == start.read_bytes()
    assert record(folder)["status"] == "finished" and load(folder).model.num_timesteps == 100
