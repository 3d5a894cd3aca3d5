"""Cost of one pickle round trip (``pickle.loads(pickle.dumps(env))``) and of
``copy.deepcopy`` of a single environment at step 10 and at step 18 000 of
one episode, in one run: the snapshot's cost does not grow with the episode.

    python tests/benchmarks/pickling.py [--repeats 50]
"""

from __future__ import annotations

import argparse
import copy
import pickle
import time
from collections.abc import Callable

import numpy as np

import fvvha_gym

#: An episode long enough for 18 000 steps: four 120 r/min cycles.
KWARGS = {"engine_speed_rpm": 120.0, "cycles": 4}


def best_of(action: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        action()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    env = fvvha_gym.ValveLiftEnv(**KWARGS, **fvvha_gym.VARIANTS["fvvha_gym/ValveLift-v2"])
    env.reset(seed=0)
    action = np.zeros(1, dtype=np.float32)
    print("| step | pickle round trip [ms] | deepcopy [ms] | pickled size [bytes] |")
    print("|---|---|---|---|")
    for step in (10, 18_000):
        while env._steps < step:
            env.step(action)
        round_trip = best_of(lambda: pickle.loads(pickle.dumps(env)), args.repeats)
        deep = best_of(lambda: copy.deepcopy(env), args.repeats)
        print(f"| {step} | {round_trip * 1e3:.3f} | {deep * 1e3:.3f} | {len(pickle.dumps(env))} |")


if __name__ == "__main__":
    main()
