"""Warm-start demonstrations per second: one ``gym.make`` env against N worlds of the batched core.

    python -m benchmarks.demonstration_speed                      # the shipped recipe's env, 1 and 64 worlds
    python -m benchmarks.demonstration_speed --num-envs 1 16 64 256 --pairs 60000

Drives the MCA expert with the recipe's DART noise and labels every state, as the warm start of
``train.ppo --recipe RECIPE`` does (``WarmStart.num_envs``), and times the collection alone (no
fitting). Every size is measured ``--rounds`` times, alternating, after an untimed warm-up.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from mca_gym.train import imitation, rollouts
from mca_gym.train.cli import parse_env_kwargs
from mca_gym.train.ppo import HYPERPARAMS, recipe_args

import mca_gym  # noqa: F401
from mca_gym.policies import ExpertPolicy


def pairs_per_second(env_id: str, env_kwargs: dict, num_envs: int, pairs: int, noise: float, seed: int) -> float:
    """Labelled pairs per second of one collection of ``pairs`` pairs in ``num_envs`` worlds."""
    env, roll_out, supervisor = rollouts.demonstration_env(env_id, num_envs, env_kwargs)
    perturbation = rollouts.Perturbation(noise, 0.0, supervisor, np.random.default_rng(seed))
    config = imitation.WarmStart(steps=pairs, noise=noise)
    data = imitation.Demonstrations()
    start = time.perf_counter()
    roll_out(env, ExpertPolicy.for_env(env), None, supervisor, pairs, seed, data, perturbation, config)
    return pairs / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--recipe", default="ppo", help="recipe whose env id, env kwargs and DART noise are used")
    parser.add_argument("--num-envs", type=int, nargs="+", default=[1, 64], help="worlds driven at once")
    parser.add_argument("--pairs", type=int, default=30_000, help="labelled pairs per measurement")
    parser.add_argument("--rounds", type=int, default=3, help="measurements per size, alternating")
    parser.add_argument("--seed", type=int, default=500_000, help="first episode seed and the noise's seed")
    args = parser.parse_args()
    recipe = recipe_args(HYPERPARAMS, args.recipe)
    kwargs, noise = parse_env_kwargs(recipe.env_kwargs), recipe.warm_start.noise
    for n in args.num_envs:  # untimed: the compiled kernels load on first use
        pairs_per_second(recipe.env_id, kwargs, n, 1000, noise, args.seed)
    rates: dict[int, list[float]] = {n: [] for n in args.num_envs}
    for _ in range(args.rounds):
        for n in args.num_envs:
            rates[n].append(pairs_per_second(recipe.env_id, kwargs, n, args.pairs, noise, args.seed))
    base = statistics.median(rates[args.num_envs[0]])
    print(f"recipe {args.recipe}: {recipe.env_id}, DART noise {noise}, {args.pairs} pairs, median of {args.rounds}")
    print(f"| worlds | pairs/s | x {args.num_envs[0]} world(s) |")
    print("|---|---|---|")
    for n in args.num_envs:
        print(f"| {n} | {statistics.median(rates[n]):,.0f} | {statistics.median(rates[n]) / base:.1f} |")


if __name__ == "__main__":
    main()
