"""Env throughput: steps/s through ``gym.make`` with random actions, resets included.

    python -m benchmarks.env_speed                 # median of 5 runs of 20,000 steps
    python -m benchmarks.env_speed --profile       # plus where a step's time goes

Actions are drawn up front from a seeded generator, so the figure is the env's cost, not the
sampler's. One process, one core. The reset share is reported separately because random
actions end episodes early (collisions), which makes resets frequent.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import time

import gymnasium as gym
import numpy as np

import mca_gym  # noqa: F401  (registers the ids)


def run_once(env_id: str, steps: int, seed: int) -> tuple[float, int, float]:
    """Returns (steps/s, episodes, fraction of wall time spent in reset)."""
    env = gym.make(env_id)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, 2)).astype(np.float32)
    env.reset(seed=seed)
    episodes, reset_time = 0, 0.0
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            t0 = time.perf_counter()
            env.reset()
            reset_time += time.perf_counter() - t0
            episodes += 1
    elapsed = time.perf_counter() - start
    env.close()
    return steps / elapsed, episodes, reset_time / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env-id", default="MCA-LimitCycle-v0", help="registered env id")
    parser.add_argument("--steps", type=int, default=20_000, help="steps per run")
    parser.add_argument("--runs", type=int, default=5, help="runs; the median is reported")
    parser.add_argument("--seed", type=int, default=0, help="seed of the actions and the first reset")
    parser.add_argument("--profile", action="store_true", help="print the top functions of one run")
    args = parser.parse_args()

    results = [run_once(args.env_id, args.steps, args.seed + k) for k in range(args.runs)]
    rates = [r[0] for r in results]
    print(f"{args.env_id}: {args.runs} runs x {args.steps} steps, random actions, resets included")
    for k, (rate, episodes, reset_share) in enumerate(results):
        print(f"  run {k}: {rate:9.0f} steps/s  {episodes:4d} episodes  {100 * reset_share:4.1f}% of time in reset")
    print(f"median: {statistics.median(rates):.0f} steps/s  ({1e6 / statistics.median(rates):.1f} us/step)")
    if args.profile:
        profiler = cProfile.Profile()
        profiler.enable()
        run_once(args.env_id, args.steps, args.seed)
        profiler.disable()
        out = io.StringIO()
        pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(15)
        print(out.getvalue())


if __name__ == "__main__":
    main()
