"""Wall time of the evaluation's ``random`` set, with the vector environment
stepping only running episodes (autoreset disabled, as ``agents.evaluation``
runs it) against autoresetting every copy until the longest episode ends
(the evaluation's loop before autoreset could be disabled), in one run.

    python tests/benchmarks/evaluation_autoreset.py [--episodes 30] [--env-id fvvha_gym/ValveLift-v2]
"""

from __future__ import annotations

import argparse
import time
from unittest import mock

from gymnasium.vector import AutoresetMode

from agents import evaluation
from fvvha_gym.vector import ValveLiftVectorEnv


def timed(controller: evaluation.Controller, group: evaluation.Group, mode: AutoresetMode) -> tuple[float, list]:
    def make(**kwargs):
        return ValveLiftVectorEnv(**{**kwargs, "autoreset_mode": mode})

    with mock.patch.object(evaluation, "ValveLiftVectorEnv", make):
        start = time.perf_counter()
        results, _ = evaluation.run_group(controller, group)
        return time.perf_counter() - start, results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--env-id", default="fvvha_gym/ValveLift-v2")
    args = parser.parse_args()
    controller = evaluation.Controller.analytic("bif", args.env_id)
    (group,) = evaluation.groups("random", args.episodes, 1, args.env_id)
    before, old = timed(controller, group, AutoresetMode.NEXT_STEP)
    after, new = timed(controller, group, AutoresetMode.DISABLED)
    assert repr(old) == repr(new), "both loops score the same episodes"
    print(f"| random set, {args.episodes} episodes, BIF on {args.env_id} | wall time [s] |")
    print("|---|---|")
    print(f"| every copy stepped until the longest episode ends (NEXT_STEP) | {before:.2f} |")
    print(f"| only running episodes stepped (DISABLED) | {after:.2f} |")
    print(f"| ratio | {before / after:.2f}x |")


if __name__ == "__main__":
    main()
