"""Wall time of the shipped PPO policies' episodes with torch on 1 thread against 2.

    python -m benchmarks.policy_threads                  # 20 suite episodes each, 3 alternations

The policies' networks see one observation per step; the benchmark times the same episodes
under each thread count, alternating so both see the same machine load, and reports the ratio.
Thread counts are a per-process setting, so run it on its own.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import torch

from mca_gym import baselines
from mca_gym.evaluation import run_episode


def episode_seconds(name: str, episodes: int, threads: int) -> float:
    """Mean wall seconds per episode of policy ``name`` on suite seeds 0..episodes-1."""
    torch.set_num_threads(threads)
    env = gym.make(baselines.env_id_for(name, "MCA-LimitCycle-v0"))
    policy = baselines.make_policy(name, env)
    began = time.perf_counter()
    for seed in range(episodes):
        run_episode(env, policy, seed=seed)
    return (time.perf_counter() - began) / episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    for name in ("ppo", "ppo-supervisor"):
        times: dict[int, list[float]] = {1: [], 2: []}
        for _ in range(args.repeats):
            for threads in times:
                times[threads].append(episode_seconds(name, args.episodes, threads))
        one, two = min(times[1]), min(times[2])
        print(f"{name}: 1 thread {one:.3f} s/ep, 2 threads {two:.3f} s/ep, ratio 2/1 = {two / one:.2f}")


if __name__ == "__main__":
    main()
