"""Trains a stable-baselines3 agent on an fvvha_gym environment.

    python -m agents.train --algo sac --env fvvha_gym/ValveLiftRandomized-v3 \\
        --env-kwargs nominal_share=0.3 --timesteps 400000 --n-envs 8 --seed 0 --output runs/sac-residual
    python -m agents.train --config residual --seed 0 --output runs/residual

``--config NAME`` takes the algorithm, id, environment arguments,
hyperparameter overrides and timesteps of a configuration of
``agents/configs.yml``; options given on the command line win.

The output folder receives ``run.json`` (algorithm, environment id and
arguments, hyperparameters, seed, versions, status), ``model.zip`` with
``vecnormalize.pkl`` (normalization statistics) and, for off-policy
algorithms, ``replay_buffer.pkl``; ``best/`` (the model selected on the
validation episodes with the landing bound applied, :mod:`agents.validation`),
``checkpoints/`` and ``tensorboard/``. Ctrl-C (or SIGTERM) saves the current
model and its companions; ``--resume <model or folder>`` continues a run to
its ``--timesteps``.

Seeds: the run's seed N seeds the agent; the environments' seeds come from
separate streams of ``numpy.random.SeedSequence(N)`` (its spawned children:
training, validation, and one per resume), so that no resumed run trains on
another stream's episodes. A configuration with a ``constraint`` trains
with a Lagrange multiplier on the cost, or one per bounded part of it
(:mod:`agents.constraint`).
"""

from __future__ import annotations

import argparse
import copy
import signal
import sys
import threading
import time
from dataclasses import dataclass, replace
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from fvvha_gym import DEFAULT_ENV_ID
from fvvha_gym.agents import MODEL_FILE, NORMALIZATION_FILE, REPLAY_BUFFER_FILE, RUN_FILE, companion

from .config import (
    RunRecord,
    agent_config,
    algorithm,
    check_env_id,
    constructor_kwargs,
    load_hyperparams,
    load_model,
    make_env,
    model_path_of,
    normalization_kwargs,
    parse_pairs,
    run_folder_of,
)
from .constraint import AdaptMultiplier, CostPenalty, constraints_from, recorded_constraints
from .errors import AgentError, run_command
from .validation import DEFAULT_LANDING_BOUND, SelectOnValidation

#: The streams of a run's SeedSequence: children 0 (training), 1 (validation)
#: and 2, whose child k seeds the k-th resume.
TRAIN_STREAM, VALIDATION_STREAM, RESUME_STREAM = (0,), (1,), (2,)
#: Seed offset of the validation environments of runs recorded before the
#: seed streams (their record has ``seed_streams`` false).
EVAL_SEED_OFFSET = 1_000_000


