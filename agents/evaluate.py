"""Evaluates saved agents against the analytic controllers (BIF, noBIF, PID,
BIF+ILC) on the same scenarios with the same seeds, and writes a report folder.

    python -m agents.evaluate --agent residual=agents/results/v2/residual --agent gains=agents/results/v2/gains \\
        --output agents/results

An agent is a run folder (its model selected on validation, ``best/``, where
it has one) or a model file, or a configuration's folder whose subfolders are
its runs (one per training seed), as ``agents.sweep`` writes them. Agents trained on another plant (the ``-v0`` and ``-v1`` ids) are evaluated on
their own, with the analytic controllers on that plant, in a section of their
own. Writes ``report.json`` (one row per controller and evaluation set, over
all its seeds), ``report_seeds.json`` (one row per training seed),
``report_targets.json``, ``report.md`` and PNG figures into ``--output``.
With ``--native`` each run acts from its exported ``policy.safetensors``
(``python -m agents.export``), whole in Rust, without torch.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch

from fvvha_gym import DEFAULT_ENV_ID, NativePolicy
from fvvha_gym.agents import RUN_FILE, load, run_folder_of

from .aggregate import aggregate_row, paired_comparisons, summary_lines, target_lines, targets
from .config import RunRecord, check_env_id, model_path_of
from .errors import AgentError, run_command
from .evaluation import ANALYTIC, EVALUATION_SETS, Controller, Evaluation, evaluate, plant_kwargs
from .validation import shipped_model
from .report import SEED_ROW_KEYS, markdown, plot_rms, plot_seed_strip, plot_traces, write_json

#: The exported policy beside each model.
POLICY_FILE = "policy.safetensors"


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m agents.evaluate", description=__doc__.split("\n\n")[0])
    p.add_argument("--agent", action="append", default=[], metavar="NAME=PATH", help="a saved agent: model .zip, run folder, or a folder of run folders (its seeds); repeatable")
    p.add_argument("--controllers", nargs="*", default=list(ANALYTIC), help=f"analytic controllers among {', '.join(ANALYTIC)} (default: all)")
    p.add_argument("--sets", nargs="*", default=list(EVALUATION_SETS), help=f"evaluation sets among {', '.join(EVALUATION_SETS)} (default: all)")
    p.add_argument("--episodes", type=int, default=30, help="episodes (seeds) of the random and randomized-plant sets; default %(default)s")
    p.add_argument("--paper-seeds", type=int, default=3, help="seeds per paper case; default %(default)s")
    p.add_argument("--env", default=None, help=f"environment id whose valve and gains every controller runs on (default: the agents' recorded id, else {DEFAULT_ENV_ID})")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap intervals; default %(default)s")
    p.add_argument("--output", type=Path, required=True, help="report folder")
    p.add_argument("--no-figures", action="store_true", help="tables only")
    p.add_argument("--native", action="store_true", help=f"run each agent's exported {POLICY_FILE} in Rust instead of the torch model")
    return p


def parse_agent(text: str) -> tuple[str, Path]:
    name, sep, path = text.partition("=")
    if not sep:
        path, name = text, Path(text).stem if Path(text).suffix == ".zip" else Path(text).name
    if not name or not path:
        raise AgentError(f"--agent: expected NAME=PATH, got {text!r}")
    if name in ANALYTIC:
        raise AgentError(f"--agent: {name!r} is the name of an analytic controller; choose another")
    return name, Path(path)


def run_folders(path: Path) -> list[Path]:
    """A run folder or model file -> [it]; a configuration folder (its runs in
    subfolders, e.g. seed0, seed1, ...) -> its run folders, by name."""
    if path.is_dir() and not (path / RUN_FILE).is_file():
        runs = sorted(p for p in path.iterdir() if (p / RUN_FILE).is_file())
        if not runs:
            raise AgentError(f"{path}: neither a run folder (no {RUN_FILE}) nor a folder of run folders")
        return runs
    return [path]


@dataclass
class PlantGroup:
    """The controllers evaluated on one plant: the analytic ones and the agents trained on it."""

    env_id: str
    learned: list[Controller] = field(default_factory=list)
    records: dict[str, list[dict[str, Any]]] = field(default_factory=dict)


def learned_controller(name: str, run: Path, native: bool) -> tuple[RunRecord, Controller]:
    """A run's record and its controller: the torch model, or with `native` its exported policy."""
    if not native:
        agent = load(shipped_model(run))
        return RunRecord(**agent.record), Controller.learned(name, agent)
    folder = run_folder_of(model_path_of(run))
    policy_file = folder / POLICY_FILE
    if not policy_file.is_file():
        raise AgentError(f"--native: {policy_file} is missing; export it with python -m agents.export {folder} --out {policy_file}")
    record = RunRecord.load(folder)
    return record, Controller.exported(name, NativePolicy(policy_file), record.seed)


