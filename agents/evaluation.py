"""One evaluation loop for analytic and learned controllers: the same
scenarios, plants and seeds for every controller, per-episode metrics, and
their summary with 95 % confidence intervals.

Evaluation sets, all on the sensors of the evaluated id (:func:`sensors_of`:
``-v2``'s realistic sensors, else the noise of :data:`SENSOR_NOISE`):

- ``paper``: the paper's cases 1-4 on the nominal plant (case 1 at 12, 10,
  8 and 5 mm, case 2, case 3 = transient lift, case 4 = transient speed);
- ``random``: the random scenario (120-1200 r/min, 5-12 mm, 220-300 deg CA)
  on the nominal plant;
- ``randomized-plants``: the random scenario on true plants drawn from
  :func:`held_out_randomization`, ranges 1.5 times as wide as the training
  ones of the evaluated environment version (``fvvha_gym.RANDOMIZATION_V2``
  for ``-v2``, ``DEFAULT_RANDOMIZATION`` for ``-v1``, ``RANDOMIZATION_V0``
  for ``-v0``), so part of the plants lie outside what any agent trained on
  the registered ids has seen;
- ``mismatch``: the single-parameter changes of the plant crate's
  ``mismatch`` example (:data:`MISMATCHES`: valve flow gain -20 %, friction
  x1.5, moving mass +20 %), each on random cycles, the controllers keeping
  the nominal model.

Every controller runs on the plant (valve file) and gain set of one
environment id: the agents' recorded one, or ``--env``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

import fvvha_gym
from fvvha_gym import DEFAULT_RANDOMIZATION, RANDOMIZATION_V0, RANDOMIZATION_V2, NativePolicy, _config
from fvvha_gym.agents import Agent
from fvvha_gym.policy import EPISODE_KEYS, training_kwargs
from fvvha_gym.vector import ValveLiftVectorEnv

EVALUATION_SETS = ("paper", "random", "randomized-plants", "mismatch")
ANALYTIC = ("bif", "nobif", "pid", "bif+ilc")
#: Sensor noise of the evaluation sets on ids with ideal sensors (``-v0``,
#: ``-v1``): the mismatch table's (docs/controllers.md): lift 5 um, pressures
#: 5 kPa, spool 0.01 units (standard deviations).
SENSOR_NOISE = {"lift": 5e-6, "p_b": 5e3, "p_c": 5e3, "p_d": 5e3, "spool": 0.01}
#: The ``mismatch`` set: the true plant's single-parameter changes of the
#: ``mismatch`` example, as factors on the nominal parameters. The friction
#: force is mu_d delta (sigma_0 z + sigma_1 dz/dt + sigma_2 v) (eqs. 14-16),
#: so sigma_0..2 x1.5 is the whole friction force x1.5.
MISMATCHES: dict[str, dict[str, float]] = {
    "valve-flow-gain-20%": {"c_dc": 0.8},
    "friction-x1.5": {"sigma0": 1.5, "sigma1": 1.5, "sigma2": 1.5},
    "moving-mass+20%": {"m": 1.2},
}
#: Environment arguments that choose the plant and the gains of an id.
PLANT_KEYS = ("valve", "gains", "estimator", "seat_logic", "integrator", "substeps")


def plant_kwargs(env_id: str) -> dict[str, Any]:
    """The valve file, the gain set, what the analytic controllers read
    through (estimator, seat logic) and the plant's integrator of a registered id."""
    registered = gym.spec(env_id).kwargs
    return {key: registered[key] for key in PLANT_KEYS if key in registered}


def sensors_of(env_id: str) -> Any:
    """The sensors of the evaluation sets on `env_id`: the id's own where it
    registers realistic ones (``-v2``), else :data:`SENSOR_NOISE`."""
    registered = gym.spec(env_id).kwargs.get("sensor_noise")
    return SENSOR_NOISE if registered in (None, "ideal") else registered


def held_out_randomization(env_id: str) -> dict[str, tuple[float, float]]:
    """Held-out true-plant factor ranges: the training ranges of the id's
    version widened 1.5x about 1."""
    training = RANDOMIZATION_V0 if env_id.endswith("-v0") else DEFAULT_RANDOMIZATION if env_id.endswith("-v1") else RANDOMIZATION_V2
    return {name: (1.0 - 1.5 * (1.0 - low), 1.0 + 1.5 * (high - 1.0)) for name, (low, high) in training.items()}
#: Engine cycles of a steady or random episode; the first one settles the
#: delay measurement (eqs. 18-20) and is not scored.
STEADY_CYCLES = 3
#: Seeds of the evaluation, apart from those of training and validation
#: (62-bit seeds of each run's SeedSequence streams; runs recorded before the
#: streams: seed + i and seed + 1 000 000 + i).
SEED_BASE = 2_000_000


