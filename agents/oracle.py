"""Oracle reference scores: per steady scenario, the best *fixed* residual
profile over the engine cycle on top of BIF, found by CMA-ES, and its score
next to BIF's.

    python -m agents.oracle --output envs/fvvha_gym/reference_scores.json

The profile is piecewise linear in crank angle: `knots` values, evenly
spaced over the open event (from 10 deg CA before the reference opens to 90
deg CA after it closes, 0 outside and at both ends), added to BIF's command
as the residual action of the id, the same every cycle. It is a feed-forward
with no feedback beyond BIF's own, so what it reaches is a lower bound on
what a controller can do on that scenario.

The search runs on the true plant with ideal sensors (deterministic), over
``SEARCH_CYCLES`` cycles of which the last ``SEARCH_SCORED`` are scored:
the profile pays only once the cycle repeats. It minimizes the mean RMS
lift error of those cycles under the valve-event spec measured against
BIF's own cycles: hardest landing at most BIF's + 0.05 m/s, late closing at
most BIF's, bounce at most BIF's + 0.02 mm (each excess is penalized). It
goes from coarse to fine: IPOP-CMA-ES (the ``cma`` package; each restart
doubles the population and starts from the best profile so far; each
generation one vector-env call) over ``coarse_knots`` from BIF alone, then
over ``knots`` from that profile. The resolution check polishes the
profile (Levenberg-Marquardt, :func:`polish`) at its knots and at twice as
many: a small difference means the knots resolve the profile.
``--resume`` keeps an earlier file's CMA-ES stages and runs the rest again.

The best profile is then scored with the id's own sensors over
``SCORE_SEEDS`` noise seeds (``SCORE_CYCLES`` cycles, the last
``SCORE_SCORED`` scored, the worst over seeds for the spec), next to BIF on
the same seeds. Transient cases and random plants have no fixed optimum and
get no oracle score. :func:`fvvha_gym.normalized_score` reads the file:
0 is BIF, 100 the oracle.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

import fvvha_gym
from fvvha_gym import _config
from fvvha_gym.vector import ValveLiftVectorEnv

from .evaluation import MISMATCHES

#: The id whose plant, sensors and controller the oracle is scored on
#: (``-v2`` has the same, so its scores hold for both).
ENV_ID = "fvvha_gym/ValveLift-v3"
#: The scenarios with a fixed optimum: the paper's case 1 at four lifts and
#: case 2 on the nominal plant, and each mismatch plant at 1200 r/min, 12 mm.
SCENARIOS: dict[str, dict[str, Any]] = {
    **{f"case1-{lift}mm": {"engine_speed_rpm": 1200.0, "lift_mm": float(lift)} for lift in (12, 10, 8, 5)},
    "case2": {"engine_speed_rpm": 120.0, "lift_mm": 12.0},
    **{name: {"engine_speed_rpm": 1200.0, "lift_mm": 12.0, "randomize": {k: (f, f) for k, f in factors.items()}} for name, factors in MISMATCHES.items()},
}
SEARCH_CYCLES, SEARCH_SCORED = 4, 2
SCORE_CYCLES, SCORE_SCORED = 6, 3
SCORE_SEEDS = (0, 1, 2)
#: The window of the profile around the open event [deg CA].
BEFORE_OPENING_DEG, AFTER_CLOSING_DEG = 10.0, 90.0
#: The spec's slack against BIF's own cycles.
LANDING_SLACK, BOUNCE_SLACK_MM = 0.05, 0.02
#: Objective per unit of spec excess [mm of RMS per m/s, per ms, per mm].
LANDING_PENALTY, LATE_PENALTY, BOUNCE_PENALTY = 10.0, 0.1, 1.0
#: The objective of a candidate whose episode terminated early [mm].
FAILED = 100.0


@dataclass
class Settings:
    """The search's settings, stored with the scores."""

    #: The profile's knots: the fine stage's.
    knots: int = 50
    #: The coarse stage's knots; its best profile, resampled to `knots`,
    #: starts the fine stage (coarse to fine, as a mesh is refined).
    coarse_knots: int = 25
    #: Evaluations of the coarse stage, over all its restarts.
    coarse_evaluations: int = 4000
    #: Evaluations of the fine stage (and of the resolution check's stage).
    max_evaluations: int = 8000
    #: At 120 r/min a cycle has ten times the ticks: this share of the evaluations.
    slow_share: float = 0.3
    restarts: int = 2
    sigma0: float = 0.2
    #: The initial step of a stage that starts from a coarser stage's profile.
    refine_sigma0: float = 0.1
    seed: int = 1
    #: Levenberg-Marquardt iterations of the polish, and their stop: a
    #: relative improvement below `polish_tolerance`.
    polish_iterations: int = 30
    polish_tolerance: float = 1e-3
    #: The finite-difference step of the polish's Jacobian [valve units per knot].
    polish_step: float = 0.02


