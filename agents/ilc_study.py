"""BIF+ILC's two learning laws next to BIF, as an engine engineer judges
them: per scenario, the mean RMS lift error of the scored cycles and the
worst max error, landing, late closing and bounce over noise seeds, and the
hardest landing while the law learns.

    python -m agents.ilc_study [--cycles 80] [--seeds 4]

Each controller runs on the id's plant, controller and integrator
(``fvvha_gym/ValveLift-v3``; ``-v2`` has the same), once with the id's
sensors over noise seeds 0..seeds-1 and once with ideal sensors: BIF for 6
cycles, each BIF+ILC for ``--cycles`` cycles, the last 3 scored. The
mismatch scenarios change the true plant; every controller keeps its
nominal model (and the norm-optimal law its model identified on it).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

import numpy as np

import fvvha_gym

from .evaluation import MISMATCHES

ENV_ID = "fvvha_gym/ValveLift-v3"
SCENARIOS: dict[str, dict[str, Any]] = {
    **{f"1200 r/min, {lift} mm": {"engine_speed_rpm": 1200.0, "lift_mm": float(lift)} for lift in (12, 10, 8, 5)},
    "120 r/min, 12 mm": {"engine_speed_rpm": 120.0, "lift_mm": 12.0},
    **{f"{name}, 1200 r/min, 12 mm": {"engine_speed_rpm": 1200.0, "lift_mm": 12.0, "randomize": {k: (f, f) for k, f in factors.items()}} for name, factors in MISMATCHES.items()},
}
CONTROLLERS: dict[str, dict[str, Any]] = {
    "BIF": {"baseline": "bif"},
    "BIF+ILC, P-type": {"baseline": "bif+ilc", "ilc_law": "p-type"},
    "BIF+ILC, norm-optimal": {"baseline": "bif+ilc", "ilc_law": "norm-optimal"},
}
SCORED = 3


def row(controller: dict[str, Any], scenario: dict[str, Any], sensors: Any, seeds: Sequence[int], cycles: int) -> dict[str, float]:
    kwargs = {**fvvha_gym.VARIANTS[ENV_ID], **scenario, "sensor_noise": sensors, **{k: v for k, v in controller.items() if k != "baseline"}}
    n = 6 if controller["baseline"] == "bif" else cycles
    runs: list[list[dict[str, Any]]] = [
        [dict(c) for c in fvvha_gym.simulate(controller["baseline"], cycles=n, seed=seed, record_every=1000, **kwargs).cycles]
        for seed in seeds
    ]
    scored = [c for run in runs for c in run[-SCORED:]]
    return {
        "rms_mm": float(np.mean([c["rms_error"] for c in scored]) * 1e3),
        "max_mm": max(c["max_abs_error"] for c in scored) * 1e3,
        "landing": max(c["seating_velocity"] for c in scored),
        "late_ms": max(c["late_closing_ms"] for c in scored),
        "bounce_mm": max(c["bounce_mm"] for c in scored),
        "learning_landing": max(c["seating_velocity"] for run in runs for c in run[1:]),
    }


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=80)
    parser.add_argument("--seeds", type=int, default=4)
    args = parser.parse_args(argv)
    print("| scenario | controller | id sensors: RMS / max mm, landing m/s, late ms, bounce mm (hardest landing while learning) | ideal sensors: the same |")
    print("|---|---|---|---|")
    for scenario_name, scenario in SCENARIOS.items():
        for name, controller in CONTROLLERS.items():
            cells = []
            for sensors, seeds in (("default", range(args.seeds)), (None, [0])):
                r = row(controller, scenario, sensors, list(seeds), args.cycles)
                cells.append(
                    f"{r['rms_mm']:.3f} / {r['max_mm']:.2f}, {r['landing']:.2f}, {r['late_ms']:.1f}, {r['bounce_mm']:.2f} ({r['learning_landing']:.2f})"
                )
            print(f"| {scenario_name} | {name} | {cells[0]} | {cells[1]} |", flush=True)


if __name__ == "__main__":
    main()
