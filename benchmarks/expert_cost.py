"""Cost of a policy's ``predict`` (the MCA expert by default): microseconds per env per call, batched.

    python -m benchmarks.expert_cost                  # 256 envs, 200 calls, median of 5 runs
    python -m benchmarks.expert_cost --policy dwa --n-envs 1

The worlds of ``gym.make_vec`` (the batched core) are stepped with the expert's own actions (so
the observations are the ones it meets in use); only the ``predict`` calls are timed.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np
from mca_gym.baselines import make_policy

import mca_gym  # noqa: F401


def run_once(n_envs: int, calls: int, seed: int, name: str) -> float:
    """Mean microseconds per env per predict call over ``calls`` batched calls on the vector env."""
    envs = gym.make_vec("MCA-LimitCycle-v0", num_envs=n_envs)
    policy = make_policy(name, envs)
    obs, _ = envs.reset(seed=seed)
    starts = np.ones(n_envs, dtype=bool)
    state, spent = None, 0.0
    for _ in range(calls):
        t0 = time.perf_counter()
        actions, state = policy.predict(obs, state, starts)
        spent += time.perf_counter() - t0
        obs, _, terminated, truncated, _ = envs.step(actions)
        starts = terminated | truncated
    return 1e6 * spent / (calls * n_envs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n-envs", type=int, default=256, help="batch size (envs per predict call)")
    parser.add_argument("--calls", type=int, default=200, help="predict calls per run")
    parser.add_argument("--runs", type=int, default=5, help="runs; the median is reported")
    parser.add_argument("--policy", default="expert", help="registered policy name (baselines.POLICIES)")
    args = parser.parse_args()
    costs = [run_once(args.n_envs, args.calls, 1000 * k, args.policy) for k in range(args.runs)]
    print(f"{args.policy} predict, batch of {args.n_envs} envs, {args.calls} calls per run")
    print("  runs [us/env/call]: " + ", ".join(f"{c:.1f}" for c in costs))
    print(f"median: {statistics.median(costs):.1f} us per env per predict")


if __name__ == "__main__":
    main()