def plant_groups(args: argparse.Namespace) -> list[PlantGroup]:
    """The agents by plant (valve, gains and version of their ids), every
    agent's seeds loaded; the real-valve plant first."""
    groups: dict[tuple[Any, ...], PlantGroup] = {}
    names: set[str] = set()
    for text in args.agent:
        name, path = parse_agent(text)
        if name in names:
            raise AgentError(f"--agent: the name {name!r} is given twice")
        names.add(name)
        loaded = [learned_controller(name, run, args.native) for run in run_folders(path)]
        records = [record for record, _ in loaded]
        first = records[0]
        for record in records[1:]:
            if (record.algo, record.env_id, record.env_kwargs) != (first.algo, first.env_id, first.env_kwargs):
                raise AgentError(f"--agent {name}: its runs differ in algorithm, id or arguments; one configuration per name")
        seeds = [record.seed for record in records]
        if len(set(seeds)) != len(seeds):
            raise AgentError(f"--agent {name}: two runs have the same seed {seeds}")
        env_id = args.env or first.env_id
        if plant_kwargs(first.env_id) != plant_kwargs(env_id):
            raise AgentError(f"--agent {name}: trained on {first.env_id}, whose valve and gains differ from --env {env_id}'s")
        key = (env_id.rpartition("-")[2], tuple(sorted(plant_kwargs(env_id).items())))
        group = groups.setdefault(key, PlantGroup(env_id))
        group.learned += [controller for _, controller in loaded]
        group.records[name] = [asdict(record) for record in records]
    if not groups:
        env_id = args.env or DEFAULT_ENV_ID
        check_env_id(env_id)
        return [PlantGroup(env_id)]
    # The newest version first: its section opens the report and carries the targets.
    return sorted(groups.values(), key=lambda g: -int(g.env_id.rpartition("-v")[2]))


@dataclass
class GroupReport:
    group: PlantGroup
    evaluation: Evaluation
    rows: list[dict[str, Any]]
    seed_rows: list[dict[str, Any]]
    comparisons: list[dict[str, Any]]


def report_of(group: PlantGroup, evaluation: Evaluation, seed: int) -> GroupReport:
    rows, seed_rows = [], []
    for name, by_set in evaluation.results.items():
        env_id = group.records[name][0]["env_id"] if name in group.records else group.env_id
        for evaluation_set, results in by_set.items():
            rows.append(aggregate_row(name, evaluation_set, results, evaluation.runs(name), env_id, seed))
            if name in group.records:
                for run_seed, run in evaluation.per_seed(name, evaluation_set):
                    seed_rows.append({**aggregate_row(name, evaluation_set, run, 1, env_id, seed), "seed": run_seed})
    learned = {name: evaluation.runs(name) for name in group.records}
    return GroupReport(group, evaluation, rows, seed_rows, paired_comparisons(evaluation.results, learned, seed))


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.episodes < 1 or args.paper_seeds < 1:
        raise AgentError("--episodes and --paper-seeds must be positive")
    for name in args.controllers:
        if name not in ANALYTIC:
            raise AgentError(f"unknown controller {name!r}; choose among {', '.join(ANALYTIC)}")
    for name in args.sets:
        if name not in EVALUATION_SETS:
            raise AgentError(f"unknown evaluation set {name!r}; choose among {', '.join(EVALUATION_SETS)}")
    if args.env is not None:
        check_env_id(args.env)
    torch.set_num_threads(1)
    groups = plant_groups(args)
    if not args.controllers and not any(g.learned for g in groups):
        raise AgentError("nothing to evaluate: give --agent or --controllers")

    started = time.monotonic()
    reports = []
    for group in groups:
        controllers = [Controller.analytic(name, group.env_id) for name in args.controllers] + group.learned
        evaluation = evaluate(controllers, args.sets, args.episodes, args.paper_seeds, group.env_id, progress=lambda m: print(m, file=sys.stderr))
        reports.append(report_of(group, evaluation, args.seed))

    # Everything is computed before anything is written.
    main_report = reports[0]
    command = "python -m agents.evaluate " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    wall = {name: [r["wall_seconds"] for r in records] for g in groups for name, records in g.records.items()}
    judged = targets(main_report.rows, main_report.comparisons, {n: wall[n] for n in main_report.group.records}) if main_report.group.records else []
    args.output.mkdir(parents=True, exist_ok=True)
    write_json([row for r in reports for row in r.rows], args.output / "report.json")
    write_json([row for r in reports for row in r.seed_rows], args.output / "report_seeds.json", SEED_ROW_KEYS)
    (args.output / "report_targets.json").write_text(json.dumps(judged, indent=2) + "\n")
    figures: list[Path] = []
    if not args.no_figures:
        figures = plot_traces(main_report.evaluation.traces, args.output) + plot_rms(main_report.rows, args.output)
        figures += plot_seed_strip(main_report.seed_rows, main_report.rows, args.output)
    sections = []
    for i, r in enumerate(reports):
        summary = (summary_lines(r.comparisons) if r.comparisons else []) + (target_lines(judged) if i == 0 else [])
        version = r.group.env_id.rpartition("-")[2]
        title = "# Learned versus backstepping tracking" if i == 0 else f"# The `-{version}` agents, on their own plant"
        sections.append(markdown(r.rows, r.evaluation, figures if i == 0 else [], summarized(r.group.records), args.seed, command, r.group.env_id, summary, title))
    (args.output / "report.md").write_text("\n".join(sections))
    count = sum(len(r.evaluation.results) for r in reports)
    print(f"evaluated {count} controllers in {time.monotonic() - started:.0f} s; report: {args.output / 'report.md'}")
    return 0


def summarized(records: Mapping[str, list[dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """One record per configuration for the report's agent table: its seeds listed, its longest training."""
    out = {}
    for name, runs in records.items():
        longest = max(runs, key=lambda r: r["wall_seconds"])
        out[name] = {**longest, "seed": ", ".join(str(r["seed"]) for r in runs)}
    return out


if __name__ == "__main__":
    sys.exit(run_command(main))