@dataclass
class Cycles:
    """What a controller did on a scenario's scored cycles: the mean RMS and
    the worst of the rest [mm, m/s, ms, deg CA, mm]."""

    rms_mm: float
    max_error_mm: float
    landing_speed: float
    late_closing_ms: float
    late_closing_deg: float
    bounce_mm: float
    spec_met_share: float
    terminated: bool = False

    @classmethod
    def of(cls, cycles: Sequence[dict[str, Any]], terminated: bool) -> Cycles:
        if terminated or not cycles:
            return cls(math.inf, math.inf, math.inf, math.inf, math.inf, math.inf, 0.0, True)
        return cls(
            rms_mm=float(np.mean([c["rms_error"] for c in cycles]) * 1e3),
            max_error_mm=max(c["max_abs_error"] for c in cycles) * 1e3,
            landing_speed=max(c["seating_velocity"] for c in cycles),
            late_closing_ms=max(c["late_closing_ms"] for c in cycles),
            late_closing_deg=max(c["late_closing_deg"] for c in cycles),
            bounce_mm=max(c["bounce_mm"] for c in cycles),
            spec_met_share=float(np.mean([bool(c["spec_met"]) for c in cycles])),
        )


def objective(result: Cycles, bif: Cycles) -> float:
    """Mean RMS [mm] plus the penalties of the spec's excesses over BIF's."""
    if result.terminated:
        return FAILED
    excess = (
        LANDING_PENALTY * max(0.0, result.landing_speed - bif.landing_speed - LANDING_SLACK)
        + LATE_PENALTY * max(0.0, result.late_closing_ms - bif.late_closing_ms)
        + BOUNCE_PENALTY * max(0.0, result.bounce_mm - bif.bounce_mm - BOUNCE_SLACK_MM)
    )
    return result.rms_mm + excess


class Profiles:
    """Runs piecewise-linear residual profiles on one scenario, one vector-env
    copy each, and returns each copy's scored cycles."""

    def __init__(self, scenario: dict[str, Any], knots: int, sensor_noise: Any, cycles: int, scored: int) -> None:
        self.kwargs = {**fvvha_gym.VARIANTS[ENV_ID], **scenario, "sensor_noise": sensor_noise, "cycles": cycles}
        self.scored, self.knots = scored, knots
        self.envs: dict[int, ValveLiftVectorEnv] = {}
        setup = {k: v for k, v in self.kwargs.items() if k not in ("cycles", "residual_scale")}
        probe = fvvha_gym.simulate("bif", cycles=1, record_every=1, **setup)
        decimation = _config.build_config(**self.kwargs)["decimation"]
        rpm = scenario["engine_speed_rpm"]
        period_s = 120.0 / rpm
        reference, t = probe.trajectory["reference"], probe.trajectory["time"]
        open_s = t[reference > 0.0]
        deg_per_s = 6.0 * rpm
        low = open_s.min() * deg_per_s - BEFORE_OPENING_DEG
        high = open_s.max() * deg_per_s + AFTER_CLOSING_DEG
        self.window_deg = (float(low), float(high))
        dt = float(t[1] - t[0])
        steps = fvvha_gym.episode_steps(**self.kwargs)
        # The crank angle at each step's start, and the profile's weights there.
        crank = ((np.arange(steps) * decimation * dt) % period_s) * deg_per_s
        nodes = np.linspace(low, high, knots + 2)
        self.weights = np.stack([np.interp(crank, nodes, np.eye(knots + 2)[j]) for j in range(1, knots + 1)], axis=1)
        self.steps = steps
        self.steps_per_cycle = steps // cycles

    def env(self, n: int) -> ValveLiftVectorEnv:
        if n not in self.envs:
            self.envs[n] = ValveLiftVectorEnv(n, autoreset_mode=AutoresetMode.DISABLED, **self.kwargs)
        return self.envs[n]

    def run(self, profiles: np.ndarray, seed: int = 0) -> list[Cycles]:
        """Each row of `profiles` (knots values in [-1, 1]) on a copy of its own."""
        return self.run_with_errors(profiles, seed)[0]

    def run_with_errors(self, profiles: np.ndarray, seed: int = 0) -> tuple[list[Cycles], np.ndarray]:
        """:meth:`run`, and each copy's lift error at the end of every step
        of the scored cycles [mm] (one row per copy)."""
        n = len(profiles)
        env = self.env(n)
        env.reset(seed=[seed] * n)
        actions = np.clip(profiles @ self.weights.T, -1.0, 1.0).astype(np.float32)
        cycles: list[list[dict[str, Any]]] = [[] for _ in range(n)]
        terminated = np.zeros(n, bool)
        done = np.zeros(n, bool)
        first_scored = self.steps - self.scored * self.steps_per_cycle
        errors = np.zeros((n, self.steps - first_scored))
        for step in range(self.steps):
            _, _, term, trunc, info = env.step(actions[:, step : step + 1])
            if step >= first_scored:
                errors[:, step - first_scored] = (info["lift"] - info["reference"]) * 1e3
            if "cycle" in info:
                metrics = info["cycle"]
                for i in np.flatnonzero(info["_cycle"] & ~done):
                    cycles[i].append({name: metrics[name][i] for name in ("rms_error", "max_abs_error", "seating_velocity", "late_closing_ms", "late_closing_deg", "bounce_mm", "spec_met")})
            terminated |= term & ~done
            done |= term | trunc
            if done.all():
                break
        return [Cycles.of(c[-self.scored :], bool(terminated[i]) or len(c) < self.scored) for i, c in enumerate(cycles)], errors


