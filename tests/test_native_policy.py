"""Exported policies: ``NativePolicy`` and ONNX against SB3 on observations
from real rollouts, whole episodes in Rust against the Python evaluation, and
bad files, inputs and policies."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors import safe_open
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import VecNormalize

import fvvha_gym
from fvvha_gym import _config
from agents import evaluation
from agents.config import RunRecord, make_env
from agents.errors import AgentError
from agents.evaluation import Controller, Group, run_group
from agents.export import network_of, write_onnx, write_policy
from agents.validation import shipped_model
from fvvha_gym import NativePolicy
from fvvha_gym.agents import Agent, load
from fvvha_gym.policy import training_kwargs
from fvvha_gym.vector import ValveLiftVectorEnv

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "agents" / "results"
#: Every shipped run folder (one with a model), as a path below RESULTS.
#: Every shipped run folder (its run.json); a run ships its model selected on validation where it has one.
SHIPPED = sorted(str(record.parent.relative_to(RESULTS)) for record in RESULTS.rglob("run.json"))
#: Agreement required of every action entry.
TOLERANCE = 1e-5
#: Observations per agent: 8 copies for 1250 steps.
COPIES, STEPS = 8, 1250


def rollout_observations(agent: Agent, seed: int) -> np.ndarray:
    """Observations the agent meets acting in its own training environment."""
    env = ValveLiftVectorEnv(num_envs=COPIES, **training_kwargs(agent.env_id, agent.env_kwargs))
    obs, _ = env.reset(seed=seed)
    seen = [obs]
    for _ in range(STEPS - 1):
        obs, *_ = env.step(agent.predict(obs))
        seen.append(obs)
    env.close()
    return np.concatenate(seen)


@pytest.fixture(scope="module")
def shipped() -> dict[str, tuple[Agent, np.ndarray]]:
    torch.set_num_threads(1)
    agents = {name: load(shipped_model(RESULTS / name)) for name in SHIPPED}
    return {name: (agent, rollout_observations(agent, seed=7)) for name, agent in agents.items()}


def test_every_shipped_agent_has_its_export_beside_its_model() -> None:
    assert SHIPPED, "no shipped agents"
    for name in SHIPPED:
        policy = NativePolicy(RESULTS / name / "policy.safetensors")
        record = json.loads((RESULTS / name / "run.json").read_text())
        # The policy reads its recorded arguments under their current names, as the run record does.
        recorded = _config.current_names(record["env_kwargs"], warn=False)
        assert (policy.name, policy.algorithm, policy.env_id, policy.env_kwargs) == (Path(name).name, record["algo"], record["env_id"], recorded)
        assert (RESULTS / name / "policy.onnx").is_file()


@pytest.mark.parametrize("name", SHIPPED)
def test_native_predict_matches_sb3_on_rollout_observations(shipped: dict, name: str) -> None:
    agent, obs = shipped[name]
    assert obs.shape[0] == COPIES * STEPS and obs.dtype == np.float32
    policy = NativePolicy(RESULTS / name / "policy.safetensors")
    expected = agent.predict(obs)
    got = policy.predict(obs)
    assert got.dtype == np.float32 and got.shape == expected.shape
    difference = np.abs(got.astype(np.float64) - expected).max()
    print(f"{name}: max |native - sb3| = {difference:.2e} over {obs.shape[0]} observations")
    assert difference <= TOLERANCE
    # Not a constant policy: the actions vary over the rollout.
    assert expected.std(axis=0).min() > 1e-3
    # One at a time and in float64: the same function.
    np.testing.assert_array_equal(policy.predict(obs[17]), got[17])
    wide = policy.predict(obs[:64].astype(np.float64))
    assert wide.dtype == np.float64
    np.testing.assert_allclose(wide, agent.predict(obs[:64].astype(np.float64)), atol=TOLERANCE, rtol=0)


@pytest.mark.parametrize("name", SHIPPED)
def test_onnx_export_matches_sb3(shipped: dict, name: str) -> None:
    onnxruntime = pytest.importorskip("onnxruntime")
    agent, obs = shipped[name]
    session = onnxruntime.InferenceSession(str(RESULTS / name / "policy.onnx"), providers=["CPUExecutionProvider"])
    (got,) = session.run(["action"], {"observation": obs})
    difference = np.abs(got - agent.predict(obs)).max()
    print(f"{name}: max |onnx - sb3| = {difference:.2e}")
    assert difference <= TOLERANCE


def fresh_agent(algo: str, **policy_kwargs: object) -> Agent:
    """An untrained `algo` agent on the residual task, with made-up normalization statistics."""
    record = RunRecord(algo=algo, env_id="fvvha_gym/ValveLiftRandom-v1", env_kwargs={"residual_scale": 2.0}, hyperparams={}, seed=0, n_envs=1, timesteps=0)
    venv = make_env(record.env_id, record.env_kwargs, 1, 0, num_threads=1)
    normalization = VecNormalize(venv, norm_reward=False)
    rng = np.random.default_rng(3)
    normalization.obs_rms.mean = rng.normal(0, 0.3, 16)
    normalization.obs_rms.var = rng.uniform(0.01, 2.0, 16)
    normalization.training = False
    cls = {"sac": SAC, "td3": TD3, "ppo": PPO}[algo]
    extra = {"use_sde": True} if algo in ("sac", "ppo") else {}
    model = cls("MlpPolicy", normalization, device="cpu", seed=1, policy_kwargs=policy_kwargs or None, **extra)
    return Agent(model, normalization, record.algo, record.env_id, record.env_kwargs, dataclasses.asdict(record))


@pytest.mark.parametrize(("algo", "activation"), [("td3", torch.nn.ReLU), ("ppo", torch.nn.Tanh), ("sac", torch.nn.ELU), ("ppo", torch.nn.LeakyReLU)])
def test_each_algorithm_and_activation_exports_the_same_function(tmp_path: Path, algo: str, activation: type) -> None:
    agent = fresh_agent(algo, activation_fn=activation, net_arch=[32, 24])
    obs = rollout_observations(agent, seed=1)[:2000]
    path = tmp_path / "policy.safetensors"
    write_policy(agent, path, name=algo)
    expected = agent.predict(obs)
    assert np.abs(NativePolicy(path).predict(obs) - expected).max() <= TOLERANCE
    onnxruntime = pytest.importorskip("onnxruntime")
    write_onnx(network_of(agent), tmp_path / "policy.onnx")
    session = onnxruntime.InferenceSession(str(tmp_path / "policy.onnx"), providers=["CPUExecutionProvider"])
    assert np.abs(session.run(["action"], {"observation": obs})[0] - expected).max() <= TOLERANCE


def test_unsupported_policies_are_refused_naming_what() -> None:
    with pytest.raises(AgentError, match="GELU"):
        network_of(fresh_agent("sac", activation_fn=torch.nn.GELU))

    class Projection(BaseFeaturesExtractor):
        def __init__(self, observation_space: object) -> None:
            super().__init__(observation_space, features_dim=8)  # type: ignore[arg-type]
            self.linear = torch.nn.Linear(16, 8)

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            return self.linear(obs)

    with pytest.raises(AgentError, match="features extractor Projection"):
        network_of(fresh_agent("td3", features_extractor_class=Projection))
    agent = dataclasses.replace(fresh_agent("sac"), algo="a2c")
    with pytest.raises(AgentError, match="unsupported algorithm 'a2c'"):
        network_of(agent)


def test_the_export_command_writes_both_files(tmp_path: Path) -> None:
    out, onnx_file = tmp_path / "p.safetensors", tmp_path / "p.onnx"
    done = subprocess.run(
        [sys.executable, "-m", "agents.export", str(RESULTS / "residual"), "--out", str(out), "--onnx", str(onnx_file), "--name", "renamed"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert NativePolicy(out).name == "renamed" and onnx_file.stat().st_size > 10_000
    # The same tensors and metadata as the shipped export, but for the name;
    # the task and its arguments as the core and the package read them
    # (the shipped file was written before some names changed).
    shipped_path = RESULTS / "residual" / "policy.safetensors"
    assert NativePolicy(out)._core.task_config == NativePolicy(shipped_path)._core.task_config
    with safe_open(str(out), "numpy") as written, safe_open(str(shipped_path), "numpy") as shipped_file:
        new, old = [json.loads(f.metadata()["fvvha_policy"]) for f in (written, shipped_file)]
        assert new["env_kwargs"] == _config.current_names(old["env_kwargs"], warn=False)
        rest = [{k: v for k, v in m.items() if k not in ("name", "env_kwargs", "task_config")} for m in (new, old)]
        assert rest[0] == rest[1]
        assert sorted(written.keys()) == sorted(shipped_file.keys())
        for key in written.keys():
            np.testing.assert_array_equal(written.get_tensor(key), shipped_file.get_tensor(key))
    missing = subprocess.run([sys.executable, "-m", "agents.export", str(tmp_path), "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert missing.returncode == 2 and "no such model file" in missing.stderr


def test_whole_episodes_in_rust_are_the_python_environments_episodes() -> None:
    """The native run of an episode is the vector environment's episode with
    the same policy acting from Python: bit for bit, every metric."""
    policy = NativePolicy(RESULTS / "residual" / "policy.safetensors")
    native = Controller.exported("residual", policy)
    in_python = dataclasses.replace(native, native=None, act=lambda obs: policy.predict(obs.astype(np.float64)))
    env_id = policy.env_id
    for group in evaluation.groups("paper", 1, 2, env_id)[::5] + evaluation.groups("randomized-plants", 3, 1, env_id):
        python, python_trace = run_group(in_python, group, trace=True)
        rust, rust_trace = run_group(native, group, trace=True)
        assert python == rust, group.name
        assert python_trace is not None and rust_trace is not None
        assert (python_trace.time, python_trace.lift, python_trace.command) == (rust_trace.time, rust_trace.lift, rust_trace.command)


def test_native_and_torch_evaluations_differ_only_as_the_loop_amplifies_rounding() -> None:
    """Torch's float32 actions and the native float64 ones differ by a few
    1e-6; the closed loop amplifies any such difference (a one-ulp change of
    every torch action moves single episodes' RMS error by up to 15 %), so
    episodes agree statistically, not one by one: the mean RMS error of the
    set agrees within what one ulp of torch's own actions changes, widened to 5 %."""
    agent = load(RESULTS / "residual")
    torch_controller = Controller.learned("residual", agent)
    one_ulp = dataclasses.replace(torch_controller, act=lambda obs: np.nextafter(agent.predict(obs).astype(np.float32), np.float32(2)).astype(np.float64))
    native_controller = Controller.exported("residual", NativePolicy(RESULTS / "residual" / "policy.safetensors"))
    (group,) = evaluation.groups("random", 8, 1, agent.env_id)
    mean = {name: np.mean([r.rms_error_mm for r in run_group(c, group)[0]]) for name, c in [("torch", torch_controller), ("ulp", one_ulp), ("native", native_controller)]}
    print({name: round(float(value), 5) for name, value in mean.items()})
    assert abs(mean["native"] - mean["torch"]) <= max(0.05 * mean["torch"], 2 * abs(mean["ulp"] - mean["torch"]))


def test_simulate_with_a_policy_runs_its_task_and_differs_from_the_baseline() -> None:
    path = RESULTS / "residual" / "policy.safetensors"
    learned = fvvha_gym.simulate(policy=path, cycles=2, record_every=10)
    baseline = fvvha_gym.simulate("bif", cycles=2, record_every=10)
    assert learned.termination is None and len(learned.cycles) == 2
    assert not np.array_equal(learned.trajectory["command"], learned.trajectory["baseline_command"])
    assert learned.cycles[1]["rms_error"] != baseline.cycles[1]["rms_error"]
    # The same episode from the same seed; the trajectory is that of the recorded ticks.
    again = fvvha_gym.simulate(policy=NativePolicy(path), cycles=2, record_every=10)
    assert again.cycles == learned.cycles
    # An early end is reported: a bound the policy's first cycle exceeds.
    bounded = fvvha_gym.simulate(policy=path, cycles=2, max_lift_error_mm=1e-4)
    assert bounded.termination == "lift_error" and bounded.cycles == []


def test_bad_policy_files_and_inputs_raise_typed_errors(tmp_path: Path) -> None:
    good = (RESULTS / "residual" / "policy.safetensors").read_bytes()
    with pytest.raises(FileNotFoundError):
        NativePolicy(tmp_path / "none.safetensors")
    for name, data in [("truncated", good[: len(good) // 2]), ("empty", b""), ("altered", good[:-2] + bytes([good[-2] ^ 1]) + good[-1:])]:
        (tmp_path / name).write_bytes(data)
        with pytest.raises(fvvha_gym.PolicyFileError, match="not a valid policy container"):
            NativePolicy(tmp_path / name)
    policy = NativePolicy(RESULTS / "residual" / "policy.safetensors")
    obs = np.zeros(16, dtype=np.float32)
    with pytest.raises(fvvha_gym.InvalidInputError, match="shape"):
        policy.predict(obs[:15])
    with pytest.raises(fvvha_gym.InvalidInputError, match="shape"):
        policy.predict(obs.reshape(2, 2, 4))
    bad = np.zeros((3, 16))
    bad[2, 4] = np.nan
    with pytest.raises(fvvha_gym.InvalidInputError, match=r"row 2.*entry 4 \(`reference_0.5ms`\)"):
        policy.predict(bad)
    with pytest.raises(TypeError, match="float32 or float64"):
        policy.predict(np.zeros(16, dtype=np.int64))
    assert policy.predict(np.zeros((0, 16))).shape == (0, 1)
    with pytest.raises(ValueError, match="baseline 'bif'"):
        fvvha_gym.simulate("pid", policy=policy)
    gains_policy = RESULTS / "gains" / "policy.safetensors"
    with pytest.raises(fvvha_gym.InvalidInputError, match="observes"):
        fvvha_gym.simulate(policy=gains_policy, action_mode="residual")


def test_evaluate_native_reports_the_agents_from_their_policy_files(tmp_path: Path) -> None:
    def evaluate(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "agents.evaluate", *args], cwd=ROOT, capture_output=True, text=True, timeout=600)

    out = tmp_path / "report"
    done = evaluate("--agent", f"residual={RESULTS / 'residual'}", "--native", "--controllers", "--sets", "random", "--episodes", "2", "--output", str(out), "--no-figures")
    assert done.returncode == 0, done.stderr
    (row,) = json.loads((out / "report.json").read_text())
    policy = NativePolicy(RESULTS / "residual" / "policy.safetensors")
    (group,) = evaluation.groups("random", 2, 1, policy.env_id)
    results, _ = run_group(Controller.exported("residual", policy), group)
    assert (row["controller"], row["episodes"]) == ("residual", 2)
    assert row["rms_error_mm"] == pytest.approx(np.mean([r.rms_error_mm for r in results]), rel=1e-9)
    # A run folder without an export is refused, saying how to make one.
    bare = tmp_path / "bare"
    bare.mkdir()
    for name in ("model.zip", "run.json", "vecnormalize.pkl"):
        (bare / name).write_bytes((RESULTS / "residual" / name).read_bytes())
    refused = evaluate("--agent", f"bare={bare}", "--native", "--controllers", "--sets", "random", "--episodes", "1", "--output", str(out))
    assert refused.returncode == 2 and "agents.export" in refused.stderr