@dataclass(frozen=True)
class Group:
    """Episodes of one scenario in one evaluation set: one batch, one seed each."""

    evaluation_set: str
    name: str
    kwargs: dict[str, Any]
    seeds: tuple[int, ...]


def groups(evaluation_set: str, episodes: int, paper_seeds: int, env_id: str) -> list[Group]:
    """The episode groups of an evaluation set on the plant of `env_id`."""
    noisy = {"sensor_noise": sensors_of(env_id)}
    if evaluation_set == "paper":
        seeds = tuple(SEED_BASE + i for i in range(paper_seeds))
        cases: list[tuple[str, dict[str, Any]]] = [(f"case1-{lift}mm", {"engine_speed_rpm": 1200.0, "lift_mm": float(lift), "cycles": STEADY_CYCLES}) for lift in (12, 10, 8, 5)]
        cases += [
            ("case2", {"engine_speed_rpm": 120.0, "lift_mm": 12.0, "cycles": STEADY_CYCLES}),
            ("case3", {"scenario": "transient-lift"}),
            ("case4", {"scenario": "transient-speed"}),
        ]
        return [Group("paper", name, {**kwargs, **noisy}, seeds) for name, kwargs in cases]
    seeds = tuple(SEED_BASE + 10_000 + i for i in range(episodes))
    if evaluation_set == "random":
        return [Group("random", "random", {"scenario": "random", "cycles": STEADY_CYCLES, **noisy}, seeds)]
    if evaluation_set == "randomized-plants":
        kwargs = {"scenario": "random", "cycles": STEADY_CYCLES, "randomize": held_out_randomization(env_id), **noisy}
        return [Group("randomized-plants", "randomized-plants", kwargs, seeds)]
    if evaluation_set == "mismatch":
        # One fixed true plant per change: a range of width 0, drawn in every episode.
        return [
            Group("mismatch", name, {"scenario": "random", "cycles": STEADY_CYCLES, "randomize": {k: (f, f) for k, f in factors.items()}, **noisy}, seeds)
            for name, factors in MISMATCHES.items()
        ]
    raise ValueError(f"unknown evaluation set {evaluation_set!r}")


@dataclass
class Controller:
    """What is evaluated: environment arguments (action mode, baseline, ...) and
    a policy from a batch of observations to a batch of actions; with
    `native`, the episodes run whole in Rust with that policy instead."""

    name: str
    kwargs: dict[str, Any]
    act: Callable[[np.ndarray], np.ndarray]
    #: The training seed of a learned controller (one of its configuration's runs).
    seed: int | None = None
    native: NativePolicy | None = None

    @classmethod
    def analytic(cls, baseline: str, env_id: str) -> Controller:
        """The baseline alone on the plant and gains of `env_id`: a zero
        residual is exactly the baseline's command."""
        kwargs = {"action_mode": "residual", "baseline": baseline, **plant_kwargs(env_id)}
        return cls(baseline, kwargs, lambda obs: np.zeros((len(obs), 1)))

    @classmethod
    def learned(cls, name: str, agent: Agent) -> Controller:
        kwargs = training_kwargs(agent.env_id, agent.env_kwargs)
        return cls(name, {k: v for k, v in kwargs.items() if k not in EPISODE_KEYS}, agent.predict, agent.record["seed"])

    @classmethod
    def exported(cls, name: str, policy: NativePolicy, seed: int | None = None) -> Controller:
        """An exported policy, run natively (:func:`fvvha_gym.simulate`)."""
        return cls(name, policy.task_kwargs(), policy.predict, seed, native=policy)


#: The sampled signals of a :class:`Trace`.
TRACE_SIGNALS = ("time", "reference", "lift", "command", "spool")


@dataclass
class Trace:
    """One episode's trajectory, one sample per agent step (SI, valve units;
    the true spool position), and why it ended early, if it did."""

    time: list[float] = field(default_factory=list)
    reference: list[float] = field(default_factory=list)
    lift: list[float] = field(default_factory=list)
    command: list[float] = field(default_factory=list)
    spool: list[float] = field(default_factory=list)
    #: The termination reason of an episode that ended before its last cycle.
    termination: str | None = None

    def arrays(self) -> dict[str, np.ndarray]:
        return {key: np.asarray(getattr(self, key)) for key in TRACE_SIGNALS}


@dataclass
class EpisodeResult:
    """Scores of one episode over its scored cycles (SI, mm for errors)."""

    max_abs_error_mm: float
    rms_error_mm: float
    seating_velocity_m_s: float
    delay_deg: float
    valve_effort: float
    failed: bool
    termination: str | None
    #: The valve-event spec over the scored cycles: the worst late closing
    #: [ms, deg CA] and bounce [mm] (NaN where no cycle measured them), and
    #: the share of cycles that met the spec.
    late_closing_ms: float = float("nan")
    late_closing_deg: float = float("nan")
    bounce_mm: float = float("nan")
    spec_met_share: float = float("nan")
    #: The episode group (scenario) it belongs to, for per-scenario scores.
    group: str = ""


