"""Trains a grid of agent configurations x seeds as Ray Tune trials (needs the
``sweep`` extra).

    python -m agents.sweep --configs residual gains residual-ilc --seeds 0 1 2 \\
        --output agents/results/v2

Every trial calls :func:`agents.train.train` on ``<output>/<config>/seed<N>``
(``agents.train --config <config> --seed <N>``), so the run folders are those
of ``agents.train`` and ``agents.evaluate`` reads them. Locally Ray starts on
this machine with as many CPUs as it has cores; ``--address`` joins an
existing cluster (whose workers must see ``--output``). Each trial takes
``--cpus-per-trial`` CPUs, and its torch and Rust threads are set to as many.

``--resume`` continues an interrupted sweep (Ctrl-C, a killed worker) with
the grid it was started with: finished runs are kept as they are, interrupted
ones continue from their newest saved model or checkpoint; ``--resume
--timesteps N`` also trains every run below N steps on to N. A grid may also
come from a YAML file (``--grid``) with the keys of :data:`GRID_KEYS`.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import socket
import sys
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from fvvha_gym.agents import MODEL_FILE, NORMALIZATION_FILE, REPLAY_BUFFER_FILE, RUN_FILE, companion

from .config import RunRecord, _read_yaml, load_configs
from .errors import AgentError, run_command
from .train import train

#: The keys of a grid file, and what they hold.
GRID_KEYS = {
    "configs": "configuration names of agents/configs.yml",
    "seeds": "training seeds",
    "timesteps": "environment steps per run (default: each configuration's)",
    "train_args": "further agents.train options, e.g. [--n-envs, '8']",
}
#: The sweep's own record in the output folder: its grid, checked on --resume.
SWEEP_FILE = "sweep.json"
#: Ray Tune's experiment state, under the output folder.
TUNE_DIR = ".tune"
EXPERIMENT = "sweep"
CHECKPOINT_PATTERN = re.compile(r"model_(\d+)_steps\.zip")
REPO_ROOT = Path(__file__).resolve().parent.parent


@dataclass
class Grid:
    configs: list[str]
    seeds: list[int]
    timesteps: int | None = None
    train_args: list[str] = field(default_factory=list)

    @classmethod
    def from_mapping(cls, table: Any, source: str) -> Grid:
        if not isinstance(table, Mapping):
            raise AgentError(f"{source}: a grid must be a mapping with keys {', '.join(GRID_KEYS)}")
        unknown = sorted(set(table) - set(GRID_KEYS))
        if unknown:
            raise AgentError(f"{source}: unknown grid key(s) {', '.join(map(str, unknown))}; known: {', '.join(GRID_KEYS)}")
        configs, seeds = table.get("configs"), table.get("seeds")
        if not isinstance(configs, list) or not configs or not all(isinstance(c, str) for c in configs):
            raise AgentError(f"{source}: configs must be a non-empty list of configuration names, got {configs!r}")
        if not isinstance(seeds, list) or not seeds or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
            raise AgentError(f"{source}: seeds must be a non-empty list of integers >= 0, got {seeds!r}")
        timesteps = table.get("timesteps")
        if timesteps is not None and (not isinstance(timesteps, int) or isinstance(timesteps, bool) or timesteps < 1):
            raise AgentError(f"{source}: timesteps must be a positive integer, got {timesteps!r}")
        train_args = table.get("train_args") or []
        if not isinstance(train_args, list) or not all(isinstance(a, str) for a in train_args):
            raise AgentError(f"{source}: train_args must be a list of strings, got {train_args!r}")
        for duplicated, values in (("configs", configs), ("seeds", seeds)):
            if len(set(values)) != len(values):
                raise AgentError(f"{source}: {duplicated} lists a value twice: {values!r}")
        return cls(list(configs), list(seeds), timesteps, list(train_args))

    def check(self) -> None:
        known = load_configs()
        unknown = [c for c in self.configs if c not in known]
        if unknown:
            raise AgentError(f"unknown configuration(s) {', '.join(map(repr, unknown))}; agents/configs.yml has {', '.join(known)}")
        reserved = {"--config", "--seed", "--output", "--resume", "--torch-threads", "--num-threads"}
        clash = sorted(reserved & {a.split("=")[0] for a in self.train_args})
        if clash:
            raise AgentError(f"train_args: {', '.join(clash)} are set by the sweep itself")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m agents.sweep", description=__doc__.split("\n\n")[0])
    p.add_argument("--configs", nargs="+", metavar="NAME", help="configurations of agents/configs.yml")
    p.add_argument("--seeds", nargs="+", type=int, metavar="N", help="training seeds")
    p.add_argument("--timesteps", type=int, help="environment steps per run (default: each configuration's)")
    p.add_argument("--grid", type=Path, help=f"a YAML grid file with keys {', '.join(GRID_KEYS)} (instead of --configs/--seeds)")
    p.add_argument("--output", type=Path, required=True, help="folder of the run folders <config>/seed<N>")
    p.add_argument("--resume", action="store_true", help="continue the sweep in --output with its recorded grid; with --timesteps, runs below that budget (finished ones too) train on to it")
    p.add_argument("--address", help="address of an existing Ray cluster (default: start Ray on this machine)")
    p.add_argument("--cpus-per-trial", type=int, default=1, help="CPUs (and torch and Rust threads) per trial; default %(default)s")
    p.add_argument("--max-concurrent", type=int, help="trials at a time (default: as many as the CPUs allow)")
    p.add_argument("--checkpoint-freq", type=int, default=25_000, help="environment steps between checkpoints, what a killed trial resumes from; default %(default)s")
    p.add_argument("--eval-freq", type=int, default=50_000, help="environment steps between a run's periodic evaluations (0: none); default %(default)s")
    p.add_argument("--max-failures", type=int, default=2, help="retries of a trial whose worker died; default %(default)s")
    p.add_argument("train_args", nargs="*", metavar="-- TRAIN_ARGS", help="further agents.train options after --")
    return p


def grid_of(args: argparse.Namespace) -> Grid:
    if args.grid is not None:
        if args.configs or args.seeds or args.timesteps is not None or args.train_args:
            raise AgentError("--grid replaces --configs, --seeds, --timesteps and the train options; give one or the other")
        if not args.grid.is_file():
            raise AgentError(f"--grid: no such file {args.grid}")
        return Grid.from_mapping(_read_yaml(args.grid), str(args.grid))
    table: dict[str, Any] = {"configs": args.configs, "seeds": args.seeds, "train_args": args.train_args}
    if args.timesteps is not None:
        table["timesteps"] = args.timesteps
    return Grid.from_mapping(table, "the command line")


def run_folder(output: Path, config: str, seed: int) -> Path:
    return output / config / f"seed{seed}"


def resume_point(folder: Path) -> Path | None:
    """The newest saved state of an unfinished run: its ``model.zip`` (saved
    on interruption) or its newest checkpoint; None when it has neither."""
    candidates: list[tuple[int, Path]] = []
    if (folder / MODEL_FILE).is_file():
        candidates.append((RunRecord.load(folder).num_timesteps, folder / MODEL_FILE))
    for path in (folder / "checkpoints").glob("model_*_steps.zip"):
        match = CHECKPOINT_PATTERN.fullmatch(path.name)
        if match:
            candidates.append((int(match.group(1)), path))
    return max(candidates)[1] if candidates else None


def checkpoint_steps(path: Path) -> int:
    """The steps of a checkpoint (0 for a run's own model.zip, which resumes as it is)."""
    match = CHECKPOINT_PATTERN.fullmatch(path.name)
    return int(match.group(1)) if match else 0


def finish_at_checkpoint(folder: Path, checkpoint: Path, record: RunRecord, budget: int | None) -> RunRecord:
    """A run killed after its checkpoint reached the budget: that checkpoint,
    with its statistics and replay buffer, becomes the run's model."""
    shutil.copyfile(checkpoint, folder / MODEL_FILE)
    for kind, name in (("vecnormalize", NORMALIZATION_FILE), ("replay_buffer", REPLAY_BUFFER_FILE)):
        if companion(checkpoint, kind).is_file():
            shutil.copyfile(companion(checkpoint, kind), folder / name)
    record.status = "finished"
    record.num_timesteps = checkpoint_steps(checkpoint)
    record.timesteps = budget or record.timesteps
    record.save(folder)
    return record


class TuneProgress(BaseCallback):
    """Reports a trial's step count to Ray Tune every `every` environment steps."""

    def __init__(self, every: int) -> None:
        super().__init__()
        self.every = every
        self.last = 0

    def _on_step(self) -> bool:
        if self.num_timesteps - self.last >= self.every:
            self.last = self.num_timesteps
            from ray import tune

            tune.report({"num_timesteps": self.num_timesteps})
        return True


def run_trial(params: Mapping[str, Any]) -> None:
    """One Ray Tune trial: trains (or resumes, or leaves finished) one run folder."""
    from ray import tune

    if Path(params["cwd"]).is_dir():
        # Tune starts a trial in its own folder; the run folders are relative to the sweep's.
        os.chdir(params["cwd"])
    folder = Path(params["folder"])
    threads = str(params["threads"])
    common = ["--torch-threads", threads, "--no-progress", "--checkpoint-freq", str(params["checkpoint_freq"]), "--eval-freq", str(params["eval_freq"])]
    record = RunRecord.load(folder) if (folder / RUN_FILE).is_file() else None
    budget = int(params["timesteps"][1]) if params["timesteps"] else None
    # A finished run trains on only where a resumed sweep raised the budget above its steps.
    if record is None or record.status != "finished" or (budget is not None and record.num_timesteps < budget):
        start = resume_point(folder) if record is not None else None
        if record is not None and start is not None and checkpoint_steps(start) >= (budget or record.timesteps):
            record = finish_at_checkpoint(folder, start, record, budget)
        else:
            if start is not None:
                argv = ["--resume", str(start), *common, *params["timesteps"]]
            else:
                if record is not None:
                    # Started, but killed before anything was saved: nothing to keep.
                    (folder / RUN_FILE).unlink()
                argv = ["--config", params["config"], "--seed", str(params["seed"]), "--output", str(folder), "--num-threads", threads, *common, *params["timesteps"], *params["train_args"]]
            record = train(argv, extra_callbacks=[TuneProgress(int(params["checkpoint_freq"]))]).record
        if record.status != "finished":
            raise RuntimeError(f"{folder}: training ended {record.status}")
    tune.report({"num_timesteps": record.num_timesteps, "wall_seconds": record.wall_seconds})


def sweep_trial(config: Mapping[str, Any]) -> None:
    """The Tune trainable: one grid point."""
    run_trial(config["trial"])


def trial_name(trial: Any) -> str:
    return f"{trial.config['trial']['config']}-seed{trial.config['trial']['seed']}"


def check_address(address: str) -> None:
    """Fails fast, naming the address, where nothing listens at host:port."""
    if address == "auto":
        return
    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit():
        raise AgentError(f"--address {address!r}: expected host:port, ray://host:port or auto")
    try:
        socket.create_connection((host, int(port)), timeout=5).close()
    except OSError as error:
        raise AgentError(f"--address {address!r}: no Ray cluster reachable there ({error})") from None


def start_ray(address: str | None) -> None:
    import ray

    if address is None:
        # Ray starts its workers at nice 15, behind everything else on a shared
        # machine; here the trials are the work.
        os.environ.setdefault("RAY_worker_niceness", "0")
        # Workers import this package from the repository, as the driver does.
        runtime_env: dict[str, Any] = {"env_vars": {"PYTHONPATH": os.pathsep.join(filter(None, [str(REPO_ROOT), os.environ.get("PYTHONPATH")]))}}
        ray.init(num_cpus=os.cpu_count(), include_dashboard=False, runtime_env=runtime_env, log_to_driver=False)
        return
    remote_env: dict[str, Any] = {"py_modules": [str(REPO_ROOT / "agents")], "excludes": ["results/"]}
    try:
        ray.init(address=address, runtime_env=remote_env, log_to_driver=False)
    except (ConnectionError, RuntimeError, TimeoutError) as error:
        raise AgentError(f"--address {address!r}: cannot connect to a Ray cluster: {error}") from None


def prepare(args: argparse.Namespace, output: Path) -> Grid:
    """The grid to run, recorded in (or, with --resume, read from) the output folder."""
    sweep_file = output / SWEEP_FILE
    if args.resume:
        if not sweep_file.is_file():
            raise AgentError(f"--resume: {output} holds no sweep ({SWEEP_FILE} is missing)")
        state = json.loads(sweep_file.read_text())
        recorded = Grid.from_mapping(state["grid"], str(sweep_file))
        given = args.grid is not None or args.configs or args.seeds
        if given and replace(grid_of(args), timesteps=recorded.timesteps) != recorded:
            raise AgentError(f"--resume: the grid given differs from the one {sweep_file} records; resume without it or use another --output")
        recorded.check()
        if args.timesteps is not None and args.timesteps != recorded.timesteps:
            # A new budget: runs below it train on to it, runs at or above it stay as they are.
            recorded.timesteps = args.timesteps
            state["grid"] = asdict(recorded)
            state.setdefault("resumed_with", []).append(sys.argv[1:])
            sweep_file.write_text(json.dumps(state, indent=2) + "\n")
        return recorded
    grid = grid_of(args)
    grid.check()
    taken = [run_folder(output, c, s) for c in grid.configs for s in grid.seeds if (run_folder(output, c, s) / RUN_FILE).exists()]
    if sweep_file.exists() or taken:
        raise AgentError(f"{output} already holds a sweep or runs ({', '.join(map(str, taken)) or SWEEP_FILE}); continue it with --resume or choose another --output")
    output.mkdir(parents=True, exist_ok=True)
    sweep_file.write_text(json.dumps({"grid": asdict(grid), "command": sys.argv[1:]}, indent=2) + "\n")
    return grid


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    for name in ("cpus_per_trial", "max_concurrent", "max_failures", "checkpoint_freq"):
        value = getattr(args, name)
        if value is not None and value < (0 if name == "max_failures" else 1):
            raise AgentError(f"--{name.replace('_', '-')} must be {'>= 0' if name == 'max_failures' else 'positive'}, got {value}")
    if args.eval_freq < 0:
        raise AgentError("--eval-freq must be >= 0")
    try:
        from ray import tune
    except ImportError:
        raise AgentError("agents.sweep needs Ray Tune: pip install '.[sweep]'") from None
    if args.address is not None:
        check_address(args.address)
    output = args.output.resolve()
    grid = prepare(args, output)
    start_ray(args.address)

    trials: list[dict[str, Any]] = [{"config": c, "seed": s} for c in grid.configs for s in grid.seeds]
    shared = {
        "threads": args.cpus_per_trial,
        "checkpoint_freq": args.checkpoint_freq,
        "eval_freq": args.eval_freq,
        "timesteps": [] if grid.timesteps is None else ["--timesteps", str(grid.timesteps)],
        "train_args": grid.train_args,
    }
    # Locally, run folders as given (relative to here), so run records name no machine's paths;
    # a cluster's workers get absolute ones.
    base = args.output if args.address is None else output
    folders = {(t["config"], t["seed"]): run_folder(base, t["config"], t["seed"]) for t in trials}
    param_space = {
        "trial": tune.grid_search([{**t, **shared, "cwd": os.getcwd(), "folder": str(folders[t["config"], t["seed"]])} for t in trials])
    }
    trainable = tune.with_resources(sweep_trial, {"cpu": args.cpus_per_trial})
    storage = output / TUNE_DIR
    experiment = storage / EXPERIMENT
    # The run folders, not Tune's experiment state, say what is done: a resumed
    # sweep runs every grid point again, and a finished one returns at once.
    if experiment.exists():
        shutil.rmtree(experiment)
    tuner = tune.Tuner(
        trainable,
        param_space=param_space,
        tune_config=tune.TuneConfig(max_concurrent_trials=args.max_concurrent, trial_name_creator=trial_name, trial_dirname_creator=trial_name),
        run_config=tune.RunConfig(
            name=EXPERIMENT,
            storage_path=str(storage),
            failure_config=tune.FailureConfig(max_failures=args.max_failures),
            verbose=1,
        ),
    )
    results = tuner.fit()
    errors = [results[i].error for i in range(len(results)) if results[i].error is not None]
    # The run folders say what is done (an interrupted fit leaves trials it never started).
    unfinished = []
    for (config, seed), folder in folders.items():
        record = RunRecord.load(folder) if (folder / RUN_FILE).is_file() else None
        state = "not started" if record is None else f"{record.status}, {record.num_timesteps} steps, {record.wall_seconds:.0f} s"
        print(f"{config} seed {seed}: {state}")
        if record is None or record.status != "finished":
            unfinished.append(folder)
    if errors:
        print(f"{len(errors)} trial(s) failed ({errors[0]}); fix and continue with --resume --output {args.output}", file=sys.stderr)
        return 1
    if unfinished:
        print(f"{len(unfinished)} of {len(trials)} runs unfinished; continue with --resume --output {args.output}", file=sys.stderr)
        return 130
    print(f"{len(trials)} runs in {args.output}")
    return 0

if __name__ == "__main__":
    sys.exit(run_command(main))