@dataclass
class Search:
    """One scenario's search: the best profile, its objective and how it converged."""

    scenario: str
    knots: int
    window_deg: tuple[float, float]
    evaluations: int
    best_objective: float
    profile: list[float]
    #: (evaluations, best objective so far) after each generation.
    convergence: list[tuple[int, float]] = field(default_factory=list)
    #: Evaluations at which each run (the first and each restart) started.
    restarts_at: list[int] = field(default_factory=list)
    wall_time_s: float = 0.0


@dataclass
class _Best:
    """The best candidate of a search so far, and the evaluations spent."""

    profile: np.ndarray
    objective: float = math.inf
    evaluations: int = 0


def resampled(profile: Sequence[float], knots: int) -> np.ndarray:
    """`profile` resampled to `knots` values over the same window: the same
    piecewise-linear curve (0 at both ends) read at the new knots."""
    coarse = np.linspace(0.0, 1.0, len(profile) + 2)
    fine = np.linspace(0.0, 1.0, knots + 2)
    return np.interp(fine, coarse, np.concatenate([[0.0], profile, [0.0]]))[1:-1]


def search(name: str, settings: Settings, knots: int, evaluations: int, start: Sequence[float] | None = None) -> tuple[Search, Cycles]:
    """One CMA-ES stage of scenario `name` on ideal sensors, from `start`
    (resampled to `knots`; BIF alone if None); with BIF's cycles there."""
    import cma

    started = time.perf_counter()
    scenario = SCENARIOS[name]
    profiles = Profiles(scenario, knots, None, SEARCH_CYCLES, SEARCH_SCORED)
    bif = profiles.run(np.zeros((1, knots)))[0]
    if scenario["engine_speed_rpm"] < 600.0:
        evaluations = int(evaluations * settings.slow_share)
    x0 = np.zeros(knots) if start is None else resampled(start, knots)
    state = _Best(profile=x0.copy(), objective=objective(profiles.run(x0[None])[0], bif), evaluations=1)
    sigma0 = settings.sigma0 if start is None else settings.refine_sigma0

    def batch(candidates: list[np.ndarray]) -> list[float]:
        results = profiles.run(np.asarray(candidates))
        values = [objective(r, bif) for r in results]
        state.evaluations += len(values)
        best = int(np.argmin(values))
        if values[best] < state.objective:
            state.objective, state.profile = values[best], np.asarray(candidates[best]).copy()
        return values

    convergence: list[tuple[int, float]] = []
    restarts_at: list[int] = []
    # IPOP-CMA-ES: each run doubles the population and starts from the best
    # profile so far; run k gets 2^k shares of the budget, so that every run
    # has about as many generations.
    runs = settings.restarts + 1
    shares = [2**k for k in range(runs)]
    for k, share in enumerate(shares):
        options = {
            "bounds": [-1.0, 1.0],
            "seed": settings.seed + k,
            "verbose": -9,
            "popsize": (4 + int(3 * math.log(knots))) * share,
            "maxfevals": evaluations * share // sum(shares),
            "tolfun": 1e-5,
        }
        es = cma.CMAEvolutionStrategy(state.profile.copy(), sigma0, options)
        restarts_at.append(state.evaluations)
        while not es.stop():
            candidates = es.ask()
            es.tell(candidates, batch(candidates))
            convergence.append((state.evaluations, round(state.objective, 6)))
    result = Search(name, knots, profiles.window_deg, state.evaluations, state.objective, [float(v) for v in state.profile], convergence, restarts_at)
    result.wall_time_s = time.perf_counter() - started
    return result, bif


