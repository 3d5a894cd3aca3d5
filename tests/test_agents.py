"""The training and evaluation commands of ``agents/``: smoke training of every
algorithm, reload, resume, interruption, report format, bad input."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import fvvha_gym
from agents import aggregate, evaluation, report
from fvvha_gym.agents import companion, load
from agents.evaluation import Controller, EpisodeResult, Group, run_group, score
from agents.train import train

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
ENV = "fvvha_gym/ValveLift-v1"
#: One 1200 r/min cycle at 25 ticks per step: 200-step episodes.
SHORT_ENV = ["--env-kwargs", "cycles=1", "decimation=25"]
#: Where the evaluation's sensor noise leaves BIF tracking, so that every
#: metric of a pipeline test is finite: on the -v1 plant 5 kPa of pressure
#: noise keeps BIF's valve closed (docs/controllers.md, mismatch).
PIPELINE_ENV = "fvvha_gym/ValveLift-v0"
#: Hyperparameters small enough that a few hundred steps include updates.
SMALL = {
    "sac": ["learning_starts=50", "batch_size=32", "buffer_size=2000"],
    "td3": ["learning_starts=50", "batch_size=32", "buffer_size=2000"],
    "ppo": ["n_steps=64", "batch_size=64", "n_epochs=2"],
}


def command(module: str, *args: str, check: bool = True, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    result = subprocess.run(
        [sys.executable, "-m", f"agents.{module}", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    if check:
        assert result.returncode == 0, result.stderr
    return result


def train_args(algo: str, output: Path, timesteps: int = 300, *extra: str, env: str = ENV) -> list[str]:
    return [
        "--algo", algo, "--env", env, *SHORT_ENV, "--timesteps", str(timesteps), "--n-envs", "2",
        "--output", str(output), "--eval-freq", "200", "--eval-episodes", "1", "--checkpoint-freq", "100",
        "--no-progress", "--override", *SMALL[algo], *extra,
    ]  # fmt: skip


@pytest.mark.parametrize("algo", ["sac", "td3", "ppo"])
def test_each_algorithm_trains_a_few_hundred_steps_and_is_evaluated(tmp_path: Path, algo: str) -> None:
    run = tmp_path / "run"
    command("train", *train_args(algo, run, env=PIPELINE_ENV))
    record = json.loads((run / "run.json").read_text())
    assert record["status"] == "finished" and record["num_timesteps"] >= 300
    assert record["algo"] == algo and record["env_kwargs"] == {"cycles": 1, "decimation": 25}
    for name in ("model.zip", "vecnormalize.pkl", "best/model.zip", "best/vecnormalize.pkl", "best/selection.json", "best/validation.json"):
        assert (run / name).is_file(), name
    assert list((run / "checkpoints").glob("model_*_steps.zip"))
    assert list((run / "tensorboard").rglob("events.out.tfevents.*"))
    out = tmp_path / "report"
    result = command("evaluate", "--agent", f"{algo}={run}", "--controllers", "bif", "--sets", "random", "--episodes", "2", "--output", str(out), "--no-figures")
    rows = json.loads((out / "report.json").read_text())
    assert [(r["controller"], r["evaluation_set"]) for r in rows] == [("bif", "random"), (algo, "random")]
    assert all(list(r) == list(report.ROW_KEYS) for r in rows)
    assert all(r["episodes"] == 2 and r["rms_error_mm"] > 0 for r in rows)
    assert str(out / "report.md") in result.stdout


def test_a_saved_agent_reloads_and_gives_the_same_actions(tmp_path: Path) -> None:
    outcome = train(train_args("sac", tmp_path / "run", 300))
    obs = np.random.default_rng(0).uniform(-2, 2, size=(16, outcome.model.observation_space.shape[0])).astype(np.float32)
    normalization = outcome.model.get_vec_normalize_env()
    assert normalization is not None
    expected, _ = outcome.model.predict(normalization.normalize_obs(obs), deterministic=True)
    loaded = load(tmp_path / "run" / "model.zip")
    np.testing.assert_array_equal(loaded.predict(obs), expected)
    assert not np.all(expected == 0)
    # The run folder ships the model its validation selected.
    selected = load(tmp_path / "run" / "best" / "model.zip")
    np.testing.assert_array_equal(load(tmp_path / "run").predict(obs), selected.predict(obs))


def test_resume_continues_the_step_count_and_the_replay_buffer(tmp_path: Path) -> None:
    run = tmp_path / "run"
    first = train(train_args("sac", run, 200))
    assert first.record.num_timesteps == 200
    checkpoint = run / "checkpoints" / "model_100_steps.zip"
    assert companion(checkpoint, "replay_buffer").is_file() and companion(checkpoint, "vecnormalize").is_file()
    resumed = train(["--resume", str(checkpoint), "--timesteps", "300", "--no-progress", "--eval-freq", "0", "--checkpoint-freq", "100"])
    assert resumed.output == run
    assert resumed.model.num_timesteps == 300
    # SB3's checkpoint runs before the step's transition is stored: 49 vector steps saved, 100 more.
    assert resumed.model.replay_buffer.size() == 49 + 100
    record = json.loads((run / "run.json").read_text())
    assert record["num_timesteps"] == 300 and record["command"][:2] == ["--algo", "sac"]
    assert record["resumed_with"] == [["--resume", str(checkpoint), "--timesteps", "300", "--no-progress", "--eval-freq", "0", "--checkpoint-freq", "100"]]
    assert (run / "checkpoints" / "model_300_steps.zip").is_file()
    result = command("train", "--resume", str(run), "--timesteps", "300", "--no-progress", check=False)
    assert result.returncode == 2 and "not below --timesteps 300" in result.stderr


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_a_held_actor_keeps_its_initial_weights_and_learns_after_the_hold(tmp_path: Path, algo: str) -> None:
    from agents.train import new_run, parser

    def actor_change(warmup: int) -> float:
        run = tmp_path / f"{algo}{warmup}"
        trained = train(train_args(algo, run, 300, f"actor_warmup_steps={warmup}"))
        fresh = new_run(parser().parse_args(train_args(algo, tmp_path / f"fresh{algo}{warmup}", 300)), [])
        before, after = fresh.model.actor.state_dict(), trained.model.actor.state_dict()
        change = max(float((after[k] - before[k]).abs().max()) for k in before)
        if algo == "sac":
            change = max(change, abs(float(trained.model.log_ent_coef.detach()) - float(fresh.model.log_ent_coef.detach())))
        return change

    assert actor_change(1000) == 0.0  # held through the whole run, updates taken and undone
    assert actor_change(150) > 1e-4  # released: the actor learns


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_or_sigterm_saves_the_current_model(tmp_path: Path, sig: signal.Signals) -> None:
    run = tmp_path / "run"
    # SIGINT ignored on the way in, as in a background job: training still saves on it.
    process = subprocess.Popen(
        [sys.executable, "-m", "agents.train", *train_args("sac", run, 1_000_000)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not list((run / "checkpoints").glob("model_*_steps.zip")) and time.monotonic() < deadline:
        time.sleep(0.2)
    process.send_signal(sig)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and "continue with --resume" in stderr
    record = json.loads((run / "run.json").read_text())
    assert record["status"] == "interrupted" and 100 <= record["num_timesteps"] < 1_000_000
    assert (run / "model.zip").is_file() and (run / "replay_buffer.pkl").is_file()
    assert load(run).model.num_timesteps == record["num_timesteps"]


@pytest.mark.parametrize(
    ("module", "args", "message"),
    [
        ("train", ["--algo", "a2c", "--output", "{tmp}/x"], "unknown algorithm 'a2c'"),
        ("train", ["--config", "nonsense", "--output", "{tmp}/x"], "unknown configuration 'nonsense'"),
        ("train", ["--algo", "sac", "--env", "fvvha_gym/NoSuchEnv-v0", "--output", "{tmp}/x"], "unknown environment id 'fvvha_gym/NoSuchEnv-v0'"),
        ("train", ["--algo", "sac", "--hyperparams", "{tmp}/bad.yml", "--output", "{tmp}/x"], "malformed YAML"),
        ("train", ["--algo", "sac", "--hyperparams", "{tmp}/missing.yml", "--output", "{tmp}/x"], "missing.yml"),
        ("train", ["--algo", "sac", "--override", "no_such_key=1", "--output", "{tmp}/x"], "no_such_key"),
        ("train", ["--algo", "sac", "--env-kwargs", "action_mode=wobble", "--output", "{tmp}/x"], "action_mode"),
        ("train", ["--resume", "{tmp}/none.zip"], "none.zip: no such model file"),
        ("evaluate", ["--agent", "a={tmp}/none.zip", "--output", "{tmp}/r"], "none.zip: no such model file"),
        ("evaluate", ["--controllers", "lqr", "--output", "{tmp}/r"], "unknown controller 'lqr'"),
        ("evaluate", ["--sets", "moon", "--output", "{tmp}/r"], "unknown evaluation set 'moon'"),
    ],
)
def test_bad_input_exits_non_zero_with_one_line(tmp_path: Path, module: str, args: list[str], message: str) -> None:
    (tmp_path / "bad.yml").write_text("default:\n  learning_rate: [0.1\n  gamma: 0.9\n")
    result = command(module, *[a.replace("{tmp}", str(tmp_path)) for a in args], check=False, timeout=60)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], result.stderr
    assert not (tmp_path / "x" / "model.zip").exists()


def test_a_configuration_folder_is_evaluated_over_its_seeds_against_both_baselines(tmp_path: Path) -> None:
    config = tmp_path / "config"
    for seed in (0, 1):
        train(train_args("sac", config / f"seed{seed}", 200, "--seed", str(seed)))
    out = tmp_path / "report"
    args = ["--agent", f"cfg={config}", "--controllers", "bif", "bif+ilc", "--sets", "random", "--episodes", "2", "--output", str(out), "--no-figures"]
    command("evaluate", *args)
    rows = {r["controller"]: r for r in json.loads((out / "report.json").read_text())}
    assert (rows["cfg"]["seeds"], rows["cfg"]["episodes"], rows["cfg"]["env_id"]) == (2, 4, ENV)
    assert (rows["bif"]["seeds"], rows["bif"]["episodes"]) == (1, 2)
    per_seed = json.loads((out / "report_seeds.json").read_text())
    assert [(r["controller"], r["seed"], r["episodes"]) for r in per_seed] == [("cfg", 0, 2), ("cfg", 1, 2)]
    assert all(list(r) == list(report.SEED_ROW_KEYS) for r in per_seed)
    text = (out / "report.md").read_text()
    assert "| cfg | 2 |" in text and "`random` vs BIF+ILC" in text and "- **cfg**: " in text
    before = (out / "report.json").read_text()
    # The run ships the model its validation selected; without it, the run is refused by name.
    (config / "seed1" / "best" / "model.zip").unlink()
    missing = command("evaluate", *args, check=False)
    assert missing.returncode == 2 and "seed1/best/model.zip: no such model file" in missing.stderr
    assert (out / "report.json").read_text() == before


def test_analytic_controllers_share_the_learned_loop_and_the_baseline_is_reproduced() -> None:
    group = Group("random", "random", {"scenario": "random", "cycles": 2, "sensor_noise": evaluation.SENSOR_NOISE}, (5, 6))
    first, _ = run_group(Controller.analytic("bif", PIPELINE_ENV), group)
    again, _ = run_group(Controller.analytic("bif", PIPELINE_ENV), group)
    assert first == again
    # A "learned" controller that always acts 0 on the residual env is BIF exactly.
    plant = evaluation.plant_kwargs(PIPELINE_ENV)
    zero = Controller("zero", {**plant, "residual_scale": 5.0}, lambda obs: np.zeros((len(obs), 1)))
    assert run_group(zero, group)[0] == first
    pid, _ = run_group(Controller.analytic("pid", PIPELINE_ENV), group)
    assert all(p.rms_error_mm > 10 * b.rms_error_mm for p, b in zip(pid, first))


def test_a_traced_episode_is_timed_by_its_own_sample_rate_and_decimation() -> None:
    rate = fvvha_gym.default_params()["sample_rate"] / 2
    kwargs = {"engine_speed_rpm": 1200.0, "lift_mm": 12.0, "cycles": 2, "decimation": 25, "params": {"sample_rate": rate}}
    _, trace = run_group(Controller.analytic("bif", PIPELINE_ENV), Group("paper", "case1-12mm", kwargs, (0,)), trace=True)
    # Two 1200 r/min cycles of 0.1 s, one sample per step of 25 ticks at half the default rate.
    assert trace is not None and trace.termination is None
    assert trace.time == pytest.approx([(k + 1) * 25 / rate for k in range(len(trace.time))])
    assert trace.time[-1] == pytest.approx(0.2)


def test_episode_scores_skip_the_first_cycle_and_weight_by_duration() -> None:
    def cycle(rpm: float, rms: float, late_ms: float | None = 5.0, spec_met: bool = False) -> dict[str, float | None]:
        return {
            "rpm": rpm, "rms_error": rms, "max_abs_error": 2 * rms, "seating_velocity": rms * 100, "delay_deg": 1.0, "command_rms": 5.0,
            "late_closing_ms": late_ms, "late_closing_deg": None if late_ms is None else late_ms * 7.2, "bounce_mm": rms, "spec_met": spec_met,
        }

    result = score([cycle(1200, 1.0, 90.0), cycle(1200, 1e-3, None, True), cycle(120, 2e-3)], False, None)
    weights = np.array([0.1, 1.0]) / 1.1
    assert result.rms_error_mm == pytest.approx(np.sqrt(weights @ np.array([1e-3, 2e-3]) ** 2) * 1e3)
    assert result.max_abs_error_mm == pytest.approx(4.0)
    assert result.seating_velocity_m_s == pytest.approx(0.2)
    # The spec over the scored cycles: the worst late closing of those that closed, the share that met it.
    assert (result.late_closing_ms, result.late_closing_deg, result.bounce_mm, result.spec_met_share) == (5.0, 36.0, 2e-3, 0.5)
    assert np.isnan(score([cycle(1200, 1.0)], True, "lift_error").rms_error_mm)


def test_report_intervals_depend_on_their_seed_alone_and_leave_numpys_global_state() -> None:
    # rliable resamples from numpy's global generator; a row's interval must
    # not depend on what drew from it before (torch, SB3, another row).
    scores = np.random.default_rng(1).uniform(0.3, 1.0, size=(2, 21))
    first = aggregate.interval_estimates(scores, seed=0)
    np.random.seed(123)
    np.random.rand(1000)
    before = np.random.get_state()[1].copy()
    assert aggregate.interval_estimates(scores, seed=0) == first
    assert np.array_equal(np.random.get_state()[1], before)
    assert aggregate.interval_estimates(scores, seed=1) != first


def test_report_rows_intervals_and_paired_ratios() -> None:
    rng = np.random.default_rng(1)
    results = [EpisodeResult(1.0, float(v), 0.1, 0.0, 5.0, False, None) for v in rng.uniform(0.5, 1.5, 40)]
    row = aggregate.aggregate_row("bif", "random", results, 1, ENV, seed=0)
    assert set(row) == set(report.ROW_KEYS)
    assert row["rms_error_mm_ci_low"] < row["rms_error_mm"] < row["rms_error_mm_ci_high"]
    assert row["rms_error_mm_iqm_ci_low"] < row["rms_error_mm_iqm"] < row["rms_error_mm_iqm_ci_high"]
    assert (row["seeds"], row["env_id"], row["episodes"]) == (1, ENV, 40)
    # Two seeds of 20 episodes: the interval spans the seeds' difference too.
    two = aggregate.aggregate_row("x", "random", results, 2, ENV, seed=0)
    assert two["rms_error_mm"] == pytest.approx(row["rms_error_mm"]) and two["seeds"] == 2
    reference = aggregate.score_matrix(results, 1, "rms_error_mm")[0]
    assert aggregate.paired_ratio(np.vstack([reference / 2, reference / 2]), reference, seed=0) == pytest.approx((0.5, 0.5, 0.5))
    assert aggregate.paired_ratio(reference[None], reference, seed=0) == (1.0, 1.0, 1.0)
    spread = aggregate.paired_ratio(np.vstack([reference * 0.4, reference * 0.6]), reference, seed=0)
    assert spread[0] == pytest.approx(0.5) and spread[1] < 0.5 < spread[2] and spread[1] >= 0.4 - 1e-9 and spread[2] <= 0.6 + 1e-9
    # A failed first cycle leaves an episode without RMS: intervals are over the scored ones.
    failed = results[:10] + [EpisodeResult(10.0, float("nan"), 0.1, 0.0, 5.0, True, "lift_error")]
    row = aggregate.aggregate_row("bif", "random", failed, 1, ENV, seed=0)
    assert np.isfinite([row["rms_error_mm_ci_low"], row["rms_error_mm_ci_high"]]).all() and row["failure_rate"] == pytest.approx(1 / 11)


def test_verdicts_name_where_a_configuration_is_worse_and_show_ratios() -> None:
    rows = [
        {"controller": "a", "baseline": "bif", "evaluation_set": "paper", "seeds": 3, "rms_ratio": 8.2, "rms_ratio_ci_low": 7.9, "rms_ratio_ci_high": 8.6,
         "seating_ratio": 1.0, "seating_ratio_ci_low": 0.9, "seating_ratio_ci_high": 1.1, "seating_m_s": 0.2, "baseline_seating_m_s": 0.2, "failure_rate": 0.0, "baseline_failure_rate": 0.0},
        {"controller": "a", "baseline": "bif", "evaluation_set": "randomized-plants", "seeds": 3, "rms_ratio": 0.4, "rms_ratio_ci_low": 0.3, "rms_ratio_ci_high": 0.5,
         "seating_ratio": 1.3, "seating_ratio_ci_low": 1.1, "seating_ratio_ci_high": 1.5, "seating_m_s": 0.26, "baseline_seating_m_s": 0.2, "failure_rate": 0.2, "baseline_failure_rate": 0.1},
        {"controller": "a", "baseline": "bif", "evaluation_set": "random", "seeds": 3, "rms_ratio": 0.9, "rms_ratio_ci_low": 0.8, "rms_ratio_ci_high": 1.1,
         "seating_ratio": float("nan"), "seating_ratio_ci_low": float("nan"), "seating_ratio_ci_high": float("nan"), "seating_m_s": 2.5, "baseline_seating_m_s": 0.0, "failure_rate": 0.0, "baseline_failure_rate": 0.0},
    ]  # fmt: skip
    line = aggregate.verdict(rows)
    assert "better on `randomized-plants` (0.40x BIF (0.30-0.50))" in line and "WORSE on `paper` (8.20x BIF (7.90-8.60))" in line
    assert "lands harder than BIF on `randomized-plants` (0.26 vs 0.20 m/s)" in line and "%" not in line
    assert "not distinguishable on `random`" in line and "lands harder than BIF on `random` (2.50 vs 0.00 m/s)" in line
    assert "fails more often than BIF on `randomized-plants` (failure rate 0.20 vs 0.10)" in line
@pytest.mark.parametrize("version", ["v0", "v1", "v2"])
def test_held_out_plants_reach_beyond_the_training_ranges_of_their_version(version: str) -> None:
    env_id = f"fvvha_gym/ValveLiftRandomized-{version}"
    training = gym.spec(env_id).kwargs["randomize"]
    held_out = evaluation.held_out_randomization(env_id)
    assert set(held_out) == set(training)
    for name, (low, high) in training.items():
        held_low, held_high = held_out[name]
        assert held_low < low < high < held_high
        assert (1 - held_low) == pytest.approx(1.5 * (1 - low))


V2_CONFIGS = ("residual", "gains", "residual-ilc")


def test_the_shipped_report_has_its_keys_and_every_set() -> None:
    rows = json.loads((ROOT / "agents" / "results" / "report.json").read_text())
    assert all(list(r) == list(report.ROW_KEYS) for r in rows)
    by_env: dict[str, set[str]] = {}
    for r in rows:
        by_env.setdefault(r["env_id"].rpartition("-")[2], set()).add(r["controller"])
    assert {"bif", "nobif", "pid", "bif+ilc", *V2_CONFIGS, "residual-scale2"} <= by_env["v2"]
    assert {"bif", "bif+ilc", "residual-v1", "gains-v1", "residual-ilc-v1"} <= by_env["v1"]
    assert {"bif", "residual-v0", "gains-v0"} <= by_env["v0"]
    pairs = {(r["controller"], r["env_id"]) for r in rows}
    assert {(c, e, s) for c, e in pairs for s in evaluation.EVALUATION_SETS} == {(r["controller"], r["env_id"], r["evaluation_set"]) for r in rows}
    assert all(r["seeds"] >= 3 for r in rows if r["controller"] in V2_CONFIGS)
    seeds = json.loads((ROOT / "agents" / "results" / "report_seeds.json").read_text())
    assert {(r["controller"], r["seed"]) for r in seeds} >= {(c, s) for c in V2_CONFIGS for s in (0, 1, 2)}


@pytest.mark.parametrize("name", ["residual", "gains", "v2/residual/seed0", "v2/gains/seed1", "v2/residual-ilc/seed2", "v2-scale/residual-scale2/seed0", "v1/residual-v1/seed0", "v1/gains-v1/seed1"])
def test_the_shipped_agents_load_and_act(name: str) -> None:
    agent = load(ROOT / "agents" / "results" / name)
    obs = np.zeros((3, agent.model.observation_space.shape[0]), dtype=np.float32)
    actions = agent.predict(obs)
    assert actions.shape == (3, agent.model.action_space.shape[0]) and np.all(np.abs(actions) <= 1)


@pytest.mark.parametrize("run", [f"v2/{c}/seed{s}" for c in V2_CONFIGS for s in (0, 1, 2)] + ["v2-scale/residual-scale2/seed0"])
def test_each_shipped_v2_run_ships_its_validated_model_and_exports_that_one(run: str) -> None:
    from fvvha_gym import NativePolicy

    from agents.validation import shipped_model

    folder = ROOT / "agents" / "results" / run
    record = json.loads((folder / "run.json").read_text())
    assert record["status"] == "finished" and record["seed_streams"] and record["constraint"] is not None
    assert record["wall_seconds"] <= 30 * 60
    selection = json.loads((folder / "best" / "selection.json").read_text())
    rounds = json.loads((folder / "best" / "validation.json").read_text())["rounds"]
    assert selection["num_timesteps"] in [r["num_timesteps"] for r in rounds]
    admissible = [r for r in rounds if r["admissible"]]
    if admissible:
        best = min(admissible, key=lambda r: (r["failures"], r["rms_error_mm"]))
        assert selection["admissible"] and selection["num_timesteps"] == best["num_timesteps"]
    selected = load(shipped_model(folder))
    assert shipped_model(folder) == folder / "best" / "model.zip"
    obs = np.random.default_rng(1).normal(size=(16, selected.model.observation_space.shape[0])).astype(np.float32)
    native = NativePolicy(folder / "policy.safetensors")
    np.testing.assert_allclose(native.predict(obs), selected.predict(obs), atol=1e-5)


def test_the_agents_code_type_checks() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "mypy", "--no-incremental", "--ignore-missing-imports", "agents"],
        cwd=ROOT, capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
