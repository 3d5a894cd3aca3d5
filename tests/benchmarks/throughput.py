"""Steps per second of the environments, printed as the README's table.

    python tests/benchmarks/throughput.py [--seconds 2] [--json]

Measures, in one run: the single environment through ``gymnasium.make``
(decimation 10), the Rust vector environment at 1, 8, 64 and 256 copies (at
64 also on one thread, for the two-thread speedup), Gymnasium's
``SyncVectorEnv`` over as many single environments, and the plain NumPy
implementation of the same plant and BIF step (tests/numpy_reference.py).
One env step = 10 control ticks of 20 us.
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


def single_env(seconds: float) -> float:
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    action = np.zeros(1, np.float32)

    def step() -> None:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()

    return rate(step, 1, seconds)


def rust_vector(n: int, seconds: float, threads: int | None = None) -> float:
    vec = gym.make_vec(ENV_ID, num_envs=n, num_threads=threads)
    vec.reset(seed=0)
    actions = np.zeros((n, 1), np.float32)
    return rate(lambda: vec.step(actions), n, seconds)


def sync_vector(n: int, seconds: float) -> float:
    vec = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="sync")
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
    args = parser.parse_args()
    s = args.seconds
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
    # Alternating pairs: on a shared machine a single pair's ratio varies by +-20 %.
    ratios = [rust_vector(1, s / 2) / single_env(s / 2) for _ in range(7)]
    print(f"vector env with 1 copy: {statistics.median(ratios):.2f}x the single env (median of 7 alternating pairs, "
          f"{min(ratios):.2f}-{max(ratios):.2f})")


if __name__ == "__main__":
    main()