def polish(name: str, settings: Settings, start: Sequence[float] | np.ndarray) -> tuple[Search, Cycles]:
    """Levenberg-Marquardt from `start` on ideal sensors, the resolution
    check's local refinement: the scored cycles' lift errors are nearly
    linear in the profile, so their Jacobian (one copy per knot, a finite
    difference of `polish_step`) gives Gauss-Newton steps toward the nearest
    optimum at these knots. Each iteration tries four dampings in one
    vector-env call and keeps the best, if it lowers the search's
    :func:`objective` (RMS plus the spec's penalties)."""
    started = time.perf_counter()
    knots = len(start)
    profiles = Profiles(SCENARIOS[name], knots, None, SEARCH_CYCLES, SEARCH_SCORED)
    bif = profiles.run(np.zeros((1, knots)))[0]
    profile = np.asarray(start, dtype=float).copy()
    results, errors = profiles.run_with_errors(profile[None])
    best, error, evaluations = objective(results[0], bif), errors[0], 1
    convergence = [(evaluations, round(best, 6))]
    damping = 1e-2
    for _ in range(settings.polish_iterations):
        step = np.where(profile + settings.polish_step <= 1.0, settings.polish_step, -settings.polish_step)
        _, probed = profiles.run_with_errors(profile[None] + np.diag(step))
        jacobian = ((probed - error[None]) / step[:, None]).T
        normal, gradient = jacobian.T @ jacobian, jacobian.T @ error
        # Knots at a bound that the step would push beyond it stay there
        # (an active set); the step is solved for the others.
        free = ~(((profile >= 1.0) & (gradient < 0.0)) | ((profile <= -1.0) & (gradient > 0.0)))
        normal_free, gradient_free = normal[np.ix_(free, free)], gradient[free]
        scale = np.diag(normal_free) + 1e-9 * np.trace(normal_free) / max(1, free.sum())
        dampings = damping * np.array([0.1, 1.0, 10.0, 100.0])

        def stepped(d: float) -> np.ndarray:
            moved = profile.copy()
            moved[free] -= np.linalg.solve(normal_free + d * np.diag(scale), gradient_free)
            return np.clip(moved, -1.0, 1.0)

        candidates = np.stack([stepped(d) for d in dampings])
        results, tried = profiles.run_with_errors(candidates)
        evaluations += knots + len(candidates)
        values = [objective(r, bif) for r in results]
        k = int(np.argmin(values))
        if values[k] >= best:
            # No damping tried lowers the objective: try stronger ones, or stop.
            damping *= 1e3
            convergence.append((evaluations, round(best, 6)))
            if damping > 1e4:
                break
            continue
        improvement = (best - values[k]) / best
        best, profile, error, damping = values[k], candidates[k], tried[k], dampings[k]
        convergence.append((evaluations, round(best, 6)))
        if improvement < settings.polish_tolerance:
            break
    result = Search(name, knots, profiles.window_deg, evaluations, best, [float(v) for v in profile], convergence, [0])
    result.wall_time_s = time.perf_counter() - started
    return result, bif


def staged_search(name: str, settings: Settings) -> dict[str, Search]:
    """The coarse CMA-ES stage from BIF, then the fine one from its best profile."""
    coarse, _ = search(name, settings, settings.coarse_knots, settings.coarse_evaluations)
    fine, _ = search(name, settings, settings.knots, settings.max_evaluations, start=coarse.profile)
    return {"coarse": coarse, "fine": fine}


