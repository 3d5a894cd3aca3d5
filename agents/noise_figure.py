"""BIF's maximum lift error against sensor noise, one line per estimator,
from the rows of the ``noise`` example (``--json``):

    cargo run --release -p fvvha-plant --example noise -- --json > noise.json
    python -m agents.noise_figure --input noise.json --output docs/noise_bif.png

Left: pressure noise (P_B, P_C, P_D) with ideal lift sensing; right: lift
noise with ideal pressure sensing; case 1 at 12 mm (solid) and case 2
(dashed). A cycle that never opens the valve has the whole lift as its error.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

ESTIMATORS = ("measured", "lowpass", "model")


def draw(rows: list[dict[str, Any]], output: Path, controller: str = "bif") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    panels = (("pressure_noise_kpa", "lift_noise_um", "pressure noise std [kPa]"), ("lift_noise_um", "pressure_noise_kpa", "lift noise std [um]"))
    for ax, (swept, held, label) in zip(axes, panels):
        for estimator, color in zip(ESTIMATORS, ("tab:red", "tab:orange", "tab:blue")):
            for case, style in (("case1", "-"), ("case2", "--")):
                points = sorted(
                    (r[swept], r["max_abs_error_mm"])
                    for r in rows
                    if r["controller"] == controller and r["estimator"] == estimator and r["case"] == case and r[held] == 0
                )
                if points:
                    xs, ys = zip(*points)
                    ax.plot(xs, ys, style, color=color, marker="o", label=f"{estimator}, {case}")
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f"{controller.upper()} max lift error [mm] (worst of seeds)")
    axes[0].legend(fontsize=8)
    fig.suptitle("BIF under sensor noise: case 1 at 12 mm and 1200 r/min (solid), case 2 at 120 r/min (dashed)")
    fig.tight_layout()
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--input", type=Path, required=True, help="the noise example's --json output")
    parser.add_argument("--output", type=Path, required=True, help="the PNG to write")
    args = parser.parse_args(argv)
    draw(json.loads(args.input.read_text()), args.output)


if __name__ == "__main__":
    main()
