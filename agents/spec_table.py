"""The valve-event spec of the shipped ``-v2`` agents, run natively.

    python -m agents.spec_table [--seeds 0 1 2] [--noise-seeds 1]
    python -m agents.spec_table --check [--returns]

Runs every exported policy (``agents/results/v2/<configuration>/seed<N>/
policy.safetensors``) and BIF in Rust, with ``fvvha_gym.simulate``, on the
steady cycles at 1200 r/min (12 and 8 mm) and 120 r/min (12 mm), 4 engine
cycles, the first left out, and prints per controller and case the mean
RMS error, the worst maximum error, the hardest landing, the worst late closing and bounce and
the share of cycles that meet the spec (docs/environments.md, "The
valve-event spec"), as the table of docs/agents-results.md. ``--check``
gives the same for the ``-v3`` benchmark's check runs, and ``--returns``
their undiscounted ``-v3`` return per scored cycle against BIF's, with its
terms: whether the reward ranks their late closing below BIF.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import fvvha_gym

RESULTS = Path(__file__).resolve().parent / "results" / "v2"
CONFIGURATIONS = ("residual", "gains", "residual-ilc")
#: Engine speed [r/min] and lift [mm] of each case.
CASES = ((1200.0, 12.0), (1200.0, 8.0), (120.0, 12.0))
CYCLES = 4
#: The -v3 benchmark's check runs (the residual-v3, residual-v3-parts,
#: residual-v3-horizon and residual-v3-nominal configurations, one seed,
#: 400 000 steps; residual-v3-warmup, residual-v3-small and
#: residual-v3-effort, 300 000; residual-v3-small-effort, seeds 0 and 1,
#: 300 000): their models selected on validation and their last ones.
CHECK_RUNS = Path(__file__).resolve().parent / "results" / "v3-check"
CHECK_POLICIES = (
    ("residual-v3, selected (60 000 steps)", CHECK_RUNS / "residual-v3" / "policy.safetensors"),
    ("residual-v3, last (400 000 steps)", CHECK_RUNS / "residual-v3" / "final.safetensors"),
    ("residual-v3-parts, selected (300 000 steps)", CHECK_RUNS / "residual-v3-parts" / "policy.safetensors"),
    ("residual-v3-parts, last (400 000 steps)", CHECK_RUNS / "residual-v3-parts" / "final.safetensors"),
    ("residual-v3-horizon, selected (380 000 steps)", CHECK_RUNS / "residual-v3-horizon" / "policy.safetensors"),
    ("residual-v3-horizon, last (400 000 steps)", CHECK_RUNS / "residual-v3-horizon" / "final.safetensors"),
    ("residual-v3-nominal, selected (360 000 steps)", CHECK_RUNS / "residual-v3-nominal" / "policy.safetensors"),
    ("residual-v3-nominal, last (400 000 steps)", CHECK_RUNS / "residual-v3-nominal" / "final.safetensors"),
    ("residual-v3-warmup, selected (300 000 steps)", CHECK_RUNS / "residual-v3-warmup" / "policy.safetensors"),
    ("residual-v3-warmup, last (300 000 steps)", CHECK_RUNS / "residual-v3-warmup" / "final.safetensors"),
    ("residual-v3-small, selected (140 000 steps)", CHECK_RUNS / "residual-v3-small" / "policy.safetensors"),
    ("residual-v3-small, last (300 000 steps)", CHECK_RUNS / "residual-v3-small" / "final.safetensors"),
    ("residual-v3-effort, selected (160 000 steps)", CHECK_RUNS / "residual-v3-effort" / "policy.safetensors"),
    ("residual-v3-effort, last (300 000 steps)", CHECK_RUNS / "residual-v3-effort" / "final.safetensors"),
    ("residual-v3-small-effort seed 0, selected (300 000 steps)", CHECK_RUNS / "residual-v3-small-effort" / "seed0" / "policy.safetensors"),
    ("residual-v3-small-effort seed 0, last (300 000 steps)", CHECK_RUNS / "residual-v3-small-effort" / "seed0" / "final.safetensors"),
    ("residual-v3-small-effort seed 1, selected (300 000 steps)", CHECK_RUNS / "residual-v3-small-effort" / "seed1" / "policy.safetensors"),
    ("residual-v3-small-effort seed 1, last (300 000 steps)", CHECK_RUNS / "residual-v3-small-effort" / "seed1" / "final.safetensors"),
)
CHECK_NOISE_SEEDS = (0, 1, 2)


def case_row(policy: Path | None, rpm: float, lift_mm: float, noise_seeds: Sequence[int]) -> dict[str, Any]:
    """The worst of the scored cycles of one controller on one case, over `noise_seeds`."""
    cycles: list[dict[str, Any]] = []
    for seed in noise_seeds:
        # A policy acts on the baseline it was trained on; without one, BIF.
        run = fvvha_gym.simulate(cycles=CYCLES, seed=seed, policy=policy, engine_speed_rpm=rpm, lift_mm=lift_mm)
        cycles += list(run.cycles)[1:]
    closed = [c for c in cycles if c["late_closing_ms"] is not None]
    return {
        "rms_mm": float(np.mean([c["rms_error"] for c in cycles])) * 1e3,
        "max_error_mm": max(c["max_abs_error"] for c in cycles) * 1e3,
        "landing_m_s": max(c["seating_velocity"] for c in cycles),
        "late_closing_ms": max((c["late_closing_ms"] for c in closed), default=float("nan")),
        "late_closing_deg": max((c["late_closing_deg"] for c in closed), default=float("nan")),
        "bounce_mm": max(c["bounce_mm"] for c in cycles),
        "spec_met": sum(bool(c["spec_met"]) for c in cycles),
        "cycles": len(cycles),
    }


def table_head() -> list[str]:
    """The header rows of a table with a column per case of `CASES`."""
    header = " | ".join(f"{rpm:.0f} r/min, {lift:.0f} mm" for rpm, lift in CASES)
    return [f"| controller | {header} |", "|---|" + "---|" * len(CASES)]


def table(seeds: Sequence[int], noise_seeds: Sequence[int], policies: Sequence[tuple[str, Path]] = ()) -> str:
    """The table of BIF, the shipped agents of `seeds` and the named policy files `policies`."""
    controllers: list[tuple[str, Path | None]] = [("BIF", None)]
    controllers += [(f"{name} seed {seed}", RESULTS / name / f"seed{seed}" / "policy.safetensors") for name in CONFIGURATIONS for seed in seeds]
    controllers += list(policies)
    lines = table_head()
    for name, policy in controllers:
        cells = []
        for rpm, lift in CASES:
            r = case_row(policy, rpm, lift, noise_seeds)
            cells.append(
                f"{r['rms_mm']:.2f} / {r['max_error_mm']:.2f} / {r['landing_m_s']:.2f} / {r['late_closing_ms']:.1f} ({r['late_closing_deg']:.0f}) / "
                f"{r['bounce_mm']:.2f} / {r['spec_met']} of {r['cycles']}"
            )
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


#: The reward's terms in the returns table (env.py, "Rewards"); the failure
#: penalty is never paid on these cases.
RETURN_TERMS = ("tracking", "effort", "landing", "closing")
CHECK_ENV_ID = "fvvha_gym/ValveLift-v3"


def case_return(policy: Path | None, rpm: float, lift_mm: float, noise_seeds: Sequence[int]) -> dict[str, float]:
    """The mean undiscounted -v3 return per scored cycle (the first left out,
    as in :func:`case_row`) of one controller on one case, with its terms:
    the policy, or BIF (a residual of 0), stepping `CHECK_ENV_ID` with the
    policy's task arguments but the id's own reward weights (a run trained on
    other weights is scored on the -v3 reward all the same)."""
    native = fvvha_gym.NativePolicy(policy) if policy is not None else None
    task = {key: value for key, value in (native.task_kwargs() if native is not None else {}).items() if key != "reward_weights"}
    kwargs = {**task, "engine_speed_rpm": rpm, "lift_mm": lift_mm, "cycles": CYCLES}
    sums = dict.fromkeys(RETURN_TERMS, 0.0)
    scored = 0
    residual_zero = np.zeros(1, np.float32)  # BIF: the residual id's one action entry at 0
    for seed in noise_seeds:
        env = gym.make(CHECK_ENV_ID, max_episode_steps=fvvha_gym.episode_steps(**kwargs), **kwargs)
        obs, info = env.reset(seed=seed)
        cycle = dict.fromkeys(RETURN_TERMS, 0.0)
        ended, done = 0, False
        while not done:
            action = native.predict(obs) if native is not None else residual_zero
            obs, _, terminated, truncated, info = env.step(action)
            for term in RETURN_TERMS:
                cycle[term] += info[term]
            if "cycle" in info:
                ended += 1
                if ended > 1:
                    scored += 1
                    for term in RETURN_TERMS:
                        sums[term] += cycle[term]
                cycle = dict.fromkeys(RETURN_TERMS, 0.0)
            done = terminated or truncated
        env.close()
    means = {term: value / scored for term, value in sums.items()}
    return {"return": sum(means.values()), **means}


def returns_table(noise_seeds: Sequence[int], policies: Sequence[tuple[str, Path]]) -> str:
    """Whether the -v3 reward ranks the check runs' late closing below BIF:
    per case, the mean return per scored cycle (tracking / landing / closing terms)."""
    lines = table_head()
    for name, policy in [("BIF", None), *policies]:
        cells = []
        for rpm, lift in CASES:
            r = case_return(policy, rpm, lift, noise_seeds)
            cells.append(f"{r['return']:.1f} ({r['tracking']:.1f} / {r['landing']:.1f} / {r['closing']:.1f})")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds of each configuration")
    parser.add_argument("--noise-seeds", type=int, nargs="+", default=[1], help="episode (sensor-noise) seeds")
    parser.add_argument("--policy", nargs="*", default=[], metavar="NAME=PATH", help="more policy files, as rows named NAME")
    parser.add_argument("--check", action="store_true", help="the -v3 check runs' table instead: BIF and their policies, noise seeds 0-2")
    parser.add_argument("--returns", action="store_true", help="with --check: the -v3 return per scored cycle and its terms instead")
    args = parser.parse_args(argv)
    if args.returns and not args.check:
        parser.error("--returns goes with --check")
    if args.check and args.returns:
        print(returns_table(CHECK_NOISE_SEEDS, CHECK_POLICIES))
        return
    if args.check:
        print(table([], CHECK_NOISE_SEEDS, CHECK_POLICIES))
        return
    policies = [(text.split("=", 1)[0], Path(text.split("=", 1)[1])) for text in args.policy]
    print(table(args.seeds, args.noise_seeds, policies))


if __name__ == "__main__":
    main()