def score(name: str, profile: Sequence[float], sensor_noise: Any) -> tuple[Cycles, Cycles]:
    """The profile and BIF over :data:`SCORE_SEEDS` with `sensor_noise`:
    mean RMS, the worst of the rest, the spec's pass rate over all cycles."""
    profiles = Profiles(SCENARIOS[name], len(profile), sensor_noise, SCORE_CYCLES, SCORE_SCORED)
    both = np.stack([np.asarray(profile), np.zeros(len(profile))])
    runs = [profiles.run(both, seed=seed) for seed in SCORE_SEEDS]

    def merged(index: int) -> Cycles:
        rs = [run[index] for run in runs]
        if any(r.terminated for r in rs):
            return Cycles.of([], True)
        return Cycles(
            rms_mm=float(np.mean([r.rms_mm for r in rs])),
            max_error_mm=max(r.max_error_mm for r in rs),
            landing_speed=max(r.landing_speed for r in rs),
            late_closing_ms=max(r.late_closing_ms for r in rs),
            late_closing_deg=max(r.late_closing_deg for r in rs),
            bounce_mm=max(r.bounce_mm for r in rs),
            spec_met_share=float(np.mean([r.spec_met_share for r in rs])),
        )

    return merged(0), merged(1)


def scenario_entry(name: str, settings: Settings, resolution_check: bool, resumed: dict[str, Any] | None = None) -> dict[str, Any]:
    """The staged search (its stages taken from `resumed`, an entry of an
    earlier run with the same settings, if given), the scores of its profile
    with ideal and with the id's sensors, and (if asked) the resolution check."""
    if resumed is None:
        stages = {stage: asdict(found) for stage, found in staged_search(name, settings).items()}
    else:
        stages = {stage: resumed["stages"][stage] for stage in ("coarse", "fine")}
    profile = stages["fine"]["profile"]
    sensors = fvvha_gym.VARIANTS[ENV_ID]["sensor_noise"]
    ideal_oracle, ideal_bif = score(name, profile, None)
    noisy_oracle, noisy_bif = score(name, profile, sensors)
    entry: dict[str, Any] = {
        "kwargs": SCENARIOS[name],
        "profile": profile,
        "stages": stages,
        "ideal_sensors": {"bif": asdict(ideal_bif), "oracle": asdict(ideal_oracle)},
        "id_sensors": {"bif": asdict(noisy_bif), "oracle": asdict(noisy_oracle)},
    }
    if resolution_check:
        entry["resolution"] = resolution(name, settings, profile)
    return entry


def resolution(name: str, settings: Settings, profile: Sequence[float]) -> dict[str, Any]:
    """Refined as a mesh is: the profile found, polished at its own knots
    and, from the same curve, at twice the knots (2k + 1, so that the old
    knots stay knots). If the two polished objectives differ by little, the
    knots resolve what the profile needs; what the fine stage's budget
    leaves is a matter of search, not of resolution."""
    polished = {}
    for key, knots in (("polished", len(profile)), ("doubled_polished", 2 * len(profile) + 1)):
        found, _ = polish(name, settings, resampled(profile, knots))
        polished[key] = {"search": asdict(found), "ideal_sensors_rms_mm": score(name, found.profile, None)[0].rms_mm}
    return polished


def _run(job: tuple[str, Settings, bool, dict[str, Any] | None]) -> tuple[str, dict[str, Any]]:
    name, settings, check, resumed = job
    return name, scenario_entry(name, settings, check, resumed)