def stream_seed(seed: int, key: tuple[int, ...]) -> int:
    """The environment seed of stream `key` of run seed `seed`: the state of
    the child ``SeedSequence(seed).spawn`` gives at that key, as a 62-bit
    integer (copy i of a batch takes it + i)."""
    words = np.random.SeedSequence(seed, spawn_key=key).generate_state(2, np.uint32)
    return (int(words[0]) << 30) ^ int(words[1])


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m agents.train", description=__doc__.split("\n\n")[0])
    p.add_argument("--config", help="a configuration of agents/configs.yml (algorithm, id, arguments, timesteps)")
    p.add_argument("--algo", help="sac, td3 or ppo (taken from run.json with --resume)")
    p.add_argument("--env", help=f"environment id (default {DEFAULT_ENV_ID}; taken from run.json with --resume)")
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE", help="environment arguments; values in JSON, e.g. action_mode=gains randomize='{\"m\": [0.8, 1.2]}'")
    p.add_argument("--timesteps", type=int, help="total environment steps (default: the hyperparameter file's n_timesteps)")
    p.add_argument("--n-envs", type=int, help="parallel environments in the Rust batch (default: the file's n_envs, else 8)")
    p.add_argument("--seed", type=int, default=0, help="seed of the agent and of environment i (seed + i); default %(default)s")
    p.add_argument("--output", type=Path, help="output folder (required unless --resume)")
    p.add_argument("--hyperparams", type=Path, help="hyperparameter file (default agents/hyperparams/<algo>.yml)")
    p.add_argument("--override", nargs="*", default=[], metavar="KEY=VALUE", help="hyperparameters over the file's, values in JSON, e.g. learning_starts=100")
    p.add_argument("--eval-freq", type=int, default=20_000, help="environment steps between validation rounds, which select best/ (0: none); default %(default)s")
    p.add_argument("--eval-episodes", type=int, default=8, help="episodes of the validation set; default %(default)s")
    p.add_argument("--landing-bound", type=float, default=DEFAULT_LANDING_BOUND, help="mean hardest landing [m/s] of an admissible validation round; default %(default)s")
    p.add_argument("--constraint", nargs="*", metavar="KEY=VALUE", help="constraint settings over the configuration's (budget, learning_rate, update_every, multiplier, max_multiplier, part); a configuration with several constraints takes none")
    p.add_argument("--checkpoint-freq", type=int, default=50_000, help="environment steps between checkpoints (0: none); default %(default)s")
    p.add_argument("--num-threads", type=int, help="threads of the Rust batch (default: every core)")
    p.add_argument("--torch-threads", type=int, default=1, help="torch threads; small networks gain nothing from more (default %(default)s)")
    p.add_argument("--resume", type=Path, metavar="MODEL", help="continue from a checkpoint, a model.zip or a run folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def shrink_action_output(model: BaseAlgorithm, scale: float) -> None:
    """Scales the initial weights of the layer that outputs the action (the
    mean for stochastic policies), so that a residual starts near zero."""
    policy = model.policy
    heads = [getattr(policy, "action_net", None)]
    for actor_name in ("actor", "actor_target"):
        actor = getattr(policy, actor_name, None)
        if actor is not None:
            linear = [m for m in actor.mu.modules() if isinstance(m, torch.nn.Linear)]
            heads.append(linear[-1])
    with torch.no_grad():
        for head in heads:
            if isinstance(head, torch.nn.Linear):
                head.weight.mul_(scale)
                head.bias.mul_(scale)


class HoldActor(BaseCallback):
    """Holds the actor (its target, and SAC's entropy coefficient) at their
    initial values for the first `steps` environment steps, so that the
    critic first learns the values of the initial policy (a residual near
    zero: the baseline itself) instead of the actor following a critic that
    has seen almost nothing. The algorithm still takes its actor updates;
    they are undone before each collection of steps, so every step of the
    hold is taken by the initial policy, and the actor's optimizer starts
    afresh when the hold ends. The hold counts the model's steps, so a run
    resumed within it holds to the same step."""

    def __init__(self, steps: int) -> None:
        super().__init__()
        self.steps = steps
        self.initial: dict[str, Any] | None = None

    def _held_parts(self) -> dict[str, Any]:
        parts = {name: getattr(self.model, name, None) for name in ("actor", "actor_target", "log_ent_coef")}
        return {name: part for name, part in parts.items() if part is not None}

    def _on_training_start(self) -> None:
        if self.model.num_timesteps < self.steps:
            self.initial = {name: copy.deepcopy(part.state_dict() if hasattr(part, "state_dict") else part.detach().clone()) for name, part in self._held_parts().items()}

    def _on_rollout_start(self) -> None:
        self._restore()

    def _on_training_end(self) -> None:
        self._restore()  # a run stopped within the hold saves the initial actor

    def _restore(self) -> None:
        if self.initial is None:
            return
        if self.model.num_timesteps >= self.steps:
            self.initial = None
            self.model.actor.optimizer.state.clear()  # type: ignore[attr-defined]
            return
        with torch.no_grad():
            for name, part in self._held_parts().items():
                if hasattr(part, "load_state_dict"):
                    part.load_state_dict(self.initial[name])
                else:
                    part.copy_(self.initial[name])

    def _on_step(self) -> bool:
        return True


class RecordProgress(BaseCallback):
    """Writes the run record's step count and wall time every `every` vector
    steps (with the checkpoints), so that a run killed without saving still
    says how far it got and how long that took."""

    def __init__(self, record: RunRecord, folder: Path, started: float, every: int) -> None:
        super().__init__()
        self.record, self.folder, self.started, self.every = record, folder, started, every

    def _on_step(self) -> bool:
        if self.n_calls % self.every == 0:
            wall = round(self.record.wall_seconds + time.monotonic() - self.started, 1)
            replace(self.record, num_timesteps=int(self.model.num_timesteps), wall_seconds=wall).save(self.folder)
        return True


def positive(name: str, value: int | None) -> None:
    if value is not None and value < 1:
        raise AgentError(f"{name} must be a positive integer, got {value}")


def save_run(model: BaseAlgorithm, folder: Path, record: RunRecord, status: str, started: float) -> None:
    """The model and everything needed to reload or continue it."""
    model.save(folder / MODEL_FILE)
    normalization = model.get_vec_normalize_env()
    if normalization is not None:
        normalization.save(str(folder / NORMALIZATION_FILE))
    if isinstance(model, OffPolicyAlgorithm):
        model.save_replay_buffer(folder / REPLAY_BUFFER_FILE)
    record.status = status
    record.num_timesteps = int(model.num_timesteps)
    record.wall_seconds = round(record.wall_seconds + time.monotonic() - started, 1)
    record.save(folder)


def new_record(args: argparse.Namespace) -> RunRecord:
    config = agent_config(args.config) if args.config is not None else None
    algo = args.algo or (config.algo if config else None)
    if algo is None or args.output is None:
        raise AgentError("--algo (or --config) and --output are required (unless --resume)")
    env_id = args.env or (config.env if config else DEFAULT_ENV_ID)
    check_env_id(env_id)
    overrides = {**(config.override if config else {}), **parse_pairs("--override", args.override)}
    hyperparams = load_hyperparams(algo, env_id, args.hyperparams, overrides)
    env_kwargs = {
        **(hyperparams.get("env_kwargs") or {}),
        **(config.env_kwargs if config else {}),
        **parse_pairs("--env-kwargs", args.env_kwargs),
    }
    candidates = (args.timesteps, config.timesteps if config else None, hyperparams.get("n_timesteps"))
    timesteps = next((t for t in candidates if t is not None), None)
    if timesteps is None:
        raise AgentError("--timesteps is required: the hyperparameter entry has no n_timesteps")
    n_envs = args.n_envs or hyperparams.get("n_envs", 8)
    configured = config.constraint if config else None
    constraint: dict[str, Any] | list[dict[str, Any]] | None = None
    if isinstance(configured, list):
        if args.constraint is not None:
            raise AgentError(f"--constraint overrides one constraint; configuration {args.config!r} has {len(configured)}")
        constraint = constraints_from(configured, "--constraint")
    elif configured is not None or args.constraint is not None:
        table = {**(configured or {}), **parse_pairs("--constraint", args.constraint or [])}
        constraint = constraints_from(table, "--constraint")[0]
    return RunRecord(
        algo=algo,
        env_id=env_id,
        env_kwargs=env_kwargs,
        hyperparams=hyperparams,
        seed=args.seed,
        n_envs=int(n_envs),
        timesteps=int(timesteps),
        num_threads=args.num_threads,
        config=args.config,
        constraint=constraint,
        seed_streams=True,
    )


def training_env(record: RunRecord, seed: int, normalization_file: Path | None) -> tuple[VecEnv, list[CostPenalty]]:
    """The training environments and, for a constrained run, the penalty
    wrappers (one per constraint) whose multipliers :class:`AdaptMultiplier` adapts."""
    venv = make_env(record.env_id, record.env_kwargs, record.n_envs, seed, record.num_threads)
    penalties = []
    for constraint in recorded_constraints(record.constraint):
        venv = penalty = CostPenalty(venv, constraint["multiplier"], constraint.get("part", "cost"))
        penalties.append(penalty)
    return _normalized(record, venv, normalization_file), penalties


def _normalized(record: RunRecord, venv: VecEnv, normalization_file: Path | None) -> VecEnv:
    settings = normalization_kwargs(record.hyperparams)
    if settings is None:
        return venv
    if normalization_file is not None:
        if not normalization_file.is_file():
            raise AgentError(f"{normalization_file}: the normalization statistics to resume with are missing")
        loaded = VecNormalize.load(str(normalization_file), venv)
        loaded.training = True
        return loaded
    return VecNormalize(venv, **settings)


@dataclass
class Outcome:
    """A finished or interrupted training run."""

    model: BaseAlgorithm
    output: Path
    record: RunRecord


def main(argv: Sequence[str] | None = None) -> int:
    outcome = train(argv)
    record = outcome.record
    if record.status == "interrupted":
        print(f"interrupted at step {record.num_timesteps}; saved {outcome.output / MODEL_FILE}; continue with --resume {outcome.output}", file=sys.stderr)
        return 130
    print(f"trained {record.algo} on {record.env_id} for {record.num_timesteps} steps in {record.wall_seconds:.0f} s; saved {outcome.output / MODEL_FILE}")
    return 0


def train(argv: Sequence[str] | None = None, extra_callbacks: Sequence[BaseCallback] = ()) -> Outcome:
    """Trains (or resumes) as the command line `argv` says; saves on the way out.
    `extra_callbacks` run beside the checkpoints and evaluations (a sweep's progress reports)."""
    args = parser().parse_args(argv)
    for name in ("timesteps", "n_envs", "eval_episodes", "torch_threads", "num_threads"):
        positive(f"--{name.replace('_', '-')}", getattr(args, name))
    if args.eval_freq < 0 or args.checkpoint_freq < 0:
        raise AgentError("--eval-freq and --checkpoint-freq must be >= 0")
    torch.set_num_threads(args.torch_threads)
    command = list(argv if argv is not None else sys.argv[1:])
    run = resumed_run(args, command) if args.resume is not None else new_run(args, command)
    return learn(run, args, extra_callbacks)


@dataclass
class Run:
    """A model ready to learn, its run folder and record (saved), and the
    penalty wrappers of a constrained run (one per constraint)."""

    model: BaseAlgorithm
    output: Path
    record: RunRecord
    penalties: list[CostPenalty]


def resumed_run(args: argparse.Namespace, command: list[str]) -> Run:
    """The run of ``--resume``: its model, normalization statistics and replay
    buffer, on fresh training episodes; `command` joins its resumes."""
    model_file = model_path_of(args.resume)
    output = run_folder_of(model_file)
    record = RunRecord.load(output)
    for name, given, saved in (("--config", args.config, record.config), ("--algo", args.algo, record.algo), ("--env", args.env, record.env_id)):
        if given is not None and given != saved:
            raise AgentError(f"{name} {given!r} differs from the resumed run's {saved!r}")
    if args.timesteps is not None:
        record.timesteps = args.timesteps
    # The resumed run continues with fresh episodes, reproducibly: the
    # k-th resume has a stream of its own.
    if record.seed_streams:
        env_seed = stream_seed(record.seed, (*RESUME_STREAM, len(record.resumed_with)))
    else:
        env_seed = record.seed + int(load_model(record.algo, model_file).num_timesteps)
    statistics = companion(model_file, "vecnormalize") if normalization_kwargs(record.hyperparams) is not None else None
    venv, penalties = training_env(record, env_seed, statistics)
    model = load_model(record.algo, model_file, env=venv, tensorboard_log=str(output / "tensorboard"))
    buffer = companion(model_file, "replay_buffer")
    if isinstance(model, OffPolicyAlgorithm):
        if not buffer.is_file():
            raise AgentError(f"{buffer}: the replay buffer to resume with is missing")
        model.load_replay_buffer(buffer)
    if model.num_timesteps >= record.timesteps:
        raise AgentError(f"{model_file} is at {model.num_timesteps} steps, not below --timesteps {record.timesteps}")
    record.resumed_with.append(command)
    record.save(output)
    return Run(model, output, record, penalties)


def new_run(args: argparse.Namespace, command: list[str]) -> Run:
    """A new model in the new run folder ``--output``, its record holding `command`."""
    record = new_record(args)
    output = args.output
    if (output / RUN_FILE).exists():
        raise AgentError(f"{output} already holds a run; use --resume {output} or another --output")
    output.mkdir(parents=True, exist_ok=True)
    cls = algorithm(record.algo)
    venv, penalties = training_env(record, stream_seed(record.seed, TRAIN_STREAM), None)
    try:
        model = cls(
            record.hyperparams.get("policy", "MlpPolicy"),
            venv,
            seed=record.seed,
            device="cpu",
            verbose=0,
            tensorboard_log=str(output / "tensorboard"),
            **constructor_kwargs(record.hyperparams, int(np.prod(venv.action_space.shape or (1,)))),
        )
    except (TypeError, ValueError) as error:
        raise AgentError(f"hyperparameters of {record.algo} for {record.env_id}: {error}") from None
    scale = record.hyperparams.get("initial_action_scale")
    if scale is not None:
        shrink_action_output(model, float(scale))
    record.command = command
    record.save(output)
    return Run(model, output, record, penalties)


def training_callbacks(run: Run, args: argparse.Namespace, started: float) -> list[BaseCallback]:
    """Progress records and checkpoints, the constraint's multiplier and the
    validation rounds, as the options ask."""
    record, output = run.record, run.output
    callbacks: list[BaseCallback] = []
    per_env = lambda steps: max(1, steps // record.n_envs)  # noqa: E731 - callback frequencies count vector steps
    if args.checkpoint_freq:
        callbacks.append(RecordProgress(record, output, started, per_env(args.checkpoint_freq)))
        callbacks.append(
            CheckpointCallback(
                per_env(args.checkpoint_freq),
                str(output / "checkpoints"),
                name_prefix="model",
                save_replay_buffer=isinstance(run.model, OffPolicyAlgorithm),
                save_vecnormalize=True,
            )
        )
    warmup = int(record.hyperparams.get("actor_warmup_steps", 0))
    if warmup:
        if not hasattr(run.model, "actor"):
            raise AgentError(f"actor_warmup_steps needs an actor-critic algorithm with an actor (sac, td3), not {record.algo}")
        callbacks.append(HoldActor(warmup))
    for penalty, constraint in zip(run.penalties, recorded_constraints(record.constraint)):
        callbacks.append(AdaptMultiplier(penalty, constraint))
    if args.eval_freq:
        first = stream_seed(record.seed, VALIDATION_STREAM) if record.seed_streams else record.seed + EVAL_SEED_OFFSET
        seeds = [first + i for i in range(args.eval_episodes)]
        callbacks.append(SelectOnValidation(output, record.env_id, record.env_kwargs, seeds, per_env(args.eval_freq), args.landing_bound))
    return callbacks


def learn(run: Run, args: argparse.Namespace, extra_callbacks: Sequence[BaseCallback]) -> Outcome:
    """Trains `run` to its record's timesteps and saves it, finished, interrupted or failed."""
    model, output, record = run.model, run.output, run.record
    started = time.monotonic()
    callbacks = [*extra_callbacks, *training_callbacks(run, args, started)]
    # Both signals save the run, even where SIGINT came in ignored (a background job).
    # Only the main thread may install handlers; elsewhere (a sweep's trial thread)
    # the periodic checkpoints are what an interruption resumes from.
    in_main_thread = threading.current_thread() is threading.main_thread()
    stopper = StopOnSignal()
    signals = (signal.SIGINT, signal.SIGTERM)
    previous = {sig: signal.signal(sig, stopper.handle) for sig in signals} if in_main_thread else {}
    try:
        model.learn(
            record.timesteps - model.num_timesteps,
            callback=CallbackList([stopper, *callbacks]),
            tb_log_name=record.algo,
            reset_num_timesteps=False,
            progress_bar=not args.no_progress,
        )
    except KeyboardInterrupt:  # a second signal, or one before the first step
        save_run(model, output, record, "interrupted", started)
        return Outcome(model, output, record)
    except Exception as error:
        save_run(model, output, record, f"failed: {type(error).__name__}: {error}", started)
        raise
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    save_run(model, output, record, "interrupted" if stopper.received else "finished", started)
    return Outcome(model, output, record)


class StopOnSignal(BaseCallback):
    """Ends training after the step in which SIGINT or SIGTERM arrived,
    instead of raising wherever the signal lands: raised in the middle of a
    checkpoint's write, it truncated the file and ended the run as failed.
    A second signal raises at once."""

    def __init__(self) -> None:
        super().__init__()
        self.received = False

    def handle(self, signum: int, frame: FrameType | None) -> Any:
        if self.received:
            raise KeyboardInterrupt
        self.received = True

    def _on_step(self) -> bool:
        return not self.received


if __name__ == "__main__":
    sys.exit(run_command(main))
