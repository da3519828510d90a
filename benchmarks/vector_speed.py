"""Throughput of the batched core against ``gym.make``, in one run (ratios hold on a noisy machine).

    python -m benchmarks.vector_speed                     # N = 1, 8, 64, 256, 1024; random actions
    python -m benchmarks.vector_speed --sizes 256 --env-steps 50000

Random actions with a forward bias, drawn up front; resets included (episodes end by collision,
leaving the arena or success; sub-envs autoreset at the next step). One process, one core.
A second column runs every sub-env on one fixed generated map (the first of ``--seed``), so
its resets draw no new scenario: the cost of stepping and observing without the generator's.
Also reports the peak resident memory of the largest N (``ru_maxrss``: measured in a fresh
subprocess so the other sizes do not count). Both paths are stepped untimed first, so the
compiled kernels' one-time loading is in no measurement. Each N is measured in ``--rounds``
rounds of ``gym.make`` then the vector env, back to back, and its ratio is the median of the
rounds' ratios, so a slow spell of a shared machine lands on both sides of one ratio.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np

import mca_gym  # noqa: F401  (registers the ids)


def single_env_rate(env_id: str, steps: int, seed: int) -> float:
    """``gym.make`` env-steps/s with resets."""
    env = gym.make(env_id)
    actions = _actions(np.random.default_rng(seed), (steps, 2))
    env.reset(seed=seed)
    start = time.perf_counter()
    for action in actions:
        *_, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def vector_env_rate(env_id: str, n: int, steps: int, seed: int, fixed_map: bool = False) -> tuple[float, int]:
    """(aggregate env-steps/s, episodes ended) of ``gym.make_vec(id, num_envs=n)`` (on one map: ``fixed_map``)."""
    scenario = None
    if fixed_map:
        probe = gym.make(env_id)
        probe.reset(seed=seed)
        scenario = probe.unwrapped.scenario
    envs = gym.make_vec(env_id, num_envs=n, scenario=scenario)
    actions = _actions(np.random.default_rng(seed), (steps, n, 2))
    envs.reset(seed=seed)
    episodes = 0
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = envs.step(action)
        episodes += int(np.count_nonzero(terminated | truncated))
    return n * steps / (time.perf_counter() - start), episodes


def warm_up(env_id: str, seed: int) -> None:
    """Step both paths briefly, untimed: the first calls load the compiled kernels' machine code."""
    single_env_rate(env_id, 200, seed)
    vector_env_rate(env_id, 4, 50, seed)
    vector_env_rate(env_id, 4, 50, seed, fixed_map=True)


def _actions(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    a = rng.uniform(-1.0, 1.0, shape).astype(np.float32)
    a[..., 0] = np.abs(a[..., 0])  # mostly forward, so episodes last tens of steps, not a few
    return a


def peak_rss_mb(env_id: str, n: int, steps: int) -> float:
    """Peak RSS [MB] of a fresh process that builds and steps ``n`` worlds."""
    code = (
        "import resource, sys, numpy as np, gymnasium as gym, mca_gym\n"
        f"e = gym.make_vec({env_id!r}, num_envs={n}); e.reset(seed=0)\n"
        f"for _ in range({steps}): e.step(np.tile([[0.5, 0.3]], ({n}, 1)).astype(np.float32))\n"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(out.stdout.strip()) / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env-id", default="MCA-LimitCycle-v0", help="registered env id")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 8, 64, 256, 1024], help="numbers of worlds N")
    parser.add_argument("--env-steps", type=int, default=200_000, help="env-steps per measurement (all N alike)")
    parser.add_argument("--seed", type=int, default=0, help="seed of actions and resets")
    parser.add_argument("--rounds", type=int, default=3, help="paired (gym.make, vector env) measurements per N")
    args = parser.parse_args()
    warm_up(args.env_id, args.seed)
    single_steps = min(args.env_steps, 40_000)
    print(f"{args.env_id}, random forward-biased actions, resets included, one process")
    print(
        f"each N: {args.rounds} rounds of (gym.make, vector env, vector env on one map), back to back; "
        "medians over the rounds, the ratio paired within each round"
    )
    print("| N | env-steps/s | x gym.make | gym.make env-steps/s | episodes | env-steps/s, one fixed map |")
    print("|---|---|---|---|---|---|")
    for n in args.sizes:
        steps = max(20, args.env_steps // n)
        singles, rates, ratios, fixed = [], [], [], []
        for _ in range(args.rounds):
            singles.append(single_env_rate(args.env_id, single_steps, args.seed))
            rate, episodes = vector_env_rate(args.env_id, n, steps, args.seed)
            rates.append(rate)
            ratios.append(rate / singles[-1])
            fixed.append(vector_env_rate(args.env_id, n, steps, args.seed, fixed_map=True)[0])
        med = statistics.median
        print(
            f"| {n} | {med(rates):,.0f} | {med(ratios):.1f} ({min(ratios):.1f}-{max(ratios):.1f}) | "
            f"{med(singles):,.0f} | {episodes} | {med(fixed):,.0f} |"
        )
    largest = max(args.sizes)
    rss = peak_rss_mb(args.env_id, largest, 100)
    print(
        f"peak RSS, N={largest}: {rss:.0f} MB (ru_maxrss of a fresh process; own usage here "
        f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB)"
    )


if __name__ == "__main__":
    main()