def markdown(scores: dict[str, Any]) -> str:
    """The docs' tables of a reference-score file: the scores, then how each search converged."""
    lines = [
        "| scenario | BIF RMS mm | oracle RMS mm | oracle / BIF | oracle: max error mm / landing m/s / late closing ms / bounce mm | ideal sensors: BIF / oracle RMS mm (ratio) |",
        "|---|---:|---:|---:|---|---|",
    ]
    for name, entry in scores["scenarios"].items():
        b, o = entry["id_sensors"]["bif"], entry["id_sensors"]["oracle"]
        bi, oi = entry["ideal_sensors"]["bif"], entry["ideal_sensors"]["oracle"]
        lines.append(
            f"| {name} | {b['rms_mm']:.3f} | {o['rms_mm']:.3f} | {o['rms_mm'] / b['rms_mm']:.2f} | "
            f"{o['max_error_mm']:.2f} / {o['landing_speed']:.2f} / {o['late_closing_ms']:.1f} / {o['bounce_mm']:.2f} | "
            f"{bi['rms_mm']:.3f} / {oi['rms_mm']:.3f} ({oi['rms_mm'] / bi['rms_mm']:.2f}) |"
        )
    lines += [
        "",
        "| scenario | evaluations: coarse + fine | best objective after each CMA-ES run: coarse / fine | resolution: the objective polished at k / at 2k + 1 knots (change); ideal-sensor RMS mm of cycles 4-6 |",
        "|---|---:|---|---|",
    ]

    def after_each_run(search: dict[str, Any]) -> str:
        starts = search["restarts_at"][1:] + [search["evaluations"] + 1]
        return " / ".join(f"{next(best for evaluations, best in reversed(search['convergence']) if evaluations <= start):.3f}" for start in starts)

    for name, entry in scores["scenarios"].items():
        coarse, fine = entry["stages"]["coarse"], entry["stages"]["fine"]
        check = entry.get("resolution")
        change = "-"
        if check is not None:
            single, doubled = (check[key]["search"]["best_objective"] for key in ("polished", "doubled_polished"))
            later = " / ".join(f"{check[key]['ideal_sensors_rms_mm']:.3f}" for key in ("polished", "doubled_polished"))
            change = f"{single:.3f} / {doubled:.3f} ({100 * (doubled / single - 1):+.1f} %); {later}"
        lines.append(
            f"| {name} | {coarse['evaluations']} + {fine['evaluations']} | "
            f"{after_each_run(coarse)} ({coarse['knots']} knots) / {after_each_run(fine)} ({fine['knots']} knots) | {change} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--output", type=Path, required=True, help="the JSON file of the scores (the package's: envs/fvvha_gym/reference_scores.json)")
    p.add_argument("--tables", action="store_true", help="print the docs' tables of the --output file, and search nothing")
    p.add_argument("--scenarios", nargs="*", default=list(SCENARIOS), choices=list(SCENARIOS))
    p.add_argument("--resolution-check", nargs="*", default=["case1-12mm", "case1-10mm", "case1-8mm", "case1-5mm", "case2"], help="scenarios whose profile is polished at its knots and at twice as many")
    p.add_argument("--resume", type=Path, help="an earlier run's file with the same settings: its CMA-ES stages are kept, the rest runs again")
    p.add_argument("--workers", type=int, default=2)
    for name, default in asdict(Settings()).items():
        p.add_argument(f"--{name.replace('_', '-')}", type=type(default), default=default)
    args = p.parse_args(argv)
    if args.tables:
        print(markdown(json.loads(args.output.read_text())))
        return
    settings = Settings(**{name: getattr(args, name) for name in asdict(Settings())})
    started = time.perf_counter()
    earlier: dict[str, Any] = {"scenarios": {}, "procedure": {"wall_time_s": 0.0}}
    if args.resume is not None:
        earlier = json.loads(args.resume.read_text())
        cma_settings = {k: v for k, v in asdict(settings).items() if not k.startswith("polish")}
        if {k: earlier["procedure"]["settings"].get(k) for k in cma_settings} != cma_settings:
            raise SystemExit(f"--resume {args.resume}: its CMA-ES settings differ from these; run without --resume")
    jobs = [(name, settings, name in args.resolution_check, earlier["scenarios"].get(name)) for name in args.scenarios]
    # The slowest jobs first, so that two workers finish together.
    jobs.sort(key=lambda job: (SCENARIOS[job[0]]["engine_speed_rpm"], not job[2]))
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        entries = dict(pool.imap_unordered(_run, jobs))
    scores: dict[str, Any] = {
        "env_id": ENV_ID,
        "versions": ["v2", "v3"],
        "procedure": {
            "command": "python -m agents.oracle",
            "settings": asdict(settings),
            "search": {"cycles": SEARCH_CYCLES, "scored": SEARCH_SCORED, "sensors": "ideal"},
            "score": {"cycles": SCORE_CYCLES, "scored": SCORE_SCORED, "seeds": list(SCORE_SEEDS)},
            "workers": args.workers,
            # A resumed run adds the earlier run's whole wall time.
            "wall_time_s": round(time.perf_counter() - started + earlier["procedure"]["wall_time_s"], 1),
            "resumed": args.resume is not None,
            "fvvha_gym": fvvha_gym.__version__,
        },
        "scenarios": {name: entries[name] for name in args.scenarios},
    }
    args.output.write_text(json.dumps(scores, indent=1) + "\n")
    for name, entry in scores["scenarios"].items():
        b, o = entry["id_sensors"]["bif"], entry["id_sensors"]["oracle"]
        print(f"{name}: RMS {o['rms_mm']:.3f} against BIF's {b['rms_mm']:.3f} mm ({o['rms_mm'] / b['rms_mm']:.2f}x); late closing {o['late_closing_ms']:.1f} against {b['late_closing_ms']:.1f} ms")


if __name__ == "__main__":
    main()