def score(cycles: list[dict[str, float | None]], failed: bool, termination: str | None) -> EpisodeResult:
    """Per-episode scores from the per-cycle metrics, the first cycle left out;
    RMS values are time-weighted (a cycle lasts 120/rpm s)."""
    scored = cycles[1:]
    if not scored:
        nan = float("nan")
        return EpisodeResult(nan, nan, nan, nan, nan, failed, termination)
    # A metric a cycle could not measure is None; here it is NaN, which nanmean skips.
    column = lambda key: np.array([np.nan if c[key] is None else c[key] for c in scored], dtype=float)  # noqa: E731
    weights = 120.0 / column("rpm")
    weights /= weights.sum()
    delays = column("delay_deg")
    worst = lambda key: float(np.nanmax(column(key))) if np.isfinite(column(key)).any() else float("nan")  # noqa: E731
    return EpisodeResult(
        max_abs_error_mm=float(column("max_abs_error").max() * 1e3),
        rms_error_mm=float(np.sqrt(weights @ column("rms_error") ** 2) * 1e3),
        seating_velocity_m_s=float(column("seating_velocity").max()),
        delay_deg=float(np.nanmean(delays)) if np.isfinite(delays).any() else float("nan"),
        valve_effort=float(np.sqrt(weights @ column("command_rms") ** 2)),
        failed=failed,
        termination=termination,
        late_closing_ms=worst("late_closing_ms"),
        late_closing_deg=worst("late_closing_deg"),
        bounce_mm=worst("bounce_mm"),
        spec_met_share=float(np.mean([bool(c["spec_met"]) for c in scored])),
    )


def step_timing(kwargs: Mapping[str, Any]) -> tuple[int, float]:
    """Control ticks per agent step and seconds per tick of the episodes these
    environment arguments make, as the environment reads them: the tick is
    that of their own nominal plant, whose sample rate ``params`` may set."""
    config = _config.build_config(**kwargs)
    return int(config["decimation"]), 1.0 / config["params"]["sample_rate"]


def run_group(controller: Controller, group: Group, trace: bool = False) -> tuple[list[EpisodeResult], Trace | None]:
    """Runs every episode of `group` once (one batch, one seed per copy) and
    scores it; with `trace`, also records the first episode's trajectory."""
    kwargs = {**controller.kwargs, **group.kwargs}
    steps = fvvha_gym.episode_steps(**kwargs)
    if controller.native is not None:
        return run_native_group(controller.native, kwargs, steps, group.seeds, trace)
    # Without autoreset, a copy whose episode ended is left alone: the batch
    # simulates only the episodes still running.
    env = ValveLiftVectorEnv(
        num_envs=len(group.seeds), max_episode_steps=steps, autoreset_mode=AutoresetMode.DISABLED, **kwargs
    )
    decimation, period = step_timing(kwargs)
    obs, _ = env.reset(seed=list(group.seeds))
    n = env.num_envs
    cycles: list[list[dict[str, float | None]]] = [[] for _ in range(n)]
    active = np.ones(n, dtype=bool)
    termination: list[str | None] = [None] * n
    recorded = Trace() if trace else None
    step = 0
    while active.any():
        actions = controller.act(obs)
        if not np.all(np.isfinite(actions)):
            raise RuntimeError(f"{controller.name} produced non-finite actions")
        obs, _, terminated, truncated, info = env.step(actions)
        step += 1
        if recorded is not None and active[0]:
            recorded.time.append(step * decimation * period)
            recorded.reference.append(float(info["reference"][0]))
            recorded.lift.append(float(info["lift"][0]))
            recorded.command.append(float(info["command"][0]))
            recorded.spool.append(float(info["spool"][0]))
        if "cycle" in info:
            for i in np.flatnonzero(info["_cycle"] & active):
                metrics = info["cycle"]
                cycles[i].append(
                    {name: float(metrics[name][i]) if metrics[f"_{name}"][i] else None for name in fvvha_gym.CYCLE_METRIC_NAMES}
                )
        for i in np.flatnonzero(terminated & active):
            termination[i] = str(info["termination_reason"][i])
        active &= ~(terminated | truncated)
    env.close()
    results = [score(cycles[i], termination[i] is not None, termination[i]) for i in range(n)]
    if recorded is not None:
        recorded.termination = termination[0]
    return results, recorded


