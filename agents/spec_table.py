"""The valve-event spec of the shipped ``-v2`` agents, run natively.

    python -m agents.spec_table [--seeds 0 1 2] [--noise-seeds 1]

Runs every exported policy (``agents/results/v2/<configuration>/seed<N>/
policy.safetensors``) and BIF in Rust, with ``fvvha_gym.simulate``, on the
steady cycles at 1200 r/min (12 and 8 mm) and 120 r/min (12 mm), 4 engine
cycles, the first left out, and prints per controller and case the mean
RMS error, the worst maximum error, the hardest landing, the worst late closing and bounce and
the share of cycles that meet the spec (docs/environments.md, "The
valve-event spec"), as the table of docs/agents-results.md.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import fvvha_gym

RESULTS = Path(__file__).resolve().parent / "results" / "v2"
CONFIGURATIONS = ("residual", "gains", "residual-ilc")
#: Engine speed [r/min] and lift [mm] of each case.
CASES = ((1200.0, 12.0), (1200.0, 8.0), (120.0, 12.0))
CYCLES = 4
#: The -v3 benchmark's check runs (the residual-v3 and residual-v3-parts
#: configurations, one seed, 400 000 steps): their models selected on
#: validation and their last ones.
CHECK_RUNS = Path(__file__).resolve().parent / "results" / "v3-check"
CHECK_POLICIES = (
    ("residual-v3, selected (60 000 steps)", CHECK_RUNS / "residual-v3" / "policy.safetensors"),
    ("residual-v3, last (400 000 steps)", CHECK_RUNS / "residual-v3" / "final.safetensors"),
    ("residual-v3-parts, selected (300 000 steps)", CHECK_RUNS / "residual-v3-parts" / "policy.safetensors"),
    ("residual-v3-parts, last (400 000 steps)", CHECK_RUNS / "residual-v3-parts" / "final.safetensors"),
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


def table(seeds: Sequence[int], noise_seeds: Sequence[int], policies: Sequence[tuple[str, Path]] = ()) -> str:
    """The table of BIF, the shipped agents of `seeds` and the named policy files `policies`."""
    controllers: list[tuple[str, Path | None]] = [("BIF", None)]
    controllers += [(f"{name} seed {seed}", RESULTS / name / f"seed{seed}" / "policy.safetensors") for name in CONFIGURATIONS for seed in seeds]
    controllers += list(policies)
    header = " | ".join(f"{rpm:.0f} r/min, {lift:.0f} mm" for rpm, lift in CASES)
    lines = [
        f"| controller | {header} |",
        "|---|" + "---|" * len(CASES),
    ]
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


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds of each configuration")
    parser.add_argument("--noise-seeds", type=int, nargs="+", default=[1], help="episode (sensor-noise) seeds")
    parser.add_argument("--policy", nargs="*", default=[], metavar="NAME=PATH", help="more policy files, as rows named NAME")
    parser.add_argument("--check", action="store_true", help="the -v3 check run's table instead: BIF and its two policies, noise seeds 0-2")
    args = parser.parse_args(argv)
    if args.check:
        print(table([], CHECK_NOISE_SEEDS, CHECK_POLICIES))
        return
    policies = [(text.split("=", 1)[0], Path(text.split("=", 1)[1])) for text in args.policy]
    print(table(args.seeds, args.noise_seeds, policies))


if __name__ == "__main__":
    main()
