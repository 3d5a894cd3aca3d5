"""Steps per second of the environments, printed as the README's table.

    python tests/benchmarks/throughput.py [--seconds 2] [--json]

Measures, in one run: the single environment through ``gymnasium.make``
(decimation 10), the Rust vector environment at 1, 8, 64 and 256 copies
(at 64 also on one thread, for the two-thread speedup), Gymnasium's
``SyncVectorEnv`` over as many single environments, and the plain NumPy
implementation of the same plant and BIF step (tests/numpy_reference.py),
all on ``ENV_ID``, the ``-v0`` plant that the NumPy reference implements.
One env step = 10 control ticks of 20 us. Then the integrators at 64
copies, in alternating runs (median of 5): the ``-v1`` vector env (RK4 x8),
the same with ``integrator="ros2", substeps=2`` (the Rust vector env steps
such copies together, their plants' ROS2 substeps on SIMD lanes), the
``-v2`` vector env (ROS2 x2 and its costlier controller: noise, estimator,
seat logic) and a ``SyncVectorEnv`` of ``-v2`` single envs. Then the
vector env with one copy against the single env on every id of the newest
version (``--one-copy-only``: that alone). Last, the ``-v3`` step's cost
against the ``-v2`` step's (``--v3-only``: that alone).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any
from pathlib import Path

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import fvvha_gym  # noqa: E402
from numpy_reference import BifBatch  # noqa: E402

ENV_ID = "fvvha_gym/ValveLift-v0"
COPIES = (1, 8, 64, 256)


def rate(step: Callable[[], None], copies: int, seconds: float) -> float:
    """Env steps per second of `step` (which advances `copies` environments once)."""
    step()  # warm-up
    calls, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        step()
        calls += 1
    return calls * copies / elapsed


def single_env(seconds: float, env_id: str = ENV_ID) -> float:
    env = gym.make(env_id)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, np.float32)

    def step() -> None:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()

    return rate(step, 1, seconds)


def rust_vector(n: int, seconds: float, threads: int | None = None, env_id: str = ENV_ID, **kwargs: Any) -> float:
    vec = gym.make_vec(env_id, num_envs=n, num_threads=threads, **kwargs)
    vec.reset(seed=0)
    actions = np.zeros(vec.action_space.shape, np.float32)
    return rate(lambda: vec.step(actions), n, seconds)


def sync_vector(n: int, seconds: float, env_id: str = ENV_ID) -> float:
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync")
    vec.reset(seed=0)
    actions = np.zeros((n, 1), np.float32)
    return rate(lambda: vec.step(actions), n, seconds)


def numpy_batch(n: int, seconds: float) -> float:
    batch = BifBatch(n)
    actions = np.zeros(n)
    return rate(lambda: batch.step(actions), n, seconds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=2.0, help="measuring time per line (default 2)")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON instead of a table")
    parser.add_argument("--v3-only", action="store_true", help="only the -v3 step against the -v2 step")
    parser.add_argument("--one-copy-only", action="store_true", help="only the vector env with one copy against the single env")
    args = parser.parse_args()
    s = args.seconds
    if args.v3_only:
        v3_against_v2(s)
        return
    if args.one_copy_only:
        one_copy(s)
        return
    rows: list[tuple[str, int, float]] = [("single env, gymnasium.make", 1, single_env(s))]
    for n in COPIES:
        rows.append(("Rust vector env", n, rust_vector(n, s)))
    rows.append(("Rust vector env, 1 thread", 64, rust_vector(64, s, threads=1)))
    for n in COPIES:
        rows.append(("SyncVectorEnv of single envs", n, sync_vector(n, s)))
    for n in COPIES:
        rows.append(("NumPy plant + BIF", n, numpy_batch(n, max(s, 3.0))))
    if args.json:
        print(json.dumps([{"what": w, "copies": n, "env_steps_per_s": r} for w, n, r in rows], indent=1))
        return
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores; env step = 10 ticks of 20 us")
    print("| what | copies | env steps/s | control ticks/s |")
    print("|---|---:|---:|---:|")
    for what, n, r in rows:
        print(f"| {what} | {n} | {r:,.0f} | {10 * r:,.0f} |")
    by = {(w, n): r for w, n, r in rows}
    two, one = by[("Rust vector env", 64)], by[("Rust vector env, 1 thread", 64)]
    print(f"\nvector env at 64 copies: {two / one:.2f}x its one-thread throughput on {fvvha_gym.ValveLiftVectorEnv(num_envs=1).num_threads} threads; "
          f"{two / by[('SyncVectorEnv of single envs', 64)]:.1f}x SyncVectorEnv; {two / by[('NumPy plant + BIF', 64)]:.0f}x NumPy")
    one_copy(s)
    integrators(s)
    v3_against_v2(s)


def newest_ids() -> list[str]:
    """Every registered id of the newest version (the default id's)."""
    version = fvvha_gym.DEFAULT_ENV_ID.rsplit("-", 1)[1]
    return [env_id for env_id in fvvha_gym.VARIANTS if env_id.endswith(f"-{version}")]


def one_copy(seconds: float) -> None:
    """The vector env with one copy against the single env, on every id of
    the newest version: a vector step's fixed cost (its dict of info arrays)
    against the single env's. Alternating pairs: on a shared machine a single
    pair's ratio varies by +-20 %."""
    print("\nvector env with 1 copy against the single env (median of 7 alternating pairs):")
    print("| id | ratio | range |")
    print("|---|---:|---:|")
    for env_id in newest_ids():
        ratios = [rust_vector(1, seconds / 2, env_id=env_id) / single_env(seconds / 2, env_id) for _ in range(7)]
        print(f"| {env_id} | {statistics.median(ratios):.2f}x | {min(ratios):.2f}-{max(ratios):.2f} |")


def v3_against_v2(seconds: float) -> None:
    """The -v3 step's cost against the -v2 step's in the vector env at 64
    copies: the same plant and controller, plus the extended observation and
    the spec's reward and cost terms (median of 7 alternating pairs)."""
    v2, v3 = "fvvha_gym/ValveLiftRandomized-v2", "fvvha_gym/ValveLiftRandomized-v3"
    ratios = [rust_vector(64, seconds / 2, env_id=v2) / rust_vector(64, seconds / 2, env_id=v3) for _ in range(7)]
    print(f"\n-v3 step at 64 copies: {statistics.median(ratios):.3f}x the -v2 step's time "
          f"(median of 7 alternating pairs, {min(ratios):.3f}-{max(ratios):.3f})")


def integrators(seconds: float) -> None:
    """The -v1 and -v2 vector envs and -v2's SyncVectorEnv at 64 copies, alternating."""
    v1, v2 = "fvvha_gym/ValveLiftRandomized-v1", "fvvha_gym/ValveLiftRandomized-v2"
    runs: dict[str, list[float]] = {
        "-v1 vector env": [],
        "-v1 vector env, ROS2 x2": [],
        "-v2 vector env": [],
        "-v2 SyncVectorEnv": [],
    }
    for _ in range(5):
        runs["-v1 vector env"].append(rust_vector(64, seconds / 2, env_id=v1))
        runs["-v1 vector env, ROS2 x2"].append(rust_vector(64, seconds / 2, env_id=v1, integrator="ros2", substeps=2))
        runs["-v2 vector env"].append(rust_vector(64, seconds / 2, env_id=v2))
        runs["-v2 SyncVectorEnv"].append(sync_vector(64, seconds / 2, env_id=v2))
    median = {what: statistics.median(rates) for what, rates in runs.items()}
    print("\nrandomized plants, 64 copies (median of 5 alternating runs):")
    print("| what | env steps/s | range |")
    print("|---|---:|---:|")
    for what, rates in runs.items():
        print(f"| {what} | {median[what]:,.0f} | {min(rates):,.0f}-{max(rates):,.0f} |")
    v1_rate = median["-v1 vector env"]
    print(f"-v1 with ROS2 x2: {median['-v1 vector env, ROS2 x2'] / v1_rate:.2f}x the -v1 vector env; "
          f"-v2 vector env: {median['-v2 vector env'] / v1_rate:.2f}x the -v1 vector env, "
          f"{median['-v2 vector env'] / median['-v2 SyncVectorEnv']:.1f}x its SyncVectorEnv")


if __name__ == "__main__":
    main()
