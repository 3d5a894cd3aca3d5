"""BIF+ILC's two learning laws next to BIF, as an engine engineer judges
them: per scenario, the mean RMS lift error of the scored cycles and the
worst max error, landing, late closing and bounce over noise seeds, and the
hardest landing while the law learns.

    python -m agents.ilc_study [--cycles 80] [--seeds 4] [--figure docs/ilc_convergence.png]

Each controller runs on the id's plant, controller and integrator
(``fvvha_gym/ValveLift-v3``; ``-v2`` has the same), once with the id's
sensors over noise seeds 0..seeds-1 and once with ideal sensors: BIF for 6
cycles, each BIF+ILC for ``--cycles`` cycles, the last 3 scored. The
mismatch scenarios change the true plant; every controller keeps its
nominal model (and the norm-optimal law its model identified on it).

``--figure`` draws each law's RMS error and landing speed against the
cycle number at 1200 r/min and 12 mm, with ideal and the id's sensors
(noise seed 0), on the nominal plant and with the moving mass +20 %, BIF's
level dotted, instead of the table.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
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


def per_cycle(controller: dict[str, Any], scenario: dict[str, Any], sensors: Any, cycles: int, seed: int = 0) -> list[dict[str, Any]]:
    """Every cycle's metrics of `controller` on `scenario` with `sensors`, noise seed `seed`."""
    kwargs = {**fvvha_gym.VARIANTS[ENV_ID], **scenario, "sensor_noise": sensors, **{k: v for k, v in controller.items() if k != "baseline"}}
    result = fvvha_gym.simulate(controller["baseline"], cycles=cycles, seed=seed, record_every=1000, **kwargs)
    return [dict(c) for c in result.cycles]


def row(controller: dict[str, Any], scenario: dict[str, Any], sensors: Any, seeds: Sequence[int], cycles: int) -> dict[str, float]:
    n = 6 if controller["baseline"] == "bif" else cycles
    runs = [per_cycle(controller, scenario, sensors, n, seed) for seed in seeds]
    scored = [c for run in runs for c in run[-SCORED:]]
    return {
        "rms_mm": float(np.mean([c["rms_error"] for c in scored]) * 1e3),
        "max_mm": max(c["max_abs_error"] for c in scored) * 1e3,
        "landing": max(c["seating_velocity"] for c in scored),
        "late_ms": max(c["late_closing_ms"] for c in scored),
        "bounce_mm": max(c["bounce_mm"] for c in scored),
        "learning_landing": max(c["seating_velocity"] for run in runs for c in run[1:]),
    }


def figure(output: Path, cycles: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plants = {"nominal plant": "1200 r/min, 12 mm", "moving mass +20 %": "moving-mass+20%, 1200 r/min, 12 mm"}
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for column, (plant, scenario_name) in enumerate(plants.items()):
        scenario = SCENARIOS[scenario_name]
        for sensors, style in ((None, "-"), ("default", "--")):
            sensor_label = "ideal sensors" if sensors is None else "-v2 sensors"
            bif = per_cycle(CONTROLLERS["BIF"], scenario, sensors, 6)[-3:]
            for name, color in (("BIF+ILC, P-type", "tab:orange"), ("BIF+ILC, norm-optimal", "tab:blue")):
                run = per_cycle(CONTROLLERS[name], scenario, sensors, cycles)
                numbers = np.arange(1, len(run) + 1)
                axes[0, column].plot(numbers, [c["rms_error"] * 1e3 for c in run], style, color=color, label=f"{name}, {sensor_label}")
                axes[1, column].plot(numbers, [c["seating_velocity"] for c in run], style, color=color)
            axes[0, column].axhline(float(np.mean([c["rms_error"] for c in bif]) * 1e3), color="grey", linestyle=":" if sensors is None else "-.", linewidth=1)
            axes[1, column].axhline(max(c["seating_velocity"] for c in bif), color="grey", linestyle=":" if sensors is None else "-.", linewidth=1)
        axes[0, column].set_title(plant)
        axes[0, column].set_ylabel("RMS lift error [mm]")
        axes[1, column].set_ylabel("landing speed [m/s]")
        axes[1, column].set_xlabel("engine cycle")
        axes[1, column].axhline(0.3, color="red", linewidth=0.8)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("BIF+ILC learning at 1200 r/min, 12 mm (grey: BIF, ideal dotted, -v2 dash-dotted; red: the 0.3 m/s landing limit)", fontsize=9)
    fig.tight_layout()
    fig.savefig(output, dpi=110)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=80)
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--figure", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.figure is not None:
        figure(args.figure, args.cycles)
        return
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