def run_native_group(
    policy: NativePolicy, kwargs: dict[str, Any], steps: int, seeds: tuple[int, ...], trace: bool
) -> tuple[list[EpisodeResult], Trace | None]:
    """:func:`run_group` for an exported policy: each episode runs whole in
    Rust (the GIL released, so one thread per core), with the same
    arguments, seed and step limit as in the vector environment."""
    decimation, _ = step_timing(kwargs)
    kwargs = dict(kwargs)
    scenario, cycles = kwargs.pop("scenario", "steady"), kwargs.pop("cycles", None)

    def episode(index: int) -> fvvha_gym.Simulation:
        # The first episode of a traced group is recorded per tick, the others hardly at all.
        every = 1 if trace and index == 0 else 2**40
        return fvvha_gym.simulate(scenario=scenario, cycles=cycles, seed=seeds[index], record_every=every, policy=policy, max_episode_steps=steps, **kwargs)

    with ThreadPoolExecutor(max_workers=min(len(seeds), os.cpu_count() or 1)) as pool:
        runs = list(pool.map(episode, range(len(seeds))))
    results = [score(run.cycles, run.termination is not None, run.termination) for run in runs]
    recorded = None
    if trace:
        # The ticks that end each agent step: the samples of run_group's trace.
        t = {key: values[decimation - 1 :: decimation].tolist() for key, values in runs[0].trajectory.items()}
        recorded = Trace(termination=runs[0].termination, **{key: t[key] for key in TRACE_SIGNALS})
    return results, recorded


@dataclass
class Evaluation:
    """Every controller's episode results and traces, by set and group. A
    configuration evaluated with several seeds has its results seed after
    seed (the same episodes each time), its seeds in `seeds`, and the traces
    of its first seed."""

    results: dict[str, dict[str, list[EpisodeResult]]] = field(default_factory=dict)
    traces: dict[str, dict[str, Trace]] = field(default_factory=dict)
    seeds: dict[str, list[int | None]] = field(default_factory=dict)

    def runs(self, name: str) -> int:
        return len(self.seeds.get(name, [None]))

    def per_seed(self, name: str, evaluation_set: str) -> list[tuple[int | None, list[EpisodeResult]]]:
        """A controller's results on a set, split by training seed."""
        results = self.results[name][evaluation_set]
        seeds = self.seeds.get(name, [None])
        size = len(results) // len(seeds)
        return [(seed, results[i * size : (i + 1) * size]) for i, seed in enumerate(seeds)]


#: Groups whose first episode is recorded for the figures.
TRACED = ("case1-12mm", "case1-10mm", "case1-8mm", "case1-5mm", "case2", "case3", "case4", "randomized-plants", "friction-x1.5")


def evaluate(
    controllers: list[Controller],
    evaluation_sets: tuple[str, ...] | list[str],
    episodes: int,
    paper_seeds: int,
    env_id: str,
    progress: Callable[[str], None] = lambda _: None,
) -> Evaluation:
    evaluation = Evaluation()
    for controller in controllers:
        by_set = evaluation.results.setdefault(controller.name, {})
        evaluation.seeds.setdefault(controller.name, []).append(controller.seed)
        seed = "" if controller.seed is None else f" seed {controller.seed}"
        for evaluation_set in evaluation_sets:
            for group in groups(evaluation_set, episodes, paper_seeds, env_id):
                progress(f"{controller.name}{seed}: {group.name} ({len(group.seeds)} episodes)")
                results, trace = run_group(controller, group, trace=group.name in TRACED)
                for result in results:
                    result.group = group.name
                by_set.setdefault(evaluation_set, []).extend(results)
                if trace is not None:
                    evaluation.traces.setdefault(group.name, {}).setdefault(controller.name, trace)
    return evaluation


def describe_sets(env_id: str) -> Mapping[str, str]:
    ranges = ", ".join(f"{k} {lo:.3g}-{hi:.3g}" for k, (lo, hi) in held_out_randomization(env_id).items())
    sensors = sensors_of(env_id)
    noise = "sensor noise: lift 5 um, pressures 5 kPa, spool 0.01 units (std)" if sensors is SENSOR_NOISE else f"the id's sensors ({sensors!r})"
    changes = "; ".join(f"{name}: " + ", ".join(f"{k} x{f:g}" for k, f in factors.items()) for name, factors in MISMATCHES.items())
    return {
        "paper": f"paper cases 1-4 on the nominal plant (case 1 at 12/10/8/5 mm, case 2 at 120 r/min, case 3 transient lift, case 4 transient speed); {noise}",
        "random": f"random cycles (120-1200 r/min, 5-12 mm, 220-300 deg CA), nominal plant, {STEADY_CYCLES} cycles per episode; {noise}",
        "randomized-plants": f"random cycles on held-out true plants, factors {ranges} (training: 2/3 of each half-width); {noise}",
        "mismatch": f"random cycles on true plants with one change each ({changes}), controllers on the nominal model; {noise}",
    }
